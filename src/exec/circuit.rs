//! The compiled circuit: [`Circuit`], what each compile pass fixed in it and the buffers its
//! evaluations write, and its read-only accessors.

use crate::exec::closed::ClosedPlan;
use crate::exec::instance::{GateInst, KernelInst, PrepKind, Tables};
use crate::exec::kernel::Geometry;
use crate::exec::observe::Observables;
use crate::exec::phase_runs::PhaseRuns;
use crate::exec::ExecError;
use crate::ir::tape::{NodeId, Tape};
use num_complex::Complex64 as C;

/// One output of the program, as a slice of the flat output vector.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputInfo {
    pub name: String,
    pub shape: Vec<usize>,
    pub offset: usize,
    pub len: usize,
}

/// Per-mode summary of the final state (unnormalised, hbar = 2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeStats {
    pub x: f64,
    pub p: f64,
    pub n: f64,
    pub var_x: f64,
    pub var_p: f64,
}

/// A compiled, differentiable circuit. See the module docs of [`crate::exec`]. Each field
/// group is fixed by the compile pass named on it (see [`crate::exec::compile`]); only
/// `Workspace` and `Status` change after compiling.
pub struct Circuit {
    /// `start`: sizes and the state's geometry.
    pub(super) dims: Dims,
    /// `add_outputs`, `signature`: params, inputs and outputs as the caller sees them.
    pub(super) signature: Signature,
    /// `expand`, `add_outputs`: gate arguments and outputs as nodes of one tape.
    pub(super) tape: Tape,
    /// `schedule`: the tape's nodes by what they wait for.
    pub(super) schedules: Schedules,
    /// `expand`, `fuse`, `closed_forms`, `share_inputs`: the gate instances.
    pub(super) gates: Vec<GateInst>,
    /// `share_inputs`: the gates rebuilt per evaluation.
    pub(super) inputs: InputGates,
    /// `layout`: the linear maps of the forward pass in order, and the sector tables and
    /// offsets they use.
    pub(super) kernels: Vec<KernelInst>,
    pub(super) tables: Tables,
    /// `prefix`: the initial state, and the product-state prefix: the leading one-mode
    /// kernels of a pure circuit act on a product state `v_0 ⊗ ... ⊗ v_{M-1}`, so they run on
    /// the `c`-vectors `v_k` (`c^2` work instead of `c^(M+1)`), and the full state is formed
    /// once after them (`states[prefix]`); the kept states `states[..prefix]` are not written.
    pub(super) init: Vec<C>,
    pub(super) prefix: Prefix,
    /// `prepare`: what `bind_params` prepares per kernel.
    pub(super) prepared: Prepared,
    /// `closed_forms`: the closed-form derivative plans and their buffers.
    pub(super) closed: ClosedForms,
    /// `allocate`: the observables of the final state, and the evaluations' buffers.
    pub(super) obs: Observables,
    pub(super) work: Workspace,
    pub(super) status: Status,
}

/// Sizes and geometry of the state.
pub(crate) struct Dims {
    pub(super) modes: usize,
    pub(super) cutoff: usize,
    /// The state is a density matrix.
    pub(super) mixed: bool,
    pub(super) geom: Geometry,
    /// The pure head of a density-matrix circuit: its first `head` kernels come before every
    /// channel and act on a ket `psi` (geometry `ket_geom`, `M` axes; a unitary on a pure
    /// state keeps it pure, so `U psi psi^H U^H` is `(U psi)(U psi)^H` at `1/c^M` of the
    /// cost); `rho = psi psi^H` is formed once, as the input of kernel `head`. `0` for pure
    /// circuits and for density matrices that start mixed or have no channel.
    pub(super) head: usize,
    pub(super) ket_geom: Geometry,
}

/// Params, inputs and outputs as the caller sees them.
pub(crate) struct Signature {
    pub(super) n_params: usize,
    pub(super) n_inputs: usize,
    pub(super) outputs: Vec<OutputInfo>,
    /// The tape node of each entry of the flat output vector.
    pub(super) out_nodes: Vec<NodeId>,
    pub(super) param_names: Vec<String>,
    /// Per flat param: it feeds an active gate's magnitude.
    pub(super) active: Vec<bool>,
}

/// The tape's nodes by what they wait for, each list in evaluation order.
#[derive(Default)]
pub(crate) struct Schedules {
    /// Nodes of params and free parameters only: evaluated at `bind_params`.
    pub(super) bind: Vec<NodeId>,
    /// Nodes that depend on an input: evaluated per evaluation.
    pub(super) input: Vec<NodeId>,
    /// Nodes over observables: evaluated after the circuit.
    pub(super) outputs: Vec<NodeId>,
    /// Every node not over observables: the reverse pass into params and inputs.
    pub(super) rest: Vec<NodeId>,
}

/// The input-dependent gates.
pub(crate) struct InputGates {
    pub(super) gates: Vec<usize>,
    /// The input gates whose matrices `prepare_input` builds (the others share one of these).
    pub(super) builds: Vec<usize>,
    /// Some input-dependent gate depends on a param too, so parameter gradients need its
    /// derivative matrices (otherwise they only serve input gradients).
    pub(super) need_params: bool,
}

/// Prepared data of the bound kernels after the prefix, made by `bind_params`: the
/// transposes, conjugates and `J` copies of a bound matrix are the same at every evaluation.
pub(crate) struct Prepared {
    /// Forward then adjoint for dense kernels ([`crate::exec::kernel::dense_prepare`] or
    /// [`crate::exec::kernel::dense_real_prepare`]), transposed blocks or real columns for
    /// sector kernels.
    pub(super) data: Vec<C>,
    /// Per kernel, the offset of its prepared data in `data` (`usize::MAX`: none).
    pub(super) at: Vec<usize>,
    /// Per kernel: what its prepared data holds.
    pub(super) kind: Vec<PrepKind>,
    /// Per gate: `bind_params` composes its fused matrix (see `fuse::compose_fused`).
    pub(super) fused_matrix: Vec<bool>,
    /// The runs of constant diagonal kernels on the density matrix, one pass each.
    pub(super) runs: PhaseRuns,
}

