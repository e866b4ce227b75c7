//! The truncated-Fock simulator: states, exact gate matrices with derivatives, structured
//! application (and its adjoint), observables and their state gradients.
//!
//! # Conventions
//! Strawberry Fields 0.23 exactly: hbar = 2, `a|n> = sqrt(n)|n-1>`, no renormalisation (a
//! truncated circuit is `psi_out = P U_N P ... P U_1 P psi_in`, losing norm), gate argument
//! order as SF (each gate file documents its convention and recurrence).
//!
//! # API (stable; the differentiable executor builds on it)
//! * [`state`]: [`Ket`] (`modes`, `cutoff`, `amps` row-major with mode 0 slowest) and
//!   [`DensityMatrix`] (`data[i * c^M + j]`, a tensor of 2M axes). Constructors check the size
//!   against a byte limit ([`state::checked_len`], [`state::DEFAULT_MAX_BYTES`]) and return
//!   [`SimError::TooLarge`] before allocating.
//! * [`gates`]: per gate `matrix(params.., cutoff | table | basis, out)` into caller-owned
//!   buffers and `d_matrix(params.., u, d_p0, d_p1..)` (U and dU/dparam for every real
//!   parameter). Storage by structure: diagonal (`cutoff` entries: Rgate, Kgate), dense
//!   one-mode (`cutoff^2` row-major: Dgate, Sgate, Vgate), sector data over a
//!   [`gates::SectorTable`] (BSgate, MZgate, CKgate: n0+n1 sectors; S2gate: n0-n1 sectors),
//!   never a dense D^4 tensor. Each primitive's file also holds its `pub const`
//!   [`gates::def::GateDef`] (form, active parameters, closed-form derivatives, builder),
//!   registered in [`gates::catalogue`], which both this simulator and the executor run.
//! * [`apply`]: [`apply::apply_diag`], [`apply::apply_1mode`] (dense along an axis),
//!   [`apply::apply_2mode`] (by sector), each with [`apply::Which`] = `U`, `Adjoint` (U^H, the
//!   reverse pass: `g_in = U^H g_out` even though a truncated U is not unitary) or `Conj`
//!   (conj(U), the right factor of `U rho U^H`). Parameter gradients:
//!   `dL/dt = 2 Re <g_out, dU psi_in>` = `2 * re_dot(dU, C)` with `C` from
//!   [`apply::contract_diag`] / [`apply::contract_1mode`] / [`apply::contract_2mode`]
//!   (compute C once per op, dot it with each parameter's dU). A reusable
//!   [`apply::Workspace`] holds all scratch: nothing allocates per application.
//! * [`observe`]: [`observe::expectation`] / [`observe::expectation_dm`] of an IR
//!   [`Observable`](crate::ir::program::Observable) (mean/var of X, P, x_phi, n; Norm),
//!   [`observe::mode_stats`], Fock probabilities, and the state gradients
//!   [`observe::grad_expectation`] (`g = dL/dpsi^* = O psi` for a mean) /
//!   [`observe::grad_expectation_dm`].
//! * [`gates::gate`]: [`Gate`] (a registered primitive with numeric arguments, its
//!   [`Structure`]) and [`Prep`] (pure one-mode preparation), built from the gate table's
//!   rows.
//! * [`run`]: [`run::Simulator`] (owns sector tables, Vgate
//!   eigenbasis, matrix and derivative buffers, workspace: `matrix`, `d_matrix`,
//!   `apply_matrix`, `apply`), and [`run::run_ops`] for a resolved op list
//!   ([`run::OpSpec`]: name, numeric params, modes).
//!
//! * [`gates::composite`]: Xgate, Zgate, Pgate, CXgate, CZgate, Fouriergate as SF 0.23
//!   decomposes them, written once over [`gates::composite::Arith`] so that the executor
//!   builds the same decomposition on its tape; here each step carries `dparams` (forward-mode
//!   derivatives to the composite's parameter);
//!   [`gates::interferometer`]: Interferometer(U) into passive two-mode factors (SF's
//!   Clements mesh for three or more modes); [`gates::gaussian_transform`]:
//!   GaussianTransform(S) by SF's Bloch-Messiah decomposition.
//! * [`dm`]: the mixed state: `apply_gate` (U rho U^H, or the adjoint map U^H G U),
//!   `loss` / `d_loss` / `loss_adjoint` (LossChannel), `thermal_loss`, preparations that
//!   replace a mode (`prepare_mode_dm`, Thermal, Catstate, Ket, DensityMatrix), and
//!   `run_dm` for op lists with array arguments ([`dm::SimOp`]).
//! * [`sample`]: seeded finite-shot homodyne sampling ([`sample::HomodyneSampler`]).
//! * [`kernel`]: the dense complex kernel (AVX2+FMA when the CPU has it).
//! * [`gaussian`]: the Gaussian(V, r) preparation as SF's Williamson decomposition (density
//!   matrix runner here; the differentiable executor compiles the same decomposition into
//!   its initial state and constant gates, `exec::compile`).
//!
//! Not implemented: derivatives of ThermalLossChannel.
//!
//! Gradient convention everywhere: for a real loss L, `g = dL/dpsi^*` with
//! `dL = 2 Re <g, dpsi>`.

pub mod apply;
pub mod dm;
pub mod gates;
pub mod gaussian;
pub mod kernel;
pub mod kernel_real;
pub mod linalg;
pub mod observe;
pub mod run;
pub mod sample;
pub mod simd;
pub mod state;

pub use gates::gate::{Gate, Prep, Structure};
pub use run::{prepare_mode, run_ops, OpSpec, Simulator};
pub use state::{DensityMatrix, Ket};

/// Errors of the simulator (user-reachable: sizes, modes, unsupported ops).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error(
        "state of {axes} axes at cutoff {cutoff} exceeds the memory limit of {max_bytes} bytes"
    )]
    TooLarge {
        axes: usize,
        cutoff: usize,
        max_bytes: usize,
    },
    #[error("cutoff must be at least 1, got {0}")]
    BadCutoff(usize),
    #[error("mode {mode} out of range for a {modes}-mode state")]
    BadMode { mode: usize, modes: usize },
    #[error("{0}")]
    BadOp(String),
    #[error("operation `{0}` is not supported by the simulator")]
    Unsupported(String),
    #[error("{0}")]
    Shape(String),
}
