//! PPO pieces and the update: GAE with bootstrapping on truncation only, advantage
//! normalisation, the paper's per-sample objective (clipped surrogate - beta * exact KL +
//! c2 * entropy) with its exact logit gradient, L2 on masked parameters, and the minibatch loop.

use super::adam::Adam;
use super::mlp::Mlp;
use super::policy::{log_softmax, PolicyModel};
use super::seed::u64_to_unit;
use rand_chacha::rand_core::Rng;
use serde::{Deserialize, Serialize};

/// PPO hyperparameters used by the update (a subset of the run config).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PpoParams {
    pub clip_eps: f64,
    pub beta: f64,
    pub c2: f64,
    pub alpha: f64,
    pub gamma: f64,
    pub lam: f64,
    pub epochs: usize,
    pub minibatch: usize,
    pub normalize_adv: bool,
}

/// Generalised advantage estimation (Schulman et al. 2016):
/// `delta_t = r_t + gamma * (1 - terminated_t) * V(s'_t) - V(s_t)`,
/// `A_t = delta_t + gamma * lam * (1 - end_t) * A_{t+1}`,
/// where `end_t` marks the last transition of an episode (terminated or truncated) or of the
/// buffer. Truncated and buffer-final transitions therefore bootstrap with `V(s'_t)`; terminal
/// ones do not. Returns (lambda-returns) are `A_t + V(s_t)`.
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f64],
    values: &[f64],
    next_values: &[f64],
    terminated: &[bool],
    ends: &[bool],
    gamma: f64,
    lam: f64,
    adv: &mut [f64],
    returns: &mut [f64],
) {
    let n = rewards.len();
    let mut next_adv = 0.0;
    for t in (0..n).rev() {
        let boot = if terminated[t] { 0.0 } else { next_values[t] };
        let delta = rewards[t] + gamma * boot - values[t];
        let carry = if ends[t] || t + 1 == n { 0.0 } else { next_adv };
        adv[t] = delta + gamma * lam * carry;
        returns[t] = adv[t] + values[t];
        next_adv = adv[t];
    }
}

/// In place `(A - mean) / (std + 1e-8)` with the population standard deviation.
pub fn normalize(adv: &mut [f64]) {
    let n = adv.len();
    if n == 0 {
        return;
    }
    let mean = adv.iter().sum::<f64>() / n as f64;
    let var = adv.iter().map(|a| (a - mean) * (a - mean)).sum::<f64>() / n as f64;
    let sd = var.sqrt();
    for a in adv.iter_mut() {
        *a = (*a - mean) / (sd + 1e-8);
    }
}

/// Per-sample pieces of the objective.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleTerms {
    /// `min(r A, clip(r, 1-eps, 1+eps) A)`.
    pub surrogate: f64,
    /// Exact `KL(pi_theta || pi_old)`.
    pub kl: f64,
    /// `S[pi_theta]`.
    pub entropy: f64,
    /// `r = pi_theta(a) / pi_old(a)`.
    pub ratio: f64,
    /// `|r - 1| > eps`.
    pub clipped: bool,
}

/// The per-sample objective `J = surrogate - beta KL + c2 S` at logits `z` and its gradient
/// `dj[k] = dJ/dz_k`, with `p = softmax(z)`, `q` the old policy, `a` the taken action:
/// - surrogate (when the unclipped term is the minimum): `A r (e_a - p)`, else 0;
/// - KL: `dKL/dz_k = p_k (d_k - KL)`, `d_k = log p_k - log q_k`;
/// - entropy: `dS/dz_k = -p_k (log p_k + S)`.
///
/// `logp` is scratch of the logits' length.
#[allow(clippy::too_many_arguments)]
pub fn sample_objective(
    z: &[f64],
    action: usize,
    old_logp: &[f64],
    adv: f64,
    p: &PpoParams,
    logp: &mut [f64],
    dj: &mut [f64],
) -> SampleTerms {
    log_softmax(z, logp);
    let ratio = (logp[action] - old_logp[action]).exp();
    let clipped_r = ratio.clamp(1.0 - p.clip_eps, 1.0 + p.clip_eps);
    let unclipped_obj = ratio * adv;
    let clipped_obj = clipped_r * adv;
    let use_unclipped = unclipped_obj <= clipped_obj;
    let surrogate = unclipped_obj.min(clipped_obj);
    let mut kl = 0.0;
    let mut ent = 0.0;
    for k in 0..z.len() {
        let pk = logp[k].exp();
        kl += pk * (logp[k] - old_logp[k]);
        ent -= pk * logp[k];
    }
    for k in 0..z.len() {
        let pk = logp[k].exp();
        let mut g = 0.0;
        if use_unclipped {
            let onehot = if k == action { 1.0 } else { 0.0 };
            g += adv * ratio * (onehot - pk);
        }
        g -= p.beta * pk * ((logp[k] - old_logp[k]) - kl);
        g -= p.c2 * pk * (logp[k] + ent);
        dj[k] = g;
    }
    SampleTerms {
        surrogate,
        kl,
        entropy: ent,
        ratio,
        clipped: (ratio - 1.0).abs() > p.clip_eps,
    }
}

