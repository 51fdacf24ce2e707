//! Environments: the [`Env`] trait, the craft world of the paper, the zones world
//! and the letter world ([`letter`], the 7×7 torus of LTL2Action and DeepLTL).
//!
//! An environment reports labels (the true propositions of a state); rewards and
//! episode ends come from the task, not from the environment.

pub mod craft;
pub mod generate;
pub mod letter;
pub mod svg;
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

/// What an environment's actions are: what [`Env::step`] takes.
///
/// `usize` for a discrete environment (an index below its number of actions),
/// `Vec<f32>` for a continuous one (one value per dimension, within the bounds of
/// its [`ActionSpace::Box`]). The default value is what an agent's action buffer
/// starts as before the agent writes into it.
pub trait Action: Clone + Default + std::fmt::Debug + Send + Sync + 'static {}

impl Action for usize {}

impl Action for Vec<f32> {}

/// The actions of an environment, described as Gymnasium describes them.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionSpace {
    /// `n` discrete actions, `0..n` (the action type `usize`).
    Discrete(usize),
    /// A box of real vectors, `low[i] <= a[i] <= high[i]` (the action type
    /// `Vec<f32>`); build it with [`ActionSpace::continuous`], which checks the
    /// bounds.
    Box {
        /// The lower bound of each dimension.
        low: Vec<f32>,
        /// The upper bound of each dimension.
        high: Vec<f32>,
    },
}

/// Bounds of a continuous action space the learners cannot take.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BoundsError {
    /// No dimension at all.
    #[error("the action space has no dimension: a continuous action needs at least one")]
    Empty,
    /// `low` and `high` differ in length.
    #[error("the action space's bounds differ in length: {low} lower and {high} upper bounds")]
    Lengths {
        /// The length of `low`.
        low: usize,
        /// The length of `high`.
        high: usize,
    },
    /// An infinite or NaN bound.
    #[error(
        "dimension {dim} of the action space has the bounds [{low}, {high}]: the learners \
         need finite bounds (a squashed policy is scaled to them); wrap the environment \
         to rescale its actions into a finite box"
    )]
    Infinite {
        /// The dimension.
        dim: usize,
        /// Its lower bound.
        low: f32,
        /// Its upper bound.
        high: f32,
    },
    /// `low > high` in some dimension (or both equal: no room to act).
    #[error(
        "dimension {dim} of the action space has the bounds [{low}, {high}]: the lower \
         bound must be below the upper one"
    )]
    Order {
        /// The dimension.
        dim: usize,
        /// Its lower bound.
        low: f32,
        /// Its upper bound.
        high: f32,
    },
}

impl ActionSpace {
    /// The box `[low, high]`, its bounds checked.
    ///
    /// # Errors
    /// No dimension, bounds of different lengths, an infinite or NaN bound, or a
    /// lower bound not below its upper one.
    pub fn continuous(low: Vec<f32>, high: Vec<f32>) -> Result<ActionSpace, BoundsError> {
        let space = ActionSpace::Box { low, high };
        space.check()?;
        Ok(space)
    }

    /// Checks a box's bounds as [`ActionSpace::continuous`] does (a discrete
    /// space is always well formed; whether a learner takes its size is the
    /// learner's check).
    ///
    /// # Errors
    /// See [`ActionSpace::continuous`].
    pub fn check(&self) -> Result<(), BoundsError> {
        let ActionSpace::Box { low, high } = self else {
            return Ok(());
        };
        if low.len() != high.len() {
            return Err(BoundsError::Lengths {
                low: low.len(),
                high: high.len(),
            });
        }
        if low.is_empty() {
            return Err(BoundsError::Empty);
        }
        for (dim, (&l, &h)) in low.iter().zip(high).enumerate() {
            if !l.is_finite() || !h.is_finite() {
                return Err(BoundsError::Infinite {
                    dim,
                    low: l,
                    high: h,
                });
            }
            if l >= h {
                return Err(BoundsError::Order {
                    dim,
                    low: l,
                    high: h,
                });
            }
        }
        Ok(())
    }

    /// The number of discrete actions (None for a box).
    pub fn discrete(&self) -> Option<usize> {
        match self {
            ActionSpace::Discrete(n) => Some(*n),
            ActionSpace::Box { .. } => None,
        }
    }

    /// The number of dimensions of a box (None for a discrete space).
    pub fn dim(&self) -> Option<usize> {
        match self {
            ActionSpace::Discrete(_) => None,
            ActionSpace::Box { low, .. } => Some(low.len()),
        }
    }

    /// What the space is, for messages: `4 discrete actions`, `a box of 2 dimensions`.
    pub fn describe(&self) -> String {
        match self {
            ActionSpace::Discrete(n) => format!("{n} discrete actions"),
            ActionSpace::Box { low, .. } => format!("a box of {} dimensions", low.len()),
        }
    }
}

/// An environment in Gymnasium's vocabulary, labelled with propositions.
///
/// The label is read from every state as the environment reports it; the dense
/// state index (for tabular learners) may grow as states are discovered
/// ([`Env::num_states`] is then a hint, not a bound).
pub trait Env {
    /// What [`Env::step`] takes: `usize` for discrete actions, `Vec<f32>` for
    /// continuous ones.
    type Action: Action;
    /// The propositions the labels speak of.
    fn vocab(&self) -> &Vocab;
    /// The actions: [`ActionSpace::Discrete`] with `Action = usize`,
    /// [`ActionSpace::Box`] with `Action = Vec<f32>`.
    fn action_space(&self) -> ActionSpace;
    /// Starts an episode; all randomness of the episode derives from `seed`.
    /// Returns the label of the initial state.
    fn reset(&mut self, seed: u64) -> Label;
    /// Takes `action` (an index below the number of discrete actions, or a vector
    /// within the box of [`Env::action_space`]).
    fn step(&mut self, action: &Self::Action) -> Step;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_needs_finite_ordered_bounds_of_one_length() {
        let ok = ActionSpace::continuous(vec![-1.0, 0.0], vec![1.0, 2.0]).unwrap();
        assert_eq!(ok.dim(), Some(2));
        assert_eq!(ok.discrete(), None);
        assert_eq!(ActionSpace::Discrete(4).discrete(), Some(4));
        let inf = ActionSpace::continuous(vec![-1.0, f32::NEG_INFINITY], vec![1.0, 1.0]);
        let e = inf.unwrap_err();
        assert_eq!(
            e,
            BoundsError::Infinite {
                dim: 1,
                low: f32::NEG_INFINITY,
                high: 1.0
            }
        );
        assert!(e.to_string().contains("finite bounds"), "{e}");
        assert!(ActionSpace::continuous(vec![0.0], vec![f32::NAN]).is_err());
        assert_eq!(
            ActionSpace::continuous(vec![1.0], vec![1.0]).unwrap_err(),
            BoundsError::Order {
                dim: 0,
                low: 1.0,
                high: 1.0
            }
        );
        assert_eq!(
            ActionSpace::continuous(vec![], vec![]).unwrap_err(),
            BoundsError::Empty
        );
        assert_eq!(
            ActionSpace::continuous(vec![0.0], vec![1.0, 2.0]).unwrap_err(),
            BoundsError::Lengths { low: 1, high: 2 }
        );
    }
}
