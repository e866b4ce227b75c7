//! Closed-form gate derivatives of the reverse pass: `Re <g_out, dU/dtheta psi_in>` as a few
//! dot products of rows of the kept states and cotangents ("pair weights"), with coefficients
//! made when the gate is built, instead of a full weights pass and a derivative matrix.
//!
//! A kernel applies `U = L A R` on one axis (`L`, `R`: the unimodular diagonal gates fused into
//! the dense gate `A`, see `compile::Fusion`; both 1 for an unfused gate), so `psi_out = U
//! psi_in` and the adjoint pass gives `g_in = U^H g_out`. With `W_xy[i, k] = sum_j conj(x[i,
//! j]) y[k, j]` over every other index `j` of the state:
//! - a diagonal factor `D = exp(i theta h(N))` on the left: `dU = i h(N) U`, so the derivative
//!   is `Re sum_n i h(n) W_{g_out psi_out}[n, n]`; on the right `dU = U i h(N)`, the same on
//!   `W_{g_in psi_in}` (an unfused diagonal gate is its own left factor);
//! - a conjugation `U(phi) = R(k phi) U(0) R(-k phi)`: `dU = i k (N U - U N)`, so `i k n` on
//!   `W_{g_out psi_out}[n, n]` and `-i k n` on `W_{g_in psi_in}[n, n]` (for a two-mode gate
//!   along its second mode's axis);
//! - a generator `A = exp(theta G)`, `G` with bands `+-b`: `dA = A G` in the untruncated space,
//!   so in the truncated one `dA = A G + E` with `E = sum_{q >= c} A[:, q] G[q, :]`, nonzero
//!   only in the columns `n >= c - b` (`q = n + b`). Then `Re <g_out, L A G R psi_in> = Re
//!   <R g_in, G R psi_in> = Re sum conj(R_k) G[k, n] R_n W_{g_in psi_in}[k, n]` over the two
//!   bands, and `Re <g_out, L E R psi_in> = Re sum L_m A[m, n + b] G[n + b, n] R_n
//!   W_{g_out psi_in}[m, n]` over `n >= c - b`: `(4 + b) c` dot products of rows against the
//!   `c` of a weights pass, and no derivative matrix.
//!
//! A kernel applying `conj(U)` (the bra side of a density matrix) takes the conjugated
//! coefficients on its own weights.

use crate::exec::compile::GateInst;
use crate::exec::gates::ClosedForm;
pub(crate) use crate::exec::kernel::Group;
use crate::ir::tape::NodeId;
use num_complex::Complex64 as C;

/// Which vectors a group's rows come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Side {
    /// `(g_out, psi_in)`.
    OutIn,
    /// `(g_out, psi_out)`.
    OutOut,
    /// `(g_in, psi_in)`: needs the adjoint application first.
    InIn,
}

/// The sides in the order a plan groups them.
pub(crate) const SIDES: [Side; 3] = [Side::OutIn, Side::OutOut, Side::InIn];

/// Where one closed-form argument's derivative comes from.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Source {
    /// A closed form of gate `gate`'s own argument (the gate, or the base of a fused gate).
    Own { gate: usize, form: ClosedForm },
    /// A diagonal factor `exp(i theta h(N))` fused on the left (applied after `A`).
    Left(fn(usize) -> f64),
    /// A diagonal factor fused on the right (applied before `A`).
    Right(fn(usize) -> f64),
}

/// One argument taken in closed form.
#[derive(Clone, Debug)]
pub(crate) struct ClosedArg {
    /// The tape node whose adjoint the derivative feeds.
    pub node: NodeId,
    pub src: Source,
    /// The plan's groups its derivative reads, each with `c` coefficients (in this order).
    pub groups: Vec<usize>,
}

