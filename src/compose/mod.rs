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
//! enumerated ([`Model`]) the greedy policy makes this an absorbing Markov chain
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

pub mod rollout;
pub mod run;

use std::collections::HashMap;
use std::time::Instant;

use crate::env::{Env, Model};
use crate::ltl::{Automaton, StateId};

/// The class code of a label outside the automaton's alphabet.
const NO_CLASS: u32 = u32::MAX;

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
}

impl Default for ComposeConfig {
    fn default() -> Self {
        ComposeConfig {
            gamma: 0.9,
            option_steps: 100,
            tolerance: 0.0,
            rule: Rule::Safe,
        }
    }
}

/// The greedy action of a learned member at a world state.
pub trait Greedy {
    /// The greedy action of `member` at world state `s`.
    fn action(&mut self, member: usize, s: usize) -> usize;
}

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

    /// The expected steps of the run, cut-off runs counted at the limit `limit`.
    pub fn mean_steps(&self, limit: u32) -> f64 {
        self.exits.iter().map(|e| e.steps).sum::<f64>() + self.timeout * f64::from(limit)
    }
}

/// Computes the exit model of option `o` from world state `s` for task state `u`
/// (see the module doc): the distribution over (world state, option state) is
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
    let advance = |q: StateId, c: u32| {
        if c == NO_CLASS {
            Automaton::FALSE
        } else {
            automaton.next(q, c as usize)
        }
    };
    let mut model = ExitModel::default();
    let mut index: HashMap<(StateId, usize), usize> = HashMap::new();
    let mut add = |model: &mut ExitModel, next: StateId, state: usize, p: f64, k: u32| {
        let d = p * gamma.powi(k as i32);
        let e = model.end(&mut index, next, state);
        e.prob += p;
        e.discount += d;
        e.steps += p * f64::from(k);
        if next == Automaton::FALSE {
            model.falsify += p;
        }
    };
    // The distribution over (world state, option state), as a list of entries;
    // the next step's is gathered densely per option state (few: an option's
    // formula progresses along a short chain), in the order first touched.
    let ns = world.num_states();
    let mut cur: Vec<(usize, StateId, f64)> = vec![(s, o, 1.0)];
    let mut layers: Vec<(StateId, Vec<f64>, Vec<usize>)> = Vec::new();
    let mut succ = Vec::with_capacity(8);
    let mut dropped = 0.0;
    for k in 1..=limit {
        for &(s, o, p) in &cur {
            let Some(m) = learned.get(o).copied().flatten() else {
                continue;
            };
            let a = greedy.action(m, s);
            succ.clear();
            world.successors(s, a, &mut succ);
            for &(t, q) in &succ {
                if q <= 0.0 {
                    continue;
                }
                let c = classes.get(t).copied().unwrap_or(NO_CLASS);
                let u2 = advance(u, c);
                if u2 != u {
                    add(&mut model, u2, t, p * q, k);
                    continue;
                }
                let o2 = advance(o, c);
                if Automaton::is_terminal(o2) || learned.get(o2).copied().flatten().is_none() {
                    add(&mut model, u, t, p * q, k);
                } else {
                    let l = match layers.iter().position(|l| l.0 == o2) {
                        Some(l) => l,
                        None => {
                            layers.push((o2, vec![0.0; ns], Vec::new()));
                            layers.len() - 1
                        }
                    };
                    let layer = &mut layers[l];
                    if layer.1[t] == 0.0 {
                        layer.2.push(t);
                    }
                    layer.1[t] += p * q;
                }
            }
        }
        cur.clear();
        for (o2, mass, touched) in &mut layers {
            touched.sort_unstable();
            for &t in touched.iter() {
                let p = std::mem::take(&mut mass[t]);
                // Mass below 1e-15 is dropped (counted as past the limit).
                if p < 1e-15 {
                    dropped += p;
                } else {
                    cur.push((t, *o2, p));
                }
            }
            touched.clear();
        }
        if cur.is_empty() {
            break;
        }
        if abort_above.is_some_and(|t| model.falsify > t) {
            model.aborted = true;
            break;
        }
    }
    model.timeout = dropped + cur.iter().map(|&(_, _, p)| p).sum::<f64>();
    model
}

