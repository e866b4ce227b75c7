//! The forward pass: binding parameters (every input-independent gate matrix, its fusion,
//! prepared data and closed-form coefficients, once per binding), building the input gates
//! per evaluation, running the kernels over kept states and reading the outputs.

use crate::exec::circuit::{check_len, Circuit, ModeStats};
use crate::exec::fuse::{compose_fused, phase_product};
use crate::exec::instance::{build_gate, check_domains, KShape, PrepKind, Tables};
use crate::exec::kernel::{
    dense_apply, dense_apply_prepared, dense_prepare, dense_prepared_len, dense_real_apply,
    dense_real_apply_prepared, dense_real_prepare, diag_apply, joint_apply, loss_apply,
    loss_prepare, loss_prepared_len, sector_apply, sector_apply_real, sector_apply_transposed,
    sector_real_prepare, sector_real_prepared_len, sector_transpose, Geometry,
};
use crate::exec::observe::Observables;
use crate::exec::ExecError;
use crate::ir::program::{ObservableKind, Stat};
use crate::ir::tape::{Leaves, ObsSlot};
use num_complex::Complex64 as C;

impl Circuit {
    /// Binds the flat parameter vector: evaluates every input-independent tape node and builds
    /// every input-independent gate matrix (with derivatives where a param reaches it).
    pub fn bind_params(&mut self, params: &[f64]) -> Result<(), ExecError> {
        check_len("parameters", self.signature.n_params, params.len())?;
        self.status.vjp_ready = false;
        // Unbound until this binding completes: a refused value leaves no half-built state
        // to evaluate.
        self.status.bound = false;
        self.work.params.copy_from_slice(params);
        let leaves = Leaves {
            inputs: &[],
            params: &self.work.params,
            free: &self.work.free,
            measured: &[],
            obs: &[],
        };
        self.tape
            .forward_subset(&leaves, &mut self.work.values, &self.schedules.bind);
        for g in self.gates.iter().filter(|g| !g.input_dep) {
            check_domains(g, &self.work.values, self.dims.cutoff)?;
        }
        let ctx = self.tables.ctx(self.dims.cutoff);
        for g in self
            .gates
            .iter()
            .filter(|g| !g.input_dep && g.fuse.is_none())
        {
            build_gate(
                g,
                &self.work.values,
                &ctx,
                &mut self.work.mats,
                g.build_derivs,
            );
        }
        for (g, &matrix) in self.gates.iter().zip(&self.prepared.fused_matrix) {
            if let Some(f) = &g.fuse {
                compose_fused(
                    g,
                    f,
                    &self.gates,
                    self.dims.cutoff,
                    &mut self.work.mats,
                    matrix,
                );
            }
        }
        for gi in 0..self.gates.len() {
            if !self.gates[gi].input_dep {
                self.fill_coefs(self.gates[gi].closed);
            }
        }
        let (c, plen) = (self.dims.cutoff, dense_prepared_len(self.dims.cutoff));
        for (i, (k, &at)) in self.kernels.iter().zip(&self.prepared.at).enumerate() {
            if at == usize::MAX {
                continue;
            }
            let g = &self.gates[k.gate];
            let m = &self.work.mats[g.u..g.u + g.len];
            match (self.prepared.kind[i], k.shape) {
                (PrepKind::Loss, _) => {
                    let n = loss_prepared_len(c);
                    loss_prepare(&self.tables.diff, m, &mut self.prepared.data[at..at + n]);
                }
                (PrepKind::SectorReal, _) => {
                    let t = &self.tables.sum;
                    let n = sector_real_prepared_len(t);
                    sector_real_prepare(t, m, &mut self.prepared.data[at..at + n]);
                }
                (PrepKind::DenseReal { .. }, KShape::Dense { s, .. }) => {
                    let (mats, gates) = (&self.work.mats, &self.gates);
                    let (base, left, right) = match &g.fuse {
                        Some(f) => (&gates[f.base], &f.left[..], &f.right[..]),
                        None => (g, &[][..], &[][..]),
                    };
                    let core = &mats[base.u..base.u + base.len];
                    let l = |n: usize| phase_product(gates, left, mats, n);
                    let r = |n: usize| phase_product(gates, right, mats, n);
                    let cj = |z: C, on: bool| if on { z.conj() } else { z };
                    let conj = k.conj;
                    let (fwd, adj) = self.prepared.data[at..at + 2 * plen].split_at_mut(plen);
                    // U = diag(l) A diag(r); U^H = diag(conj r) A^T diag(conj l); a bra axis
                    // (conj) conjugates both.
                    let (rf, lf) = (|n| cj(r(n), conj), |n| cj(l(n), conj));
                    dense_real_prepare(c, s, core, false, rf, lf, fwd);
                    let (la, ra) = (|n| cj(l(n), !conj), |n| cj(r(n), !conj));
                    dense_real_prepare(c, s, core, true, la, ra, adj);
                }
                (_, KShape::Dense { s, .. }) => {
                    let (fwd, adj) = self.prepared.data[at..at + 2 * plen].split_at_mut(plen);
                    dense_prepare(c, s, m, k.conj, false, fwd);
                    dense_prepare(c, s, m, k.conj, true, adj);
                }
                (_, KShape::Sector { diff, .. }) => {
                    let t = if diff {
                        &self.tables.diff
                    } else {
                        &self.tables.sum
                    };
                    sector_transpose(t, m, &mut self.prepared.data[at..at + t.data_len]);
                }
                (_, KShape::Diag { .. } | KShape::Joint { .. }) => {}
            }
        }
        let (kernels, gates, mats) = (&self.kernels, &self.gates, &self.work.mats);
        (self.prepared.runs).bind(kernels, gates, &self.dims.geom, mats);
        self.run_prefix_head();
        self.status.bound = true;
        Ok(())
    }

