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
//! [`ComposeConfig::option_steps`] steps have passed. Its [`ExitModel`] is the
//! distribution over the ends — (next task state, world state) with probability,
//! `E[γ^k]` and `E[k]` — and the probability of running past the limit. In a
//! world that can be enumerated ([`Model`]) it is computed exactly, as the
//! absorbing Markov chain of the greedy policy: the distribution over
//! (world state, option state) is pushed forward step by step, and the mass that
//! leaves is collected. A deterministic world gives one trajectory; a slippery one
//! a distribution. Models are cached per (option, task state, world state), and an
//! automaton shared by many tasks shares them.
//!
//! # Planning
//! The planner builds the (task state × world state) pairs reachable from the
//! start through the exit models, and solves
//! `V(u, s) = max_o Σ_exits p · (γ^(k−1) if u' = true; γ^k V(u', s') otherwise)`
//! by value iteration: the expected discounted reward of the task as the paper's
//! score measures it (reward 1 on the step that satisfies it, discount γ per
//! step). With [`Rule::Safe`], an option is allowed at (u, s) only if its
//! probability of falsifying the task is at most [`ComposeConfig::tolerance`]
//! (0: never). Execution is closed loop ([`Composer::run`]): after every option
//! ends, the next is chosen from the state the agent is actually in, and a state
//! the plan did not reach is planned for when it is met.
//!
//! [`Rule::Relaxed`] is the relaxed matching of the transfer literature's option
//! compositions (LTL-Transfer), for comparison: an option is keyed by its own
//! self-loop and one exit edge, and may be used on a task edge whose guards
//! intersect those; edges no option matches are deleted, and at each task state
//! the matched option (on an edge that still leads to `true`) most likely to take
//! its edge from the current state is run. No values, no step costs and no check
//! of the option's other exits.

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
    /// Ends reached with a smaller probability than this by one option are not
    /// planned for ahead (they count 0 in the values: a lower bound), only when
    /// the agent actually reaches one. No effect in a deterministic world.
    /// [default: 1e-3]
    pub explore_min: f64,
}

