//! Experiments: the grid of training runs (task set × algorithm × map × seed), how
//! runs are named on disk, sharded across machines and run in parallel.
//!
//! The grid knows nothing about training itself: a run is handed to a runner
//! closure, which in the binary spawns `lpopl train` as a child process. What a run
//! leaves behind is the file contract of a run folder:
//! `DIR/<tasks>/<algo>/map<m>/seed<s>/` holding `curve.csv`, `summary.json` (its
//! presence means the run is done) and `config.toml`.

pub mod grid;
pub mod train;

use anyhow::{bail, Result};

/// Builds the agent of `cfg.algo` with the DQN learner.
pub fn dqn_agent(
    _cfg: &train::RunConfig,
    _setup: &mut train::Setup,
) -> Result<Box<dyn crate::algo::Agent>> {
    bail!("the DQN learner is not wired into the algorithms yet")
}
