//! Runs of constant diagonal kernels on a density matrix merged into one pass. The phases that
//! `split_real_phases` leaves around input-dependent gates and beamsplitters become Rgate
//! kernels on ket and bra axes, often several in a row (on both axes of a gate, and on other
//! modes in between). Diagonal maps commute, so a run of them is one elementwise product,
//! `rho'[i][j] = P_ket[i] P_bra[j] rho[i][j]` with `P_ket[i] = prod_a d_a(digit_a(i))` over the
//! run's kernels on ket axes and `P_bra` the same over its bra axes (their `conj(d)`): one pass
//! over the state instead of one per kernel. Only kernels whose gate takes no derivative and
//! is bound once per binding (`need_grad` and `input_dep` false) join a run: their kept
//! inputs are never read, so the run keeps only its first input; the adjoint is the
//! conjugate product. Pure states (and the pure head) are left as they are.

use crate::exec::instance::{GateInst, KShape, KernelInst};
use crate::exec::kernel::Geometry;
use num_complex::Complex64 as C;

/// The merged runs of a circuit's kernel list and their phase tables.
#[derive(Clone, Debug, Default)]
pub(crate) struct PhaseRuns {
    /// Per kernel: the run it starts (`usize::MAX`: none).
    pub start: Vec<usize>,
    /// Per kernel: it lies in a run after the run's first kernel (nothing runs for it).
    pub inner: Vec<bool>,
    /// Per run: its first kernel and one past its last.
    pub runs: Vec<(usize, usize)>,
    /// Per run, `P_ket` then `P_bra` (`d = c^M` entries each), made by [`PhaseRuns::bind`].
    phases: Vec<C>,
    /// One row of `P_ket[i] P_bra[..]` (`d` entries), the pass's scratch.
    row: Vec<C>,
    d: usize,
}

impl PhaseRuns {
    /// The maximal runs (two kernels or more) of constant diagonal kernels at or after kernel
    /// `from` of a density matrix (`mixed`) with geometry `g` (`2M` axes); none for a pure
    /// state.
    pub fn plan(
        kernels: &[KernelInst],
        gates: &[GateInst],
        g: &Geometry,
        mixed: bool,
        from: usize,
    ) -> Self {
        let n = kernels.len();
        let from = if mixed { from } else { n };
        let d = g.c.pow((g.axes / 2) as u32);
        let joins = |i: usize| {
            let gate = &gates[kernels[i].gate];
            i >= from
                && matches!(kernels[i].shape, KShape::Diag { .. })
                && !gate.need_grad
                && !gate.input_dep
        };
        let mut r = PhaseRuns {
            start: vec![usize::MAX; n],
            inner: vec![false; n],
            d,
            ..Default::default()
        };
        let mut i = 0;
        while i < n {
            let mut e = i;
            while e < n && joins(e) {
                e += 1;
            }
            if e - i >= 2 {
                r.start[i] = r.runs.len();
                r.inner[i + 1..e].iter_mut().for_each(|x| *x = true);
                r.runs.push((i, e));
            }
            i = e.max(i + 1);
        }
        r.phases = vec![C::new(0.0, 0.0); 2 * d * r.runs.len()];
        r.row = vec![C::new(0.0, 0.0); if r.runs.is_empty() { 0 } else { d }];
        r
    }

    /// The phase tables from the bound diagonals (`mats`, each gate's `c` entries at `u`).
    pub fn bind(&mut self, kernels: &[KernelInst], gates: &[GateInst], g: &Geometry, mats: &[C]) {
        let (c, m) = (g.c, g.axes / 2);
        let mut ph = vec![C::new(1.0, 0.0); g.axes * c];
        for (r, &(s, e)) in self.runs.iter().enumerate() {
            ph.fill(C::new(1.0, 0.0));
            for k in &kernels[s..e] {
                let KShape::Diag { s: stride } = k.shape else {
                    unreachable!("only diagonal kernels join a run")
                };
                let axis = (0..g.axes).find(|&a| g.stride(a) == stride).unwrap_or(0);
                let gate = &gates[k.gate];
                let dg = &mats[gate.u..gate.u + c];
                for (p, &z) in ph[axis * c..(axis + 1) * c].iter_mut().zip(dg) {
                    *p *= if k.conj { z.conj() } else { z };
                }
            }
            let (ket, bra) = self.phases[2 * r * self.d..2 * (r + 1) * self.d].split_at_mut(self.d);
            for (half, table) in [ket, bra].into_iter().enumerate() {
                for (i, t) in table.iter_mut().enumerate() {
                    // Digit of the half's axis a (mode a) in i: the first the slowest.
                    let mut z = C::new(1.0, 0.0);
                    for a in 0..m {
                        let digit = (i / c.pow((m - 1 - a) as u32)) % c;
                        z *= ph[(half * m + a) * c + digit];
                    }
                    *t = z;
                }
            }
        }
    }

    /// `out = P inp` for run `r` (`adjoint`: `conj(P) inp`) on a density matrix of `d^2`
    /// entries.
    pub fn apply(&mut self, r: usize, adjoint: bool, inp: &[C], out: &mut [C]) {
        let d = self.d;
        let (ket, bra) = self.phases[2 * r * d..2 * (r + 1) * d].split_at(d);
        let row = &mut self.row[..d];
        for ((orow, irow), &h) in out.chunks_exact_mut(d).zip(inp.chunks_exact(d)).zip(ket) {
            for (w, &l) in row.iter_mut().zip(bra) {
                *w = if adjoint { (h * l).conj() } else { h * l };
            }
            for ((o, x), w) in orow.iter_mut().zip(irow).zip(row.iter()) {
                *o = x * w;
            }
        }
    }
}
