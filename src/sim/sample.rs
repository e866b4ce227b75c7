//! Finite-shot homodyne sampling: outcomes of measuring `x_phi` on one mode, drawn from the
//! exact marginal density of the truncated state, and the shot-noise estimate of the mean
//! that a photonic chip would report. All randomness comes from the caller's seeded RNG.
//!
//! Density (hbar = 2, `x = sqrt 2 q`): with `rho' = R(phi)^H rho R(phi)`,
//! `p(x) = sum_mn rho'[m,n] psi_n(x) psi_m(x)`, `psi_n(x) = 2^{-1/4} h_n(x / sqrt 2)` and
//! `h_n` the orthonormal Hermite functions (stable three-term recurrence). `p` integrates to
//! `Tr rho` (< 1 after truncation); outcomes are drawn from `p / Tr rho` by inverting its
//! cumulative distribution on a fine grid (linear interpolation inside a cell), so the sample
//! mean estimates `<x_phi> / Tr rho`.

use super::gates::ZERO;
use super::SimError;
use num_complex::Complex64 as C;
use rand::{Rng, RngExt};

/// Reusable grid sampler for one mode at one cutoff.
#[derive(Clone, Debug)]
pub struct HomodyneSampler {
    cutoff: usize,
    /// Grid points x_0 < ... < x_{G-1}.
    grid: Vec<f64>,
    /// psi_n(x_g), `psi[g * cutoff + n]`.
    psi: Vec<f64>,
    cdf: Vec<f64>,
    rot: Vec<C>,
}

impl HomodyneSampler {
    /// Grid of `points` over `|x| <= 2 sqrt(2 cutoff) + 12` (beyond the classical turning
    /// point of the highest Fock state by many widths, where psi_n are below 1e-30).
    pub fn new(cutoff: usize, points: usize) -> Self {
        let c = cutoff;
        let points = points.max(16);
        let half = 2.0 * (2.0 * c as f64).sqrt() + 12.0;
        let grid: Vec<f64> = (0..points)
            .map(|g| -half + 2.0 * half * g as f64 / (points - 1) as f64)
            .collect();
        let mut psi = vec![0.0; points * c];
        let pi_q = std::f64::consts::PI.powf(-0.25);
        let s2 = std::f64::consts::SQRT_2;
        for (g, &x) in grid.iter().enumerate() {
            let q = x / s2;
            let row = &mut psi[g * c..(g + 1) * c];
            let mut prev = 0.0;
            let mut cur = pi_q * (-0.5 * q * q).exp();
            for (n, r) in row.iter_mut().enumerate() {
                *r = cur * 2f64.powf(-0.25);
                let next = (2.0 / (n as f64 + 1.0)).sqrt() * q * cur
                    - (n as f64 / (n as f64 + 1.0)).sqrt() * prev;
                prev = cur;
                cur = next;
            }
        }
        HomodyneSampler {
            cutoff: c,
            grid,
            psi,
            cdf: vec![0.0; points],
            rot: vec![ZERO; c * c],
        }
    }

    /// Prepare the cumulative distribution of `x_phi` for the one-mode density matrix `rho1`
    /// (`c x c` row-major, e.g. from `observe::reduced_dm_ket`). Returns `Tr rho1`.
    pub fn prepare(&mut self, rho1: &[C], phi: f64) -> Result<f64, SimError> {
        let c = self.cutoff;
        if rho1.len() != c * c {
            return Err(SimError::Shape(format!("need a {c}x{c} density matrix")));
        }
        for m in 0..c {
            for n in 0..c {
                // rho'[m,n] = e^{-i phi m} rho[m,n] e^{i phi n}
                self.rot[m * c + n] =
                    rho1[m * c + n] * C::from_polar(1.0, phi * (n as f64 - m as f64));
            }
        }
        let mut acc = 0.0;
        let mut last = 0.0;
        let dx = self.grid[1] - self.grid[0];
        for g in 0..self.grid.len() {
            let row = &self.psi[g * c..(g + 1) * c];
            let mut p = 0.0;
            for m in 0..c {
                let mut s = ZERO;
                for (r, x) in self.rot[m * c..(m + 1) * c].iter().zip(row) {
                    s += r * x;
                }
                p += (s * row[m]).re;
            }
            let p = p.max(0.0);
            if g > 0 {
                acc += 0.5 * (p + last) * dx;
            }
            last = p;
            self.cdf[g] = acc;
        }
        if acc.is_nan() || acc <= 0.0 {
            return Err(SimError::BadOp("homodyne: the state has zero norm".into()));
        }
        Ok(acc)
    }

    /// One outcome from the prepared distribution.
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let total = self.cdf[self.cdf.len() - 1];
        let u: f64 = rng.random::<f64>() * total;
        // first index with cdf >= u
        let k = self
            .cdf
            .partition_point(|&v| v < u)
            .clamp(1, self.cdf.len() - 1);
        let (c0, c1) = (self.cdf[k - 1], self.cdf[k]);
        let t = if c1 > c0 { (u - c0) / (c1 - c0) } else { 0.5 };
        self.grid[k - 1] + t * (self.grid[k] - self.grid[k - 1])
    }

    /// The mean of `shots` outcomes (the estimate a chip would report).
    pub fn mean_estimate<R: Rng + ?Sized>(&self, shots: usize, rng: &mut R) -> f64 {
        if shots == 0 {
            return f64::NAN;
        }
        (0..shots).map(|_| self.draw(rng)).sum::<f64>() / shots as f64
    }
}

/// Convenience: the `shots`-sample estimate of `<x_phi>` on `mode` of a ket (normalised by
/// the truncated norm), with a 4096-point grid.
pub fn homodyne_mean<R: Rng + ?Sized>(
    ket: &super::Ket,
    mode: usize,
    phi: f64,
    shots: usize,
    rng: &mut R,
) -> Result<f64, SimError> {
    super::run::check_modes(&[mode], ket.modes, 1)?;
    let c = ket.cutoff;
    let mut rho = vec![ZERO; c * c];
    super::observe::reduced_dm_ket(ket, mode, &mut rho);
    let mut s = HomodyneSampler::new(c, 4096);
    s.prepare(&rho, phi)?;
    Ok(s.mean_estimate(shots, rng))
}
