//! The mixed-state simulator: gates as `U rho U^H`, LossChannel / ThermalLossChannel,
//! preparations that replace a mode (partial trace, then tensor product), and a runner for
//! whole op lists including array arguments ([`SimOp`]).

use super::apply::Which;
use super::gates::loss;
use super::gates::passive::{self, W2};
use super::gates::{composite, SectorKind, SectorTable, ZERO};
use super::gates::{gaussian_transform, interferometer};
use super::run::Simulator;
use super::state::{DensityMatrix, Ket};
use super::SimError;
use super::{Gate, Prep};
use num_complex::Complex64 as C;

/// Apply a gate to a density matrix: U on the row axes, conj(U) on the column axes
/// (`which = Adjoint` gives `U^H rho U`, the adjoint map for the reverse pass).
pub fn apply_gate(
    sim: &mut Simulator,
    dm: &mut DensityMatrix,
    g: &Gate,
    modes: &[usize],
    which: Which,
) -> Result<(), SimError> {
    let m = dm.modes;
    super::run::check_modes(modes, m, g.num_modes())?;
    let s = g.structure();
    let mat = sim.matrix(g).to_vec();
    let (left, right) = match which {
        Which::U => (Which::U, Which::Conj),
        // U^H rho U: rows get U^H, columns get (U^H)^* ... = U^T
        Which::Adjoint | Which::Conj => (Which::Adjoint, Which::U),
    };
    let cols: Vec<usize> = modes.iter().map(|k| k + m).collect();
    if which == Which::U {
        sim.apply_matrix(&mut dm.data, 2 * m, s, &mat, modes, left)?;
        sim.apply_matrix(&mut dm.data, 2 * m, s, &mat, &cols, right)?;
    } else {
        // (U^H rho U)[i,j] = sum U^H[i,k] rho[k,l] U[l,j]: rows with U^H, columns with U^T,
        // and applying U^T along an axis is applying conj of U^H, i.e. `Conj` of the
        // adjoint; do it as Adjoint on rows, then conj(U^H) = U^T on columns.
        sim.apply_matrix(&mut dm.data, 2 * m, s, &mat, modes, left)?;
        let mut t = mat.clone();
        transpose_structured(&mut t, s, sim);
        sim.apply_matrix(&mut dm.data, 2 * m, s, &t, &cols, Which::U)?;
    }
    Ok(())
}

/// In-place transpose of a stored matrix (dense, diagonal or sector data).
fn transpose_structured(m: &mut [C], s: super::Structure, sim: &Simulator) {
    use super::Structure;
    match s {
        Structure::Diagonal => {}
        Structure::Dense1 => {
            let c = sim.cutoff;
            for i in 0..c {
                for j in 0..i {
                    m.swap(i * c + j, j * c + i);
                }
            }
        }
        Structure::Sectors(k) => {
            for sec in &sim.table(k).sectors {
                for i in 0..sec.len {
                    for j in 0..i {
                        m.swap(sec.start + i * sec.len + j, sec.start + j * sec.len + i);
                    }
                }
            }
        }
    }
}

fn mode_stride(dm: &DensityMatrix, mode: usize) -> usize {
    dm.cutoff.pow((dm.modes - 1 - mode) as u32)
}

/// Entry `(i, j)` of LossChannel(T) applied to `rho` (`deriv`: of its T-derivative), on the
/// mode of stride `s`: `sum_l K_l(m, m') rho[m+l, m'+l]` with `(m, m')` the mode's digits of
/// `(i, j)` and the coefficients of `loss::coef`.
fn loss_entry(rho: &DensityMatrix, s: usize, t: f64, i: usize, j: usize, deriv: bool) -> C {
    let (c, dim) = (rho.cutoff, rho.dim());
    let (mi, mj) = ((i / s) % c, (j / s) % c);
    let lmax = (c - 1 - mi).min(c - 1 - mj);
    let mut acc = ZERO;
    for l in 0..=lmax {
        let (k, dk) = loss::coef(t, l, mi, mj);
        acc += rho.data[(i + l * s) * dim + j + l * s] * if deriv { dk } else { k };
    }
    acc
}

/// LossChannel(T) on `mode`, in place (0 <= T <= 1).
pub fn loss(dm: &mut DensityMatrix, mode: usize, t: f64) -> Result<(), SimError> {
    check_t(t)?;
    super::run::check_modes(&[mode], dm.modes, 1)?;
    let dim = dm.dim();
    let s = mode_stride(dm, mode);
    // new[m, m'] reads old[m+l, m'+l] (l >= 0): ascending (m, m') order is safe in place.
    for i in 0..dim {
        for j in 0..dim {
            dm.data[i * dim + j] = loss_entry(dm, s, t, i, j, false);
        }
    }
    Ok(())
}

