//! Exact optimal values of a task on a [`Model`], by search over the product of the
//! model's states and the task's automaton states. Computed on demand, nothing
//! stored.
//!
//! Conventions (the paper's, for the world and its tests):
//! - The start state's label is progressed first, before any action: the search
//!   starts from `(start, next(task, class(L(start))))`. If that is already `true`,
//!   the task takes 0 steps.
//! - A step is one action; after it, the task progresses over the new state's label.
//!   Reward 1 on the step whose progression gives `true`, else 0; episodes end at
//!   `true` or `false`, so `false` is dead and `true` is worth nothing further.
//! - A state whose label is not in the automaton's alphabet counts as falsifying.
//! - A deterministic task satisfied on step `t ≥ 1` is worth `γ^(t−1)`; one
//!   satisfied at the start (`t = 0`) is worth 1 (the reward is not discounted
//!   below the first step).

use std::collections::VecDeque;

use crate::env::Model;
use crate::ltl::{Alphabet, Automaton, AutomatonError, FormulaId, Label, StateId, Store, Vocab};

const NO_CLASS: u32 = u32::MAX;

/// The automaton class of every state's label (`NO_CLASS` when not in the alphabet).
fn state_classes<M: Model + ?Sized>(model: &M, automaton: &Automaton) -> Vec<u32> {
    (0..model.num_states())
        .map(|s| {
            automaton
                .class_of(model.state_label(s))
                .map_or(NO_CLASS, |c| c as u32)
        })
        .collect()
}

#[inline]
fn advance(automaton: &Automaton, q: StateId, class: u32) -> StateId {
    if class == NO_CLASS {
        Automaton::FALSE
    } else {
        automaton.next(q, class as usize)
    }
}

/// The distinct labels of a model's states, sorted (an alphabet for
/// [`crate::ltl::Alphabet::Labels`]).
pub fn model_labels<M: Model + ?Sized>(model: &M) -> Vec<Label> {
    let mut ls: Vec<Label> = (0..model.num_states())
        .map(|s| model.state_label(s))
        .collect();
    ls.sort_unstable();
    ls.dedup();
    ls
}

/// The automaton state at the start, after progressing the start state's label.
pub fn start_task_state<M: Model + ?Sized>(
    model: &M,
    automaton: &Automaton,
    task: StateId,
) -> StateId {
    let c = automaton
        .class_of(model.state_label(model.start_state()))
        .map_or(NO_CLASS, |c| c as u32);
    advance(automaton, task, c)
}

/// The fewest steps that progress `task` to `true` from the model's start state
/// (breadth-first over (state, automaton state); with a stochastic model, over the
/// successors of positive probability). `Some(0)` when the start label already
/// satisfies it; `None` when no sequence of actions does.
pub fn optimal_steps<M: Model + ?Sized>(
    model: &M,
    automaton: &Automaton,
    task: StateId,
) -> Option<u32> {
    let nq = automaton.num_states();
    if task >= nq {
        return None;
    }
    let q0 = start_task_state(model, automaton, task);
    match q0 {
        Automaton::TRUE => return Some(0),
        Automaton::FALSE => return None,
        _ => {}
    }
    let classes = state_classes(model, automaton);
    let ns = model.num_states();
    let mut seen = vec![false; ns * nq];
    let mut queue = VecDeque::new();
    let s0 = model.start_state();
    seen[s0 * nq + q0] = true;
    queue.push_back((s0 as u32, q0 as u32, 0u32));
    let mut succ = Vec::with_capacity(8);
    while let Some((s, q, d)) = queue.pop_front() {
        for a in 0..model.num_actions() {
            succ.clear();
            model.successors(s as usize, a, &mut succ);
            for &(t, p) in &succ {
                if p <= 0.0 || t >= ns {
                    continue;
                }
                match advance(automaton, q as usize, classes[t]) {
                    Automaton::TRUE => return Some(d + 1),
                    Automaton::FALSE => {}
                    r => {
                        let i = t * nq + r;
                        if !seen[i] {
                            seen[i] = true;
                            queue.push_back((t as u32, r as u32, d + 1));
                        }
                    }
                }
            }
        }
    }
    None
}

/// The discounted value of a deterministic task satisfied in `steps`: `γ^(t−1)`
/// (1 for `t = 0`), 0 when unsatisfiable.
pub fn value_of_steps(steps: Option<u32>, gamma: f64) -> f64 {
    match steps {
        Some(t) => gamma.powi(t.saturating_sub(1) as i32),
        None => 0.0,
    }
}

/// The stopping threshold of value iteration on the largest change of a sweep.
const TOLERANCE: f64 = 1e-14;
/// The most sweeps of value iteration.
const MAX_SWEEPS: usize = 100_000;

