//! RL tests: bit-exact CartPole and resets, gradients, Adam/PPO vs hand values, reproducible and resumed runs, learning.
#![allow(clippy::needless_range_loop)] // index loops read clearer when comparing arrays element-wise

use cvc::rl::adam::Adam;
use cvc::rl::checkpoint;
use cvc::rl::config::{Config, Filter};
use cvc::rl::dist::Categorical;
use cvc::rl::env::{Action, CartPole, Env, TimeLimit};
use cvc::rl::log::{self, CSV_HEADER};
use cvc::rl::mlp::{Mlp, MlpPolicy};
use cvc::rl::policy::{kl_categorical, log_softmax, PolicyModel};
use cvc::rl::ppo::{self, Buffer, CriticInput, Models, PpoParams, Scratch};
use cvc::rl::seed::{Pcg64, SeedSequence};
use cvc::rl::train::{self, NoProgress, RunOptions, TrainError};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::path::{Path, PathBuf};

const FIX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/rl");

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

// ---------------------------------------------------------------- CartPole and seeding

#[test]
fn cartpole_matches_every_gymnasium_trajectory_bit_for_bit() {
    let text = std::fs::read_to_string(format!("{FIX}/trajectories.jsonl")).expect("fixture");
    let mut n_traj = 0;
    let mut n_steps = 0;
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let d: Value = serde_json::from_str(line).expect("json");
        let id = d["id"].as_str().expect("id");
        let horizon = d["max_episode_steps"].as_u64().expect("horizon") as usize;
        let init: Vec<f64> = f64s(&d["init_state"]);
        let limited = |seed| TimeLimit::new(CartPole::v1(seed), Some(horizon)).expect("limit");
        let mut env = limited(0);
        let mut obs = vec![0.0; 4];
        if let Some(seed) = d["reset_seed"].as_u64() {
            env = limited(seed);
            env.reset(&mut obs).expect("reset");
            for k in 0..4 {
                assert_eq!(
                    env.inner().state[k].to_bits(),
                    init[k].to_bits(),
                    "{id}: seeded reset state[{k}]"
                );
            }
        } else {
            env.inner_mut()
                .set_state([init[0], init[1], init[2], init[3]]);
        }
        let init_obs = f64s(&d["init_obs"]);
        for k in 0..4 {
            assert_eq!(
                env.inner().full_obs_f32()[k],
                init_obs[k] as f32,
                "{id}: init obs"
            );
        }
        let actions = d["actions"].as_array().expect("actions");
        let steps = d["steps"].as_u64().expect("steps") as usize;
        for t in 0..steps {
            let a = actions[t].as_u64().expect("action") as usize;
            let s = env.step(Action::Discrete(a), &mut obs).expect("step");
            let want_state = f64s(&d["state"][t]);
            let want_obs = f64s(&d["obs"][t]);
            for k in 0..4 {
                assert_eq!(
                    env.inner().state[k].to_bits(),
                    want_state[k].to_bits(),
                    "{id} t={t} state[{k}]"
                );
                assert_eq!(obs[k] as f32, want_obs[k] as f32, "{id} t={t} obs[{k}]");
                assert_eq!(
                    obs[k],
                    f64::from(want_obs[k] as f32),
                    "{id} t={t} obs[{k}] is an f32"
                );
            }
            assert_eq!(
                s.reward,
                d["rewards"][t].as_f64().expect("r"),
                "{id} t={t} reward"
            );
            assert_eq!(
                s.terminated,
                d["terminated"][t].as_bool().expect("term"),
                "{id} t={t} terminated"
            );
            assert_eq!(
                s.truncated,
                d["truncated"][t].as_bool().expect("trunc"),
                "{id} t={t} truncated"
            );
            let last = t + 1 == steps;
            if !last {
                assert!(
                    !(s.terminated || s.truncated),
                    "{id} t={t}: episode should continue"
                );
            }
            n_steps += 1;
        }
        n_traj += 1;
    }
    assert_eq!(n_traj, 39);
    assert!(n_steps > 2000);
}

#[test]
fn seedsequence_pcg64_and_resets_match_numpy() {
    let text = std::fs::read_to_string(format!("{FIX}/seeds.json")).expect("fixture");
    let d: Value = serde_json::from_str(&text).expect("json");
    let seeds = d["seeds"].as_array().expect("seeds");
    assert!(!seeds.is_empty());
    for s in seeds {
        let seed = s["seed"].as_u64().expect("seed");
        let g = Pcg64::from_seed(seed);
        let (state, inc) = g.parts();
        let want_state: u128 = s["pcg64_initial_state"]
            .as_str()
            .expect("s")
            .parse()
            .expect("u128");
        let want_inc: u128 = s["pcg64_increment"]
            .as_str()
            .expect("s")
            .parse()
            .expect("u128");
        assert_eq!(state, want_state, "seed {seed}: PCG64 state");
        assert_eq!(inc, want_inc, "seed {seed}: PCG64 increment");
        let mut g2 = g.clone();
        for (i, w) in s["pcg64_first_raw_u64"]
            .as_array()
            .expect("raw")
            .iter()
            .enumerate()
        {
            let want: u64 = w.as_str().expect("s").parse().expect("u64");
            assert_eq!(g2.next_u64(), want, "seed {seed}: raw output {i}");
        }
        let mut env = CartPole::v0(seed);
        let mut obs = vec![0.0; 4];
        for (key_s, key_o) in [
            ("reset_state", "reset_obs"),
            ("second_reset_state", "second_reset_obs"),
        ] {
            env.reset(&mut obs).expect("reset");
            let ws = f64s(&s[key_s]);
            let wo = f64s(&s[key_o]);
            for k in 0..4 {
                assert_eq!(
                    env.state[k].to_bits(),
                    ws[k].to_bits(),
                    "seed {seed}: {key_s}[{k}]"
                );
                assert_eq!(obs[k] as f32, wo[k] as f32, "seed {seed}: {key_o}[{k}]");
            }
        }
    }
}

#[test]
fn seedsequence_handles_two_word_seeds_deterministically() {
    // Seeds above 2^32 use two entropy words; they must differ from the one-word seed.
    let a = SeedSequence::new(5).generate_state_u32(4);
    let b = SeedSequence::new(5 + (1u64 << 32)).generate_state_u32(4);
    assert_ne!(a, b);
    assert_eq!(b, SeedSequence::new(5 + (1u64 << 32)).generate_state_u32(4));
}

// ---------------------------------------------------------------- gradients and optimiser

fn fd_check(net: &mut Mlp, x: &[f64], dy: &[f64]) {
    let n = net.params().len();
    let mut grad = vec![0.0; n];
    net.vjp(x, dy, &mut grad);
    let mut y = vec![0.0; net.n_out];
    let h = 1e-6;
    for i in 0..n {
        let p0 = net.params()[i];
        net.params_mut()[i] = p0 + h;
        net.forward(x, &mut y);
        let fp: f64 = y.iter().zip(dy).map(|(a, b)| a * b).sum();
        net.params_mut()[i] = p0 - h;
        net.forward(x, &mut y);
        let fm: f64 = y.iter().zip(dy).map(|(a, b)| a * b).sum();
        net.params_mut()[i] = p0;
        let fd = (fp - fm) / (2.0 * h);
        assert!(
            (fd - grad[i]).abs() < 1e-7,
            "param {i}: fd {fd} vs vjp {}",
            grad[i]
        );
    }
}

