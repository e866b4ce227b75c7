//! The reverse pass: from an output cotangent to d/d(params) and d/d(inputs) through the
//! observables, every kept intermediate state (adjoint kernel applications) and the tape.

use crate::exec::circuit::{check_len, Circuit};
use crate::exec::forward::one_axis;
use crate::exec::gates::Form;
use crate::exec::instance::{GateInst, KShape, PrepKind, Tables};
use crate::exec::kernel::{
    contract, dense_adjoint, dense_apply_prepared, dense_prepared_len, dense_real_apply,
    dense_real_apply_prepared, dense_weights, diag_apply, diag_weights, group_weights, joint_apply,
    joint_weights, loss_apply, loss_prepared_len, sector_adjoint, sector_apply_real,
    sector_real_prepared_len, sector_weights, Geometry, SectorAxes,
};
use crate::exec::ExecError;
use crate::ir::tape::LeafGrads;
use num_complex::Complex64 as C;

impl Circuit {
    /// Outputs for `input` and the vector-Jacobian product `cot . d out / d params`, added into
    /// `grad_params` (and `cot . d out / d inputs` into `grad_inputs` when given).
    pub fn eval_vjp(
        &mut self,
        input: &[f64],
        cot: &[f64],
        out: &mut [f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), ExecError> {
        check_len("output slots", self.signature.out_nodes.len(), out.len())?;
        check_len(
            "cotangent values",
            self.signature.out_nodes.len(),
            cot.len(),
        )?;
        check_len(
            "parameter gradient slots",
            self.signature.n_params,
            grad_params.len(),
        )?;
        if let Some(gi) = grad_inputs.as_deref() {
            check_len("input gradient slots", self.signature.n_inputs, gi.len())?;
        }
        // Input-only gates need derivative matrices for input gradients alone.
        let derivs = grad_inputs.is_some() || self.inputs.need_params;
        self.prepare_input(input, derivs)?;
        self.run_states();
        self.finish_outputs(out);
        self.reverse(cot, grad_params, grad_inputs.unwrap_or(&mut []));
        Ok(())
    }

    /// [`Circuit::eval`] keeping what [`Circuit::vjp`] needs: for a caller whose cotangent
    /// depends on the outputs (a loss of the logits), so the forward pass runs once.
    pub fn eval_for_vjp(&mut self, input: &[f64], out: &mut [f64]) -> Result<(), ExecError> {
        check_len("output slots", self.signature.out_nodes.len(), out.len())?;
        self.prepare_input(input, self.inputs.need_params)?;
        self.run_states();
        self.finish_outputs(out);
        Ok(())
    }

    /// The parameter vector-Jacobian product `cot . d out / d params` (added into
    /// `grad_params`) at the input of the last forward pass ([`Circuit::eval_for_vjp`], or
    /// [`Circuit::eval`] when no input-dependent gate depends on a param), without running
    /// it again. The same numbers as [`Circuit::eval_vjp`] at that input.
    pub fn vjp(&mut self, cot: &[f64], grad_params: &mut [f64]) -> Result<(), ExecError> {
        check_len(
            "cotangent values",
            self.signature.out_nodes.len(),
            cot.len(),
        )?;
        check_len(
            "parameter gradient slots",
            self.signature.n_params,
            grad_params.len(),
        )?;
        if !self.status.vjp_ready {
            return Err(ExecError::NoForward);
        }
        self.reverse(cot, grad_params, &mut []);
        Ok(())
    }

    /// Outputs and the full Jacobian `jac[i * P + j] = d out[i] / d param[j]` (overwritten;
    /// `P` = param count), and `d out[i] / d input[j]` into `jac_inputs` when given.
    pub fn jacobian(
        &mut self,
        input: &[f64],
        out: &mut [f64],
        jac: &mut [f64],
        mut jac_inputs: Option<&mut [f64]>,
    ) -> Result<(), ExecError> {
        let n_out = self.signature.out_nodes.len();
        check_len("output slots", n_out, out.len())?;
        check_len("Jacobian slots", n_out * self.signature.n_params, jac.len())?;
        if let Some(ji) = jac_inputs.as_deref() {
            check_len(
                "input Jacobian slots",
                n_out * self.signature.n_inputs,
                ji.len(),
            )?;
        }
        self.prepare_input(input, true)?;
        self.run_states();
        self.finish_outputs(out);
        jac.fill(0.0);
        if let Some(ji) = jac_inputs.as_deref_mut() {
            ji.fill(0.0);
        }
        // One reverse pass per output row; the kept states serve every row.
        let mut cot = std::mem::take(&mut self.work.jacobian_cot);
        cot.clear();
        cot.resize(n_out, 0.0);
        for i in 0..n_out {
            cot[i] = 1.0;
            let row = &mut jac[i * self.signature.n_params..(i + 1) * self.signature.n_params];
            let irow: &mut [f64] = match jac_inputs.as_deref_mut() {
                Some(ji) => &mut ji[i * self.signature.n_inputs..(i + 1) * self.signature.n_inputs],
                None => &mut [],
            };
            self.reverse(&cot, row, irow);
            cot[i] = 0.0;
        }
        self.work.jacobian_cot = cot;
        Ok(())
    }

    /// Reverse pass over the last forward evaluation (which built derivative matrices).
    pub(crate) fn reverse(
        &mut self,
        cot: &[f64],
        grad_params: &mut [f64],
        grad_inputs: &mut [f64],
    ) {
        self.work.adj.fill(0.0);
        for (&n, &c) in self.signature.out_nodes.iter().zip(cot) {
            self.work.adj[n as usize] += c;
        }
        // Phase A: output nodes (over observables) -> observable adjoints.
        self.work.obs_adj.fill(0.0);
        self.tape.reverse_nodes(
            &self.work.values,
            &mut self.work.adj,
            &mut LeafGrads {
                inputs: &mut [],
                params: &mut [],
                free: &mut [],
                obs: &mut self.work.obs_adj,
            },
            &self.schedules.outputs,
        );
        // Phase B: the circuit, last kernel first; the product-state prefix on mode vectors.
        let len = self.dims.geom.len;
        let nk = self.kernels.len();
        let p = self.prefix.len;
        let fin = &self.work.states[nk * len..(nk + 1) * len];
        if self
            .obs
            .seed(fin, &self.work.obs_adj, &mut self.work.cot_out)
        {
            let head = self.dims.head;
            for i in (p..nk).rev() {
                // A merged run of constant diagonals is undone at its first kernel.
                if self.prepared.runs.inner[i] {
                    continue;
                }
                let k = self.kernels[i];
                let gate = &self.gates[k.gate];
                // The pure head's kernels act on kets (see `Dims::head`); the ket at its end
                // is kept apart from its projector `states[head]`.
                let (geom, glen) = if i < head {
                    (&self.dims.ket_geom, self.dims.ket_geom.len)
                } else {
                    (&self.dims.geom, len)
                };
                let psi_in = &self.work.states[i * len..i * len + glen];
                let psi_out = if i + 1 == head {
                    &self.work.head_ket[..]
                } else {
                    &self.work.states[(i + 1) * len..(i + 1) * len + glen]
                };
                // On a density matrix a gate is a pair of kernels, `U` on the ket axes
                // (`A = U rho`) then `conj(U)` on the bra axes (`A U^H`). With `rho` and the
                // cotangent `G` after the pair Hermitian (states and observables are; the
                // adjoints of `U . U^H` and of the channels keep it so), the bra kernel's term
                // `Re tr(G^H U rho dU^H)` is the complex conjugate's real part of the ket
                // kernel's `Re tr((U^H G)^H dU rho)`: the same number. So the bra kernel takes
                // no derivatives and the ket kernel's count twice.
                let paired = self.dims.mixed
                    && i >= head
                    && gate.def.form != Form::Channel
                    && !matches!(k.shape, KShape::Joint { .. });
                let scale = if paired { 2.0 } else { 1.0 };
                let derivs = takes_derivs(gate, self.status.input_derivs) && !(paired && k.conj);
                if derivs && gate.build_derivs {
                    let w = &mut self.work.weights[..gate.len];
                    let ks = &mut self.work.scratch;
                    kernel_weights(
                        geom,
                        &self.tables,
                        k.shape,
                        &self.work.cot_out[..glen],
                        psi_in,
                        w,
                        ks,
                    );
                    add_arg_derivs(gate, &self.work.mats, w, k.conj, scale, &mut self.work.adj);
                }
                // Closed-form derivatives: the group weights on `g_out` now, those on `g_in`
                // once the adjoint application has made it (for the first kernel too when
                // they need it).
                let plan = gate
                    .closed
                    .filter(|_| derivs)
                    .map(|p| &self.closed.plans[p]);
                let (s, two) = match k.shape {
                    KShape::Dense { s, .. } | KShape::Diag { s } => (s, None),
                    // No closed-form plan: differentiated by its derivative matrix.
                    KShape::Joint { .. } => (1, None),
                    KShape::Sector { offs, diff } => {
                        let offs = &self.tables.offsets[offs];
                        let table = if diff {
                            &self.tables.diff
                        } else {
                            &self.tables.sum
                        };
                        (offs.stride_b, Some(SectorAxes { table, offs }))
                    }
                };
                if let Some(pl) = plan {
                    // Sides 0 and 1: (g_out, psi_in) and (g_out, psi_out).
                    for (side, y) in [psi_in, psi_out].into_iter().enumerate() {
                        let r = pl.side(side);
                        let w = &mut self.closed.weights[pl.at[r.start]..pl.at[r.end]];
                        group_weights(
                            geom,
                            s,
                            two,
                            &pl.groups[r],
                            &self.work.cot_out[..glen],
                            y,
                            w,
                        );
                    }
                }
                let needs_g_in = plan.is_some_and(|pl| pl.needs_g_in());
                if i > 0 || needs_g_in {
                    let (cot_out, cot_in, scratch) = (
                        &self.work.cot_out[..glen],
                        &mut self.work.cot_in[..glen],
                        &mut self.work.scratch,
                    );
                    let at = self.prepared.at[i];
                    let kind = self.prepared.kind[i];
                    let run = self.prepared.runs.start[i];
                    if run != usize::MAX {
                        self.prepared.runs.apply(run, true, cot_out, cot_in);
                    } else if let (KShape::Dense { s, .. }, true) = (k.shape, at != usize::MAX) {
                        // The adjoint's prepared matrices follow the forward ones.
                        let plen = dense_prepared_len(self.dims.cutoff);
                        let pre = &self.prepared.data[at + plen..at + 2 * plen];
                        if let PrepKind::DenseReal { left, right } = kind {
                            // U^H = diag(conj r) A^T diag(conj l): l first.
                            dense_real_apply_prepared(
                                geom, s, pre, left, right, cot_out, cot_in, scratch,
                            );
                        } else {
                            dense_apply_prepared(geom, s, pre, cot_out, cot_in);
                        }
                    } else if let (Some(ax), true) =
                        (two, at != usize::MAX && kind == PrepKind::Loss)
                    {
                        let c = self.dims.cutoff;
                        let pre = &self.prepared.data[at..at + loss_prepared_len(c)];
                        let (sa, sb) = (ax.offs.stride_a, ax.offs.stride_b);
                        loss_apply(c, sa, sb, pre, true, cot_out, cot_in);
                    } else if let (Some(ax), true) =
                        (two, at != usize::MAX && kind == PrepKind::SectorReal)
                    {
                        let pre = &self.prepared.data[at..at + sector_real_prepared_len(ax.table)];
                        sector_apply_real(ax.table, ax.offs, pre, true, cot_out, cot_in, scratch);
                    } else {
                        let m = &self.work.mats[gate.u..gate.u + gate.len];
                        kernel_adjoint(
                            geom,
                            &self.tables,
                            k.shape,
                            m,
                            k.conj,
                            cot_out,
                            cot_in,
                            scratch,
                        );
                    }
                }
                if let Some(pl) = plan {
                    if needs_g_in {
                        let r = pl.side(2);
                        let w = &mut self.closed.weights[pl.at[r.start]..pl.at[r.end]];
                        group_weights(
                            geom,
                            s,
                            two,
                            &pl.groups[r],
                            &self.work.cot_in[..glen],
                            psi_in,
                            w,
                        );
                    }
                    let mut coefs = &self.closed.coefs[pl.coef_at..pl.coef_at + pl.coef_len()];
                    for a in &pl.args {
                        let mut d = 0.0;
                        for &gi in &a.groups {
                            let (z, rest) = coefs.split_at(pl.at[gi + 1] - pl.at[gi]);
                            coefs = rest;
                            d +=
                                contract(z, &self.closed.weights[pl.at[gi]..pl.at[gi + 1]], k.conj);
                        }
                        self.work.adj[a.node as usize] += scale * d;
                    }
                }
                if i == 0 {
                    break;
                }
                std::mem::swap(&mut self.work.cot_out, &mut self.work.cot_in);
                if i == head && head > 0 {
                    // rho = psi psi^H: Re <G, d rho> = Re <(G + G^H) psi, d psi>.
                    let d = self.dims.ket_geom.len;
                    dm_cotangent_to_ket(
                        &self.work.cot_out,
                        &self.work.head_ket,
                        &mut self.work.cot_in[..d],
                    );
                    std::mem::swap(&mut self.work.cot_out, &mut self.work.cot_in);
                }
            }
            // The prefix back to its first kernel that takes derivatives: no kernel before
            // that one reads a cotangent (none at all: not even the mode cotangents).
            let takes = |i: usize| {
                takes_derivs(&self.gates[self.kernels[i].gate], self.status.input_derivs)
            };
            let first = (0..p).find(|&i| takes(i)).unwrap_or(p);
            if first < p {
                // psi = v_0 ⊗ ... ⊗ v_{M-1}: Re <g, dpsi> = sum_k Re <g_k, dv_k> with
                // g_k[n] = sum over the other digits of g[..n..] prod_{j != k} conj(v_j[..]).
                let c = self.dims.cutoff;
                let pre = &mut self.prefix;
                let geom = if self.dims.head > 0 {
                    &self.dims.ket_geom
                } else {
                    &self.dims.geom
                };
                mode_cotangents(
                    geom,
                    &pre.vectors,
                    &self.work.cot_out[..geom.len],
                    &mut pre.cots,
                );
                for i in (first..p).rev() {
                    let k = self.kernels[i];
                    let gate = &self.gates[k.gate];
                    let md = gate.modes[0];
                    let shape = one_axis(k.shape);
                    let gm = &mut pre.cots[md * c..(md + 1) * c];
                    let psi_in = &pre.kept[i * c..(i + 1) * c];
                    if takes(i) {
                        let w = &mut self.work.weights[..gate.len];
                        kernel_weights(
                            &pre.geom,
                            &self.tables,
                            shape,
                            gm,
                            psi_in,
                            w,
                            &mut self.work.scratch,
                        );
                        add_arg_derivs(gate, &self.work.mats, w, k.conj, 1.0, &mut self.work.adj);
                    }
                    if i > first {
                        let m = &self.work.mats[gate.u..gate.u + gate.len];
                        let (tmp, ks) = (&mut pre.scratch, &mut self.work.scratch);
                        kernel_adjoint(&pre.geom, &self.tables, shape, m, k.conj, gm, tmp, ks);
                        gm.copy_from_slice(&pre.scratch);
                    }
                }
            }
        }
        // Phase C: everything that is not an output node -> params and inputs.
        self.tape.reverse_nodes(
            &self.work.values,
            &mut self.work.adj,
            &mut LeafGrads {
                inputs: grad_inputs,
                params: grad_params,
                free: &mut [],
                obs: &mut [],
            },
            &self.schedules.rest,
        );
    }
}

/// Whether the reverse pass differentiates `gate`'s arguments: it has some that need a
/// gradient, and they are not input-dependent unless input derivatives were asked for.
fn takes_derivs(gate: &GateInst, input_derivs: bool) -> bool {
    gate.need_grad && (!gate.input_dep || input_derivs)
}

/// `W` of kernel `shape` (see [`crate::exec::kernel`]): `Re <g_out, dA psi_in> = contract(dA, W)`.
fn kernel_weights(
    geom: &Geometry,
    tables: &Tables,
    shape: KShape,
    g: &[C],
    psi_in: &[C],
    w: &mut [C],
    ks: &mut [C],
) {
    match shape {
        KShape::Dense { s, .. } => dense_weights(geom, s, g, psi_in, w, ks),
        KShape::Diag { s } => diag_weights(geom, s, g, psi_in, w),
        KShape::Sector { offs, diff } => {
            let t = if diff { &tables.diff } else { &tables.sum };
            sector_weights(t, &tables.offsets[offs], g, psi_in, w, ks)
        }
        // Only a parametrised joint gate (its own matrix) gets here (`exact`).
        KShape::Joint { map } => joint_weights(geom, &tables.joint[map].axes, g, psi_in, w, ks),
    }
}

/// `out = A^H g` for kernel `shape` with matrix data `m`.
#[allow(clippy::too_many_arguments)]
fn kernel_adjoint(
    geom: &Geometry,
    tables: &Tables,
    shape: KShape,
    m: &[C],
    conj: bool,
    g: &[C],
    out: &mut [C],
    ks: &mut [C],
) {
    match shape {
        KShape::Dense { s, real: true } => dense_real_apply(geom, s, m, true, g, out, ks),
        KShape::Dense { s, .. } => dense_adjoint(geom, s, m, conj, g, out, ks),
        // diag(d)^H g: conj(d) elementwise (conj kernels use d itself).
        KShape::Diag { s } => diag_apply(geom, s, m, !conj, g, out),
        KShape::Sector { offs, diff } => {
            let t = if diff { &tables.diff } else { &tables.sum };
            sector_adjoint(t, &tables.offsets[offs], m, conj, g, out, ks)
        }
        KShape::Joint { map } => {
            let (axes, u) = tables.joint_kernel(map, m);
            joint_apply(geom, axes, u, conj, true, g, out, ks)
        }
    }
}

/// `adj[arg_j] += Re sum dA_j ∘ W` for every argument `j` of `gate` differentiated through
/// its derivative matrix (`GateInst::by_matrix`).
fn add_arg_derivs(gate: &GateInst, mats: &[C], w: &[C], conj: bool, scale: f64, adj: &mut [f64]) {
    let wl = gate.len;
    for (j, &arg) in gate.args.iter().enumerate() {
        if !gate.by_matrix[j] {
            continue;
        }
        let d = &mats[gate.d + j * wl..gate.d + (j + 1) * wl];
        adj[arg as usize] += scale * contract(d, w, conj);
    }
}

/// The cotangent of `psi` from that of `rho = psi psi^H` (`g`, row-major `d x d`):
/// `d rho = d psi psi^H + psi d psi^H` gives `Re <g, d rho> = Re <g psi, d psi> + Re <g^H psi,
/// d psi>`, so `out = (g + g^H) psi`.
fn dm_cotangent_to_ket(g: &[C], psi: &[C], out: &mut [C]) {
    let d = psi.len();
    out.fill(C::new(0.0, 0.0));
    for (i, row) in g.chunks_exact(d).enumerate() {
        // (g psi)_i = sum_j g[i][j] psi_j; (g^H psi)_j += conj(g[i][j]) psi_i.
        let mut acc = C::new(0.0, 0.0);
        let pi = psi[i];
        for (j, (gij, pj)) in row.iter().zip(psi).enumerate() {
            acc += gij * pj;
            out[j] += gij.conj() * pi;
        }
        out[i] += acc;
    }
}

/// `out[k c + n] = sum_{i: digit_k(i) = n} g[i] prod_{j != k} conj(v_j[digit_j(i)])`: the
/// cotangent of mode vector `v_k` of a product state `psi = ⊗ v_j` with state cotangent `g`.
/// The digits of `i` are kept as a running counter (last axis fastest), not recomputed.
fn mode_cotangents(geom: &Geometry, v: &[C], g: &[C], out: &mut [C]) {
    const MAX_AXES: usize = 64;
    let (c, modes) = (geom.c, geom.axes);
    out.fill(C::new(0.0, 0.0));
    if modes == 0 || modes > MAX_AXES || c == 0 {
        // More than 64 axes only fit in memory at cutoff 1, where every vector has one entry.
        if c == 1 {
            for (k, o) in out.iter_mut().enumerate().take(modes) {
                let mut z = g[0];
                for j in (0..modes).filter(|&j| j != k) {
                    z *= v[j].conj();
                }
                *o = z;
            }
        }
        return;
    }
    if modes == 2 {
        // The two-mode case as a plain double loop: the same products and sums in the same
        // order as the general counter below.
        let (v0, v1) = (&v[..c], &v[c..2 * c]);
        let (o0, o1) = out.split_at_mut(c);
        for (d0, grow) in g.chunks_exact(c).enumerate() {
            for (d1, gi) in grow.iter().enumerate() {
                o0[d0] += *gi * v1[d1].conj();
                o1[d1] += *gi * v0[d0].conj();
            }
        }
        return;
    }
    let mut digit = [0usize; MAX_AXES];
    for gi in g.iter() {
        for k in 0..modes {
            let mut z = *gi;
            for j in (0..modes).filter(|&j| j != k) {
                z *= v[j * c + digit[j]].conj();
            }
            out[k * c + digit[k]] += z;
        }
        // Increment the counter, last axis fastest.
        for d in digit[..modes].iter_mut().rev() {
            *d += 1;
            if *d < c {
                break;
            }
            *d = 0;
        }
    }
}
