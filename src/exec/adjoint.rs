//! The reverse pass: from an output cotangent to d/d(params) and d/d(inputs) through the
//! observables, every kept intermediate state (adjoint kernel applications) and the tape.

use crate::exec::compile::{check_len, Circuit, KShape};
use crate::exec::kernel::{
    contract, dense_adjoint, dense_weights, diag_weights, sector_adjoint, sector_weights,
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
        check_len("output slots", self.out_nodes.len(), out.len())?;
        check_len("cotangent values", self.out_nodes.len(), cot.len())?;
        check_len("parameter gradient slots", self.n_params, grad_params.len())?;
        if let Some(gi) = grad_inputs.as_deref() {
            check_len("input gradient slots", self.n_inputs, gi.len())?;
        }
        self.prepare_input(input, true)?;
        self.run_states();
        self.finish_outputs(out);
        self.reverse(cot, grad_params, grad_inputs.unwrap_or(&mut []));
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
        let n_out = self.out_nodes.len();
        check_len("output slots", n_out, out.len())?;
        check_len("Jacobian slots", n_out * self.n_params, jac.len())?;
        if let Some(ji) = jac_inputs.as_deref() {
            check_len("input Jacobian slots", n_out * self.n_inputs, ji.len())?;
        }
        self.prepare_input(input, true)?;
        self.run_states();
        self.finish_outputs(out);
        jac.fill(0.0);
        if let Some(ji) = jac_inputs.as_deref_mut() {
            ji.fill(0.0);
        }
        // One reverse pass per output row; the kept states serve every row.
        let mut cot = std::mem::take(&mut self.obs_adj_cot);
        cot.clear();
        cot.resize(n_out, 0.0);
        for i in 0..n_out {
            cot[i] = 1.0;
            let row = &mut jac[i * self.n_params..(i + 1) * self.n_params];
            let irow: &mut [f64] = match jac_inputs.as_deref_mut() {
                Some(ji) => &mut ji[i * self.n_inputs..(i + 1) * self.n_inputs],
                None => &mut [],
            };
            self.reverse(&cot, row, irow);
            cot[i] = 0.0;
        }
        self.obs_adj_cot = cot;
        Ok(())
    }

    /// Reverse pass over the last forward evaluation (which built derivative matrices).
    pub(crate) fn reverse(
        &mut self,
        cot: &[f64],
        grad_params: &mut [f64],
        grad_inputs: &mut [f64],
    ) {
        self.adj.fill(0.0);
        for (&n, &c) in self.out_nodes.iter().zip(cot) {
            self.adj[n as usize] += c;
        }
        // Phase A: output nodes (over observables) -> observable adjoints.
        self.obs_adj.fill(0.0);
        self.tape.reverse_nodes(
            &self.values,
            &mut self.adj,
            &mut LeafGrads {
                inputs: &mut [],
                params: &mut [],
                free: &mut [],
                obs: &mut self.obs_adj,
            },
            &self.out_sched,
        );
        // Phase B: the circuit, last kernel first.
        let len = self.geom.len;
        let nk = self.kernels.len();
        let fin = &self.states[nk * len..(nk + 1) * len];
        if self.obs.seed(fin, &self.obs_adj, &mut self.g) {
            for i in (0..nk).rev() {
                let k = self.kernels[i];
                let gate = &self.gates[k.gate];
                let psi_in = &self.states[i * len..(i + 1) * len];
                let has_derivs = gate.need_grad && (!gate.input_dep || self.input_derivs);
                if has_derivs {
                    let wl = gate.len;
                    let w = &mut self.w[..wl];
                    match k.shape {
                        KShape::Dense { s } => dense_weights(&self.geom, s, &self.g, psi_in, w),
                        KShape::Diag { s } => diag_weights(&self.geom, s, &self.g, psi_in, w),
                        KShape::Sector { offs, diff } => {
                            let t = if diff {
                                &self.tables.diff
                            } else {
                                &self.tables.sum
                            };
                            sector_weights(t, &self.tables.offsets[offs], &self.g, psi_in, w)
                        }
                    }
                    for (j, &arg) in gate.args.iter().enumerate() {
                        let d = &self.mats[gate.d + j * wl..gate.d + (j + 1) * wl];
                        self.adj[arg as usize] += contract(d, w, k.conj);
                    }
                }
                if i == 0 {
                    break;
                }
                let m = &self.mats[gate.u..gate.u + gate.len];
                match k.shape {
                    KShape::Dense { s } => {
                        dense_adjoint(&self.geom, s, m, k.conj, &self.g, &mut self.g2)
                    }
                    KShape::Diag { s } => {
                        // diag(d)^H g: conj(d) elementwise (conj kernels use d itself).
                        crate::exec::kernel::diag_apply(
                            &self.geom,
                            s,
                            m,
                            !k.conj,
                            &self.g,
                            &mut self.g2,
                        )
                    }
                    KShape::Sector { offs, diff } => {
                        let t = if diff {
                            &self.tables.diff
                        } else {
                            &self.tables.sum
                        };
                        sector_adjoint(
                            t,
                            &self.tables.offsets[offs],
                            m,
                            k.conj,
                            &self.g,
                            &mut self.g2,
                        )
                    }
                }
                std::mem::swap(&mut self.g, &mut self.g2);
            }
        }
        let _: &[C] = &self.g;
        // Phase C: everything that is not an output node -> params and inputs.
        self.tape.reverse_nodes(
            &self.values,
            &mut self.adj,
            &mut LeafGrads {
                inputs: grad_inputs,
                params: grad_params,
                free: &mut [],
                obs: &mut [],
            },
            &self.nonobs_sched,
        );
    }
}
