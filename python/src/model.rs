//! The learners on a Python environment: `lpopl.LPOPL`, `DQNL`, `HRLE`, `HRLL`
//! (python/lpopl/model.py) hold a [`Model`], the Python class here, which runs
//! the library's training loop and run folder on a Python environment.
//!
//! Its parts: `adapter.rs`, the environment adapter (`PyEnv`, the library's
//! environment over the Python adapter around the user's Gymnasium environment,
//! and the errors of its calls); `world.rs`, the world over it (`PyWorld`);
//! `core.rs`, the learner state a model drives (`Core`); and `composing.rs`,
//! composition on formulas the model has not learned.

use std::path::PathBuf;

use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use lpopl::algo::Algo;
use lpopl::ltl::Vocab;
use lpopl::run::{RunConfig, Settings};

use crate::craft::CraftCore;

mod adapter;
mod composing;
mod core;
mod world;

use self::adapter::{ActionReply, EnvError};
use self::composing::Query;
use self::core::{Core, Training};
use self::world::PyWorld;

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

/// `Model`'s Python methods: each composition call in `compose { ... }` (a
/// method of the same name of [`Core`], of either kind of action, taking a
/// [`Query`]), with the composition arguments, then the methods that follow as
/// written.
macro_rules! model_methods {
    (
        compose {
            $(
                $(#[doc = $doc:literal])*
                fn $name:ident() -> $ret:ty;
            )*
        }
        $($methods:tt)*
    ) => {
        #[pymethods]
        impl Model {
            $(
                $(#[doc = $doc])*
                #[pyo3(signature = (features, state, bits, formula, craft=None, craft_state=None,
                                    here=None, rollouts=20, depth=4, labels=None))]
                #[allow(clippy::too_many_arguments)]
                fn $name<'py>(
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
                    labels: Option<Vec<u64>>,
                ) -> PyResult<$ret> {
                    let query = Query {
                        features,
                        state,
                        bits,
                        formula,
                        craft,
                        craft_state,
                        here,
                        rollouts,
                        depth,
                        labels,
                    };
                    with_core!(&mut self.core, c => c.$name(py, query))
                }
            )*

            $($methods)*
        }
    };
}

model_methods! {
    compose {
        /// The greedy action for `formula` by composition (see `Core::compose_predict`):
        /// an int, or a float32 array for a box.
        fn compose_predict() -> Bound<'py, PyAny>;
        /// The plan for `formula` from the observation given (see `model.plan`).
        fn compose_plan() -> Bound<'py, PyDict>;
    }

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
            Cores::Box(Core::build(py, PyWorld::new(adapter, vocab, optimal), cfg)?)
        } else {
            Cores::Discrete(Core::build(py, PyWorld::new(adapter, vocab, optimal), cfg)?)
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
        let t = Training {
            total_timesteps,
            test_every,
            test_steps,
            out,
            callback,
            progress,
            fresh,
            save,
        };
        with_core!(&mut self.core, c => c.learn(py, t))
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
            Cores::Box(Core::load(py, PyWorld::new(adapter, vocab, optimal), &dir)?)
        } else {
            Cores::Discrete(Core::load(py, PyWorld::new(adapter, vocab, optimal), &dir)?)
        };
        Ok(Model { core })
    }

    /// The algorithm's name.
    #[getter]
    fn algo(&self) -> &'static str {
        with_core!(&self.core, c => c.cfg.algo.name())
    }

    /// The learner, `"tabular"`, `"dqn"`, `"shared-dqn"` or `"sac"`.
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


    /// Forgets the option under way in a composed `predict` (a new episode).
    fn new_episode(&mut self) {
        with_core!(&mut self.core, c => c.running = None)
    }

    /// Whether a composed `predict` has an option under way (the episode is
    /// composed: it goes on being planned, learned formulas included).
    #[getter]
    fn composing(&self) -> bool {
        with_core!(&self.core, c => c.running.is_some())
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

/// Adds `EnvError` and `Model` to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("EnvError", m.py().get_type::<EnvError>())?;
    m.add_class::<Model>()?;
    Ok(())
}
