//! The craft world's core for the Gymnasium environment `lpopl.CraftEnv` (the
//! Python class adds the Gymnasium base class, the spaces and the seeding).

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFrozenSet, PyInt, PyString};

use lpopl::env::craft::{
    draw, hours_to_sunset, vocab, Cell, CraftConfig, CraftMap, CraftWorld, IS_NIGHT,
};
use lpopl::env::Env;
use lpopl::ltl::TaskSet;

use crate::episode::{discrete_action, Episode, Playing, Reset, Stepped, WorldInfo};
use crate::errors;
use crate::ltl::{lock, Formula};

/// Reads a map argument: `0`–`9` (an int or a one-digit string) for the paper's
/// maps, else a path (a string or an `os.PathLike`).
pub fn load_map(map: &Bound<'_, PyAny>) -> PyResult<CraftMap> {
    let spec = if let Ok(i) = map.cast::<PyInt>() {
        i.extract::<i64>()?.to_string()
    } else if let Ok(p) = map.extract::<PathBuf>() {
        p.to_string_lossy().into_owned()
    } else {
        return Err(PyTypeError::new_err(format!(
            "a map is 0-9 or a path, not {}",
            map.get_type().name()?
        )));
    };
    CraftMap::load(&spec).map_err(|e| errors::map_error(&e))
}

/// Reads a task-set argument over the craft world's propositions (names or their
/// one-letter aliases), as `lpopl train --tasks` and `lpopl optimal --tasks` do:
/// a built-in set's name or a task file's path, or an iterable of formulas
/// (Formula or strings).
/// `semantics`: how the tasks are read (`cosafe` when `None`).
pub fn load_tasks(
    py: Python<'_>,
    tasks: &Bound<'_, PyAny>,
    semantics: Option<&str>,
) -> PyResult<TaskSet> {
    load_tasks_over(py, tasks, semantics, &vocab())
}

/// [`load_tasks`] over the propositions `v` (another world's).
pub fn load_tasks_over(
    py: Python<'_>,
    tasks: &Bound<'_, PyAny>,
    semantics: Option<&str>,
    v: &lpopl::ltl::Vocab,
) -> PyResult<TaskSet> {
    let sem = crate::ltl::semantics_arg(semantics)?;
    if let Ok(s) = tasks.cast::<PyString>() {
        return TaskSet::load_with(&s.to_cow()?, Some(v), sem)
            .map_err(|e| errors::task_error(py, &e));
    }
    if let Ok(p) = tasks.extract::<PathBuf>() {
        return TaskSet::load_with(&p.to_string_lossy(), Some(v), sem)
            .map_err(|e| errors::task_error(py, &e));
    }
    let mut text = String::new();
    for f in tasks.try_iter()? {
        let f = f?;
        if let Ok(f) = f.cast::<Formula>() {
            text.push_str(f.get().text());
        } else if let Ok(s) = f.cast::<PyString>() {
            text.push_str(&s.to_cow()?);
        } else {
            return Err(PyTypeError::new_err(format!(
                "a task is a Formula or a formula string, not {}",
                f.get_type().name()?
            )));
        }
        text.push('\n');
    }
    TaskSet::parse_with("tasks", &text, Some(v), sem).map_err(|e| errors::task_error(py, &e))
}

/// The core of `lpopl.CraftEnv`: the world, the task's progression, and the
/// Python objects it hands out, cached.
#[pyclass(module = "lpopl._lpopl")]
pub struct CraftCore {
    play: Playing<CraftWorld>,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl CraftCore {
    /// The world (for exact composition on it).
    pub(crate) fn world(&self) -> &CraftWorld {
        &self.play.world
    }
}

/// The craft world's info holds the world state, `state`.
impl WorldInfo for CraftWorld {
    fn add_info(&self, py: Python<'_>, info: &Bound<'_, PyDict>) -> PyResult<()> {
        info.set_item(pyo3::intern!(py, "state"), self.state_index())
    }
}

#[pymethods]
impl CraftCore {
    #[new]
    #[pyo3(signature = (map, task, tasks, clock, slip, max_episode_steps, semantics=None))]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        py: Python<'_>,
        map: &Bound<'_, PyAny>,
        task: Option<&Bound<'_, PyAny>>,
        tasks: &Bound<'_, PyAny>,
        clock: Option<bool>,
        slip: f64,
        max_episode_steps: Option<u64>,
        semantics: Option<&str>,
    ) -> PyResult<CraftCore> {
        let map = load_map(map)?;
        let set = load_tasks(py, tasks, semantics)?;
        let ep = Episode::new(py, set, task, max_episode_steps)?;
        let mask = lock(&ep.lineage).store.props(ep.task);
        let config = CraftConfig {
            clock: clock.unwrap_or(mask.contains(IS_NIGHT)),
            slip,
        };
        let world = CraftWorld::new(map, config).map_err(|e| errors::config_error(&e))?;
        let (low, high) = bounds(&world);
        let core = CraftCore {
            play: Playing::new(world, ep),
            low,
            high,
        };
        Ok(core)
    }

