//! Zero-shot composition: learned sub-tasks as options with exact exit models,
//! and a planner over a new task's automaton.
//!
//! # Options
//! Every learned sub-task of an LPOPL agent is an *option*: a state `o` of an
//! automaton shared with the new tasks (see [`crate::experiment::transfer`]) that
//! some member of the agent has learned. Run from a world state, the option follows
//! the greedy policy of its member; after every step its own formula progresses
//! over the new label (`o → next(o, label)`), so it hands over to the member of its
//! next sub-task, as the agent would on the task it was trained for.
//!
//! # Exit models
//! For a new task's automaton state `u`, a world state `s` and an option `o`, the
//! option runs from `s` until the task leaves `u`, until its own formula becomes
//! `true` or `false` (or reaches a sub-task no member learned), or until
//! [`ComposeConfig::option_steps`] steps have passed. In a world that can be
//! enumerated ([`Model`](crate::env::Model)) the greedy policy makes this an absorbing Markov chain
//! over (world state, option state), and the planner needs three numbers of it
//! per start state: the probability of falsifying the task, of running past the
//! limit, and the option's value given the values of the ends. They are computed
//! backward, for all start states of one (o, u) at once, by dynamic programming
//! over the step limit (`W_h = γ (e + P W_(h−1))`, `W_0 = 0`, exact, no sampling;
//! [`Composer::summary`]). The forward [`ExitModel`] of one start state — the
//! distribution over the ends, (next task state, world state) with probability,
//! `E[γ^k]` and `E[k]` — is kept for inspection ([`Composer::model`],
//! [`exit_model`]): the distribution over (world state, option state) pushed
//! forward step by step.
//! Where the world cannot be enumerated, [`rollout`] estimates them from
//! rollouts in copies of the environment instead.
//!
//! # Planning
//! `V(u, s) = max_o Σ_exits p · (γ^(k−1) if u' = true; γ^k V(u', s') otherwise)`:
//! the expected discounted reward of the task as the paper's score measures it
//! (reward 1 on the step that satisfies it, discount γ per step; falsifying
//! scores 0). The task states reachable from the start are solved for every world
//! state, successors first (strongly connected components of the automaton in
//! reverse topological order; a component with a cycle by Gauss–Seidel value
//! iteration to convergence). With [`Rule::Safe`], an option is allowed at
//! (u, s) only if its probability of falsifying the task is at most
//! [`ComposeConfig::tolerance`] (0: never). Execution is closed loop
//! ([`Composer::run`]): after every option ends, the next is chosen from the
//! state the agent is actually in.
//!
//! [`Rule::Relaxed`] is the relaxed matching of the transfer literature's option
//! compositions (LTL-Transfer), for comparison: an option is keyed by its own
//! self-loop and one exit edge, and may be used on a task edge whose guards
//! intersect those; edges no option matches are deleted, and at each task state
//! the matched option (on an edge that still leads to `true`) most likely to take
//! its edge from the current state is run. No values, no step costs and no check
//! of the option's other exits.
//!
//! # Layout
//! The settings ([`ComposeConfig`], [`Rule`]) and [`Greedy`] are defined here;
//! the exact exit models in `exit.rs`, the planner ([`Composer`]) in
//! `planner.rs`, the relaxed rule's matching in `relaxed.rs`, and the new
//! task's automaton as the planners walk it (edges, candidate options, strongly
//! connected components) in `task.rs`. These four files are private: their
//! public items are used from here, as `compose::Composer` and the like. The
//! estimated exit models are in [`rollout`], and `lpopl eval --tasks` in [`run`].
//! Tasks that never end are composed by [`omega`], over a limit-deterministic
//! automaton instead.

mod exit;
pub mod omega;
mod planner;
mod relaxed;
pub mod rollout;
pub mod run;
mod task;

pub use exit::{exit_model, Exit, ExitModel, OptionSummary};
pub use planner::{Composer, Episode, Outcome};
pub use task::{candidate_options, task_edges};

use crate::ltl::{Automaton, StateId};

/// The class code of a label outside the automaton's alphabet.
const NO_CLASS: u32 = u32::MAX;

/// The automaton state after `q` on a label of class `class` (`false` for a label
/// outside the alphabet, [`NO_CLASS`]).
fn advance(automaton: &Automaton, q: StateId, class: u32) -> StateId {
    if class == NO_CLASS {
        Automaton::FALSE
    } else {
        automaton.next(q, class as usize)
    }
}

/// How options are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rule {
    /// Value iteration over exit models; options that may falsify the task are
    /// not allowed (see [`ComposeConfig::tolerance`]).
    Safe,
    /// The relaxed guard matching of LTL-Transfer (see the module doc).
    Relaxed,
}

/// Settings of composition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComposeConfig {
    /// Discount γ per step. [default: 0.9, the paper]
    pub gamma: f64,
    /// The most steps one option runs before it is cut off. [default: 100, the
    /// paper's test episode]
    pub option_steps: u32,
    /// The largest probability of falsifying the task an allowed option may have.
    /// [default: 0]
    pub tolerance: f64,
    /// The rule that chooses options. [default: safe]
    pub rule: Rule,
    /// Under the safe rule, whether a running option is interrupted as soon as
    /// another option is worth more from the state reached (Sutton, Precup and
    /// Singh's interruption of options, 1999): the planner then chooses again
    /// after every step, not only when an option ends. With exact exit models an
    /// interrupted plan is worth at least what the committed one is.
    /// [default: false]
    pub interrupt: bool,
    /// Under the safe rule, whether options that end at a label the task ignores
    /// (waypoints, [`candidate_options`]) are tried beside those whose exit is the
    /// task's progress: a plan may then go by way of a letter the task does not
    /// mention. With exact exit models the plan is worth at least what it is
    /// without them. [default: false]
    pub waypoints: bool,
}

impl Default for ComposeConfig {
    fn default() -> Self {
        ComposeConfig {
            gamma: 0.9,
            option_steps: 100,
            tolerance: 0.0,
            rule: Rule::Safe,
            interrupt: false,
            waypoints: false,
        }
    }
}

/// The greedy action of a learned member at a world state.
pub trait Greedy {
    /// The greedy action of `member` at world state `s`.
    fn action(&mut self, member: usize, s: usize) -> usize;
}

#[cfg(test)]
mod tests;
