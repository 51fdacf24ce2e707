//! Exact evaluation of tasks that never end (`--semantics ltl`) in a world given
//! as a [`Model`] (the craft world, with its slip).
//!
//! The product of the world and a task's automaton ([`TaskLdba`]) is an MDP with
//! two kinds of nodes: `(s, u)`, where the agent picks a world action, and
//! `(s′, u)` after the world moved to `s′`, where the agent picks one of `u`'s
//! transitions on the label of `s′` (its progression or a jump), some of them
//! accepting. Then:
//!
//! - [`max_probability`]: the largest probability of satisfying the task — the
//!   maximal end components of the product, those holding an accepting
//!   transition, and the largest probability of reaching them;
//! - [`policy_probability`]: the same for the greedy policy of a learned agent
//!   ([`GreedyTable`]): the product is then a Markov chain, its end components its
//!   bottom components;
//! - [`max_visits`] and [`policy_visits`]: the expected number of accepting
//!   transitions in the first `H` steps, for the best policy over those `H` steps
//!   and for the greedy one, by dynamic programming over the steps.

use std::collections::HashMap;

use crate::algo::omega::{best_edge, Discounts, GreedyTable};
use crate::env::Model;
use crate::ltl::{LdbaEdge, TaskLdba};

/// An action of a product node: its successors with their probabilities, and
/// whether it is an accepting transition.
#[derive(Clone, Debug)]
struct Act {
    succ: Vec<(usize, f64)>,
    accepting: bool,
}

/// The product of a model and one task's automaton, from the start.
#[derive(Clone, Debug)]
struct Product {
    /// The actions of every node.
    acts: Vec<Vec<Act>>,
    /// Whether a node is one where the world moves (a world action is picked).
    moves: Vec<bool>,
    /// The node of the start: the world's start state, the task's initial states
    /// reading its label (a node where a transition is picked).
    start: usize,
}

/// Builds the product of `model` and task `task` of `ldba`; with `policy`, only
/// the actions and transitions the greedy policy takes.
fn product<M: Model + ?Sized>(
    model: &M,
    ldba: &TaskLdba,
    task: usize,
    policy: Option<&GreedyTable>,
) -> Product {
    // Nodes: (s, u, moves); the start is (s0, usize::MAX, false).
    let mut index: HashMap<(usize, usize, bool), usize> = HashMap::new();
    let mut keys = Vec::new();
    let mut acts: Vec<Vec<Act>> = Vec::new();
    let s0 = model.start_state();
    index.insert((s0, usize::MAX, false), 0);
    keys.push((s0, usize::MAX, false));
    let mut out = Vec::new();
    let mut i = 0;
    while i < keys.len() {
        let (s, u, moves) = keys[i];
        let mut node = |key: (usize, usize, bool)| {
            let n = keys.len();
            *index.entry(key).or_insert_with(|| {
                keys.push(key);
                n
            })
        };
        let mut row = Vec::new();
        if moves {
            let actions: Vec<usize> = match policy {
                Some(p) => vec![p.action[u * p.states + s] as usize],
                None => (0..model.num_actions()).collect(),
            };
            for a in actions {
                out.clear();
                model.successors(s, a, &mut out);
                let succ = out
                    .iter()
                    .map(|&(s2, p)| (node((s2, u, false)), p))
                    .collect();
                row.push(Act {
                    succ,
                    accepting: false,
                });
            }
        } else {
            let edges = choices(model, ldba, task, s, u, policy);
            for e in edges {
                row.push(Act {
                    succ: vec![(node((s, e.to, true)), 1.0)],
                    accepting: e.accepting,
                });
            }
        }
        acts.push(row);
        i += 1;
    }
    let moves = keys.iter().map(|k| k.2).collect();
    Product {
        acts,
        moves,
        start: 0,
    }
}

/// The transitions that may be picked at world state `s` from automaton state
/// `u` (`usize::MAX`: the task's initial states), all or the greedy one.
fn choices<M: Model + ?Sized>(
    model: &M,
    ldba: &TaskLdba,
    task: usize,
    s: usize,
    u: usize,
    policy: Option<&GreedyTable>,
) -> Vec<LdbaEdge> {
    let Some(class) = ldba.class_of(model.state_label(s)) else {
        return Vec::new();
    };
    let from: Vec<usize> = if u == usize::MAX {
        ldba.tasks()[task].clone()
    } else {
        vec![u]
    };
    let edges: Vec<LdbaEdge> = from
        .iter()
        .flat_map(|&q| ldba.successors(q, class).iter().copied())
        .collect();
    match policy {
        None => edges,
        Some(p) => {
            let value = |q: usize| p.value[q * p.states + s];
            best_edge(&edges, ldba, p.discounts, value)
                .into_iter()
                .collect()
        }
    }
}

/// The largest probability of satisfying task `task` of `ldba` in `model` from
/// its start.
pub fn max_probability<M: Model + ?Sized>(model: &M, ldba: &TaskLdba, task: usize) -> f64 {
    probability(&product(model, ldba, task, None))
}