#[test]
fn mlp_vjp_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut actor = Mlp::glorot(2, 8, 2, &mut rng);
    // Non-zero biases so every parameter block is exercised away from zero.
    for (i, p) in actor.params_mut().iter_mut().enumerate() {
        *p += 0.01 * i as f64 - 0.2;
    }
    assert_eq!(actor.params().len(), 42, "paper's 2-8-2 has 42 parameters");
    fd_check(&mut actor, &[0.03, -0.7], &[0.4, -1.3]);
    let mut critic = Mlp::glorot(2, 32, 1, &mut rng);
    fd_check(&mut critic, &[-0.1, 0.5], &[0.7]);
    let mut full = Mlp::glorot(4, 5, 3, &mut rng);
    fd_check(&mut full, &[0.1, -0.2, 0.3, 1.1], &[1.0, 0.5, -0.25]);
}

#[test]
fn mlp_vjp_accumulates_into_grad() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut net = Mlp::glorot(2, 8, 2, &mut rng);
    let mut g1 = vec![0.0; 42];
    net.vjp(&[0.1, 0.2], &[1.0, 0.0], &mut g1);
    let mut g2 = g1.clone();
    net.vjp(&[0.1, 0.2], &[1.0, 0.0], &mut g2);
    for (a, b) in g1.iter().zip(&g2) {
        assert!((2.0 * a - b).abs() < 1e-15);
    }
}

#[test]
fn adam_matches_hand_computed_steps() {
    // Hand computation (Kingma & Ba, Alg. 1), lr 0.1: g1 = 0.5 -> 0.900000002;
    // g2 = -1 -> m = -0.055, v = 0.00124975, mhat = -0.055/0.19, vhat = 0.00124975/0.001999.
    let mut opt = Adam::new(1, 0.1, 0.9, 0.999, 1e-8);
    let mut p = [1.0];
    opt.step(&mut p, &[0.5]);
    assert!((p[0] - 0.900000002).abs() < 1e-15, "{}", p[0]);
    opt.step(&mut p, &[-1.0]);
    assert!((p[0] - 0.9366103542405654).abs() < 1e-14, "{}", p[0]);
    assert_eq!(opt.t, 2);
}

// ---------------------------------------------------------------- PPO pieces

fn params() -> PpoParams {
    PpoParams {
        clip_eps: 0.2,
        beta: 0.1,
        c2: 0.01,
        alpha: 0.075,
        gamma: 0.99,
        lam: 0.95,
        epochs: 4,
        minibatch: 8,
        normalize_adv: true,
    }
}

/// PPO's per-sample objective with the categorical distribution over logits `z`; `lp` gets
/// `log softmax(z)`, `dj` the gradient with respect to `z`.
#[allow(clippy::too_many_arguments)]
fn cat_objective(
    z: &[f64],
    action: usize,
    old: &[f64],
    adv: f64,
    p: &PpoParams,
    lp: &mut [f64],
    dj: &mut [f64],
) -> ppo::SampleTerms {
    let mut dist = Categorical::new(z.len());
    let t = ppo::sample_objective(&mut dist, z, &[action as f64], old, adv, p, dj, &mut []);
    lp.copy_from_slice(dist.log_probs());
    t
}

#[test]
fn ppo_sample_objective_matches_hand_values() {
    // z = (0.3, -0.2), old logits (0.1, 0), a = 0, A = 1.5: values from an independent
    // Python computation (central differences for the gradient).
    let p = params();
    let mut old = [0.0; 2];
    log_softmax(&[0.1, 0.0], &mut old);
    let (mut lp, mut dj) = ([0.0; 2], [0.0; 2]);
    let t = cat_objective(&[0.3, -0.2], 0, &old, 1.5, &p, &mut lp, &mut dj);
    assert!((t.ratio - 1.1856838252789308).abs() < 1e-14);
    assert!(
        (t.surrogate - 1.7785257379183963).abs() < 1e-14,
        "clipped at 1.2 * 1.5 = 1.8? no: r < 1.2"
    );
    assert!((t.kl - 0.019303408374205966).abs() < 1e-14);
    assert!((t.entropy - 0.6628473185791794).abs() < 1e-14);
    assert!((dj[0] - 0.6608906293337213).abs() < 1e-8, "{dj:?}");
    assert!((dj[1] + 0.6608906293337213).abs() < 1e-8, "{dj:?}");
    assert!(!t.clipped);
    assert!((t.kl - kl_categorical(&lp, &old)).abs() < 1e-15);
}

#[test]
fn ppo_clipped_branch_has_no_surrogate_gradient() {
    // r = e^0.5 > 1.2 with A > 0: min picks the clipped (constant) term, so only KL and
    // entropy terms remain; with beta = c2 = 0 the gradient is exactly zero.
    let mut p = params();
    p.beta = 0.0;
    p.c2 = 0.0;
    let mut old = [0.0; 2];
    log_softmax(&[0.0, 0.0], &mut old);
    let mut z = [0.0; 2];
    // choose z so that log p_0 - log q_0 = 0.5 exactly is not needed: just large ratio
    z[0] = 1.5;
    let (mut lp, mut dj) = ([0.0; 2], [0.0; 2]);
    let t = cat_objective(&z, 0, &old, 2.0, &p, &mut lp, &mut dj);
    assert!(t.ratio > 1.2 && t.clipped);
    assert!((t.surrogate - 1.2 * 2.0).abs() < 1e-15);
    assert_eq!(dj, [0.0, 0.0]);
    // Negative advantage with large ratio: the unclipped term is the minimum -> gradient flows.
    let t = cat_objective(&z, 0, &old, -2.0, &p, &mut lp, &mut dj);
    assert!((t.surrogate - t.ratio * -2.0).abs() < 1e-15);
    assert!(dj[0] < 0.0);
}

#[test]
fn ppo_objective_gradient_matches_finite_differences() {
    let p = params();
    let cases: [([f64; 3], usize, [f64; 3], f64); 3] = [
        ([0.2, -0.4, 0.9], 2, [0.15, -0.3, 0.85], 0.7),
        ([1.0, 0.0, -1.0], 0, [0.9, 0.1, -0.9], -1.3),
        ([0.0, 0.3, 0.1], 1, [0.0, 0.2, 0.2], 0.4),
    ];
    for (z, a, oldz, adv) in cases {
        let mut old = [0.0; 3];
        log_softmax(&oldz, &mut old);
        let (mut lp, mut dj) = ([0.0; 3], [0.0; 3]);
        let t0 = cat_objective(&z, a, &old, adv, &p, &mut lp, &mut dj);
        assert!(
            (t0.ratio - 1.0).abs() < 0.19,
            "keep away from the clip kink"
        );
        let j = |zz: &[f64; 3]| {
            let (mut l, mut d) = ([0.0; 3], [0.0; 3]);
            let t = cat_objective(zz, a, &old, adv, &p, &mut l, &mut d);
            t.surrogate - p.beta * t.kl + p.c2 * t.entropy
        };
        for k in 0..3 {
            let h = 1e-6;
            let (mut zp, mut zm) = (z, z);
            zp[k] += h;
            zm[k] -= h;
            let fd = (j(&zp) - j(&zm)) / (2.0 * h);
            assert!((fd - dj[k]).abs() < 1e-8, "k={k}: fd {fd} vs {}", dj[k]);
        }
    }
}

