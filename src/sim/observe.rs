//! Observables of Ket and DensityMatrix states, and their derivatives with respect to the
//! state (the seeds of the reverse pass), all as Strawberry Fields 0.23 reports them.
//!
//! Conventions (hbar = 2): `x_phi = cos(phi) x + sin(phi) p = e^{-i phi} a + e^{i phi} a^+`
//! (truncated), `X = x_0`, `P = x_{pi/2}`. Means are `Tr(rho_k O)` on the *unnormalised*
//! state. Variances are `Tr(rho_k [x_phi^2]) - mean^2` where `[x_phi^2]` is the cutoff block of
//! the true `x_phi^2 = e^{-2i phi} a^2 + e^{2i phi} a^+^2 + 2n + 1` — not the square of the
//! truncated x (its last diagonal element differs), as SF builds it at a larger dimension.
//! Photon number: `<n>` and `<n^2> - <n>^2` (exact in the truncation).
//!
//! Gradient conventions: for a Ket, `g = dL/dpsi^*` with `dL = 2 Re <g, dpsi>`; for
//! `L = <psi|O|psi>` that is `g = O psi`. For a DensityMatrix, `G` with
//! `dL = Re sum_ij conj(G_ij) drho_ij`; for `L = Tr(rho O)` that is `G = O` (on the row axes).

use super::apply::{apply_1mode, Which, Workspace};
use super::gates::{sq, ZERO};
use super::state::{DensityMatrix, Ket};
use crate::ir::program::{Observable, ObservableKind, Stat};
use num_complex::Complex64 as C;
use std::f64::consts::FRAC_PI_2;

/// Reduced density matrix of `mode` of a ket: `out[m * c + n] = <m|rho_k|n>`.
pub fn reduced_dm_ket(ket: &Ket, mode: usize, out: &mut [C]) {
    let c = ket.cutoff;
    assert_eq!(out.len(), c * c);
    let s = ket.stride(mode);
    out.fill(ZERO);
    for chunk in ket.amps.chunks_exact(c * s) {
        for m in 0..c {
            let rm = &chunk[m * s..(m + 1) * s];
            for n in m..c {
                let rn = &chunk[n * s..(n + 1) * s];
                let mut acc = ZERO;
                for (x, y) in rm.iter().zip(rn) {
                    acc += x * y.conj();
                }
                out[m * c + n] += acc;
            }
        }
    }
    for m in 0..c {
        for n in 0..m {
            out[m * c + n] = out[n * c + m].conj();
        }
    }
}

/// Reduced density matrix of `mode` of a mixed state (partial trace over the other modes).
pub fn reduced_dm(dm: &DensityMatrix, mode: usize, out: &mut [C]) {
    let c = dm.cutoff;
    assert_eq!(out.len(), c * c);
    let dim = dm.dim();
    let s = c.pow((dm.modes - 1 - mode) as u32);
    out.fill(ZERO);
    // Row index i = (hi, m, lo) with hi over modes < mode, lo over modes > mode.
    let outer = dim / (c * s);
    for hi in 0..outer {
        for lo in 0..s {
            for m in 0..c {
                let i = (hi * c + m) * s + lo;
                for n in 0..c {
                    let j = (hi * c + n) * s + lo;
                    out[m * c + n] += dm.data[i * dim + j];
                }
            }
        }
    }
}

/// The phase angle and mode of a quadrature observable kind (X: 0, P: pi/2).
fn quad(kind: ObservableKind) -> Option<(usize, f64)> {
    match kind {
        ObservableKind::X(m) => Some((m, 0.0)),
        ObservableKind::P(m) => Some((m, FRAC_PI_2)),
        ObservableKind::Quad(m, phi) => Some((m, phi)),
        _ => None,
    }
}

/// The truncated `x_phi` matrix (row-major).
pub fn quad_matrix(phi: f64, cutoff: usize, out: &mut [C]) {
    let c = cutoff;
    assert_eq!(out.len(), c * c);
    out.fill(ZERO);
    let e = C::from_polar(1.0, phi);
    for m in 1..c {
        // <m-1| e^{-i phi} a |m> and <m| e^{i phi} a^+ |m-1>
        out[(m - 1) * c + m] = e.conj() * sq(m);
        out[m * c + m - 1] = e * sq(m);
    }
}

/// The cutoff block of the true `x_phi^2` (row-major).
pub fn quad_sq_matrix(phi: f64, cutoff: usize, out: &mut [C]) {
    let c = cutoff;
    assert_eq!(out.len(), c * c);
    out.fill(ZERO);
    let e2 = C::from_polar(1.0, 2.0 * phi);
    for m in 0..c {
        out[m * c + m] = C::new(2.0 * m as f64 + 1.0, 0.0);
        if m >= 2 {
            let f = sq(m) * sq(m - 1);
            out[(m - 2) * c + m] = e2.conj() * f;
            out[m * c + m - 2] = e2 * f;
        }
    }
}