/// The probability that the greedy policy `policy` satisfies task `task`.
pub fn policy_probability<M: Model + ?Sized>(
    model: &M,
    ldba: &TaskLdba,
    task: usize,
    policy: &GreedyTable,
) -> f64 {
    probability(&product(model, ldba, task, Some(policy)))
}

/// The largest expected number of accepting transitions in the first `horizon`
/// steps of task `task`.
pub fn max_visits<M: Model + ?Sized>(model: &M, ldba: &TaskLdba, task: usize, horizon: u64) -> f64 {
    visits(&product(model, ldba, task, None), horizon)
}

/// The expected number of accepting transitions of the greedy policy `policy` in
/// the first `horizon` steps of task `task`.
pub fn policy_visits<M: Model + ?Sized>(
    model: &M,
    ldba: &TaskLdba,
    task: usize,
    policy: &GreedyTable,
    horizon: u64,
) -> f64 {
    visits(&product(model, ldba, task, Some(policy)), horizon)
}

/// The greedy policy of the exact optimum of the discounted objective the
/// learners of [`crate::algo::omega`] approximate: value iteration over
/// (automaton state, world state) on their targets (the rewards and discounts of
/// `d`; no transition is worth 0), to a change under 1e-12 or 100 000 sweeps.
/// What a learner with these discounts reaches at best.
pub fn discounted_table<M: Model + ?Sized>(
    model: &M,
    ldba: &TaskLdba,
    d: Discounts,
) -> GreedyTable {
    discounted_policy(model, ldba, d, None).0
}

/// Like [`discounted_table`], the actions at (automaton state `u`, world state
/// `s`) restricted to `allowed[u * n + s]` if given (`n` world states; tried in
/// their order; none: worth 0, action 0). Returns the policy and the sweeps.
pub fn discounted_policy<M: Model + ?Sized>(
    model: &M,
    ldba: &TaskLdba,
    d: Discounts,
    allowed: Option<&[Vec<u8>]>,
) -> (GreedyTable, usize) {
    let (gamma, gamma_b) = (f64::from(d.gamma), f64::from(d.gamma_b));
    let reward = f64::from(d.reward);
    let (k, n, na) = (ldba.num_states(), model.num_states(), model.num_actions());
    let class: Vec<Option<usize>> = (0..n)
        .map(|s| ldba.class_of(model.state_label(s)))
        .collect();
    let mut succ: Vec<Vec<(usize, f64)>> = Vec::with_capacity(n * na);
    for s in 0..n {
        for a in 0..na {
            let mut out = Vec::new();
            model.successors(s, a, &mut out);
            succ.push(out);
        }
    }
    let every: Vec<u8> = (0..na as u8).collect();
    let actions = |i: usize| allowed.map_or(&every[..], |x| &x[i][..]);
    let mut value = vec![0.0f64; k * n];
    let mut action = vec![0u8; k * n];
    // target[u * n + s′]: the best transition's worth from u on s′'s label.
    let mut target = vec![0.0f64; k * n];
    let mut sweeps = 0;
    while sweeps < 100_000 {
        sweeps += 1;
        for u in 0..k {
            for s in 0..n {
                target[u * n + s] = class[s].map_or(0.0, |c| {
                    ldba.successors(u, c).iter().fold(0.0f64, |best, e| {
                        let v = value[e.to * n + s];
                        let t = if e.accepting {
                            reward + gamma_b * v
                        } else {
                            gamma * v
                        };
                        best.max(t)
                    })
                });
            }
        }
        let mut change = 0.0f64;
        for u in 0..k {
            for s in 0..n {
                let (mut best, mut arg) = (f64::NEG_INFINITY, 0);
                for &a in actions(u * n + s) {
                    let q: f64 = succ[s * na + a as usize]
                        .iter()
                        .map(|&(s2, p)| p * target[u * n + s2])
                        .sum();
                    if q > best {
                        (best, arg) = (q, a);
                    }
                }
                let best = best.max(0.0);
                change = change.max((best - value[u * n + s]).abs());
                value[u * n + s] = best;
                action[u * n + s] = arg;
            }
        }
        if change < 1e-12 {
            break;
        }
    }
    let table = GreedyTable {
        states: n,
        action,
        value: value.iter().map(|&v| v as f32).collect(),
        discounts: d,
    };
    (table, sweeps)
}

/// The largest probability of reaching, from the start, an end component with an
/// accepting transition.
fn probability(p: &Product) -> f64 {
    let target = accepting_end_components(p);
    let n = p.acts.len();
    let mut x: Vec<f64> = target.iter().map(|&t| if t { 1.0 } else { 0.0 }).collect();
    // Value iteration from below (Gauss–Seidel), to a change under 1e-13.
    for _ in 0..1_000_000 {
        let mut change = 0.0f64;
        for v in 0..n {
            if target[v] {
                continue;
            }
            let best = p.acts[v]
                .iter()
                .map(|a| a.succ.iter().map(|&(w, q)| q * x[w]).sum::<f64>())
                .fold(0.0f64, f64::max);
            change = change.max(best - x[v]);
            x[v] = best;
        }
        if change < 1e-13 {
            break;
        }
    }
    x[p.start].min(1.0)
}