impl Default for ComposeConfig {
    fn default() -> Self {
        ComposeConfig {
            gamma: 0.9,
            option_steps: 100,
            tolerance: 0.0,
            rule: Rule::Safe,
            explore_min: 1e-3,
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
        let i = *index.entry((next, state)).or_insert_with(|| {
            model.exits.push(Exit {
                next,
                state,
                prob: 0.0,
                discount: 0.0,
                steps: 0.0,
            });
            model.exits.len() - 1
        });
        let e = &mut model.exits[i];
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

/// One (task state, world state) pair of a plan.
#[derive(Clone, Debug)]
struct Node {
    u: StateId,
    s: usize,
    /// The allowed options and their exit models (indices into the model cache).
    options: Vec<(StateId, u32)>,
    value: f64,
    best: Option<StateId>,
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
    cfg: ComposeConfig,
    greedy: G,
    /// The options: the learned states.
    options: Vec<StateId>,
    /// Per task state: the options worth trying there (see [`Composer::candidates`]).
    candidates: HashMap<StateId, Vec<StateId>>,
    models: Vec<ExitModel>,
    model_index: HashMap<(StateId, StateId, usize), u32>,
    nodes: Vec<Node>,
    node_index: HashMap<(StateId, usize), u32>,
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
        let classes = (0..world.num_states())
            .map(|s| {
                automaton
                    .class_of(world.state_label(s))
                    .map_or(NO_CLASS, |c| c as u32)
            })
            .collect();
        let options = (0..automaton.num_states())
            .filter(|&q| !Automaton::is_terminal(q) && learned.get(q).copied().flatten().is_some())
            .collect();
        Composer {
            world,
            automaton,
            learned,
            classes,
            cfg,
            greedy,
            options,
            candidates: HashMap::new(),
            models: Vec::new(),
            model_index: HashMap::new(),
            nodes: Vec::new(),
            node_index: HashMap::new(),
            exit_seconds: 0.0,
            plan_seconds: 0.0,
        }
    }

    /// The number of exit models built so far.
    pub fn num_models(&self) -> usize {
        self.models.len()
    }

    /// The number of (task state, world state) pairs planned for so far.
    pub fn num_pairs(&self) -> usize {
        self.nodes.len()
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
        let a = self.automaton;
        let moving: Vec<usize> = (0..a.classes().len())
            .filter(|&c| {
                let v = a.next(u, c);
                v != u && v != Automaton::FALSE
            })
            .collect();
        let c: Vec<StateId> = self
            .options
            .iter()
            .copied()
            .filter(|&o| {
                moving.iter().any(|&c| a.next(o, c) != o)
                    && (0..a.classes().len()).all(|c| a.next(o, c) == o || a.next(u, c) != u)
            })
            .collect();
        self.candidates.insert(u, c.clone());
        c
    }

    /// The exit model of option `o` from world state `s` at task state `u`
    /// (cached).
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

    /// Adds the pairs reachable from (u, s) through allowed options, with their
    /// options' exit models.
    fn explore(&mut self, u: StateId, s: usize) {
        if Automaton::is_terminal(u) || self.node_index.contains_key(&(u, s)) {
            return;
        }
        let mut stack = vec![(u, s)];
        self.node_index.insert((u, s), self.nodes.len() as u32);
        self.nodes.push(Node {
            u,
            s,
            options: Vec::new(),
            value: 0.0,
            best: None,
        });
        while let Some((u, s)) = stack.pop() {
            let mut options = Vec::new();
            for o in self.candidates(u) {
                let i = self.model_id(o, u, s);
                let m = &self.models[i as usize];
                if m.aborted || (self.cfg.rule == Rule::Safe && m.falsify > self.cfg.tolerance) {
                    continue;
                }
                // An option that cannot end anywhere but where it began, or
                // only past the limit, is no use.
                if m.exits.iter().all(|e| e.next == u && e.state == s) {
                    continue;
                }
                options.push((o, i));
                for e in &self.models[i as usize].exits {
                    if e.prob >= self.cfg.explore_min.min(1.0)
                        && !Automaton::is_terminal(e.next)
                        && !self.node_index.contains_key(&(e.next, e.state))
                    {
                        self.node_index
                            .insert((e.next, e.state), self.nodes.len() as u32);
                        self.nodes.push(Node {
                            u: e.next,
                            s: e.state,
                            options: Vec::new(),
                            value: 0.0,
                            best: None,
                        });
                        stack.push((e.next, e.state));
                    }
                }
            }
            let n = self.node_index[&(u, s)] as usize;
            self.nodes[n].options = options;
        }
    }

    fn option_value(&self, i: u32) -> f64 {
        let g = self.cfg.gamma;
        self.models[i as usize]
            .exits
            .iter()
            .map(|e| match e.next {
                Automaton::TRUE => e.discount / g,
                Automaton::FALSE => 0.0,
                v => match self.node_index.get(&(v, e.state)) {
                    Some(&j) => e.discount * self.nodes[j as usize].value,
                    None => 0.0,
                },
            })
            .sum()
    }

    /// Value iteration over the pairs explored from index `first` on (Gauss–Seidel,
    /// until the largest change is below 1e-12). Pairs explored before are solved
    /// already, and never lead to later ones (every exit of a pair is explored with
    /// it).
    fn solve(&mut self, first: usize) {
        for _ in 0..100_000 {
            let mut change = 0f64;
            for n in (first..self.nodes.len()).rev() {
                let mut best = (0.0, None);
                for &(o, i) in &self.nodes[n].options {
                    let v = self.option_value(i);
                    if v > best.0 + 1e-15 {
                        best = (v, Some(o));
                    }
                }
                change = change.max((best.0 - self.nodes[n].value).abs());
                self.nodes[n].value = best.0;
                self.nodes[n].best = best.1;
            }
            if change < 1e-12 {
                break;
            }
        }
    }

    /// Plans from (u, s): explores and solves; returns the value of (u, s)
    /// (the expected discounted reward of the plan from there).
    pub fn plan(&mut self, u: StateId, s: usize) -> f64 {
        if u == Automaton::TRUE {
            return 1.0;
        }
        if u == Automaton::FALSE {
            return 0.0;
        }
        let first = self.nodes.len();
        self.explore(u, s);
        let t = Instant::now();
        if self.nodes.len() > first {
            self.solve(first);
        }
        self.plan_seconds += t.elapsed().as_secs_f64();
        self.nodes[self.node_index[&(u, s)] as usize].value
    }

    /// The option the plan runs at (u, s), planning first if needed.
    pub fn choice(&mut self, u: StateId, s: usize) -> Option<StateId> {
        match self.cfg.rule {
            Rule::Safe => {
                self.plan(u, s);
                self.node_index
                    .get(&(u, s))
                    .and_then(|&n| self.nodes[n as usize].best)
            }
            Rule::Relaxed => self.relaxed_choice(u, s),
        }
    }

    /// The task's edges (u → v, v not `false`, u ≠ v) reachable from `u0`, by class.
    fn edges(&self, u0: StateId) -> Vec<(StateId, StateId, Vec<usize>)> {
        let a = self.automaton;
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

    /// The task edges from `u0` on that no option realises: for [`Rule::Safe`],
    /// no explored pair has an allowed option that takes the edge with positive
    /// probability; for [`Rule::Relaxed`], no option matches it.
    pub fn missing_edges(&mut self, u0: StateId) -> Vec<(StateId, StateId)> {
        let edges = self.edges(u0);
        let mut out = Vec::new();
        for (u, v, guard) in edges {
            let realised = match self.cfg.rule {
                Rule::Safe => self.nodes.iter().any(|n| {
                    n.u == u
                        && n.options.iter().any(|&(_, i)| {
                            self.models[i as usize]
                                .exits
                                .iter()
                                .any(|e| e.next == v && e.prob > 0.0)
                        })
                }),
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
    /// take such an edge from `s` (by its exit model; ties: the first).
    fn relaxed_choice(&mut self, u: StateId, s: usize) -> Option<StateId> {
        let t = Instant::now();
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
            let p: f64 = self
                .model(o, u, s)
                .exits
                .iter()
                .filter(|e| targets.contains(&e.next))
                .map(|e| e.prob)
                .sum();
            if best.is_none_or(|(bp, _)| p > bp) {
                best = Some((p, o));
            }
        }
        self.plan_seconds += t.elapsed().as_secs_f64();
        best.map(|b| b.1)
    }

    /// The plan for inspection: per task state reachable from (u0, s0) in the
    /// explored pairs, the options the plan runs (with the world states), and the
    /// plan's value from the start.
    pub fn plan_table(&mut self, u0: StateId, s0: usize) -> (f64, Vec<(StateId, usize, StateId)>) {
        let v = self.plan(u0, s0);
        let rows = self
            .nodes
            .iter()
            .filter_map(|n| n.best.map(|o| (n.u, n.s, o)))
            .collect();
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