/// `alpha * sum_{mask} theta^2` and its gradient added into `grad`.
pub fn l2_penalty(params: &[f64], mask: &[bool], alpha: f64, grad: &mut [f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..params.len() {
        if mask[i] {
            s += params[i] * params[i];
            grad[i] += 2.0 * alpha * params[i];
        }
    }
    alpha * s
}

/// Transitions collected since the last update, in flat arrays (no per-step allocation once
/// the capacity is reserved).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Buffer {
    pub obs_dim: usize,
    pub num_actions: usize,
    pub obs: Vec<f64>,
    pub next_obs: Vec<f64>,
    pub actions: Vec<usize>,
    /// log pi_old(.|s) for every action (exact KL needs the whole distribution).
    pub old_logp: Vec<f64>,
    pub rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    /// Last transition of its episode (terminated or truncated).
    pub ends: Vec<bool>,
}

impl Buffer {
    pub fn new(obs_dim: usize, num_actions: usize, capacity: usize) -> Self {
        Buffer {
            obs_dim,
            num_actions,
            obs: Vec::with_capacity(capacity * obs_dim),
            next_obs: Vec::with_capacity(capacity * obs_dim),
            actions: Vec::with_capacity(capacity),
            old_logp: Vec::with_capacity(capacity * num_actions),
            rewards: Vec::with_capacity(capacity),
            terminated: Vec::with_capacity(capacity),
            ends: Vec::with_capacity(capacity),
        }
    }

    pub fn len(&self) -> usize {
        self.actions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        obs: &[f64],
        action: usize,
        logp: &[f64],
        reward: f64,
        next_obs: &[f64],
        terminated: bool,
        end: bool,
    ) {
        self.obs.extend_from_slice(obs);
        self.next_obs.extend_from_slice(next_obs);
        self.actions.push(action);
        self.old_logp.extend_from_slice(logp);
        self.rewards.push(reward);
        self.terminated.push(terminated);
        self.ends.push(end);
    }

    pub fn clear(&mut self) {
        self.obs.clear();
        self.next_obs.clear();
        self.actions.clear();
        self.old_logp.clear();
        self.rewards.clear();
        self.terminated.clear();
        self.ends.clear();
    }

    fn obs_at(&self, i: usize) -> &[f64] {
        &self.obs[i * self.obs_dim..(i + 1) * self.obs_dim]
    }
}

/// Means over the minibatch steps of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// `-mean(surrogate)`.
    pub policy_loss: f64,
    /// `mean((V - R)^2)`.
    pub value_loss: f64,
    pub entropy: f64,
    /// `mean((r - 1) - ln r)` (Schulman's k3 estimator of KL(old || new)).
    pub approx_kl: f64,
    pub clip_fraction: f64,
    /// Minibatch steps applied / skipped for a non-finite loss or gradient.
    pub steps: usize,
    pub skipped: usize,
}

/// Scratch reused across updates (sized on first use).
#[derive(Default)]
pub struct Scratch {
    values: Vec<f64>,
    next_values: Vec<f64>,
    adv: Vec<f64>,
    returns: Vec<f64>,
    idx: Vec<usize>,
    agrad: Vec<f64>,
    cgrad: Vec<f64>,
    dlogits: Vec<f64>,
    z: Vec<f64>,
    logp: Vec<f64>,
    mask: Vec<bool>,
    pbuf: Vec<f64>,
}

/// Fisher-Yates shuffle driven by `rng` (deterministic for a given generator state).
pub fn shuffle<R: Rng>(idx: &mut [usize], rng: &mut R) {
    for i in (1..idx.len()).rev() {
        let j = ((u64_to_unit(rng.next_u64()) * (i + 1) as f64) as usize).min(i);
        idx.swap(i, j);
    }
}

