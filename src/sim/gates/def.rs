//! The shape of a primitive operation's numeric facts, [`GateDef`]: its matrix form, active
//! parameters, closed forms of its derivative and its matrix-and-derivative builder, with the
//! context ([`Ctx`]) builders read. Each primitive's file defines one `pub const GateDef`;
//! [`super::catalogue`] registers them.

use super::vgate_basis::VgateBasis;
use super::SectorTable;
use num_complex::Complex64 as C;

/// How a gate's matrix is stored and applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// One-mode `c x c` matrix, row-major.
    Dense,
    /// One-mode diagonal.
    Diag,
    /// Two-mode, conserving `n0 + n1` (a [`SectorTable`] of kind `Sum`).
    SectorSum,
    /// Two-mode, conserving `n0 - n1` (kind `Diff`).
    SectorDiff,
    /// One-mode channel on a density matrix: the superoperator on (ket axis, bra axis),
    /// conserving `n_ket - n_bra` (so a `SectorDiff` table). Executor only.
    Channel,
    /// A constant dense `c^k x c^k` matrix on `k` modes, stored with its kernel. Executor
    /// only.
    Joint,
}

impl Form {
    /// The modes a gate of this form names (a joint gate: its first two).
    pub fn modes(&self) -> usize {
        match self {
            Form::SectorSum | Form::SectorDiff | Form::Joint => 2,
            _ => 1,
        }
    }
}

/// `generator(args, c, u, up, down, ext)`: for [`ClosedForm::Generator`], the two bands of
/// `G` (`up[n] = G[n + b, n]`, `down[n] = G[n - b, n]`, `n < c`) and the `b` columns of the
/// untruncated matrix just past the cutoff, `ext[k c + m] = U[m, c + k]`, from the truncated
/// matrix `u`.
pub type GeneratorFn = fn(&[f64], usize, &[C], &mut [C], &mut [C], &mut [C]);

/// `edges(args, table, u, ext)`: for [`ClosedForm::Beamsplitter`].
pub type EdgeFn = fn(&[f64], &SectorTable, &[C], &mut [C]);

/// A closed form of `dU/dtheta` that the executor's reverse pass evaluates from the kept
/// states and cotangents and a few numbers made at bind time, instead of from a derivative
/// matrix.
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
    /// truncated product misses ([`super::bsgate::edge_columns`]).
    Beamsplitter { edges: EdgeFn },
}

/// The tables a builder may read, made once per cutoff by its caller.
pub struct Ctx<'a> {
    pub c: usize,
    pub sum: &'a SectorTable,
    pub diff: &'a SectorTable,
    /// Present when some gate with [`GateDef::vgate_basis`] is built.
    pub vgate: Option<&'a VgateBasis>,
}

/// `build(args, ctx, u, d)`: the matrix into `u` (its form's length at `ctx.c`); with `d`
/// (length `args.len() * u.len()`), the derivative with respect to real argument `j` into
/// `d[j * u.len()..]`, every slot written.
pub type Builder = fn(&[f64], &Ctx, &mut [C], Option<&mut [C]>);

/// Every numeric fact of one operation. Its parameters (names, order, defaults, domains) are
/// the gate table's row of the same name ([`crate::sema::gates`]); an internal gate
/// (`Passive2`, the executor's joint gates) has no row and takes its arguments from a
/// decomposition.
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
    /// Per real parameter, how the executor's reverse pass may differentiate it in closed
    /// form (empty or `None`: from the derivative matrix `build` makes).
    pub closed: &'static [Option<ClosedForm>],
    /// `Some(k)`: `U(.., phi) = R_a(k phi) U(.., 0) R_a(-k phi)` with `phi` the second
    /// parameter, `R_a` an Rgate on the first mode and `U(.., 0)` real: the Dgate (`k = 1`),
    /// the Sgate (`k = 1/2`) and the BSgate (`k = -1`). The executor splits the phase off as
    /// two Rgates, which fold into neighbouring dense gates, and applies the real gate in
    /// real arithmetic: half the multiply-adds.
    pub real_phase: Option<f64>,
    /// `build` makes derivatives (`false`: the executor refuses live arguments).
    pub derivatives: bool,
    /// `build` reads [`Ctx::vgate`].
    pub vgate_basis: bool,
}

impl GateDef {
    /// A gate with the defaults of the fields most gates share: not a preparation, no
    /// active parameter, no closed form, no real core, derivatives built, no Vgate basis.
    pub const fn new(name: &'static str, form: Form, build: Builder) -> GateDef {
        GateDef {
            name,
            form,
            active: &[],
            build,
            preparation: false,
            closed: &[],
            real_phase: None,
            derivatives: true,
            vgate_basis: false,
        }
    }
}

/// The body of a builder for two real arguments: `matrix(u)` alone, or `d_matrix(u, d_0,
/// d_1)` with the two derivative slots of `d`.
pub(crate) fn build_two(
    u: &mut [C],
    d: Option<&mut [C]>,
    matrix: impl FnOnce(&mut [C]),
    d_matrix: impl FnOnce(&mut [C], &mut [C], &mut [C]),
) {
    match d {
        None => matrix(u),
        Some(d) => {
            let (d0, rest) = d.split_at_mut(u.len());
            let d1 = &mut rest[..u.len()];
            d_matrix(u, d0, d1)
        }
    }
}
