//! The planner over exact exit models ([`Composer`]): value iteration over a new
//! task's automaton for every world state, the closed-loop run of its plan, and
//! the reports of the plan (its table, the task edges no option realises). See
//! the module doc of [`crate::compose`] for the equations and the rules.

use std::collections::HashMap;
use std::time::Instant;

use super::exit::{exit_model, Chain, ExitModel, OptionSummary};
use super::task::{candidate_options, components, task_edges};
use super::{advance, relaxed, ComposeConfig, Greedy, Rule, NO_CLASS};
use crate::env::{Env, Model};
use crate::ltl::{Automaton, StateId};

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

impl Episode {
    /// An episode before its first step: no step taken, no reward, and a
    /// timeout unless the task is decided.
    pub(super) fn start() -> Episode {
        Episode {
            outcome: Outcome::Timeout,
            steps: 0,
            reward: 0.0,
            options: 0,
        }
    }

    /// Whether the task, now in automaton state `u`, is decided: then the
    /// outcome and, when satisfied, the reward at discount `gamma` are set.
    pub(super) fn decided(&mut self, u: StateId, gamma: f64) -> bool {
        match u {
            Automaton::TRUE => {
                self.outcome = Outcome::Satisfied;
                self.reward = match self.steps {
                    0 => 1.0,
                    t => gamma.powi(t as i32 - 1),
                };
                true
            }
            Automaton::FALSE => {
                self.outcome = Outcome::Falsified;
                true
            }
            _ => false,
        }
    }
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
    /// Per (option, task state) once the task state is solved: the option's
    /// values, for interruption (its falsification probabilities are `falsify`'s).
    settled: HashMap<(StateId, StateId), Vec<f64>>,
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
            settled: HashMap::new(),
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
        advance(self.automaton, q, class)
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
        let c = candidate_options(self.automaton, &self.options, u, self.cfg.waypoints);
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
            .expected([1.0], self.cfg.option_steps, |_, _| [1.0])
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
        let w = chain.expected([1.0, g], self.cfg.option_steps, |v, t| {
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
    /// as strongly connected components, successors first.
    fn components(&self, u0: StateId) -> Vec<Vec<StateId>> {
        components(self.automaton, &|v| self.solved.contains_key(&v), u0)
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

    /// Whether, at world state `s` in task state `u`, the running option `o` is
    /// worth less than the plan's choice there (or may falsify the task), so that
    /// an interrupting run ([`ComposeConfig::interrupt`]) chooses again.
    fn worth_switching(&mut self, o: StateId, u: StateId, s: usize) -> bool {
        if self.cfg.rule != Rule::Safe {
            return false;
        }
        let best = self.plan(u, s);
        if !self.settled.contains_key(&(o, u)) {
            // `u` and the task states after it are solved: the option's values
            // there no longer change.
            let (_, value, _) = self.summary_inner(o, u);
            self.settled.insert((o, u), value);
        }
        self.falsify[&(o, u)][s] > self.cfg.tolerance || self.settled[&(o, u)][s] + 1e-12 < best
    }

    /// The task's edges (u → v, v not `false`, u ≠ v) reachable from `u0`, by class.
    fn edges(&self, u0: StateId) -> Vec<(StateId, StateId, Vec<usize>)> {
        task_edges(self.automaton, u0)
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
                        .expected([1.0], self.cfg.option_steps, |v, _| {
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
                    .any(|&o| relaxed::matches(self.automaton, o, u, &guard)),
            };
            if !realised {
                out.push((u, v));
            }
        }
        out
    }

    /// Whether the relaxed rule has a path of matched edges from `u0` to `true`.
    pub fn relaxed_has_path(&self, u0: StateId) -> bool {
        relaxed::has_path(self.automaton, &self.options, u0)
    }

    /// The relaxed rule's option at (u, s): among the options matching an edge
    /// from `u` into a state that still leads to `true`, the one most likely to
    /// take such an edge from `s` (ties: the first).
    fn relaxed_choice(&mut self, u: StateId, s: usize) -> Option<StateId> {
        let (automaton, options) = (self.automaton, self.options.clone());
        relaxed::choose(automaton, &options, u, |o, targets| {
            self.relaxed_take(o, u, s, targets)
        })
    }

    /// The probability that option `o`, run at (u, s), ends in one of the task
    /// states `targets`. It comes from one backward computation per (option, task
    /// state), for all world states (in a deterministic world: from the forward
    /// exit model of `s`).
    fn relaxed_take(&mut self, o: StateId, u: StateId, s: usize, targets: &[StateId]) -> f64 {
        // In a deterministic world the run from `s` is one path, cheaper
        // forward than for every start state.
        if self.deterministic {
            return self
                .model(o, u, s)
                .exits
                .iter()
                .filter(|e| targets.contains(&e.next))
                .map(|e| e.prob)
                .sum();
        }
        if !self.relaxed.contains_key(&(o, u)) {
            let t = Instant::now();
            let chain = self.chain(o, u);
            let p = chain
                .expected([1.0], self.cfg.option_steps, |v, _| {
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
        let mut ep = Episode::start();
        let g = self.cfg.gamma;
        loop {
            if ep.decided(u, g) {
                return Ok(ep);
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
                if self.cfg.interrupt && self.worth_switching(o, u, state(env)) {
                    break;
                }
            }
        }
    }
}
