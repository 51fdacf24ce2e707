//! The zones world's core for the Gymnasium environment `lpopl.ZonesEnv` (the
//! Python class adds the Gymnasium base class, the spaces and the seeding).

use std::path::PathBuf;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFrozenSet, PyInt};

use lpopl::env::zones::{draw, vocab, Layout, LayoutError, Observation, ZonesWorld, ACTION_DIM};

use crate::craft::load_tasks_over;
use crate::episode::{Episode, Playing, Reset, Stepped, WorldInfo};
use crate::errors;
use crate::ltl::Formula;

/// Reads a layout argument: `"random"` (a new layout every episode: None), `0`–`3`
/// (an int or a digit string), `"random:SEED"`, `"field:SEED"`, or a path (a
/// string or an `os.PathLike`). A missing file is a `FileNotFoundError`, a
/// malformed one a `MapError` naming the line.
fn load_layout(layout: &Bound<'_, PyAny>) -> PyResult<Option<Layout>> {
    let spec = if let Ok(i) = layout.cast::<PyInt>() {
        i.extract::<i64>()?.to_string()
    } else if let Ok(p) = layout.extract::<PathBuf>() {
        p.to_string_lossy().into_owned()
    } else {
        return Err(PyTypeError::new_err(format!(
            "a layout is \"random\", 0-3, \"random:SEED\", \"field:SEED\" or a path, not {}",
            layout.get_type().name()?
        )));
    };
    if spec == "random" {
        return Ok(None);
    }
    Layout::load(&spec).map(Some).map_err(|e| match &e {
        LayoutError::Io { source, .. } => errors::io_error(&format!("{e}: {source}"), source),
        _ => PyErr::new::<errors::MapError, _>(e.to_string()),
    })
}

/// The core of `lpopl.ZonesEnv`: the world, the task's progression, and the Python
/// objects it hands out, cached.
#[pyclass(module = "lpopl._lpopl")]
pub struct ZonesCore {
    play: Playing<ZonesWorld>,
}

/// The zones world's info holds only the labels and the formula.
impl WorldInfo for ZonesWorld {
    fn add_info(&self, _py: Python<'_>, _info: &Bound<'_, PyDict>) -> PyResult<()> {
        Ok(())
    }
}

/// Reads an action: a float32/float64 array or a sequence of two numbers.
fn read_action(action: &Bound<'_, PyAny>) -> PyResult<[f32; ACTION_DIM]> {
    let values: Vec<f32> = if let Ok(a) = action.extract::<PyReadonlyArray1<'_, f32>>() {
        a.as_slice()?.to_vec()
    } else if let Ok(a) = action.extract::<PyReadonlyArray1<'_, f64>>() {
        a.as_slice()?.iter().map(|&v| v as f32).collect()
    } else if let Ok(v) = action.extract::<Vec<f64>>() {
        v.into_iter().map(|v| v as f32).collect()
    } else {
        return Err(PyTypeError::new_err(format!(
            "a zones action is an array of {ACTION_DIM} floats (a velocity in [-1, 1]^2), not {}",
            action.get_type().name()?
        )));
    };
    let mut out = [0.0f32; ACTION_DIM];
    if values.len() != ACTION_DIM {
        return Err(PyValueError::new_err(format!(
            "a zones action has {ACTION_DIM} components (a velocity command), not {}",
            values.len()
        )));
    }
    out.copy_from_slice(&values);
    Ok(out)
}

