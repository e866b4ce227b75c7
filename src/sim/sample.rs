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
use super::simd::dispatch;
use super::SimError;
use num_complex::Complex64 as C;
use rand::{Rng, RngExt};

/// Reusable grid sampler for one mode at one cutoff.
#[derive(Clone, Debug)]
pub struct HomodyneSampler {
    cutoff: usize,
    /// Grid points x_0 < ... < x_{G-1}.
    grid: Vec<f64>,
    /// psi_n(x_g), `psi[n * points + g]` (one column of the grid per Fock level).
    psi: Vec<f64>,
    /// The density on the grid and a per-row partial sum (scratch of `prepare`).
    dens: Vec<f64>,
    tmp: Vec<f64>,
    cdf: Vec<f64>,
    /// `guide[i]`: the first grid index whose `cdf` reaches `i / G` of the total (a guide
    /// table: a draw starts its search there, O(1) expected steps instead of a bisection).
    guide: Vec<u32>,
    /// `2 Re rho'[m,n]` for `n > m`, `Re rho'[m,m]` on the diagonal (upper triangle, row-major
    /// in `c x c`): `p(x)` is the real symmetric form `psi^T Re(rho') psi`, because the
    /// `psi_n` are real and the imaginary part of a Hermitian matrix is antisymmetric.
    sym: Vec<f64>,
    phase: Vec<C>,
}

impl HomodyneSampler {
    /// Grid of `points` over `|x| <= 2 sqrt(2 cutoff) + 12` (beyond the classical turning
    /// point of the highest Fock state by many widths, where psi_n are below 1e-30).
    pub fn new(cutoff: usize, points: usize) -> Self {
        Self::with_margin(cutoff, points, 12.0)
    }

    /// Grid of `points` over `|x| <= 2 sqrt(2 cutoff) + margin`. With `margin = 4` the
    /// highest Fock state's density at the edge is below 1e-27 of its peak (at cutoff 16:
    /// `|psi_15(15.3)|^2 ~ 3e-28`), so no outcome is lost while the grid is 1.8x finer than
    /// [`HomodyneSampler::new`]'s at the same number of points.
    pub fn with_margin(cutoff: usize, points: usize, margin: f64) -> Self {
        let c = cutoff;
        let points = points.max(16);
        let half = 2.0 * (2.0 * c as f64).sqrt() + margin.max(0.0);
        let grid: Vec<f64> = (0..points)
            .map(|g| -half + 2.0 * half * g as f64 / (points - 1) as f64)
            .collect();
        let mut psi = vec![0.0; points * c];
        let pi_q = std::f64::consts::PI.powf(-0.25);
        let s2 = std::f64::consts::SQRT_2;
        for (g, &x) in grid.iter().enumerate() {
            let q = x / s2;
            let mut prev = 0.0;
            let mut cur = pi_q * (-0.5 * q * q).exp();
            for n in 0..c {
                psi[n * points + g] = cur * 2f64.powf(-0.25);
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
            dens: vec![0.0; points],
            tmp: vec![0.0; points],
            cdf: vec![0.0; points],
            guide: vec![0; points],
            sym: vec![0.0; c * c],
            phase: Vec::with_capacity(c),
        }
    }

    /// Prepare the cumulative distribution of `x_phi` for the one-mode density matrix `rho1`
    /// (`c x c` row-major, e.g. from `observe::reduced_dm_ket`). Returns `Tr rho1`.
    pub fn prepare(&mut self, rho1: &[C], phi: f64) -> Result<f64, SimError> {
        let c = self.cutoff;
        if rho1.len() != c * c {
            return Err(SimError::Shape(format!("need a {c}x{c} density matrix")));
        }
        // e^{i phi k} for k = n - m in 0..c (the same values `from_polar` gives per entry).
        self.phase.clear();
        self.phase
            .extend((0..c).map(|k| C::from_polar(1.0, phi * k as f64)));
        for m in 0..c {
            for n in m..c {
                // rho'[m,n] = e^{-i phi m} rho[m,n] e^{i phi n}; only its real part enters p.
                let re = (rho1[m * c + n] * self.phase[n - m]).re;
                self.sym[m * c + n] = if n == m { re } else { 2.0 * re };
            }
        }
        // p(x_g) = sum_m psi_m(x_g) (sum_{n >= m} sym[m,n] psi_n(x_g)), accumulated over the
        // whole grid at once (contiguous axpys over g, which vectorise).
        let points = self.grid.len();
        density_grid(&self.sym, &self.psi, c, &mut self.dens, &mut self.tmp);
        let mut acc = 0.0;
        let mut last = 0.0;
        let dx = self.grid[1] - self.grid[0];
        for g in 0..points {
            let p = self.dens[g].max(0.0);
            if g > 0 {
                acc += 0.5 * (p + last) * dx;
            }
            last = p;
            self.cdf[g] = acc;
        }
        if acc.is_nan() || acc <= 0.0 {
            return Err(SimError::BadOp("homodyne: the state has zero norm".into()));
        }
        let mut k = 0usize;
        for (i, slot) in self.guide.iter_mut().enumerate() {
            let level = acc * i as f64 / points as f64;
            while k + 1 < points && self.cdf[k] < level {
                k += 1;
            }
            *slot = k as u32;
        }
        Ok(acc)
    }

    /// One outcome from the prepared distribution.
    #[inline]
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let total = self.cdf[self.cdf.len() - 1];
        let r: f64 = rng.random::<f64>();
        let u = r * total;
        // The first index with cdf >= u: it is at or after the guide entry of u's level
        // (`guide[i]` is the first index reaching `total * i / G <= u`), so the forward scan
        // finds the same index a bisection would.
        let points = self.cdf.len();
        let i = ((r * points as f64) as usize).min(points - 1);
        let mut k = self.guide[i] as usize;
        while k < points && self.cdf[k] < u {
            k += 1;
        }
        // Rounding of the guide levels can put the start one past the answer: step back.
        while k > 0 && self.cdf[k - 1] >= u {
            k -= 1;
        }
        let k = k.clamp(1, points - 1);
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

#[inline(always)]
fn density_grid_impl(sym: &[f64], psi: &[f64], c: usize, dens: &mut [f64], tmp: &mut [f64]) {
    let points = dens.len();
    dens.fill(0.0);
    for m in 0..c {
        let col_m = &psi[m * points..(m + 1) * points];
        let w = sym[m * c + m];
        for (t, p) in tmp.iter_mut().zip(col_m) {
            *t = w * p;
        }
        for n in m + 1..c {
            let w = sym[m * c + n];
            let col = &psi[n * points..(n + 1) * points];
            for (t, p) in tmp.iter_mut().zip(col) {
                *t += w * p;
            }
        }
        for ((d, t), p) in dens.iter_mut().zip(tmp.iter()).zip(col_m) {
            *d += t * p;
        }
    }
}

dispatch!(
    /// `dens[g] = sum_m psi_m(x_g) (sum_{n >= m} sym[m,n] psi_n(x_g))`, whole columns of the
    /// grid at a time (elementwise products and sums, no fused multiply-add, so the AVX2 build
    /// gives the baseline's numbers).
    density_grid => density_grid_impl(sym: &[f64], psi: &[f64], c: usize, dens: &mut [f64], tmp: &mut [f64])
);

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
