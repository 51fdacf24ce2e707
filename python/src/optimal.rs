//! Exact optimal step counts and values, as `lpopl optimal`.

use pyo3::prelude::*;

use lpopl::env::craft::{CraftConfig, CraftWorld, IS_NIGHT};
use lpopl::eval::optimal::{task_optima, TaskOptimum};
use lpopl::ltl::Label;

use crate::craft::{load_map, load_tasks};
use crate::errors;

fn optima(
    py: Python<'_>,
    map: &Bound<'_, PyAny>,
    tasks: &Bound<'_, PyAny>,
    gamma: f64,
    slip: f64,
    clock: Option<bool>,
    semantics: Option<&str>,
) -> PyResult<Vec<TaskOptimum>> {
    let mut set = load_tasks(py, tasks, semantics)?;
    let map = load_map(map)?;
    let fs = set.formulas();
    let mask = Label(fs.iter().fold(0, |m, &f| m | set.store.props(f).0));
    let config = CraftConfig {
        clock: clock.unwrap_or(mask.contains(IS_NIGHT)),
        slip,
    };
    let world = CraftWorld::new(map, config).map_err(|e| errors::config_error(&e))?;
    py.detach(move || task_optima(&world, &mut set.store, &set.vocab, &fs, gamma, slip > 0.0))
        .map_err(|e| errors::automaton_error(&e))
}

/// The fewest steps that satisfy each task on a craft map, by exact search over
/// cell × clock × progressed formula; ``None`` where no sequence of actions does.
/// The same numbers as ``lpopl optimal --tasks TASKS --map MAP --json``.
///
/// ``map``: 0–9 (the paper's maps) or a map file. ``tasks``: a set's name
/// (``"sequence"``, ``"interleaving"``, ``"safety"``), a task file, or a list of
/// formulas (Formula or strings over the craft world's propositions or their
/// one-letter aliases). ``slip``: the probability that another action happens
/// instead [default: 0.0]. ``clock``: the day/night clock [default: on iff a task
/// mentions ``is_night``]. The start state's label counts: a task it satisfies
/// takes 0 steps. ``semantics``: ``"cosafe"`` or ``"ltlf"`` (``--semantics``)
/// [default: ``"cosafe"``].
#[pyfunction]
#[pyo3(signature = (map, tasks, slip=0.0, clock=None, semantics=None))]
fn optimal_steps(
    py: Python<'_>,
    map: &Bound<'_, PyAny>,
    tasks: &Bound<'_, PyAny>,
    slip: f64,
    clock: Option<bool>,
    semantics: Option<&str>,
) -> PyResult<Vec<Option<u32>>> {
    Ok(optima(py, map, tasks, 0.9, slip, clock, semantics)?
        .into_iter()
        .map(|o| o.steps)
        .collect())
}

/// The optimal discounted value of each task on a craft map (the ``value`` of
/// ``lpopl optimal --json`` for ``gamma=0.9``): ``gamma**(t-1)`` for the fewest
/// steps ``t`` (1 for ``t = 0``, 0 when unsatisfiable) without slip, by value
/// iteration with slip. Arguments as ``optimal_steps``; ``gamma`` [default: 0.9,
/// the paper's discount].
#[pyfunction]
#[pyo3(signature = (map, tasks, gamma=0.9, slip=0.0, clock=None, semantics=None))]
#[allow(clippy::too_many_arguments)]
fn optimal_values(
    py: Python<'_>,
    map: &Bound<'_, PyAny>,
    tasks: &Bound<'_, PyAny>,
    gamma: f64,
    slip: f64,
    clock: Option<bool>,
    semantics: Option<&str>,
) -> PyResult<Vec<f64>> {
    if !(gamma > 0.0 && gamma <= 1.0) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "gamma {gamma} is not in (0, 1]"
        )));
    }
    Ok(optima(py, map, tasks, gamma, slip, clock, semantics)?
        .into_iter()
        .map(|o| o.value)
        .collect())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(optimal_steps, m)?)?;
    m.add_function(wrap_pyfunction!(optimal_values, m)?)?;
    Ok(())
}