#[test]
fn gae_bootstraps_on_truncation_not_termination() {
    // r = 1, V = (0.5, 0.4, 0.3), V' = (0.4, 0.3, 0.2), gamma 0.99, lambda 0.95 (hand values).
    let r = [1.0; 3];
    let v = [0.5, 0.4, 0.3];
    let vn = [0.4, 0.3, 0.2];
    let ends = [false, false, true];
    let (mut adv, mut ret) = ([0.0; 3], [0.0; 3]);
    ppo::gae(
        &r,
        &v,
        &vn,
        &[false, false, true],
        &ends,
        &[],
        0.99,
        0.95,
        &mut adv,
        &mut ret,
        &mut Vec::new(),
    );
    let want = [2.3588066749999994, 1.5553499999999998, 0.7];
    for k in 0..3 {
        assert!((adv[k] - want[k]).abs() < 1e-14, "terminated {adv:?}");
        assert!((ret[k] - (adv[k] + v[k])).abs() < 1e-15);
    }
    ppo::gae(
        &r,
        &v,
        &vn,
        &[false; 3],
        &ends,
        &[],
        0.99,
        0.95,
        &mut adv,
        &mut ret,
        &mut Vec::new(),
    );
    let want = [2.5339456444999997, 1.7415689999999997, 0.8979999999999999];
    for k in 0..3 {
        assert!((adv[k] - want[k]).abs() < 1e-14, "truncated {adv:?}");
    }
    // An episode boundary inside the buffer stops the recursion.
    let mut adv2 = [0.0; 3];
    ppo::gae(
        &r,
        &v,
        &vn,
        &[true, false, false],
        &[true, false, true],
        &[],
        0.99,
        0.95,
        &mut adv2,
        &mut ret,
        &mut Vec::new(),
    );
    assert!((adv2[0] - (1.0 - 0.5)).abs() < 1e-15);
    assert!((adv2[2] - want[2]).abs() < 1e-14);
}

#[test]
fn advantage_normalisation_gives_zero_mean_unit_std() {
    let mut a = [1.0, 2.0, 3.0, 10.0];
    ppo::normalize(&mut a);
    let m = a.iter().sum::<f64>() / 4.0;
    let var = a.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / 4.0;
    assert!(m.abs() < 1e-15);
    assert!((var - 1.0).abs() < 1e-7);
    // Hand value: mean 4, population sd sqrt(12.5).
    assert!((a[3] - 6.0 / 12.5f64.sqrt()).abs() < 1e-7);
}

#[test]
fn l2_penalty_only_on_masked_params() {
    let mut g = [0.0; 3];
    let l = ppo::l2_penalty(&[1.0, 2.0, -3.0], &[true, false, true], 0.075, &mut g);
    assert!((l - 0.075 * 10.0).abs() < 1e-15);
    assert_eq!(g, [0.15, 0.0, 2.0 * 0.075 * -3.0]);
}

/// A policy whose gradient is NaN: every minibatch must be skipped and counted.
struct NanPolicy {
    p: Vec<f64>,
}
impl PolicyModel for NanPolicy {
    fn num_params(&self) -> usize {
        self.p.len()
    }
    fn params(&self) -> &[f64] {
        &self.p
    }
    fn set_params(&mut self, params: &[f64]) {
        self.p.copy_from_slice(params);
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn logits(&mut self, obs: &[f64], logits: &mut [f64]) {
        logits[0] = self.p[0] * obs[0];
        logits[1] = 0.0;
    }
    fn logits_vjp(&mut self, _obs: &[f64], _d: &[f64], grad: &mut [f64]) {
        grad[0] = f64::NAN;
    }
    fn l2_mask(&self) -> Vec<bool> {
        vec![true]
    }
    fn describe(&self) -> String {
        "nan".into()
    }
}

#[test]
fn non_finite_gradient_skips_update() {
    let mut actor = NanPolicy { p: vec![0.3] };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut critic = Mlp::glorot(2, 4, 1, &mut rng);
    let c0 = critic.params().to_vec();
    let mut ao = Adam::new(1, 0.01, 0.9, 0.999, 1e-8);
    let mut co = Adam::new(c0.len(), 0.01, 0.9, 0.999, 1e-8);
    let mut buf = Buffer::new(2, 1, 2, 16);
    let mut lp = [0.0; 2];
    log_softmax(&[0.0, 0.0], &mut lp);
    for t in 0..10 {
        buf.push(
            0,
            &[0.1 * t as f64, 0.0],
            &[(t % 2) as f64],
            &lp,
            1.0,
            &[0.0, 0.0],
            t == 9,
            t == 9,
        );
    }
    let s = ppo::update(
        Models {
            actor: &mut actor,
            dist: &mut Categorical::new(2),
            critic: &mut critic,
            critic_input: &CriticInput::default(),
            actor_opt: &mut ao,
            critic_opt: &mut co,
        },
        &buf,
        &params(),
        &mut rng,
        &mut Scratch::default(),
    );
    assert_eq!(s.steps, 0);
    assert_eq!(s.skipped, 4 * 2, "4 epochs x ceil(10/8) minibatches");
    assert_eq!(actor.p, vec![0.3]);
    assert_eq!(critic.params(), &c0[..]);
    assert_eq!(ao.t, 0);
}

#[test]
fn update_with_mlp_improves_chosen_action_probability() {
    // One transition with positive advantage (after normalisation of 2 samples): the policy
    // must move towards the action with A > 0.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut actor = MlpPolicy {
        net: Mlp::glorot(2, 8, 2, &mut rng),
    };
    let mut critic = Mlp::glorot(2, 32, 1, &mut rng);
    let mut ao = Adam::new(42, 0.01, 0.9, 0.999, 1e-8);
    let mut co = Adam::new(critic.params().len(), 0.005, 0.9, 0.999, 1e-8);
    let obs = [0.05, -0.1];
    let mut z = [0.0; 2];
    actor.logits(&obs, &mut z);
    let mut lp = [0.0; 2];
    log_softmax(&z, &mut lp);
    let mut buf = Buffer::new(2, 1, 2, 4);
    buf.push(0, &obs, &[1.0], &lp, 10.0, &obs, true, true);
    buf.push(0, &obs, &[0.0], &lp, 0.0, &obs, true, true);
    let s = ppo::update(
        Models {
            actor: &mut actor,
            dist: &mut Categorical::new(2),
            critic: &mut critic,
            critic_input: &CriticInput::default(),
            actor_opt: &mut ao,
            critic_opt: &mut co,
        },
        &buf,
        &params(),
        &mut rng,
        &mut Scratch::default(),
    );
    assert!(s.steps > 0);
    actor.logits(&obs, &mut z);
    let mut lp2 = [0.0; 2];
    log_softmax(&z, &mut lp2);
    assert!(lp2[1] > lp[1], "log pi(a=1) {} -> {}", lp[1], lp2[1]);
}

