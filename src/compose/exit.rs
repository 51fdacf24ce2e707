//! Exact exit models of options in a world that can be enumerated (see the
//! module doc of [`super`]): the forward [`ExitModel`] of one start state
//! ([`exit_model`]), and the absorbing chain of one (option, task state) over all
//! start states at once (`Chain`), whose backward expectations give the
//! planner's [`OptionSummary`].

use std::collections::HashMap;

use super::{advance, Greedy, NO_CLASS};
use crate::env::Model;
use crate::ltl::{Automaton, StateId};

/// One end of an option's run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exit {
    /// The task's automaton state after it (the same state when the option's own
    /// formula ended first).
    pub next: StateId,
    /// The world state it ended in.
    pub state: usize,
    /// Its probability.
    pub prob: f64,
    /// `Σ p γ^k` over the runs that end here (k the steps taken).
    pub discount: f64,
    /// `Σ p k` over the runs that end here.
    pub steps: f64,
}

/// Where an option run from one (task state, world state) ends.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExitModel {
    /// The ends, by (next, state), in the order first met.
    pub exits: Vec<Exit>,
    /// The probability of running past the step limit.
    pub timeout: f64,
    /// The probability of falsifying the task.
    pub falsify: f64,
    /// Whether the computation stopped as soon as `falsify` passed the bound it
    /// was given (the model is then incomplete: exits, timeout and `falsify` are
    /// lower bounds).
    pub aborted: bool,
}

impl ExitModel {
    /// The end at (next, state), added with zero mass where it is new; `index`
    /// maps (next, state) to its position in `exits`.
    pub(crate) fn end(
        &mut self,
        index: &mut HashMap<(StateId, usize), usize>,
        next: StateId,
        state: usize,
    ) -> &mut Exit {
        let exits = &mut self.exits;
        let i = *index.entry((next, state)).or_insert_with(|| {
            exits.push(Exit {
                next,
                state,
                prob: 0.0,
                discount: 0.0,
                steps: 0.0,
            });
            exits.len() - 1
        });
        &mut exits[i]
    }
}

/// Computes the exit model of option `o` from world state `s` for task state `u`
/// (see the module doc of [`crate::compose`]): the distribution over (world state, option state) is
/// pushed forward for at most `limit` steps. `classes[t]` is the automaton class
/// of world state `t`'s label; `learned[q]` the member that learned state `q`.
#[allow(clippy::too_many_arguments)]
pub fn exit_model<W: Model + ?Sized>(
    world: &W,
    automaton: &Automaton,
    learned: &[Option<usize>],
    classes: &[u32],
    greedy: &mut dyn Greedy,
    gamma: f64,
    limit: u32,
    abort_above: Option<f64>,
    o: StateId,
    u: StateId,
    s: usize,
) -> ExitModel {
    let mut run = Forward {
        world,
        automaton,
        learned,
        classes,
        u,
        gamma,
        model: ExitModel::default(),
        index: HashMap::new(),
        cur: vec![(s, o, 1.0)],
        layers: Vec::new(),
        succ: Vec::with_capacity(8),
        dropped: 0.0,
    };
    for k in 1..=limit {
        run.step(greedy, k);
        run.gather();
        if run.cur.is_empty() {
            break;
        }
        if abort_above.is_some_and(|t| run.model.falsify > t) {
            run.model.aborted = true;
            break;
        }
    }
    run.model.timeout = run.dropped + run.cur.iter().map(|&(_, _, p)| p).sum::<f64>();
    run.model
}

/// The mass at one option state after a step, dense over world states, with the
/// world states it reached in the order first reached.
struct Layer {
    option: StateId,
    mass: Vec<f64>,
    touched: Vec<usize>,
}

/// The forward computation of [`exit_model`] under way.
struct Forward<'w, W: ?Sized> {
    world: &'w W,
    automaton: &'w Automaton,
    learned: &'w [Option<usize>],
    classes: &'w [u32],
    /// The task state.
    u: StateId,
    gamma: f64,
    /// The ends found so far.
    model: ExitModel,
    /// (next, state) to its position in `model.exits`.
    index: HashMap<(StateId, usize), usize>,
    /// The distribution over (world state, option state) still running, as a
    /// list of entries.
    cur: Vec<(usize, StateId, f64)>,
    /// The next step's distribution, gathered densely per option state (few: an
    /// option's formula progresses along a short chain), in the order first
    /// touched.
    layers: Vec<Layer>,
    succ: Vec<(usize, f64)>,
    /// The mass dropped as negligible (counted as past the limit).
    dropped: f64,
}