    /// Evaluates input-dependent nodes and gates for `input` (with derivatives if `derivs`).
    pub(crate) fn prepare_input(&mut self, input: &[f64], derivs: bool) -> Result<(), ExecError> {
        if !self.status.bound {
            return Err(ExecError::Unbound);
        }
        check_len("input values", self.signature.n_inputs, input.len())?;
        self.work.input.copy_from_slice(input);
        let leaves = Leaves {
            inputs: &self.work.input,
            params: &self.work.params,
            free: &self.work.free,
            measured: &[],
            obs: &[],
        };
        self.tape
            .forward_subset(&leaves, &mut self.work.values, &self.schedules.input);
        let ctx = self.tables.ctx(self.dims.cutoff);
        for &gi in &self.inputs.builds {
            let g = &self.gates[gi];
            check_domains(g, &self.work.values, self.dims.cutoff)?;
            build_gate(
                g,
                &self.work.values,
                &ctx,
                &mut self.work.mats,
                derivs && g.build_derivs,
            );
        }
        if derivs {
            for i in 0..self.inputs.gates.len() {
                self.fill_coefs(self.gates[self.inputs.gates[i]].closed);
            }
        }
        self.status.input_derivs = derivs;
        // The forward pass that follows serves parameter gradients when every gate they flow
        // through has its derivative matrices.
        self.status.vjp_ready = derivs || !self.inputs.need_params;
        Ok(())
    }

    /// Makes the coefficients of closed-form plan `plan` from the current gate matrices.
    fn fill_coefs(&mut self, plan: Option<usize>) {
        if let Some(p) = plan {
            let pl = &self.closed.plans[p];
            let coefs = &mut self.closed.coefs[pl.coef_at..pl.coef_at + pl.coef_len()];
            let (gates, values, mats) = (&self.gates, &self.work.values, &self.work.mats);
            let sectors = &self.tables.sim_sum;
            pl.fill_coefs(
                gates,
                values,
                mats,
                sectors,
                &mut self.closed.scratch,
                coefs,
            );
        }
    }

    /// The prefix's input-independent head, once per binding: its kernels from the initial
    /// kets, leaving the mode vectors `v_fixed` every forward pass starts from.
    fn run_prefix_head(&mut self) {
        let pre = &mut self.prefix;
        pre.vectors.copy_from_slice(&pre.init);
        self.run_prefix(0, self.prefix.fixed);
        let pre = &mut self.prefix;
        pre.fixed_vectors.copy_from_slice(&pre.vectors);
    }

    /// Prefix kernels `from..to` on the mode vectors `prefix.vectors`, keeping each one's input.
    fn run_prefix(&mut self, from: usize, to: usize) {
        let c = self.dims.cutoff;
        let pre = &mut self.prefix;
        for (i, k) in self.kernels.iter().enumerate().take(to).skip(from) {
            let g = &self.gates[k.gate];
            let m = g.modes[0];
            let v = &mut pre.vectors[m * c..(m + 1) * c];
            let kept = &mut pre.kept[i * c..(i + 1) * c];
            kept.copy_from_slice(v);
            let mat = &self.work.mats[g.u..g.u + g.len];
            let ks = &mut self.work.scratch;
            apply_kernel(
                &pre.geom,
                &self.tables,
                one_axis(k.shape),
                mat,
                k.conj,
                kept,
                v,
                ks,
            );
        }
    }

