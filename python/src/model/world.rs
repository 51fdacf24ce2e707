//! The world of a Python environment, [`PyWorld`]: how the library's training
//! loop and run folder set up the tasks, the automaton and the [`PyEnv`] of an
//! adapter (see `adapter.rs`).

use pyo3::prelude::*;

use lpopl::algo::Problem;
use lpopl::eval::optimal::value_of_steps;
use lpopl::experiment::world::{load_run_tasks, Setup, World};
use lpopl::ltl::{Alphabet, Automaton, Label, TaskSet, Vocab};
use lpopl::run::RunConfig;

use super::adapter::{EnvFailed, PyAction, PyEnv};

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

impl<A> PyWorld<A> {
    /// The world of `adapter`, with the propositions `vocab` in bit order (None:
    /// in order of appearance) and the tasks' fewest steps `optimal`, if known.
    pub(crate) fn new(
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

    /// The adapter around the environment.
    pub(crate) fn adapter(&self) -> &Py<PyAny> {
        &self.adapter
    }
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
