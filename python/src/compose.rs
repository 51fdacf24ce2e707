//! Zero-shot composition from Python (`model.predict` on a formula the model has
//! not learned, and `model.plan`): the model's sub-tasks as options, with exact
//! exit models on the craft world (`lpopl.CraftEnv`, enumerated as the CLI's
//! `lpopl eval --tasks` does) and exit models estimated from rollouts in copies of
//! any other environment (`lpopl::compose::rollout`).
//!
//! A composition is built per formula (the model's sub-tasks and that formula in
//! one automaton) and kept: the formulas the task progresses to are states of it,
//! so a progressed formula finds its composition again. Execution is closed loop:
//! the option chosen at a (task state, world state) runs until the task leaves the
//! state, its own formula ends or the step limit passes; then the next is chosen
//! from where the agent is.
//!
//! The actions are the model's: discrete ones (the Q-functions' greedy actions),
//! or a box (SAC, each option's policy its actor's mean); exact exit models are
//! the craft world's, for discrete actions only ([`ComposeAction`]).

use std::collections::HashMap;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFrozenSet, PyList};

use lpopl::algo::flat::member_subtask;
use lpopl::algo::{Agent, Mode};
use lpopl::compose::rollout::{AgentActs, RolloutConfig, RolloutPlanner, Snapshot};
use lpopl::compose::{ComposeConfig, Composer, Greedy, Rule};
use lpopl::env::craft::CraftWorld;
use lpopl::env::Env;
use lpopl::experiment::transfer::Matching;
use lpopl::learn::Obs;
use lpopl::ltl::{Automaton, Label, StateId};

/// The actions of a model that composes: exact exit models (the craft world's)
/// need discrete ones; rollouts take any.
pub(crate) trait ComposeAction: Sized {
    /// Whether the actions are discrete (the craft world's kind).
    const DISCRETE: bool;
    /// `agent` as a learner of discrete actions (None for a box).
    fn discrete_agent(agent: &mut dyn Agent<Self>) -> Option<&mut dyn Agent>;
    /// The action as a discrete one (None for a box).
    fn index(&self) -> Option<usize>;
}

impl ComposeAction for usize {
    const DISCRETE: bool = true;
    fn discrete_agent(agent: &mut dyn Agent<usize>) -> Option<&mut dyn Agent> {
        Some(agent)
    }
    fn index(&self) -> Option<usize> {
        Some(*self)
    }
}

impl ComposeAction for Vec<f32> {
    const DISCRETE: bool = false;
    fn discrete_agent(_: &mut dyn Agent<Vec<f32>>) -> Option<&mut dyn Agent> {
        None
    }
    fn index(&self) -> Option<usize> {
        None
    }
}

/// Where a composition's exit models come from (`E`: the environment copied for
/// rollouts, the model's `PyEnv`).
pub(crate) enum Source<E: Snapshot> {
    /// Exact, on the craft world.
    Exact(Box<Exact>),
    /// Estimated from rollouts.
    Rollout(Box<RolloutPlanner<E>>),
}

/// The exact source: the craft world, and what is cached between decisions.
pub(crate) struct Exact {
    pub(crate) world: CraftWorld,
    /// The plan's choice per (task state, world state), for the pairs planned.
    choices: HashMap<(StateId, usize), Option<StateId>>,
    /// Per world state: the adapter's features, state index and label bits.
    obs: HashMap<usize, (Vec<f32>, usize, u64)>,
    /// Per (member, world state): the greedy action.
    actions: HashMap<(usize, usize), usize>,
}

impl Exact {
    pub(crate) fn new(world: CraftWorld) -> Self {
        Exact {
            world,
            choices: HashMap::new(),
            obs: HashMap::new(),
            actions: HashMap::new(),
        }
    }
}

/// One composition: the matching of the model's sub-tasks with a formula.
pub(crate) struct Composition<E: Snapshot> {
    pub(crate) matching: Matching,
    pub(crate) source: Source<E>,
    /// The labels the matching is over (None: every label of the
    /// propositions): the craft world's, or those the environment says its
    /// states can have.
    pub(crate) labels: Option<Vec<Label>>,
}

