//! The relaxed rule ([`Rule::Relaxed`]): the guard matching of LTL-Transfer's
//! option compositions. An option matches a task edge `u → v` when their
//! self-loops share a label class and one of the option's own exits (to a state
//! other than `false`) shares a class with the edge; edges no option matches are
//! deleted, and at a task state the matched option on an edge that still leads
//! to `true` most likely to take its edge is run. The probabilities come from
//! the planner's exit models ([`Composer`]); the matching needs the automaton
//! only.
//!
//! [`Rule::Relaxed`]: super::Rule::Relaxed
//! [`Composer`]: super::Composer

use super::task::task_edges;
use crate::ltl::{Automaton, StateId};

/// Whether option `o` matches the task edge `u → v` (guard classes `guard`)
/// in the relaxed sense: their self-loops share a class, and one of the
/// option's own exits (to a state other than `false`) shares a class with the
/// edge.
pub(super) fn matches(a: &Automaton, o: StateId, u: StateId, guard: &[usize]) -> bool {
    let n = a.classes().len();
    let loops = (0..n).any(|c| a.next(o, c) == o && a.next(u, c) == u);
    loops
        && guard.iter().any(|&c| {
            let w = a.next(o, c);
            w != o && w != Automaton::FALSE
        })
}

/// Whether the matched edges of `options` make a path from `u0` to `true`.
pub(super) fn has_path(a: &Automaton, options: &[StateId], u0: StateId) -> bool {
    good(a, options, u0).contains(&u0)
}

/// The task states from which matched edges lead to `true` (`true` included).
fn good(a: &Automaton, options: &[StateId], u0: StateId) -> Vec<StateId> {
    let edges = task_edges(a, u0);
    let matched: Vec<(StateId, StateId)> = edges
        .iter()
        .filter(|(u, _, g)| options.iter().any(|&o| matches(a, o, *u, g)))
        .map(|&(u, v, _)| (u, v))
        .collect();
    let mut good = vec![Automaton::TRUE];
    loop {
        let before = good.len();
        for &(u, v) in &matched {
            if good.contains(&v) && !good.contains(&u) {
                good.push(u);
            }
        }
        if good.len() == before {
            return good;
        }
    }
}

/// The relaxed rule's option at task state `u`: among `options`, those matching
/// an edge from `u` into a state that still leads to `true`, the one with the
/// largest `take(o, targets)` (ties: the first), `targets` the ends of the
/// edges `o` matches and `take` its probability of taking one of them from the
/// current world state. `take` is called once per matching option, in order.
pub(super) fn choose(
    a: &Automaton,
    options: &[StateId],
    u: StateId,
    mut take: impl FnMut(StateId, &[StateId]) -> f64,
) -> Option<StateId> {
    let good = good(a, options, u);
    let edges: Vec<(StateId, StateId, Vec<usize>)> = task_edges(a, u)
        .into_iter()
        .filter(|(from, v, _)| *from == u && good.contains(v))
        .collect();
    let mut best: Option<(f64, StateId)> = None;
    for &o in options {
        let targets: Vec<StateId> = edges
            .iter()
            .filter(|(_, _, g)| matches(a, o, u, g))
            .map(|e| e.1)
            .collect();
        if targets.is_empty() {
            continue;
        }
        let p = take(o, &targets);
        if best.is_none_or(|(bp, _)| p > bp) {
            best = Some((p, o));
        }
    }
    best.map(|b| b.1)
}
