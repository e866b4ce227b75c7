//! One-hidden-layer tanh MLPs with exact backprop: the classical actor (2-8-2 by default) and
//! the critic (2-32-1).
//!
//! Flat parameter layout: `W1` (hidden x in, row-major), `b1` (hidden), `W2` (out x hidden,
//! row-major), `b2` (out). For 2-8-2 that is 16 + 8 + 16 + 2 = 42 parameters, as in the paper.

use super::policy::PolicyModel;
use super::seed::u64_to_unit;
use rand_chacha::rand_core::Rng;

/// `y = W2 tanh(W1 x + b1) + b2`.
#[derive(Clone, Debug)]
pub struct Mlp {
    pub n_in: usize,
    pub n_hidden: usize,
    pub n_out: usize,
    params: Vec<f64>,
    /// Hidden activations of the last forward (scratch).
    h: Vec<f64>,
    /// Back-propagated hidden gradient (scratch).
    dh: Vec<f64>,
}

impl Mlp {
    /// Total parameter count for the given sizes.
    pub fn count(n_in: usize, n_hidden: usize, n_out: usize) -> usize {
        n_hidden * n_in + n_hidden + n_out * n_hidden + n_out
    }

    /// Zero parameters.
    pub fn zeros(n_in: usize, n_hidden: usize, n_out: usize) -> Self {
        Mlp {
            n_in,
            n_hidden,
            n_out,
            params: vec![0.0; Self::count(n_in, n_hidden, n_out)],
            h: vec![0.0; n_hidden],
            dh: vec![0.0; n_hidden],
        }
    }

    /// Glorot-uniform weights (Keras' default initialiser: U(-l, l), l = sqrt(6/(fan_in+fan_out))),
    /// zero biases, drawn from `rng`.
    pub fn glorot<R: Rng>(n_in: usize, n_hidden: usize, n_out: usize, rng: &mut R) -> Self {
        let mut m = Self::zeros(n_in, n_hidden, n_out);
        let l1 = (6.0 / (n_in + n_hidden) as f64).sqrt();
        let l2 = (6.0 / (n_hidden + n_out) as f64).sqrt();
        let (w1_end, b1_end, w2_end) = m.offsets();
        for w in &mut m.params[..w1_end] {
            *w = (2.0 * u64_to_unit(rng.next_u64()) - 1.0) * l1;
        }
        for w in &mut m.params[b1_end..w2_end] {
            *w = (2.0 * u64_to_unit(rng.next_u64()) - 1.0) * l2;
        }
        m
    }

    /// (end of W1, end of b1, end of W2) in the flat parameter vector.
    fn offsets(&self) -> (usize, usize, usize) {
        let w1 = self.n_hidden * self.n_in;
        let b1 = w1 + self.n_hidden;
        let w2 = b1 + self.n_out * self.n_hidden;
        (w1, b1, w2)
    }

    pub fn params(&self) -> &[f64] {
        &self.params
    }

    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    pub fn set_params(&mut self, p: &[f64]) {
        self.params.copy_from_slice(p);
    }

    /// Forward pass; hidden activations are kept for a following backward.
    pub fn forward(&mut self, x: &[f64], y: &mut [f64]) {
        let (w1e, b1e, w2e) = self.offsets();
        let (w1, rest) = self.params.split_at(w1e);
        let (b1, rest) = rest.split_at(b1e - w1e);
        let (w2, b2) = rest.split_at(w2e - b1e);
        for j in 0..self.n_hidden {
            let row = &w1[j * self.n_in..(j + 1) * self.n_in];
            let a = b1[j] + row.iter().zip(x).map(|(w, xi)| w * xi).sum::<f64>();
            self.h[j] = a.tanh();
        }
        for (o, yo) in y.iter_mut().enumerate().take(self.n_out) {
            let row = &w2[o * self.n_hidden..(o + 1) * self.n_hidden];
            *yo = b2[o] + row.iter().zip(&self.h).map(|(w, h)| w * h).sum::<f64>();
        }
    }

    /// `grad += d(sum_o dy[o] y[o]) / d params` at input `x` (recomputes the forward pass).
    pub fn vjp(&mut self, x: &[f64], dy: &[f64], grad: &mut [f64]) {
        // Forward into the hidden scratch only (output not needed).
        let (w1e, b1e, w2e) = self.offsets();
        for j in 0..self.n_hidden {
            let row = &self.params[j * self.n_in..(j + 1) * self.n_in];
            let a = self.params[w1e + j] + row.iter().zip(x).map(|(w, xi)| w * xi).sum::<f64>();
            self.h[j] = a.tanh();
        }
        // Output layer: dW2[o][j] = dy[o] h[j]; db2[o] = dy[o]; dh[j] = sum_o W2[o][j] dy[o].
        self.dh.iter_mut().for_each(|d| *d = 0.0);
        for (o, &d) in dy.iter().enumerate().take(self.n_out) {
            for j in 0..self.n_hidden {
                grad[b1e + o * self.n_hidden + j] += d * self.h[j];
                self.dh[j] += self.params[b1e + o * self.n_hidden + j] * d;
            }
            grad[w2e + o] += d;
        }
        // tanh' = 1 - h^2; dW1[j][i] = da[j] x[i]; db1[j] = da[j].
        for j in 0..self.n_hidden {
            let da = self.dh[j] * (1.0 - self.h[j] * self.h[j]);
            for (i, &xi) in x.iter().enumerate().take(self.n_in) {
                grad[j * self.n_in + i] += da * xi;
            }
            grad[w1e + j] += da;
        }
    }
}

/// The classical actor: an [`Mlp`] with `num_actions` outputs used directly as logits.
#[derive(Clone, Debug)]
pub struct MlpPolicy {
    pub net: Mlp,
}

impl PolicyModel for MlpPolicy {
    fn num_params(&self) -> usize {
        self.net.params().len()
    }
    fn params(&self) -> &[f64] {
        self.net.params()
    }
    fn set_params(&mut self, params: &[f64]) {
        self.net.set_params(params);
    }
    fn num_actions(&self) -> usize {
        self.net.n_out
    }
    fn logits(&mut self, obs: &[f64], logits: &mut [f64]) {
        self.net.forward(obs, logits);
    }
    fn logits_vjp(&mut self, obs: &[f64], d_logits: &[f64], grad: &mut [f64]) {
        self.net.vjp(obs, d_logits, grad);
    }
    /// The paper's L2 term targets active photonic gates; the classical baseline has none, so
    /// no parameter is penalised.
    fn l2_mask(&self) -> Vec<bool> {
        vec![false; self.num_params()]
    }
    fn describe(&self) -> String {
        format!("mlp:{}", self.net.n_hidden)
    }
}
