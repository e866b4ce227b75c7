//! The differentiable executor: a `Program` compiled into a `Circuit` with a forward pass over
//! kept intermediate states and an adjoint reverse pass for exact parameter gradients.
//!
//! ```text
//! let mut c = Circuit::compile(&program, &CompileOptions::default())?;
//! c.bind_params(&theta)?;                  // builds every input-independent gate matrix once
//! c.eval(&x, &mut out)?;                   // builds only the input-dependent ones
//! c.eval_vjp(&x, &cot, &mut out, &mut d_theta, None)?; // out and d(cot . out)/d theta (+=)
//! c.jacobian(&x, &mut out, &mut jac, None)?;           // full d out / d theta
//! c.eval_batch(&xs, &mut outs)?;           // B inputs sharing the bound work
//! ```
//!
//! How it works. Gate arguments and outputs are nodes of one scalar [`Tape`](crate::ir::tape::Tape); nodes that depend
//! only on params and free parameters are evaluated at [`Circuit::bind_params`], those that
//! depend on inputs at each evaluation, output nodes (over expectation values) after the
//! circuit. The circuit is a list of linear kernels (see [`kernel`]); the forward pass keeps
//! every intermediate state, because truncated gates are not unitary and states cannot be
//! un-computed with `U^dagger`. The reverse pass seeds the state cotangent from the
//! observables ([`observe`]), walks the kernels backwards (`g_in = A^H g_out`), turns
//! `Re <g_out, dA psi_in>` into derivatives of each gate's real arguments and pushes those
//! through the tape into params and inputs. Density matrices (used when the program has a
//! loss channel, or on request) run through the same kernels (`U` on the ket axes, `conj(U)`
//! on the bra axes; a gate's derivative is taken once, on the ket side, by Hermitian
//! symmetry), and the gates before the first channel run on the ket, whose projector is
//! formed once (the pure head, `circuit::Dims`). All buffers are allocated at compile time.
//!
//! Work saved without changing results beyond rounding: bound diagonal gates (Rgate, Kgate)
//! are folded into an adjacent bound dense gate at bind time (`instance::Fusion`, `fuse`); the leading
//! one-mode gates of a pure circuit act on a product state and run on per-mode vectors
//! (`circuit::Prefix`); gates that are real once their phase is split off (Dgate, Sgate,
//! BSgate: `gates::GateDef::real_phase`) run in real arithmetic with the phase as Rgates,
//! and identical input gates (a re-uploaded encoding) share one matrix; dense kernels are
//! GEMMs on the simulator's shared kernels (`sim::kernel`, `sim::kernel_real`: correctly
//! rounded fused multiply-adds in a fixed order, so results do not depend on the CPU);
//! constant gate arguments get no derivative contraction; arguments
//! with a closed-form derivative (Dgate and Sgate through their generators, phases by
//! conjugation, fused Rgate/Kgate factors, the BSgate angle) are
//! differentiated from a few row dot products of the kept states and cotangents, without a
//! derivative matrix or weights pass ([`closed`]); [`Circuit::eval_for_vjp`] +
//! [`Circuit::vjp`] differentiate a loss of the outputs with one forward pass. [`mod@bench`]
//! times the three figures of `cvc bench`.

pub mod adjoint;
pub mod batch;
pub mod bench;
pub mod build;
pub mod circuit;
pub mod closed;
pub mod compile;
pub mod decompose;
pub mod exact;
pub mod forward;
pub mod fuse;
pub mod gates;
pub mod init_state;
pub mod instance;
pub mod kernel;
pub mod moments;
pub mod norm_lint;
pub mod observe;
pub(crate) mod phase_runs;
pub mod run;
pub mod shots;

pub use circuit::{Circuit, ModeStats, OutputInfo};
pub use compile::CompileOptions;
pub use exact::Operators;

use crate::ir::tape::TapeError;

/// Errors compiling or evaluating a circuit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExecError {
    #[error("operation {op} is not supported by the executor: {why}")]
    Unsupported { op: String, why: String },
    #[error("{op}: {why}")]
    BadArgument { op: String, why: String },
    /// A gate argument known only at run time (it depends on an input or param) took a value
    /// outside its parameter's domain; the words are the compile-time check's (E0233), `span`
    /// is the operation's statement.
    #[error("{op}: {why}")]
    OutOfDomain {
        op: String,
        why: String,
        span: crate::source::Span,
    },
    #[error(transparent)]
    Tape(#[from] TapeError),
    #[error("no cutoff: the program has no `target fock (cutoff_dim=N)` and none was given")]
    NoCutoff,
    #[error("cutoff must be at least 1")]
    BadCutoff,
    #[error("{what}: needs {bytes} bytes, more than the limit of {limit} bytes")]
    TooLarge {
        what: &'static str,
        bytes: u128,
        limit: u128,
    },
    #[error("expected {expected} {what}, got {got}")]
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("parameters are not bound: call bind_params first")]
    Unbound,
    #[error(
        "no forward pass to differentiate since the last bind_params: call eval_for_vjp first"
    )]
    NoForward,
}
