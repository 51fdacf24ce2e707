//! The algorithms: LPOPL and the baselines DQN-L, HRL-E and HRL-L, the curriculum,
//! and the training loop with periodic greedy tests.
//!
//! Every algorithm is an [`Agent`]; the learner of its Q-functions (tabular or DQN)
//! is a parameter. [`train`] runs the paper's loop: the curriculum picks the task,
//! episodes run until the task progresses to true or false, every transition is
//! handed to the agent, and every `test_every` steps each task is run greedily from
//! the start and scored against its exact optimal value.
//!
//! This file holds the types the loop and the agents share ([`Algo`],
//! [`TrainConfig`], [`Problem`], [`Mode`], [`Agent`], [`TestPoint`],
//! [`TrainStats`], [`Hooks`], [`Interrupted`]); `training.rs` the loop itself, its
//! greedy tests and its checkpoint state ([`train_stage`], [`test()`],
//! [`Resumed`], [`restore`]); `curriculum.rs` the curriculum ([`Curriculum`]);
//! [`flat`], [`hrl`] and [`sac`] the agents; [`omega`] LPOPL over tasks that never
//! end, with its own loop.

mod curriculum;
pub mod flat;
pub mod hrl;
pub mod omega;
pub mod sac;
mod training;

use std::io::{self, Read, Write};

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::learn::{Obs, Schedule};
use crate::ltl::{Automaton, Label, StateId};

pub use curriculum::{Arrival, Curriculum, CurriculumConfig, Tasks};
pub use training::{
    normalise, restore, run_episode, test, train, train_stage, train_with, Resumed,
};

/// The algorithms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// LTL progression for off-policy learning: one Q-function per sub-task, all
    /// updated from every transition.
    Lpopl,
    /// Q-learning on the product of the environment and each task's automaton, one
    /// learner per task, from its own episodes only.
    DqnL,
    /// Options for every object proposition with a meta-controller.
    HrlE,
    /// HRL-E offering only options that progress the task.
    #[value(name = "hrl-l")]
    HrlL,
}

impl Algo {
    /// Every algorithm, in the order of the paper's legends.
    pub const ALL: [Algo; 4] = [Algo::Lpopl, Algo::DqnL, Algo::HrlE, Algo::HrlL];

    /// The name used in commands, settings files, run folders and Python: the one
    /// spelling (clap's and serde's kebab-case names agree with it, a unit test
    /// checks).
    pub const fn name(self) -> &'static str {
        match self {
            Algo::Lpopl => "lpopl",
            Algo::DqnL => "dqn-l",
            Algo::HrlE => "hrl-e",
            Algo::HrlL => "hrl-l",
        }
    }
}

/// An algorithm name that is not one of [`Algo::ALL`]'s.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{0}` (expected one of: {names})", names = Algo::ALL.map(Algo::name).join(", "))]
pub struct UnknownAlgo(pub String);

impl std::str::FromStr for Algo {
    type Err = UnknownAlgo;

    fn from_str(s: &str) -> Result<Algo, UnknownAlgo> {
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAlgo(s.to_string()))
    }
}

/// Settings of the training loop shared by all algorithms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Training steps of a run. [default: 100 000, the paper]
    pub steps: u64,
    /// Discount γ. [default: 0.9, the paper]
    pub gamma: f64,
    /// Test every this many training steps. [default: 100, the paper; its code: 1 000]
    pub test_every: u64,
    /// The most steps of a greedy test episode. [default: 100, the paper]
    pub test_steps: u64,
    /// The seed of the run's random generator. [default: 0]
    pub seed: u64,
    /// How the tasks are read: `cosafe` (the paper's) or `ltlf` (finite traces,
    /// with `G`, `R`, `W`, `WX`; see `docs/ltlf.md`). [default: cosafe, the paper]
    pub semantics: crate::ltl::Semantics,
    /// Exploration ε over the steps of each curriculum visit.
    /// [default: 1.0 → 0.02 over 5 000 steps, the paper]
    pub epsilon: Schedule,
    /// The curriculum. [default: the paper's]
    pub curriculum: CurriculumConfig,
    /// Tasks that arrive during the run, in increasing order of step
    /// (`[[train.arrivals]]`, see [`Arrival`]). [default: none]
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub arrivals: Vec<Arrival>,
    /// Save a checkpoint (the whole state of the run, so that an interrupted run
    /// resumes and ends as if never stopped) every this many training steps; 0:
    /// never. [default: 10 000, for the tabular and the DQN learner]
    pub checkpoint_every: u64,
    /// Test hook (feature `test-hooks`): stop with an error right after the first
    /// checkpoint at or after this step, as if the process were killed there. Not
    /// part of the written configuration. [default: none]
    #[cfg(feature = "test-hooks")]
    #[doc(hidden)]
    #[serde(skip)]
    pub stop_after: Option<u64>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            steps: 100_000,
            gamma: 0.9,
            test_every: 100,
            test_steps: 100,
            seed: 0,
            semantics: crate::ltl::Semantics::Cosafe,
            epsilon: Schedule {
                start: 1.0,
                end: 0.02,
                steps: 5_000,
            },
            curriculum: CurriculumConfig::default(),
            arrivals: Vec::new(),
            checkpoint_every: 10_000,
            #[cfg(feature = "test-hooks")]
            stop_after: None,
        }
    }
}