/// d N_T(rho) / dT of LossChannel on `mode` for the input `rho`, into `out`.
pub fn d_loss(dm: &DensityMatrix, mode: usize, t: f64, out: &mut [C]) -> Result<(), SimError> {
    check_t(t)?;
    let dim = dm.dim();
    let s = mode_stride(dm, mode);
    assert_eq!(out.len(), dm.data.len());
    for i in 0..dim {
        for j in 0..dim {
            out[i * dim + j] = loss_entry(dm, s, t, i, j, true);
        }
    }
    Ok(())
}

/// The adjoint map of LossChannel(T) applied in place to a gradient `g` (layout of rho):
/// `g_in[n, n'] = sum_l c_l(n-l, n'-l) g_out[n-l, n'-l]` (real coefficients).
pub fn loss_adjoint(g: &mut DensityMatrix, mode: usize, t: f64) -> Result<(), SimError> {
    check_t(t)?;
    let c = g.cutoff;
    let dim = g.dim();
    let s = mode_stride(g, mode);
    // new[n, n'] reads old[n-l, n'-l]: descending order is safe in place.
    for i in (0..dim).rev() {
        let ni = (i / s) % c;
        for j in (0..dim).rev() {
            let nj = (j / s) % c;
            let lmax = ni.min(nj);
            let mut acc = ZERO;
            for l in 0..=lmax {
                let (k, _) = loss::coef(t, l, ni - l, nj - l);
                acc += g.data[(i - l * s) * dim + j - l * s] * k;
            }
            g.data[i * dim + j] = acc;
        }
    }
    Ok(())
}

fn check_t(t: f64) -> Result<(), SimError> {
    if !(0.0..=1.0).contains(&t) {
        return Err(SimError::BadOp(format!(
            "loss parameter T must be in [0, 1], got {t}"
        )));
    }
    Ok(())
}

/// ThermalLossChannel(T, nbar) on `mode`: a beamsplitter of transmissivity T with an
/// environment mode in the thermal state of mean photon number `nbar`, traced out.
/// Kraus operators `K_jk = sqrt(p_k) <j|_E B |k>_E` with `p_k = nbar^k / (1+nbar)^(k+1)`,
/// `B = BS(acos sqrt T, 0)` (the channel does not depend on the beamsplitter phase because
/// the environment is diagonal). The environment is truncated where `p_k` sums to 1 within
/// 1e-16 (at most 200 levels). SF 0.23's Fock backend does not implement this channel.
pub fn thermal_loss(
    dm: &mut DensityMatrix,
    mode: usize,
    t: f64,
    nbar: f64,
) -> Result<(), SimError> {
    check_t(t)?;
    if nbar.is_nan() || nbar < 0.0 {
        return Err(SimError::BadOp(format!(
            "ThermalLossChannel: nbar must be >= 0, got {nbar}"
        )));
    }
    super::run::check_modes(&[mode], dm.modes, 1)?;
    let c = dm.cutoff;
    let mut kenv = 1;
    if nbar > 0.0 {
        let q = nbar / (1.0 + nbar);
        let mut tail = q; // P(k >= 1)
        while tail > 1e-16 && kenv < 200 {
            tail *= q;
            kenv += 1;
        }
    }
    let big = c + kenv;
    let table = SectorTable::new(SectorKind::Sum, big);
    let theta = t.sqrt().acos();
    let w: W2 = [
        [C::new(theta.cos(), 0.0), C::new(-theta.sin(), 0.0)],
        [C::new(theta.sin(), 0.0), C::new(theta.cos(), 0.0)],
    ];
    let mut b = vec![ZERO; table.total];
    passive::matrix(&w, &table, &mut b);
    let src = dm.data.clone();
    dm.data.fill(ZERO);
    let mut work = DensityMatrix {
        modes: dm.modes,
        cutoff: c,
        data: vec![ZERO; src.len()],
    };
    let mut kraus = vec![ZERO; c * c];
    let mut sim = Simulator::new(c);
    for k in 0..kenv {
        let pk = if nbar == 0.0 {
            if k == 0 {
                1.0
            } else {
                0.0
            }
        } else {
            (k as f64 * nbar.ln() - (k as f64 + 1.0) * (1.0 + nbar).ln()).exp()
        };
        if pk == 0.0 {
            continue;
        }
        for j in 0..(c + k) {
            kraus.fill(ZERO);
            let mut any = false;
            for m in 0..c {
                for n in 0..c {
                    if m + j != n + k {
                        continue;
                    }
                    if let Some(ix) = table.index(m, j, n, k) {
                        kraus[m * c + n] = b[ix] * pk.sqrt();
                        any = true;
                    }
                }
            }
            if !any {
                continue;
            }
            work.data.copy_from_slice(&src);
            let modes = work.modes;
            super::apply::apply_1mode(
                &mut work.data,
                2 * modes,
                c,
                mode,
                &kraus,
                Which::U,
                &mut sim.ws,
            );
            super::apply::apply_1mode(
                &mut work.data,
                2 * modes,
                c,
                mode + modes,
                &kraus,
                Which::Conj,
                &mut sim.ws,
            );
            for (d, x) in dm.data.iter_mut().zip(&work.data) {
                *d += x;
            }
        }
    }
    Ok(())
}

