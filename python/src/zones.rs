//! The zones world's core for the Gymnasium environment `lpopl.ZonesEnv` (the
//! Python class adds the Gymnasium base class, the spaces and the seeding).

use std::path::PathBuf;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFrozenSet, PyInt};

use lpopl::env::zones::{draw, vocab, Layout, LayoutError, ZonesWorld, ACTION_DIM};

use crate::craft::load_tasks_over;
use crate::episode::Episode;
use crate::errors;
use crate::ltl::Formula;

/// Reads a layout argument: `0`–`3` (an int or a digit string), `"random:SEED"`,
/// or a path (a string or an `os.PathLike`). A missing file is a
/// `FileNotFoundError`, a malformed one a `MapError` naming the line.
fn load_layout(layout: &Bound<'_, PyAny>) -> PyResult<Layout> {
    let spec = if let Ok(i) = layout.cast::<PyInt>() {
        i.extract::<i64>()?.to_string()
    } else if let Ok(p) = layout.extract::<PathBuf>() {
        p.to_string_lossy().into_owned()
    } else {
        return Err(PyTypeError::new_err(format!(
            "a layout is 0-3, \"random:SEED\" or a path, not {}",
            layout.get_type().name()?
        )));
    };
    Layout::load(&spec).map_err(|e| match &e {
        LayoutError::Io { source, .. } => errors::io_error(&format!("{e}: {source}"), source),
        _ => PyErr::new::<errors::MapError, _>(e.to_string()),
    })
}

/// The core of `lpopl.ZonesEnv`: the world, the task's progression, and the Python
/// objects it hands out, cached.
#[pyclass(module = "lpopl._lpopl")]
pub struct ZonesCore {
    world: ZonesWorld,
    ep: Episode,
    features: Vec<f32>,
}

impl ZonesCore {
    fn observe<'py>(
        &mut self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        self.world.features(&mut self.features);
        let obs = PyArray1::from_slice(py, &self.features);
        let info = PyDict::new(py);
        let label = self.world.label().0;
        self.ep.fill_info(py, &info, self.world.vocab(), label)?;
        Ok((obs, info))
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
    #[pyo3(signature = (layout, task, tasks, max_episode_steps, semantics=None))]
    fn py_new(
        py: Python<'_>,
        layout: &Bound<'_, PyAny>,
        task: Option<&Bound<'_, PyAny>>,
        tasks: &Bound<'_, PyAny>,
        max_episode_steps: Option<u64>,
        semantics: Option<&str>,
    ) -> PyResult<ZonesCore> {
        let layout = load_layout(layout)?;
        let set = load_tasks_over(py, tasks, semantics, &vocab())?;
        let ep = Episode::new(py, set, task, max_episode_steps)?;
        let world = ZonesWorld::new(layout);
        let core = ZonesCore {
            ep,
            features: vec![0.0; world.num_features()],
            world,
        };
        Ok(core)
    }

    /// Starts an episode: the robot at the layout's start, at rest; the initial
    /// state's label is progressed. Optionally switches to `task` first. Returns
    /// `(obs, info)`.
    #[pyo3(signature = (seed, task=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        task: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        self.ep.switch(py, task)?;
        let label = self.world.reset(seed);
        self.ep.start(label);
        self.observe(py)
    }

    /// Takes `action` (a velocity command in `[-1, 1]^2`). Returns
    /// `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = read_action(action)?;
        let step = self
            .world
            .step(&a)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let (reward, done, truncated) = self.ep.advance(step.label);
        let (obs, info) = self.observe(py)?;
        Ok((obs, reward, done, truncated, info))
    }

    /// An independent copy (for `copy.deepcopy` of the environment).
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> ZonesCore {
        ZonesCore {
            world: self.world.clone(),
            ep: self.ep.copy(py),
            features: self.features.clone(),
        }
    }

    /// The layout as text (`r`, `g`, `b`, `y` the zones, `A` the robot).
    fn render(&self) -> String {
        draw(self.world.layout(), self.world.position())
    }

    /// The lower bounds of the features.
    #[getter]
    fn low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.world.feature_bounds().0)
    }

    /// The upper bounds of the features.
    #[getter]
    fn high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.world.feature_bounds().1)
    }

    /// The episode's task, before progression.
    #[getter]
    fn task(&mut self, py: Python<'_>) -> PyResult<Py<Formula>> {
        self.ep.formula_obj(py, self.ep.task)
    }

    /// The task set.
    #[getter]
    fn tasks(&mut self, py: Python<'_>) -> PyResult<Vec<Py<Formula>>> {
        self.ep.tasks_obj(py)
    }

    /// The task progressed through the episode so far.
    #[getter]
    fn formula(&mut self, py: Python<'_>) -> PyResult<Py<Formula>> {
        self.ep.current_obj(py)
    }

    /// The robot's `(x, y)`.
    #[getter]
    fn position(&self) -> (f64, f64) {
        self.world.position()
    }

    /// The robot's velocity `(vx, vy)`, in plane units a step.
    #[getter]
    fn velocity(&self) -> (f64, f64) {
        self.world.velocity()
    }

    /// The steps taken in the current episode.
    #[getter]
    fn steps(&self) -> u64 {
        self.ep.steps
    }

    /// The step limit of an episode (None: no limit).
    #[getter]
    fn max_episode_steps(&self) -> Option<u64> {
        self.ep.max_steps
    }

    /// The propositions true in the current state.
    #[getter]
    fn labels<'py>(&mut self, py: Python<'py>) -> PyResult<Py<PyFrozenSet>> {
        self.ep
            .label_obj(py, self.world.vocab(), self.world.label().0)
    }

    /// The zones, in the layout's order (the order of the offset features), as
    /// `(colour, x, y, radius)`.
    #[getter]
    fn zones(&self) -> Vec<(&'static str, f64, f64, f64)> {
        self.world
            .layout()
            .zones
            .iter()
            .map(|z| (z.colour.name(), z.x, z.y, z.r))
            .collect()
    }

    /// The robot's start `(x, y)`.
    #[getter]
    fn start(&self) -> (f64, f64) {
        self.world.layout().start
    }

    /// The world's propositions, in the Rust library's order.
    #[getter]
    fn propositions(&self) -> Vec<String> {
        let v = self.world.vocab();
        v.props().map(|p| v.name(p).to_string()).collect()
    }

    /// The layout in the file syntax.
    #[getter]
    fn layout_text(&self) -> String {
        self.world.layout().to_string()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ZonesCore>()
}
