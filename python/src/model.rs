//! The learners on a Python environment: `lpopl.LPOPL`, `DQNL`, `HRLE`, `HRLL`
//! (python/lpopl/model.py) hold a [`Model`], which runs the library's training
//! loop and run folder on a [`PyEnv`].
//!
//! A `PyEnv` calls an *adapter* (`lpopl.model._Adapter`) that wraps the user's
//! Gymnasium environment: its `reset(seed)` and `step(action)` return the
//! features (the observation flattened to float32, or None when the learner needs
//! none), the dense state index (discovered as states come) and the label as a
//! bit set over the tasks' propositions. Only those calls hold the interpreter;
//! the learners run with it released.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::Context;
use numpy::PyReadonlyArray1;
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use lpopl::algo::flat::member_subtask;
use lpopl::algo::{self, Agent, Algo, Interrupted, Mode, Problem};
use lpopl::compose::rollout::{RolloutPlanner, Snapshot};
use lpopl::env::craft::CraftWorld;
use lpopl::env::{Env, Step};
use lpopl::eval::optimal::value_of_steps;
use lpopl::experiment::agents::{build_agent, written_config};
use lpopl::experiment::run_folder::write_atomic;
use lpopl::experiment::saved::{load_agent_in, save_agent};
use lpopl::experiment::train::{run_in, RunOptions};
use lpopl::experiment::transfer::match_subtasks_in;
use lpopl::experiment::world::{load_run_tasks, Setup, World};
use lpopl::learn::Obs;

use crate::compose::{self as comp, Composition, Exact, Running, Source};
use crate::craft::CraftCore;
use crate::progress::{progress_bar, Feedback};
use lpopl::ltl::{Alphabet, Automaton, FormulaId, Label, Names, StateId, TaskSet, Vocab};
use lpopl::run::{RunConfig, Settings, CONFIG_FILE};

pyo3::create_exception!(
    lpopl,
    EnvError,
    PyRuntimeError,
    "An exception raised inside the user's environment (or its ``labels``/``state``\n\
     callables) while lpopl trained or tested on it. ``__cause__`` is the original\n\
     exception; the run folder keeps what was written before the failed step."
);

/// The error of a call into the adapter, kept with the Python exception.
#[derive(Debug)]
struct EnvFailed {
    during: String,
    err: PyErr,
}

impl std::fmt::Display for EnvFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the environment raised during {}: {}",
            self.during, self.err
        )
    }
}

impl std::error::Error for EnvFailed {}

/// The actions a [`PyEnv`] hands to the adapter: an `int` for a `Discrete`
/// space, a list of floats for a `Box`.
pub trait PyAction: lpopl::env::Action {
    /// The space of the adapter's `action_space()` reply.
    fn space(reply: &ActionReply) -> lpopl::env::ActionSpace;
    /// The action as the adapter's `step` takes it.
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>>;
}

/// The adapter's description of the action space: `("discrete", n, [], [])` or
/// `("box", d, low, high)`.
pub type ActionReply = (String, usize, Vec<f32>, Vec<f32>);

impl PyAction for usize {
    fn space(reply: &ActionReply) -> lpopl::env::ActionSpace {
        lpopl::env::ActionSpace::Discrete(reply.1)
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok((*self as u64).into_pyobject(py)?.into_any())
    }
}

impl PyAction for Vec<f32> {
    fn space(reply: &ActionReply) -> lpopl::env::ActionSpace {
        lpopl::env::ActionSpace::Box {
            low: reply.2.clone(),
            high: reply.3.clone(),
        }
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(numpy::PyArray1::from_slice(py, self).into_any())
    }
}

/// An environment of the Python package (see the module's comment), with
/// actions `A`.
pub struct PyEnv<A = usize> {
    adapter: Py<PyAny>,
    vocab: Vocab,
    actions: ActionReply,
    num_features: usize,
    num_states: usize,
    label: Label,
    state: usize,
    features: Vec<f32>,
    error: Option<anyhow::Error>,
    _action: std::marker::PhantomData<A>,
}

/// What the adapter's `reset` and `step` return: features (or None), dense state,
/// label bits, terminated, truncated.
type Reply<'py> = (Option<PyReadonlyArray1<'py, f32>>, usize, u64, bool, bool);

impl<A: PyAction> PyEnv<A> {
    /// Binds `adapter` to the propositions of `vocab` (bit i is the i-th).
    fn bind(py: Python<'_>, adapter: &Py<PyAny>, vocab: &Vocab) -> PyResult<PyEnv<A>> {
        let a = adapter.bind(py);
        let names: Vec<&str> = vocab.props().map(|p| vocab.name(p)).collect();
        a.call_method1("bind", (names,))?;
        Ok(PyEnv {
            adapter: adapter.clone_ref(py),
            vocab: vocab.clone(),
            actions: a.call_method0("action_space_of")?.extract()?,
            num_features: a.getattr("num_features")?.extract()?,
            num_states: a.getattr("num_states")?.extract()?,
            label: Label::EMPTY,
            state: 0,
            features: Vec::new(),
            error: None,
            _action: std::marker::PhantomData,
        })
    }