/// `Tr(rho O)` for a one-mode `c x c` matrix O and reduced rho.
fn tr(rho: &[C], o: &[C], c: usize) -> f64 {
    let mut acc = ZERO;
    for m in 0..c {
        for n in 0..c {
            acc += rho[m * c + n] * o[n * c + m];
        }
    }
    acc.re
}

/// Per-mode summary of a reduced density matrix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeStats {
    pub mean_x: f64,
    pub mean_p: f64,
    pub var_x: f64,
    pub var_p: f64,
    pub mean_n: f64,
}

/// Scratch for observables (one-mode matrices), reusable.
#[derive(Clone, Debug, Default)]
pub struct ObsScratch {
    rho: Vec<C>,
    o1: Vec<C>,
    o2: Vec<C>,
    op: Vec<C>,
}

impl ObsScratch {
    fn fit(&mut self, c: usize) {
        for v in [&mut self.rho, &mut self.o1, &mut self.o2, &mut self.op] {
            v.resize(c * c, ZERO);
        }
    }
}

/// Value of `obs` given the reduced density matrix (or, for Norm, the trace `norm`).
fn value_from_rho(obs: &Observable, rho: &[C], norm: f64, c: usize, sc: &mut ObsScratch) -> f64 {
    match (obs.stat, obs.kind) {
        (_, ObservableKind::Norm) => norm,
        (stat, k) if quad(k).is_some() => {
            let (_, phi) = quad(k).unwrap_or((0, 0.0));
            quad_matrix(phi, c, &mut sc.o1);
            let mean = tr(rho, &sc.o1, c);
            match stat {
                Stat::Mean => mean,
                Stat::Var => {
                    quad_sq_matrix(phi, c, &mut sc.o2);
                    tr(rho, &sc.o2, c) - mean * mean
                }
            }
        }
        (stat, _) => {
            let mean: f64 = (0..c).map(|n| n as f64 * rho[n * c + n].re).sum();
            match stat {
                Stat::Mean => mean,
                Stat::Var => {
                    let m2: f64 = (0..c).map(|n| (n * n) as f64 * rho[n * c + n].re).sum();
                    m2 - mean * mean
                }
            }
        }
    }
}

fn obs_mode(obs: &Observable) -> Option<usize> {
    match obs.kind {
        ObservableKind::X(m) | ObservableKind::P(m) | ObservableKind::Quad(m, _) => Some(m),
        ObservableKind::N(m) => Some(m),
        ObservableKind::Norm => None,
    }
}

/// `<psi|O|psi>`-style value of an IR observable on a ket (unnormalised, as SF).
pub fn expectation(ket: &Ket, obs: &Observable, sc: &mut ObsScratch) -> f64 {
    let c = ket.cutoff;
    sc.fit(c);
    match obs_mode(obs) {
        None => ket.norm_sqr(),
        Some(m) => {
            let mut rho = std::mem::take(&mut sc.rho);
            reduced_dm_ket(ket, m, &mut rho);
            let v = value_from_rho(obs, &rho, 0.0, c, sc);
            sc.rho = rho;
            v
        }
    }
}

/// Value of an IR observable on a mixed state.
pub fn expectation_dm(dm: &DensityMatrix, obs: &Observable, sc: &mut ObsScratch) -> f64 {
    let c = dm.cutoff;
    sc.fit(c);
    match obs_mode(obs) {
        None => dm.trace(),
        Some(m) => {
            let mut rho = std::mem::take(&mut sc.rho);
            reduced_dm(dm, m, &mut rho);
            let v = value_from_rho(obs, &rho, 0.0, c, sc);
            sc.rho = rho;
            v
        }
    }
}

/// The one-mode matrix `O` with `d value = d <O>` at the current state: for a mean the
/// observable itself, for a variance `[O^2] - 2 <O> O` (linearised). Returns false for Norm
/// (whose operator is the identity).
fn linearised_operator(
    obs: &Observable,
    rho: &[C],
    c: usize,
    sc: &mut ObsScratch,
    out: &mut [C],
) -> bool {
    match obs.kind {
        ObservableKind::Norm => false,
        k => {
            if let Some((_, phi)) = quad(k) {
                quad_matrix(phi, c, &mut sc.o1);
            } else {
                sc.o1.fill(ZERO);
                for n in 0..c {
                    sc.o1[n * c + n] = C::new(n as f64, 0.0);
                }
            }
            match obs.stat {
                Stat::Mean => out.copy_from_slice(&sc.o1),
                Stat::Var => {
                    let mean = tr(rho, &sc.o1, c);
                    if quad(k).is_some() {
                        let phi = quad(k).map_or(0.0, |q| q.1);
                        quad_sq_matrix(phi, c, &mut sc.o2);
                    } else {
                        sc.o2.fill(ZERO);
                        for n in 0..c {
                            sc.o2[n * c + n] = C::new((n * n) as f64, 0.0);
                        }
                    }
                    for ((o, a), b) in out.iter_mut().zip(&sc.o2).zip(&sc.o1) {
                        *o = a - b * (2.0 * mean);
                    }
                }
            }
            true
        }
    }
}