/// A categorical policy that ignores its observation (logits `(p, 0)`), so two buffers that
/// differ only in their observations train it identically.
struct BlindPolicy {
    p: Vec<f64>,
}
impl PolicyModel for BlindPolicy {
    fn num_params(&self) -> usize {
        1
    }
    fn params(&self) -> &[f64] {
        &self.p
    }
    fn set_params(&mut self, params: &[f64]) {
        self.p.copy_from_slice(params);
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn logits(&mut self, _obs: &[f64], logits: &mut [f64]) {
        logits[0] = self.p[0];
        logits[1] = 0.0;
    }
    fn logits_vjp(&mut self, _obs: &[f64], d: &[f64], grad: &mut [f64]) {
        grad[0] += d[0];
    }
    fn l2_mask(&self) -> Vec<bool> {
        vec![true]
    }
    fn describe(&self) -> String {
        "blind".into()
    }
}

/// `critic_input = "bounds"`: MountainCar's Box [-1.2, 0.6] x [-0.07, 0.07] maps onto [-1, 1]^2
/// (an unbounded component passes unchanged), and an update through the map trains the critic
/// exactly as an update on observations rescaled by hand, `((x + 0.3) / 0.9, v / 0.07)`: the
/// map is applied to the values, the bootstrap values and the critic's gradient alike.
#[test]
fn critic_input_bounds_rescales_what_the_critic_sees() {
    let m = CriticInput::from_bounds(&[-1.2, -0.07, f64::NEG_INFINITY], &[0.6, 0.07, 1.0]);
    let mut out = Vec::new();
    for (x, want) in [
        ([-1.2, -0.07, 5.0], [-1.0, -1.0, 5.0]),
        ([0.6, 0.07, -3.0], [1.0, 1.0, -3.0]),
        ([-0.3, 0.035, 0.0], [0.0, 0.5, 0.0]),
    ] {
        let got = m.apply(&x, &mut out);
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-15, "{x:?}: {got:?} != {want:?}");
        }
    }
    let id = CriticInput::default();
    assert!(id.is_identity());
    assert_eq!(id.apply(&[0.25, -7.0], &mut out), &[0.25, -7.0]);

    let mc = CriticInput::from_bounds(&[-1.2, -0.07], &[0.6, 0.07]);
    let by_hand = |o: &[f64]| [(o[0] + 0.3) / 0.9, o[1] / 0.07];
    let mut raw = Buffer::new(2, 1, 2, 32);
    let mut scaled = Buffer::new(2, 1, 2, 32);
    let mut lp = [0.0; 2];
    log_softmax(&[0.0, 0.0], &mut lp);
    for t in 0..20 {
        let o = [-0.6 + 0.05 * t as f64, 0.004 * t as f64 - 0.03];
        let n = [o[0] + o[1], o[1] + 0.001];
        let (end, term) = (t == 9 || t == 19, t == 19);
        let (a, r) = ([(t % 2) as f64], -1.0 + (t % 3) as f64 * 0.5);
        raw.push(0, &o, &a, &lp, r, &n, term, end);
        scaled.push(0, &by_hand(&o), &a, &lp, r, &by_hand(&n), term, end);
    }
    let train_on = |buf: &Buffer, map: &CriticInput| {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut critic = Mlp::glorot(2, 8, 1, &mut rng);
        let mut actor = BlindPolicy { p: vec![0.2] };
        let mut ao = Adam::new(1, 0.01, 0.9, 0.999, 1e-8);
        let mut co = Adam::new(critic.params().len(), 0.01, 0.9, 0.999, 1e-8);
        let s = ppo::update(
            Models {
                actor: &mut actor,
                dist: &mut Categorical::new(2),
                critic: &mut critic,
                critic_input: map,
                actor_opt: &mut ao,
                critic_opt: &mut co,
            },
            buf,
            &params(),
            &mut rng,
            &mut Scratch::default(),
        );
        assert!(s.steps > 0);
        (critic.params().to_vec(), actor.p[0])
    };
    let (c_map, a_map) = train_on(&raw, &mc);
    let (c_hand, a_hand) = train_on(&scaled, &CriticInput::default());
    let (c_raw, _) = train_on(&raw, &CriticInput::default());
    for (x, y) in c_map.iter().zip(&c_hand) {
        assert!((x - y).abs() < 1e-9 * (1.0 + y.abs()), "{x} != {y}");
    }
    assert!((a_map - a_hand).abs() < 1e-9, "{a_map} != {a_hand}");
    let moved = c_map
        .iter()
        .zip(&c_raw)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        moved > 1e-3,
        "the map changes what the critic learns ({moved})"
    );
}

/// The critic input's setting: `raw` by default and then absent from config.toml, `bounds`
/// written and read back, anything else refused by name; the bounds follow `--obs`.
#[test]
fn critic_input_setting_and_view_bounds() {
    let d = Config::default();
    assert_eq!(d.critic_input, "raw");
    assert!(!d.to_toml().expect("toml").contains("critic_input"));
    let b = Config {
        critic_input: "bounds".into(),
        ..d.clone()
    };
    let text = b.to_toml().expect("toml");
    assert!(text.contains("critic_input = \"bounds\""), "{text}");
    assert_eq!(Config::from_toml_str(&text).expect("parse"), b);
    let e = Config {
        critic_input: "scaled".into(),
        ..d.clone()
    }
    .validate()
    .expect_err("unknown critic_input");
    assert!(
        e.contains("critic_input must be \"raw\" or \"bounds\" (got \"scaled\")"),
        "{e}"
    );
    let cfg = Config {
        env: "MountainCar-v0".into(),
        obs: "1".into(),
        ..d
    };
    let envs = cvc::rl::vec_env::VecEnv::new(&cfg, 0, 1).expect("env");
    let (lo, hi) = envs.view_bounds();
    assert_eq!((lo, hi), (vec![-0.07f32 as f64], vec![0.07f32 as f64]));
}

// ---------------------------------------------------------------- runs

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cvc-rl-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Run options with `n` worker threads and no interruption.
fn jobs(n: usize) -> RunOptions {
    RunOptions {
        jobs: n,
        ..RunOptions::default()
    }
}

fn small_cfg(agents: usize, episodes: usize) -> Config {
    Config {
        policy: "mlp:8".into(),
        agents,
        episodes,
        seed: 42,
        checkpoint_every: 10,
        ..Config::default()
    }
}