    /// Calls the adapter's `reset` (`step` false) or `step` with `arg` and keeps
    /// what it returns; an exception is kept for [`Env::take_error`] and ends the
    /// episode.
    fn exchange(&mut self, step: Option<&A>, seed: u64) -> Step {
        Python::attach(|py| {
            // Interned: this runs on every step of training and testing.
            let method = if step.is_some() {
                pyo3::intern!(py, "step")
            } else {
                pyo3::intern!(py, "reset")
            };
            let arg = match step {
                Some(a) => a.to_py(py),
                None => Ok(seed
                    .into_pyobject(py)
                    .unwrap_or_else(|e| match e {})
                    .into_any()),
            };
            let r = arg
                .and_then(|arg| self.adapter.bind(py).call_method1(method, (arg,)))
                .and_then(|r| r.extract::<Reply<'_>>());
            match r {
                Ok((f, s, bits, terminated, truncated)) => {
                    if let Some(f) = f {
                        self.features.clear();
                        match f.as_slice() {
                            Ok(x) => self.features.extend_from_slice(x),
                            Err(_) => self.features.extend(f.as_array().iter().copied()),
                        }
                    }
                    self.state = s;
                    self.label = Label(bits);
                    if let Some(i) = self.features.iter().position(|x| !x.is_finite()) {
                        self.error = Some(anyhow::anyhow!(
                            "the environment's observation after {} holds {} at feature \
                             {i} of {}: the learners take finite observations only",
                            during(if step.is_some() { "step" } else { "reset" }, step, seed),
                            self.features[i],
                            self.features.len()
                        ));
                        return Step {
                            label: self.label,
                            terminated: true,
                            truncated: false,
                        };
                    }
                    Step {
                        label: self.label,
                        terminated,
                        truncated,
                    }
                }
                Err(err) => {
                    self.error = Some(anyhow::Error::new(EnvFailed {
                        during: during(if step.is_some() { "step" } else { "reset" }, step, seed),
                        err,
                    }));
                    Step {
                        label: self.label,
                        terminated: true,
                        truncated: false,
                    }
                }
            }
        })
    }
}

impl PyEnv {
    /// `adapter` (around an environment in its current state), bound to `vocab`,
    /// at the observation given as `features`, dense `state` and label `bits`.
    pub(crate) fn at(
        py: Python<'_>,
        adapter: &Py<PyAny>,
        vocab: &Vocab,
        features: Vec<f32>,
        state: usize,
        bits: u64,
    ) -> anyhow::Result<PyEnv> {
        let mut e = PyEnv::bind(py, adapter, vocab).map_err(|err| EnvFailed {
            during: "the setup of the environment to plan in".into(),
            err,
        })?;
        e.features = features;
        e.state = state;
        e.label = Label(bits);
        Ok(e)
    }
}

/// A copy for a rollout: the adapter's `snapshot(seed)` deep-copies the
/// environment in its current state and reseeds its `np_random`.
impl Snapshot for PyEnv {
    fn snapshot(&self, seed: u64) -> anyhow::Result<PyEnv> {
        Python::attach(|py| {
            let a = self
                .adapter
                .bind(py)
                .call_method1("snapshot", (seed,))
                .map_err(|err| EnvFailed {
                    during: "a copy of the environment for a rollout".into(),
                    err,
                })?;
            let mut e = PyEnv::bind(py, &a.unbind(), &self.vocab).map_err(|err| EnvFailed {
                during: "the rollout copy's setup".into(),
                err,
            })?;
            e.label = self.label;
            e.state = self.state;
            e.features = self.features.clone();
            Ok(e)
        })
    }
}

/// The call a failure happened in: `reset(seed)` or `step(action)`.
fn during<A: std::fmt::Debug>(method: &str, step: Option<&A>, seed: u64) -> String {
    match step {
        Some(a) => format!("{method}({a:?})"),
        None => format!("{method}({seed})"),
    }
}

/// The states the adapter has discovered, in the order of their dense indices.
fn adapter_states(py: Python<'_>, adapter: &Py<PyAny>) -> PyResult<Vec<i64>> {
    adapter.bind(py).call_method0("states")?.extract()
}

/// Gives the adapter back the states of [`adapter_states`].
fn set_adapter_states(py: Python<'_>, adapter: &Py<PyAny>, states: Vec<i64>) -> PyResult<()> {
    adapter
        .bind(py)
        .call_method1("set_states", (states,))
        .map(|_| ())
}

impl<A: PyAction> Env for PyEnv<A> {
    type Action = A;

    fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    fn action_space(&self) -> lpopl::env::ActionSpace {
        A::space(&self.actions)
    }

    fn reset(&mut self, seed: u64) -> Label {
        self.exchange(None, seed).label
    }

    fn step(&mut self, action: &A) -> Step {
        self.exchange(Some(action), 0)
    }

    fn label(&self) -> Label {
        self.label
    }

    fn num_features(&self) -> usize {
        self.num_features
    }

    fn features(&self, out: &mut [f32]) {
        let n = out.len().min(self.features.len());
        out[..n].copy_from_slice(&self.features[..n]);
    }

    fn num_states(&self) -> usize {
        self.num_states
    }

    fn state_index(&self) -> usize {
        self.state
    }

    fn is_dead_end(&self) -> bool {
        false
    }

    fn fork(&self) -> anyhow::Result<PyEnv<A>> {
        Python::attach(|py| {
            let a = self
                .adapter
                .bind(py)
                .call_method0("fork")
                .map_err(|err| EnvFailed {
                    during: "a copy of the environment for training and tests".into(),
                    err,
                })?;
            Ok(
                PyEnv::bind(py, &a.unbind(), &self.vocab).map_err(|err| EnvFailed {
                    during: "the copy's setup".into(),
                    err,
                })?,
            )
        })
    }

    fn take_error(&mut self) -> Option<anyhow::Error> {
        self.error.take()
    }

    /// The states discovered so far (their dense indices must survive a resume);
    /// the episode itself cannot be saved, so a resumed run starts a new one.
    fn save_state(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        let states = Python::attach(|py| adapter_states(py, &self.adapter))
            .map_err(|e| std::io::Error::other(e.to_string()))?;
        lpopl::checkpoint::put_json(w, &states)
    }

