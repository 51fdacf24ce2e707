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
    let advance = |q: StateId, cell: usize| advance(layout, automaton, q, cell);
    let q0 = advance(task, START_CELL);
    match q0 {
        Automaton::TRUE => Some(Vec::new()),
        Automaton::FALSE => None,
        q0 => shortest(nq, q0, advance),
    }
}

/// The automaton state after `q` on entering `cell` of `layout`.
fn advance(layout: &Layout, automaton: &Automaton, q: StateId, cell: usize) -> StateId {
    match automaton.class_of(layout.label_of(cell)) {
        Some(c) => automaton.next(q, c),
        None => Automaton::FALSE,
    }
}

/// The start's cell index.
const START_CELL: usize = START.0 * SIZE + START.1;

/// A shortest sequence of actions from the start in search state `q0` (of `nq`)
/// to [`Automaton::TRUE`], where entering a cell moves search state `q` to
/// `advance(q, cell)` ([`Automaton::FALSE`] ends the path there); the first found
/// with the actions tried in index order.
fn shortest(nq: usize, q0: usize, advance: impl Fn(usize, usize) -> usize) -> Option<Vec<usize>> {
    // parent[cell * nq + q]: the product state it was first reached from, and
    // the action taken there.
    const UNSEEN: (u32, u8) = (u32::MAX, u8::MAX);
    let mut parent = vec![UNSEEN; CELLS * nq];
    let root = START_CELL * nq + q0;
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

/// The first choice of an episode of a task on a layout: the letter its path
/// first progressed the task on, and how it compares with the optimum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FirstChoice {
    /// Some shortest satisfying path first progresses the task on the same letter.
    pub optimal: bool,
    /// The layout is a trap: every first progression nearest from the start (the
    /// myopic choices) makes the whole task longer than the optimum.
    pub trap: bool,
}

/// The first choice of the episode of `task` that visited `cells` on `layout`
/// (`(row, col)`, the start first), where `optimum` is the length of the task's
/// [`optimal_path`] there (`None`: the task cannot be satisfied). `None` when the
/// path never progressed the task, or the task cannot be satisfied. A choice is the letter entered, not the
/// task state reached: in `F (x & F z) | F (y & F z)` both letters lead to the
/// same state, `F z`, by different paths.
pub fn first_choice(
    layout: &Layout,
    automaton: &Automaton,
    task: StateId,
    cells: &[(usize, usize)],
    optimum: Option<usize>,
) -> Option<FirstChoice> {
    let nq = automaton.num_states();
    if task >= nq {
        return None;
    }
    let advance = |q: StateId, cell: usize| advance(layout, automaton, q, cell);
    let q0 = advance(task, START_CELL);
    if Automaton::is_terminal(q0) {
        return None;
    }
    let optimum = optimum?;
    let chosen = cells
        .iter()
        .skip(1)
        .map(|&(r, c)| r * SIZE + c)
        .find(|&cell| advance(q0, cell) != q0)?;
    // The shortest path whose first progression is on a cell with `letter`:
    // search states `q` before that progression and `nq + q` after it.
    let through = |letter| {
        shortest(2 * nq, q0, |q, cell| {
            if q >= nq {
                return match advance(q - nq, cell) {
                    t @ (Automaton::TRUE | Automaton::FALSE) => t,
                    q2 => nq + q2,
                };
            }
            match advance(q, cell) {
                q2 if q2 == q => q,
                _ if layout.label_of(cell) != letter => Automaton::FALSE,
                t @ (Automaton::TRUE | Automaton::FALSE) => t,
                q2 => nq + q2,
            }
        })
        .map(|p| p.len())
    };
    let optimal = |cell: usize| through(layout.label_of(cell)) == Some(optimum);
    let nearest = nearest_progressions(q0, advance);
    Some(FirstChoice {
        optimal: optimal(chosen),
        trap: !nearest.is_empty() && !nearest.iter().any(|&c| optimal(c)),
    })
}

/// The cells nearest from the start whose entry first progresses search state
/// `q0` (to anything but `false`), by breadth-first search over the cells that
/// keep it.
fn nearest_progressions(q0: usize, advance: impl Fn(usize, usize) -> usize) -> Vec<usize> {
    let mut nearest = Vec::new();
    let mut seen = [false; CELLS];
    let mut frontier = vec![START_CELL];
    seen[START_CELL] = true;
    while nearest.is_empty() && !frontier.is_empty() {
        let mut next = Vec::new();
        for cell in frontier {
            for a in 0..ACTION_NAMES.len() {
                let (r, c) = moved((cell / SIZE, cell % SIZE), a);
                let n = r * SIZE + c;
                match advance(q0, n) {
                    q if q == q0 => {
                        if !seen[n] {
                            seen[n] = true;
                            next.push(n);
                        }
                    }
                    Automaton::FALSE => {}
                    _ => nearest.push(n),
                }
            }
        }
        frontier = next;
    }
    nearest
}
