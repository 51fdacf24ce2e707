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
//! et al.: `1 − γ_B` and `γ_B` on an accepting transition, 0 and `γ` elsewhere):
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

use crate::algo::omega::GreedyTable;
use crate::env::Model;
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

/// An action and the world states it leads to, with their probabilities.
type Move = (u8, Vec<(usize, f64)>);

/// The largest change of a value between two sweeps at which value iteration
/// stops.
const TOLERANCE: f64 = 1e-10;

/// The most sweeps of value iteration.
const MAX_SWEEPS: usize = 100_000;

/// Plans for every state of `task` over `model`'s states with `options`
/// (`labels`: the world's labels, in the order of [`OmegaOption::reacts`]), at
/// discounts `gamma` and `gamma_b` (see the module).
pub fn plan<M: Model + ?Sized>(
    model: &M,
    task: &TaskLdba,
    options: &[OmegaOption],
    labels: &[Label],
    gamma: f32,
    gamma_b: f32,
) -> OmegaPlan {
    let ns = model.num_states();
    let nu = task.num_states();
    let candidates: Vec<Vec<usize>> = (0..nu)
        .map(|u| candidates(task, u, options, labels))
        .collect();
    let class: Vec<Option<usize>> = (0..ns)
        .map(|s| task.class_of(model.state_label(s)))
        .collect();
    // Per (u, s): the distinct actions of the candidates, each with its
    // successors.
    let mut moves: Vec<Vec<Move>> = Vec::with_capacity(nu * ns);
    let mut out = Vec::new();
    for cands in &candidates {
        for s in 0..ns {
            let mut row: Vec<Move> = Vec::new();
            for &o in cands {
                let a = options[o].action[s];
                if row.iter().all(|r| r.0 != a) {
                    out.clear();
                    model.successors(s, a as usize, &mut out);
                    row.push((a, out.clone()));
                }
            }
            moves.push(row);
        }
    }
    let (g, gb) = (f64::from(gamma), f64::from(gamma_b));
    let mut v = vec![0f64; nu * ns];
    let mut action = vec![0u8; nu * ns];
    let after = |v: &[f64], u: usize, s2: usize| -> f64 {
        let Some(c) = class[s2] else { return 0.0 };
        task.successors(u, c)
            .iter()
            .map(|e| {
                let x = v[e.to * ns + s2];
                if e.accepting {
                    (1.0 - gb) + gb * x
                } else {
                    g * x
                }
            })
            .fold(0.0, f64::max)
    };
    let mut sweeps = 0;
    while sweeps < MAX_SWEEPS {
        sweeps += 1;
        let mut change = 0f64;
        for u in 0..nu {
            for s in 0..ns {
                let i = u * ns + s;
                let mut best: Option<(u8, f64)> = None;
                for (a, succ) in &moves[i] {
                    let q: f64 = succ.iter().map(|&(s2, p)| p * after(&v, u, s2)).sum();
                    if best.is_none_or(|b| q > b.1 + 1e-15) {
                        best = Some((*a, q));
                    }
                }
                let (a, q) = best.unwrap_or((0, 0.0));
                change = change.max((q - v[i]).abs());
                v[i] = q;
                action[i] = a;
            }
        }
        if change < TOLERANCE {
            break;
        }
    }
    OmegaPlan {
        table: GreedyTable {
            states: ns,
            action,
            value: v.iter().map(|&x| x as f32).collect(),
            discounts: (gamma, gamma_b),
        },
        candidates,
        sweeps,
    }
}

#[cfg(test)]
mod tests;
