//! Action distributions over a policy's outputs (the `ActionDist` trait): the categorical
//! (softmax over logits, the paper's) and the diagonal Gaussian (mean from the policy, a
//! trainable state-independent log standard deviation), each with sampling, log-probability,
//! entropy, both KL directions in closed form, and their exact gradients.
//!
//! Gradients are *accumulated*: `add_*` methods add `coef * d(quantity)` into the gradient
//! with respect to the policy outputs (`gz`, logits or means) and with respect to the
//! distribution's own parameters (`gp`, the log-std; empty for the categorical). Writing
//! `coef * dq` in one place lets PPO combine its terms in a fixed floating-point order.

use super::policy::{log_softmax, sample_categorical, softmax};
use super::seed::u64_to_unit;
use rand_chacha::rand_core::Rng;
use rand_chacha::ChaCha8Rng;

/// `ln(2 pi)`.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// A family of action distributions, set per state from the policy's outputs.
///
/// The trainer stores, per transition, the action (`action_len` numbers) and a *record* of
/// the behaviour distribution (`record_len` numbers) from which the exact KL to the current
/// distribution can be computed later.
pub trait ActionDist: Send {
    /// Short description for logs, e.g. `categorical(2)`.
    fn describe(&self) -> String;
    /// Number of policy outputs read per state (logits, or the Gaussian's means).
    fn input_len(&self) -> usize;
    /// Numbers per stored action (1 for a categorical index; k for a k-dim Gaussian sample).
    fn action_len(&self) -> usize;
    /// Numbers per stored record of the distribution.
    fn record_len(&self) -> usize;
    /// State-independent trainable parameters (the Gaussian's log-std; none for categorical).
    fn params(&self) -> &[f64];
    /// Replace them (`p.len() == params().len()`).
    fn set_params(&mut self, p: &[f64]);
    /// Set the current distribution from the policy outputs `z` (length `input_len`).
    fn set_input(&mut self, z: &[f64]);
    /// Draw an action from the current distribution with `rng`.
    fn sample(&mut self, rng: &mut ChaCha8Rng, action: &mut [f64]);
    /// The most probable action (greedy evaluation).
    fn mode(&self, action: &mut [f64]);
    /// Is `action` one this distribution can have produced (checked on checkpoint load)?
    fn valid_action(&self, action: &[f64]) -> bool;
    /// Write the record of the current distribution.
    fn record(&self, out: &mut [f64]);
    /// `log pi(action)` under the current distribution.
    fn log_prob(&self, action: &[f64]) -> f64;
    /// `log pi_rec(action)` under a recorded distribution.
    fn record_log_prob(&self, record: &[f64], action: &[f64]) -> f64;
    /// Entropy `S[pi]` of the current distribution.
    fn entropy(&self) -> f64;
    /// `KL(pi || pi_rec)`: current distribution against a recorded one (the paper's term).
    fn kl_to(&self, record: &[f64]) -> f64;
    /// `KL(pi_rec || pi)`: recorded distribution against the current one.
    fn kl_from(&self, record: &[f64]) -> f64;
    /// Add `coef * d log pi(action)`.
    fn add_log_prob_grad(&self, action: &[f64], coef: f64, gz: &mut [f64], gp: &mut [f64]);
    /// Add `coef * d S[pi]`.
    fn add_entropy_grad(&self, coef: f64, gz: &mut [f64], gp: &mut [f64]);
    /// Add `coef * d KL(pi || pi_rec)`.
    fn add_kl_to_grad(&self, record: &[f64], coef: f64, gz: &mut [f64], gp: &mut [f64]);
    /// Add `coef * d KL(pi_rec || pi)`.
    fn add_kl_from_grad(&self, record: &[f64], coef: f64, gz: &mut [f64], gp: &mut [f64]);
}

/// `Pr(a) = softmax(z)_a` over `n` actions; the record is the log-probabilities of all `n`.
#[derive(Clone, Debug)]
pub struct Categorical {
    /// `log softmax(z)` of the current input.
    logp: Vec<f64>,
    /// `softmax(z)` (computed directly, as the sampler has always used it).
    probs: Vec<f64>,
}

