//! What compiling makes of a program's ops: gate instances (a catalogue entry, modes,
//! argument nodes, matrix storage, fusion and derivative plans), the kernels that apply them
//! and the sector tables they share.

use crate::exec::gates::{Ctx, GateDef};
use crate::exec::kernel::{SectorOffsets, SectorTable};
use crate::exec::ExecError;
use crate::ir::tape::{Node, NodeId, Tape};
use crate::sema::gates::{Domain, ParamSpec};
use crate::sim::gates as simg;
use crate::source::Span;
use num_complex::Complex64 as C;

/// One gate instance: its catalogue entry, modes, argument nodes and matrix storage.
#[derive(Clone, Debug)]
pub(crate) struct GateInst {
    pub def: &'static GateDef,
    pub modes: [usize; 2],
    pub args: Vec<NodeId>,
    /// Some argument depends on an input: rebuilt on every evaluation.
    pub input_dep: bool,
    /// Some argument depends on a param or input: derivatives are needed.
    pub need_grad: bool,
    /// Some argument depends on a param: parameter gradients flow through this gate.
    pub param_dep: bool,
    /// Offset and length of the matrix in `mats`; derivatives follow at `d`, one per arg.
    pub u: usize,
    pub len: usize,
    pub d: usize,
    /// A dense gate fused at bind time from bound components (see [`Fusion`]); its `args` are
    /// the base's, then each left diagonal's, then each right diagonal's.
    pub fuse: Option<Fusion>,
    /// Per arg: it depends on a param or input (a constant arg's derivative is never used, so
    /// the reverse pass skips its contraction).
    pub live: Vec<bool>,
    /// Per arg: live and differentiated through its derivative matrix and a weights pass
    /// (the live args without a closed form, see `closed`).
    pub by_matrix: Vec<bool>,
    /// Build the derivative matrices (some arg is `by_matrix`, here or in the fused gate a
    /// component belongs to).
    pub build_derivs: bool,
    /// The closed-form derivatives of the other live args: an index into `ClosedForms::plans` (`circuit.rs`).
    pub closed: Option<usize>,
    /// The live args whose parameter has a domain beyond its kind (the gate table's
    /// `ParamSpec::domain`, e.g. LossChannel's `T` in [0, 1]): index in `args` and parameter.
    /// Constant args were checked at compile time; these are checked whenever their values
    /// are made ([`check_domains`]).
    pub domains: Vec<(usize, &'static ParamSpec)>,
    /// The statement the gate comes from (for run-time errors).
    pub span: Span,
}

/// `U = diag(prod left) A diag(prod right)`: bound diagonal gates (Rgate, Kgate) merged into
/// an adjacent bound dense gate `A` on the same mode (only gates on other modes, which
/// commute with them, lie between), so they cost no pass over the state. Derivatives:
/// `dU/d(arg of A) = L dA R`, `dU/d(arg of D_t) = (dD_t prod_{s != t} D_s) A R` (or on the
/// right), exact products of the components' own matrices and derivatives.
#[derive(Clone, Debug)]
pub(crate) struct Fusion {
    pub base: usize,
    pub left: Vec<usize>,
    pub right: Vec<usize>,
}

#[derive(Clone, Copy, Debug)]
pub(crate) enum KShape {
    /// `real`: the gate's matrix data is a real core (`GateDef::real_phase` at phase 0,
    /// not fused), applied in real arithmetic.
    Dense {
        s: usize,
        real: bool,
    },
    Diag {
        s: usize,
    },
    Sector {
        offs: usize,
        diff: bool,
    },
    /// `Tables::joint[map]`: a dense matrix on several axes.
    Joint {
        map: usize,
    },
}

/// A joint gate's kernel: the axes it acts on (first the most significant digit) and its
/// matrix, `Tables::joint_mats[mat]` (a constant one) or, for `None`, the gate's own in the
/// workspace (a parametrised CXgate or CZgate, `exec::exact`).
#[derive(Clone, Debug)]
pub(crate) struct JointMap {
    pub axes: Vec<usize>,
    pub mat: Option<usize>,
}

/// One linear map of the forward pass: gate `gate`'s matrix (or its conjugate) on some axes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct KernelInst {
    pub gate: usize,
    pub shape: KShape,
    pub conj: bool,
}