impl<W: Model + ?Sized> Forward<'_, W> {
    /// Adds mass `p` ending in (next, state) on step `k`.
    fn add(&mut self, next: StateId, state: usize, p: f64, k: u32) {
        let d = p * self.gamma.powi(k as i32);
        let e = self.model.end(&mut self.index, next, state);
        e.prob += p;
        e.discount += d;
        e.steps += p * f64::from(k);
        if next == Automaton::FALSE {
            self.model.falsify += p;
        }
    }

    /// Step `k`: every entry of `cur` takes its member's greedy action; the mass
    /// that ends is added to the model, the rest to `layers`.
    fn step(&mut self, greedy: &mut dyn Greedy, k: u32) {
        let u = self.u;
        let cur = std::mem::take(&mut self.cur);
        let mut succ = std::mem::take(&mut self.succ);
        for &(s, o, p) in &cur {
            let Some(m) = self.learned.get(o).copied().flatten() else {
                continue;
            };
            let a = greedy.action(m, s);
            succ.clear();
            self.world.successors(s, a, &mut succ);
            for &(t, q) in &succ {
                if q <= 0.0 {
                    continue;
                }
                let c = self.classes.get(t).copied().unwrap_or(NO_CLASS);
                let u2 = advance(self.automaton, u, c);
                if u2 != u {
                    self.add(u2, t, p * q, k);
                    continue;
                }
                let o2 = advance(self.automaton, o, c);
                if Automaton::is_terminal(o2) || self.learned.get(o2).copied().flatten().is_none() {
                    self.add(u, t, p * q, k);
                } else {
                    self.put(o2, t, p * q);
                }
            }
        }
        self.cur = cur;
        self.succ = succ;
    }

    /// Adds mass `p` at (world state `t`, option state `o`) to the next step's.
    fn put(&mut self, o: StateId, t: usize, p: f64) {
        let l = match self.layers.iter().position(|l| l.option == o) {
            Some(l) => l,
            None => {
                self.layers.push(Layer {
                    option: o,
                    mass: vec![0.0; self.world.num_states()],
                    touched: Vec::new(),
                });
                self.layers.len() - 1
            }
        };
        let layer = &mut self.layers[l];
        if layer.mass[t] == 0.0 {
            layer.touched.push(t);
        }
        layer.mass[t] += p;
    }

    /// Makes the next step's distribution the current one, by option state in the
    /// order first touched and world state; mass below 1e-15 is dropped.
    fn gather(&mut self) {
        self.cur.clear();
        for layer in &mut self.layers {
            layer.touched.sort_unstable();
            for &t in layer.touched.iter() {
                let p = std::mem::take(&mut layer.mass[t]);
                if p < 1e-15 {
                    self.dropped += p;
                } else {
                    self.cur.push((t, layer.option, p));
                }
            }
            layer.touched.clear();
        }
    }
}

/// An option's run at one task state as an absorbing Markov chain over
/// (option state, world state), every world state a possible start: row
/// `i · n + s` is option state `states[i]` at world state `s` (`n` world states,
/// `states[0]` the option itself), with its moves to other rows and its exits.
pub(super) struct Chain {
    ns: usize,
    /// Per row, where its moves and its exits begin (one more entry than rows).
    row: Vec<(u32, u32)>,
    /// Moves to another row: (row, probability).
    moves: Vec<(u32, f64)>,
    /// Exits: (next task state, world state, probability).
    exits: Vec<(StateId, u32, f64)>,
    /// Whether some run ends in the task state itself (the option's own formula
    /// ended before the task moved).
    pub(super) self_exit: bool,
}