/// The option under way in `predict`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Running {
    pub(crate) comp: usize,
    pub(crate) u: StateId,
    pub(crate) o: StateId,
    pub(crate) k: u32,
    /// On the craft world: the world state and the (discrete) action of the last
    /// call.
    pub(crate) last: Option<(usize, usize)>,
}

/// The greedy actions of the model's members at craft world states, read through
/// the adapter (the observation and info `CraftEnv` gives at that state: the
/// features, `info["labels"]` and `info["state"]`), so that the action is the one
/// `predict` gives there.
struct ExactGreedy<'a> {
    agent: &'a mut dyn Agent,
    scratch: CraftWorld,
    adapter: &'a Py<PyAny>,
    obs: &'a mut HashMap<usize, (Vec<f32>, usize, u64)>,
    actions: &'a mut HashMap<(usize, usize), usize>,
    error: Option<PyErr>,
}

impl ExactGreedy<'_> {
    fn observe(&mut self, s: usize) -> PyResult<(Vec<f32>, usize, u64)> {
        if let Some(o) = self.obs.get(&s) {
            return Ok(o.clone());
        }
        self.scratch.set_state(s);
        let mut features = vec![0.0; self.scratch.num_features()];
        self.scratch.features(&mut features);
        let v = self.scratch.vocab().clone();
        let names: Vec<&str> = self.scratch.label().props().map(|p| v.name(p)).collect();
        let o = Python::attach(|py| -> PyResult<(Vec<f32>, usize, u64)> {
            let obs = PyArray1::from_slice(py, &features);
            let info = PyDict::new(py);
            info.set_item("labels", PyFrozenSet::new(py, &names)?)?;
            info.set_item("state", s)?;
            let a = self.adapter.bind(py);
            let f: Option<PyReadonlyArray1<'_, f32>> =
                a.call_method1("features", (&obs,))?.extract()?;
            let f = f.map_or_else(Vec::new, |x| x.as_array().iter().copied().collect());
            let i: usize = a.call_method1("index", (&obs, &info))?.extract()?;
            let b: u64 = a.call_method1("bits", (&obs, &info))?.extract()?;
            Ok((f, i, b))
        })?;
        self.obs.insert(s, o.clone());
        Ok(o)
    }
}

impl Greedy for ExactGreedy<'_> {
    fn action(&mut self, member: usize, s: usize) -> usize {
        if let Some(&a) = self.actions.get(&(member, s)) {
            return a;
        }
        if self.error.is_some() {
            return 0;
        }
        let (f, state, bits) = match self.observe(s) {
            Ok(o) => o,
            Err(e) => {
                self.error = Some(e);
                return 0;
            }
        };
        let obs = Obs {
            state,
            label: Label(bits),
            features: &f,
        };
        let mut a = 0;
        self.agent
            .act(0, member_subtask(member), &obs, Mode::Test, &mut a);
        self.actions.insert((member, s), a);
        a
    }
}

/// Settings of a composition from the model's.
pub(crate) fn compose_config(gamma: f64, test_steps: u64) -> ComposeConfig {
    ComposeConfig {
        gamma,
        option_steps: test_steps.min(u64::from(u32::MAX)) as u32,
        tolerance: 0.0,
        rule: Rule::Safe,
        interrupt: false,
        waypoints: false,
    }
}

/// The rollout settings of a composition.
pub(crate) fn rollout_config(rollouts: u32, depth: u32, seed: u64) -> RolloutConfig {
    RolloutConfig {
        rollouts,
        depth,
        seed,
        ..RolloutConfig::default()
    }
}