/// The closed-form derivatives of one gate (see the module docs).
#[derive(Clone, Debug)]
pub(crate) struct ClosedPlan {
    /// Groups of `c` row pairs ([`Group`]), ordered by side as [`SIDES`]; `ends[s]` ends side
    /// `s`.
    pub groups: Vec<Group>,
    pub ends: [usize; 3],
    pub args: Vec<ClosedArg>,
    /// The diagonal factors fused on the left and right (gate indices).
    pub left: Vec<usize>,
    pub right: Vec<usize>,
    /// Offset of the coefficients in `Circuit::coefs`: per arg, `c` per group it reads.
    pub coef_at: usize,
    pub cutoff: usize,
}

impl ClosedPlan {
    /// A plan for the arguments `args` (tape node, source) of a gate at cutoff `c`, its
    /// coefficients from `coef_at`.
    pub fn new(
        args: Vec<(NodeId, Source)>,
        left: Vec<usize>,
        right: Vec<usize>,
        c: usize,
        coef_at: usize,
    ) -> ClosedPlan {
        // What each arg reads, as (side, group).
        let wants = |src: &Source| -> Vec<(Side, Group)> {
            match *src {
                Source::Own { form, .. } => match form {
                    ClosedForm::Diagonal(_) => vec![(Side::OutOut, Group::Diag(0))],
                    ClosedForm::Conjugation(_) => {
                        vec![(Side::OutOut, Group::Diag(0)), (Side::InIn, Group::Diag(0))]
                    }
                    ClosedForm::Generator { band, .. } => {
                        let b = band as isize;
                        let mut v =
                            vec![(Side::InIn, Group::Diag(-b)), (Side::InIn, Group::Diag(b))];
                        v.extend((c.saturating_sub(band)..c).map(|n| (Side::OutIn, Group::Col(n))));
                        v
                    }
                },
                Source::Left(_) => vec![(Side::OutOut, Group::Diag(0))],
                Source::Right(_) => vec![(Side::InIn, Group::Diag(0))],
            }
        };
        let mut by_side: [Vec<Group>; 3] = Default::default();
        for (_, src) in &args {
            for (side, g) in wants(src) {
                let list = &mut by_side[side_index(side)];
                if !list.contains(&g) {
                    list.push(g);
                }
            }
        }
        let mut groups = Vec::new();
        let mut ends = [0; 3];
        for (s, list) in by_side.iter().enumerate() {
            groups.extend_from_slice(list);
            ends[s] = groups.len();
        }
        let args = args
            .into_iter()
            .map(|(node, src)| {
                let groups = wants(&src)
                    .into_iter()
                    .map(|(side, g)| {
                        let r = range(&ends, side_index(side));
                        r.start + groups[r].iter().position(|&h| h == g).unwrap_or(0)
                    })
                    .collect();
                ClosedArg { node, src, groups }
            })
            .collect();
        ClosedPlan {
            groups,
            ends,
            args,
            left,
            right,
            coef_at,
            cutoff: c,
        }
    }

    /// Number of coefficients the plan needs.
    pub fn coef_len(&self) -> usize {
        self.args.iter().map(|a| a.groups.len()).sum::<usize>() * self.cutoff
    }

    /// The groups of side `s` (an index into [`SIDES`]), as a range of `groups`.
    pub fn side(&self, s: usize) -> std::ops::Range<usize> {
        range(&self.ends, s)
    }

    /// Whether some group needs `g_in` (so the adjoint application runs even for the first
    /// kernel).
    pub fn needs_g_in(&self) -> bool {
        !self.side(side_index(Side::InIn)).is_empty()
    }