    fn load_state(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<bool> {
        let states: Vec<i64> = lpopl::checkpoint::get_json(r)?;
        Python::attach(|py| set_adapter_states(py, &self.adapter, states))
            .map_err(|e| std::io::Error::other(e.to_string()))?;
        Ok(false)
    }
}

/// The file of a saved model that numbers the states the adapter discovered (the
/// tabular tables are indexed by that numbering).
const STATES_FILE: &str = "states.json";

/// Writes the adapter's discovered states into `dir`.
fn save_states(py: Python<'_>, adapter: &Py<PyAny>, dir: &Path) -> anyhow::Result<()> {
    let states = adapter_states(py, adapter)
        .map_err(|e| anyhow::anyhow!("cannot read the discovered states: {e}"))?;
    write_atomic(
        &dir.join(STATES_FILE),
        serde_json::to_string(&states)?.as_bytes(),
    )
}

/// Reads the states saved by [`save_states`] into the adapter (none saved: none).
fn load_states(py: Python<'_>, adapter: &Py<PyAny>, dir: &Path) -> anyhow::Result<()> {
    let path = dir.join(STATES_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let states: Vec<i64> = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a list of states", path.display()))?;
    set_adapter_states(py, adapter, states)
        .map_err(|e| anyhow::anyhow!("cannot restore the discovered states: {e}"))
}

/// The world of a Python environment: the tasks are the configuration's formulas
/// (their propositions are the vocabulary), the labels the adapter's.
pub struct PyWorld<A = usize> {
    adapter: Py<PyAny>,
    /// The propositions in bit order, when given (else in order of appearance).
    vocab: Option<Vocab>,
    /// The fewest steps of each task, when the user knows them.
    optimal: Option<Vec<Option<u32>>>,
    _action: std::marker::PhantomData<A>,
}

impl<A: PyAction> World for PyWorld<A> {
    type Env = PyEnv<A>;

    fn run_tasks(&self, cfg: &RunConfig) -> anyhow::Result<(TaskSet, Vec<usize>)> {
        let (tasks, present) = load_run_tasks(cfg, self.vocab.as_ref())?;
        let n = tasks.tasks.len();
        if let Some(o) = &self.optimal {
            anyhow::ensure!(
                o.len() == n,
                "optimal has {} step counts for {n} tasks",
                o.len()
            );
        }
        Ok((tasks, present))
    }

    fn setup(
        &self,
        cfg: &RunConfig,
        mut tasks: TaskSet,
        present: usize,
    ) -> anyhow::Result<Setup<PyEnv<A>>> {
        tasks.tasks.truncate(present);
        let formulas = tasks.formulas();
        let automaton = Automaton::build(
            &mut tasks.store,
            &tasks.vocab,
            &formulas,
            &Alphabet::AllLabels,
        )?;
        let env =
            Python::attach(|py| PyEnv::bind(py, &self.adapter, &tasks.vocab)).map_err(|err| {
                EnvFailed {
                    during: "the adapter's setup".into(),
                    err,
                }
            })?;
        let steps = match &self.optimal {
            Some(o) => o[..present].to_vec(),
            None => vec![None; present],
        };
        let optimal = match &self.optimal {
            Some(o) => o[..present]
                .iter()
                .map(|&s| value_of_steps(s, cfg.train.gamma))
                .collect(),
            // Unknown optima: the scores are the discounted rewards themselves.
            None => vec![1.0; present],
        };
        Ok(Setup {
            problem: Problem::new(env, automaton, optimal),
            tasks,
            optimal_steps: steps,
            p_succ: cfg.train.curriculum.p_succ.unwrap_or(0.9),
        })
    }

    /// The same environment and propositions without the optimal step counts,
    /// which are this world's tasks', not a saved run's.
    fn for_saved(&self) -> Option<PyWorld<A>> {
        Some(PyWorld {
            adapter: Python::attach(|py| self.adapter.clone_ref(py)),
            vocab: self.vocab.clone(),
            optimal: None,
            _action: std::marker::PhantomData,
        })
    }

    /// Not known in advance: sub-tasks handed over are matched over every label of
    /// their propositions.
    fn labels(&self, _env: &PyEnv<A>) -> anyhow::Result<Option<Vec<Label>>> {
        Ok(None)
    }
}

/// A PyErr for a library error: the environment's own exception (as the cause of
/// an [`EnvError`]), else a `ValueError` with the whole chain.
fn py_error(py: Python<'_>, e: &anyhow::Error) -> PyErr {
    if let Some(f) = e.downcast_ref::<EnvFailed>() {
        let err = EnvError::new_err(f.to_string());
        err.set_cause(py, Some(f.err.clone_ref(py)));
        return err;
    }
    if let Some(t) = e.downcast_ref::<lpopl::ltl::TaskError>() {
        return crate::errors::task_error(py, t);
    }
    PyValueError::new_err(format!("{e:#}"))
}

/// A learner on a Python environment with actions `A` (see python/lpopl/model.py).
struct Core<A: PyAction> {
    world: PyWorld<A>,
    cfg: RunConfig,
    setup: Setup<PyEnv<A>>,
    agent: Box<dyn Agent<A>>,
    /// The automaton state and task of the last `predict` (HRL keeps its option
    /// while they stay).
    last: Option<(StateId, usize)>,
    /// The compositions built so far, one per formula (see `compose.rs`).
    comps: Vec<Composition<PyEnv>>,
    /// The option under way in a composed `predict`.
    running: Option<Running>,
}

/// A learner on a Python environment: discrete actions or a box.
#[pyclass(module = "lpopl._lpopl", unsendable)]
pub struct Model {
    core: Cores,
}

enum Cores {
    Discrete(Core<usize>),
    Box(Core<Vec<f32>>),
}

/// Runs `$body` with `$c` bound to the model's core, whatever its actions.
macro_rules! with_core {
    ($m:expr, $c:ident => $body:expr) => {
        match $m {
            Cores::Discrete($c) => $body,
            Cores::Box($c) => $body,
        }
    };
}

/// Whether the adapter's environment has a box of actions.
fn is_box(py: Python<'_>, adapter: &Py<PyAny>) -> PyResult<bool> {
    let (kind, ..): ActionReply = adapter
        .bind(py)
        .call_method0("action_space_of")?
        .extract()?;
    Ok(kind == "box")
}

fn world_of<A: PyAction>(
    adapter: Py<PyAny>,
    vocab: Option<Vocab>,
    optimal: Option<Vec<Option<u32>>>,
) -> PyWorld<A> {
    PyWorld {
        adapter,
        vocab,
        optimal,
        _action: std::marker::PhantomData,
    }
}

fn algo_of(name: &str) -> PyResult<Algo> {
    name.parse::<Algo>()
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The vocabulary of `propositions` (in bit order), if given.
fn vocab_of(propositions: Option<Vec<String>>) -> PyResult<Option<Vocab>> {
    propositions
        .map(|names| {
            let mut v = Vocab::new();
            for n in &names {
                v.add(n, None)
                    .map_err(|e| PyValueError::new_err(format!("propositions: {e}")))?;
            }
            Ok(v)
        })
        .transpose()
}

/// The settings of a model: `config` (a dict in `config.toml`'s schema, or a
/// file), then the model's own arguments.
fn settings(
    config: Option<&Bound<'_, PyAny>>,
    own: Vec<lpopl::run::Override>,
) -> PyResult<RunConfig> {
    let mut s = Settings::default();
    if let Some(c) = config {
        if let Ok(d) = c.cast::<PyDict>() {
            s.overrides.extend(lpopl::run::Override::all_of(
                &crate::run::py_to_table(d)?,
                "config=",
            ));
        } else {
            s.file = Some(c.extract::<PathBuf>()?);
        }
    }
    s.overrides.extend(own);
    s.resolve().map_err(|e| crate::errors::settings_error(&e))
}

impl<A: PyAction> Core<A> {
    fn build(py: Python<'_>, world: PyWorld<A>, cfg: RunConfig) -> PyResult<Core<A>> {
        let (tasks, present) = world.run_tasks(&cfg).map_err(|e| py_error(py, &e))?;
        let mut setup = world
            .setup(&cfg, tasks, present[0])
            .map_err(|e| py_error(py, &e))?;
        let p = &setup.problem;
        let cfg = written_config(&cfg, &p.env, &p.automaton);
        let agent = build_agent(&world, &cfg, &mut setup).map_err(|e| py_error(py, &e))?;
        Ok(Core {
            world,
            cfg,
            setup,
            agent,
            last: None,
            comps: Vec::new(),
            running: None,
        })
    }

    fn load(py: Python<'_>, world: PyWorld<A>, dir: &Path) -> PyResult<Core<A>> {
        let (cfg, setup, agent) = load_agent_in(&world, dir, |_| {})
            .and_then(|r| load_states(py, &world.adapter, dir).map(|()| r))
            .map_err(|e| py_error(py, &e))?;
        Ok(Core {
            world,
            cfg,
            setup,
            agent,
            last: None,
            comps: Vec::new(),
            running: None,
        })
    }

    /// The first task whose automaton reaches `q` (DQN-L and HRL act per task).
    fn task_of(&self, q: StateId) -> usize {
        let a = &self.setup.problem.automaton;
        let classes = a.classes().len();
        for (t, &q0) in a.tasks().iter().enumerate() {
            let mut seen = vec![false; a.num_states()];
            let mut todo = vec![q0];
            seen[q0] = true;
            while let Some(s) = todo.pop() {
                if s == q {
                    return t;
                }
                for c in 0..classes {
                    let r = a.next(s, c);
                    if !seen[r] {
                        seen[r] = true;
                        todo.push(r);
                    }
                }
            }
        }
        0
    }

    #[allow(clippy::too_many_arguments)]
    fn learn(
        &mut self,
        py: Python<'_>,
        total_timesteps: u64,
        test_every: Option<u64>,
        test_steps: Option<u64>,
        out: Option<PathBuf>,
        callback: Option<Py<PyAny>>,
        progress: bool,
        fresh: bool,
        save: bool,
    ) -> PyResult<Vec<(u64, Vec<f64>)>> {
        let mut cfg = self.cfg.clone();
        cfg.train.steps = total_timesteps;
        if let Some(n) = test_every {
            cfg.train.test_every = n;
        }
        if let Some(n) = test_steps {
            cfg.train.test_steps = n;
        }
        cfg.validate()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let bar = progress_bar(progress, total_timesteps);
        let stop = Arc::new(AtomicBool::new(false));
        let mut fb = Feedback::new(&bar, callback.as_ref(), stop.clone());
        let result = match &out {
            None => {
                if save {
                    return Err(PyValueError::new_err("save=True needs out= (a run folder)"));
                }
                let (setup, agent) = (&self.setup, &mut self.agent);
                py.detach(|| {
                    algo::train_with(
                        &setup.problem,
                        agent.as_mut(),
                        &cfg.train,
                        setup.p_succ,
                        None,
                        &mut fb,
                    )
                    .map(|_| ())
                })
            }
            Some(dir) => {
                let opts = RunOptions {
                    fresh,
                    save,
                    stop: Some(stop.clone()),
                };
                let mut trained = None;
                let world = &self.world;
                let r = py.detach(|| {
                    run_in(world, &cfg, dir, opts, |p| fb.point(p), &mut trained).map(|_| ())
                });
                if let Some(a) = trained {
                    self.agent = a;
                }
                r.and_then(|()| {
                    if save {
                        save_states(py, &self.world.adapter, dir)?;
                    }
                    Ok(())
                })
            }
        };
        bar.finish_and_clear();
        self.last = None;
        // The agent changed: plans and cached greedy actions are stale.
        self.comps.clear();
        self.running = None;
        match result {
            Ok(()) => Ok(fb.points),
            Err(e) if e.downcast_ref::<Interrupted>().is_some() => match fb.raised {
                // Ctrl-C or the callback's exception; a run folder keeps its checkpoint.
                Some(err) => Err(err),
                // The callback returned False.
                None => Ok(fb.points),
            },
            Err(e) => Err(fb.raised.unwrap_or_else(|| py_error(py, &e))),
        }
    }

    fn predict<'py>(
        &mut self,
        py: Python<'py>,
        features: Option<PyReadonlyArray1<'_, f32>>,
        state: usize,
        bits: u64,
        formula: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let p = &mut self.setup;
        let mut names = Names::Known(&p.tasks.vocab);
        let f = lpopl::ltl::parse_formula(formula, &mut names, &mut p.tasks.store)
            .map_err(|e| PyKeyError::new_err(format!("{formula}: {}", e.message())))?;
        let a = &p.problem.automaton;
        let q = a
            .state_of(f)
            .filter(|&q| !Automaton::is_terminal(q))
            .ok_or_else(|| {
                PyKeyError::new_err(format!(
                    "`{formula}` is not a task or sub-task this model has learned \
                     (it has {} sub-tasks: model.subtasks lists them)",
                    a.num_subtasks()
                ))
            })?;
        let fs: Vec<f32> = match &features {
            Some(x) => x.as_array().iter().copied().collect(),
            None => Vec::new(),
        };
        if self.agent.needs_features() && fs.len() != p.problem.env.num_features() {
            return Err(PyValueError::new_err(format!(
                "{} features where the model takes {}",
                fs.len(),
                p.problem.env.num_features()
            )));
        }
        if let Some(i) = fs.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "the observation holds {} at feature {i}: the model takes finite \
                 observations only",
                fs[i]
            )));
        }
        let obs = Obs {
            state,
            label: Label(bits),
            features: &fs,
        };
        let task = match self.last {
            Some((lq, t)) if lq == q => t,
            _ => {
                let t = self.task_of(q);
                self.agent.begin(t, q, &obs, true);
                t
            }
        };
        self.last = Some((q, task));
        let mut action = A::default();
        self.agent.act(task, q, &obs, Mode::Test, &mut action);
        action.to_py(py)
    }

    fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        let r = (|| -> anyhow::Result<()> {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            write_atomic(&dir.join(CONFIG_FILE), self.cfg.to_toml().as_bytes())?;
            save_agent(&dir, &self.setup.problem.automaton, self.agent.as_ref())?;
            save_states(py, &self.world.adapter, &dir)
        })();
        r.map_err(|e| py_error(py, &e))
    }

    fn subtasks(&self) -> Vec<String> {
        let a = &self.setup.problem.automaton;
        a.subtasks().map(|q| a.states()[q].text.clone()).collect()
    }
}