impl Categorical {
    pub fn new(n: usize) -> Self {
        Categorical {
            logp: vec![0.0; n],
            probs: vec![0.0; n],
        }
    }

    /// `log softmax` of the current input.
    pub fn log_probs(&self) -> &[f64] {
        &self.logp
    }

    fn index(action: &[f64]) -> usize {
        action[0] as usize
    }
}

impl ActionDist for Categorical {
    fn describe(&self) -> String {
        format!("categorical({})", self.logp.len())
    }
    fn input_len(&self) -> usize {
        self.logp.len()
    }
    fn action_len(&self) -> usize {
        1
    }
    fn record_len(&self) -> usize {
        self.logp.len()
    }
    fn params(&self) -> &[f64] {
        &[]
    }
    fn set_params(&mut self, _p: &[f64]) {}
    fn set_input(&mut self, z: &[f64]) {
        log_softmax(z, &mut self.logp);
        softmax(z, &mut self.probs);
    }
    fn sample(&mut self, rng: &mut ChaCha8Rng, action: &mut [f64]) {
        // Inverse CDF on one uniform (one generator word per step).
        action[0] = sample_categorical(&self.probs, u64_to_unit(rng.next_u64())) as f64;
    }
    fn mode(&self, action: &mut [f64]) {
        action[0] = super::policy::argmax(&self.probs) as f64;
    }
    fn valid_action(&self, action: &[f64]) -> bool {
        let a = action[0];
        a >= 0.0 && a.fract() == 0.0 && (a as usize) < self.logp.len()
    }
    fn record(&self, out: &mut [f64]) {
        out.copy_from_slice(&self.logp);
    }
    fn log_prob(&self, action: &[f64]) -> f64 {
        self.logp[Self::index(action)]
    }
    fn record_log_prob(&self, record: &[f64], action: &[f64]) -> f64 {
        record[Self::index(action)]
    }
    /// `-sum_k p_k log p_k` with `p_k = exp(log p_k)`.
    fn entropy(&self) -> f64 {
        let mut ent = 0.0;
        for &l in &self.logp {
            ent -= l.exp() * l;
        }
        ent
    }
    /// `sum_k p_k (log p_k - log q_k)`.
    fn kl_to(&self, record: &[f64]) -> f64 {
        let mut kl = 0.0;
        for (&l, &q) in self.logp.iter().zip(record) {
            kl += l.exp() * (l - q);
        }
        kl
    }
    /// `sum_k q_k (log q_k - log p_k)`.
    fn kl_from(&self, record: &[f64]) -> f64 {
        let mut kl = 0.0;
        for (&l, &q) in self.logp.iter().zip(record) {
            kl += q.exp() * (q - l);
        }
        kl
    }
    /// `d log p_a / dz_k = [k = a] - p_k`.
    fn add_log_prob_grad(&self, action: &[f64], coef: f64, gz: &mut [f64], _gp: &mut [f64]) {
        let a = Self::index(action);
        for (k, (g, &l)) in gz.iter_mut().zip(&self.logp).enumerate() {
            let onehot = if k == a { 1.0 } else { 0.0 };
            *g += coef * (onehot - l.exp());
        }
    }
    /// `dS/dz_k = -p_k (log p_k + S)`.
    fn add_entropy_grad(&self, coef: f64, gz: &mut [f64], _gp: &mut [f64]) {
        let ent = self.entropy();
        for (g, &l) in gz.iter_mut().zip(&self.logp) {
            *g -= coef * l.exp() * (l + ent);
        }
    }
    /// `dKL(p||q)/dz_k = p_k (d_k - KL)`, `d_k = log p_k - log q_k`.
    fn add_kl_to_grad(&self, record: &[f64], coef: f64, gz: &mut [f64], _gp: &mut [f64]) {
        let kl = self.kl_to(record);
        for ((g, &l), &q) in gz.iter_mut().zip(&self.logp).zip(record) {
            *g += coef * l.exp() * ((l - q) - kl);
        }
    }
    /// `dKL(q||p)/dz_k = p_k - q_k`.
    fn add_kl_from_grad(&self, record: &[f64], coef: f64, gz: &mut [f64], _gp: &mut [f64]) {
        for ((g, &l), &q) in gz.iter_mut().zip(&self.logp).zip(record) {
            *g += coef * (l.exp() - q.exp());
        }
    }
}