/// One PPO update on `buf`: `epochs` passes over shuffled minibatches; per minibatch one Adam
/// step for the actor on `-mean(J) + alpha * L2` and one for the critic on `mean((V-R)^2)`.
/// A minibatch whose loss or gradient is not finite changes nothing and is counted.
#[allow(clippy::too_many_arguments)]
pub fn update<R: Rng>(
    actor: &mut dyn PolicyModel,
    critic: &mut Mlp,
    actor_opt: &mut Adam,
    critic_opt: &mut Adam,
    buf: &Buffer,
    p: &PpoParams,
    rng: &mut R,
    s: &mut Scratch,
) -> UpdateStats {
    let n = buf.len();
    let na = buf.num_actions;
    let mut stats = UpdateStats::default();
    if n == 0 {
        return stats;
    }
    s.values.resize(n, 0.0);
    s.next_values.resize(n, 0.0);
    s.adv.resize(n, 0.0);
    s.returns.resize(n, 0.0);
    let mut v1 = [0.0];
    for t in 0..n {
        critic.forward(buf.obs_at(t), &mut v1);
        s.values[t] = v1[0];
        critic.forward(
            &buf.next_obs[t * buf.obs_dim..(t + 1) * buf.obs_dim],
            &mut v1,
        );
        s.next_values[t] = v1[0];
    }
    gae(
        &buf.rewards,
        &s.values,
        &s.next_values,
        &buf.terminated,
        &buf.ends,
        p.gamma,
        p.lam,
        &mut s.adv,
        &mut s.returns,
    );
    if p.normalize_adv {
        normalize(&mut s.adv);
    }
    s.idx.clear();
    s.idx.extend(0..n);
    s.agrad.resize(actor.num_params(), 0.0);
    s.cgrad.resize(critic.params().len(), 0.0);
    s.dlogits.resize(na, 0.0);
    s.z.resize(na, 0.0);
    s.logp.resize(na, 0.0);
    if s.mask.len() != actor.num_params() {
        s.mask = actor.l2_mask();
    }
    let mb = p.minibatch.max(1);
    let mut nmb = 0usize;
    for _ in 0..p.epochs {
        shuffle(&mut s.idx, rng);
        for chunk in s.idx.chunks(mb) {
            let b = chunk.len() as f64;
            s.agrad.iter_mut().for_each(|g| *g = 0.0);
            s.cgrad.iter_mut().for_each(|g| *g = 0.0);
            let (mut surr, mut ent, mut akl, mut clipn, mut j_sum) = (0.0, 0.0, 0.0, 0.0, 0.0);
            // Per sample: logits, the objective's cotangent, then the reverse pass over the
            // same forward evaluation (gradients summed in sample order).
            for &t in chunk {
                actor.logits_for_vjp(buf.obs_at(t), &mut s.z);
                let dj = &mut s.dlogits[..na];
                let terms = sample_objective(
                    &s.z,
                    buf.actions[t],
                    &buf.old_logp[t * na..(t + 1) * na],
                    s.adv[t],
                    p,
                    &mut s.logp,
                    dj,
                );
                // Loss = -mean(J): d loss / dz = -dJ/dz / B.
                for d in dj.iter_mut() {
                    *d = -*d / b;
                }
                actor.vjp_last(buf.obs_at(t), dj, &mut s.agrad);
                surr += terms.surrogate;
                ent += terms.entropy;
                akl += (terms.ratio - 1.0) - terms.ratio.ln();
                clipn += if terms.clipped { 1.0 } else { 0.0 };
                j_sum += terms.surrogate - p.beta * terms.kl + p.c2 * terms.entropy;
            }
            let l2 = l2_penalty(actor.params(), &s.mask, p.alpha, &mut s.agrad);
            let actor_loss = -j_sum / b + l2;
            // Critic: d/dV mean((V-R)^2) = 2 (V - R) / B.
            let mut vloss = 0.0;
            for &t in chunk {
                critic.forward(buf.obs_at(t), &mut v1);
                let e = v1[0] - s.returns[t];
                vloss += e * e;
                critic.vjp(buf.obs_at(t), &[2.0 * e / b], &mut s.cgrad);
            }
            vloss /= b;
            let finite = actor_loss.is_finite()
                && vloss.is_finite()
                && s.agrad.iter().all(|g| g.is_finite())
                && s.cgrad.iter().all(|g| g.is_finite());
            if !finite {
                stats.skipped += 1;
                continue;
            }
            s.pbuf.clear();
            s.pbuf.extend_from_slice(actor.params());
            actor_opt.step(&mut s.pbuf, &s.agrad);
            actor.set_params(&s.pbuf);
            critic_opt.step(critic.params_mut(), &s.cgrad);
            stats.steps += 1;
            nmb += 1;
            stats.policy_loss += -surr / b;
            stats.value_loss += vloss;
            stats.entropy += ent / b;
            stats.approx_kl += akl / b;
            stats.clip_fraction += clipn / b;
        }
    }
    if nmb > 0 {
        let m = nmb as f64;
        stats.policy_loss /= m;
        stats.value_loss /= m;
        stats.entropy /= m;
        stats.approx_kl /= m;
        stats.clip_fraction /= m;
    }
    stats
}
