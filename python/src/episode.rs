//! The task side of a built-in world's Gymnasium core (`CraftCore`, `ZonesCore`):
//! the task set, the episode's task and its progression, the reward and the step
//! limit, and the Python objects handed out for formulas and labels, cached
//! ([`Episode`]); and the `reset` and `step` the cores share, over their world
//! ([`Playing`]).

use std::collections::HashMap;

use numpy::PyArray1;
use pyo3::exceptions::{PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFrozenSet, PyInt, PyString};

use lpopl::env::Env;
use lpopl::ltl::{parse_formula, FormulaId, Label, Names, Store, TaskSet, Vocab, SAT_BUDGET};

use crate::errors;
use crate::ltl::{lock, Formula, Lineage, Shared};

/// One environment's task and its progression through the episode under way.
pub(crate) struct Episode {
    pub(crate) lineage: Shared,
    tasks: Vec<FormulaId>,
    /// The episode's task, before progression.
    pub(crate) task: FormulaId,
    /// No task of its own (`task=None`): never terminates, reward 0.
    free: bool,
    /// The task progressed through the episode so far.
    current: FormulaId,
    pub(crate) steps: u64,
    pub(crate) max_steps: Option<u64>,
    formulas: HashMap<FormulaId, Py<Formula>>,
    labels: HashMap<u64, Py<PyFrozenSet>>,
}

impl Episode {
    /// Over the task set `set`, with `task` (an index into it or a formula; None:
    /// no task of its own) and at most `max_steps` steps an episode.
    ///
    /// # Errors
    /// A step limit of 0, or a task that is out of range or does not parse.
    pub(crate) fn new(
        py: Python<'_>,
        set: TaskSet,
        task: Option<&Bound<'_, PyAny>>,
        max_steps: Option<u64>,
    ) -> PyResult<Episode> {
        if max_steps == Some(0) {
            return Err(PyValueError::new_err(
                "max_episode_steps must be positive (or None for no limit)",
            ));
        }
        let tasks = set.formulas();
        let mut e = Episode {
            lineage: Lineage::new(set.store, set.vocab, true),
            tasks,
            task: Store::TRUE,
            free: task.is_none(),
            current: Store::TRUE,
            steps: 0,
            max_steps,
            formulas: HashMap::new(),
            labels: HashMap::new(),
        };
        if let Some(task) = task {
            e.task = e.resolve_task(py, task)?;
        }
        e.current = e.task;
        Ok(e)
    }

    /// An independent copy (for `copy.deepcopy` of the environment).
    pub(crate) fn copy(&self, py: Python<'_>) -> Episode {
        Episode {
            lineage: self.lineage.clone(),
            tasks: self.tasks.clone(),
            task: self.task,
            free: self.free,
            current: self.current,
            steps: self.steps,
            max_steps: self.max_steps,
            formulas: self
                .formulas
                .iter()
                .map(|(k, v)| (*k, v.clone_ref(py)))
                .collect(),
            labels: self
                .labels
                .iter()
                .map(|(k, v)| (*k, v.clone_ref(py)))
                .collect(),
        }
    }

    /// Switches to `task` where one is given (see [`Episode::new`]).
    pub(crate) fn switch(
        &mut self,
        py: Python<'_>,
        task: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        if let Some(t) = task {
            self.task = self.resolve_task(py, t)?;
        }
        Ok(())
    }

    /// Starts an episode whose first state has `label`: the task is progressed
    /// through it.
    pub(crate) fn start(&mut self, label: Label) {
        self.steps = 0;
        self.current = lock(&self.lineage)
            .store
            .advance(self.task, label, SAT_BUDGET);
    }

    /// One step into a state with `label`: `(reward, terminated, truncated)`.
    /// Co-safe: progression; LTLf: `true` on the step whose trace satisfies the
    /// task, `false` once nothing can.
    pub(crate) fn advance(&mut self, label: Label) -> (f64, bool, bool) {
        self.steps += 1;
        let before = self.current;
        self.current = lock(&self.lineage).store.advance(before, label, SAT_BUDGET);
        let done = !self.free && (self.current == Store::TRUE || self.current == Store::FALSE);
        let reward = if !self.free && self.current == Store::TRUE && before != Store::TRUE {
            1.0
        } else {
            0.0
        };
        let truncated = !done && self.max_steps.is_some_and(|m| self.steps >= m);
        (reward, done, truncated)
    }

    /// Writes `labels` (the propositions of `bits`, named by `vocab`) and
    /// `formula` (the progressed task) into `info`.
    pub(crate) fn fill_info(
        &mut self,
        py: Python<'_>,
        info: &Bound<'_, PyDict>,
        vocab: &Vocab,
        bits: u64,
    ) -> PyResult<()> {
        info.set_item(
            pyo3::intern!(py, "labels"),
            self.label_obj(py, vocab, bits)?,
        )?;
        info.set_item(
            pyo3::intern!(py, "formula"),
            self.formula_obj(py, self.current)?,
        )?;
        Ok(())
    }

    /// The Python object of formula `id`.
    pub(crate) fn formula_obj(&mut self, py: Python<'_>, id: FormulaId) -> PyResult<Py<Formula>> {
        if let Some(f) = self.formulas.get(&id) {
            return Ok(f.clone_ref(py));
        }
        let f = {
            let mut l = lock(&self.lineage);
            Formula::make(&self.lineage, &mut l, id)
        };
        let f = Py::new(py, f)?;
        self.formulas.insert(id, f.clone_ref(py));
        Ok(f)
    }

    /// The task progressed through the episode so far, as a Python object.
    pub(crate) fn current_obj(&mut self, py: Python<'_>) -> PyResult<Py<Formula>> {
        self.formula_obj(py, self.current)
    }