/// Replace `mode` by the one-mode density matrix `rho1` (`c x c` row-major):
/// `rho -> Tr_mode(rho) (x) rho1`, as SF does for a preparation on a mode.
pub fn prepare_mode_dm(dm: &mut DensityMatrix, mode: usize, rho1: &[C]) -> Result<(), SimError> {
    super::run::check_modes(&[mode], dm.modes, 1)?;
    let c = dm.cutoff;
    if rho1.len() != c * c {
        return Err(SimError::Shape(format!(
            "one-mode state needs {c}x{c} entries, got {}",
            rho1.len()
        )));
    }
    let dim = dm.dim();
    let s = mode_stride(dm, mode);
    let old = dm.data.clone();
    for i in 0..dim {
        let mi = (i / s) % c;
        let i0 = i - mi * s;
        for j in 0..dim {
            let mj = (j / s) % c;
            let j0 = j - mj * s;
            // partial trace over the mode at (i0, j0)
            let mut tr = ZERO;
            for n in 0..c {
                tr += old[(i0 + n * s) * dim + j0 + n * s];
            }
            dm.data[i * dim + j] = tr * rho1[mi * c + mj];
        }
    }
    Ok(())
}

/// `|v><v|` of a one-mode ket.
pub fn projector(v: &[C]) -> Vec<C> {
    let c = v.len();
    let mut r = vec![ZERO; c * c];
    for i in 0..c {
        for j in 0..c {
            r[i * c + j] = v[i] * v[j].conj();
        }
    }
    r
}

/// Thermal state of mean photon number `nbar`: `diag(nbar^n / (1+nbar)^(n+1))` (truncated).
pub fn thermal_rho(nbar: f64, cutoff: usize) -> Result<Vec<C>, SimError> {
    if nbar.is_nan() || nbar < 0.0 {
        return Err(SimError::BadOp(format!("nbar must be >= 0, got {nbar}")));
    }
    let mut r = vec![ZERO; cutoff * cutoff];
    for n in 0..cutoff {
        let p = if nbar == 0.0 {
            if n == 0 {
                1.0
            } else {
                0.0
            }
        } else {
            (n as f64 * nbar.ln() - (n as f64 + 1.0) * (1.0 + nbar).ln()).exp()
        };
        r[n * cutoff + n] = C::new(p, 0.0);
    }
    Ok(r)
}

/// `(cos(pi x), sin(pi x))`, exact at multiples of 1/2 (so `Catstate(.., p = 1)` gets the
/// phase exactly -1, not `-1 + 1.2e-16 i`, which would leave a spurious vacuum amplitude).
fn cos_sin_pi(x: f64) -> (f64, f64) {
    let h = 2.0 * x;
    if h.fract() == 0.0 && h.abs() < 9.0e15 {
        return match (h as i64).rem_euclid(4) {
            0 => (1.0, 0.0),
            1 => (0.0, 1.0),
            2 => (-1.0, 0.0),
            _ => (0.0, -1.0),
        };
    }
    let (s, c) = (std::f64::consts::PI * x).sin_cos();
    (c, s)
}