pub(crate) struct Tables {
    pub sum: SectorTable,
    pub diff: SectorTable,
    pub sim_sum: simg::SectorTable,
    pub sim_diff: simg::SectorTable,
    pub vgate: Option<simg::vgate::VgateBasis>,
    pub offsets: Vec<SectorOffsets>,
    /// The joint gates' kernels and matrices (exact multi-mode operators).
    pub joint: Vec<JointMap>,
    pub joint_mats: Vec<Vec<C>>,
}

impl Tables {
    /// Joint kernel `map`'s axes and matrix, `own` being its gate's matrix data.
    pub fn joint_kernel<'a>(&'a self, map: usize, own: &'a [C]) -> (&'a [usize], &'a [C]) {
        let j = &self.joint[map];
        (&j.axes, j.mat.map_or(own, |i| &self.joint_mats[i][..]))
    }

    pub fn ctx(&self, c: usize) -> Ctx<'_> {
        Ctx {
            c,
            sum: &self.sim_sum,
            diff: &self.sim_diff,
            vgate: self.vgate.as_ref(),
        }
    }
}

/// What a kernel's prepared data (`Prepared::data`, `circuit.rs`) holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum PrepKind {
    /// The complex matrices of `dense_prepare` or the transposed blocks of `sector_transpose`
    /// (or nothing, for kernels without prepared data).
    Plain,
    /// A real sector gate's padded real columns ([`crate::exec::kernel::sector_real_prepare`]).
    SectorReal,
    /// A dense gate `diag(l) A diag(r)` with a real core `A`: forward then adjoint
    /// [`crate::exec::kernel::dense_real_prepare`]; `left` / `right`: `l` / `r` are not 1
    /// (fused Rgates or Kgates on that side).
    DenseReal { left: bool, right: bool },
    /// A `LossChannel` on a density matrix: its triangular coefficients
    /// ([`crate::exec::kernel::loss_prepare`]).
    Loss,
}

/// Gate `g` has a real core at phase 0 (`GateDef::real_phase`; `split_real_phases` splits
/// other phases off), so its matrix data is real.
pub(crate) fn real_core(tape: &Tape, g: &GateInst) -> bool {
    g.def.real_phase.is_some() && g.args.get(1).map(|&a| tape.node(a)) == Some(Node::Const(0))
}

/// The live args of `def` (in the gate table's parameter order, `live[i]`: arg `i` depends on
/// a param or input) whose parameter has a domain to check at run time.
pub(crate) fn live_domains(def: &GateDef, live: &[bool]) -> Vec<(usize, &'static ParamSpec)> {
    // Executor-internal gates (Passive2, the exact joint operators) have no row.
    let Some(spec) = crate::sema::gates::lookup(def.name) else {
        return Vec::new();
    };
    spec.params
        .iter()
        .zip(live)
        .enumerate()
        .filter(|(_, (p, &l))| l && p.domain != Domain::Any)
        .map(|(i, (p, _))| (i, p))
        .collect()
}

/// Refuses gate `g` when a live argument's current value lies outside its parameter's domain,
/// in the words of the compile-time check (E0233): a param or input that takes a value a
/// constant could not (`LossChannel(x)` with `x = 2`) is an error, never a state with a norm
/// above one. NaN is outside every interval.
pub(crate) fn check_domains(g: &GateInst, values: &[f64], cutoff: usize) -> Result<(), ExecError> {
    for &(i, p) in &g.domains {
        let x = values[g.args[i] as usize];
        if let Some(why) = p.domain.check_real(p.name, x, Some(cutoff)) {
            return Err(ExecError::OutOfDomain {
                op: g.def.name.to_string(),
                why,
                span: g.span,
            });
        }
    }
    Ok(())
}

/// Builds gate `g`'s matrix (and derivatives) from the current node values.
pub(crate) fn build_gate(g: &GateInst, values: &[f64], ctx: &Ctx, mats: &mut [C], derivs: bool) {
    let mut a = [0.0f64; 8];
    for (x, &id) in a.iter_mut().zip(&g.args) {
        *x = values[id as usize];
    }
    let (head, tail) = mats.split_at_mut(g.d);
    let u = &mut head[g.u..g.u + g.len];
    let d = if derivs {
        Some(&mut tail[..g.len * g.args.len()])
    } else {
        None
    };
    (g.def.build)(&a[..g.args.len()], ctx, u, d);
}
