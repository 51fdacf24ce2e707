//! Exit models estimated from rollouts, for environments that cannot be
//! enumerated (a Python environment): the planner of [`super::Composer`] needs
//! every world state and its successors; here the only access to the world is a
//! copy of it in its current state ([`Snapshot`]).
//!
//! # What is estimated, and how
//! For a task state `u`, a sampled world state `s` and an option `o`, the exit
//! model ([`ExitModel`]) is estimated from [`RolloutConfig::rollouts`] runs of the
//! option, each in its own copy of `s` (its randomness reseeded per run): a run
//! follows the greedy policy of the option's members and ends as in the exact
//! model — when the task leaves `u`, when the option's own formula becomes true
//! or false (or reaches a sub-task no member learned), or after
//! [`ComposeConfig::option_steps`] steps; a run the environment terminates or
//! truncates first ends nowhere (counted with the runs past the limit; a state
//! the environment ended in on the step that ended the option is kept, but no
//! option is planned from it). Each end's probability is the fraction of runs
//! that end there, its `E[γ^k]` and `E[k]` the means over those runs (summed
//! into [`Exit::discount`] and [`Exit::steps`] weighted by 1/N), and the
//! falsification probability the fraction of runs that make the task false.
//!
//! Ends are *states*: two runs end in the same state when the environment reports
//! the same dense state index, label and features there (the planner cannot tell
//! them apart in any other way); the first copy that reached a state stands for
//! it, and later rollouts from that state start from copies of it. Models are
//! cached per (option, task state, sampled state) for the planner's life.
//!
//! # Planning
//! At every decision the planner starts from the state the agent is actually in,
//! builds the (task state, sampled state) pairs reachable through allowed options
//! up to [`RolloutConfig::depth`] options ahead (the pairs at that depth are
//! leaves, valued 0: the values are lower bounds where a task needs more
//! options), and solves the same equation as the exact planner by value
//! iteration. An option is allowed only if its estimated falsification
//! probability is at most [`ComposeConfig::tolerance`] (0: no run falsified the
//! task); with N runs, a falsification of probability p goes unseen with
//! probability (1 − p)^N. Only the safe rule is planned for here.
//!
//! [`Exit::discount`]: super::Exit::discount
//! [`Exit::steps`]: super::Exit::steps

use std::collections::HashMap;
use std::time::Instant;

use anyhow::Result;

use super::{candidate_options, task_edges, ComposeConfig, Episode, ExitModel, NO_CLASS};
use crate::algo::flat::member_subtask;
use crate::algo::{Agent, Mode};
use crate::env::zones::ZonesWorld;
use crate::env::Env;
use crate::learn::Obs;
use crate::ltl::{Automaton, StateId};

/// An environment that can be copied in its current state, of any action type
/// (a discrete world, or the zones world's velocity commands).
pub trait Snapshot: Env + Sized {
    /// A copy in the current state (the episode under way, its label, state index
    /// and features), whose randomness is reseeded from `seed`, so that rollouts
    /// from one state differ in a random world and repeat for the same seeds.
    fn snapshot(&self, seed: u64) -> Result<Self>;
}

/// The zones world is deterministic (no random generator), so a copy is the
/// world in its state, whatever the seed: one rollout is the exit.
impl Snapshot for ZonesWorld {
    fn snapshot(&self, _seed: u64) -> Result<Self> {
        Ok(self.fork())
    }
}

/// The greedy action of a learned member at an environment's current state.
pub trait EnvGreedy<E: Env> {
    /// The greedy action of `member` in `env`'s current state (a SAC member's:
    /// the actor's mean).
    fn action(&mut self, member: usize, env: &E) -> E::Action;
}

/// The greedy policies of an LPOPL agent's members, read from the environment's
/// current observation; `A` the action type (`usize` for the discrete learners,
/// a vector for SAC).
pub struct AgentActs<'a, A = usize> {
    /// The agent.
    pub agent: &'a mut dyn Agent<A>,
    features: Vec<f32>,
}

impl<'a, A> AgentActs<'a, A> {
    /// The greedy policies of `agent`'s members.
    pub fn new(agent: &'a mut dyn Agent<A>) -> Self {
        AgentActs {
            agent,
            features: Vec::new(),
        }
    }
}

impl<E: Env> EnvGreedy<E> for AgentActs<'_, E::Action> {
    fn action(&mut self, member: usize, env: &E) -> E::Action {
        let want = self.agent.needs_features();
        if want {
            self.features.resize(env.num_features(), 0.0);
            env.features(&mut self.features);
        }
        let obs = Obs {
            state: env.state_index(),
            label: env.label(),
            features: if want { &self.features } else { &[] },
        };
        let mut action = E::Action::default();
        self.agent
            .act(0, member_subtask(member), &obs, Mode::Test, &mut action);
        action
    }
}