/// A learning problem: an environment, the automaton of the task set, the
/// tasks' initial states and their optimal values.
pub struct Problem<E> {
    /// The environment (a template: training and tests run in forks of it).
    pub env: E,
    /// The automaton of all tasks.
    pub automaton: Automaton,
    /// The optimal discounted return of each task from the start (normaliser; 1
    /// where it is unknown, so scores are then the discounted rewards themselves).
    pub optimal: Vec<f64>,
}

impl<E> Problem<E> {
    /// Builds a problem; `optimal` holds each task's optimal value from the start.
    pub fn new(env: E, automaton: Automaton, optimal: Vec<f64>) -> Problem<E> {
        Problem {
            env,
            automaton,
            optimal,
        }
    }

    /// The number of tasks.
    pub fn num_tasks(&self) -> usize {
        self.automaton.tasks().len()
    }

    /// The automaton's class of `label` ([`NO_CLASS`] outside its alphabet).
    #[inline]
    pub fn class(&self, label: Label) -> u32 {
        self.automaton
            .class_of(label)
            .map_or(NO_CLASS, |c| c as u32)
    }

    /// The automaton state after `q` reads a label of class `class` (a label
    /// outside the alphabet falsifies).
    #[inline]
    pub fn next(&self, q: StateId, class: u32) -> StateId {
        match class {
            NO_CLASS => Automaton::FALSE,
            c => self.automaton.next(q, c as usize),
        }
    }

    /// The automaton state after `q` reads `label`.
    #[inline]
    pub fn advance(&self, q: StateId, label: Label) -> StateId {
        self.next(q, self.class(label))
    }
}

/// The class code of a label the automaton's alphabet does not hold.
pub const NO_CLASS: u32 = u32::MAX;

/// Whether an action is chosen for training (with exploration) or for a test.
pub enum Mode<'a> {
    /// Training: explore with probability `epsilon`.
    Train {
        /// The exploration rate.
        epsilon: f64,
        /// The run's random generator.
        rng: &'a mut ChaCha8Rng,
    },
    /// A greedy test.
    Test,
}

