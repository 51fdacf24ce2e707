//! The files of a run folder `DIR/<tasks>/<algo>/map<m>/seed<s>/` and what
//! `summary.json` holds.
//!
//! A run writes `config.toml` (its resolved settings, [`super::RunConfig`]) first,
//! `curve.csv` as it goes (one row per test: the step, each task's normalised
//! reward, their mean), `checkpoint.bin` every so often, and `summary.json` last,
//! atomically: its presence means the run is done.

use serde::{Deserialize, Serialize};

use crate::algo::Algo;
use crate::ltl::BUILTIN;

/// The task sets of the paper, in the order of its figures (the built-in sets'
/// names).
pub const EXPERIMENTS: [&str; 3] = [BUILTIN[0].0, BUILTIN[1].0, BUILTIN[2].0];

/// The algorithms compared in the paper, in the order of its legends.
pub const ALGOS: [&str; 4] = [
    Algo::ALL[0].name(),
    Algo::ALL[1].name(),
    Algo::ALL[2].name(),
    Algo::ALL[3].name(),
];

/// The run's resolved settings.
pub const CONFIG_FILE: &str = "config.toml";

/// The learning curve, one row per test.
pub const CURVE_FILE: &str = "curve.csv";

/// The file whose presence (and validity) marks a run as done.
pub const SUMMARY_FILE: &str = "summary.json";

/// The whole state of an unfinished run, to resume from.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";

/// The lock a training process holds on its run folder.
pub const LOCK_FILE: &str = "lock";

/// The saved agent (`train --save`).
pub const AGENT_FILE: &str = "agent.bin";

/// The sub-tasks of a saved agent, in member order (`train --save`).
pub const SUBTASKS_FILE: &str = "subtasks.json";

/// The `summary.json` of a finished run: written by
/// [`crate::experiment::train::run`], read by [`crate::eval::report`]. Fields past the file contract's
/// minimum default when absent, and unknown fields are ignored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Mean normalised reward at the last test.
    pub final_score: f64,
    /// The first test step at which the mean reached 1.0 (None: never).
    #[serde(default)]
    pub steps_to_1: Option<u64>,
    /// Training steps.
    pub steps: u64,
    /// Training steps per second, tests excluded.
    pub steps_per_second: f64,
    /// Sub-tasks of the task set's automaton.
    pub subtasks: usize,
    /// Q-functions the agent learned.
    #[serde(default)]
    pub members: usize,
    /// Wall time of the whole run, seconds.
    pub seconds: f64,
    /// Seconds spent in tests.
    #[serde(default)]
    pub test_seconds: f64,
    /// Episodes started.
    #[serde(default)]
    pub episodes: u64,
    /// Curriculum visits.
    #[serde(default)]
    pub visits: u64,
    /// The algorithm.
    pub algo: String,
    /// The task set.
    pub tasks: String,
    /// The map: its number for the paper's maps, else the path.
    pub map: serde_json::Value,
    /// The seed.
    pub seed: u64,
    /// The learner.
    pub learner: String,
    /// The fewest steps of each task.
    #[serde(default)]
    pub optimal_steps: Vec<Option<u32>>,
}
