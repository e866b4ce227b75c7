//! The executor's gate catalogue: for each operation it runs, the form of its matrix (dense,
//! diagonal, sector), its real parameters with defaults, which of them are "active" magnitudes,
//! and how to build its matrix and derivative matrices (from `sim`, or here for what `sim`
//! lacks: the loss-channel superoperator).

use crate::exec::kernel::SectorTable;
use crate::sim::gates as g;
use num_complex::Complex64 as C;

/// How a gate's matrix is stored and applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// One-mode `c x c` matrix.
    Dense,
    /// One-mode diagonal.
    Diag,
    /// Two-mode, conserving `n0 + n1`.
    SectorSum,
    /// Two-mode, conserving `n0 - n1`.
    SectorDiff,
    /// One-mode channel on a density matrix: the superoperator on (ket axis, bra axis),
    /// conserving `n_ket - n_bra` (so a `SectorDiff` table).
    Channel,
    /// A constant dense `c^k x c^k` matrix on `k` modes, stored with its kernel
    /// (`exec::exact::JOINT_DEF`).
    Joint,
}

/// `generator(args, c, u, up, down, ext)`: for [`ClosedForm::Generator`], the two bands of
/// `G` (`up[n] = G[n + b, n]`, `down[n] = G[n - b, n]`, `n < c`) and the `b` columns of the
/// untruncated matrix just past the cutoff, `ext[k c + m] = U[m, c + k]`, from the truncated
/// matrix `u`.
pub type GeneratorFn = fn(&[f64], usize, &[C], &mut [C], &mut [C], &mut [C]);

/// A closed form of `dU/dtheta` that the reverse pass evaluates from the kept states and
/// cotangents and a few numbers made at bind time, instead of from a derivative matrix (see
/// [`crate::exec::closed`]).
#[derive(Clone, Copy, Debug)]
pub enum ClosedForm {
    /// A diagonal `U = exp(i theta h(N))`: `dU/dtheta = i h(N) U`.
    Diagonal(fn(usize) -> f64),
    /// A one-mode `U(.., phi) = R(k phi) U(.., 0) R(-k phi)`, `R` the rotation of the gate's
    /// mode: `dU/dphi = i k [N, U]`.
    Conjugation(f64),
    /// A one-mode `U = exp(theta G)` with `G` nonzero only `band` places off its diagonal:
    /// `dU/dtheta = U G` in the untruncated space; `generator` gives `G` and the columns past
    /// the cutoff that the truncated product misses.
    Generator { band: usize, generator: GeneratorFn },
    /// The angle of a beamsplitter at phase 0 (args `theta, 0`: the executor splits the phase
    /// off, [`GateDef::real_phase`]), `U = exp(theta G)`, `G = a b^+ - a^+ b`: `dU/dtheta = U
    /// G` in the untruncated space; `edges` gives the columns past the cutoff that the
    /// truncated product misses ([`crate::sim::gates::bsgate::edge_columns`]).
    Beamsplitter { edges: EdgeFn },
}

/// `edges(args, table, u, ext)`: for [`ClosedForm::Beamsplitter`].
pub type EdgeFn = fn(&[f64], &g::SectorTable, &[C], &mut [C]);

fn edges_bsgate(a: &[f64], t: &g::SectorTable, u: &[C], ext: &mut [C]) {
    g::bsgate::edge_columns(a[0], a[1], t, u, ext)
}

fn gen_dgate(a: &[f64], c: usize, u: &[C], up: &mut [C], down: &mut [C], ext: &mut [C]) {
    g::dgate::generator(a[0], a[1], c, u, up, down, ext)
}

fn gen_sgate(a: &[f64], c: usize, u: &[C], up: &mut [C], down: &mut [C], ext: &mut [C]) {
    g::sgate::generator(a[0], a[1], c, u, up, down, ext)
}

/// Dgate and Coherent: `r` by its generator, `phi` by conjugation with `R(phi)`.
const DGATE_CLOSED: &[Option<ClosedForm>] = &[
    Some(ClosedForm::Generator {
        band: 1,
        generator: gen_dgate,
    }),
    Some(ClosedForm::Conjugation(1.0)),
];