/// A composer over the exact source (built per planning call: it borrows the
/// world and the matching; the choices it makes are kept in `ex`).
fn with_composer<T>(
    ex: &mut Exact,
    matching: &Matching,
    agent: &mut dyn Agent,
    adapter: &Py<PyAny>,
    cfg: ComposeConfig,
    f: impl FnOnce(&mut Composer<'_, CraftWorld, ExactGreedy<'_>>) -> T,
) -> PyResult<T> {
    let greedy = ExactGreedy {
        agent,
        scratch: ex.world.clone(),
        adapter,
        obs: &mut ex.obs,
        actions: &mut ex.actions,
        error: None,
    };
    let mut c = Composer::new(
        &ex.world,
        &matching.automaton,
        &matching.learned,
        greedy,
        cfg,
    );
    let out = f(&mut c);
    if let Some(e) = c.greedy_mut().error.take() {
        return Err(e);
    }
    Ok(out)
}

/// The option the plan runs at (u, s), from the exact source.
pub(crate) fn exact_choice(
    ex: &mut Exact,
    matching: &Matching,
    agent: &mut dyn Agent,
    adapter: &Py<PyAny>,
    cfg: ComposeConfig,
    u: StateId,
    s: usize,
) -> PyResult<Option<StateId>> {
    if let Some(&c) = ex.choices.get(&(u, s)) {
        return Ok(c);
    }
    let rows = with_composer(ex, matching, agent, adapter, cfg, |c| c.plan_table(u, s).1)?;
    for (u2, s2, o) in rows {
        ex.choices.entry((u2, s2)).or_insert(Some(o));
    }
    Ok(*ex.choices.entry((u, s)).or_insert(None))
}

/// The option the plan runs at (u, s), from rollouts; `s` a sampled state.
pub(crate) fn rollout_choice<E: Snapshot>(
    planner: &mut RolloutPlanner<E>,
    agent: &mut dyn Agent<E::Action>,
    u: StateId,
    s: usize,
) -> anyhow::Result<Option<StateId>> {
    planner.choice(&mut AgentActs::new(agent), u, s)
}

/// What `model.plan` shows for one task state.
struct StateRow {
    u: StateId,
    allowed: Vec<StateId>,
    chosen: Vec<StateId>,
    value: f64,
}

fn add_row(
    rows: &mut Vec<StateRow>,
    u: StateId,
    allowed: &[StateId],
    chosen: Option<StateId>,
    value: f64,
) {
    let i = match rows.iter().position(|r| r.u == u) {
        Some(i) => i,
        None => {
            rows.push(StateRow {
                u,
                allowed: Vec::new(),
                chosen: Vec::new(),
                value,
            });
            rows.len() - 1
        }
    };
    let r = &mut rows[i];
    for &o in allowed {
        if !r.allowed.contains(&o) {
            r.allowed.push(o);
        }
    }
    if let Some(o) = chosen {
        if !r.chosen.contains(&o) {
            r.chosen.push(o);
        }
    }
}

/// The plan from (u0, s0): its value, the rows of the task states it passes
/// through (following the chosen options' ends), and the missing edges when the
/// value is 0.
pub(crate) struct PlanView {
    pub(crate) value: f64,
    rows: Vec<StateRow>,
    missing: Vec<(StateId, StateId)>,
}

pub(crate) fn exact_plan(
    ex: &mut Exact,
    matching: &Matching,
    agent: &mut dyn Agent,
    adapter: &Py<PyAny>,
    cfg: ComposeConfig,
    u0: StateId,
    s0: usize,
) -> PyResult<PlanView> {
    let view = with_composer(ex, matching, agent, adapter, cfg, |c| {
        let value = c.plan(u0, s0);
        let mut rows = Vec::new();
        let mut seen = vec![(u0, s0)];
        let mut todo = vec![(u0, s0)];
        let mut choices = Vec::new();
        while let Some((u, s)) = todo.pop() {
            let v = c.plan(u, s);
            let chosen = c.choice(u, s);
            choices.push((u, s, chosen));
            add_row(
                &mut rows,
                u,
                &c.allowed(u, s).unwrap_or_default(),
                chosen,
                v,
            );
            let Some(o) = chosen else { continue };
            let exits = c.model(o, u, s).exits.clone();
            for e in exits {
                if e.prob > 0.0
                    && !Automaton::is_terminal(e.next)
                    && !seen.contains(&(e.next, e.state))
                {
                    seen.push((e.next, e.state));
                    todo.push((e.next, e.state));
                }
            }
        }
        let missing = if value > 0.0 {
            Vec::new()
        } else {
            c.missing_edges(u0, s0)
        };
        (
            PlanView {
                value,
                rows,
                missing,
            },
            choices,
        )
    })?;
    for (u, s, o) in view.1 {
        ex.choices.entry((u, s)).or_insert(o);
    }
    Ok(view.0)
}