/// The optimal expected discounted return of `task` from the start state:
/// `V(s, q) = max_a Σ p(s'|s, a) (r + γ V(s', q'))` with `q' = next(q, L(s'))`,
/// `r = 1` iff `q' = true`, and `V = 0` at `true` and `false`. For a deterministic
/// model this is `γ^(t*−1)` (see the module's conventions for `t* = 0`).
///
/// Gauss–Seidel value iteration over the product states reachable from the start
/// that can reach `true`, swept in breadth-first order of their distance to `true`
/// (one sweep is exact for a deterministic model), until the largest change is below
/// 1e-14.
pub fn optimal_value<M: Model + ?Sized>(
    model: &M,
    automaton: &Automaton,
    task: StateId,
    gamma: f64,
) -> f64 {
    let nq = automaton.num_states();
    if task >= nq {
        return 0.0;
    }
    let q0 = start_task_state(model, automaton, task);
    match q0 {
        Automaton::TRUE => return 1.0,
        Automaton::FALSE => return 0.0,
        _ => {}
    }
    let product = Product {
        model,
        automaton,
        classes: state_classes(model, automaton),
    };
    let mut reach = product.explore(q0);
    let order = sweep_order(&mut reach);
    if !order.contains_start {
        return 0.0;
    }
    product.value_iteration(&reach, &order.states, gamma)
}

/// A model and a task's automaton, stepped together: the product that
/// [`optimal_value`] searches.
struct Product<'a, M: Model + ?Sized> {
    model: &'a M,
    automaton: &'a Automaton,
    /// The automaton class of every model state's label ([`state_classes`]).
    classes: Vec<u32>,
}

/// The product states reachable from the start, numbered in the order they were
/// found (the start is 0).
struct Reachable {
    /// `s * nq + q` for the product state `(s, q)` numbered `u`, at `states[u]`.
    states: Vec<u32>,
    /// The number of each product index `s * nq + q` (`UNSEEN` when not reached).
    id: Vec<u32>,
    /// The edges `u → v` to non-terminal product states, grouped by `u` and sorted
    /// (emptied by [`sweep_order`]).
    edges: Vec<(u32, u32)>,
    /// The states with a transition into `true`, in order of their numbers.
    goal_adjacent: Vec<u32>,
}

/// The sweep order of value iteration: the states that can reach `true`, in
/// breadth-first order of their distance to it.
struct SweepOrder {
    states: Vec<u32>,
    /// Whether the start (state 0) is among them.
    contains_start: bool,
}

/// The number of a product state not reached.
const UNSEEN: u32 = u32::MAX;

impl<M: Model + ?Sized> Product<'_, M> {
    /// Forward: the reachable product states, their edges (u → v, non-terminal v) and
    /// the states with a transition into `true`.
    fn explore(&self, q0: StateId) -> Reachable {
        let (model, automaton, classes) = (self.model, self.automaton, &self.classes);
        let nq = automaton.num_states();
        let ns = model.num_states();
        let na = model.num_actions();
        let s0 = model.start_state();
        let mut id = vec![UNSEEN; ns * nq];
        let mut states: Vec<u32> = Vec::new(); // product index s * nq + q
        let mut edges: Vec<(u32, u32)> = Vec::new();
        let mut goal_adjacent: Vec<u32> = Vec::new();
        id[s0 * nq + q0] = 0;
        states.push((s0 * nq + q0) as u32);
        let mut succ = Vec::with_capacity(8);
        let mut local: Vec<u32> = Vec::with_capacity(16);
        let mut i = 0;
        while i < states.len() {
            let (s, q) = (states[i] as usize / nq, states[i] as usize % nq);
            let mut to_goal = false;
            for a in 0..na {
                succ.clear();
                model.successors(s, a, &mut succ);
                for &(t, p) in &succ {
                    if p <= 0.0 || t >= ns {
                        continue;
                    }
                    match advance(automaton, q, classes[t]) {
                        Automaton::TRUE => to_goal = true,
                        Automaton::FALSE => {}
                        r => {
                            let k = t * nq + r;
                            if id[k] == UNSEEN {
                                id[k] = states.len() as u32;
                                states.push(k as u32);
                            }
                            local.push(id[k]);
                        }
                    }
                }
            }
            local.sort_unstable();
            local.dedup();
            edges.extend(local.drain(..).map(|v| (i as u32, v)));
            if to_goal {
                goal_adjacent.push(i as u32);
            }
            i += 1;
        }
        Reachable {
            states,
            id,
            edges,
            goal_adjacent,
        }
    }

    /// Gauss–Seidel sweeps over `order`; states that cannot reach `true` keep value
    /// 0. The start's value.
    fn value_iteration(&self, reach: &Reachable, order: &[u32], gamma: f64) -> f64 {
        let (model, automaton, classes) = (self.model, self.automaton, &self.classes);
        let nq = automaton.num_states();
        let ns = model.num_states();
        let na = model.num_actions();
        let (states, id) = (&reach.states, &reach.id);
        let mut succ = Vec::with_capacity(8);
        let mut value = vec![0.0f64; states.len()];
        for _ in 0..MAX_SWEEPS {
            let mut delta: f64 = 0.0;
            for &u in order {
                let (s, q) = (
                    states[u as usize] as usize / nq,
                    states[u as usize] as usize % nq,
                );
                let mut best: f64 = 0.0;
                for a in 0..na {
                    succ.clear();
                    model.successors(s, a, &mut succ);
                    let mut v = 0.0;
                    for &(t, p) in &succ {
                        if p <= 0.0 || t >= ns {
                            continue;
                        }
                        v += p * match advance(automaton, q, classes[t]) {
                            Automaton::TRUE => 1.0,
                            Automaton::FALSE => 0.0,
                            r => gamma * value[id[t * nq + r] as usize],
                        };
                    }
                    best = best.max(v);
                }
                delta = delta.max((best - value[u as usize]).abs());
                value[u as usize] = best;
            }
            if delta < TOLERANCE {
                break;
            }
        }
        value[0]
    }
}