/// Cat state `N (|alpha> + e^{i pi p} |-alpha>)`, `alpha = a e^{i phi}` (SF 0.23
/// Catstate(a, phi, p)), `<n|cat> = N e^{-a^2/2} alpha^n / sqrt(n!) (1 + e^{i pi p} (-1)^n)`
/// with `N^{-2} = 2 (1 + cos(pi p) e^{-2 a^2})`. The normalisation is evaluated without
/// cancellation: `1 + cos(pi p) e^{-2a^2} = 2 cos^2(pi p / 2) + cos(pi p) expm1(-2 a^2)`
/// (`expm1` keeps `1 - e^{-2a^2} = 2a^2 - ...` accurate at small `a`, where the odd cat
/// tends to |1>), and the phases are exact at integer and half-integer `p`.
pub fn cat_ket(a: f64, phi: f64, p: f64, cutoff: usize) -> Vec<C> {
    let alpha = C::from_polar(a, phi);
    let (cos_p, sin_p) = cos_sin_pi(p);
    let (cos_half, _) = cos_sin_pi(0.5 * p);
    let a2 = a * a;
    let s = 2.0 * cos_half * cos_half + cos_p * (-2.0 * a2).exp_m1();
    let norm = 1.0 / (2.0 * s).sqrt();
    let ph = C::new(cos_p, sin_p);
    let (plus, minus) = (C::new(1.0, 0.0) + ph, C::new(1.0, 0.0) - ph);
    let g = (-0.5 * a2).exp() * norm;
    let mut out = vec![ZERO; cutoff];
    let mut pow = C::new(1.0, 0.0); // alpha^n / sqrt(n!)
    for (n, o) in out.iter_mut().enumerate() {
        if n > 0 {
            pow = pow * alpha / (n as f64).sqrt();
        }
        *o = pow * if n % 2 == 0 { plus } else { minus } * g;
    }
    out
}

/// The superoperator of ThermalLossChannel(T, nbar) on one mode at `cutoff` (the map
/// [`thermal_loss`] applies): `S[((m c + m') c + n) c + n'] = sum_{j,k} K_jk[m, n]
/// K_jk[m', n']` (real Kraus operators), nonzero only where `m - m' = n - n'`.
pub fn thermal_loss_superoperator(t: f64, nbar: f64, cutoff: usize) -> Result<Vec<f64>, SimError> {
    let c = cutoff;
    let mut one = DensityMatrix {
        modes: 1,
        cutoff: c,
        data: vec![ZERO; c * c],
    };
    let mut s = vec![0.0; c * c * c * c];
    // Column (n, n') of the map is its image of |n><n'|.
    for n in 0..c {
        for np in 0..c {
            one.data.fill(ZERO);
            one.data[n * c + np] = C::new(1.0, 0.0);
            thermal_loss(&mut one, 0, t, nbar)?;
            for m in 0..c {
                for mp in 0..c {
                    s[((m * c + mp) * c + n) * c + np] = one.data[m * c + mp].re;
                }
            }
        }
    }
    Ok(s)
}

/// One resolved operation with optional array argument (Interferometer's U, a Ket's or
/// DensityMatrix's amplitudes, row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct SimOp {
    pub name: String,
    pub params: Vec<f64>,
    pub array: Option<Vec<C>>,
    pub modes: Vec<usize>,
}

/// Run an op list on a density matrix from the vacuum: every gate (including the composite
/// ones, Interferometer and GaussianTransform, whose optional params are `[vacuum, tol]`),
/// preparations (Vacuum, Coherent, Squeezed, DisplacedSqueezed, Fock, Thermal, Catstate, Ket,
/// DensityMatrix on one mode; Gaussian on its modes, array = V, params = the means r or
/// nothing), LossChannel, ThermalLossChannel.
pub fn run_dm(ops: &[SimOp], modes: usize, cutoff: usize) -> Result<DensityMatrix, SimError> {
    let mut dm = DensityMatrix::vacuum(modes, cutoff)?;
    let mut sim = Simulator::new(cutoff);
    for op in ops {
        apply_op(&mut sim, &mut dm, op)?;
    }
    Ok(dm)
}

