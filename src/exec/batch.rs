//! Batch evaluation: B inputs (a PPO minibatch) through one bound circuit. The B states of
//! each step lie side by side, so every bound dense gate is one pass over all of them with its
//! prepared matrices loaded once (the last-axis GEMM gets B times the rows, the other axes B
//! times the blocks); input-dependent, diagonal and sector gates run sample by sample. Each
//! output entry is computed by the same floating-point operations in the same order as in a
//! single evaluation, and the per-sample parameter gradients are added into `grad_params`
//! sample after sample, as a loop of `eval_vjp` does: results are bit-identical to that loop.

use crate::exec::adjoint::{kernel_adjoint, kernel_weights, mode_cotangents};
use crate::exec::compile::{apply_kernel, check_len, one_axis, Circuit, GateInst, KShape};
use crate::exec::kernel::{contract, dense_apply_prepared, dense_prepared_len};
use crate::exec::ExecError;
use crate::ir::tape::{LeafGrads, Leaves};
use num_complex::Complex64 as C;

/// Per-sample buffers of a batch. Sized on the first use of a batch size; `Vec::resize` keeps
/// the capacity, so after the largest batch size has been seen no call allocates.
#[derive(Default)]
pub(crate) struct Batch {
    /// Current batch size (0: never used).
    b: usize,
    /// Per gate, the offset of its matrix and derivatives in one sample's block of `imats`
    /// (input-dependent gates only), and that block's length.
    ioff: Vec<usize>,
    ilen: usize,
    /// Input-dependent gate data (`mats[u..d + len * args]`) per sample.
    imats: Vec<C>,
    /// Kept states, step-major: state `i` of sample `k` at `(i * b + k) * len`.
    states: Vec<C>,
    /// State cotangents of all samples side by side, and the next ones.
    g: Vec<C>,
    g2: Vec<C>,
    /// `J` copies of the states for the dense kernels on slow axes.
    scratch: Vec<C>,
    /// Tape node values and adjoints per sample.
    values: Vec<f64>,
    adj: Vec<f64>,
    inputs: Vec<f64>,
    /// Product-state prefix: final mode vectors and kept inputs per sample.
    pre_v: Vec<C>,
    pre_kept: Vec<C>,
    /// Observable values, adjoints and the observables' expectation terms per sample.
    obs_vals: Vec<f64>,
    obs_adj: Vec<f64>,
    obs_e: Vec<f64>,
    /// Whether the sample's output cotangent reaches the state (else no circuit reverse pass).
    live: Vec<bool>,
}

impl Circuit {
    /// `outs[b * O..(b + 1) * O]` = outputs for `inputs[b * I..(b + 1) * I]`.
    pub fn eval_batch(&mut self, inputs: &[f64], outs: &mut [f64]) -> Result<(), ExecError> {
        let no = self.out_nodes.len();
        let b = self.batch_size(inputs.len())?;
        check_len("batch output slots", b * no, outs.len())?;
        self.batch_forward(inputs, outs, b, false)
    }