/// Sgate and Squeezed: `r` by its generator, `phi` by conjugation with `R(phi / 2)`.
const SGATE_CLOSED: &[Option<ClosedForm>] = &[
    Some(ClosedForm::Generator {
        band: 2,
        generator: gen_sgate,
    }),
    Some(ClosedForm::Conjugation(0.5)),
];

/// Tables a builder may need.
pub struct Ctx<'a> {
    pub c: usize,
    pub sum: &'a SectorTable,
    pub diff: &'a SectorTable,
    pub sim_sum: &'a g::SectorTable,
    pub sim_diff: &'a g::SectorTable,
    pub vgate: Option<&'a g::vgate::VgateBasis>,
}

/// `build(args, ctx, u, d)`: the matrix into `u`; with `d` (length `nargs * u.len()`), the
/// derivative with respect to real argument `j` into `d[j * u.len()..]`.
pub type Builder = fn(&[f64], &Ctx, &mut [C], Option<&mut [C]>);

/// How the executor runs one operation. Its parameters (names, order, defaults, domains) are
/// the gate table's row of the same name ([`crate::sema::gates`]); an executor-only gate
/// (`Passive2`, a joint gate) has none and takes its arguments from a decomposition.
#[derive(Debug)]
pub struct GateDef {
    /// The gate table's canonical name.
    pub name: &'static str,
    pub form: Form,
    /// Indices of the params that are magnitudes of "active" (energy-adding) gates.
    pub active: &'static [usize],
    pub build: Builder,
    /// A preparation acting on a mode still in the vacuum (`Coherent` = `Dgate` on |0>).
    pub preparation: bool,
    /// Per real parameter, how the reverse pass may differentiate it in closed form (empty
    /// or `None`: from the derivative matrix `build` makes).
    pub closed: &'static [Option<ClosedForm>],
    /// `Some(k)`: `U(.., phi) = R_a(k phi) U(.., 0) R_a(-k phi)` with `phi` the second
    /// parameter, `R_a` an Rgate on the first mode and `U(.., 0)` real: the Dgate (`k = 1`),
    /// the Sgate (`k = 1/2`) and the BSgate (`k = -1`). The executor splits the phase off as
    /// two Rgates (`compile::split_real_phases`), which fold into neighbouring dense gates,
    /// and applies the real gate in real arithmetic (`exec::kernel::dense_real_apply`,
    /// `exec::kernel::sector_apply_real`): half the multiply-adds.
    pub real_phase: Option<f64>,
}

impl Form {
    pub fn data_len(&self, ctx: &Ctx) -> usize {
        match self {
            Form::Dense => ctx.c * ctx.c,
            Form::Diag => ctx.c,
            Form::SectorSum => ctx.sum.data_len,
            Form::SectorDiff | Form::Channel => ctx.diff.data_len,
            // The matrix lives with its kernel (`instance::JointMap`).
            Form::Joint => 0,
        }
    }

    /// The modes in `GateInst::modes` (a joint gate: its first two; all of them are in its
    /// kernel's `instance::JointMap`).
    pub fn modes(&self) -> usize {
        match self {
            Form::SectorSum | Form::SectorDiff | Form::Joint => 2,
            _ => 1,
        }
    }
}

fn split2(d: &mut [C], n: usize) -> (&mut [C], &mut [C]) {
    let (a, b) = d.split_at_mut(n);
    (a, &mut b[..n])
}

fn b_dgate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    match d {
        None => g::dgate::matrix(a[0], a[1], x.c, u),
        Some(d) => {
            let (dr, dp) = split2(d, u.len());
            g::dgate::d_matrix(a[0], a[1], x.c, u, dr, dp)
        }
    }
}

fn b_sgate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    match d {
        None => g::sgate::matrix(a[0], a[1], x.c, u),
        Some(d) => {
            let (dr, dp) = split2(d, u.len());
            g::sgate::d_matrix(a[0], a[1], x.c, u, dr, dp)
        }
    }
}