/// An option's run at one task state as an absorbing Markov chain over
/// (option state, world state), every world state a possible start: row
/// `i · n + s` is option state `states[i]` at world state `s` (`n` world states,
/// `states[0]` the option itself), with its moves to other rows and its exits.
struct Chain {
    ns: usize,
    /// Per row, where its moves and its exits begin (one more entry than rows).
    row: Vec<(u32, u32)>,
    /// Moves to another row: (row, probability).
    moves: Vec<(u32, f64)>,
    /// Exits: (next task state, world state, probability).
    exits: Vec<(StateId, u32, f64)>,
    /// Whether some run ends in the task state itself (the option's own formula
    /// ended before the task moved).
    self_exit: bool,
}

impl Chain {
    /// The chain of option `o` at task state `u`, over the world states `reach`
    /// marks (the others get no rows' content: they end nowhere).
    #[allow(clippy::too_many_arguments)]
    fn new<W: Model + ?Sized>(
        world: &W,
        automaton: &Automaton,
        learned: &[Option<usize>],
        classes: &[u32],
        reach: &[bool],
        greedy: &mut dyn Greedy,
        o: StateId,
        u: StateId,
    ) -> Chain {
        let advance = |q: StateId, c: u32| {
            if c == NO_CLASS {
                Automaton::FALSE
            } else {
                automaton.next(q, c as usize)
            }
        };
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
                        let u2 = advance(u, cl);
                        if u2 != u {
                            c.exits.push((u2, t as u32, p));
                            continue;
                        }
                        let q2 = advance(q, cl);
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
    fn expect<const K: usize>(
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
    fn ends(&self, s: usize, limit: u32) -> Vec<(StateId, usize)> {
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

/// The options of `options` tried at task state `u` (see [`Composer::candidates`]).
pub fn candidate_options(automaton: &Automaton, options: &[StateId], u: StateId) -> Vec<StateId> {
    let a = automaton;
    let moving: Vec<usize> = (0..a.classes().len())
        .filter(|&c| {
            let v = a.next(u, c);
            v != u && v != Automaton::FALSE
        })
        .collect();
    options
        .iter()
        .copied()
        .filter(|&o| {
            moving.iter().any(|&c| a.next(o, c) != o)
                && (0..a.classes().len()).all(|c| a.next(o, c) == o || a.next(u, c) != u)
        })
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

/// The values of one task state: per world state, the plan's value and option.
#[derive(Clone, Debug)]
struct Solved {
    value: Vec<f64>,
    best: Vec<Option<StateId>>,
}

/// How one composed episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// The task became true.
    Satisfied,
    /// The task became false.
    Falsified,
    /// The step limit passed, or no option was left to run.
    Timeout,
    /// There was no plan from the start (not run).
    NoPlan,
}

/// One episode run by composition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// How it ended.
    pub outcome: Outcome,
    /// The steps taken.
    pub steps: u32,
    /// The discounted reward (γ^(t−1) for a task satisfied on step t, else 0).
    pub reward: f64,
    /// The options run.
    pub options: u32,
}

/// Options with exit models and a planner over them, for the tasks of one
/// automaton (see the module doc).
pub struct Composer<'a, W: Model, G: Greedy> {
    world: &'a W,
    automaton: &'a Automaton,
    learned: &'a [Option<usize>],
    classes: Vec<u32>,
    /// The world states reachable from the start (by any actions).
    reach: Vec<bool>,
    /// Whether every action has one outcome in every reachable state.
    deterministic: bool,
    cfg: ComposeConfig,
    greedy: G,
    /// The options: the learned states.
    options: Vec<StateId>,
    /// Per task state: the options worth trying there (see [`Composer::candidates`]).
    candidates: HashMap<StateId, Vec<StateId>>,
    /// Forward exit models (for [`Composer::model`], the report of missing edges
    /// and the plan table).
    models: Vec<ExitModel>,
    model_index: HashMap<(StateId, StateId, usize), u32>,
    /// The task states solved, with their values over all world states.
    solved: HashMap<StateId, Solved>,
    /// Per (option, task state), the probability of falsifying the task from
    /// each world state (it does not depend on the values).
    falsify: HashMap<(StateId, StateId), Vec<f64>>,
    /// The relaxed rule's probabilities of taking a wanted edge, per (option,
    /// task state), over all world states.
    relaxed: HashMap<(StateId, StateId), Vec<f64>>,
    /// Backward option summaries computed.
    summaries: usize,
    /// Seconds spent building exit models.
    pub exit_seconds: f64,
    /// Seconds spent planning (value iteration and choices).
    pub plan_seconds: f64,
}

impl<'a, W: Model, G: Greedy> Composer<'a, W, G> {
    /// A composer over `automaton` (shared by the old sub-tasks and the new
    /// tasks), where state `q` is learned by member `learned[q]`, on `world`.
    pub fn new(
        world: &'a W,
        automaton: &'a Automaton,
        learned: &'a [Option<usize>],
        greedy: G,
        cfg: ComposeConfig,
    ) -> Self {
        let ns = world.num_states();
        let classes = (0..ns)
            .map(|s| {
                automaton
                    .class_of(world.state_label(s))
                    .map_or(NO_CLASS, |c| c as u32)
            })
            .collect();
        let options = (0..automaton.num_states())
            .filter(|&q| !Automaton::is_terminal(q) && learned.get(q).copied().flatten().is_some())
            .collect();
        let mut reach = vec![false; ns];
        let s0 = world.start_state();
        let mut stack = Vec::new();
        if s0 < ns {
            reach[s0] = true;
            stack.push(s0);
        }
        let mut succ = Vec::new();
        let mut deterministic = true;
        while let Some(s) = stack.pop() {
            for a in 0..world.num_actions() {
                succ.clear();
                world.successors(s, a, &mut succ);
                deterministic &= succ.iter().filter(|e| e.1 > 0.0).count() <= 1;
                for &(t, p) in &succ {
                    if p > 0.0 && t < ns && !reach[t] {
                        reach[t] = true;
                        stack.push(t);
                    }
                }
            }
        }
        Composer {
            world,
            automaton,
            learned,
            classes,
            reach,
            deterministic,
            cfg,
            greedy,
            options,
            candidates: HashMap::new(),
            models: Vec::new(),
            model_index: HashMap::new(),
            solved: HashMap::new(),
            falsify: HashMap::new(),
            relaxed: HashMap::new(),
            summaries: 0,
            exit_seconds: 0.0,
            plan_seconds: 0.0,
        }
    }

    /// The number of exit models built so far: backward summaries (one per
    /// option and task state, for all world states at once) and forward models
    /// (one per option, task state and world state).
    pub fn num_models(&self) -> usize {
        self.summaries + self.models.len()
    }

    /// The number of (task state, world state) pairs valued so far (every world
    /// state of every task state solved).
    pub fn num_pairs(&self) -> usize {
        self.solved.len() * self.world.num_states()
    }

    /// The settings.
    pub fn config(&self) -> ComposeConfig {
        self.cfg
    }

    /// The greedy policies.
    pub fn greedy_mut(&mut self) -> &mut G {
        &mut self.greedy
    }

    fn advance(&self, q: StateId, class: u32) -> StateId {
        if class == NO_CLASS {
            Automaton::FALSE
        } else {
            self.automaton.next(q, class as usize)
        }
    }

    /// The options tried at task state `u`: those whose own formula progresses on
    /// some label class that moves `u` to a state other than `false` (an option
    /// that reacts to nothing `u` needs cannot advance the task), and only on
    /// classes that move `u` (so that it ends where it first makes progress of its
    /// own, rather than pursuing goals of its own the task does not share).
    pub fn candidates(&mut self, u: StateId) -> Vec<StateId> {
        if let Some(c) = self.candidates.get(&u) {
            return c.clone();
        }
        let c = candidate_options(self.automaton, &self.options, u);
        self.candidates.insert(u, c.clone());
        c
    }

    /// The options allowed at (u, s) — under [`Rule::Safe`], those whose
    /// probability of falsifying the task from `s` is at most the tolerance — in
    /// the order tried, if `u` was planned for (see [`Composer::plan`]).
    pub fn allowed(&mut self, u: StateId, s: usize) -> Option<Vec<StateId>> {
        if !self.solved.contains_key(&u) {
            return None;
        }
        let mut out = Vec::new();
        for o in self.candidates(u) {
            if !self.falsify.contains_key(&(o, u)) {
                self.summary_inner(o, u);
            }
            if self.falsify[&(o, u)]
                .get(s)
                .is_some_and(|&f| f <= self.cfg.tolerance)
            {
                out.push(o);
            }
        }
        Some(out)
    }

    /// The forward exit model of option `o` from world state `s` at task state
    /// `u` (cached).
    pub fn model(&mut self, o: StateId, u: StateId, s: usize) -> &ExitModel {
        let i = self.model_id(o, u, s);
        &self.models[i as usize]
    }

    fn model_id(&mut self, o: StateId, u: StateId, s: usize) -> u32 {
        if let Some(&i) = self.model_index.get(&(o, u, s)) {
            return i;
        }
        let t = Instant::now();
        let m = exit_model(
            self.world,
            self.automaton,
            self.learned,
            &self.classes,
            &mut self.greedy,
            self.cfg.gamma,
            self.cfg.option_steps,
            (self.cfg.rule == Rule::Safe).then_some(self.cfg.tolerance),
            o,
            u,
            s,
        );
        self.exit_seconds += t.elapsed().as_secs_f64();
        let i = self.models.len() as u32;
        self.models.push(m);
        self.model_index.insert((o, u, s), i);
        i
    }

    fn chain(&mut self, o: StateId, u: StateId) -> Chain {
        Chain::new(
            self.world,
            self.automaton,
            self.learned,
            &self.classes,
            &self.reach,
            &mut self.greedy,
            o,
            u,
        )
    }

    /// The value of ending in task state `v` at world state `t` as the planner
    /// counts it: `1/γ` for `true` (the reward comes on the step that satisfies
    /// the task, `γ^(k−1)`), 0 for `false`, else the current value of (v, t).
    fn exit_value(&self, v: StateId, t: usize) -> f64 {
        match v {
            Automaton::TRUE => 1.0 / self.cfg.gamma,
            Automaton::FALSE => 0.0,
            v => self.solved.get(&v).map_or(0.0, |x| x.value[t]),
        }
    }

    /// Option `o` at task state `u`, for every world state at once, by backward
    /// dynamic programming over the step limit, with the exit values of the task
    /// states solved so far (0 for the others).
    pub fn summary(&mut self, o: StateId, u: StateId) -> OptionSummary {
        let (falsify, value, _) = self.summary_inner(o, u);
        let chain = self.chain(o, u);
        let timeout = chain
            .expect([1.0], self.cfg.option_steps, |_, _| [1.0])
            .into_iter()
            .map(|x| (1.0 - x[0]).max(0.0))
            .collect();
        OptionSummary {
            falsify,
            timeout,
            value,
        }
    }

    /// The falsification probabilities and values of option `o` at task state
    /// `u` for every world state, and whether some run ends in `u` itself.
    fn summary_inner(&mut self, o: StateId, u: StateId) -> (Vec<f64>, Vec<f64>, bool) {
        let t = Instant::now();
        let chain = self.chain(o, u);
        let g = self.cfg.gamma;
        let w = chain.expect([1.0, g], self.cfg.option_steps, |v, t| {
            [f64::from(v == Automaton::FALSE), self.exit_value(v, t)]
        });
        self.summaries += 1;
        self.exit_seconds += t.elapsed().as_secs_f64();
        let falsify: Vec<f64> = w.iter().map(|x| x[0]).collect();
        self.falsify.insert((o, u), falsify.clone());
        (falsify, w.iter().map(|x| x[1]).collect(), chain.self_exit)
    }

    /// One pass of value iteration at task state `u`: per world state, the best
    /// allowed option's value (ties: the first candidate). Returns whether some
    /// option may end in `u` itself.
    fn sweep(&mut self, u: StateId) -> (Solved, bool) {
        let ns = self.world.num_states();
        let mut out = Solved {
            value: vec![0.0; ns],
            best: vec![None; ns],
        };
        let mut self_exit = false;
        for o in self.candidates(u) {
            let (falsify, value, e) = self.summary_inner(o, u);
            self_exit |= e;
            let t = Instant::now();
            for s in 0..ns {
                if falsify[s] > self.cfg.tolerance {
                    continue;
                }
                if value[s] > out.value[s] + 1e-15 {
                    out.value[s] = value[s];
                    out.best[s] = Some(o);
                }
            }
            self.plan_seconds += t.elapsed().as_secs_f64();
        }
        (out, self_exit)
    }

    /// The non-terminal task states reachable from `u0` that are not solved yet,
    /// as strongly connected components, successors first (Tarjan).
    fn components(&self, u0: StateId) -> Vec<Vec<StateId>> {
        struct Tarjan<'b> {
            a: &'b Automaton,
            solved: &'b HashMap<StateId, Solved>,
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
                    if v == u || Automaton::is_terminal(v) || self.solved.contains_key(&v) {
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
        let mut t = Tarjan {
            a: self.automaton,
            solved: &self.solved,
            index: HashMap::new(),
            stack: Vec::new(),
            on: Vec::new(),
            out: Vec::new(),
        };
        if !Automaton::is_terminal(u0) && !self.solved.contains_key(&u0) {
            t.visit(u0);
        }
        t.out
    }

    /// Solves task state `u` and every task state reachable from it, for all
    /// world states: components of the automaton successors first; a component
    /// with a cycle (or an option that may end where it began) by Gauss–Seidel
    /// value iteration until the largest change is below 1e-12.
    fn solve(&mut self, u: StateId) {
        for scc in self.components(u) {
            let ns = self.world.num_states();
            for &v in &scc {
                self.solved.insert(
                    v,
                    Solved {
                        value: vec![0.0; ns],
                        best: vec![None; ns],
                    },
                );
            }
            for _ in 0..10_000 {
                let mut change = 0f64;
                let mut again = scc.len() > 1;
                for &v in &scc {
                    let (x, self_exit) = self.sweep(v);
                    again |= self_exit;
                    let old = &self.solved[&v].value;
                    for (a, b) in x.value.iter().zip(old) {
                        change = change.max((a - b).abs());
                    }
                    self.solved.insert(v, x);
                }
                if !again || change < 1e-12 {
                    break;
                }
            }
        }
    }

    /// Plans from (u, s): solves `u` and the task states after it (for all world
    /// states at once); returns the value of (u, s) (the expected discounted
    /// reward of the plan from there).
    pub fn plan(&mut self, u: StateId, s: usize) -> f64 {
        if u == Automaton::TRUE {
            return 1.0;
        }
        if u == Automaton::FALSE {
            return 0.0;
        }
        self.solve(u);
        self.solved
            .get(&u)
            .and_then(|x| x.value.get(s))
            .copied()
            .unwrap_or(0.0)
    }

    /// The option the plan runs at (u, s), planning first if needed.
    pub fn choice(&mut self, u: StateId, s: usize) -> Option<StateId> {
        match self.cfg.rule {
            Rule::Safe => {
                self.plan(u, s);
                self.solved
                    .get(&u)
                    .and_then(|x| x.best.get(s))
                    .copied()
                    .flatten()
            }
            Rule::Relaxed => self.relaxed_choice(u, s),
        }
    }

    /// The task's edges (u → v, v not `false`, u ≠ v) reachable from `u0`, by class.
    fn edges(&self, u0: StateId) -> Vec<(StateId, StateId, Vec<usize>)> {
        task_edges(self.automaton, u0)
    }

    /// Whether option `o` matches the task edge `u → v` (guard classes `guard`)
    /// in the relaxed sense: their self-loops share a class, and one of the
    /// option's own exits (to a state other than `false`) shares a class with the
    /// edge.
    fn relaxed_match(&self, o: StateId, u: StateId, guard: &[usize]) -> bool {
        let a = self.automaton;
        let n = a.classes().len();
        let loops = (0..n).any(|c| a.next(o, c) == o && a.next(u, c) == u);
        loops
            && guard.iter().any(|&c| {
                let w = a.next(o, c);
                w != o && w != Automaton::FALSE
            })
    }

    /// The (task state, world state) pairs reachable from (u0, s0), each with the
    /// options that may run there and the ends each reaches with positive
    /// probability: with `all`, every allowed option (falsification probability
    /// at most the tolerance, some end other than where it began); otherwise the
    /// plan's choice only. Solves the task states first.
    #[allow(clippy::type_complexity)]
    fn reachable(
        &mut self,
        u0: StateId,
        s0: usize,
        all: bool,
    ) -> Vec<(StateId, usize, Vec<(StateId, Vec<(StateId, usize)>)>)> {
        self.plan(u0, s0);
        let t = Instant::now();
        let mut chains: HashMap<(StateId, StateId), (Chain, Vec<f64>)> = HashMap::new();
        let mut seen: std::collections::HashSet<(StateId, usize)> = Default::default();
        let mut out = Vec::new();
        let mut stack = Vec::new();
        if !Automaton::is_terminal(u0) {
            seen.insert((u0, s0));
            stack.push((u0, s0));
        }
        while let Some((u, s)) = stack.pop() {
            let options = if all {
                self.candidates(u)
            } else {
                self.solved
                    .get(&u)
                    .and_then(|x| x.best.get(s).copied().flatten())
                    .into_iter()
                    .collect()
            };
            let mut row = Vec::new();
            for o in options {
                if let std::collections::hash_map::Entry::Vacant(slot) = chains.entry((o, u)) {
                    let c = self.chain(o, u);
                    let f = c
                        .expect([1.0], self.cfg.option_steps, |v, _| {
                            [f64::from(v == Automaton::FALSE)]
                        })
                        .into_iter()
                        .map(|x| x[0])
                        .collect();
                    slot.insert((c, f));
                }
                let (c, f) = &chains[&(o, u)];
                if f.get(s).is_none_or(|&f| f > self.cfg.tolerance) {
                    continue;
                }
                let ends = c.ends(s, self.cfg.option_steps);
                if ends.iter().all(|&e| e == (u, s)) {
                    continue;
                }
                for &(v, t) in &ends {
                    if !Automaton::is_terminal(v) && seen.insert((v, t)) {
                        stack.push((v, t));
                    }
                }
                row.push((o, ends));
            }
            out.push((u, s, row));
        }
        self.exit_seconds += t.elapsed().as_secs_f64();
        out
    }

    /// The task edges from `u0` on that no option realises: for [`Rule::Safe`],
    /// no pair reachable from (u0, s0) through allowed options has an allowed
    /// option that takes the edge with positive probability; for
    /// [`Rule::Relaxed`], no option matches it.
    pub fn missing_edges(&mut self, u0: StateId, s0: usize) -> Vec<(StateId, StateId)> {
        let edges = self.edges(u0);
        let taken: Vec<(StateId, StateId)> = match self.cfg.rule {
            Rule::Safe => self
                .reachable(u0, s0, true)
                .into_iter()
                .flat_map(|(u, _, row)| {
                    row.into_iter()
                        .flat_map(|(_, ends)| ends.into_iter().map(|e| e.0))
                        .filter(move |&v| v != u)
                        .map(move |v| (u, v))
                })
                .collect(),
            Rule::Relaxed => Vec::new(),
        };
        let mut out = Vec::new();
        for (u, v, guard) in edges {
            let realised = match self.cfg.rule {
                Rule::Safe => taken.contains(&(u, v)),
                Rule::Relaxed => self
                    .options
                    .iter()
                    .any(|&o| self.relaxed_match(o, u, &guard)),
            };
            if !realised {
                out.push((u, v));
            }
        }
        out
    }

    /// Whether the relaxed rule has a path of matched edges from `u0` to `true`.
    pub fn relaxed_has_path(&self, u0: StateId) -> bool {
        self.relaxed_good(u0).contains(&u0)
    }

    /// The task states from which matched edges lead to `true` (`true` included).
    fn relaxed_good(&self, u0: StateId) -> Vec<StateId> {
        let edges = self.edges(u0);
        let matched: Vec<(StateId, StateId)> = edges
            .iter()
            .filter(|(u, _, g)| self.options.iter().any(|&o| self.relaxed_match(o, *u, g)))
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

    /// The relaxed rule's option at (u, s): among the options matching an edge
    /// from `u` into a state that still leads to `true`, the one most likely to
    /// take such an edge from `s` (ties: the first). The probabilities come from
    /// one backward computation per (option, task state), for all world states
    /// (in a deterministic world: from the forward exit model of `s`).
    fn relaxed_choice(&mut self, u: StateId, s: usize) -> Option<StateId> {
        let good = self.relaxed_good(u);
        let edges: Vec<(StateId, StateId, Vec<usize>)> = self
            .edges(u)
            .into_iter()
            .filter(|(a, v, _)| *a == u && good.contains(v))
            .collect();
        let mut best: Option<(f64, StateId)> = None;
        for o in self.options.clone() {
            let targets: Vec<StateId> = edges
                .iter()
                .filter(|(_, _, g)| self.relaxed_match(o, u, g))
                .map(|e| e.1)
                .collect();
            if targets.is_empty() {
                continue;
            }
            // In a deterministic world the run from `s` is one path, cheaper
            // forward than for every start state.
            let p = if self.deterministic {
                self.model(o, u, s)
                    .exits
                    .iter()
                    .filter(|e| targets.contains(&e.next))
                    .map(|e| e.prob)
                    .sum()
            } else {
                if !self.relaxed.contains_key(&(o, u)) {
                    let t = Instant::now();
                    let chain = self.chain(o, u);
                    let p = chain
                        .expect([1.0], self.cfg.option_steps, |v, _| {
                            [f64::from(targets.contains(&v))]
                        })
                        .into_iter()
                        .map(|x| x[0])
                        .collect();
                    self.summaries += 1;
                    self.exit_seconds += t.elapsed().as_secs_f64();
                    self.relaxed.insert((o, u), p);
                }
                self.relaxed[&(o, u)].get(s).copied().unwrap_or(0.0)
            };
            if best.is_none_or(|(bp, _)| p > bp) {
                best = Some((p, o));
            }
        }
        best.map(|b| b.1)
    }

    /// The plan for inspection: the (task state, world state, option) the plan
    /// runs at the pairs it reaches from (u0, s0) with positive probability, and
    /// the plan's value from the start.
    pub fn plan_table(&mut self, u0: StateId, s0: usize) -> (f64, Vec<(StateId, usize, StateId)>) {
        let v = self.plan(u0, s0);
        let mut rows: Vec<(StateId, usize, StateId)> = self
            .reachable(u0, s0, false)
            .into_iter()
            .filter_map(|(u, s, row)| row.first().map(|r| (u, s, r.0)))
            .collect();
        rows.sort_unstable();
        (v, rows)
    }

    /// Runs one closed-loop episode of the task whose automaton state is `u0`
    /// (before the start label) in `env`, reset with `seed`, for at most
    /// `max_steps` steps: after every option ends the next is chosen from the
    /// state reached. `state` maps the environment to the model's state index.
    pub fn run<E: Env<Action = usize>>(
        &mut self,
        env: &mut E,
        seed: u64,
        u0: StateId,
        max_steps: u32,
        state: impl Fn(&E) -> usize,
    ) -> anyhow::Result<Episode> {
        let label = env.reset(seed);
        if let Some(e) = env.take_error() {
            return Err(e);
        }
        let cls = |l| self.automaton.class_of(l).map_or(NO_CLASS, |c| c as u32);
        let mut u = self.advance(u0, cls(label));
        let mut ep = Episode {
            outcome: Outcome::Timeout,
            steps: 0,
            reward: 0.0,
            options: 0,
        };
        let g = self.cfg.gamma;
        loop {
            match u {
                Automaton::TRUE => {
                    ep.outcome = Outcome::Satisfied;
                    ep.reward = if ep.steps == 0 {
                        1.0
                    } else {
                        g.powi(ep.steps as i32 - 1)
                    };
                    return Ok(ep);
                }
                Automaton::FALSE => {
                    ep.outcome = Outcome::Falsified;
                    return Ok(ep);
                }
                _ => {}
            }
            if ep.steps >= max_steps {
                return Ok(ep);
            }
            let Some(mut o) = self.choice(u, state(env)) else {
                return Ok(ep);
            };
            ep.options += 1;
            let mut k = 0;
            while ep.steps < max_steps && k < self.cfg.option_steps {
                let Some(m) = self.learned.get(o).copied().flatten() else {
                    break;
                };
                let a = self.greedy.action(m, state(env));
                let step = env.step(&a);
                if let Some(e) = env.take_error() {
                    return Err(e);
                }
                ep.steps += 1;
                k += 1;
                let c = cls(step.label);
                let u2 = self.advance(u, c);
                if u2 != u {
                    u = u2;
                    break;
                }
                o = self.advance(o, c);
                if Automaton::is_terminal(o) {
                    break;
                }
                if step.terminated || step.truncated {
                    return Ok(ep);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
