//! Zero-shot composition for tasks that never end (`--semantics ltl`), in a
//! world given as a [`Model`].
//!
//! # Options
//! The options are the learned sub-tasks of an agent over a limit-deterministic
//! automaton ([`crate::algo::omega`]): each is a state `o` of the run's
//! [`TaskLdba`] with the greedy policy of its member, given here as its action in
//! every world state ([`OmegaOption::action`]) and the world labels it *reacts*
//! to ([`OmegaOption::reacts`]): those on which its automaton state does more
//! than loop on itself without accepting (it progresses, may jump into its
//! accepting part, accepts, or is lost).
//!
//! # The plan
//! A new task is a [`TaskLdba`] of its own. At a task state `u`, the options
//! tried are those that react to some label `u` progresses on
//! ([`candidates`]): an option about nothing the task needs cannot serve it.
//! The planner values every (task state, world state) by value iteration over
//! the product, with the reward and discounts the options learned under (Bozkurt
//! et al.: `1 − γ_B` and `γ_B` on an accepting transition, 0 and `γ` elsewhere;
//! [`Discounts`]), the actions at each pair those of its candidates:
//!
//! ```text
//! V(u, s)  = max over candidate options o of Σ_s′ P(s′ | s, o(s)) · W(u, s′)
//! W(u, s′) = max over the transitions u → v on the label of s′ of
//!            (1 − γ_B) + γ_B V(v, s′) if accepting, γ V(v, s′) otherwise
//! ```
//!
//! so the plan maximises the discounted accepting transitions, as the options'
//! own tasks do. The choice is made again at every step (options interrupted as
//! soon as another is worth more, Sutton, Precup and Singh 1999): the plan is then
//! a greedy policy over (task state, world state), a [`GreedyTable`], and the
//! exact evaluation of learned agents ([`crate::eval::omega`]) measures it as it
//! measures them: the probability of satisfying the task and the accepting
//! transitions in H steps, beside the best any policy reaches.

use crate::algo::omega::{Discounts, GreedyTable};
use crate::env::Model;
use crate::eval::omega::discounted_policy;
use crate::ltl::{Label, LdbaEdge, TaskLdba};

/// A learned sub-task as an option (see the module).
#[derive(Clone, Debug)]
pub struct OmegaOption {
    /// Its greedy action in every world state.
    pub action: Vec<u8>,
    /// Per world label (in the order of the `labels` given to [`plan`]), whether
    /// it reacts to the label.
    pub reacts: Vec<bool>,
}

/// Whether state `q` of `ldba` reacts to `label`: on it, it does more than loop
/// on itself without accepting (no transition, a move, a jump or an accepting
/// transition).
pub fn reacts(ldba: &TaskLdba, q: usize, label: Label) -> bool {
    let Some(c) = ldba.class_of(label) else {
        return false;
    };
    let idle = LdbaEdge {
        to: q,
        accepting: false,
    };
    ldba.successors(q, c) != [idle]
}

/// Whether state `q` of `ldba` progresses on `label`: it reacts to it and is not
/// lost there.
fn progresses(ldba: &TaskLdba, q: usize, label: Label) -> bool {
    reacts(ldba, q, label)
        && ldba
            .class_of(label)
            .is_some_and(|c| !ldba.successors(q, c).is_empty())
}

/// The options tried at state `u` of `task`: those that react to some world
/// label of `labels` on which `u` progresses, in the order given.
pub fn candidates(
    task: &TaskLdba,
    u: usize,
    options: &[OmegaOption],
    labels: &[Label],
) -> Vec<usize> {
    let wanted: Vec<bool> = labels.iter().map(|&l| progresses(task, u, l)).collect();
    (0..options.len())
        .filter(|&o| options[o].reacts.iter().zip(&wanted).any(|(&r, &w)| r && w))
        .collect()
}

/// A composed plan: the greedy policy over the task's states and the world's
/// (values and actions), and what it took.
#[derive(Clone, Debug)]
pub struct OmegaPlan {
    /// The plan as a greedy policy (`action[u * states + s]`, `value[..]`).
    pub table: GreedyTable,
    /// Per task state, the options tried there.
    pub candidates: Vec<Vec<usize>>,
    /// The sweeps of value iteration.
    pub sweeps: usize,
}

/// Plans for every state of `task` over `model`'s states with `options`
/// (`labels`: the world's labels, in the order of [`OmegaOption::reacts`]), at
/// the rewards and discounts `d` (see the module): the discounted optimum over
/// the candidates' actions ([`discounted_policy`]).
pub fn plan<M: Model + ?Sized>(
    model: &M,
    task: &TaskLdba,
    options: &[OmegaOption],
    labels: &[Label],
    d: Discounts,
) -> OmegaPlan {
    let ns = model.num_states();
    let candidates: Vec<Vec<usize>> = (0..task.num_states())
        .map(|u| candidates(task, u, options, labels))
        .collect();
    // Per (u, s): the distinct actions of the candidates, in their order.
    let mut allowed: Vec<Vec<u8>> = Vec::with_capacity(candidates.len() * ns);
    for cands in &candidates {
        for s in 0..ns {
            let mut row: Vec<u8> = Vec::new();
            for &o in cands {
                let a = options[o].action[s];
                if !row.contains(&a) {
                    row.push(a);
                }
            }
            allowed.push(row);
        }
    }
    let (table, sweeps) = discounted_policy(model, task, d, Some(&allowed));
    OmegaPlan {
        table,
        candidates,
        sweeps,
    }
}

#[cfg(test)]
mod tests;
