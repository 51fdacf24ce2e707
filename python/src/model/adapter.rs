//! The environment adapter: [`PyEnv`], the [`Env`] that calls the Python adapter
//! (`lpopl.model._Adapter`) around the user's Gymnasium environment, the actions
//! it hands over ([`PyAction`]), the saving of the states it discovered, and the
//! errors of those calls ([`EnvError`], [`py_error`]).
//!
//! The adapter's `reset(seed)` and `step(action)` return the features (the
//! observation flattened to float32, or None when the learner needs none), the
//! dense state index (discovered as states come) and the label as a bit set over
//! the tasks' propositions. Only those calls hold the interpreter; the learners
//! run with it released.

use std::path::Path;

use anyhow::Context;
use numpy::PyReadonlyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use lpopl::compose::rollout::Snapshot;
use lpopl::env::{Env, Step};
use lpopl::experiment::run_folder::write_atomic;
use lpopl::ltl::{Label, Vocab};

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
pub(crate) struct EnvFailed {
    pub(crate) during: String,
    pub(crate) err: PyErr,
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
    pub(crate) fn bind(py: Python<'_>, adapter: &Py<PyAny>, vocab: &Vocab) -> PyResult<PyEnv<A>> {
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

    /// `adapter` (around an environment in its current state), bound to `vocab`,
    /// at the observation given as `features`, dense `state` and label `bits`.
    pub(crate) fn at(
        py: Python<'_>,
        adapter: &Py<PyAny>,
        vocab: &Vocab,
        features: Vec<f32>,
        state: usize,
        bits: u64,
    ) -> anyhow::Result<PyEnv<A>> {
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
/// environment in its current state and reseeds its `np_random`; the actions are
/// the model's, discrete or a box.
impl<A: PyAction> Snapshot for PyEnv<A> {
    fn snapshot(&self, seed: u64) -> anyhow::Result<PyEnv<A>> {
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
pub(crate) fn save_states(py: Python<'_>, adapter: &Py<PyAny>, dir: &Path) -> anyhow::Result<()> {
    let states = adapter_states(py, adapter)
        .map_err(|e| anyhow::anyhow!("cannot read the discovered states: {e}"))?;
    write_atomic(
        &dir.join(STATES_FILE),
        serde_json::to_string(&states)?.as_bytes(),
    )
}

/// Reads the states saved by [`save_states`] into the adapter (none saved: none).
pub(crate) fn load_states(py: Python<'_>, adapter: &Py<PyAny>, dir: &Path) -> anyhow::Result<()> {
    let path = dir.join(STATES_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let states: Vec<i64> = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a list of states", path.display()))?;
    set_adapter_states(py, adapter, states)
        .map_err(|e| anyhow::anyhow!("cannot restore the discovered states: {e}"))
}

/// A PyErr for a library error: the environment's own exception (as the cause of
/// an [`EnvError`]), else a `ValueError` with the whole chain.
pub(crate) fn py_error(py: Python<'_>, e: &anyhow::Error) -> PyErr {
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
