//! PPO pieces and the update: GAE with bootstrapping on truncation only, advantage
//! normalisation, the paper's per-sample objective (clipped surrogate - beta * exact KL +
//! c2 * entropy) over any `ActionDist` with its exact gradient, L2 on masked parameters, the
//! minibatch loop, the critic's input map, and the `Algorithm` seam the run loop calls.

use super::adam::Adam;
use super::dist::ActionDist;
use super::mlp::Mlp;
use super::policy::PolicyModel;
use super::seed::u64_to_unit;
use rand_chacha::rand_core::Rng;
use rand_chacha::ChaCha8Rng;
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
/// `A_t = delta_t + gamma * lam * (1 - end_t) * A_{next}`,
/// where `A_{next}` is the advantage of the next transition of the same stream (environment
/// copy; `streams` empty: one stream) and `end_t` marks the last transition of an episode
/// (terminated or truncated) or of its stream in the buffer. Truncated and buffer-final
/// transitions therefore bootstrap with `V(s'_t)`; terminal ones do not. Returns
/// (lambda-returns) are `A_t + V(s_t)`. `later` is scratch: per stream, the advantage of its
/// most recent later transition.
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f64],
    values: &[f64],
    next_values: &[f64],
    terminated: &[bool],
    ends: &[bool],
    streams: &[u32],
    gamma: f64,
    lam: f64,
    adv: &mut [f64],
    returns: &mut [f64],
    later: &mut Vec<Option<f64>>,
) {
    let n = rewards.len();
    later.clear();
    for t in (0..n).rev() {
        let stream = streams.get(t).map_or(0, |&s| s as usize);
        if later.len() <= stream {
            later.resize(stream + 1, None);
        }
        let boot = if terminated[t] { 0.0 } else { next_values[t] };
        let delta = rewards[t] + gamma * boot - values[t];
        let carry = match later[stream] {
            Some(a) if !ends[t] => a,
            _ => 0.0,
        };
        adv[t] = delta + gamma * lam * carry;
        returns[t] = adv[t] + values[t];
        later[stream] = Some(adv[t]);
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

/// The per-sample objective `J = surrogate - beta KL(pi || pi_old) + c2 S[pi]` of the
/// distribution `dist` set at the policy outputs `z`, for the stored `action` and `record` of
/// the behaviour policy, and its gradient: `gz = dJ/dz` (written), `gp += dJ/d(dist params)`.
/// - surrogate (when the unclipped term is the minimum): `A r d log pi(a)`, else 0;
/// - the KL and entropy gradients are the distribution's exact ones.
///
/// Terms are added in that order for every component, so the categorical gradient is the
/// same floating-point sum it has always been.
#[allow(clippy::too_many_arguments)]
pub fn sample_objective(
    dist: &mut dyn ActionDist,
    z: &[f64],
    action: &[f64],
    record: &[f64],
    adv: f64,
    p: &PpoParams,
    gz: &mut [f64],
    gp: &mut [f64],
) -> SampleTerms {
    dist.set_input(z);
    let ratio = (dist.log_prob(action) - dist.record_log_prob(record, action)).exp();
    let clipped_r = ratio.clamp(1.0 - p.clip_eps, 1.0 + p.clip_eps);
    let unclipped_obj = ratio * adv;
    let clipped_obj = clipped_r * adv;
    let use_unclipped = unclipped_obj <= clipped_obj;
    let surrogate = unclipped_obj.min(clipped_obj);
    let kl = dist.kl_to(record);
    let entropy = dist.entropy();
    gz.iter_mut().for_each(|g| *g = 0.0);
    if use_unclipped {
        dist.add_log_prob_grad(action, adv * ratio, gz, gp);
    }
    dist.add_kl_to_grad(record, -p.beta, gz, gp);
    dist.add_entropy_grad(p.c2, gz, gp);
    SampleTerms {
        surrogate,
        kl,
        entropy,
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

fn one() -> usize {
    1
}

/// Transitions collected since the last update, in flat arrays (no per-step allocation once
/// the capacity is reserved).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Buffer {
    pub obs_dim: usize,
    /// Numbers per action (`ActionDist::action_len`).
    #[serde(default = "one")]
    pub action_len: usize,
    /// Numbers per distribution record (`ActionDist::record_len`; for the categorical, the
    /// number of actions).
    #[serde(alias = "num_actions")]
    pub record_len: usize,
    pub obs: Vec<f64>,
    pub next_obs: Vec<f64>,
    /// The actions taken (a categorical index as a number; a Gaussian's unclipped sample).
    pub actions: Vec<f64>,
    /// The behaviour distribution's record per transition (categorical: log pi_old(.|s) for
    /// every action; the exact KL needs the whole distribution).
    #[serde(alias = "old_logp")]
    pub records: Vec<f64>,
    pub rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    /// Last transition of its episode (terminated or truncated).
    pub ends: Vec<bool>,
    /// Which environment copy (of `--num-envs`) each transition came from.
    #[serde(default)]
    pub streams: Vec<u32>,
}

impl Buffer {
    pub fn new(obs_dim: usize, action_len: usize, record_len: usize, capacity: usize) -> Self {
        Buffer {
            obs_dim,
            action_len,
            record_len,
            obs: Vec::with_capacity(capacity * obs_dim),
            next_obs: Vec::with_capacity(capacity * obs_dim),
            actions: Vec::with_capacity(capacity * action_len),
            records: Vec::with_capacity(capacity * record_len),
            rewards: Vec::with_capacity(capacity),
            terminated: Vec::with_capacity(capacity),
            ends: Vec::with_capacity(capacity),
            streams: Vec::with_capacity(capacity),
        }
    }

    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Append one transition of environment copy `stream`.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        stream: u32,
        obs: &[f64],
        action: &[f64],
        record: &[f64],
        reward: f64,
        next_obs: &[f64],
        terminated: bool,
        end: bool,
    ) {
        self.obs.extend_from_slice(obs);
        self.next_obs.extend_from_slice(next_obs);
        self.actions.extend_from_slice(action);
        self.records.extend_from_slice(record);
        self.rewards.push(reward);
        self.terminated.push(terminated);
        self.ends.push(end);
        self.streams.push(stream);
    }

    pub fn clear(&mut self) {
        self.obs.clear();
        self.next_obs.clear();
        self.actions.clear();
        self.records.clear();
        self.rewards.clear();
        self.terminated.clear();
        self.ends.clear();
        self.streams.clear();
    }

    /// Every array holds `len()` entries of its width.
    pub fn is_consistent(&self) -> bool {
        let n = self.len();
        self.obs.len() == n * self.obs_dim
            && self.next_obs.len() == n * self.obs_dim
            && self.actions.len() == n * self.action_len
            && self.records.len() == n * self.record_len
            && self.terminated.len() == n
            && self.ends.len() == n
            && (self.streams.is_empty() || self.streams.len() == n)
    }

    pub fn obs_at(&self, i: usize) -> &[f64] {
        &self.obs[i * self.obs_dim..(i + 1) * self.obs_dim]
    }

    pub fn action_at(&self, i: usize) -> &[f64] {
        &self.actions[i * self.action_len..(i + 1) * self.action_len]
    }

    pub fn record_at(&self, i: usize) -> &[f64] {
        &self.records[i * self.record_len..(i + 1) * self.record_len]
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
    later: Vec<Option<f64>>,
    /// The critic's view of one observation (`CriticInput::apply`).
    cin: Vec<f64>,
    idx: Vec<usize>,
    agrad: Vec<f64>,
    cgrad: Vec<f64>,
    dz: Vec<f64>,
    dp: Vec<f64>,
    z: Vec<f64>,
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

/// An affine map of the observations before the critic sees them, `x_i * scale_i + offset_i`
/// per component; with no components it is the identity (the critic sees the actor's view as
/// it is, the default). The actor never sees it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CriticInput {
    pub scale: Vec<f64>,
    pub offset: Vec<f64>,
}

impl CriticInput {
    /// The map that sends every component with finite bounds `lo < hi` affinely onto
    /// `[-1, 1]`: `x' = (2 x - (hi + lo)) / (hi - lo)`, i.e. scale `2 / (hi - lo)` and offset
    /// `-(hi + lo) / (hi - lo)`. A component with an infinite (or empty) range passes unchanged.
    /// MountainCar's velocity in `[-0.07, 0.07]` becomes `v / 0.07`, Pendulum's angular
    /// velocity in `[-8, 8]` becomes `w / 8`.
    pub fn from_bounds(low: &[f64], high: &[f64]) -> Self {
        let (mut scale, mut offset) = (Vec::with_capacity(low.len()), Vec::new());
        for (&lo, &hi) in low.iter().zip(high) {
            if lo.is_finite() && hi.is_finite() && hi > lo {
                scale.push(2.0 / (hi - lo));
                offset.push(-(hi + lo) / (hi - lo));
            } else {
                scale.push(1.0);
                offset.push(0.0);
            }
        }
        CriticInput { scale, offset }
    }

    /// True for the identity map.
    pub fn is_identity(&self) -> bool {
        self.scale.is_empty()
    }

    /// `x` as the critic sees it: `x` itself for the identity, else its image written to
    /// `out`.
    pub fn apply<'b>(&self, x: &'b [f64], out: &'b mut Vec<f64>) -> &'b [f64] {
        if self.is_identity() {
            return x;
        }
        out.clear();
        out.extend(
            x.iter()
                .zip(self.scale.iter().zip(&self.offset))
                .map(|(&v, (&a, &b))| v * a + b),
        );
        out
    }
}

/// What an update trains: the actor (policy model + its action distribution, optimised
/// together by `actor_opt` over `[model params, distribution params]`) and the critic.
pub struct Models<'a> {
    pub actor: &'a mut dyn PolicyModel,
    pub dist: &'a mut dyn ActionDist,
    pub critic: &'a mut Mlp,
    /// What the critic sees of each buffered observation.
    pub critic_input: &'a CriticInput,
    pub actor_opt: &'a mut Adam,
    pub critic_opt: &'a mut Adam,
}

/// One PPO update on `buf`: `epochs` passes over shuffled minibatches; per minibatch one Adam
/// step for the actor on `-mean(J) + alpha * L2` and one for the critic on `mean((V-R)^2)`.
/// A minibatch whose loss or gradient is not finite changes nothing and is counted.
pub fn update<R: Rng>(
    m: Models<'_>,
    buf: &Buffer,
    p: &PpoParams,
    rng: &mut R,
    s: &mut Scratch,
) -> UpdateStats {
    let Models {
        actor,
        dist,
        critic,
        critic_input,
        actor_opt,
        critic_opt,
    } = m;
    let n = buf.len();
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
        critic.forward(critic_input.apply(buf.obs_at(t), &mut s.cin), &mut v1);
        s.values[t] = v1[0];
        let next = &buf.next_obs[t * buf.obs_dim..(t + 1) * buf.obs_dim];
        critic.forward(critic_input.apply(next, &mut s.cin), &mut v1);
        s.next_values[t] = v1[0];
    }
    gae(
        &buf.rewards,
        &s.values,
        &s.next_values,
        &buf.terminated,
        &buf.ends,
        &buf.streams,
        p.gamma,
        p.lam,
        &mut s.adv,
        &mut s.returns,
        &mut s.later,
    );
    if p.normalize_adv {
        normalize(&mut s.adv);
    }
    s.idx.clear();
    s.idx.extend(0..n);
    let n_model = actor.num_params();
    let n_dist = dist.params().len();
    s.agrad.resize(n_model + n_dist, 0.0);
    s.cgrad.resize(critic.params().len(), 0.0);
    s.dz.resize(dist.input_len(), 0.0);
    s.dp.resize(n_dist, 0.0);
    s.z.resize(dist.input_len(), 0.0);
    if s.mask.len() != n_model {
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
            // Per sample: the policy outputs, the objective's cotangent, then the reverse pass
            // over the same forward evaluation (gradients summed in sample order).
            for &t in chunk {
                actor.logits_for_vjp(buf.obs_at(t), &mut s.z);
                s.dp.iter_mut().for_each(|g| *g = 0.0);
                let terms = sample_objective(
                    dist,
                    &s.z,
                    buf.action_at(t),
                    buf.record_at(t),
                    s.adv[t],
                    p,
                    &mut s.dz,
                    &mut s.dp,
                );
                // Loss = -mean(J): d loss / dz = -dJ/dz / B.
                for d in s.dz.iter_mut() {
                    *d = -*d / b;
                }
                actor.vjp_last(buf.obs_at(t), &s.dz, &mut s.agrad[..n_model]);
                for (g, d) in s.agrad[n_model..].iter_mut().zip(&s.dp) {
                    *g += -*d / b;
                }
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
                let x = critic_input.apply(buf.obs_at(t), &mut s.cin);
                critic.forward(x, &mut v1);
                let e = v1[0] - s.returns[t];
                vloss += e * e;
                critic.vjp(x, &[2.0 * e / b], &mut s.cgrad);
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
            s.pbuf.extend_from_slice(dist.params());
            actor_opt.step(&mut s.pbuf, &s.agrad);
            actor.set_params(&s.pbuf[..n_model]);
            dist.set_params(&s.pbuf[n_model..]);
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

/// The learning algorithm the run loop calls: given the transitions collected since its last
/// call, update the models. A second algorithm is a new implementation, not an edit of the
/// run loop.
pub trait Algorithm: Send {
    /// Short name for logs (`ppo`).
    fn name(&self) -> &str;
    /// Train `models` on `buf` (which the caller then clears), drawing randomness from `rng`.
    fn update(&mut self, models: Models<'_>, buf: &Buffer, rng: &mut ChaCha8Rng) -> UpdateStats;
}

/// PPO with the paper's objective, as an [`Algorithm`].
pub struct Ppo {
    pub params: PpoParams,
    scratch: Scratch,
}

impl Ppo {
    pub fn new(params: PpoParams) -> Self {
        Ppo {
            params,
            scratch: Scratch::default(),
        }
    }
}

impl Algorithm for Ppo {
    fn name(&self) -> &str {
        "ppo"
    }
    fn update(&mut self, models: Models<'_>, buf: &Buffer, rng: &mut ChaCha8Rng) -> UpdateStats {
        update(models, buf, &self.params, rng, &mut self.scratch)
    }
}
