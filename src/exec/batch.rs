//! Batch evaluation: B inputs (a PPO minibatch) through one bound circuit, sharing every
//! input-independent gate matrix and all workspaces.

use crate::exec::circuit::{check_len, Circuit};
use crate::exec::ExecError;

impl Circuit {
    /// `outs[b * O..(b + 1) * O]` = outputs for `inputs[b * I..(b + 1) * I]`.
    pub fn eval_batch(&mut self, inputs: &[f64], outs: &mut [f64]) -> Result<(), ExecError> {
        let (ni, no) = (self.signature.n_inputs, self.signature.out_nodes.len());
        let b = self.batch_size(inputs.len())?;
        check_len("batch output slots", b * no, outs.len())?;
        for k in 0..b {
            let x = &inputs[k * ni..(k + 1) * ni];
            self.eval(x, &mut outs[k * no..(k + 1) * no])?;
        }
        Ok(())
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
        mut grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), ExecError> {
        let (ni, no) = (self.signature.n_inputs, self.signature.out_nodes.len());
        let b = self.batch_size(inputs.len())?;
        check_len("batch output slots", b * no, outs.len())?;
        check_len("batch cotangent values", b * no, cots.len())?;
        if let Some(gi) = grad_inputs.as_deref() {
            check_len("batch input gradient slots", b * ni, gi.len())?;
        }
        for k in 0..b {
            let x = &inputs[k * ni..(k + 1) * ni];
            let gi = grad_inputs
                .as_deref_mut()
                .map(|g| &mut g[k * ni..(k + 1) * ni]);
            self.eval_vjp(
                x,
                &cots[k * no..(k + 1) * no],
                &mut outs[k * no..(k + 1) * no],
                grad_params,
                gi,
            )?;
        }
        Ok(())
    }

    fn batch_size(&self, n: usize) -> Result<usize, ExecError> {
        let ni = self.signature.n_inputs;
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
}
