//! A new task's automaton as the planners walk it: its edges, the options worth
//! trying at each of its states, and its strongly connected components in the
//! order the planner solves them.

use std::collections::HashMap;

use crate::ltl::{Automaton, StateId};

/// The options of `options` tried at task state `u` (see [`Composer::candidates`]).
///
/// An option is tried when its own formula changes only on labels that move the
/// task too, and some label that moves the task on (not to `false`) moves it: its
/// exit is the task's progress. With `waypoints`, so is an option whose formula
/// changes only on labels that move the task or on labels the task ignores where
/// it becomes `true` (at least one such): it ends at a *waypoint*, a place the
/// task does not care about, from which another option goes on (`F g` before `F
/// h` when the way to `h` through `g` avoids what the task forbids).
///
/// [`Composer::candidates`]: super::Composer::candidates
pub fn candidate_options(
    automaton: &Automaton,
    options: &[StateId],
    u: StateId,
    waypoints: bool,
) -> Vec<StateId> {
    let a = automaton;
    let classes = 0..a.classes().len();
    let moving: Vec<usize> = classes
        .clone()
        .filter(|&c| {
            let v = a.next(u, c);
            v != u && v != Automaton::FALSE
        })
        .collect();
    let progress = |o: StateId| {
        moving.iter().any(|&c| a.next(o, c) != o)
            && classes
                .clone()
                .all(|c| a.next(o, c) == o || a.next(u, c) != u)
    };
    // Ends true on a label the task ignores.
    let ends_aside = |o: StateId, c: usize| a.next(o, c) == Automaton::TRUE && a.next(u, c) == u;
    let waypoint = |o: StateId| {
        classes.clone().any(|c| ends_aside(o, c))
            && classes
                .clone()
                .all(|c| a.next(o, c) == o || a.next(u, c) != u || ends_aside(o, c))
    };
    options
        .iter()
        .copied()
        .filter(|&o| progress(o) || (waypoints && waypoint(o)))
        .collect()
}

/// The edges (u → v, v not `false`, u ≠ v) of `automaton` reachable from `u0`,
/// with their classes.
pub fn task_edges(automaton: &Automaton, u0: StateId) -> Vec<(StateId, StateId, Vec<usize>)> {
    let a = automaton;
    let mut seen = vec![false; a.num_states()];
    let mut stack = vec![u0];
    let mut out: Vec<(StateId, StateId, Vec<usize>)> = Vec::new();
    while let Some(u) = stack.pop() {
        if Automaton::is_terminal(u) || std::mem::replace(&mut seen[u], true) {
            continue;
        }
        for c in 0..a.classes().len() {
            let v = a.next(u, c);
            if v == u || v == Automaton::FALSE {
                continue;
            }
            match out.iter_mut().find(|e| e.0 == u && e.1 == v) {
                Some(e) => e.2.push(c),
                None => out.push((u, v, vec![c])),
            }
            stack.push(v);
        }
    }
    out
}

/// The non-terminal states of `automaton` reachable from `u0` through states
/// not `solved` yet, those excluded, as strongly connected components,
/// successors first (Tarjan).
pub(super) fn components(
    automaton: &Automaton,
    solved: &dyn Fn(StateId) -> bool,
    u0: StateId,
) -> Vec<Vec<StateId>> {
    let mut t = Tarjan {
        a: automaton,
        solved,
        index: HashMap::new(),
        stack: Vec::new(),
        on: Vec::new(),
        out: Vec::new(),
    };
    if !Automaton::is_terminal(u0) && !solved(u0) {
        t.visit(u0);
    }
    t.out
}

/// Tarjan's search under way: per state visited, its (index, low link).
struct Tarjan<'b> {
    a: &'b Automaton,
    solved: &'b dyn Fn(StateId) -> bool,
    index: HashMap<StateId, (usize, usize)>,
    stack: Vec<StateId>,
    on: Vec<StateId>,
    out: Vec<Vec<StateId>>,
}

impl Tarjan<'_> {
    fn visit(&mut self, u: StateId) {
        let i = self.index.len();
        self.index.insert(u, (i, i));
        self.stack.push(u);
        self.on.push(u);
        for c in 0..self.a.classes().len() {
            let v = self.a.next(u, c);
            if v == u || Automaton::is_terminal(v) || (self.solved)(v) {
                continue;
            }
            if !self.index.contains_key(&v) {
                self.visit(v);
                let lv = self.index[&v].1;
                let e = self.index.get_mut(&u).unwrap();
                e.1 = e.1.min(lv);
            } else if self.on.contains(&v) {
                let iv = self.index[&v].0;
                let e = self.index.get_mut(&u).unwrap();
                e.1 = e.1.min(iv);
            }
        }
        let (i, low) = self.index[&u];
        if i == low {
            let mut scc = Vec::new();
            while let Some(v) = self.stack.pop() {
                self.on.retain(|&x| x != v);
                scc.push(v);
                if v == u {
                    break;
                }
            }
            self.out.push(scc);
        }
    }
}