    /// Starts an episode: the agent at the map's `A`, hour 12, the slip generator
    /// seeded with `seed`; the initial state's label is progressed (the task
    /// reads the start state's label before any action).
    /// Optionally switches to `task` first. Returns `(obs, info)`.
    #[pyo3(signature = (seed, task=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        task: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Reset<'py>> {
        self.play.reset(py, seed, task)
    }

    /// Takes `action` (0 up, 1 right, 2 down, 3 left). Returns
    /// `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: &Bound<'py, PyAny>) -> PyResult<Stepped<'py>> {
        let a = discrete_action(action, &["up", "right", "down", "left"])?;
        let step = self.play.world.step(&a);
        self.play.stepped(py, step.label)
    }

    /// An independent copy (for `copy.deepcopy` of the environment).
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> CraftCore {
        CraftCore {
            play: self.play.copy(py),
            low: self.low.clone(),
            high: self.high.clone(),
        }
    }

    /// The map as `lpopl map show` draws it, with the agent where it is now.
    fn render(&self) -> String {
        draw(self.play.world.map(), self.play.world.position())
    }

    /// The lower bounds of the features.
    #[getter]
    fn low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.low)
    }

    /// The upper bounds of the features.
    #[getter]
    fn high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.high)
    }

    /// The episode's task, before progression.
    #[getter]
    fn task(&mut self, py: Python<'_>) -> PyResult<Py<Formula>> {
        self.play.ep.formula_obj(py, self.play.ep.task)
    }

    /// The task set.
    #[getter]
    fn tasks(&mut self, py: Python<'_>) -> PyResult<Vec<Py<Formula>>> {
        self.play.ep.tasks_obj(py)
    }

    /// The task progressed through the episode so far.
    #[getter]
    fn formula(&mut self, py: Python<'_>) -> PyResult<Py<Formula>> {
        self.play.ep.current_obj(py)
    }

    /// The agent's `(row, col)`.
    #[getter]
    fn position(&self) -> (usize, usize) {
        self.play.world.position()
    }

    /// The hour (0-23) with the clock on, else None.
    #[getter]
    fn hour(&self) -> Option<u8> {
        self.play.world.hour()
    }

    /// Whether the day/night clock runs.
    #[getter]
    fn clock(&self) -> bool {
        self.play.world.config().clock
    }

    /// The slip probability.
    #[getter]
    fn slip(&self) -> f64 {
        self.play.world.config().slip
    }

    /// The steps taken in the current episode.
    #[getter]
    fn steps(&self) -> u64 {
        self.play.ep.steps
    }

    /// The step limit of an episode (None: no limit).
    #[getter]
    fn max_episode_steps(&self) -> Option<u64> {
        self.play.ep.max_steps
    }

    /// The propositions true in the current state.
    #[getter]
    fn labels(&mut self, py: Python<'_>) -> PyResult<Py<PyFrozenSet>> {
        self.play.labels(py)
    }

    /// The object cells, row-major, as `(row, col, letter)`: what each distance
    /// feature measures.
    #[getter]
    fn objects(&self) -> Vec<(usize, usize, char)> {
        self.play.world.map().objects().collect()
    }

    /// The world's propositions, in the Rust library's order (the bit order of
    /// its labels).
    #[getter]
    fn propositions(&self) -> Vec<String> {
        let v = self.play.world.vocab();
        v.props().map(|p| v.name(p).to_string()).collect()
    }

    /// The map in the file syntax.
    #[getter]
    fn map_text(&self) -> String {
        self.play.world.map().to_string()
    }
}

/// The exact range of each feature over the states reachable from the start: the
/// distance to each object over the cells the agent can reach, and with the clock
/// the hours until sunset over a day.
fn bounds(world: &CraftWorld) -> (Vec<f32>, Vec<f32>) {
    let map = world.map();
    let (w, h) = (map.width(), map.height());
    let mut seen = vec![false; w * h];
    let (ar, ac) = map.agent();
    let mut queue = vec![(ar, ac)];
    seen[ar * w + ac] = true;
    let mut i = 0;
    while i < queue.len() {
        let (r, c) = queue[i];
        i += 1;
        for (dr, dc) in [(-1isize, 0isize), (0, 1), (1, 0), (0, -1)] {
            let (nr, nc) = (r as isize + dr, c as isize + dc);
            if nr < 0 || nc < 0 {
                continue;
            }
            let (nr, nc) = (nr as usize, nc as usize);
            if map.cell(nr, nc) != Cell::Wall && !seen[nr * w + nc] {
                seen[nr * w + nc] = true;
                queue.push((nr, nc));
            }
        }
    }
    let mut low = Vec::new();
    let mut high = Vec::new();
    for (orow, ocol, _) in map.objects() {
        let d = |&(r, c): &(usize, usize)| (r.abs_diff(orow) + c.abs_diff(ocol)) as f32;
        low.push(queue.iter().map(d).fold(f32::INFINITY, f32::min));
        high.push(queue.iter().map(d).fold(0.0, f32::max));
    }
    if world.config().clock {
        let hours = (0..24u8).map(hours_to_sunset);
        low.push(hours.clone().fold(f32::INFINITY, f32::min));
        high.push(hours.fold(0.0, f32::max));
    }
    (low, high)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CraftCore>()
}