/// The nodes of the maximal end components of `p` that hold an accepting
/// transition (the classic decomposition: drop the actions that may leave their
/// strongly connected component and the nodes left without action, until none).
fn accepting_end_components(p: &Product) -> Vec<bool> {
    let n = p.acts.len();
    let mut alive_node = vec![true; n];
    let mut alive: Vec<Vec<bool>> = p.acts.iter().map(|a| vec![true; a.len()]).collect();
    loop {
        let comp = sccs(n, |v| {
            if !alive_node[v] {
                return Vec::new();
            }
            let mut out = Vec::new();
            for (a, act) in p.acts[v].iter().enumerate() {
                if alive[v][a] {
                    out.extend(act.succ.iter().map(|&(w, _)| w));
                }
            }
            out
        });
        let mut changed = false;
        for v in 0..n {
            if !alive_node[v] {
                continue;
            }
            for (a, act) in p.acts[v].iter().enumerate() {
                let leaves = act
                    .succ
                    .iter()
                    .any(|&(w, _)| !alive_node[w] || comp[w] != comp[v]);
                if alive[v][a] && leaves {
                    alive[v][a] = false;
                    changed = true;
                }
            }
            if !alive[v].iter().any(|&x| x) {
                alive_node[v] = false;
                changed = true;
            }
        }
        if !changed {
            let mut accepting_comp = HashMap::new();
            for v in (0..n).filter(|&v| alive_node[v]) {
                let acc = p.acts[v]
                    .iter()
                    .zip(&alive[v])
                    .any(|(act, &on)| on && act.accepting);
                *accepting_comp.entry(comp[v]).or_insert(false) |= acc;
            }
            return (0..n)
                .map(|v| alive_node[v] && accepting_comp[&comp[v]])
                .collect();
        }
    }
}

/// The expected accepting transitions in `horizon` steps from the start, the
/// best over the product's actions (dynamic programming over the steps).
fn visits(p: &Product, horizon: u64) -> f64 {
    let n = p.acts.len();
    // v[x]: with k steps to go, at a node where the world moves; w[x]: at a node
    // where a transition is picked, before the step it ends.
    let mut v = vec![0.0f64; n];
    let mut w = vec![0.0f64; n];
    let pick = |w: &mut [f64], v: &[f64]| {
        for x in (0..n).filter(|&x| !p.moves[x]) {
            w[x] = p.acts[x]
                .iter()
                .map(|a| f64::from(u8::from(a.accepting)) + v[a.succ[0].0])
                .fold(0.0f64, f64::max);
        }
    };
    for _ in 0..horizon {
        pick(&mut w, &v);
        let mut next = vec![0.0f64; n];
        for x in (0..n).filter(|&x| p.moves[x]) {
            next[x] = p.acts[x]
                .iter()
                .map(|a| a.succ.iter().map(|&(y, q)| q * w[y]).sum::<f64>())
                .fold(0.0f64, f64::max);
        }
        v = next;
    }
    pick(&mut w, &v);
    w[p.start]
}

/// The strongly connected components of the graph on `0..n` with successors
/// `succ`: `comp[v]` numbers `v`'s (Kosaraju's algorithm, without recursion).
fn sccs(n: usize, succ: impl Fn(usize) -> Vec<usize>) -> Vec<usize> {
    let adj: Vec<Vec<usize>> = (0..n).map(&succ).collect();
    let mut radj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (v, ws) in adj.iter().enumerate() {
        for &w in ws {
            radj[w].push(v);
        }
    }
    // First pass: the finishing order.
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for root in 0..n {
        if seen[root] {
            continue;
        }
        seen[root] = true;
        let mut stack = vec![(root, 0usize)];
        while let Some((v, i)) = stack.last_mut() {
            let v = *v;
            if let Some(&w) = adj[v].get(*i) {
                *i += 1;
                if !seen[w] {
                    seen[w] = true;
                    stack.push((w, 0));
                }
            } else {
                order.push(v);
                stack.pop();
            }
        }
    }
    // Second pass, on the reversed graph in reverse finishing order.
    let mut comp = vec![usize::MAX; n];
    let mut count = 0;
    for &root in order.iter().rev() {
        if comp[root] != usize::MAX {
            continue;
        }
        comp[root] = count;
        let mut stack = vec![root];
        while let Some(v) = stack.pop() {
            for &w in &radj[v] {
                if comp[w] == usize::MAX {
                    comp[w] = count;
                    stack.push(w);
                }
            }
        }
        count += 1;
    }
    comp
}

#[cfg(test)]
mod tests;
