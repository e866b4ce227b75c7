//! Closed-form gate derivatives of the reverse pass: `Re <g_out, dU/dtheta psi_in>` as a few
//! dot products of rows of the kept states and cotangents ("group weights"), with coefficients
//! made when the gate is built, instead of a full weights pass and a derivative matrix.
//!
//! A kernel applies `U = L A R` on one axis (`L`, `R`: the unimodular diagonal gates fused into
//! the dense gate `A`, see `instance::Fusion`; both 1 for an unfused gate), so `psi_out = U
//! psi_in` and the adjoint pass gives `g_in = U^H g_out`. With `W_xy[i, k] = sum_j conj(x[i,
//! j]) y[k, j]` over every other index `j` of the state:
//! - a diagonal factor `D = exp(i theta h(N))` on the left: `dU = i h(N) U`, so the derivative
//!   is `Re sum_n i h(n) W_{g_out psi_out}[n, n]`; on the right `dU = U i h(N)`, the same on
//!   `W_{g_in psi_in}` (an unfused diagonal gate is its own left factor);
//! - a conjugation `U(phi) = R(k phi) U(0) R(-k phi)`: `dU = i k (N U - U N)`, so `i k n` on
//!   `W_{g_out psi_out}[n, n]` and `-i k n` on `W_{g_in psi_in}[n, n]` (a beamsplitter's
//!   phase is split off as Rgates before, see `GateDef::real_phase`);
//! - a generator `A = exp(theta G)`, `G` with bands `+-b`: `dA = A G` in the untruncated space,
//!   so in the truncated one `dA = A G + E` with `E = sum_{q >= c} A[:, q] G[q, :]`, nonzero
//!   only in the columns `n >= c - b` (`q = n + b`). Then `Re <g_out, L A G R psi_in> = Re
//!   <R g_in, G R psi_in> = Re sum conj(R_k) G[k, n] R_n W_{g_in psi_in}[k, n]` over the two
//!   bands, and `Re <g_out, L E R psi_in> = Re sum L_m A[m, n + b] G[n + b, n] R_n
//!   W_{g_out psi_in}[m, n]` over `n >= c - b`: `(2 + b) c` dot products of rows against the
//!   `c^2` of a weights pass, and no derivative matrix;
//! - a beamsplitter angle, `B = exp(theta G)` with `G = a b^+ - a^+ b` (sector kernel, axes
//!   `a`, `b`; its phase `phi` is always split off as Rgates first): the same with `G`'s two shifts `(-1, +1)` and `(+1, -1)`
//!   of the photon numbers, `Re <g_in, G psi_in>` on `W_{g_in psi_in}[q, q + d]` for
//!   `d = (1, -1), (-1, 1)`, and the truncation's correction `E[m, n] = B[m, q] G[q, n]` for
//!   the states `q` with one photon number `c`, which `G` reaches only from the first and the
//!   last state of each sector `N >= c` (`sim::gates::bsgate::edge_columns`), on those
//!   columns of `W_{g_out psi_in}`.
//!
//! A kernel applying `conj(U)` (the bra side of a density matrix) takes the conjugated
//! coefficients on its own weights.

use crate::exec::fuse::phase_product;
use crate::exec::gates::ClosedForm;
use crate::exec::instance::GateInst;
pub(crate) use crate::exec::kernel::Group;
use crate::ir::tape::NodeId;
use crate::sim::gates::{SectorTable, SqrtTables};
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

impl Source {
    /// The (side, group) pairs its derivative reads at cutoff `c`.
    fn wants(&self, c: usize) -> Vec<(Side, Group)> {
        match *self {
            Source::Own { form, .. } => match form {
                ClosedForm::Diagonal(_) => vec![(Side::OutOut, Group::Diag(0))],
                ClosedForm::Conjugation(_) => {
                    vec![(Side::OutOut, Group::Diag(0)), (Side::InIn, Group::Diag(0))]
                }
                ClosedForm::Generator { band, .. } => {
                    let b = band as isize;
                    let mut v = vec![(Side::InIn, Group::Diag(-b)), (Side::InIn, Group::Diag(b))];
                    v.extend((c.saturating_sub(band)..c).map(|n| (Side::OutIn, Group::Col(n))));
                    v
                }
                ClosedForm::Beamsplitter { .. } => vec![
                    (Side::InIn, Group::Shift2(1, -1)),
                    (Side::InIn, Group::Shift2(-1, 1)),
                    (Side::OutIn, Group::SectorEdges),
                ],
            },
            Source::Left(_) => vec![(Side::OutOut, Group::Diag(0))],
            Source::Right(_) => vec![(Side::InIn, Group::Diag(0))],
        }
    }
}

