//! `cvc eval`: a checkpoint's policy replayed on fresh, seeded resets of its environment.

use super::actor::build_actor;
use super::checkpoint;
use super::error::{io, TrainError};
use super::policy::non_finite_output;
use super::run_dir::{check_circuit_hash, run_circuit};
use super::vec_env::VecEnv;
use crate::ir::params::params_from_json;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Result of `cvc eval`.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalResult {
    pub returns: Vec<f64>,
}

/// Replay the policy of a checkpoint for `episodes` episodes on fresh resets seeded by `seed`;
/// `greedy` takes the distribution's mode (the most probable action, or the Gaussian's mean),
/// otherwise samples.
pub fn eval(
    ckpt: &Path,
    episodes: usize,
    greedy: bool,
    seed: u64,
) -> Result<EvalResult, TrainError> {
    let st = checkpoint::load(ckpt)?;
    let mut cfg = st.config.clone();
    cfg.normalize();
    // A checkpoint at RUN/agent_NNN/checkpoint.json replays on RUN/circuit.cv, the circuit
    // the run trained; one moved elsewhere falls back to the configured file.
    let run = ckpt
        .parent()
        .and_then(Path::parent)
        .filter(|r| !r.as_os_str().is_empty());
    let rc = run_circuit(&cfg, run)?;
    check_circuit_hash(&st, &rc, ckpt)?;
    let cfg = rc.built.clone();
    let mut envs = VecEnv::new(&cfg, seed, 1)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut actor, mut dist) = build_actor(&cfg, envs.spec(), envs.view(), &mut rng)?;
    // The circuit's parameters come from the checkpoint's named `params` (the file
    // `cvc run --params` reads) where it has them.
    let actor_params = match &rc.program {
        Some(p) if !st.params.is_empty() => {
            let text = std::fs::read_to_string(ckpt).map_err(io(ckpt))?;
            params_from_json(p, &text)
                .map_err(|e| TrainError::Resume(format!("{}: {e}", ckpt.display())))?
        }
        _ => st.actor_params.clone(),
    };
    if actor_params.len() != actor.num_params() || st.dist_params.len() != dist.params().len() {
        return Err(TrainError::Resume(format!(
            "{}: parameter count does not match its policy",
            ckpt.display()
        )));
    }
    actor.set_params(&actor_params);
    dist.set_params(&st.dist_params);
    let mut obs = vec![0.0; envs.obs_dim()];
    let mut z = vec![0.0; dist.input_len()];
    let mut action = vec![0.0; dist.action_len()];
    let mut returns = Vec::with_capacity(episodes.min(1 << 16));
    for e in 0..episodes {
        let env_err = |error| TrainError::EnvStep {
            agent: 0,
            episode: e + 1,
            error,
        };
        envs.reset(0, &mut obs).map_err(env_err)?;
        let mut ret = 0.0;
        loop {
            actor.logits(&obs, &mut z);
            if let Some((_, why)) = non_finite_output(&*actor, &z, z.len(), &obs, obs.len()) {
                return Err(TrainError::PolicyFault {
                    agent: 0,
                    episode: e + 1,
                    why,
                });
            }
            dist.set_input(&z);
            if greedy {
                dist.mode(&mut action);
            } else {
                dist.sample(&mut rng, &mut action);
            }
            let s = envs.step(0, &action, &mut obs).map_err(env_err)?;
            ret += s.reward;
            if s.terminated || s.truncated {
                break;
            }
        }
        returns.push(ret);
    }
    Ok(EvalResult { returns })
}
