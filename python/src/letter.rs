//! The letter world's core for the Gymnasium environment `lpopl.LetterEnv` (the
//! Python class adds the Gymnasium base class, the spaces, the seeding and the
//! image rendering).

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFrozenSet, PyString};

use lpopl::env::letter::{
    draw, optimal_path, vocab, Layout, LetterWorld, ACTION_NAMES, COLOURS, NUM_FEATURES, TIME_LIMIT,
};
use lpopl::env::Env;
use lpopl::ltl::{Alphabet, Automaton};

use crate::craft::load_tasks_over;
use crate::episode::{discrete_action, Episode, Playing, Reset, Stepped, WorldInfo};
use crate::errors;
use crate::ltl::{lock, Formula};

/// Reads a layout argument: `None` or `"random"` (a new layout at every reset,
/// drawn from the reset's seed), `"random:SEED"` (the layout of `SEED`, for every
/// episode), or a layout in the text format (seven rows of seven characters,
/// `.` or `a`–`l`), for every episode. A malformed layout is a `MapError`.
fn load_layout(layout: Option<&Bound<'_, PyAny>>) -> PyResult<LetterWorld> {
    let Some(layout) = layout else {
        return Ok(LetterWorld::new());
    };
    let Ok(text) = layout.cast::<PyString>() else {
        return Err(PyTypeError::new_err(format!(
            "a letter layout is \"random\", \"random:SEED\" or a layout string, not {}",
            layout.get_type().name()?
        )));
    };
    let text = text.to_cow()?;
    let text = text.trim();
    if text == "random" {
        return Ok(LetterWorld::new());
    }
    if let Some(seed) = text.strip_prefix("random:") {
        let seed: u64 = seed.trim().parse().map_err(|_| {
            PyErr::new::<errors::MapError, _>(format!(
                "\"random:SEED\" takes a seed in 0..2**64, not {seed:?}"
            ))
        })?;
        return Ok(LetterWorld::with_layout(Layout::random(seed)));
    }
    Layout::parse(text)
        .map(LetterWorld::with_layout)
        .map_err(|e| PyErr::new::<errors::MapError, _>(e.to_string()))
}

/// The core of `lpopl.LetterEnv`: the world, the task's progression, and the
/// Python objects it hands out, cached.
#[pyclass(module = "lpopl._lpopl")]
pub struct LetterCore {
    play: Playing<LetterWorld>,
}

/// The letter world's info holds the world state, `state`: the agent's cell
/// `row * 7 + col` within the current layout.
impl WorldInfo for LetterWorld {
    fn add_info(&self, py: Python<'_>, info: &Bound<'_, PyDict>) -> PyResult<()> {
        info.set_item(pyo3::intern!(py, "state"), self.state_index())
    }
}

#[pymethods]
impl LetterCore {
    #[new]
    #[pyo3(signature = (layout, task, tasks, max_episode_steps, semantics=None))]
    fn py_new(
        py: Python<'_>,
        layout: Option<&Bound<'_, PyAny>>,
        task: Option<&Bound<'_, PyAny>>,
        tasks: &Bound<'_, PyAny>,
        max_episode_steps: Option<u64>,
        semantics: Option<&str>,
    ) -> PyResult<LetterCore> {
        let world = load_layout(layout)?;
        let set = load_tasks_over(py, tasks, semantics, &vocab())?;
        let ep = Episode::new(py, set, task, max_episode_steps)?;
        Ok(LetterCore {
            play: Playing::new(world, ep),
        })
    }

    /// Starts an episode: with a random layout, the layout of `seed`; the agent
    /// on cell (0, 0); the start's (empty) label is progressed. Optionally
    /// switches to `task` first. Returns `(obs, info)`.
    #[pyo3(signature = (seed, task=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        task: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Reset<'py>> {
        self.play.reset(py, seed, task)
    }

    /// Takes `action` (0 up, 1 down, 2 left, 3 right). Returns
    /// `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: &Bound<'py, PyAny>) -> PyResult<Stepped<'py>> {
        let a = discrete_action(action, &["up", "down", "left", "right"])?;
        let step = self.play.world.step(&a);
        self.play.stepped(py, step.label)
    }

    /// An independent copy (for `copy.deepcopy` of the environment).
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> LetterCore {
        LetterCore {
            play: self.play.copy(py),
        }
    }

    /// The layout in its text format with the agent `A` where it is now.
    fn render(&self) -> String {
        draw(self.play.world.layout(), self.play.world.position())
    }

    /// A shortest sequence of actions that satisfies the episode's task (before
    /// progression) from the start of the current layout; None when none does.
    fn optimal_path(&mut self, py: Python<'_>) -> PyResult<Option<Vec<usize>>> {
        let world = &self.play.world;
        let alphabet = Alphabet::Labels(world.labels());
        let automaton = {
            let mut l = lock(&self.play.ep.lineage);
            let l = &mut *l;
            Automaton::build(&mut l.store, &l.vocab, &[self.play.ep.task], &alphabet)
                .map_err(|e| errors::automaton_error(&e))?
        };
        let task = automaton.tasks()[0];
        let layout = *world.layout();
        Ok(py.detach(move || optimal_path(&layout, &automaton, task)))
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

    /// Whether the layout is the same at every episode.
    #[getter]
    fn fixed_layout(&self) -> bool {
        self.play.world.fixed_layout()
    }

    /// The world's propositions, in the Rust library's order.
    #[getter]
    fn propositions(&self) -> Vec<String> {
        let v = self.play.world.vocab();
        v.props().map(|p| v.name(p).to_string()).collect()
    }

    /// The current layout in the text format (without the agent).
    #[getter]
    fn layout_text(&self) -> String {
        self.play.world.layout().to_string()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LetterCore>()?;
    m.add("LETTER_COLOURS", COLOURS.to_vec())?;
    m.add("LETTER_ACTIONS", ACTION_NAMES.to_vec())?;
    m.add("LETTER_TIME_LIMIT", TIME_LIMIT)?;
    m.add("LETTER_NUM_FEATURES", NUM_FEATURES)?;
    Ok(())
}