#[pymethods]
impl ZonesCore {
    #[new]
    #[pyo3(signature = (layout, task, tasks, max_episode_steps, semantics=None, observation=None))]
    fn py_new(
        py: Python<'_>,
        layout: &Bound<'_, PyAny>,
        task: Option<&Bound<'_, PyAny>>,
        tasks: &Bound<'_, PyAny>,
        max_episode_steps: Option<u64>,
        semantics: Option<&str>,
        observation: Option<&str>,
    ) -> PyResult<ZonesCore> {
        let world = match load_layout(layout)? {
            None => ZonesWorld::with_random_layouts(),
            Some(l) => ZonesWorld::new(l),
        };
        let world = match observation {
            None => world,
            Some(name) => {
                let o = Observation::from_name(name).ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "observation {name:?} is not one of \"layout\", \"sorted\", \"lidar\""
                    ))
                })?;
                world
                    .with_observation(o)
                    .map_err(|e| PyValueError::new_err(e.to_string()))?
            }
        };
        let set = load_tasks_over(py, tasks, semantics, &vocab())?;
        let ep = Episode::new(py, set, task, max_episode_steps)?;
        let core = ZonesCore {
            play: Playing::new(world, ep),
        };
        Ok(core)
    }

    /// Starts an episode: with a new layout every episode, the layout of `seed`;
    /// the robot at the layout's start, at rest; the initial state's label is
    /// progressed. Optionally switches to `task` first. Returns
    /// `(obs, info)`.
    #[pyo3(signature = (seed, task=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        task: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Reset<'py>> {
        self.play.reset(py, seed, task)
    }

    /// Takes `action` (a velocity command in `[-1, 1]^2`). Returns
    /// `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: &Bound<'py, PyAny>) -> PyResult<Stepped<'py>> {
        let a = read_action(action)?;
        let step = self
            .play
            .world
            .step(&a)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        self.play.stepped(py, step.label)
    }

    /// An independent copy (for `copy.deepcopy` of the environment).
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> ZonesCore {
        ZonesCore {
            play: self.play.copy(py),
        }
    }

    /// The layout as text (`r`, `g`, `b`, `y` the zones, `A` the robot).
    fn render(&self) -> String {
        draw(self.play.world.layout(), self.play.world.position())
    }

    /// The lower bounds of the features.
    #[getter]
    fn low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.play.world.feature_bounds().0)
    }

    /// The upper bounds of the features.
    #[getter]
    fn high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.play.world.feature_bounds().1)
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

    /// The robot's `(x, y)`.
    #[getter]
    fn position(&self) -> (f64, f64) {
        self.play.world.position()
    }

    /// The robot's velocity `(vx, vy)`, in plane units a step.
    #[getter]
    fn velocity(&self) -> (f64, f64) {
        self.play.world.velocity()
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

    /// The zones of the current layout, in the layout's order (the order of the
    /// offset features with `observation="layout"`), as `(colour, x, y, radius)`.
    #[getter]
    fn zones(&self) -> Vec<(&'static str, f64, f64, f64)> {
        self.play
            .world
            .layout()
            .zones
            .iter()
            .map(|z| (z.colour.name(), z.x, z.y, z.r))
            .collect()
    }

    /// Every label a state of the current layout can have, as its colours'
    /// names: the empty label and each colour alone, or with overlapping zones
    /// every subset of the layout's colours.
    #[getter]
    fn possible_labels(&self) -> Vec<Vec<String>> {
        let v = self.play.world.vocab();
        self.play
            .world
            .labels()
            .into_iter()
            .map(|l| l.props().map(|p| v.name(p).to_string()).collect())
            .collect()
    }

    /// The robot's start `(x, y)`.
    #[getter]
    fn start(&self) -> (f64, f64) {
        self.play.world.layout().start
    }

    /// The world's propositions, in the Rust library's order.
    #[getter]
    fn propositions(&self) -> Vec<String> {
        let v = self.play.world.vocab();
        v.props().map(|p| v.name(p).to_string()).collect()
    }

    /// The current layout in the file syntax.
    #[getter]
    fn layout_text(&self) -> String {
        self.play.world.layout().to_string()
    }

    /// Whether the layout is the same at every episode.
    #[getter]
    fn fixed_layout(&self) -> bool {
        self.play.world.fixed_layout()
    }

    /// How the features show the zones: `"layout"`, `"sorted"` or `"lidar"`.
    #[getter]
    fn observation(&self) -> &'static str {
        self.play.world.observation().name()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ZonesCore>()
}