/// Settings of the rollout estimates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RolloutConfig {
    /// Runs per exit model (N); 1 in a deterministic world with deterministic
    /// policies, where one run is the exit. [default: 20]
    pub rollouts: u32,
    /// Options planned ahead from the current state. [default: 4]
    pub depth: u32,
    /// The seed of the rollouts' randomness. [default: 0]
    pub seed: u64,
    /// What a pair at the planning depth is worth: 0, or (`n > 0`) the value of
    /// satisfying the task after `n` steps for each task edge still between it
    /// and `true`, `γ^(n·d − 1)` with `d` the fewest edges (not through `false`)
    /// from its task state to `true`, so that a plan that progresses the task is
    /// preferred where the task needs more options than the depth. [default: 0]
    pub leaf_steps: u32,
    /// In [`RolloutPlanner::run`], the steps after which a running option is
    /// interrupted and the planner chooses again from the state reached (0:
    /// only when the option ends). [default: 0]
    pub interrupt_every: u32,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        RolloutConfig {
            rollouts: 20,
            depth: 4,
            seed: 0,
            leaf_steps: 0,
            interrupt_every: 0,
        }
    }
}

/// Per automaton state, the fewest edges from it to `true` that avoid `false`
/// (`u32::MAX`: none).
fn edges_to_true(automaton: &Automaton) -> Vec<u32> {
    let n = automaton.num_states();
    let mut d = vec![u32::MAX; n];
    d[Automaton::TRUE] = 0;
    // Bellman–Ford over the (small) automaton: at most n rounds.
    for _ in 0..n {
        let mut changed = false;
        for q in 0..n {
            if Automaton::is_terminal(q) {
                continue;
            }
            for c in 0..automaton.classes().len() {
                let v = automaton.next(q, c);
                if v != q && v != Automaton::FALSE && d[v] != u32::MAX && d[v] + 1 < d[q] {
                    d[q] = d[v] + 1;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// What tells two sampled states apart: dense state index, label bits and a hash
/// of the features' bits.
type Key = (usize, u64, u64);

fn key_of<E: Env>(env: &E, buf: &mut Vec<f32>) -> Key {
    buf.resize(env.num_features(), 0.0);
    env.features(buf);
    // FNV-1a over the features' bit patterns.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in buf.iter() {
        for b in x.to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    (env.state_index(), env.label().0, h)
}

/// SplitMix64: the seed of one rollout from the planner's seed and counters.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// One (task state, sampled state) pair of a plan.
#[derive(Clone, Debug)]
struct Node {
    u: StateId,
    s: usize,
    depth: u32,
    options: Vec<(StateId, u32)>,
    value: f64,
    best: Option<StateId>,
    /// At the planning depth: not expanded, worth [`RolloutConfig::leaf_steps`]'s
    /// value.
    leaf: bool,
}

/// One pair of a plan, for inspection ([`RolloutPlanner::table`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PlanRow {
    /// The task state.
    pub u: StateId,
    /// The sampled state.
    pub s: usize,
    /// Options ahead of the current state.
    pub depth: u32,
    /// The allowed options, in the order tried.
    pub allowed: Vec<StateId>,
    /// The option the plan runs (None: no allowed option, or a leaf).
    pub best: Option<StateId>,
    /// The planned value from here.
    pub value: f64,
}

/// Options with exit models estimated from rollouts, and a depth-bounded
/// planner over them (see the module doc).
pub struct RolloutPlanner<E: Snapshot> {
    automaton: Automaton,
    learned: Vec<Option<usize>>,
    cfg: ComposeConfig,
    rcfg: RolloutConfig,
    options: Vec<StateId>,
    /// The sampled states: one copy of the environment each, and whether the
    /// environment had ended there.
    states: Vec<(E, bool)>,
    state_index: HashMap<Key, usize>,
    models: Vec<ExitModel>,
    model_index: HashMap<(StateId, StateId, usize), u32>,
    nodes: Vec<Node>,
    node_index: HashMap<(StateId, usize), u32>,
    /// Per automaton state, the fewest edges to `true` ([`edges_to_true`]).
    to_true: Vec<u32>,
    buf: Vec<f32>,
    /// Rollouts run so far.
    pub rollouts_run: u64,
    /// Seconds spent in rollouts.
    pub exit_seconds: f64,
    /// Seconds spent in value iteration.
    pub plan_seconds: f64,
}

impl<E: Snapshot> RolloutPlanner<E> {
    /// A planner over `automaton` (shared by the old sub-tasks and the new
    /// tasks), where state `q` is learned by member `learned[q]`.
    pub fn new(
        automaton: Automaton,
        learned: Vec<Option<usize>>,
        cfg: ComposeConfig,
        rcfg: RolloutConfig,
    ) -> Self {
        let options = (0..automaton.num_states())
            .filter(|&q| !Automaton::is_terminal(q) && learned.get(q).copied().flatten().is_some())
            .collect();
        let to_true = edges_to_true(&automaton);
        RolloutPlanner {
            automaton,
            learned,
            to_true,
            cfg,
            rcfg,
            options,
            states: Vec::new(),
            state_index: HashMap::new(),
            models: Vec::new(),
            model_index: HashMap::new(),
            nodes: Vec::new(),
            node_index: HashMap::new(),
            buf: Vec::new(),
            rollouts_run: 0,
            exit_seconds: 0.0,
            plan_seconds: 0.0,
        }
    }

    /// The settings of the rollouts.
    pub fn rollout_config(&self) -> RolloutConfig {
        self.rcfg
    }

    /// The number of exit models estimated so far.
    pub fn num_models(&self) -> usize {
        self.models.len()
    }

    /// The number of sampled states so far.
    pub fn num_states(&self) -> usize {
        self.states.len()
    }

    /// The automaton.
    pub fn automaton(&self) -> &Automaton {
        &self.automaton
    }

    /// Per automaton state, the member that learned it.
    pub fn learned(&self) -> &[Option<usize>] {
        &self.learned
    }

    fn advance(&self, q: StateId, class: u32) -> StateId {
        if class == NO_CLASS {
            Automaton::FALSE
        } else {
            self.automaton.next(q, class as usize)
        }
    }

    fn class(&self, env: &E) -> u32 {
        self.automaton
            .class_of(env.label())
            .map_or(NO_CLASS, |c| c as u32)
    }

    /// The sampled state that `env`'s current state is (a copy of it is kept when
    /// it is new).
    pub fn state_of(&mut self, env: &E) -> Result<usize> {
        let k = key_of(env, &mut self.buf);
        if let Some(&s) = self.state_index.get(&k) {
            return Ok(s);
        }
        let copy = env.snapshot(mix(self.rcfg.seed ^ mix(self.states.len() as u64)))?;
        Ok(self.keep(k, copy, false))
    }

    fn keep(&mut self, k: Key, env: E, ended: bool) -> usize {
        *self.state_index.entry(k).or_insert_with(|| {
            self.states.push((env, ended));
            self.states.len() - 1
        })
    }

    /// The exit model of option `o` from sampled state `s` at task state `u`
    /// (estimated once, then cached).
    pub fn model(
        &mut self,
        greedy: &mut impl EnvGreedy<E>,
        o: StateId,
        u: StateId,
        s: usize,
    ) -> Result<&ExitModel> {
        let i = self.model_id(greedy, o, u, s)?;
        Ok(&self.models[i as usize])
    }

    fn model_id(
        &mut self,
        greedy: &mut impl EnvGreedy<E>,
        o: StateId,
        u: StateId,
        s: usize,
    ) -> Result<u32> {
        if let Some(&i) = self.model_index.get(&(o, u, s)) {
            return Ok(i);
        }
        let t = Instant::now();
        let m = self.estimate(greedy, o, u, s);
        self.exit_seconds += t.elapsed().as_secs_f64();
        let m = m?;
        let i = self.models.len() as u32;
        self.models.push(m);
        self.model_index.insert((o, u, s), i);
        Ok(i)
    }

    fn estimate(
        &mut self,
        greedy: &mut impl EnvGreedy<E>,
        o0: StateId,
        u: StateId,
        s: usize,
    ) -> Result<ExitModel> {
        let n = self.rcfg.rollouts.max(1);
        // Sums over the runs, divided by N at the end (so that a probability
        // every run agrees on is exactly 1).
        let w = 1.0;
        let g = self.cfg.gamma;
        let limit = self.cfg.option_steps;
        let model_no = self.models.len() as u64;
        let mut model = ExitModel::default();
        let mut index: HashMap<(StateId, usize), usize> = HashMap::new();
        for r in 0..n {
            let seed = mix(self.rcfg.seed ^ mix(model_no ^ mix(u64::from(r))));
            let mut env = self.states[s].0.snapshot(seed)?;
            self.rollouts_run += 1;
            let mut o = o0;
            let mut k = 0u32;
            // The end (None: past the limit, or the environment ended first), and
            // whether the environment ended there.
            let (end, ended) = loop {
                if k >= limit {
                    break (None, false);
                }
                let Some(m) = self.learned.get(o).copied().flatten() else {
                    break (Some(u), false);
                };
                let a = greedy.action(m, &env);
                let step = env.step(&a);
                if let Some(e) = env.take_error() {
                    return Err(e);
                }
                k += 1;
                let over = step.terminated || step.truncated;
                let c = self.class(&env);
                let u2 = self.advance(u, c);
                if u2 != u {
                    break (Some(u2), over);
                }
                let o2 = self.advance(o, c);
                if Automaton::is_terminal(o2) || self.learned.get(o2).copied().flatten().is_none() {
                    break (Some(u), over);
                }
                if over {
                    break (None, true);
                }
                o = o2;
            };
            let Some(next) = end else {
                model.timeout += w;
                continue;
            };
            let state = if Automaton::is_terminal(next) {
                usize::MAX
            } else {
                let key = key_of(&env, &mut self.buf);
                let ended = ended || env.is_dead_end();
                self.keep(key, env, ended)
            };
            let e = model.end(&mut index, next, state);
            e.prob += w;
            e.discount += g.powi(k as i32);
            e.steps += f64::from(k);
            if next == Automaton::FALSE {
                model.falsify += w;
            }
        }
        let n = f64::from(n);
        for e in &mut model.exits {
            e.prob /= n;
            e.discount /= n;
            e.steps /= n;
        }
        model.timeout /= n;
        model.falsify /= n;
        Ok(model)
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

    /// The value of a pair at the planning depth at task state `u`
    /// ([`RolloutConfig::leaf_steps`]).
    fn leaf_value(&self, u: StateId) -> f64 {
        let (n, d) = (self.rcfg.leaf_steps, self.to_true[u]);
        if n == 0 || d == u32::MAX {
            return 0.0;
        }
        let k = i32::try_from(u64::from(n) * u64::from(d)).unwrap_or(i32::MAX);
        self.cfg.gamma.powi(k - 1)
    }

    /// Plans from (u, s), `s` a sampled state ([`RolloutPlanner::state_of`]):
    /// the pairs up to [`RolloutConfig::depth`] options ahead, their exit models
    /// (estimated where not cached) and their values; returns the value of
    /// (u, s). With [`ComposeConfig::waypoints`], the options that end at a
    /// waypoint are tried only where the others give no plan: each spends one
    /// option of the lookahead without progressing the task, so among plans that
    /// progress they would crowd the depth out.
    pub fn plan(&mut self, greedy: &mut impl EnvGreedy<E>, u: StateId, s: usize) -> Result<f64> {
        let v = self.plan_tree(greedy, u, s, false)?;
        if v > 0.0 || !self.cfg.waypoints {
            return Ok(v);
        }
        self.plan_tree(greedy, u, s, true)
    }

    /// [`RolloutPlanner::plan`] with or without the waypoint options.
    fn plan_tree(
        &mut self,
        greedy: &mut impl EnvGreedy<E>,
        u: StateId,
        s: usize,
        waypoints: bool,
    ) -> Result<f64> {
        if u == Automaton::TRUE {
            return Ok(1.0);
        }
        if u == Automaton::FALSE {
            return Ok(0.0);
        }
        self.nodes.clear();
        self.node_index.clear();
        self.node_index.insert((u, s), 0);
        self.nodes.push(Node {
            u,
            s,
            depth: 0,
            options: Vec::new(),
            value: 0.0,
            best: None,
            leaf: false,
        });
        let mut n = 0;
        while n < self.nodes.len() {
            let (u, s, depth) = (self.nodes[n].u, self.nodes[n].s, self.nodes[n].depth);
            if self.states[s].1 {
                n += 1;
                continue;
            }
            if depth >= self.rcfg.depth {
                let leaf = self.leaf_value(u);
                let node = &mut self.nodes[n];
                (node.leaf, node.value) = (true, leaf);
                n += 1;
                continue;
            }
            let mut options = Vec::new();
            for o in candidate_options(&self.automaton, &self.options, u, waypoints) {
                let i = self.model_id(greedy, o, u, s)?;
                let m = &self.models[i as usize];
                if m.falsify > self.cfg.tolerance {
                    continue;
                }
                if m.exits.iter().all(|e| e.next == u && e.state == s) {
                    continue;
                }
                options.push((o, i));
                for e in &self.models[i as usize].exits {
                    if !Automaton::is_terminal(e.next)
                        && !self.node_index.contains_key(&(e.next, e.state))
                    {
                        self.node_index
                            .insert((e.next, e.state), self.nodes.len() as u32);
                        self.nodes.push(Node {
                            u: e.next,
                            s: e.state,
                            depth: depth + 1,
                            options: Vec::new(),
                            value: 0.0,
                            best: None,
                            leaf: false,
                        });
                    }
                }
            }
            self.nodes[n].options = options;
            n += 1;
        }
        let t = Instant::now();
        for _ in 0..100_000 {
            let mut change = 0f64;
            for n in (0..self.nodes.len()).rev() {
                if self.nodes[n].leaf {
                    continue;
                }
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
        self.plan_seconds += t.elapsed().as_secs_f64();
        Ok(self.nodes[0].value)
    }

    /// The option the plan from (u, s) runs first (it plans anew).
    pub fn choice(
        &mut self,
        greedy: &mut impl EnvGreedy<E>,
        u: StateId,
        s: usize,
    ) -> Result<Option<StateId>> {
        self.plan(greedy, u, s)?;
        Ok(self.nodes.first().and_then(|n| n.best))
    }

    /// Runs one closed-loop episode of the task whose automaton state is `q0`
    /// (before the start label) in `env`, reset with `seed`, for at most
    /// `max_steps` steps: at every decision the plan from the state the agent is
    /// in ([`RolloutPlanner::choice`]) picks the option, which runs until it
    /// would end in a rollout (the task leaves its state, its own formula ends,
    /// [`ComposeConfig::option_steps`]), or, with
    /// [`RolloutConfig::interrupt_every`], until that many steps have passed.
    /// The episode ends when the task is decided, the steps run out, the
    /// environment ends it, or no allowed option is left. `on_step` sees the
    /// environment after every step.
    pub fn run(
        &mut self,
        greedy: &mut impl EnvGreedy<E>,
        env: &mut E,
        seed: u64,
        q0: StateId,
        max_steps: u32,
        mut on_step: impl FnMut(&E),
    ) -> Result<Episode> {
        env.reset(seed);
        if let Some(e) = env.take_error() {
            return Err(e);
        }
        let mut u = self.advance(q0, self.class(env));
        let mut ep = Episode::start();
        let g = self.cfg.gamma;
        let every = self.rcfg.interrupt_every;
        let mut ended = false;
        loop {
            if ep.decided(u, g) {
                return Ok(ep);
            }
            if ended || ep.steps >= max_steps {
                return Ok(ep);
            }
            let s = self.state_of(env)?;
            let Some(mut o) = self.choice(greedy, u, s)? else {
                return Ok(ep);
            };
            ep.options += 1;
            let mut k = 0;
            while ep.steps < max_steps && k < self.cfg.option_steps {
                let Some(m) = self.learned.get(o).copied().flatten() else {
                    break;
                };
                let a = greedy.action(m, env);
                let step = env.step(&a);
                if let Some(e) = env.take_error() {
                    return Err(e);
                }
                on_step(env);
                ep.steps += 1;
                k += 1;
                ended = step.terminated || step.truncated;
                let c = self.class(env);
                let u2 = self.advance(u, c);
                if u2 != u {
                    u = u2;
                    break;
                }
                o = self.advance(o, c);
                if ended || Automaton::is_terminal(o) {
                    break;
                }
                if every > 0 && k % every == 0 {
                    break;
                }
            }
        }
    }

    /// The exit model of option `o` from sampled state `s` at task state `u`, if
    /// it was estimated.
    pub fn cached(&self, o: StateId, u: StateId, s: usize) -> Option<&ExitModel> {
        self.model_index
            .get(&(o, u, s))
            .map(|&i| &self.models[i as usize])
    }

    /// The pairs of the last plan, the current state first.
    pub fn table(&self) -> Vec<PlanRow> {
        self.nodes
            .iter()
            .map(|n| PlanRow {
                u: n.u,
                s: n.s,
                depth: n.depth,
                allowed: n.options.iter().map(|o| o.0).collect(),
                best: n.best,
                value: n.value,
            })
            .collect()
    }

    /// The task edges from `u0` on that no allowed option of the last plan takes
    /// in any rollout.
    pub fn missing_edges(&self, u0: StateId) -> Vec<(StateId, StateId)> {
        task_edges(&self.automaton, u0)
            .into_iter()
            .filter(|&(u, v, _)| {
                !self.nodes.iter().any(|n| {
                    n.u == u
                        && n.options.iter().any(|&(_, i)| {
                            self.models[i as usize]
                                .exits
                                .iter()
                                .any(|e| e.next == v && e.prob > 0.0)
                        })
                })
            })
            .map(|(u, v, _)| (u, v))
            .collect()
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod zones_tests;