/// `N(mean, diag(exp(2 log_std)))` over `k` dimensions: the mean from the policy's outputs,
/// the log standard deviation a trainable state-independent vector (CleanRL's continuous PPO).
/// The record is `[mean (k), log_std (k)]`; the stored action is the unclipped sample.
#[derive(Clone, Debug)]
pub struct DiagGaussian {
    log_std: Vec<f64>,
    mean: Vec<f64>,
}

impl DiagGaussian {
    /// `k` dimensions, every log-std starting at `log_std_init`.
    pub fn new(k: usize, log_std_init: f64) -> Self {
        DiagGaussian {
            log_std: vec![log_std_init; k],
            mean: vec![0.0; k],
        }
    }

    /// The mean of the current input.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    fn split(record: &[f64]) -> (&[f64], &[f64]) {
        record.split_at(record.len() / 2)
    }
}

/// A standard normal draw by Box-Muller from two generator words (the cosine branch only,
/// so every draw costs exactly two words and no state is carried between draws).
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // 1 - u lies in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - u64_to_unit(rng.next_u64());
    let u2 = u64_to_unit(rng.next_u64());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl ActionDist for DiagGaussian {
    fn describe(&self) -> String {
        format!("diagonal gaussian({})", self.mean.len())
    }
    fn input_len(&self) -> usize {
        self.mean.len()
    }
    fn action_len(&self) -> usize {
        self.mean.len()
    }
    fn record_len(&self) -> usize {
        2 * self.mean.len()
    }
    fn params(&self) -> &[f64] {
        &self.log_std
    }
    fn set_params(&mut self, p: &[f64]) {
        self.log_std.copy_from_slice(p);
    }
    fn set_input(&mut self, z: &[f64]) {
        self.mean.copy_from_slice(z);
    }
    fn sample(&mut self, rng: &mut ChaCha8Rng, action: &mut [f64]) {
        for ((a, &m), &l) in action.iter_mut().zip(&self.mean).zip(&self.log_std) {
            *a = m + l.exp() * standard_normal(rng);
        }
    }
    fn mode(&self, action: &mut [f64]) {
        action.copy_from_slice(&self.mean);
    }
    fn valid_action(&self, action: &[f64]) -> bool {
        action.iter().all(|a| a.is_finite())
    }
    fn record(&self, out: &mut [f64]) {
        let k = self.mean.len();
        out[..k].copy_from_slice(&self.mean);
        out[k..].copy_from_slice(&self.log_std);
    }
    /// `sum_i -(a_i - m_i)^2 / (2 s_i^2) - log s_i - ln(2 pi) / 2`.
    fn log_prob(&self, action: &[f64]) -> f64 {
        gaussian_log_prob(&self.mean, &self.log_std, action)
    }
    fn record_log_prob(&self, record: &[f64], action: &[f64]) -> f64 {
        let (m, l) = Self::split(record);
        gaussian_log_prob(m, l, action)
    }
    /// `sum_i log s_i + (1 + ln 2 pi) / 2`.
    fn entropy(&self) -> f64 {
        self.log_std.iter().map(|l| l + 0.5 * (1.0 + LN_2PI)).sum()
    }
    /// `sum_i log(s0_i / s_i) + (s_i^2 + (m_i - m0_i)^2) / (2 s0_i^2) - 1/2`.
    fn kl_to(&self, record: &[f64]) -> f64 {
        let (m0, l0) = Self::split(record);
        gaussian_kl(&self.mean, &self.log_std, m0, l0)
    }
    fn kl_from(&self, record: &[f64]) -> f64 {
        let (m0, l0) = Self::split(record);
        gaussian_kl(m0, l0, &self.mean, &self.log_std)
    }
    /// `d/dm_i = (a_i - m_i) / s_i^2`, `d/dlog s_i = (a_i - m_i)^2 / s_i^2 - 1`.
    fn add_log_prob_grad(&self, action: &[f64], coef: f64, gz: &mut [f64], gp: &mut [f64]) {
        for i in 0..self.mean.len() {
            let var = (2.0 * self.log_std[i]).exp();
            let d = action[i] - self.mean[i];
            gz[i] += coef * d / var;
            gp[i] += coef * (d * d / var - 1.0);
        }
    }
    /// `dS/dlog s_i = 1`; the entropy does not depend on the mean.
    fn add_entropy_grad(&self, coef: f64, _gz: &mut [f64], gp: &mut [f64]) {
        for g in gp.iter_mut().take(self.log_std.len()) {
            *g += coef;
        }
    }
    /// `d/dm_i = (m_i - m0_i) / s0_i^2`, `d/dlog s_i = s_i^2 / s0_i^2 - 1`.
    fn add_kl_to_grad(&self, record: &[f64], coef: f64, gz: &mut [f64], gp: &mut [f64]) {
        let (m0, l0) = Self::split(record);
        for i in 0..self.mean.len() {
            let var0 = (2.0 * l0[i]).exp();
            let var = (2.0 * self.log_std[i]).exp();
            gz[i] += coef * (self.mean[i] - m0[i]) / var0;
            gp[i] += coef * (var / var0 - 1.0);
        }
    }
    /// `d/dm_i = (m_i - m0_i) / s_i^2`, `d/dlog s_i = 1 - (s0_i^2 + (m_i - m0_i)^2) / s_i^2`.
    fn add_kl_from_grad(&self, record: &[f64], coef: f64, gz: &mut [f64], gp: &mut [f64]) {
        let (m0, l0) = Self::split(record);
        for i in 0..self.mean.len() {
            let var0 = (2.0 * l0[i]).exp();
            let var = (2.0 * self.log_std[i]).exp();
            let d = self.mean[i] - m0[i];
            gz[i] += coef * d / var;
            gp[i] += coef * (1.0 - (var0 + d * d) / var);
        }
    }
}