fn b_rgate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    g::rgate::matrix(a[0], x.c, u);
    if let Some(d) = d {
        g::rgate::d_matrix(a[0], x.c, d);
    }
}

fn b_kgate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    g::kgate::matrix(a[0], x.c, u);
    if let Some(d) = d {
        g::kgate::d_matrix(a[0], x.c, d);
    }
}

fn b_vgate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    if let Some(v) = x.vgate {
        g::vgate::matrix(a[0], v, u);
        if let Some(d) = d {
            g::vgate::d_matrix(a[0], v, d);
        }
    }
}

fn b_bsgate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    match d {
        None => g::bsgate::matrix(a[0], a[1], x.sim_sum, u),
        // The phi slot stays unused: the executor splits phi off as two Rgates
        // (`GateDef::real_phase`), so a BSgate's own phi is a constant.
        Some(d) => g::bsgate::d_matrix_theta(a[0], a[1], x.sim_sum, u, &mut d[..u.len()]),
    }
}

fn b_mzgate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    match d {
        None => g::mzgate::matrix(a[0], a[1], x.sim_sum, u),
        Some(d) => {
            let (di, de) = split2(d, u.len());
            g::mzgate::d_matrix(a[0], a[1], x.sim_sum, u, di, de)
        }
    }
}

fn b_s2gate(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    match d {
        None => g::s2gate::matrix(a[0], a[1], x.sim_diff, u),
        Some(d) => {
            let (dr, dp) = split2(d, u.len());
            g::s2gate::d_matrix(a[0], a[1], x.sim_diff, u, dr, dp)
        }
    }
}

/// LossChannel(T): Kraus operators `K_l = sum_n sqrt(C(n, l)) sqrt(T)^(n-l) sqrt(1-T)^l
/// |n-l><n|` (SF's `lossChannel`), as the superoperator
/// `S[(m, m'), (n, n')] = sum_l K_l[m][n] conj(K_l[m'][n'])` on (ket, bra) of one mode, which
/// conserves `m - m' = n - n'`. All entries are real. `dS/dT` from `dK_l/dT`.
fn b_loss(a: &[f64], x: &Ctx, u: &mut [C], mut d: Option<&mut [C]>) {
    let t = a[0];
    let c = x.c;
    let (st, sr) = (t.max(0.0).sqrt(), (1.0 - t).max(0.0).sqrt());
    // k(n, l) = <n-l|K_l|n> and its T-derivative.
    let binom = |n: usize, l: usize| -> f64 {
        let mut b = 1.0;
        for i in 0..l {
            b = b * (n - i) as f64 / (i + 1) as f64;
        }
        b
    };
    let k = |n: usize, l: usize| binom(n, l).sqrt() * st.powi((n - l) as i32) * sr.powi(l as i32);
    let dk = |n: usize, l: usize| {
        let (p, q) = ((n - l) as i32, l as i32);
        let mut v = 0.0;
        // d/dT sqrt(T)^p = p/2 sqrt(T)^(p-2); d/dT sqrt(1-T)^q = -q/2 sqrt(1-T)^(q-2)
        if p > 0 {
            v += 0.5 * p as f64 * st.powi(p - 2) * sr.powi(q);
        }
        if q > 0 {
            v -= 0.5 * q as f64 * st.powi(p) * sr.powi(q - 2);
        }
        binom(n, l).sqrt() * v
    };
    u.fill(C::new(0.0, 0.0));
    if let Some(d) = d.as_deref_mut() {
        d.fill(C::new(0.0, 0.0));
    }
    let table = x.diff;
    for n in 0..c {
        for np in 0..c {
            for l in 0..=n.min(np) {
                let (m, mp) = (n - l, np - l);
                if let Some(i) = table.index((m, mp), (n, np)) {
                    u[i] += C::new(k(n, l) * k(np, l), 0.0);
                    if let Some(d) = d.as_deref_mut() {
                        d[i] += C::new(dk(n, l) * k(np, l) + k(n, l) * dk(np, l), 0.0);
                    }
                }
            }
        }
    }
}