/// An agent: picks actions for a task and learns from transitions.
///
/// `A` is the action the agent takes, its environment's [`Env::Action`](crate::env::Env::Action): `usize`
/// (discrete actions, the default) for every agent over the craft world and the
/// discrete Python environments, `Vec<f32>` for continuous ones.
pub trait Agent<A = usize>: Send {
    /// Whether observations must carry features.
    fn needs_features(&self) -> bool;
    /// Whether one evaluation at an observation gives every member's values
    /// ([`QFunctions::one_pass_serves_all`](crate::learn::QFunctions::one_pass_serves_all)).
    /// [default: no]
    fn one_pass_serves_all(&self) -> bool {
        false
    }
    /// An episode of `task` starts in automaton state `q` at `obs`.
    fn begin(&mut self, task: usize, q: StateId, obs: &Obs<'_>, test: bool);
    /// Writes into `action` the action for `task` in automaton state `q` at `obs`
    /// (a buffer the caller keeps from step to step, so that a vector action needs
    /// no allocation).
    fn act(&mut self, task: usize, q: StateId, obs: &Obs<'_>, mode: Mode<'_>, action: &mut A);
    /// Records a training transition: `obs` in `q`, `action`, then `obs2` whose
    /// label has class `class`, the task now in `q2`.
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        task: usize,
        q: StateId,
        obs: &Obs<'_>,
        action: &A,
        obs2: &Obs<'_>,
        class: u32,
        q2: StateId,
    );
    /// Learns from what [`Agent::record`] recorded this step, for `task` in `q`
    /// (the state the transition started from).
    fn update(&mut self, task: usize, q: StateId);
    /// The number of Q-functions the agent learns (sub-tasks, options, ...).
    fn num_members(&self) -> usize;
    /// Writes everything the agent has learned and the state of its current
    /// training episode, for a checkpoint. [default: not supported]
    fn save(&self, _w: &mut dyn Write) -> io::Result<()> {
        Err(crate::checkpoint::unsupported("this agent"))
    }
    /// Restores a state written by [`Agent::save`] into an agent built the same way.
    fn load(&mut self, _r: &mut dyn Read) -> io::Result<()> {
        Err(crate::checkpoint::unsupported("this agent"))
    }
    /// LPOPL's learner of the sub-tasks' Q-functions ([`crate::learn::QFunctions::as_any`]),
    /// so that a warm start can hand learned sub-tasks from one agent to another.
    /// [default: none — the baselines learn no Q-function per sub-task]
    fn lpopl_learner(&mut self) -> Option<&mut dyn std::any::Any> {
        None
    }
    /// Writes network weights into `dir` (safetensors). [default: nothing]
    fn export_weights(&self, _dir: &std::path::Path) -> io::Result<()> {
        Ok(())
    }
    /// Reads the weights [`Agent::export_weights`] wrote into `dir` back, for an
    /// agent that acts greedily as the saved one did (its training state is not
    /// restored). [default: not supported]
    fn import_weights(&mut self, _dir: &std::path::Path) -> io::Result<()> {
        Err(io::Error::new(
            io::ErrorKind::Unsupported,
            "this agent is read back from its full state (agent.bin) only",
        ))
    }
}

/// One test point: the training step and each task's normalised reward.
#[derive(Clone, Debug, PartialEq)]
pub struct TestPoint {
    /// The training step after which the test ran.
    pub step: u64,
    /// Each task's normalised discounted reward, in task order.
    pub rewards: Vec<f64>,
}

impl TestPoint {
    /// The mean over tasks.
    pub fn mean(&self) -> f64 {
        self.rewards.iter().sum::<f64>() / self.rewards.len().max(1) as f64
    }
}

/// What a finished run reports.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainStats {
    /// Training steps taken.
    pub steps: u64,
    /// Episodes started.
    pub episodes: u64,
    /// Seconds spent training, tests excluded.
    pub train_seconds: f64,
    /// Seconds spent testing.
    pub test_seconds: f64,
    /// Curriculum visits.
    pub visits: u64,
}

/// What [`train_with`] reports as it goes.
pub trait Hooks {
    /// A test point, as it is measured (so results can be written as they come).
    fn on_test(&mut self, point: &TestPoint) -> anyhow::Result<()>;
    /// A checkpoint at training step `step`: the bytes [`restore`] takes.
    fn on_checkpoint(&mut self, _step: u64, _state: &[u8]) -> anyhow::Result<()> {
        Ok(())
    }
    /// Asked after every training step: stop now? The loop then hands a
    /// checkpoint of this step to [`Hooks::on_checkpoint`] and returns
    /// [`Interrupted`]. [default: never]
    fn should_stop(&mut self) -> bool {
        false
    }
}

/// The error of a training loop stopped by [`Hooks::should_stop`], after its
/// checkpoint was written.
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted at step {step}; the checkpoint is kept, so the same run started again resumes"
)]
pub struct Interrupted {
    /// The training step of the checkpoint.
    pub step: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_algorithm_has_one_name_on_the_command_line_in_files_and_in_python() {
        for algo in Algo::ALL {
            let clap = clap::ValueEnum::to_possible_value(&algo).expect("a value");
            assert_eq!(clap.get_name(), algo.name());
            let toml = toml::Value::try_from(algo).expect("serialises");
            assert_eq!(toml.as_str(), Some(algo.name()));
            assert_eq!(algo.name().parse::<Algo>(), Ok(algo));
        }
        let err = "ppo".parse::<Algo>().unwrap_err().to_string();
        assert!(err.contains("lpopl, dqn-l, hrl-e, hrl-l"), "{err}");
    }
}