impl Chain {
    /// The chain of option `o` at task state `u`, over the world states `reach`
    /// marks (the others get no rows' content: they end nowhere).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new<W: Model + ?Sized>(
        world: &W,
        automaton: &Automaton,
        learned: &[Option<usize>],
        classes: &[u32],
        reach: &[bool],
        greedy: &mut dyn Greedy,
        o: StateId,
        u: StateId,
    ) -> Chain {
        let ns = world.num_states();
        let mut c = Chain {
            ns,
            row: vec![(0, 0)],
            moves: Vec::new(),
            exits: Vec::new(),
            self_exit: false,
        };
        let mut states = vec![o];
        let mut succ = Vec::with_capacity(8);
        let mut i = 0;
        while i < states.len() {
            let q = states[i];
            let member = learned.get(q).copied().flatten();
            for s in 0..ns {
                if let (Some(m), true) = (member, reach.get(s).copied().unwrap_or(false)) {
                    let a = greedy.action(m, s);
                    succ.clear();
                    world.successors(s, a, &mut succ);
                    for &(t, p) in &succ {
                        if p <= 0.0 || t >= ns {
                            continue;
                        }
                        let cl = classes.get(t).copied().unwrap_or(NO_CLASS);
                        let u2 = advance(automaton, u, cl);
                        if u2 != u {
                            c.exits.push((u2, t as u32, p));
                            continue;
                        }
                        let q2 = advance(automaton, q, cl);
                        if Automaton::is_terminal(q2)
                            || learned.get(q2).copied().flatten().is_none()
                        {
                            c.exits.push((u, t as u32, p));
                            c.self_exit = true;
                            continue;
                        }
                        let j = match states.iter().position(|&x| x == q2) {
                            Some(j) => j,
                            None => {
                                states.push(q2);
                                states.len() - 1
                            }
                        };
                        c.moves.push(((j * ns + t) as u32, p));
                    }
                }
                c.row.push((c.moves.len() as u32, c.exits.len() as u32));
            }
            i += 1;
        }
        c
    }

    /// For every start world state (option state `states[0]`), `E[γ_j^k x_j(v, t)]`
    /// over the runs that end within `limit` steps (k their steps, `(v, t)` the
    /// next task state and world state they end in), per component `j`; runs cut
    /// off by the limit count 0. Backward: `W_h = γ (e + P W_(h−1))`, `W_0 = 0`,
    /// `e` the exits' expected `x` in one step; stops early at an exact fixed point.
    pub(super) fn expected<const K: usize>(
        &self,
        gammas: [f64; K],
        limit: u32,
        x: impl Fn(StateId, usize) -> [f64; K],
    ) -> Vec<[f64; K]> {
        let rows = self.row.len() - 1;
        let mut e = vec![[0.0; K]; rows];
        for (r, er) in e.iter_mut().enumerate() {
            let (a, b) = (self.row[r].1 as usize, self.row[r + 1].1 as usize);
            for &(v, t, p) in &self.exits[a..b] {
                let xv = x(v, t as usize);
                for k in 0..K {
                    er[k] += p * xv[k];
                }
            }
        }
        let mut w = vec![[0.0; K]; rows];
        let mut next = w.clone();
        for _ in 0..limit {
            for r in 0..rows {
                let mut acc = e[r];
                let (a, b) = (self.row[r].0 as usize, self.row[r + 1].0 as usize);
                for &(col, p) in &self.moves[a..b] {
                    let wc = &w[col as usize];
                    for k in 0..K {
                        acc[k] += p * wc[k];
                    }
                }
                for k in 0..K {
                    next[r][k] = gammas[k] * acc[k];
                }
            }
            let fixed = next == w;
            std::mem::swap(&mut w, &mut next);
            if fixed {
                break;
            }
        }
        w.truncate(self.ns);
        w
    }

    /// The ends (next task state, world state) that runs from world state `s`
    /// reach with positive probability within `limit` steps, in the order found.
    pub(super) fn ends(&self, s: usize, limit: u32) -> Vec<(StateId, usize)> {
        let rows = self.row.len() - 1;
        let mut depth = vec![u32::MAX; rows];
        let mut queue = std::collections::VecDeque::new();
        let mut out: Vec<(StateId, usize)> = Vec::new();
        if s < rows {
            depth[s] = 0;
            queue.push_back(s);
        }
        while let Some(r) = queue.pop_front() {
            let d = depth[r];
            if d >= limit {
                continue;
            }
            let (a, b) = (self.row[r].1 as usize, self.row[r + 1].1 as usize);
            for &(v, t, _) in &self.exits[a..b] {
                if !out.contains(&(v, t as usize)) {
                    out.push((v, t as usize));
                }
            }
            let (a, b) = (self.row[r].0 as usize, self.row[r + 1].0 as usize);
            for &(col, _) in &self.moves[a..b] {
                if depth[col as usize] == u32::MAX {
                    depth[col as usize] = d + 1;
                    queue.push_back(col as usize);
                }
            }
        }
        out
    }
}

/// What an option does at one task state, from every world state at once.
#[derive(Clone, Debug, PartialEq)]
pub struct OptionSummary {
    /// Per start world state: the probability of falsifying the task.
    pub falsify: Vec<f64>,
    /// Per start world state: the probability of running past the step limit.
    pub timeout: Vec<f64>,
    /// Per start world state: the option's value under the exit values it was
    /// computed with (`E[γ^(k−1)]` on an exit that satisfies the task,
    /// `E[γ^k V(u', s')]` on the others).
    pub value: Vec<f64>,
}