/// DisplacedSqueezed(r_d, phi_d, r_s, phi_s) on a vacuum mode: the exact amplitudes of
/// `D S|0>` ([`g::displaced_squeezed`]) as the first column of a dense matrix (the mode is
/// in the vacuum, so no other column is ever used; they are zero), and their derivatives.
fn b_displaced_squeezed(a: &[f64], x: &Ctx, u: &mut [C], mut d: Option<&mut [C]>) {
    u.fill(C::new(0.0, 0.0));
    if let Some(d) = d.as_deref_mut() {
        d.fill(C::new(0.0, 0.0));
    }
    g::displaced_squeezed::column([a[0], a[1], a[2], a[3]], x.c, u, d);
}

/// ThermalLossChannel(T, nbar): the superoperator of [`crate::sim::dm::thermal_loss`] (a
/// beamsplitter with a thermal environment mode, traced out) on (ket, bra) of one mode,
/// stored in the `SectorDiff` layout like LossChannel's. Not differentiable: the compiler
/// refuses live arguments ([`check_arguments`]), so no derivative is ever asked for.
fn b_thermal_loss(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    let c = x.c;
    match crate::sim::dm::thermal_loss_superoperator(a[0], a[1], c) {
        Ok(s) => {
            u.fill(C::new(0.0, 0.0));
            for m in 0..c {
                for mp in 0..c {
                    for n in 0..c {
                        for np in 0..c {
                            if let Some(i) = x.diff.index((m, mp), (n, np)) {
                                u[i] = C::new(s[((m * c + mp) * c + n) * c + np], 0.0);
                            }
                        }
                    }
                }
            }
        }
        // A free parameter bound out of range: the state becomes NaN, never a panic.
        Err(_) => u.fill(C::new(f64::NAN, 0.0)),
    }
    if let Some(d) = d {
        d.fill(C::new(0.0, 0.0));
    }
}

/// Compile-time checks of one gate instance's arguments (`ids`, tape nodes in the order of
/// the gate table's parameters; `live`: some depends on a param or input): constant arguments
/// must lie in their parameter's domain (the gate table's, in lowering's words), and
/// ThermalLossChannel, whose builder makes no derivative, takes no live ones.
pub(crate) fn check_arguments(
    def: &GateDef,
    tape: &crate::ir::tape::Tape,
    ids: &[crate::ir::tape::NodeId],
    live: bool,
) -> Result<(), crate::exec::ExecError> {
    use crate::ir::tape::Node;
    if live && def.name == "ThermalLossChannel" {
        return Err(crate::exec::ExecError::Unsupported {
            op: def.name.to_string(),
            why: "its derivatives are not implemented: give it constant arguments (not params \
                  or inputs)"
                .to_string(),
        });
    }
    // Executor-internal gates (Passive2) have no row, hence no domains.
    let Some(spec) = crate::sema::gates::lookup(def.name) else {
        return Ok(());
    };
    for (param, &id) in spec.params.iter().zip(ids) {
        if let Node::Const(b) = tape.node(id) {
            if let Some(why) = param.domain.check_real(param.name, f64::from_bits(b), None) {
                return Err(crate::exec::ExecError::BadArgument {
                    op: def.name.to_string(),
                    why,
                });
            }
        }
    }
    Ok(())
}

/// CKgate(kappa) = exp(i kappa n0 n1): diagonal, stored on the diagonals of the n0 + n1
/// sector blocks (so the two-mode sector kernel applies it).
fn b_ckgate(a: &[f64], x: &Ctx, u: &mut [C], mut d: Option<&mut [C]>) {
    u.fill(C::new(0.0, 0.0));
    if let Some(d) = d.as_deref_mut() {
        d.fill(C::new(0.0, 0.0));
    }
    for n0 in 0..x.c {
        for n1 in 0..x.c {
            if let Some(i) = x.sum.index((n0, n1), (n0, n1)) {
                let k = (n0 * n1) as f64;
                let z = C::from_polar(1.0, a[0] * k);
                u[i] = z;
                if let Some(d) = d.as_deref_mut() {
                    d[i] = C::new(0.0, k) * z;
                }
            }
        }
    }
}