    /// The task set, as Python objects.
    pub(crate) fn tasks_obj(&mut self, py: Python<'_>) -> PyResult<Vec<Py<Formula>>> {
        let ids = self.tasks.clone();
        ids.into_iter().map(|f| self.formula_obj(py, f)).collect()
    }

    /// The frozen set of the propositions of `bits`, named by `vocab`.
    pub(crate) fn label_obj(
        &mut self,
        py: Python<'_>,
        vocab: &Vocab,
        bits: u64,
    ) -> PyResult<Py<PyFrozenSet>> {
        if let Some(s) = self.labels.get(&bits) {
            return Ok(s.clone_ref(py));
        }
        let names: Vec<&str> = Label(bits).props().map(|p| vocab.name(p)).collect();
        let s = PyFrozenSet::new(py, names)?.unbind();
        self.labels.insert(bits, s.clone_ref(py));
        Ok(s)
    }

    /// Resolves a task argument: an index into the set, or a formula.
    fn resolve_task(&self, py: Python<'_>, task: &Bound<'_, PyAny>) -> PyResult<FormulaId> {
        if let Ok(i) = task.cast::<PyInt>() {
            let i: i64 = i.extract()?;
            return usize::try_from(i)
                .ok()
                .and_then(|i| self.tasks.get(i).copied())
                .ok_or_else(|| {
                    PyIndexError::new_err(format!(
                        "task index {i} is out of range: the set has {} tasks",
                        self.tasks.len()
                    ))
                });
        }
        let text = if let Ok(f) = task.cast::<Formula>() {
            f.get().text().to_string()
        } else if let Ok(s) = task.cast::<PyString>() {
            s.to_cow()?.into_owned()
        } else {
            return Err(PyTypeError::new_err(format!(
                "a task is an index into the tasks, a Formula or a formula string, not {}",
                task.get_type().name()?
            )));
        };
        let mut l = lock(&self.lineage);
        let l = &mut *l;
        parse_formula(&text, &mut Names::Known(&l.vocab), &mut l.store)
            .map_err(|e| errors::ltl_error(py, &e, None))
    }
}

/// What a core's `reset` returns: `(obs, info)`.
pub(crate) type Reset<'py> = (Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>);

/// What a core's `step` returns: `(obs, reward, terminated, truncated, info)`.
pub(crate) type Stepped<'py> = (
    Bound<'py, PyArray1<f32>>,
    f64,
    bool,
    bool,
    Bound<'py, PyDict>,
);

/// What a built-in world writes into the info of an observation besides
/// `labels` and `formula`.
pub(crate) trait WorldInfo {
    /// Writes the world's own items into `info`.
    fn add_info(&self, py: Python<'_>, info: &Bound<'_, PyDict>) -> PyResult<()>;
}

/// A built-in world in an episode of its task: the world `W`, the [`Episode`],
/// and the buffer of the world's features.
pub(crate) struct Playing<W> {
    pub(crate) world: W,
    pub(crate) ep: Episode,
    features: Vec<f32>,
}

impl<W: Env + WorldInfo> Playing<W> {
    /// `world` with the task side `ep`.
    pub(crate) fn new(world: W, ep: Episode) -> Playing<W> {
        Playing {
            features: vec![0.0; world.num_features()],
            world,
            ep,
        }
    }

    /// An independent copy (for `copy.deepcopy` of the environment).
    pub(crate) fn copy(&self, py: Python<'_>) -> Playing<W>
    where
        W: Clone,
    {
        Playing {
            world: self.world.clone(),
            ep: self.ep.copy(py),
            features: self.features.clone(),
        }
    }

    /// Starts an episode with the world reset with `seed`, after switching to
    /// `task` where one is given; the start state's label is progressed.
    pub(crate) fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        task: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Reset<'py>> {
        self.ep.switch(py, task)?;
        let label = self.world.reset(seed);
        self.ep.start(label);
        self.observe(py)
    }

    /// The reply of a step the world has taken into a state with `label`.
    pub(crate) fn stepped<'py>(&mut self, py: Python<'py>, label: Label) -> PyResult<Stepped<'py>> {
        let (reward, done, truncated) = self.ep.advance(label);
        let (obs, info) = self.observe(py)?;
        Ok((obs, reward, done, truncated, info))
    }

    /// The propositions true in the current state.
    pub(crate) fn labels(&mut self, py: Python<'_>) -> PyResult<Py<PyFrozenSet>> {
        self.ep
            .label_obj(py, self.world.vocab(), self.world.label().0)
    }

    /// The observation and info of the current state.
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Reset<'py>> {
        self.world.features(&mut self.features);
        let obs = PyArray1::from_slice(py, &self.features);
        let info = PyDict::new(py);
        let label = self.world.label().0;
        self.ep.fill_info(py, &info, self.world.vocab(), label)?;
        self.world.add_info(py, &info)?;
        Ok((obs, info))
    }
}

/// A discrete action from Python: an int in `0..names.len()`, `names` saying what
/// each one does (in the error of one out of range).
pub fn discrete_action(action: &Bound<'_, PyAny>, names: &[&str]) -> PyResult<usize> {
    let n = names.len();
    let a: i64 = action.extract().map_err(|_| {
        PyTypeError::new_err(format!("an action is an int in 0..{n}, not {action}"))
    })?;
    if !(0..n as i64).contains(&a) {
        let each: Vec<String> = names
            .iter()
            .enumerate()
            .map(|(i, m)| format!("{i} ({m})"))
            .collect();
        let (last, first) = each.split_last().expect("an action at least");
        return Err(PyValueError::new_err(format!(
            "action {a} is not one of {}, {last}",
            first.join(", ")
        )));
    }
    Ok(a as usize)
}