/// One argument taken in closed form.
#[derive(Clone, Debug)]
pub(crate) struct ClosedArg {
    /// The tape node whose adjoint the derivative feeds.
    pub node: NodeId,
    pub src: Source,
    /// The plan's groups its derivative reads, each with [`Group::len`] coefficients (in
    /// this order).
    pub groups: Vec<usize>,
}

/// The closed-form derivatives of one gate (see the module docs).
#[derive(Clone, Debug)]
pub(crate) struct ClosedPlan {
    /// Groups of row pairs ([`Group`]), ordered by side as [`SIDES`]; `ends[s]` ends side
    /// `s`; group `g`'s weights start at `at[g]` (`at[groups.len()]`: their total).
    pub groups: Vec<Group>,
    pub ends: [usize; 3],
    pub at: Vec<usize>,
    pub args: Vec<ClosedArg>,
    /// The diagonal factors fused on the left and right (gate indices).
    pub left: Vec<usize>,
    pub right: Vec<usize>,
    /// Offset of the coefficients in `ClosedForms::coefs`: per arg, per group it reads, that
    /// group's length.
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
        let mut by_side: [Vec<Group>; 3] = Default::default();
        for (_, src) in &args {
            for (side, g) in src.wants(c) {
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
        let mut at = vec![0];
        for g in &groups {
            at.push(at[at.len() - 1] + g.len(c));
        }
        let args = args
            .into_iter()
            .map(|(node, src)| {
                let groups = src
                    .wants(c)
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
            at,
            args,
            left,
            right,
            coef_at,
            cutoff: c,
        }
    }

    /// Number of coefficients the plan needs.
    pub fn coef_len(&self) -> usize {
        let c = self.cutoff;
        self.args
            .iter()
            .flat_map(|a| &a.groups)
            .map(|&g| self.groups[g].len(c))
            .sum()
    }

    /// Length of the plan's weights (all its groups).
    pub fn weights_len(&self) -> usize {
        self.at[self.groups.len()]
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
    /// current matrices `mats` and argument values (`sectors`: the layout of two-mode sector
    /// data); `tmp` of [`scratch_len`]`(c)`.
    pub fn fill_coefs(
        &self,
        gates: &[GateInst],
        values: &[f64],
        mats: &[C],
        sectors: &SectorTable,
        tmp: &mut [C],
        coefs: &mut [C],
    ) {
        let c = self.cutoff;
        // The shared square-root table (static up to large cutoffs: no allocation).
        let roots = SqrtTables::new(c + 1);
        let (l, rest) = tmp.split_at_mut(c);
        let (r, rest) = rest.split_at_mut(c);
        let (up, rest) = rest.split_at_mut(c);
        let (down, ext) = rest.split_at_mut(c);
        for (n, (ln, rn)) in l.iter_mut().zip(r.iter_mut()).enumerate() {
            *ln = phase_product(gates, &self.left, mats, n);
            *rn = phase_product(gates, &self.right, mats, n);
        }
        let mut coefs = coefs;
        for a in &self.args {
            // The gate's own data for a generator: its bands and columns past the cutoff.
            if let Source::Own { gate, form } = a.src {
                let g = &gates[gate];
                let mut args = [0.0f64; 8];
                for (x, &id) in args.iter_mut().zip(&g.args) {
                    *x = values[id as usize];
                }
                let (args, u) = (&args[..g.args.len()], &mats[g.u..g.u + g.len]);
                match form {
                    ClosedForm::Generator { band, generator } => {
                        generator(args, c, u, up, down, &mut ext[..band * c])
                    }
                    ClosedForm::Beamsplitter { edges } => {
                        // Its phase is always split off as Rgates (`GateDef::real_phase`).
                        debug_assert_eq!(args[1], 0.0, "a beamsplitter phase left unsplit");
                        edges(args, sectors, u, &mut ext[..c * c.saturating_sub(1)]);
                    }
                    _ => {}
                }
            }
            let data = Data {
                c,
                sqrt: roots.sqrt(),
                l,
                r,
                up,
                down,
                ext,
            };
            for &gi in &a.groups {
                let side = SIDES[(0..3).find(|&s| self.side(s).contains(&gi)).unwrap_or(0)];
                let (row, rest) = std::mem::take(&mut coefs).split_at_mut(self.groups[gi].len(c));
                coefs = rest;
                fill_group(&a.src, side, self.groups[gi], &data, row);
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

/// Scratch length of [`ClosedPlan::fill_coefs`]: `L`, `R`, two bands and the entries past the
/// cutoff (two columns of a one-mode gate, `c (c - 1)` of a beamsplitter).
pub(crate) fn scratch_len(c: usize) -> usize {
    4 * c + (2 * c).max(c * c)
}

/// What the coefficients of one argument are made from.
struct Data<'a> {
    c: usize,
    /// `sqrt(n)` for `n <= c` (at least): the beamsplitter's generator entries.
    sqrt: &'a [f64],
    /// Products of the left and right diagonal factors.
    l: &'a [C],
    r: &'a [C],
    /// A one-mode generator's bands and columns past the cutoff, or a beamsplitter's edge
    /// columns (`ext`).
    up: &'a [C],
    down: &'a [C],
    ext: &'a [C],
}

/// The coefficients of one argument on group `gr` of `side` (see the module docs), in the
/// order of the group's pairs (0 where the argument reads nothing).
fn fill_group(src: &Source, side: Side, gr: Group, d: &Data, row: &mut [C]) {
    let c = d.c;
    let ih = |h: f64| C::new(0.0, h);
    row.fill(C::new(0.0, 0.0));
    let sq = |n: usize| d.sqrt[n];
    match (*src, side, gr) {
        // A diagonal factor `exp(i theta h(N))`: the gate's own, or fused on either side.
        (Source::Left(h), Side::OutOut, Group::Diag(0))
        | (Source::Right(h), Side::InIn, Group::Diag(0))
        | (
            Source::Own {
                form: ClosedForm::Diagonal(h),
                ..
            },
            Side::OutOut,
            Group::Diag(0),
        ) => {
            for (n, z) in row.iter_mut().enumerate() {
                *z = ih(h(n));
            }
        }
        (Source::Own { form, .. }, _, _) => match (form, side, gr) {
            (ClosedForm::Conjugation(f), Side::OutOut | Side::InIn, Group::Diag(0)) => {
                let sign = if side == Side::OutOut { f } else { -f };
                for (n, z) in row.iter_mut().enumerate() {
                    *z = ih(sign * n as f64);
                }
            }
            // Pairs (k, k - b): G[k, k - b] = up[k - b]; pairs (k, k + b): down[k + b].
            (ClosedForm::Generator { band, .. }, Side::InIn, Group::Diag(dd)) => {
                for (k, z) in row.iter_mut().enumerate() {
                    let n = k as isize + dd;
                    if n < 0 || n >= c as isize {
                        continue;
                    }
                    let n = n as usize;
                    let gkn = if n + band == k { d.up[n] } else { d.down[n] };
                    *z = d.r[k].conj() * gkn * d.r[n];
                }
            }
            // Pairs (m, n), n >= c - b: L_m A[m, n + b] G[n + b, n] R_n.
            (ClosedForm::Generator { band, .. }, Side::OutIn, Group::Col(n)) => {
                for (m, z) in row.iter_mut().enumerate() {
                    *z = d.l[m] * d.ext[(n + band - c) * c + m] * d.up[n] * d.r[n];
                }
            }
            // At phi = 0 (the executor's beamsplitters, `GateDef::real_phase`): pairs
            // (q, q + (1, -1)): G[q, n] = sqrt(n0) sqrt(n1 + 1) from a b^+; pairs
            // (q, q + (-1, 1)): -sqrt(n0 + 1) sqrt(n1) from a^+ b.
            (ClosedForm::Beamsplitter { .. }, Side::InIn, Group::Shift2(d0, _)) => {
                // Entry q0 c + q1; the rest of the row stays 0.
                for (q0, zr) in row.chunks_exact_mut(c.max(1)).enumerate() {
                    for (q1, z) in zr.iter_mut().enumerate() {
                        if d0 > 0 && q0 + 1 < c && q1 >= 1 {
                            *z = C::new(sq(q0 + 1) * sq(q1), 0.0);
                        } else if d0 < 0 && q0 >= 1 && q1 + 1 < c {
                            *z = C::new(-(sq(q0) * sq(q1 + 1)), 0.0);
                        }
                    }
                }
            }
            // Per sector N >= c, per row: B[m, (N - c, c)] G[(N - c, c), first] and
            // B[m, (c, N - c)] G[(c, N - c), last], G = sqrt(N - c + 1) sqrt(c) and
            // -sqrt(c) sqrt(N - c + 1) (phi = 0).
            (ClosedForm::Beamsplitter { .. }, Side::OutIn, Group::SectorEdges) => {
                let mut e = 0;
                for big_n in c..(2 * c).saturating_sub(1) {
                    let f = sq(big_n - c + 1) * sq(c);
                    for _ in 0..2 * c - 1 - big_n {
                        row[2 * e] = d.ext[2 * e] * f;
                        row[2 * e + 1] = -d.ext[2 * e + 1] * f;
                        e += 1;
                    }
                }
            }
            _ => {}
        },
        _ => {}
    }
}