/// A constant passive two-mode gate from its 2x2 mode matrix `W` (eight args: re, im of W00,
/// W01, W10, W11), as Interferometer factors; constants only, so no derivatives are asked for.
fn b_passive2(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    let z = |i: usize| C::new(a[2 * i], a[2 * i + 1]);
    let w = [[z(0), z(1)], [z(2), z(3)]];
    g::passive::matrix(&w, x.sim_sum, u);
    if let Some(d) = d {
        d.fill(C::new(0.0, 0.0));
    }
}

/// Every operation the executor runs.
pub static GATES: &[GateDef] = &[
    GateDef {
        name: "Dgate",
        form: Form::Dense,
        active: &[0],
        build: b_dgate,
        real_phase: Some(1.0),
        preparation: false,
        closed: DGATE_CLOSED,
    },
    GateDef {
        name: "Coherent",
        form: Form::Dense,
        active: &[0],
        build: b_dgate,
        real_phase: None,
        preparation: true,
        closed: DGATE_CLOSED,
    },
    GateDef {
        name: "Sgate",
        form: Form::Dense,
        active: &[0],
        build: b_sgate,
        real_phase: Some(0.5),
        preparation: false,
        closed: SGATE_CLOSED,
    },
    GateDef {
        name: "Squeezed",
        form: Form::Dense,
        active: &[0],
        build: b_sgate,
        real_phase: None,
        preparation: true,
        closed: SGATE_CLOSED,
    },
    GateDef {
        name: "DisplacedSqueezed",
        form: Form::Dense,
        active: &[0, 2],
        build: b_displaced_squeezed,
        real_phase: None,
        preparation: true,
        closed: &[],
    },
    GateDef {
        name: "Rgate",
        form: Form::Diag,
        active: &[],
        build: b_rgate,
        real_phase: None,
        preparation: false,
        closed: &[Some(ClosedForm::Diagonal(|n| n as f64))],
    },
    GateDef {
        name: "Kgate",
        form: Form::Diag,
        active: &[],
        build: b_kgate,
        real_phase: None,
        preparation: false,
        closed: &[Some(ClosedForm::Diagonal(|n| (n * n) as f64))],
    },
    GateDef {
        name: "Vgate",
        form: Form::Dense,
        active: &[],
        build: b_vgate,
        real_phase: None,
        preparation: false,
        closed: &[],
    },
    GateDef {
        name: "BSgate",
        form: Form::SectorSum,
        active: &[],
        build: b_bsgate,
        real_phase: Some(-1.0),
        preparation: false,
        closed: &[
            Some(ClosedForm::Beamsplitter {
                edges: edges_bsgate,
            }),
            // phi: split off as two Rgates (`real_phase`), so never live on the BSgate.
            None,
        ],
    },
    GateDef {
        name: "MZgate",
        form: Form::SectorSum,
        active: &[],
        build: b_mzgate,
        real_phase: None,
        preparation: false,
        closed: &[],
    },
    GateDef {
        name: "S2gate",
        form: Form::SectorDiff,
        active: &[0],
        build: b_s2gate,
        real_phase: None,
        preparation: false,
        closed: &[],
    },
    GateDef {
        name: "CKgate",
        form: Form::SectorSum,
        active: &[],
        build: b_ckgate,
        real_phase: None,
        preparation: false,
        closed: &[],
    },
    GateDef {
        name: "Passive2",
        form: Form::SectorSum,
        active: &[],
        build: b_passive2,
        real_phase: None,
        preparation: false,
        closed: &[],
    },
    GateDef {
        name: "ThermalLossChannel",
        form: Form::Channel,
        active: &[],
        build: b_thermal_loss,
        real_phase: None,
        preparation: false,
        closed: &[],
    },
    GateDef {
        name: "LossChannel",
        form: Form::Channel,
        active: &[],
        build: b_loss,
        real_phase: None,
        preparation: false,
        closed: &[],
    },
];

pub fn lookup(name: &str) -> Option<&'static GateDef> {
    GATES.iter().find(|d| d.name == name)
}