    /// Writes the coefficients (`coefs`: this plan's `coef_len()` slots) from the gates'
    /// current matrices `mats` and argument values; `tmp` of [`scratch_len`]`(c)`.
    pub fn fill_coefs(
        &self,
        gates: &[GateInst],
        values: &[f64],
        mats: &[C],
        tmp: &mut [C],
        coefs: &mut [C],
    ) {
        let c = self.cutoff;
        let one = C::new(1.0, 0.0);
        let (l, rest) = tmp.split_at_mut(c);
        let (r, rest) = rest.split_at_mut(c);
        let (up, rest) = rest.split_at_mut(c);
        let (down, ext) = rest.split_at_mut(c);
        let diag_product = |list: &[usize], out: &mut [C]| {
            for (n, o) in out.iter_mut().enumerate() {
                *o = list.iter().fold(one, |acc, &t| acc * mats[gates[t].u + n]);
            }
        };
        diag_product(&self.left, l);
        diag_product(&self.right, r);
        let mut rows = coefs.chunks_exact_mut(c.max(1));
        for a in &self.args {
            let mut band = 0;
            if let Source::Own {
                gate,
                form: ClosedForm::Generator { band: b, generator },
            } = a.src
            {
                let g = &gates[gate];
                let mut args = [0.0f64; 8];
                for (x, &id) in args.iter_mut().zip(&g.args) {
                    *x = values[id as usize];
                }
                let u = &mats[g.u..g.u + g.len];
                generator(&args[..g.args.len()], c, u, up, down, &mut ext[..b * c]);
                band = b;
            }
            for &gi in &a.groups {
                let side = SIDES[(0..3).find(|&s| self.side(s).contains(&gi)).unwrap_or(0)];
                let Some(row) = rows.next() else { return };
                for (e, z) in row.iter_mut().enumerate() {
                    let pair = match self.groups[gi] {
                        Group::Diag(d) => (e, e as isize + d),
                        Group::Col(n) => (e, n as isize),
                    };
                    *z = match usize::try_from(pair.1) {
                        Ok(k) if k < c => {
                            coefficient(&a.src, side, pair.0, k, c, band, l, r, up, down, ext)
                        }
                        _ => C::new(0.0, 0.0),
                    };
                }
            }
        }
    }
}

fn side_index(side: Side) -> usize {
    SIDES.iter().position(|&s| s == side).unwrap_or(0)
}

fn range(ends: &[usize; 3], s: usize) -> std::ops::Range<usize> {
    let start = if s == 0 { 0 } else { ends[s - 1] };
    start..ends[s]
}

/// Scratch length of [`ClosedPlan::fill_coefs`]: `L`, `R`, two bands and two columns past the
/// cutoff.
pub(crate) fn scratch_len(c: usize) -> usize {
    6 * c
}

/// The coefficient of pair `(i, k)` on `side` for one argument (see the module docs).
#[allow(clippy::too_many_arguments)]
fn coefficient(
    src: &Source,
    side: Side,
    i: usize,
    k: usize,
    c: usize,
    band: usize,
    l: &[C],
    r: &[C],
    up: &[C],
    down: &[C],
    ext: &[C],
) -> C {
    let zero = C::new(0.0, 0.0);
    let ih = |h: f64| C::new(0.0, h);
    match (*src, side) {
        (Source::Left(h), Side::OutOut) | (Source::Right(h), Side::InIn) if i == k => ih(h(i)),
        (Source::Own { form, .. }, _) => match (form, side) {
            (ClosedForm::Diagonal(h), Side::OutOut) if i == k => ih(h(i)),
            (ClosedForm::Conjugation(f), Side::OutOut) if i == k => ih(f * i as f64),
            (ClosedForm::Conjugation(f), Side::InIn) if i == k => ih(-f * i as f64),
            (ClosedForm::Generator { .. }, Side::InIn) if k + band == i => {
                r[i].conj() * up[k] * r[k]
            }
            (ClosedForm::Generator { .. }, Side::InIn) if i + band == k => {
                r[i].conj() * down[k] * r[k]
            }
            (ClosedForm::Generator { .. }, Side::OutIn) if k + band >= c => {
                l[i] * ext[(k + band - c) * c + i] * up[k] * r[k]
            }
            _ => zero,
        },
        _ => zero,
    }
}