/// CSV rows with the timing columns (wall_s, cpu_s) removed.
fn csv_rows(run: &Path, agent: usize) -> Vec<String> {
    let text =
        std::fs::read_to_string(train::agent_dir(run, agent).join("episodes.csv")).expect("csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(CSV_HEADER));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 12);
            f[..10].join(",")
        })
        .collect()
}

fn final_state(run: &Path, agent: usize) -> checkpoint::AgentState {
    checkpoint::load(&train::agent_dir(run, agent).join("checkpoint.json")).expect("checkpoint")
}

fn assert_same_run(a: &Path, b: &Path, agents: usize) {
    for i in 0..agents {
        assert_eq!(csv_rows(a, i), csv_rows(b, i), "agent {i} CSV");
        let (sa, sb) = (final_state(a, i), final_state(b, i));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&sa.actor_params),
            bits(&sb.actor_params),
            "agent {i} actor params"
        );
        assert_eq!(
            bits(&sa.critic_params),
            bits(&sb.critic_params),
            "agent {i} critic params"
        );
        assert_eq!(sa.actor_opt, sb.actor_opt);
        assert_eq!(sa.rng, sb.rng);
        assert_eq!(sa.env_rng, sb.env_rng);
        assert_eq!(sa.other_env_rngs, sb.other_env_rngs);
        assert_eq!(
            bits(&sa.dist_params),
            bits(&sb.dist_params),
            "agent {i} distribution params"
        );
    }
}