/// Backward breadth-first from the goal-adjacent states: the sweep order. The
/// edges are used up (the sweeps do not need them).
fn sweep_order(reach: &mut Reachable) -> SweepOrder {
    let edges = std::mem::take(&mut reach.edges);
    let n = reach.states.len();
    let mut start_of = vec![0u32; n + 1];
    for &(_, v) in &edges {
        start_of[v as usize + 1] += 1;
    }
    for k in 0..n {
        start_of[k + 1] += start_of[k];
    }
    let mut fill = start_of.clone();
    let mut preds = vec![0u32; edges.len()];
    for &(u, v) in &edges {
        preds[fill[v as usize] as usize] = u;
        fill[v as usize] += 1;
    }
    drop(edges);
    let mut in_order = vec![false; n];
    let mut order: Vec<u32> = Vec::new();
    for &g in &reach.goal_adjacent {
        if !in_order[g as usize] {
            in_order[g as usize] = true;
            order.push(g);
        }
    }
    let mut k = 0;
    while k < order.len() {
        let v = order[k] as usize;
        for &u in &preds[start_of[v] as usize..start_of[v + 1] as usize] {
            if !in_order[u as usize] {
                in_order[u as usize] = true;
                order.push(u);
            }
        }
        k += 1;
    }
    SweepOrder {
        states: order,
        contains_start: in_order[0],
    }
}

/// The fewest steps and the optimal value of one task: a row of `lpopl optimal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskOptimum {
    /// The fewest steps that satisfy the task ([`optimal_steps`]); `None` when no
    /// sequence of actions does.
    pub steps: Option<u32>,
    /// The optimal discounted value: [`value_of_steps`] for a deterministic model,
    /// [`optimal_value`] (value iteration) for a stochastic one.
    pub value: f64,
}

/// The optimum of each of `tasks` (formulas of `store` over `vocab`) on `model`, in
/// task order. The sub-task automaton is extracted over the model's labels
/// ([`model_labels`]); `stochastic` says the model has random transitions, so the
/// values come from value iteration instead of `γ^(t*−1)`.
pub fn task_optima<M: Model + ?Sized>(
    model: &M,
    store: &mut Store,
    vocab: &Vocab,
    tasks: &[FormulaId],
    gamma: f64,
    stochastic: bool,
) -> Result<Vec<TaskOptimum>, AutomatonError> {
    let automaton = Automaton::build(store, vocab, tasks, &Alphabet::Labels(model_labels(model)))?;
    Ok(automaton
        .tasks()
        .iter()
        .map(|&t| {
            let steps = optimal_steps(model, &automaton, t);
            let value = if stochastic {
                optimal_value(model, &automaton, t, gamma)
            } else {
                value_of_steps(steps, gamma)
            };
            TaskOptimum { steps, value }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::craft::{vocab, CraftConfig, CraftMap, CraftWorld};
    use crate::ltl::{Alphabet, TaskSet};

    fn setup(map: &str, tasks: &str, slip: f64) -> (CraftWorld, Automaton) {
        let mut set = TaskSet::load(tasks, Some(&vocab())).unwrap();
        let fs = set.formulas();
        let a = Automaton::build(&mut set.store, &set.vocab, &fs, &Alphabet::AllLabels).unwrap();
        let config = CraftConfig {
            slip,
            ..CraftConfig::for_tasks(a.mask())
        };
        let w = CraftWorld::new(CraftMap::load(map).unwrap(), config).unwrap();
        (w, a)
    }

    #[test]
    fn deterministic_value_is_gamma_to_the_steps_minus_one() {
        for tasks in ["sequence", "safety"] {
            let (w, a) = setup("0", tasks, 0.0);
            for &t in a.tasks() {
                let steps = optimal_steps(&w, &a, t);
                let v = optimal_value(&w, &a, t, 0.9);
                assert!(
                    (v - value_of_steps(steps, 0.9)).abs() < 1e-12,
                    "{tasks} {t}"
                );
            }
        }
    }

    #[test]
    fn slip_lowers_the_value() {
        let (w, a) = setup("0", "sequence", 0.0);
        let (ws, _) = setup("0", "sequence", 0.2);
        let t = a.tasks()[0];
        let v = optimal_value(&w, &a, t, 0.9);
        let vs = optimal_value(&ws, &a, t, 0.9);
        assert!(vs < v && vs > 0.0, "{vs} {v}");
        assert_eq!(optimal_steps(&ws, &a, t), optimal_steps(&w, &a, t));
    }
}