pub(crate) fn rollout_plan<E: Snapshot>(
    planner: &mut RolloutPlanner<E>,
    agent: &mut dyn Agent<E::Action>,
    u0: StateId,
    s0: usize,
) -> anyhow::Result<PlanView> {
    let value = planner.plan(&mut AgentActs::new(agent), u0, s0)?;
    let table = planner.table();
    let by: HashMap<(StateId, usize), usize> = table
        .iter()
        .enumerate()
        .map(|(i, r)| ((r.u, r.s), i))
        .collect();
    let mut rows = Vec::new();
    let mut seen = vec![(u0, s0)];
    let mut todo = vec![(u0, s0)];
    while let Some((u, s)) = todo.pop() {
        let Some(&i) = by.get(&(u, s)) else { continue };
        let r = &table[i];
        add_row(&mut rows, u, &r.allowed, r.best, r.value);
        let Some(o) = r.best else { continue };
        let Some(m) = planner.cached(o, u, s) else {
            continue;
        };
        for e in &m.exits {
            if !Automaton::is_terminal(e.next) && !seen.contains(&(e.next, e.state)) {
                seen.push((e.next, e.state));
                todo.push((e.next, e.state));
            }
        }
    }
    let missing = if value > 0.0 {
        Vec::new()
    } else {
        planner.missing_edges(u0)
    };
    Ok(PlanView {
        value,
        rows,
        missing,
    })
}

/// The plan as the dict `lpopl.model.Plan` is built from.
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan_dict<'py>(
    py: Python<'py>,
    formula: &str,
    matching: &Matching,
    kind: &str,
    view: Option<&PlanView>,
    exact: bool,
    rcfg: Option<RolloutConfig>,
    counts: (usize, u64),
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("formula", formula)?;
    d.set_item("kind", kind)?;
    d.set_item("exact", exact)?;
    d.set_item("rollouts", rcfg.map(|r| r.rollouts))?;
    d.set_item("depth", rcfg.map(|r| r.depth))?;
    d.set_item("exit_models", counts.0)?;
    d.set_item("rollouts_run", counts.1)?;
    let text = |q: StateId| matching.text(q).to_string();
    let states = PyList::empty(py);
    let mut missing = Vec::new();
    match view {
        Some(v) => {
            d.set_item("value", v.value)?;
            if v.value > 0.0 {
                for r in &v.rows {
                    let s = PyDict::new(py);
                    s.set_item("formula", text(r.u))?;
                    s.set_item(
                        "allowed",
                        r.allowed.iter().map(|&o| text(o)).collect::<Vec<_>>(),
                    )?;
                    s.set_item(
                        "chosen",
                        r.chosen.iter().map(|&o| text(o)).collect::<Vec<_>>(),
                    )?;
                    s.set_item("value", r.value)?;
                    states.append(s)?;
                }
            }
            missing = v
                .missing
                .iter()
                .map(|&(a, b)| format!("{} → {}", text(a), text(b)))
                .collect();
        }
        None => d.set_item("value", py.None())?,
    }
    d.set_item("states", states)?;
    d.set_item("missing", missing)?;
    Ok(d)
}

/// The features of an observation array (None: none).
pub(crate) fn features_of(f: Option<PyReadonlyArray1<'_, f32>>) -> Vec<f32> {
    match f {
        Some(x) => match x.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => x.as_array().iter().copied().collect(),
        },
        None => Vec::new(),
    }
}
