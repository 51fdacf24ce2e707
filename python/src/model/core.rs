//! The learner state a `Model` drives, [`Core`]: the world, the resolved
//! configuration, the task setup and the agent, with training, prediction on the
//! formulas learned, saving and loading. Composition on formulas not learned is
//! in `composing.rs`.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::Context;
use numpy::PyReadonlyArray1;
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;

use lpopl::algo::{self, Agent, Interrupted, Mode};
use lpopl::env::Env;
use lpopl::experiment::agents::{build_agent, written_config};
use lpopl::experiment::run_folder::write_atomic;
use lpopl::experiment::saved::{load_agent_in, save_agent};
use lpopl::experiment::train::{run_in, RunOptions};
use lpopl::experiment::world::{Setup, World};
use lpopl::learn::Obs;
use lpopl::ltl::{Automaton, Label, Names, StateId};
use lpopl::run::{RunConfig, CONFIG_FILE};

use super::adapter::{load_states, py_error, save_states, PyAction, PyEnv};
use super::world::PyWorld;
use crate::compose::{Composition, Running};
use crate::progress::{progress_bar, Feedback};

/// A learner on a Python environment with actions `A` (see python/lpopl/model.py).
pub(crate) struct Core<A: PyAction> {
    pub(crate) world: PyWorld<A>,
    pub(crate) cfg: RunConfig,
    pub(crate) setup: Setup<PyEnv<A>>,
    pub(crate) agent: Box<dyn Agent<A>>,
    /// The automaton state and task of the last `predict` (HRL keeps its option
    /// while they stay).
    last: Option<(StateId, usize)>,
    /// The compositions built so far, one per formula (see `compose.rs`).
    pub(crate) comps: Vec<Composition<PyEnv<A>>>,
    /// The option under way in a composed `predict`.
    pub(crate) running: Option<Running>,
}

/// The arguments of `Model.learn` (see `LPOPL.learn`).
pub(crate) struct Training {
    pub(crate) total_timesteps: u64,
    pub(crate) test_every: Option<u64>,
    pub(crate) test_steps: Option<u64>,
    pub(crate) out: Option<PathBuf>,
    pub(crate) callback: Option<Py<PyAny>>,
    pub(crate) progress: bool,
    pub(crate) fresh: bool,
    pub(crate) save: bool,
}

impl<A: PyAction> Core<A> {
    /// A new learner on `world` with the settings `cfg`.
    pub(crate) fn build(py: Python<'_>, world: PyWorld<A>, cfg: RunConfig) -> PyResult<Core<A>> {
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

    /// The learner saved in `dir`, on `world`.
    pub(crate) fn load(py: Python<'_>, world: PyWorld<A>, dir: &Path) -> PyResult<Core<A>> {
        let (cfg, setup, agent) = load_agent_in(&world, dir, |_| {})
            .and_then(|r| load_states(py, world.adapter(), dir).map(|()| r))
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

    /// Trains as `t` says; returns the test points `(step, scores)`.
    pub(crate) fn learn(&mut self, py: Python<'_>, t: Training) -> PyResult<Vec<(u64, Vec<f64>)>> {
        let Training {
            total_timesteps,
            test_every,
            test_steps,
            out,
            callback,
            progress,
            fresh,
            save,
        } = t;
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
                        save_states(py, self.world.adapter(), dir)?;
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

    /// The greedy action for `formula` at an observation (see `Model.predict`).
    pub(crate) fn predict<'py>(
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

    /// Writes the model into `dir` as `lpopl train --save` does.
    pub(crate) fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        let r = (|| -> anyhow::Result<()> {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            write_atomic(&dir.join(CONFIG_FILE), self.cfg.to_toml().as_bytes())?;
            save_agent(&dir, &self.setup.problem.automaton, self.agent.as_ref())?;
            save_states(py, self.world.adapter(), &dir)
        })();
        r.map_err(|e| py_error(py, &e))
    }

    /// The sub-tasks' formulas.
    pub(crate) fn subtasks(&self) -> Vec<String> {
        let a = &self.setup.problem.automaton;
        a.subtasks().map(|q| a.states()[q].text.clone()).collect()
    }
}
