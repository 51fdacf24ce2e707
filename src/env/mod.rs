//! Environments: the [`Env`] trait, and the craft world of the paper.
//!
//! An environment reports labels (the true propositions of a state); rewards and
//! episode ends come from the task, not from the environment.

pub mod craft;
pub mod generate;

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
/// Contract: the label is a function of [`Env::state_index`], so learners may cache
/// per-state facts about labels.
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
    /// The number of dense state indices.
    fn num_states(&self) -> usize;
    /// The current state's dense index, below [`Env::num_states`].
    fn state_index(&self) -> usize;
    /// Whether the current state is a dead end (no way to go on).
    fn is_dead_end(&self) -> bool;
    /// Writes the state of the current episode (position, clock, random generator)
    /// for a checkpoint. [default: not supported]
    fn save_state(&self, _w: &mut dyn std::io::Write) -> std::io::Result<()> {
        Err(crate::checkpoint::unsupported("this environment"))
    }
    /// Restores a state written by [`Env::save_state`].
    fn load_state(&mut self, _r: &mut dyn std::io::Read) -> std::io::Result<()> {
        Err(crate::checkpoint::unsupported("this environment"))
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