#[test]
fn seeded_run_is_repeatable_and_independent_of_jobs() {
    let cfg = small_cfg(3, 20);
    let (a, b, c) = (tmpdir("jobs1"), tmpdir("jobs2"), tmpdir("jobs1b"));
    let (o1, o2) = (jobs(1), jobs(2));
    let sa = train::train(&cfg, &a, &o1, &NoProgress).expect("run");
    train::train(&cfg, &b, &o2, &NoProgress).expect("run");
    train::train(&cfg, &c, &o1, &NoProgress).expect("run");
    assert_same_run(&a, &b, 3);
    assert_same_run(&a, &c, 3);
    assert_eq!(csv_rows(&a, 0).len(), 20);
    assert_ne!(
        csv_rows(&a, 0),
        csv_rows(&a, 1),
        "agents have different seeds"
    );
    // Run directory layout.
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).expect("summary"))
            .expect("json");
    for key in [
        "label",
        "policy",
        "agents",
        "episodes",
        "seed",
        "env",
        "reward_threshold",
        "agents_summary",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    // The threshold is the spec's: gymnasium registers CartPole-v0 as solved at 195.
    assert_eq!(summary["env"], "CartPole-v0");
    assert_eq!(summary["reward_threshold"], 195.0);
    let first = &summary["agents_summary"][0];
    for key in [
        "agent",
        "seed",
        "final_ma20",
        "first_ma_threshold",
        "cpu_s",
        "wall_s",
        "skipped_updates",
    ] {
        assert!(first.get(key).is_some(), "agents_summary lacks {key}");
    }
    assert_eq!(sa.agents_summary.len(), 3);
    let stored = Config::from_toml_file(&a.join("config.toml")).expect("config.toml");
    assert_eq!(stored, cfg);
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn resumed_runs_equal_an_uninterrupted_run() {
    let cfg = small_cfg(2, 30);
    let straight = tmpdir("straight");
    let none = RunOptions::default();
    train::train(&cfg, &straight, &none, &NoProgress).expect("run");

    // Killed after episode 17: the checkpoint is at 10, the CSV has 17 rows.
    let killed = tmpdir("killed");
    let kill = RunOptions {
        jobs: 0,
        interrupt_after: Some(17),
        ..RunOptions::default()
    };
    match train::train(&cfg, &killed, &kill, &NoProgress) {
        Err(TrainError::Interrupted(17)) => {}
        other => panic!("expected an interruption, got {other:?}"),
    }
    assert_eq!(csv_rows(&killed, 0).len(), 17);
    assert_eq!(final_state(&killed, 0).episode, 10);
    let stored = train::load_run_config(&killed).expect("config");
    train::resume(&stored, &killed, &none, &NoProgress).expect("resume");
    assert_same_run(&straight, &killed, 2);

    // A finished 15-episode run extended to 30.
    let short = tmpdir("short");
    let c15 = Config {
        episodes: 15,
        ..cfg.clone()
    };
    train::train(&c15, &short, &none, &NoProgress).expect("run");
    train::resume(&cfg, &short, &none, &NoProgress).expect("resume");
    assert_same_run(&straight, &short, 2);

    // Changing anything but the episode count is refused.
    let other = Config {
        actor_lr: 0.02,
        ..cfg.clone()
    };
    assert!(matches!(
        train::resume(&other, &short, &none, &NoProgress),
        Err(TrainError::Resume(_))
    ));
    for d in [straight, killed, short] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn truncated_or_corrupt_checkpoints_are_refused() {
    let run = tmpdir("corrupt");
    train::train(&small_cfg(1, 3), &run, &RunOptions::default(), &NoProgress).expect("run");
    let path = train::agent_dir(&run, 0).join("checkpoint.json");
    let good = std::fs::read_to_string(&path).expect("read");
    assert!(checkpoint::load(&path).is_ok());

    std::fs::write(&path, &good[..good.len() / 2]).expect("write");
    let e = checkpoint::load(&path).expect_err("truncated").to_string();
    assert!(e.contains("truncated or corrupt"), "{e}");

    // Flip one digit inside the parameters: still valid JSON, caught by the checksum.
    let at = good.find("\"actor_params\":[").expect("params") + 17;
    let mut bytes = good.clone().into_bytes();
    let pos = (at..bytes.len())
        .find(|&i| bytes[i].is_ascii_digit() && bytes[i] != b'7')
        .expect("digit");
    bytes[pos] = b'7';
    std::fs::write(&path, &bytes).expect("write");
    let e = checkpoint::load(&path).expect_err("corrupt").to_string();
    assert!(e.contains("checksum mismatch"), "{e}");

    std::fs::write(&path, good.replace("\"version\":1", "\"version\":99")).expect("write");
    let e = checkpoint::load(&path).expect_err("version").to_string();
    assert!(e.contains("version 99"), "{e}");

    // A non-finite value is never written.
    std::fs::write(&path, &good).expect("write");
    let mut st = checkpoint::load(&path).expect("good again");
    st.actor_params[3] = f64::NAN;
    let e = checkpoint::save(&path, &st).expect_err("nan").to_string();
    assert!(e.contains("non-finite actor parameters"), "{e}");
    assert!(checkpoint::load(&path).is_ok(), "old checkpoint intact");
    // Resuming to fewer episodes than done is refused.
    let mut fewer = train::load_run_config(&run).expect("config");
    fewer.episodes = 2;
    let e = train::resume(&fewer, &run, &RunOptions::default(), &NoProgress)
        .expect_err("shrink")
        .to_string();
    assert!(e.contains("already has 3 episodes"), "{e}");
    assert_eq!(
        train::load_run_config(&run).expect("config").episodes,
        3,
        "config untouched"
    );

    // Resume refuses too, with the file named.
    std::fs::write(&path, &good[..10]).expect("write");
    let cfg = train::load_run_config(&run).expect("config");
    let e = train::resume(&cfg, &run, &RunOptions::default(), &NoProgress)
        .expect_err("resume")
        .to_string();
    assert!(e.contains("checkpoint.json"), "{e}");
    let _ = std::fs::remove_dir_all(run);
}

#[test]
fn classical_agent_learns_the_restricted_task() {
    // Two 2-8-2 agents, 300 episodes (well under a second each in release). Untrained
    // policies average ~20; measured runs reach the 200 cap around episode 100-230.
    let run = tmpdir("learn");
    let cfg = Config {
        seed: 1,
        ..small_cfg(2, 300)
    };
    let s = train::train(&cfg, &run, &RunOptions::default(), &NoProgress).expect("run");
    for a in &s.agents_summary {
        let st = final_state(&run, a.agent);
        let first: f64 = st.returns[..20].iter().sum::<f64>() / 20.0;
        let last: f64 = st.returns[250..].iter().sum::<f64>() / 50.0;
        assert!(first < 60.0, "agent {} starts untrained ({first})", a.agent);
        assert!(
            last > 150.0,
            "agent {} learned: mean of last 50 = {last}",
            a.agent
        );
    }
    // The trained policy replays well greedily.
    let ev = train::eval(
        &train::agent_dir(&run, 0).join("checkpoint.json"),
        5,
        true,
        7,
    )
    .expect("eval");
    assert_eq!(ev.returns.len(), 5);
    assert!(
        ev.returns.iter().sum::<f64>() / 5.0 > 150.0,
        "{:?}",
        ev.returns
    );
    let _ = std::fs::remove_dir_all(run);
}

#[test]
fn every_n_transitions_mode_runs_and_resumes() {
    let cfg = Config {
        update_every: 64,
        ..small_cfg(1, 20)
    };
    let (a, b) = (tmpdir("everyn-a"), tmpdir("everyn-b"));
    train::train(&cfg, &a, &RunOptions::default(), &NoProgress).expect("run");
    let kill = RunOptions {
        jobs: 1,
        interrupt_after: Some(13),
        ..RunOptions::default()
    };
    assert!(train::train(&cfg, &b, &kill, &NoProgress).is_err());
    train::resume(&cfg, &b, &RunOptions::default(), &NoProgress).expect("resume");
    assert_same_run(&a, &b, 1);
    let _ = std::fs::remove_dir_all(a);
    let _ = std::fs::remove_dir_all(b);
}

// ---------------------------------------------------------------- config, filters, logs

#[test]
fn config_toml_roundtrip_defaults_and_unknown_keys() {
    let d = Config::default();
    assert_eq!(
        (d.beta, d.actor_lr, d.critic_lr, d.clip_eps, d.c2),
        (0.1, 0.01, 0.005, 0.2, 0.01)
    );
    assert_eq!(
        (d.minibatch, d.gamma, d.lam, d.alpha, d.horizon),
        (8, 0.99, 0.95, 0.075, 0)
    );
    assert_eq!(
        (d.memory_size, d.epochs, d.critic_hidden, d.num_envs),
        (10_000, 4, 32, 1)
    );
    // The default is the paper's task: CartPole-v0 (its own 200-step limit) seeing 2,3.
    assert_eq!(
        (d.env.as_str(), d.obs_components(4, false)),
        ("CartPole-v0", Ok(Some(vec![2, 3])))
    );
    let c = Config::from_toml_str(&d.to_toml().expect("toml")).expect("parse");
    assert_eq!(c, d);
    // An older run's settings map to the current form: `cartpole` at 500 steps is v1.
    let c = Config::from_toml_str(
        "policy = \"mlp:8\"\nenv = \"cartpole\"\nhorizon = 500\nobs = \"full\"\nfilter = \"paper\"\n",
    )
    .expect("parse");
    assert_eq!(
        (c.env.as_str(), c.horizon, c.obs.as_str(), c.filter, c.beta),
        ("CartPole-v1", 500, "all", Filter::Paper, 0.1)
    );
    let c = Config::from_toml_str("env = \"cartpole\"\nhorizon = 200\nobs = \"restricted\"\n")
        .expect("parse");
    assert_eq!((c.env.as_str(), c.obs.as_str()), ("CartPole-v0", "2,3"));
    // Another environment sees all of its observation unless told otherwise.
    let c = Config {
        env: "Acrobot-v1".into(),
        ..Config::default()
    };
    assert_eq!(c.obs_components(6, false), Ok(None));
    let c = Config {
        obs: "1,7".into(),
        ..c
    };
    let e = c.obs_components(6, false).expect_err("component 7");
    assert!(e.contains("component 7 does not exist"), "{e}");
    assert!(Config {
        filter: Filter::Paper,
        ..c.clone()
    }
    .validate()
    .expect_err("paper filter off CartPole")
    .contains("paper"));
    assert!(Config::from_toml_str("betta = 0.2").is_err());
    assert!(Config {
        minibatch: 0,
        ..d.clone()
    }
    .validate()
    .is_err());
}

/// The embedded re-uploading circuit at a small cutoff, so a photonic run takes a second.
fn photonic_cfg(agents: usize, episodes: usize) -> Config {
    Config {
        policy: "circuit".into(),
        cutoff: 6,
        checkpoint_every: 2,
        ..small_cfg(agents, episodes)
    }
}

#[test]
fn photonic_run_is_repeatable_across_jobs_and_resume() {
    let cfg = photonic_cfg(2, 4);
    let (a, b, k) = (tmpdir("ph_jobs1"), tmpdir("ph_jobs2"), tmpdir("ph_killed"));
    let (o1, o2) = (jobs(1), jobs(2));
    let summary = train::train(&cfg, &a, &o1, &NoProgress).expect("photonic run");
    train::train(&cfg, &b, &o2, &NoProgress).expect("photonic run");
    assert_same_run(&a, &b, 2);
    assert_eq!(summary.agents_summary.len(), 2);
    // 42 trainable parameters in the paper's re-uploading ansatz.
    assert_eq!(final_state(&a, 0).actor_params.len(), 42);
    // The run keeps the circuit it trained (the embedded default).
    let kept = std::fs::read_to_string(a.join("circuit.cv")).expect("circuit.cv");
    assert_eq!(kept, cvc::rl::circuit_policy::DEFAULT_CIRCUIT);
    // The state norm column is a probability: truncation loses norm, never adds it.
    for row in csv_rows(&a, 0) {
        let f: Vec<&str> = row.split(',').collect();
        let norm: f64 = f[8].parse().expect("mean_state_norm");
        assert!(norm > 0.0 && norm <= 1.0 + 1e-12, "norm {norm}");
    }
    // Killed after episode 3 (checkpoint at 2), resumed: the same run.
    let kill = RunOptions {
        jobs: 0,
        interrupt_after: Some(3),
        ..RunOptions::default()
    };
    assert!(matches!(
        train::train(&cfg, &k, &kill, &NoProgress),
        Err(TrainError::Interrupted(3))
    ));
    let stored = train::load_run_config(&k).expect("config");
    train::resume(&stored, &k, &RunOptions::default(), &NoProgress).expect("resume");
    assert_same_run(&a, &k, 2);
    for d in [a, b, k] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The error of a training run that must be refused (`why` names the case on failure).
fn refused(cfg: &Config, run: &std::path::Path, why: &str) -> String {
    train::train(cfg, run, &RunOptions::default(), &NoProgress)
        .expect_err(why)
        .to_string()
}

#[test]
fn bad_policy_and_environment_settings_are_refused() {
    let run = tmpdir("badcfg");
    let cfg = Config {
        logits: "policy".into(),
        ..photonic_cfg(1, 1)
    };
    let e = refused(&cfg, &run, "no such output");
    assert!(e.contains("has no output `policy`"), "{e}");
    let circuit = run.with_extension("cv");
    std::fs::write(&circuit, "name broken\nversion 1.0\nDgate(0.1 | 0\n").expect("write");
    let cfg = Config {
        circuit: circuit.display().to_string(),
        ..photonic_cfg(1, 1)
    };
    let e = refused(&cfg, &run, "does not compile");
    assert!(e.contains("does not compile"), "{e}");
    let cfg = Config {
        env: "mountaincar".into(),
        ..small_cfg(1, 1)
    };
    let e = refused(&cfg, &run, "unknown env");
    assert!(e.contains("unknown environment `mountaincar`"), "{e}");
    let cfg = Config {
        policy: "mlp:x".into(),
        ..small_cfg(1, 1)
    };
    assert!(train::train(&cfg, &run, &RunOptions::default(), &NoProgress).is_err());
    // A directory that already holds a run is never overwritten.
    train::train(&small_cfg(1, 3), &run, &RunOptions::default(), &NoProgress).expect("run");
    let before = csv_rows(&run, 0);
    let e = refused(&small_cfg(1, 5), &run, "existing run");
    assert!(e.contains("already holds a training run"), "{e}");
    assert_eq!(csv_rows(&run, 0), before);
    let _ = std::fs::remove_dir_all(run);
    let _ = std::fs::remove_file(circuit);
}

#[test]
fn summary_statistics_and_paper_filter() {
    let mut r = vec![10.0; 19];
    r.extend(vec![200.0; 30]);
    // Window ending at episode k (1-based) has (k - 19) values of 200 among 20.
    // mean >= 195 needs >= 19.47 -> 20 values of 200 -> first at episode 39.
    assert_eq!(log::first_ma_at_least(&r, 195.0), Some(39));
    assert_eq!(log::first_ma_at_least(&[200.0; 19], 195.0), None);
    // A negative threshold (Acrobot's -100): the first window averaging at least it.
    let mut neg = vec![-500.0; 20];
    neg.extend(vec![-80.0; 40]);
    // Window ending at 1-based k holds (k - 20) values of -80: mean >= -100 needs 20 of them.
    assert_eq!(log::first_ma_at_least(&neg, -100.0), Some(40));
    let ma = log::moving_average(&[1.0, 2.0, 3.0, 4.0], 2);
    assert_eq!(ma, vec![1.0, 1.5, 2.5, 3.5]);
    let mut good = vec![20.0; 600];
    good[499] = 150.0;
    assert!(log::paper_filter_keeps(&good));
    let mut low = good.clone();
    low[499] = 99.0;
    assert!(!log::paper_filter_keeps(&low));
    let mut lucky = good.clone();
    lucky[0] = 120.0;
    assert!(!log::paper_filter_keeps(&lucky));
}

#[test]
fn tempered_policy_divides_logits_and_scales_gradients() {
    use cvc::rl::policy::Tempered;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let net = Mlp::glorot(2, 8, 2, &mut rng);
    let mut plain = MlpPolicy { net: net.clone() };
    let mut hot = Tempered::new(Box::new(MlpPolicy { net }), 2.5);
    let obs = [0.2, -0.3];
    let (mut z1, mut z2) = ([0.0; 2], [0.0; 2]);
    plain.logits(&obs, &mut z1);
    hot.logits(&obs, &mut z2);
    assert!((z2[0] - z1[0] / 2.5).abs() < 1e-15 && (z2[1] - z1[1] / 2.5).abs() < 1e-15);
    // Gradient of d . z/tau by central differences on the tempered model.
    let d = [0.7, -0.4];
    let mut g = vec![0.0; 42];
    hot.logits_vjp(&obs, &d, &mut g);
    let p0 = hot.params().to_vec();
    for i in [0, 7, 20, 33, 41] {
        let f = |m: &mut Tempered, delta: f64| {
            let mut p = p0.clone();
            p[i] += delta;
            m.set_params(&p);
            let mut z = [0.0; 2];
            m.logits(&obs, &mut z);
            d[0] * z[0] + d[1] * z[1]
        };
        let fd = (f(&mut hot, 1e-6) - f(&mut hot, -1e-6)) / 2e-6;
        assert!((fd - g[i]).abs() < 1e-8, "param {i}: {fd} vs {}", g[i]);
    }
}

#[test]
fn killed_process_resumes_to_the_same_results() {
    // The real binary, killed (SIGKILL) once its first checkpoint exists, then `--resume`d.
    use std::process::{Command, Stdio};
    let exe = env!("CARGO_BIN_EXE_cvc");
    let cfg = Config {
        checkpoint_every: 7,
        ..small_cfg(2, 300)
    };
    let straight = tmpdir("kill-straight");
    train::train(&cfg, &straight, &RunOptions::default(), &NoProgress).expect("run");
    let killed = tmpdir("kill-proc");
    let out = killed.display().to_string();
    let mut child = Command::new(exe)
        .args([
            "train",
            "--policy",
            "mlp:8",
            "--agents",
            "2",
            "--episodes",
            "300",
            "--seed",
            "42",
        ])
        .args([
            "--checkpoint-every",
            "7",
            "--jobs",
            "2",
            "--no-progress",
            "--out",
            &out,
        ])
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn cvc");
    let first = train::agent_dir(&killed, 0).join("checkpoint.json");
    while !first.exists() && child.try_wait().expect("wait").is_none() {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    // The kill must land mid-run, or the resume below would have nothing to continue.
    assert!(
        child.try_wait().expect("wait").is_none(),
        "cvc train exited before its first checkpoint, so it could not be killed mid-run"
    );
    child.kill().expect("kill cvc train");
    let status = child.wait().expect("wait");
    assert!(
        !status.success(),
        "the killed run exited normally: {status}"
    );
    assert!(
        !killed.join("summary.json").exists(),
        "the killed run wrote summary.json, so it had finished"
    );
    let rows_at_kill = csv_rows(&killed, 0).len();
    assert!(
        rows_at_kill < 300 || csv_rows(&killed, 1).len() < 300,
        "both agents had written all 300 episodes when killed"
    );
    let st = Command::new(exe)
        .args(["train", "--resume", &out, "--no-progress"])
        .stdout(Stdio::null())
        .status()
        .expect("resume");
    assert!(st.success());
    assert_same_run(&straight, &killed, 2);
    eprintln!("killed with {rows_at_kill} rows of agent 0 written");
    let _ = std::fs::remove_dir_all(straight);
    let _ = std::fs::remove_dir_all(killed);
}

// ---------------------------------------------------------------- other environments

fn circuit_file(name: &str) -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/circuits/").to_string() + name
}

/// A Gaussian (Box action) agent on Pendulum-v1, classical and photonic: repeatable with a
/// seed whatever --jobs is, and a killed-then-resumed run equals the uninterrupted one; the
/// log-std trains (moves from its initial value) and is kept in the checkpoint.
#[test]
fn gaussian_agent_on_pendulum_is_repeatable_and_resumable() {
    for (tag, policy, circuit, episodes) in [
        ("mlp", "mlp:8", String::new(), 6),
        ("circ", "circuit", circuit_file("pendulum.cv"), 2),
    ] {
        let cfg = Config {
            env: "Pendulum-v1".into(),
            policy: policy.into(),
            circuit,
            cutoff: 6,
            update_every: 64,
            checkpoint_every: 2,
            ..small_cfg(2, episodes)
        };
        let (a, b, c) = (
            tmpdir(&format!("pend-a-{tag}")),
            tmpdir(&format!("pend-b-{tag}")),
            tmpdir(&format!("pend-c-{tag}")),
        );
        train::train(&cfg, &a, &jobs(1), &NoProgress).expect("run a");
        train::train(&cfg, &b, &jobs(2), &NoProgress).expect("run b");
        assert_same_run(&a, &b, 2);
        let opts = RunOptions {
            jobs: 2,
            interrupt_after: Some(episodes / 2),
            ..RunOptions::default()
        };
        let e = train::train(&cfg, &c, &opts, &NoProgress).expect_err("interrupted");
        assert!(matches!(e, TrainError::Interrupted(_)), "{e}");
        train::resume(&cfg, &c, &jobs(2), &NoProgress).expect("resume");
        assert_same_run(&a, &c, 2);
        let st = final_state(&a, 0);
        assert_eq!(st.env_id, "Pendulum-v1");
        assert_eq!(st.dist_params.len(), 1, "one log-std for the 1-d torque");
        assert_ne!(st.dist_params[0], 0.0, "the log-std trains");
        assert_eq!(st.buffer.action_len, 1);
        // eval replays the Gaussian policy (greedy: its mean) on fresh episodes.
        let ckpt = train::agent_dir(&a, 0).join("checkpoint.json");
        let r = train::eval(&ckpt, 2, true, 3).expect("eval");
        assert_eq!(r.returns.len(), 2);
        assert!(
            r.returns.iter().all(|x| x.is_finite() && *x <= 0.0),
            "{r:?}"
        );
        for d in [a, b, c] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// `--num-envs 4`: four copies per agent in lockstep; the results depend on the seed and the
/// number of copies, never on --jobs, and a resumed run equals the uninterrupted one.
#[test]
fn num_envs_results_are_independent_of_jobs_and_resume() {
    let cfg = Config {
        num_envs: 4,
        checkpoint_every: 8,
        ..small_cfg(2, 16)
    };
    let (a, b, c) = (tmpdir("venv-a"), tmpdir("venv-b"), tmpdir("venv-c"));
    train::train(&cfg, &a, &jobs(1), &NoProgress).expect("run a");
    train::train(&cfg, &b, &jobs(2), &NoProgress).expect("run b");
    assert_same_run(&a, &b, 2);
    assert_eq!(final_state(&a, 0).other_env_rngs.len(), 3);
    let opts = RunOptions {
        jobs: 2,
        interrupt_after: Some(8),
        ..RunOptions::default()
    };
    train::train(&cfg, &c, &opts, &NoProgress).expect_err("interrupted");
    train::resume(&cfg, &c, &jobs(1), &NoProgress).expect("resume");
    assert_same_run(&a, &c, 2);
    // One copy is a different run: the copies change the results.
    let one = tmpdir("venv-one");
    train::train(&small_cfg(2, 16), &one, &jobs(2), &NoProgress).expect("one copy");
    assert_ne!(csv_rows(&a, 0), csv_rows(&one, 0));
    for d in [a, b, c, one] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The circuit/environment contract is checked before anything is written, and the message
/// names both sides: what the circuit takes and gives, what the environment observes and needs.
#[test]
fn circuit_environment_contract_mismatch_names_both_sides() {
    let run = tmpdir("contract");
    // The paper's circuit takes 2 inputs; CartPole-v1 with every component observed gives 4.
    let cfg = Config {
        env: "CartPole-v1".into(),
        obs: "all".into(),
        ..photonic_cfg(1, 1)
    };
    let e = refused(&cfg, &run, "inputs");
    assert!(e.contains("inputs take 2 values"), "{e}");
    assert!(e.contains("observation has 4"), "{e}");
    assert!(e.contains("CartPole-v1"), "{e}");
    // Acrobot (Discrete(3)) seen through --obs 0,1: the inputs fit, the 2 logits do not.
    let cfg = Config {
        env: "Acrobot-v1".into(),
        obs: "0,1".into(),
        ..photonic_cfg(1, 1)
    };
    let e = refused(&cfg, &run, "outputs");
    assert!(e.contains("`logits` has 2 elements"), "{e}");
    assert!(e.contains("Discrete(3) needs 3 logits"), "{e}");
    // A Box action space reads `mean`, which the paper's circuit does not have.
    let cfg = Config {
        env: "Pendulum-v1".into(),
        obs: "0,1".into(),
        ..photonic_cfg(1, 1)
    };
    let e = refused(&cfg, &run, "no mean");
    assert!(
        e.contains("no output `mean`") && e.contains("--mean"),
        "{e}"
    );
    assert!(!run.join("config.toml").exists(), "nothing written");
}

/// summary.json carries the environment's own reward threshold, and the first episode at
/// which an agent's MA20 reaches it.
#[test]
fn summary_threshold_comes_from_the_environment_spec() {
    for (env, threshold) in [("CartPole-v1", Some(475.0)), ("Pendulum-v1", None)] {
        let run = tmpdir(&format!("thr-{env}"));
        let cfg = Config {
            env: env.into(),
            ..small_cfg(1, 2)
        };
        let s = train::train(&cfg, &run, &jobs(1), &NoProgress).expect("run");
        assert_eq!((s.env.as_str(), s.reward_threshold), (env, threshold));
        let json: Value = serde_json::from_str(
            &std::fs::read_to_string(run.join("summary.json")).expect("summary"),
        )
        .expect("json");
        assert_eq!(json["reward_threshold"].as_f64(), threshold);
        assert_eq!(s.agents_summary[0].first_ma_threshold, None, "2 episodes");
        let _ = std::fs::remove_dir_all(run);
    }
}