    /// Batch outputs and the summed vector-Jacobian product
    /// `sum_b cots[b] . d outs[b] / d params`, added into `grad_params`; per-sample input
    /// gradients into `grad_inputs[b * I..]` (added) when given.
    pub fn eval_vjp_batch(
        &mut self,
        inputs: &[f64],
        cots: &[f64],
        outs: &mut [f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), ExecError> {
        let (ni, no) = (self.n_inputs, self.out_nodes.len());
        let b = self.batch_size(inputs.len())?;
        check_len("batch output slots", b * no, outs.len())?;
        check_len("batch cotangent values", b * no, cots.len())?;
        check_len("parameter gradient slots", self.n_params, grad_params.len())?;
        if let Some(gi) = grad_inputs.as_deref() {
            check_len("batch input gradient slots", b * ni, gi.len())?;
        }
        self.batch_forward(inputs, outs, b, true)?;
        self.batch_reverse(cots, grad_params, grad_inputs);
        Ok(())
    }

    fn batch_size(&self, n: usize) -> Result<usize, ExecError> {
        let ni = self.n_inputs;
        if ni == 0 {
            // Without inputs a batch is a single evaluation.
            return Ok(1);
        }
        if !n.is_multiple_of(ni) {
            return Err(ExecError::Length {
                what: "batch input values (a multiple of the input count)",
                expected: ni * n.div_ceil(ni),
                got: n,
            });
        }
        Ok(n / ni)
    }

    /// Sizes the batch buffers for `b` samples.
    fn batch_ensure(&mut self, b: usize) {
        let bt = &mut self.batch;
        if bt.ioff.len() != self.gates.len() {
            bt.ioff = vec![usize::MAX; self.gates.len()];
            bt.ilen = 0;
            for &gi in &self.input_gates {
                let g = &self.gates[gi];
                bt.ioff[gi] = bt.ilen;
                bt.ilen += g.len * (1 + g.args.len());
            }
        }
        if bt.b == b {
            return;
        }
        bt.b = b;
        let z = C::new(0.0, 0.0);
        let len = self.geom.len;
        let nn = self.values.len();
        bt.imats.resize(b * bt.ilen, z);
        bt.states.resize((self.kernels.len() + 1) * b * len, z);
        bt.g.resize(b * len, z);
        bt.g2.resize(b * len, z);
        bt.scratch.resize(b * len, z);
        bt.values.resize(b * nn, 0.0);
        bt.adj.resize(b * nn, 0.0);
        bt.inputs.resize(b * self.n_inputs, 0.0);
        bt.pre_v.resize(b * self.prefix.v.len(), z);
        bt.pre_kept.resize(b * self.prefix.kept.len(), z);
        bt.obs_vals.resize(b * self.obs_vals.len(), 0.0);
        bt.obs_adj.resize(b * self.obs_adj.len(), 0.0);
        bt.obs_e.resize(b * self.obs.e.len(), 0.0);
        bt.live.resize(b, false);
    }

    /// Forward pass of `b` samples into the batch buffers; writes the outputs.
    fn batch_forward(
        &mut self,
        inputs: &[f64],
        outs: &mut [f64],
        b: usize,
        derivs: bool,
    ) -> Result<(), ExecError> {
        if !self.bound {
            return Err(ExecError::Unbound);
        }
        self.batch_ensure(b);
        let (ni, no, nn) = (self.n_inputs, self.out_nodes.len(), self.values.len());
        let (len, nk, p) = (self.geom.len, self.kernels.len(), self.prefix.len);
        let (vl, kl) = (self.prefix.v.len(), self.prefix.kept.len());
        // Per sample: input-dependent nodes and gates, then the prefix on mode vectors.
        for k in 0..b {
            self.prepare_input(&inputs[k * ni..(k + 1) * ni], derivs)?;
            if p > 0 {
                self.run_prefix();
            }
            let bt = &mut self.batch;
            for &gi in &self.input_gates {
                let g = &self.gates[gi];
                let n = g.len * (1 + g.args.len());
                let o = k * bt.ilen + bt.ioff[gi];
                bt.imats[o..o + n].copy_from_slice(&self.mats[g.u..g.u + n]);
            }
            let dst = &mut bt.states[(p * b + k) * len..(p * b + k + 1) * len];
            if p > 0 {
                dst.copy_from_slice(&self.states[p * len..(p + 1) * len]);
                bt.pre_v[k * vl..(k + 1) * vl].copy_from_slice(&self.prefix.v);
                bt.pre_kept[k * kl..(k + 1) * kl].copy_from_slice(&self.prefix.kept);
            } else {
                dst.copy_from_slice(&self.init);
            }
            bt.values[k * nn..(k + 1) * nn].copy_from_slice(&self.values);
            bt.inputs[k * ni..(k + 1) * ni].copy_from_slice(&self.input);
        }
        // Kernel after kernel over all samples.
        let plen = dense_prepared_len(self.cutoff);
        let bt = &mut self.batch;
        for i in p..nk {
            let kk = self.kernels[i];
            let (done, rest) = bt.states.split_at_mut((i + 1) * b * len);
            let inp = &done[i * b * len..];
            let out = &mut rest[..b * len];
            let at = self.prep_at[i];
            if let (KShape::Dense { s }, true) = (kk.shape, at != usize::MAX) {
                let pre = &self.prep[at..at + plen];
                dense_apply_prepared(&self.geom, s, pre, inp, out, &mut bt.scratch);
                continue;
            }
            let g = &self.gates[kk.gate];
            for k in 0..b {
                let m = gate_data(g, kk.gate, k, &self.mats, &bt.imats, &bt.ioff, bt.ilen);
                let (x, y) = (
                    &inp[k * len..(k + 1) * len],
                    &mut out[k * len..(k + 1) * len],
                );
                let m = &m[..g.len];
                apply_kernel(
                    &self.geom,
                    &self.tables,
                    kk.shape,
                    m,
                    kk.conj,
                    x,
                    y,
                    &mut self.ks,
                );
            }
        }
        // Observables and output nodes per sample.
        let (ns, ne) = (self.obs_vals.len(), self.obs.e.len());
        for k in 0..b {
            let fin = &bt.states[(nk * b + k) * len..(nk * b + k + 1) * len];
            let ov = &mut bt.obs_vals[k * ns..(k + 1) * ns];
            self.obs.values(fin, ov);
            bt.obs_e[k * ne..(k + 1) * ne].copy_from_slice(&self.obs.e);
            let leaves = Leaves {
                inputs: &bt.inputs[k * ni..(k + 1) * ni],
                params: &self.params,
                free: &self.free,
                measured: &[],
                obs: ov,
            };
            let vals = &mut bt.values[k * nn..(k + 1) * nn];
            self.tape.forward_subset(&leaves, vals, &self.out_sched);
            for (o, &n) in outs[k * no..(k + 1) * no].iter_mut().zip(&self.out_nodes) {
                *o = vals[n as usize];
            }
        }
        // Leave the last sample's final state and values where a single evaluation puts them
        // (`final_state`, `mode_stats`).
        let k = b - 1;
        self.states[nk * len..(nk + 1) * len]
            .copy_from_slice(&bt.states[(nk * b + k) * len..(nk * b + k + 1) * len]);
        self.values
            .copy_from_slice(&bt.values[k * nn..(k + 1) * nn]);
        self.obs_vals
            .copy_from_slice(&bt.obs_vals[k * ns..(k + 1) * ns]);
        Ok(())
    }

    /// Reverse pass over the last [`Circuit::batch_forward`] (with derivatives), as
    /// [`Circuit::reverse`] per sample.
    fn batch_reverse(
        &mut self,
        cots: &[f64],
        grad_params: &mut [f64],
        mut grad_inputs: Option<&mut [f64]>,
    ) {
        let bt = &mut self.batch;
        let b = bt.b;
        let (ni, no, nn) = (self.n_inputs, self.out_nodes.len(), self.values.len());
        let (len, nk, p, c) = (
            self.geom.len,
            self.kernels.len(),
            self.prefix.len,
            self.cutoff,
        );
        let (ns, ne) = (self.obs_adj.len(), self.obs.e.len());
        // Phase A per sample: output nodes -> observable adjoints -> state cotangent.
        for k in 0..b {
            let adj = &mut bt.adj[k * nn..(k + 1) * nn];
            adj.fill(0.0);
            for (&n, &cv) in self.out_nodes.iter().zip(&cots[k * no..(k + 1) * no]) {
                adj[n as usize] += cv;
            }
            let oa = &mut bt.obs_adj[k * ns..(k + 1) * ns];
            oa.fill(0.0);
            self.tape.reverse_nodes(
                &bt.values[k * nn..(k + 1) * nn],
                adj,
                &mut LeafGrads {
                    inputs: &mut [],
                    params: &mut [],
                    free: &mut [],
                    obs: oa,
                },
                &self.out_sched,
            );
            self.obs.e.copy_from_slice(&bt.obs_e[k * ne..(k + 1) * ne]);
            let fin = &bt.states[(nk * b + k) * len..(nk * b + k + 1) * len];
            bt.live[k] = self.obs.seed(fin, oa, &mut bt.g[k * len..(k + 1) * len]);
        }
        // Phase B: kernel after kernel, last first. Samples whose cotangent does not reach the
        // state get no weights (a single evaluation skips them); their cotangent rows ride
        // along in the shared dense passes unused.
        let plen = dense_prepared_len(c);
        let any_live = bt.live.iter().any(|&l| l);
        for i in (p..nk).rev().filter(|_| any_live) {
            let kk = self.kernels[i];
            let gate = &self.gates[kk.gate];
            if gate.need_grad && (!gate.input_dep || self.input_derivs) {
                for k in (0..b).filter(|&k| bt.live[k]) {
                    let psi_in = &bt.states[(i * b + k) * len..(i * b + k + 1) * len];
                    let g = &bt.g[k * len..(k + 1) * len];
                    let w = &mut self.w[..gate.len];
                    kernel_weights(
                        &self.geom,
                        &self.tables,
                        kk.shape,
                        g,
                        psi_in,
                        w,
                        &mut self.ks,
                    );
                    let data =
                        gate_data(gate, kk.gate, k, &self.mats, &bt.imats, &bt.ioff, bt.ilen);
                    add_derivs(gate, data, w, kk.conj, &mut bt.adj[k * nn..(k + 1) * nn]);
                }
            }
            if i == 0 {
                break;
            }
            let at = self.prep_at[i];
            if let (KShape::Dense { s }, true) = (kk.shape, at != usize::MAX) {
                // The adjoint's prepared matrices follow the forward ones.
                let pre = &self.prep[at + plen..at + 2 * plen];
                dense_apply_prepared(&self.geom, s, pre, &bt.g, &mut bt.g2, &mut bt.scratch);
            } else {
                for k in (0..b).filter(|&k| bt.live[k]) {
                    let data =
                        gate_data(gate, kk.gate, k, &self.mats, &bt.imats, &bt.ioff, bt.ilen);
                    let (g, g2) = (
                        &bt.g[k * len..(k + 1) * len],
                        &mut bt.g2[k * len..(k + 1) * len],
                    );
                    let m = &data[..gate.len];
                    kernel_adjoint(
                        &self.geom,
                        &self.tables,
                        kk.shape,
                        m,
                        kk.conj,
                        g,
                        g2,
                        &mut self.ks,
                    );
                }
            }
            std::mem::swap(&mut bt.g, &mut bt.g2);
        }
        // The product-state prefix per sample, on mode vectors.
        let (vl, kl) = (self.prefix.v.len(), self.prefix.kept.len());
        for k in (0..b).filter(|&k| p > 0 && bt.live[k]) {
            let pre = &mut self.prefix;
            let v = &bt.pre_v[k * vl..(k + 1) * vl];
            mode_cotangents(&self.geom, v, &bt.g[k * len..(k + 1) * len], &mut pre.g);
            for i in (0..p).rev() {
                let kk = self.kernels[i];
                let gate = &self.gates[kk.gate];
                let md = gate.modes[0];
                let shape = one_axis(kk.shape);
                let gm = &mut pre.g[md * c..(md + 1) * c];
                let psi_in = &bt.pre_kept[k * kl + i * c..k * kl + (i + 1) * c];
                let data = gate_data(gate, kk.gate, k, &self.mats, &bt.imats, &bt.ioff, bt.ilen);
                if gate.need_grad && (!gate.input_dep || self.input_derivs) {
                    let w = &mut self.w[..gate.len];
                    kernel_weights(&pre.geom, &self.tables, shape, gm, psi_in, w, &mut self.ks);
                    add_derivs(gate, data, w, kk.conj, &mut bt.adj[k * nn..(k + 1) * nn]);
                }
                let m = &data[..gate.len];
                let (tmp, ks) = (&mut pre.tmp, &mut self.ks);
                kernel_adjoint(&pre.geom, &self.tables, shape, m, kk.conj, gm, tmp, ks);
                gm.copy_from_slice(&pre.tmp);
            }
        }
        // Phase C per sample, in sample order: the same additions into `grad_params` as a
        // loop of single evaluations.
        for k in 0..b {
            let gi: &mut [f64] = match grad_inputs.as_deref_mut() {
                Some(g) => &mut g[k * ni..(k + 1) * ni],
                None => &mut [],
            };
            self.tape.reverse_nodes(
                &bt.values[k * nn..(k + 1) * nn],
                &mut bt.adj[k * nn..(k + 1) * nn],
                &mut LeafGrads {
                    inputs: gi,
                    params: grad_params,
                    free: &mut [],
                    obs: &mut [],
                },
                &self.nonobs_sched,
            );
        }
    }
}

/// Gate `gi`'s matrix followed by its derivative matrices: sample `k`'s copy for an
/// input-dependent gate, else the bound data.
fn gate_data<'a>(
    g: &GateInst,
    gi: usize,
    k: usize,
    mats: &'a [C],
    imats: &'a [C],
    ioff: &[usize],
    ilen: usize,
) -> &'a [C] {
    let n = g.len * (1 + g.args.len());
    if g.input_dep {
        let o = k * ilen + ioff[gi];
        &imats[o..o + n]
    } else {
        &mats[g.u..g.u + n]
    }
}

/// `adj[arg_j] += Re sum dA_j ∘ W` for every live argument `j` of `gate`, `data` its matrix
/// followed by its derivatives (as `add_arg_derivs` of the single evaluation).
fn add_derivs(gate: &GateInst, data: &[C], w: &[C], conj: bool, adj: &mut [f64]) {
    let wl = gate.len;
    for (j, &arg) in gate.args.iter().enumerate() {
        if !gate.live[j] {
            continue;
        }
        let d = &data[wl + j * wl..wl + (j + 1) * wl];
        adj[arg as usize] += contract(d, w, conj);
    }
}