/// Closed-form derivative plans ([`crate::exec::closed`]) and their buffers.
pub(crate) struct ClosedForms {
    pub(super) plans: Vec<ClosedPlan>,
    /// The plans' coefficients, made with the gates' matrices.
    pub(super) coefs: Vec<C>,
    /// Scratch of the coefficients.
    pub(super) scratch: Vec<C>,
    /// The group weights of one kernel.
    pub(super) weights: Vec<C>,
}

/// The buffers the evaluations write (all sized at compile time).
pub(crate) struct Workspace {
    /// Every gate's matrix data, then its derivative matrices (`GateInst::u`, `GateInst::d`).
    pub(super) mats: Vec<C>,
    /// Tape node values and their adjoints.
    pub(super) values: Vec<f64>,
    pub(super) adj: Vec<f64>,
    /// The bound params, free parameters and the current input.
    pub(super) params: Vec<f64>,
    pub(super) free: Vec<f64>,
    pub(super) input: Vec<f64>,
    /// The initial state and every kernel's output, one after another.
    pub(super) states: Vec<C>,
    /// The state cotangent after the kernel the reverse pass is at, and before it.
    pub(super) cot_out: Vec<C>,
    pub(super) cot_in: Vec<C>,
    /// One kernel's derivative weights (`W`, see [`crate::exec::kernel`]).
    pub(super) weights: Vec<C>,
    /// Observable values of the final state and their adjoints.
    pub(super) obs_vals: Vec<f64>,
    pub(super) obs_adj: Vec<f64>,
    /// The one-hot output cotangent of `jacobian`.
    pub(super) jacobian_cot: Vec<f64>,
    /// Scratch of the kernels ([`crate::exec::kernel::dense_scratch_len`]).
    pub(super) scratch: Vec<C>,
    /// The ket at the end of the pure head (`Dims::head`), whose projector is `states[head]`.
    pub(super) head_ket: Vec<C>,
}

/// What the buffers hold now.
#[derive(Default)]
pub(crate) struct Status {
    /// The params are bound.
    pub(super) bound: bool,
    /// Input-dependent gates currently hold derivative matrices for `input`.
    pub(super) input_derivs: bool,
    /// The kept states and tape values are those of a forward pass after the last
    /// `bind_params` that [`Circuit::vjp`] can run the reverse pass on.
    pub(super) vjp_ready: bool,
}

/// Buffers of the product-state prefix (see [`Circuit`]).
pub(crate) struct Prefix {
    /// Number of leading kernels run per mode (0: none).
    pub(super) len: usize,
    /// One-axis geometry of a mode vector.
    pub(super) geom: Geometry,
    /// Initial mode kets, `modes * c`.
    pub(super) init: Vec<C>,
    /// Current mode vectors `v_k` (forward), `modes * c`.
    pub(super) vectors: Vec<C>,
    /// Input vector of each prefix kernel (kept for the weights), `len * c`.
    pub(super) kept: Vec<C>,
    /// Leading prefix kernels that do not depend on the input: `bind_params` runs them once
    /// (their kept vectors stay), leaving the mode vectors `fixed_vectors` the forward starts from.
    pub(super) fixed: usize,
    pub(super) fixed_vectors: Vec<C>,
    /// Mode cotangents `g_k` (reverse), `modes * c`, and a scratch vector of `c`.
    pub(super) cots: Vec<C>,
    pub(super) scratch: Vec<C>,
}

impl Circuit {
    pub fn modes(&self) -> usize {
        self.dims.modes
    }
    pub fn cutoff(&self) -> usize {
        self.dims.cutoff
    }
    /// True when the state is a density matrix.
    pub fn is_mixed(&self) -> bool {
        self.dims.mixed
    }
    pub fn param_count(&self) -> usize {
        self.signature.n_params
    }
    pub fn input_count(&self) -> usize {
        self.signature.n_inputs
    }
    /// Length of the flat output vector.
    pub fn output_len(&self) -> usize {
        self.signature.out_nodes.len()
    }
    pub fn outputs(&self) -> &[OutputInfo] {
        &self.signature.outputs
    }
    /// Names of free `{parameters}`, in the order [`Circuit::set_free`] takes them.
    pub fn free_names(&self) -> &[String] {
        &self.tape.free_names
    }
    /// Flat parameter names (`name[i]` for arrays).
    pub fn param_names(&self) -> &[String] {
        &self.signature.param_names
    }
    /// The scalar tape (for inspection).
    pub fn tape(&self) -> &Tape {
        &self.tape
    }

    /// `mask[i]` is true when flat param `i` feeds the magnitude of an active gate (Dgate r,
    /// Sgate r, S2gate r and their preparations): the parameters of the paper's L2 penalty.
    pub fn active_param_mask(&self) -> &[bool] {
        &self.signature.active
    }

    /// Sets free `{parameters}` (unbinds: call [`Circuit::bind_params`] again).
    pub fn set_free(&mut self, values: &[f64]) -> Result<(), ExecError> {
        check_len("free parameter values", self.work.free.len(), values.len())?;
        self.work.free.copy_from_slice(values);
        self.status.bound = false;
        Ok(())
    }
}

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ExecError> {
    if expected != got {
        return Err(ExecError::Length {
            what,
            expected,
            got,
        });
    }
    Ok(())
}
