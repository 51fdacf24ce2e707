//! Environments: the [`Env`] trait, and the craft world of the paper.
//!
//! An environment reports labels (the true propositions of a state); rewards and
//! episode ends come from the task, not from the environment.

pub mod craft;
pub mod generate;
pub mod zones;

use crate::ltl::{Label, Vocab};

/// What one [`Env::step`] reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Step {
    /// The label of the new state.
    pub label: Label,
    /// The environment itself ended (a terminal state of the environment).
    pub terminated: bool,
    /// The environment cut the episode short (a time limit of its own).
    pub truncated: bool,
}

/// An environment in Gymnasium's vocabulary, labelled with propositions.
///
/// The label is read from every state as the environment reports it; the dense
/// state index (for tabular learners) may grow as states are discovered
/// ([`Env::num_states`] is then a hint, not a bound).
pub trait Env {
    /// The propositions the labels speak of.
    fn vocab(&self) -> &Vocab;
    /// The number of discrete actions.
    fn num_actions(&self) -> usize;
    /// Starts an episode; all randomness of the episode derives from `seed`.
    /// Returns the label of the initial state.
    fn reset(&mut self, seed: u64) -> Label;
    /// Takes `action` (below [`Env::num_actions`]).
    fn step(&mut self, action: usize) -> Step;
    /// The label of the current state.
    fn label(&self) -> Label;
    /// The length of the feature vector.
    fn num_features(&self) -> usize;
    /// Writes the current state's features into `out` (length [`Env::num_features`]).
    fn features(&self, out: &mut [f32]);
    /// The number of dense state indices known so far (for an environment whose
    /// states are discovered as they come, the tables grow past it).
    fn num_states(&self) -> usize;
    /// The current state's dense index.
    fn state_index(&self) -> usize;
    /// Whether the current state is a dead end (no way to go on).
    fn is_dead_end(&self) -> bool;
    /// The divisor of the features for a DQN learner whose `feature_divisor` is 0
    /// (automatic). [default: 1, the features as they are]
    fn default_feature_divisor(&self) -> f32 {
        1.0
    }
    /// A second environment like this one, for greedy tests that must not disturb
    /// the training episode.
    fn fork(&self) -> anyhow::Result<Self>
    where
        Self: Sized;
    /// The error of the last [`Env::reset`] or [`Env::step`], if it failed (an
    /// environment that calls out to user code: its step then reports `terminated`,
    /// and the training loop stops with this error before it learns from the step).
    /// [default: never]
    fn take_error(&mut self) -> Option<anyhow::Error> {
        None
    }
    /// Writes the state of the current episode (position, clock, random generator)
    /// for a checkpoint. [default: nothing; the episode under way restarts on resume]
    fn save_state(&self, _w: &mut dyn std::io::Write) -> std::io::Result<()> {
        Ok(())
    }
    /// Restores a state written by [`Env::save_state`]; returns whether the episode
    /// under way was restored (if not, a resumed run starts a new one).
    /// [default: not restored]
    fn load_state(&mut self, _r: &mut dyn std::io::Read) -> std::io::Result<bool> {
        Ok(false)
    }
}

/// An environment whose dynamics can be enumerated, for exact planning.
pub trait Model {
    /// The number of dense state indices.
    fn num_states(&self) -> usize;
    /// The number of discrete actions.
    fn num_actions(&self) -> usize;
    /// The state index at reset.
    fn start_state(&self) -> usize;
    /// The label of state `s`.
    fn state_label(&self, s: usize) -> Label;
    /// Appends to `out` the successors of taking `a` in `s`, with their
    /// probabilities (summing to 1).
    fn successors(&self, s: usize, a: usize, out: &mut Vec<(usize, f64)>);
}