/// Apply one [`SimOp`] to a density matrix.
pub fn apply_op(sim: &mut Simulator, dm: &mut DensityMatrix, op: &SimOp) -> Result<(), SimError> {
    let c = dm.cutoff;
    let name = op.name.as_str();
    let one = |op: &SimOp| -> Result<usize, SimError> {
        super::run::check_modes(&op.modes, dm.modes, 1)?;
        Ok(op.modes[0])
    };
    if let Some(prep) = Prep::from_name(name, &op.params)? {
        let mode = one(op)?;
        let mut v = vec![ZERO; c];
        prep.ket(c, &mut v)?;
        return prepare_mode_dm(dm, mode, &projector(&v));
    }
    match name {
        "Thermal" => {
            let mode = one(op)?;
            let r = thermal_rho(op.params.first().copied().unwrap_or(0.0), c)?;
            return prepare_mode_dm(dm, mode, &r);
        }
        "Catstate" => {
            let mode = one(op)?;
            let g = |i: usize| op.params.get(i).copied().unwrap_or(0.0);
            return prepare_mode_dm(dm, mode, &projector(&cat_ket(g(0), g(1), g(2), c)));
        }
        "Ket" | "DensityMatrix" => {
            let mode = one(op)?;
            let a = op
                .array
                .as_ref()
                .ok_or_else(|| SimError::BadOp(format!("{name}: needs an array argument")))?;
            let rho = if name == "Ket" {
                if a.len() > c {
                    return Err(SimError::Shape(format!(
                        "{name}: {} amplitudes exceed cutoff {c}",
                        a.len()
                    )));
                }
                let mut v = a.clone();
                v.resize(c, ZERO);
                projector(&v)
            } else {
                let n = (a.len() as f64).sqrt() as usize;
                if n * n != a.len() || n > c {
                    return Err(SimError::Shape(format!(
                        "{name}: needs an n x n matrix with n <= {c}"
                    )));
                }
                let mut r = vec![ZERO; c * c];
                for i in 0..n {
                    for j in 0..n {
                        r[i * c + j] = a[i * n + j];
                    }
                }
                r
            };
            return prepare_mode_dm(dm, mode, &rho);
        }
        "LossChannel" => {
            let mode = one(op)?;
            return loss(dm, mode, op.params.first().copied().unwrap_or(1.0));
        }
        "ThermalLossChannel" => {
            let mode = one(op)?;
            let g = |i: usize| op.params.get(i).copied().unwrap_or(0.0);
            return thermal_loss(dm, mode, g(0), g(1));
        }
        "Gaussian" => {
            let v = op
                .array
                .as_ref()
                .ok_or_else(|| SimError::BadOp("Gaussian: needs a covariance matrix".into()))?;
            for m in &op.modes {
                super::run::check_modes(&[*m], dm.modes, 1)?;
            }
            for st in super::gaussian::decompose(v, &op.params, op.modes.len(), 1e-6)? {
                match st {
                    super::gaussian::Step::Prep { mode, prep } => {
                        let mut k = vec![ZERO; c];
                        prep.ket(c, &mut k)?;
                        prepare_mode_dm(dm, op.modes[mode], &projector(&k))?;
                    }
                    super::gaussian::Step::Thermal { mode, nbar } => {
                        prepare_mode_dm(dm, op.modes[mode], &thermal_rho(nbar, c)?)?;
                    }
                    super::gaussian::Step::Gate(f) => apply_factor(sim, dm, &f, &op.modes)?,
                }
            }
            return Ok(());
        }
        "Interferometer" | "GaussianTransform" => {
            let a = op
                .array
                .as_ref()
                .ok_or_else(|| SimError::BadOp(format!("{name}: needs a matrix argument")))?;
            let m = op.modes.len();
            let factors = if name == "Interferometer" {
                interferometer::decompose(a, m)?
            } else {
                // params: [vacuum (0/1), tol]; SF's defaults vacuum = False, tol = 1e-10.
                let vacuum = op.params.first().is_some_and(|&v| v != 0.0);
                let tol = op.params.get(1).copied().unwrap_or(1e-10);
                gaussian_transform::decompose(a, m, vacuum, tol)?
            };
            for f in factors {
                apply_factor(sim, dm, &f, &op.modes)?;
            }
            return Ok(());
        }
        _ => {}
    }
    if let Some(nm) = composite::num_modes(name) {
        super::run::check_modes(&op.modes, dm.modes, nm)?;
        let d = composite::decompose(name, &op.params)?
            .ok_or_else(|| SimError::Unsupported(name.into()))?;
        for st in d.as_slice() {
            let modes: Vec<usize> = st.modes[..st.gate.num_modes()]
                .iter()
                .map(|&k| op.modes[k])
                .collect();
            apply_gate(sim, dm, &st.gate, &modes, Which::U)?;
        }
        return Ok(());
    }
    let g = Gate::from_name(name, &op.params)?;
    apply_gate(sim, dm, &g, &op.modes, Which::U)
}

/// One factor of a decomposition (Interferometer, GaussianTransform, Gaussian) on the op's
/// modes: the factor's mode indices are positions in `op_modes`.
fn apply_factor(
    sim: &mut Simulator,
    dm: &mut DensityMatrix,
    f: &interferometer::Factor,
    op_modes: &[usize],
) -> Result<(), SimError> {
    let modes: Vec<usize> = f.modes[..f.gate.num_modes()]
        .iter()
        .map(|&k| op_modes[k])
        .collect();
    apply_gate(sim, dm, &f.gate, &modes, Which::U)
}

/// A pure state from a ket, for mixing pure and mixed runs.
pub fn ket_to_dm(k: &Ket) -> Result<DensityMatrix, SimError> {
    k.to_dm()
}