    /// Runs the kernels from the initial state, keeping every intermediate state (after the
    /// product-state prefix, which runs on mode vectors; its input-independent head ran in
    /// `bind_params`).
    pub(crate) fn run_states(&mut self) {
        let (len, head) = (self.dims.geom.len, self.dims.head);
        // The kept states of the pure head are kets (the first `c^M` entries of their slots).
        let first_len = if head > 0 {
            self.dims.ket_geom.len
        } else {
            len
        };
        let p = self.prefix.len;
        if p > 0 {
            let pre = &mut self.prefix;
            pre.vectors.copy_from_slice(&pre.fixed_vectors);
            self.run_prefix(self.prefix.fixed, p);
            outer_product(
                &self.prefix.vectors,
                self.dims.cutoff,
                &mut self.work.states[p * len..p * len + first_len],
            );
        } else {
            self.work.states[..first_len].copy_from_slice(&self.init);
        }
        for (i, k) in self.kernels.iter().enumerate().skip(p) {
            if head > 0 && i == head {
                let slot = &mut self.work.states[i * len..(i + 1) * len];
                ket_to_dm(slot, &mut self.work.head_ket);
            }
            // A run of constant diagonal kernels: one pass from its first input to its last
            // output.
            let run = self.prepared.runs.start[i];
            if self.prepared.runs.inner[i] {
                continue;
            } else if run != usize::MAX {
                let e = self.prepared.runs.runs[run].1;
                let (done, rest) = self.work.states.split_at_mut((i + 1) * len);
                let out = &mut rest[(e - i - 1) * len..(e - i) * len];
                (self.prepared.runs).apply(run, false, &done[i * len..(i + 1) * len], out);
                continue;
            }
            let (geom, glen) = if i < head {
                (&self.dims.ket_geom, first_len)
            } else {
                (&self.dims.geom, len)
            };
            let (done, rest) = self.work.states.split_at_mut((i + 1) * len);
            let inp = &done[i * len..i * len + glen];
            let out = &mut rest[..glen];
            let at = self.prepared.at[i];
            match (k.shape, at != usize::MAX) {
                (KShape::Dense { s, .. }, true) => {
                    let pre = &self.prepared.data[at..at + dense_prepared_len(self.dims.cutoff)];
                    if let PrepKind::DenseReal { left, right } = self.prepared.kind[i] {
                        let ks = &mut self.work.scratch;
                        dense_real_apply_prepared(geom, s, pre, right, left, inp, out, ks);
                    } else {
                        dense_apply_prepared(geom, s, pre, inp, out);
                    }
                    continue;
                }
                (KShape::Sector { offs, diff }, true) => {
                    let t = if diff {
                        &self.tables.diff
                    } else {
                        &self.tables.sum
                    };
                    let offs = &self.tables.offsets[offs];
                    if self.prepared.kind[i] == PrepKind::Loss {
                        let c = self.dims.cutoff;
                        let pre = &self.prepared.data[at..at + loss_prepared_len(c)];
                        let (sa, sb) = (offs.stride_a, offs.stride_b);
                        loss_apply(c, sa, sb, pre, false, inp, out);
                    } else if self.prepared.kind[i] == PrepKind::SectorReal {
                        let pre = &self.prepared.data[at..at + sector_real_prepared_len(t)];
                        sector_apply_real(t, offs, pre, false, inp, out, &mut self.work.scratch);
                    } else {
                        let pre = &self.prepared.data[at..at + t.data_len];
                        sector_apply_transposed(
                            t,
                            offs,
                            pre,
                            k.conj,
                            inp,
                            out,
                            &mut self.work.scratch,
                        );
                    }
                    continue;
                }
                _ => {}
            }
            let g = &self.gates[k.gate];
            let m = &self.work.mats[g.u..g.u + g.len];
            apply_kernel(
                geom,
                &self.tables,
                k.shape,
                m,
                k.conj,
                inp,
                out,
                &mut self.work.scratch,
            );
        }
    }

    /// The final state of the last evaluation (ket amplitudes, or the density matrix row-major).
    pub fn final_state(&self) -> &[C] {
        let len = self.dims.geom.len;
        &self.work.states[self.kernels.len() * len..(self.kernels.len() + 1) * len]
    }

    /// Observables and output nodes from the final state; writes the outputs.
    pub(crate) fn finish_outputs(&mut self, out: &mut [f64]) {
        let len = self.dims.geom.len;
        let k = self.kernels.len();
        let fin = &self.work.states[k * len..(k + 1) * len];
        self.obs.values(fin, &mut self.work.obs_vals);
        let leaves = Leaves {
            inputs: &self.work.input,
            params: &self.work.params,
            free: &self.work.free,
            measured: &[],
            obs: &self.work.obs_vals,
        };
        self.tape
            .forward_subset(&leaves, &mut self.work.values, &self.schedules.outputs);
        for (o, &n) in out.iter_mut().zip(&self.signature.out_nodes) {
            *o = self.work.values[n as usize];
        }
    }