/// Log-density of `a` under `N(m, diag(exp(2 l)))`.
pub fn gaussian_log_prob(m: &[f64], l: &[f64], a: &[f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..m.len() {
        let d = a[i] - m[i];
        s += -d * d / (2.0 * (2.0 * l[i]).exp()) - l[i] - 0.5 * LN_2PI;
    }
    s
}

/// `KL(N(m1, s1^2) || N(m2, s2^2))` summed over independent dimensions, `s = exp(l)`.
pub fn gaussian_kl(m1: &[f64], l1: &[f64], m2: &[f64], l2: &[f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..m1.len() {
        let d = m1[i] - m2[i];
        s += l2[i] - l1[i] + ((2.0 * l1[i]).exp() + d * d) / (2.0 * (2.0 * l2[i]).exp()) - 0.5;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::rand_core::SeedableRng;

    /// Central differences of `f` at `x` in every coordinate.
    fn fd(x: &[f64], f: &dyn Fn(&[f64]) -> f64) -> Vec<f64> {
        let h = 1e-6;
        (0..x.len())
            .map(|i| {
                let (mut p, mut m) = (x.to_vec(), x.to_vec());
                p[i] += h;
                m[i] -= h;
                (f(&p) - f(&m)) / (2.0 * h)
            })
            .collect()
    }

    fn close(a: &[f64], b: &[f64], tol: f64) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < tol, "{a:?} vs {b:?}");
        }
    }

    /// The quantities of a distribution as functions of (z, params), with gradients checked
    /// against central differences in both.
    /// Builds a distribution at inputs `z` and parameters `p`.
    type Make = dyn Fn(&[f64], &[f64]) -> Box<dyn ActionDist>;

    fn check_grads(make: &Make, z: &[f64], p: &[f64]) {
        let d = make(z, p);
        let mut action = vec![0.0; d.action_len()];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        make(z, p).sample(&mut rng, &mut action);
        // A record from a nearby distribution.
        let zr: Vec<f64> = z.iter().map(|v| v * 0.8 + 0.1).collect();
        let pr: Vec<f64> = p.iter().map(|v| v - 0.2).collect();
        let mut record = vec![0.0; d.record_len()];
        make(&zr, &pr).record(&mut record);
        type Quantity<'a> = (
            &'a str,
            Box<dyn Fn(&dyn ActionDist) -> f64 + 'a>,
            Box<dyn Fn(&dyn ActionDist, &mut [f64], &mut [f64]) + 'a>,
        );
        let quantities: Vec<Quantity> = vec![
            (
                "log_prob",
                Box::new(|d| d.log_prob(&action)),
                Box::new(|d, gz, gp| d.add_log_prob_grad(&action, 1.0, gz, gp)),
            ),
            (
                "entropy",
                Box::new(|d| d.entropy()),
                Box::new(|d, gz, gp| d.add_entropy_grad(1.0, gz, gp)),
            ),
            (
                "kl_to",
                Box::new(|d| d.kl_to(&record)),
                Box::new(|d, gz, gp| d.add_kl_to_grad(&record, 1.0, gz, gp)),
            ),
            (
                "kl_from",
                Box::new(|d| d.kl_from(&record)),
                Box::new(|d, gz, gp| d.add_kl_from_grad(&record, 1.0, gz, gp)),
            ),
        ];
        for (name, value, grad) in &quantities {
            let (mut gz, mut gp) = (vec![0.0; z.len()], vec![0.0; p.len()]);
            grad(d.as_ref(), &mut gz, &mut gp);
            let fz = fd(z, &|zz| value(make(zz, p).as_ref()));
            let fp = fd(p, &|pp| value(make(z, pp).as_ref()));
            for (a, b) in gz.iter().zip(&fz).chain(gp.iter().zip(&fp)) {
                assert!(
                    (a - b).abs() < 1e-7,
                    "{name}: {gz:?} {gp:?} vs fd {fz:?} {fp:?}"
                );
            }
        }
    }

    fn categorical(z: &[f64], _p: &[f64]) -> Box<dyn ActionDist> {
        let mut d = Categorical::new(z.len());
        d.set_input(z);
        Box::new(d)
    }

    fn gaussian(z: &[f64], p: &[f64]) -> Box<dyn ActionDist> {
        let mut d = DiagGaussian::new(z.len(), 0.0);
        d.set_params(p);
        d.set_input(z);
        Box::new(d)
    }

    #[test]
    fn categorical_gradients_match_finite_differences() {
        check_grads(&categorical, &[0.3, -0.7, 1.1], &[]);
        check_grads(&categorical, &[2.0, 0.0], &[]);
    }

    #[test]
    fn gaussian_gradients_match_finite_differences() {
        check_grads(&gaussian, &[0.3, -0.7], &[-0.4, 0.25]);
        check_grads(&gaussian, &[1.5], &[0.6]);
    }

    #[test]
    fn categorical_values_match_hand_computation() {
        // p = softmax(ln 1, ln 3) = (1/4, 3/4); q = (1/2, 1/2).
        let d = categorical(&[0.0, 3f64.ln()], &[]);
        let q = [0.5f64.ln(), 0.5f64.ln()];
        let (p0, p1) = (0.25f64, 0.75f64);
        assert!((d.log_prob(&[1.0]) - p1.ln()).abs() < 1e-15);
        assert!((d.entropy() + p0 * p0.ln() + p1 * p1.ln()).abs() < 1e-15);
        let kl_pq = p0 * (p0 / 0.5).ln() + p1 * (p1 / 0.5).ln();
        let kl_qp = 0.5 * (0.5 / p0).ln() + 0.5 * (0.5 / p1).ln();
        assert!((d.kl_to(&q) - kl_pq).abs() < 1e-15);
        assert!((d.kl_from(&q) - kl_qp).abs() < 1e-15);
        assert!(d.valid_action(&[1.0]) && !d.valid_action(&[2.0]) && !d.valid_action(&[0.5]));
    }

    #[test]
    fn gaussian_closed_forms_match_numerical_integrals() {
        // One dimension: the entropy and both KLs against trapezoidal integrals of the
        // densities (independent of the closed forms), and log_prob against the density.
        let (m, l, m0, l0) = (0.4f64, -0.3f64, -0.2f64, 0.1f64);
        let d = gaussian(&[m], &[l]);
        let rec = [m0, l0];
        let dens = |x: f64, m: f64, l: f64| {
            let s = l.exp();
            (-(x - m) * (x - m) / (2.0 * s * s)).exp() / (s * (2.0 * std::f64::consts::PI).sqrt())
        };
        let (lo, hi, n) = (-12.0, 12.0, 200_000);
        let h = (hi - lo) / n as f64;
        let (mut ent, mut kl_to, mut kl_from) = (0.0, 0.0, 0.0);
        for i in 0..=n {
            let x = lo + h * i as f64;
            let w = if i == 0 || i == n { 0.5 * h } else { h };
            let (p, q) = (dens(x, m, l), dens(x, m0, l0));
            if p > 0.0 && q > 0.0 {
                ent -= w * p * p.ln();
                kl_to += w * p * (p / q).ln();
                kl_from += w * q * (q / p).ln();
            }
        }
        assert!((d.entropy() - ent).abs() < 1e-8, "{} vs {ent}", d.entropy());
        assert!((d.kl_to(&rec) - kl_to).abs() < 1e-8);
        assert!((d.kl_from(&rec) - kl_from).abs() < 1e-8);
        assert!((d.log_prob(&[0.9]) - dens(0.9, m, l).ln()).abs() < 1e-13);
        assert!((d.record_log_prob(&rec, &[0.9]) - dens(0.9, m0, l0).ln()).abs() < 1e-13);
        assert!(
            d.kl_to(&[m, l]).abs() < 1e-15,
            "KL of a distribution to itself"
        );
    }

    #[test]
    fn gaussian_samples_have_the_stated_moments() {
        let mut d = DiagGaussian::new(2, 0.0);
        d.set_params(&[0.5f64.ln(), 2f64.ln()]);
        d.set_input(&[1.0, -3.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 200_000;
        let (mut s, mut s2) = ([0.0; 2], [0.0; 2]);
        let mut a = [0.0; 2];
        for _ in 0..n {
            d.sample(&mut rng, &mut a);
            for i in 0..2 {
                s[i] += a[i];
                s2[i] += a[i] * a[i];
            }
        }
        for (i, (m, sd)) in [(1.0, 0.5), (-3.0, 2.0)].into_iter().enumerate() {
            let mean = s[i] / n as f64;
            let var = s2[i] / n as f64 - mean * mean;
            // 5 standard errors of the mean and of the variance.
            assert!((mean - m).abs() < 5.0 * sd / (n as f64).sqrt(), "{mean}");
            assert!(
                (var - sd * sd).abs() < 5.0 * sd * sd * (2.0 / n as f64).sqrt(),
                "{var}"
            );
        }
    }

    #[test]
    fn gradients_accumulate_with_their_coefficient() {
        let d = gaussian(&[0.2, 0.1], &[0.0, -0.5]);
        let rec = [0.0, 0.3, 0.1, 0.2];
        let (mut gz, mut gp) = ([0.0; 2], [0.0; 2]);
        d.add_kl_to_grad(&rec, 1.0, &mut gz, &mut gp);
        let (mut gz3, mut gp3) = (gz, gp);
        d.add_kl_to_grad(&rec, 2.0, &mut gz3, &mut gp3);
        close(&gz3, &gz.map(|g| 3.0 * g), 1e-15);
        close(&gp3, &gp.map(|g| 3.0 * g), 1e-15);
    }
}
