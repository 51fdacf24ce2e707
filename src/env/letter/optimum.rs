//! The exact optimum of a task on one layout: a shortest sequence of actions, by
//! breadth-first search over cells × automaton states.

use std::collections::VecDeque;

use super::layout::{moved, Layout, ACTION_NAMES, CELLS, SIZE, START};
use crate::ltl::{Automaton, StateId};

/// A shortest sequence of actions that progresses `task` (a state of
/// `automaton`) to `true` from the start of `layout`, under the conventions of
/// [`crate::eval::optimal`]: the start's label is progressed first (the start
/// holds no letter, so it is the empty label), then the label of each cell entered;
/// a label outside the automaton's alphabet falsifies the task. `Some` of an
/// empty sequence when the task holds at the start, `None` when no sequence of
/// actions satisfies it. Of the shortest sequences, the one found first when the
/// actions are tried in index order (up, down, left, right) at each step.
///
/// Its length is [`crate::eval::optimal::optimal_steps`] of the world on `layout`.
pub fn optimal_path(layout: &Layout, automaton: &Automaton, task: StateId) -> Option<Vec<usize>> {
    let nq = automaton.num_states();
    if task >= nq {
        return None;
    }
    let advance = |q: StateId, cell: usize| match automaton.class_of(layout.label_of(cell)) {
        Some(c) => automaton.next(q, c),
        None => Automaton::FALSE,
    };
    let start = START.0 * SIZE + START.1;
    let q0 = advance(task, start);
    match q0 {
        Automaton::TRUE => return Some(Vec::new()),
        Automaton::FALSE => return None,
        _ => {}
    }
    // parent[cell * nq + q]: the product state it was first reached from, and
    // the action taken there.
    const UNSEEN: (u32, u8) = (u32::MAX, u8::MAX);
    let mut parent = vec![UNSEEN; CELLS * nq];
    let root = start * nq + q0;
    parent[root] = (root as u32, 0);
    let mut queue = VecDeque::from([root]);
    while let Some(u) = queue.pop_front() {
        let (cell, q) = (u / nq, u % nq);
        for a in 0..ACTION_NAMES.len() {
            let (r, c) = moved((cell / SIZE, cell % SIZE), a);
            let next = r * SIZE + c;
            match advance(q, next) {
                Automaton::TRUE => {
                    let mut actions = vec![a];
                    let mut v = u;
                    while v != root {
                        let (p, pa) = parent[v];
                        actions.push(pa as usize);
                        v = p as usize;
                    }
                    actions.reverse();
                    return Some(actions);
                }
                Automaton::FALSE => {}
                q2 => {
                    let v = next * nq + q2;
                    if parent[v] == UNSEEN {
                        parent[v] = (u as u32, a as u8);
                        queue.push_back(v);
                    }
                }
            }
        }
    }
    None
}