    /// Outputs for one input (params bound). Builds only the input-dependent gate matrices.
    pub fn eval(&mut self, input: &[f64], out: &mut [f64]) -> Result<(), ExecError> {
        check_len("output slots", self.signature.out_nodes.len(), out.len())?;
        self.prepare_input(input, false)?;
        self.run_states();
        self.finish_outputs(out);
        Ok(())
    }

    /// Mean/variance of x and p, mean photon number per mode, and the squared norm of the
    /// final state of the last evaluation (allocates: for reporting, not hot loops).
    pub fn mode_stats(&self) -> (Vec<ModeStats>, f64) {
        let mut slots = Vec::new();
        for m in 0..self.dims.modes {
            for kind in [
                ObservableKind::X(m),
                ObservableKind::P(m),
                ObservableKind::N(m),
            ] {
                slots.push(ObsSlot {
                    stat: Stat::Mean,
                    kind,
                });
            }
            for kind in [ObservableKind::X(m), ObservableKind::P(m)] {
                slots.push(ObsSlot {
                    stat: Stat::Var,
                    kind,
                });
            }
        }
        slots.push(ObsSlot {
            stat: Stat::Mean,
            kind: ObservableKind::Norm,
        });
        let mut o = Observables::new(
            &slots,
            self.dims.modes,
            self.dims.cutoff,
            self.dims.mixed,
            self.obs.maps(),
        );
        let mut v = vec![0.0; slots.len()];
        o.values(self.final_state(), &mut v);
        let stats = v
            .chunks_exact(5)
            .map(|s| ModeStats {
                x: s[0],
                p: s[1],
                n: s[2],
                var_x: s[3],
                var_p: s[4],
            })
            .collect();
        (stats, v[v.len() - 1])
    }
}

/// `out = A inp` for kernel shape `shape` with matrix data `m` (`conj`: conj(A)).
#[allow(clippy::too_many_arguments)]
pub(crate) fn apply_kernel(
    geom: &Geometry,
    tables: &Tables,
    shape: KShape,
    m: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    ks: &mut [C],
) {
    match shape {
        KShape::Dense { s, real: true } => dense_real_apply(geom, s, m, false, inp, out, ks),
        KShape::Dense { s, .. } => dense_apply(geom, s, m, conj, inp, out, ks),
        KShape::Diag { s } => diag_apply(geom, s, m, conj, inp, out),
        KShape::Sector { offs, diff } => {
            let t = if diff { &tables.diff } else { &tables.sum };
            sector_apply(t, &tables.offsets[offs], m, conj, inp, out, ks)
        }
        KShape::Joint { map } => {
            let (axes, u) = tables.joint_kernel(map, m);
            joint_apply(geom, axes, u, conj, false, inp, out, ks)
        }
    }
}

/// `slot` (a density matrix's length) holds a ket `psi` in its first `sqrt(len)` entries:
/// keeps `psi` in `ket` and overwrites `slot` with `rho = psi psi^H`, `rho[i][j] = psi_i
/// conj(psi_j)` (ket index the slower one, as [`crate::exec::kernel`] lays a density matrix
/// out).
pub(crate) fn ket_to_dm(slot: &mut [C], ket: &mut [C]) {
    let d = ket.len();
    ket.copy_from_slice(&slot[..d]);
    for (row, a) in slot.chunks_exact_mut(d).zip(ket.iter()) {
        for (r, b) in row.iter_mut().zip(ket.iter()) {
            *r = a * b.conj();
        }
    }
}

/// A one-mode kernel shape moved onto a one-axis (mode vector) geometry: stride 1.
pub(crate) fn one_axis(shape: KShape) -> KShape {
    match shape {
        KShape::Dense { real, .. } => KShape::Dense { s: 1, real },
        KShape::Diag { .. } => KShape::Diag { s: 1 },
        other => other,
    }
}

/// `out = v_0 ⊗ v_1 ⊗ ... ` for mode vectors of length `c` stored one after another (mode 0
/// the slowest axis), built in place from the back: entry `j` of the product of the first
/// `k` modes spreads to entries `j c .. j c + c - 1`, all at or after `j`.
pub(crate) fn outer_product(v: &[C], c: usize, out: &mut [C]) {
    let modes = v.len() / c.max(1);
    if modes == 0 {
        return;
    }
    out[..c].copy_from_slice(&v[..c]);
    let mut n = c;
    for k in 1..modes {
        let vk = &v[k * c..(k + 1) * c];
        for j in (0..n).rev() {
            let a = out[j];
            for (o, x) in out[j * c..(j + 1) * c].iter_mut().zip(vk) {
                *o = a * x;
            }
        }
        n *= c;
    }
}