/// `g = dL/dpsi^*` of `L = expectation(ket, obs)` into `g` (length of the ket):
/// `O psi` for means, `([O^2] - 2<O> O) psi` for variances, `psi` for the norm.
pub fn grad_expectation(
    ket: &Ket,
    obs: &Observable,
    g: &mut [C],
    sc: &mut ObsScratch,
    ws: &mut Workspace,
) {
    let c = ket.cutoff;
    sc.fit(c);
    assert_eq!(g.len(), ket.amps.len());
    g.copy_from_slice(&ket.amps);
    if let Some(m) = obs_mode(obs) {
        let mut rho = std::mem::take(&mut sc.rho);
        let mut op = std::mem::take(&mut sc.op);
        reduced_dm_ket(ket, m, &mut rho);
        if linearised_operator(obs, &rho, c, sc, &mut op) {
            apply_1mode(g, ket.modes, c, m, &op, Which::U, ws);
        }
        sc.rho = rho;
        sc.op = op;
    }
}

/// `G` with `dL = Re sum conj(G_ij) drho_ij` of `L = expectation_dm(dm, obs)` into `gm`
/// (layout of `dm.data`): `O (x) I` on the row index (Hermitian, so also `conj(O_ji)`).
pub fn grad_expectation_dm(
    dm: &DensityMatrix,
    obs: &Observable,
    gm: &mut [C],
    sc: &mut ObsScratch,
    ws: &mut Workspace,
) {
    let c = dm.cutoff;
    sc.fit(c);
    let dim = dm.dim();
    assert_eq!(gm.len(), dm.data.len());
    gm.fill(ZERO);
    for i in 0..dim {
        gm[i * dim + i] = C::new(1.0, 0.0);
    }
    if let Some(m) = obs_mode(obs) {
        let mut rho = std::mem::take(&mut sc.rho);
        let mut op = std::mem::take(&mut sc.op);
        reduced_dm(dm, m, &mut rho);
        if linearised_operator(obs, &rho, c, sc, &mut op) {
            apply_1mode(gm, 2 * dm.modes, c, m, &op, Which::U, ws);
        }
        sc.rho = rho;
        sc.op = op;
    }
}

/// All per-mode statistics SF's tests report (X, P, var_X, var_P, mean photon) for a ket.
pub fn mode_stats(ket: &Ket, mode: usize) -> ModeStats {
    let c = ket.cutoff;
    let mut rho = vec![ZERO; c * c];
    reduced_dm_ket(ket, mode, &mut rho);
    stats_from_rho(&rho, c)
}

/// [`mode_stats`] for a mixed state.
pub fn mode_stats_dm(dm: &DensityMatrix, mode: usize) -> ModeStats {
    let c = dm.cutoff;
    let mut rho = vec![ZERO; c * c];
    reduced_dm(dm, mode, &mut rho);
    stats_from_rho(&rho, c)
}

fn stats_from_rho(rho: &[C], c: usize) -> ModeStats {
    let mut sc = ObsScratch::default();
    sc.fit(c);
    let ob = |stat, kind| Observable { stat, kind };
    ModeStats {
        mean_x: value_from_rho(&ob(Stat::Mean, ObservableKind::X(0)), rho, 0.0, c, &mut sc),
        mean_p: value_from_rho(&ob(Stat::Mean, ObservableKind::P(0)), rho, 0.0, c, &mut sc),
        var_x: value_from_rho(&ob(Stat::Var, ObservableKind::X(0)), rho, 0.0, c, &mut sc),
        var_p: value_from_rho(&ob(Stat::Var, ObservableKind::P(0)), rho, 0.0, c, &mut sc),
        mean_n: value_from_rho(&ob(Stat::Mean, ObservableKind::N(0)), rho, 0.0, c, &mut sc),
    }
}

/// Joint Fock probabilities `|<n0 n1 ..|psi>|^2` (ket layout) into `out`.
pub fn fock_probs(ket: &Ket, out: &mut [f64]) {
    assert_eq!(out.len(), ket.amps.len());
    for (o, a) in out.iter_mut().zip(&ket.amps) {
        *o = a.norm_sqr();
    }
}

/// Joint Fock probabilities (diagonal of rho) of a mixed state.
pub fn fock_probs_dm(dm: &DensityMatrix, out: &mut [f64]) {
    let dim = dm.dim();
    assert_eq!(out.len(), dim);
    for (i, o) in out.iter_mut().enumerate() {
        *o = dm.data[i * dim + i].re;
    }
}

/// `g = dL/dpsi^*` for `L = |psi_index|^2`: `psi_index` at `index`, zero elsewhere.
pub fn grad_fock_prob(ket: &Ket, index: usize, g: &mut [C]) {
    g.fill(ZERO);
    g[index] = ket.amps[index];
}