/// Composition (discrete actions only: the options are the greedy policies of
/// Q-functions; see `compose.rs`).
impl Core<usize> {
    /// Composition needs LPOPL's one Q-function per sub-task.
    fn check_composable(&self) -> PyResult<()> {
        if self.cfg.algo != Algo::Lpopl {
            return Err(PyValueError::new_err(format!(
                "composition needs an LPOPL model: {} has no Q-function per sub-task to \
                 run as an option (pass compose=False)",
                self.cfg.algo.name()
            )));
        }
        Ok(())
    }

    /// Whether the model's propositions are the craft world's, in its order (the
    /// labels of the world are then the model's).
    fn craft_vocab(&self) -> bool {
        let v = &self.setup.tasks.vocab;
        let c = lpopl::env::craft::vocab();
        v.len() == c.len()
            && v.props()
                .zip(c.props())
                .all(|(a, b)| v.name(a) == c.name(b))
    }

    /// The composition that holds `formula` (parsed in the model's store) as a
    /// state, built with the model's sub-tasks if there is none yet: exact on
    /// `craft`, else from rollouts (`rcfg`). Returns it and the formula's state.
    fn composition(
        &mut self,
        py: Python<'_>,
        formula: &str,
        craft: Option<CraftWorld>,
        rcfg: lpopl::compose::rollout::RolloutConfig,
    ) -> PyResult<(usize, StateId)> {
        let p = &mut self.setup;
        let f: FormulaId = lpopl::ltl::parse_formula(
            formula,
            &mut Names::Known(&p.tasks.vocab),
            &mut p.tasks.store,
        )
        .map_err(|e| crate::errors::ltl_error(py, &e, None))?;
        let exact = craft.is_some();
        for (i, c) in self.comps.iter().enumerate() {
            let same = match &c.source {
                Source::Exact(_) => exact,
                Source::Rollout(r) => !exact && r.rollout_config() == rcfg,
            };
            if let (true, Some(q)) = (same, c.matching.automaton.state_of(f)) {
                return Ok((i, q));
            }
        }
        let old_auto = &p.problem.automaton;
        let old: Vec<FormulaId> = old_auto
            .subtasks()
            .map(|q| old_auto.states()[q].formula)
            .collect();
        let labels = craft.as_ref().map(|w| w.labels());
        let matching = match_subtasks_in(
            &mut p.tasks.store,
            &p.tasks.vocab,
            labels.as_deref(),
            &old,
            &[f],
        )
        .map_err(|e| py_error(py, &e))?;
        let q = matching.new[0];
        let ccfg = comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps);
        let source = match craft {
            Some(w) => Source::Exact(Box::new(Exact::new(w))),
            None => Source::Rollout(Box::new(RolloutPlanner::new(
                matching.automaton.clone(),
                matching.learned.clone(),
                ccfg,
                rcfg,
            ))),
        };
        self.comps.push(Composition { matching, source });
        Ok((self.comps.len() - 1, q))
    }

    /// The craft world to compose exactly on, when `craft` is given and the
    /// model's propositions are the world's.
    fn exact_world(&self, craft: Option<PyRef<'_, CraftCore>>) -> Option<CraftWorld> {
        craft
            .filter(|_| self.craft_vocab())
            .map(|c| c.world().clone())
    }

    /// The sampled state of the observation in the environment `here` (an
    /// adapter around it), for rollouts.
    fn sampled_state(
        &mut self,
        py: Python<'_>,
        ci: usize,
        here: Option<&Py<PyAny>>,
        features: Vec<f32>,
        state: usize,
        bits: u64,
    ) -> PyResult<usize> {
        let here = here.ok_or_else(|| {
            PyValueError::new_err("composition by rollouts needs the environment to copy (env=)")
        })?;
        let env = PyEnv::at(py, here, &self.setup.tasks.vocab, features, state, bits)
            .map_err(|e| py_error(py, &e))?;
        let Source::Rollout(r) = &mut self.comps[ci].source else {
            unreachable!("a rollout composition")
        };
        r.state_of(&env).map_err(|e| py_error(py, &e))
    }

    /// The greedy action for `formula` by composition (see `compose.rs`): the
    /// running option's, or the plan's choice from here. `craft`: the craft world's
    /// core for exact exit models (with `craft_state`, the world state); `here`:
    /// an adapter around the environment to copy for rollouts.
    #[allow(clippy::too_many_arguments)]
    fn compose_predict(
        &mut self,
        py: Python<'_>,
        features: Option<PyReadonlyArray1<'_, f32>>,
        state: usize,
        bits: u64,
        formula: &str,
        craft: Option<PyRef<'_, CraftCore>>,
        craft_state: Option<usize>,
        here: Option<Py<PyAny>>,
        rollouts: u32,
        depth: u32,
    ) -> PyResult<usize> {
        self.check_composable()?;
        let fs = comp::features_of(features);
        let nf = self.setup.problem.env.num_features();
        if self.agent.needs_features() && fs.len() != nf {
            return Err(PyValueError::new_err(format!(
                "{} features where the model takes {nf}",
                fs.len()
            )));
        }
        let world = self.exact_world(craft);
        if world.is_some() && craft_state.is_none() {
            return Err(PyValueError::new_err(
                "exact composition on the craft world needs the world state: pass info \
                 (CraftEnv's info[\"state\"])",
            ));
        }
        let rcfg = comp::rollout_config(rollouts.max(1), depth.max(1), self.cfg.train.seed);
        let (ci, u) = self.composition(py, formula, world, rcfg)?;
        if Automaton::is_terminal(u) {
            return Err(PyValueError::new_err(format!(
                "`{formula}` is already {}: there is no action to choose",
                if u == Automaton::TRUE {
                    "true"
                } else {
                    "false"
                }
            )));
        }
        let obs = Obs {
            state,
            label: Label(bits),
            features: &fs,
        };
        let c = &self.comps[ci];
        let a = &c.matching.automaton;
        let learned = &c.matching.learned;
        // Covered from here: the task's own sub-tasks, as without composition.
        if learned[u].is_some() && c.matching.coverage(u).covered() {
            self.running = None;
            let m = learned[u].expect("learned");
            let mut action = 0;
            self.agent
                .act(0, member_subtask(m), &obs, Mode::Test, &mut action);
            return Ok(action);
        }
        let class = a.class_of(Label(bits));
        let limit =
            comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps).option_steps;
        // The option under way goes on while the task stays in `u`, its own
        // formula goes on, and its steps are below the limit.
        let mut pick = None;
        if let Some(r) = self.running.take() {
            // On the craft world, a state the last action cannot lead to is a new
            // episode.
            let follows = match (&self.comps[ci].source, r.last, craft_state) {
                (Source::Exact(ex), Some((s0, a0)), Some(s)) => {
                    let mut next = Vec::new();
                    lpopl::env::Model::successors(&ex.world, s0, a0, &mut next);
                    next.iter().any(|&(t, p)| t == s && p > 0.0)
                }
                _ => true,
            };
            if r.comp == ci && r.u == u && follows {
                if let Some(c) = class {
                    let o2 = a.next(r.o, c);
                    if !Automaton::is_terminal(o2) && learned[o2].is_some() && r.k + 1 < limit {
                        pick = Some((o2, r.k + 1));
                    }
                }
            }
        }
        if pick.is_none() {
            let ccfg = comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps);
            let choice = match craft_state {
                Some(s) if matches!(self.comps[ci].source, Source::Exact(_)) => {
                    let c = &mut self.comps[ci];
                    let Source::Exact(ex) = &mut c.source else {
                        unreachable!()
                    };
                    let adapter = &self.world.adapter;
                    comp::exact_choice(ex, &c.matching, self.agent.as_mut(), adapter, ccfg, u, s)?
                }
                _ => {
                    let s = self.sampled_state(py, ci, here.as_ref(), fs.clone(), state, bits)?;
                    let Source::Rollout(r) = &mut self.comps[ci].source else {
                        unreachable!("a rollout composition")
                    };
                    comp::rollout_choice(r, self.agent.as_mut(), u, s)
                        .map_err(|e| py_error(py, &e))?
                }
            };
            let Some(o) = choice else {
                return Err(PyKeyError::new_err(format!(
                    "no composed plan for `{formula}` from here: no sequence of the model's \
                     sub-tasks satisfies it without a risk of falsifying it \
                     (model.plan(formula) shows the missing edges)"
                )));
            };
            pick = Some((o, 0));
        }
        let (o, k) = pick.expect("an option");
        let m = self.comps[ci].matching.learned[o].expect("an option is learned");
        let mut action = 0;
        self.agent
            .act(0, member_subtask(m), &obs, Mode::Test, &mut action);
        self.running = Some(Running {
            comp: ci,
            u,
            o,
            k,
            last: craft_state.map(|s| (s, action)),
        });
        Ok(action)
    }

    /// The plan for `formula` from the observation given (see `model.plan`).
    #[allow(clippy::too_many_arguments)]
    fn compose_plan<'py>(
        &mut self,
        py: Python<'py>,
        features: Option<PyReadonlyArray1<'py, f32>>,
        state: usize,
        bits: u64,
        formula: &str,
        craft: Option<PyRef<'py, CraftCore>>,
        craft_state: Option<usize>,
        here: Option<Py<PyAny>>,
        rollouts: u32,
        depth: u32,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.check_composable()?;
        let fs = comp::features_of(features);
        let world = self.exact_world(craft);
        let s0 = world
            .as_ref()
            .map(|w| craft_state.unwrap_or_else(|| lpopl::env::Model::start_state(w)));
        let rcfg = comp::rollout_config(rollouts.max(1), depth.max(1), self.cfg.train.seed);
        let (ci, u) = self.composition(py, formula, world, rcfg)?;
        let ccfg = comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps);
        let covered = {
            let m = &self.comps[ci].matching;
            !Automaton::is_terminal(u) && m.learned[u].is_some() && m.coverage(u).covered()
        };
        if Automaton::is_terminal(u) || covered {
            let c = &self.comps[ci];
            let d = comp::plan_dict(
                py,
                formula,
                &c.matching,
                if covered { "learned" } else { "none" },
                None,
                s0.is_some(),
                None,
                (0, 0),
            )?;
            if covered {
                let states = PyList::empty(py);
                for q in c.matching.coverage(u).subtasks {
                    let r = PyDict::new(py);
                    let t = c.matching.text(q).to_string();
                    r.set_item("formula", &t)?;
                    r.set_item("allowed", vec![t.clone()])?;
                    r.set_item("chosen", vec![t])?;
                    r.set_item("value", py.None())?;
                    states.append(r)?;
                }
                d.set_item("states", states)?;
            }
            return Ok(d);
        }
        let (view, exact, r) = match s0 {
            Some(s0) => {
                let c = &mut self.comps[ci];
                let Source::Exact(ex) = &mut c.source else {
                    unreachable!()
                };
                let v = comp::exact_plan(
                    ex,
                    &c.matching,
                    self.agent.as_mut(),
                    &self.world.adapter,
                    ccfg,
                    u,
                    s0,
                )?;
                (v, true, None)
            }
            None => {
                let s = self.sampled_state(py, ci, here.as_ref(), fs, state, bits)?;
                let Source::Rollout(r) = &mut self.comps[ci].source else {
                    unreachable!("a rollout composition")
                };
                let v = comp::rollout_plan(r, self.agent.as_mut(), u, s)
                    .map_err(|e| py_error(py, &e))?;
                (v, false, Some(rcfg))
            }
        };
        let counts = match &self.comps[ci].source {
            Source::Exact(_) => (0, 0),
            Source::Rollout(r) => (r.num_models(), r.rollouts_run),
        };
        let kind = if view.value > 0.0 { "composed" } else { "none" };
        comp::plan_dict(
            py,
            formula,
            &self.comps[ci].matching,
            kind,
            Some(&view),
            exact,
            r,
            counts,
        )
    }
}

