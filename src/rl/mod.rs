//! Reinforcement learning: environments, policies (classical MLPs; photonic circuits plug in
//! through `PolicyModel`), PPO, and the training runs behind `cvc train` / `cvc eval`.

pub mod actor;
pub mod adam;
pub mod checkpoint;
pub mod circuit_policy;
pub mod config;
pub mod dist;
pub mod env;
pub mod error;
pub mod eval;
pub mod log;
pub mod mlp;
pub mod policy;
pub mod ppo;
pub mod run_dir;
pub mod seed;
pub mod shot_bias;
pub mod train;
pub mod vec_env;
