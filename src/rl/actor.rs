//! Building an agent's actor for an environment: the policy model (a compiled circuit or an
//! MLP) and the action distribution over its outputs, after checking the circuit/environment
//! contract (inputs = observation values the actor sees, outputs = actions or action dims).

use super::circuit_policy::{
    compile_source, CircuitPolicy, PolicyError, DEFAULT_CIRCUIT, DEFAULT_CIRCUIT_NAME,
};
use super::config::Config;
use super::dist::{ActionDist, Categorical, DiagGaussian};
use super::env::{EnvSpec, Space};
use super::mlp::{Mlp, MlpPolicy};
use super::policy::{PolicyModel, Tempered};
use super::vec_env::ObsView;
use crate::ir::program::Program;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Why an actor could not be built (the trainer reports it as a policy error).
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    #[error("{0}")]
    Policy(String),
    #[error("{}: {error}", path.display())]
    Io {
        path: std::path::PathBuf,
        /// Not a `#[source]`: the message already says it, and a source would repeat it
        /// as the "Caused by:" line of the binary's report.
        error: std::io::Error,
    },
}

/// An actor: the policy model and the action distribution over its outputs.
pub type Actor = (Box<dyn PolicyModel>, Box<dyn ActionDist>);

/// The policy head an action space needs: the distribution, the circuit output it reads, and
/// the flag that names that output.
struct Head {
    dist: Box<dyn ActionDist>,
    output: String,
    flag: &'static str,
    /// `Discrete(2): 2 actions`, `Box(1,): 1 dimension`.
    needs: String,
}

fn head(cfg: &Config, action: &Space) -> Result<Head, ActorError> {
    match action {
        Space::Discrete(n) => Ok(Head {
            dist: Box::new(Categorical::new(*n)),
            output: cfg.logits.clone(),
            flag: "--logits",
            needs: format!("{} needs {n} logits", action.describe()),
        }),
        Space::Box { low, .. } => {
            if cfg.tau != 1.0 {
                return Err(ActorError::Policy(format!(
                    "tau = {} divides categorical logits; the action space {} takes a Gaussian \
                     (leave tau at 1)",
                    cfg.tau,
                    action.describe()
                )));
            }
            Ok(Head {
                dist: Box::new(DiagGaussian::new(low.len(), cfg.log_std_init)),
                output: cfg.mean.clone(),
                flag: "--mean",
                needs: format!("{} needs a mean of {}", action.describe(), low.len()),
            })
        }
    }
}

/// The actor of `cfg.policy` for the environment `spec` seen through `view`: the policy model
/// and the distribution over its outputs (Discrete(n): a categorical over `logits[n]`;
/// Box(k): a diagonal Gaussian with mean `mean[k]` and a trainable log-std).
///
/// `mlp:H`: a Glorot-initialised obs-H-outputs tanh MLP. `circuit`: compiles `cfg.circuit`
/// (or the embedded `circuits/cartpole_reupload.cv`) at `cfg.cutoff` (0: the file's), feeds the
/// observation to its `input`, reads the head's output, draws params from their `~ init` with
/// `rng`; its `l2_mask` marks the active-gate magnitudes; `cfg.noise.shots > 0` makes its
/// outputs shot estimates (see [`CircuitPolicy::new`]). `tau != 1` divides the logits.
pub fn build_actor(
    cfg: &Config,
    spec: &EnvSpec,
    view: &ObsView,
    rng: &mut ChaCha8Rng,
) -> Result<Actor, ActorError> {
    let head = head(cfg, &spec.action)?;
    let obs_dim = view.len();
    let out_len = head.dist.input_len();
    cfg.noise
        .validate()
        .map_err(|e| ActorError::Policy(e.to_string()))?;
    let model: Box<dyn PolicyModel> = if let Some(h) = cfg.policy.strip_prefix("mlp:") {
        if cfg.noise.shots > 0 {
            return Err(ActorError::Policy(format!(
                "noise.shots = {}: shots are measurement outcomes of a circuit; policy `{}` \
                 has none (use 0)",
                cfg.noise.shots, cfg.policy
            )));
        }
        let hidden: usize = h.parse().ok().filter(|&n| n > 0).ok_or_else(|| {
            ActorError::Policy(format!(
                "policy `{}`: expected mlp:H with H >= 1",
                cfg.policy
            ))
        })?;
        Box::new(MlpPolicy {
            net: Mlp::glorot(obs_dim, hidden, out_len, rng),
        })
    } else if cfg.policy == "circuit" {
        let program = circuit_program(cfg)?;
        let cutoff = (cfg.cutoff > 0).then_some(cfg.cutoff);
        let operators = crate::exec::Operators::parse(&cfg.operators)
            .ok_or_else(|| ActorError::Policy(format!("unknown operators `{}`", cfg.operators)))?;
        let sides = format!(
            "{}: the actor sees {obs_dim} observation values ({}, {}) and the action space {}",
            spec.id,
            spec.observation.describe(),
            view.describe(),
            head.needs
        );
        Box::new(
            CircuitPolicy::new(
                &program,
                &head.output,
                head.flag,
                cutoff,
                operators,
                obs_dim,
                out_len,
                cfg.noise.shots,
                rng,
            )
            .map_err(|e| {
                let name = circuit_name(cfg);
                ActorError::Policy(match e {
                    PolicyError::Contract(m) => format!("{name}: {m}; {sides}"),
                    PolicyError::Circuit(m) => format!("{name}: {m}"),
                })
            })?,
        )
    } else {
        return Err(ActorError::Policy(format!(
            "unknown policy `{}` (expected `circuit` or `mlp:H`)",
            cfg.policy
        )));
    };
    let model = if cfg.tau == 1.0 {
        model
    } else {
        Box::new(Tempered::new(model, cfg.tau))
    };
    Ok((model, head.dist))
}

/// The circuit file a config names, or the embedded default's name.
pub fn circuit_name(cfg: &Config) -> String {
    if cfg.circuit.is_empty() {
        DEFAULT_CIRCUIT_NAME.to_string()
    } else {
        cfg.circuit.clone()
    }
}

/// Source text of the configured circuit (`cfg.circuit`, or the embedded re-uploading one).
pub fn circuit_source(cfg: &Config) -> Result<String, ActorError> {
    if cfg.circuit.is_empty() {
        return Ok(DEFAULT_CIRCUIT.to_string());
    }
    let p = Path::new(&cfg.circuit);
    std::fs::read_to_string(p).map_err(|error| ActorError::Io {
        path: p.to_path_buf(),
        error,
    })
}

/// Compiles the configured circuit to the IR (diagnostics rendered into the error), with the
/// noise model's channels inserted (`cfg.noise`).
fn circuit_program(cfg: &Config) -> Result<Program, ActorError> {
    let text = circuit_source(cfg)?;
    let program = compile_source(&circuit_name(cfg), &text).map_err(ActorError::Policy)?;
    if cfg.noise.is_noiseless() {
        return Ok(program);
    }
    crate::ir::noise::apply(&program, &cfg.noise).map_err(|e| ActorError::Policy(e.to_string()))
}