impl Model {
    /// The discrete core, for composition (a model with box actions has no
    /// greedy policies to run as options).
    fn discrete(&mut self) -> PyResult<&mut Core<usize>> {
        match &mut self.core {
            Cores::Discrete(c) => Ok(c),
            Cores::Box(_) => Err(PyValueError::new_err(
                "composition takes discrete actions: this model's actions are a box (SAC), \
                 and it predicts only the formulas it learned (pass compose=False)",
            )),
        }
    }
}

#[pymethods]
impl Model {
    #[new]
    #[pyo3(signature = (adapter, algo, tasks, learner, seed, config=None, optimal=None,
                        propositions=None, semantics=None))]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        py: Python<'_>,
        adapter: Py<PyAny>,
        algo: &str,
        tasks: Vec<String>,
        learner: &str,
        seed: u64,
        config: Option<&Bound<'_, PyAny>>,
        optimal: Option<Vec<Option<u32>>>,
        propositions: Option<Vec<String>>,
        semantics: Option<&str>,
    ) -> PyResult<Model> {
        use lpopl::run::Override;
        let algo = algo_of(algo)?;
        let mut own = vec![
            Override::new("algo", algo.name(), "algo="),
            Override::new("learner", learner, "learner="),
            Override::new("train.seed", seed as i64, "seed="),
            Override::new(
                "tasks",
                toml::Value::Array(tasks.into_iter().map(toml::Value::String).collect()),
                "tasks=",
            ),
            Override::new("map", "python", "env="),
        ];
        if let Some(s) = semantics {
            own.push(Override::new("train.semantics", s, "semantics="));
        }
        let cfg = settings(config, own)?;
        let vocab = vocab_of(propositions)?;
        let core = if is_box(py, &adapter)? {
            Cores::Box(Core::build(py, world_of(adapter, vocab, optimal), cfg)?)
        } else {
            Cores::Discrete(Core::build(py, world_of(adapter, vocab, optimal), cfg)?)
        };
        Ok(Model { core })
    }

    /// Trains; see `LPOPL.learn`. Returns the test points `(step, scores)`.
    #[pyo3(signature = (total_timesteps, test_every=None, test_steps=None, out=None,
                        callback=None, progress=true, fresh=false, save=false))]
    #[allow(clippy::too_many_arguments)]
    fn learn(
        &mut self,
        py: Python<'_>,
        total_timesteps: u64,
        test_every: Option<u64>,
        test_steps: Option<u64>,
        out: Option<PathBuf>,
        callback: Option<Py<PyAny>>,
        progress: bool,
        fresh: bool,
        save: bool,
    ) -> PyResult<Vec<(u64, Vec<f64>)>> {
        with_core!(&mut self.core, c => c.learn(
            py,
            total_timesteps,
            test_every,
            test_steps,
            out,
            callback,
            progress,
            fresh,
            save
        ))
    }

    /// The greedy action (an int, or a float32 array for a box) for `formula`
    /// (its text) at an observation given as `features`, dense `state` and label
    /// `bits`.
    #[pyo3(signature = (features, state, bits, formula))]
    fn predict<'py>(
        &mut self,
        py: Python<'py>,
        features: Option<PyReadonlyArray1<'_, f32>>,
        state: usize,
        bits: u64,
        formula: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        with_core!(&mut self.core, c => c.predict(py, features, state, bits, formula))
    }

    /// Writes the model into `dir` as `lpopl train --save` does.
    fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        with_core!(&self.core, c => c.save(py, dir))
    }

    /// A model saved in `dir` (by `save`, or `learn(out=..., save=True)`) on the
    /// environment of `adapter`.
    #[staticmethod]
    #[pyo3(signature = (dir, adapter, optimal=None, propositions=None))]
    fn load(
        py: Python<'_>,
        dir: PathBuf,
        adapter: Py<PyAny>,
        optimal: Option<Vec<Option<u32>>>,
        propositions: Option<Vec<String>>,
    ) -> PyResult<Model> {
        let vocab = vocab_of(propositions)?;
        let core = if is_box(py, &adapter)? {
            Cores::Box(Core::load(py, world_of(adapter, vocab, optimal), &dir)?)
        } else {
            Cores::Discrete(Core::load(py, world_of(adapter, vocab, optimal), &dir)?)
        };
        Ok(Model { core })
    }

    /// The algorithm's name.
    #[getter]
    fn algo(&self) -> &'static str {
        with_core!(&self.core, c => c.cfg.algo.name())
    }

    /// The learner, `"tabular"`, `"dqn"` or `"sac"`.
    #[getter]
    fn learner(&self) -> &'static str {
        with_core!(&self.core, c => c.cfg.learner.as_str())
    }

    /// The resolved configuration, as `config.toml` holds it.
    #[getter]
    fn config_toml(&self) -> String {
        with_core!(&self.core, c => c.cfg.to_toml())
    }

    /// The tasks, as written.
    #[getter]
    fn tasks(&self) -> Vec<String> {
        with_core!(&self.core, c => c
            .setup
            .tasks
            .tasks
            .iter()
            .map(|t| t.source.clone())
            .collect())
    }

    /// The propositions of the tasks (bit i of a label is the i-th).
    #[getter]
    fn propositions(&self) -> Vec<String> {
        with_core!(&self.core, c => {
            let v = &c.setup.tasks.vocab;
            v.props().map(|p| v.name(p).to_string()).collect()
        })
    }

    /// The sub-tasks, one Q-function (or actor-critic) each for LPOPL.
    #[getter]
    fn subtasks(&self) -> Vec<String> {
        with_core!(&self.core, c => c.subtasks())
    }

    /// The greedy action for `formula` by composition (see `Core::compose_predict`).
    #[pyo3(signature = (features, state, bits, formula, craft=None, craft_state=None,
                        here=None, rollouts=20, depth=4))]
    #[allow(clippy::too_many_arguments)]
    fn compose_predict(
        &mut self,
        py: Python<'_>,
        features: Option<PyReadonlyArray1<'_, f32>>,
        state: usize,
        bits: u64,
        formula: &str,
        craft: Option<PyRef<'_, CraftCore>>,
        craft_state: Option<usize>,
        here: Option<Py<PyAny>>,
        rollouts: u32,
        depth: u32,
    ) -> PyResult<usize> {
        self.discrete()?.compose_predict(
            py,
            features,
            state,
            bits,
            formula,
            craft,
            craft_state,
            here,
            rollouts,
            depth,
        )
    }

    /// The plan for `formula` from the observation given (see `model.plan`).
    #[pyo3(signature = (features, state, bits, formula, craft=None, craft_state=None,
                        here=None, rollouts=20, depth=4))]
    #[allow(clippy::too_many_arguments)]
    fn compose_plan<'py>(
        &mut self,
        py: Python<'py>,
        features: Option<PyReadonlyArray1<'py, f32>>,
        state: usize,
        bits: u64,
        formula: &str,
        craft: Option<PyRef<'py, CraftCore>>,
        craft_state: Option<usize>,
        here: Option<Py<PyAny>>,
        rollouts: u32,
        depth: u32,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.discrete()?.compose_plan(
            py,
            features,
            state,
            bits,
            formula,
            craft,
            craft_state,
            here,
            rollouts,
            depth,
        )
    }

    /// Forgets the option under way in a composed `predict` (a new episode).
    fn new_episode(&mut self) {
        with_core!(&mut self.core, c => c.running = None)
    }

    /// The run's seed.
    #[getter]
    fn seed(&self) -> u64 {
        with_core!(&self.core, c => c.cfg.train.seed)
    }

    /// Whether the learner reads features (DQN, SAC) rather than a state index.
    #[getter]
    fn needs_features(&self) -> bool {
        with_core!(&self.core, c => c.agent.needs_features())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("EnvError", m.py().get_type::<EnvError>())?;
    m.add_class::<Model>()?;
    Ok(())
}
