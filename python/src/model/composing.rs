//! Composition from a `Model` (see `compose.rs`; the options are the members'
//! greedy policies: a Q-function's greedy action, or a SAC actor's mean): the
//! arguments of `compose_predict` and `compose_plan` ([`Query`]), and the
//! [`Core`] methods behind them, for either kind of action, which build or find
//! the composition of a formula and run or show its plan.

use numpy::PyReadonlyArray1;
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use lpopl::algo::flat::member_subtask;
use lpopl::algo::{Agent, Algo, Mode};
use lpopl::compose::rollout::{RolloutConfig, RolloutPlanner};
use lpopl::env::craft::CraftWorld;
use lpopl::env::Env;
use lpopl::experiment::transfer::match_subtasks_in;
use lpopl::learn::Obs;
use lpopl::ltl::{Automaton, FormulaId, Label, Names, StateId};

use super::adapter::{py_error, PyAction, PyEnv};
use super::core::Core;
use crate::compose::{self as comp, ComposeAction, Composition, Exact, Running, Source};
use crate::craft::CraftCore;

/// The arguments of a composition call (`Model.compose_predict` and
/// `Model.compose_plan`): the observation as `features`, dense `state` and label
/// `bits`; the `formula`; `craft`, the craft world's core for exact exit models
/// (with `craft_state`, the world state); `here`, an adapter around the
/// environment to copy for rollouts; the rollouts' count and depth; and
/// `labels`, the label bits the environment's states can have, if it says so.
pub(crate) struct Query<'a, 'py> {
    pub(crate) features: Option<PyReadonlyArray1<'py, f32>>,
    pub(crate) state: usize,
    pub(crate) bits: u64,
    pub(crate) formula: &'a str,
    pub(crate) craft: Option<PyRef<'py, CraftCore>>,
    pub(crate) craft_state: Option<usize>,
    pub(crate) here: Option<Py<PyAny>>,
    pub(crate) rollouts: u32,
    pub(crate) depth: u32,
    pub(crate) labels: Option<Vec<u64>>,
}

impl Query<'_, '_> {
    /// The labels the environment's states can have (sorted), if it says: they
    /// must hold the observation's.
    fn label_set(&self) -> PyResult<Option<Vec<Label>>> {
        let Some(bits) = &self.labels else {
            return Ok(None);
        };
        let mut ls: Vec<Label> = bits.iter().map(|&b| Label(b)).collect();
        ls.sort_unstable();
        ls.dedup();
        if ls.binary_search(&Label(self.bits)).is_err() {
            return Err(PyValueError::new_err(format!(
                "the environment's possible_labels lack the label of the observation \
                 (bits {:#b}): they must list every label its states can have",
                self.bits
            )));
        }
        Ok(Some(ls))
    }
}

/// `agent` as the exact source takes it (an exact composition is built for
/// discrete actions only).
fn discrete_agent<A: ComposeAction>(agent: &mut dyn Agent<A>) -> PyResult<&mut dyn Agent> {
    A::discrete_agent(agent).ok_or_else(|| {
        PyValueError::new_err("exact composition on the craft world takes discrete actions")
    })
}

impl<A: PyAction + ComposeAction> Core<A> {
    /// Composition needs LPOPL's one Q-function per sub-task.
    fn check_composable(&self) -> PyResult<()> {
        if self.cfg.algo != Algo::Lpopl {
            return Err(PyValueError::new_err(format!(
                "composition needs an LPOPL model: {} has no Q-function per sub-task to \
                 run as an option (pass compose=False)",
                self.cfg.algo.name()
            )));
        }
        Ok(())
    }

    /// Whether the model's propositions are the craft world's, in its order (the
    /// labels of the world are then the model's).
    fn craft_vocab(&self) -> bool {
        let v = &self.setup.tasks.vocab;
        let c = lpopl::env::craft::vocab();
        v.len() == c.len()
            && v.props()
                .zip(c.props())
                .all(|(a, b)| v.name(a) == c.name(b))
    }

    /// The composition that holds `formula` (parsed in the model's store) as a
    /// state, built with the model's sub-tasks if there is none yet: exact on
    /// `craft`, else from rollouts (`rcfg`), over the `labels` the environment
    /// can have if known. Returns it and the formula's state.
    fn composition(
        &mut self,
        py: Python<'_>,
        formula: &str,
        craft: Option<CraftWorld>,
        rcfg: RolloutConfig,
        labels: Option<Vec<Label>>,
    ) -> PyResult<(usize, StateId)> {
        let p = &mut self.setup;
        let f: FormulaId = lpopl::ltl::parse_formula(
            formula,
            &mut Names::Known(&p.tasks.vocab),
            &mut p.tasks.store,
        )
        .map_err(|e| crate::errors::ltl_error(py, &e, None))?;
        let exact = craft.is_some();
        let labels = match &craft {
            Some(w) => Some(w.labels()),
            None => labels,
        };
        // The composition of the episode under way first: the task's later
        // formulas are its states, and may be another composition's too.
        let running = self.running.as_ref().map(|r| r.comp);
        let order = running.into_iter().chain(0..self.comps.len());
        for (i, c) in order.map(|i| (i, &self.comps[i])) {
            let same = match &c.source {
                Source::Exact(_) => exact,
                Source::Rollout(r) => !exact && r.rollout_config() == rcfg && c.labels == labels,
            };
            if let (true, Some(q)) = (same, c.matching.automaton.state_of(f)) {
                return Ok((i, q));
            }
        }
        let old_auto = &p.problem.automaton;
        let old: Vec<FormulaId> = old_auto
            .subtasks()
            .map(|q| old_auto.states()[q].formula)
            .collect();
        let matching = match_subtasks_in(
            &mut p.tasks.store,
            &p.tasks.vocab,
            labels.as_deref(),
            &old,
            &[f],
        )
        .map_err(|e| py_error(py, &e))?;
        let q = matching.new[0];
        let ccfg = comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps);
        let source = match craft {
            Some(w) => Source::Exact(Box::new(Exact::new(w))),
            None => Source::Rollout(Box::new(RolloutPlanner::new(
                matching.automaton.clone(),
                matching.learned.clone(),
                ccfg,
                rcfg,
            ))),
        };
        self.comps.push(Composition {
            matching,
            source,
            labels,
        });
        Ok((self.comps.len() - 1, q))
    }

    /// The craft world to compose exactly on, when `craft` is given, the
    /// model's actions are discrete and its propositions the world's.
    fn exact_world(&self, craft: Option<PyRef<'_, CraftCore>>) -> Option<CraftWorld> {
        craft
            .filter(|_| A::DISCRETE && self.craft_vocab())
            .map(|c| c.world().clone())
    }

    /// The sampled state of the observation in the environment `here` (an
    /// adapter around it), for rollouts.
    fn sampled_state(
        &mut self,
        py: Python<'_>,
        ci: usize,
        here: Option<&Py<PyAny>>,
        features: Vec<f32>,
        state: usize,
        bits: u64,
    ) -> PyResult<usize> {
        let here = here.ok_or_else(|| {
            PyValueError::new_err("composition by rollouts needs the environment to copy (env=)")
        })?;
        let env = PyEnv::<A>::at(py, here, &self.setup.tasks.vocab, features, state, bits)
            .map_err(|e| py_error(py, &e))?;
        let Source::Rollout(r) = &mut self.comps[ci].source else {
            unreachable!("a rollout composition")
        };
        r.state_of(&env).map_err(|e| py_error(py, &e))
    }

    /// The greedy action for `q.formula` by composition (see `compose.rs`): the
    /// running option's, or the plan's choice from here; an int, or a float32
    /// array for a box.
    pub(crate) fn compose_predict<'py>(
        &mut self,
        py: Python<'py>,
        mut q: Query<'_, '_>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.check_composable()?;
        let fs = comp::features_of(q.features.take());
        let nf = self.setup.problem.env.num_features();
        if self.agent.needs_features() && fs.len() != nf {
            return Err(PyValueError::new_err(format!(
                "{} features where the model takes {nf}",
                fs.len()
            )));
        }
        let world = self.exact_world(q.craft.take());
        if world.is_some() && q.craft_state.is_none() {
            return Err(PyValueError::new_err(
                "exact composition on the craft world needs the world state: pass info \
                 (CraftEnv's info[\"state\"])",
            ));
        }
        let rcfg = comp::rollout_config(q.rollouts.max(1), q.depth.max(1), self.cfg.train.seed);
        let (ci, u) = self.composition(py, q.formula, world, rcfg, q.label_set()?)?;
        if Automaton::is_terminal(u) {
            return Err(PyValueError::new_err(format!(
                "`{}` is already {}: there is no action to choose",
                q.formula,
                if u == Automaton::TRUE {
                    "true"
                } else {
                    "false"
                }
            )));
        }
        let obs = Obs {
            state: q.state,
            label: Label(q.bits),
            features: &fs,
        };
        // Covered from here: the task's own sub-tasks, as without composition —
        // unless the episode is composed already: then the plan goes on (the
        // member of `u` is one of its options), as `lpopl eval --tasks` runs it.
        let m = &self.comps[ci].matching;
        let composing = self.running.as_ref().is_some_and(|r| r.comp == ci);
        if let Some(member) = m.learned[u].filter(|_| !composing && m.coverage(u).covered()) {
            self.running = None;
            let mut action = A::default();
            self.agent
                .act(0, member_subtask(member), &obs, Mode::Test, &mut action);
            return action.to_py(py);
        }
        let (o, k) = match self.continued_option(ci, u, q.bits, q.craft_state) {
            Some(pick) => pick,
            None => (self.chosen_option(py, ci, u, &q, &fs)?, 0),
        };
        let m = self.comps[ci].matching.learned[o].expect("an option is learned");
        let mut action = A::default();
        self.agent
            .act(0, member_subtask(m), &obs, Mode::Test, &mut action);
        self.running = Some(Running {
            comp: ci,
            u,
            o,
            k,
            last: q.craft_state.zip(action.index()),
        });
        action.to_py(py)
    }

    /// The option under way and its steps, when it goes on: while the task stays
    /// in `u` (of composition `ci`), the option's own formula goes on after the
    /// label `bits`, and its steps are below the limit. The option under way is
    /// forgotten either way.
    fn continued_option(
        &mut self,
        ci: usize,
        u: StateId,
        bits: u64,
        craft_state: Option<usize>,
    ) -> Option<(StateId, u32)> {
        let r = self.running.take()?;
        let c = &self.comps[ci];
        let a = &c.matching.automaton;
        let learned = &c.matching.learned;
        let class = a.class_of(Label(bits));
        let limit =
            comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps).option_steps;
        // On the craft world, a state the last action cannot lead to is a new
        // episode.
        let follows = match (&c.source, r.last, craft_state) {
            (Source::Exact(ex), Some((s0, a0)), Some(s)) => {
                let mut next = Vec::new();
                lpopl::env::Model::successors(&ex.world, s0, a0, &mut next);
                next.iter().any(|&(t, p)| t == s && p > 0.0)
            }
            _ => true,
        };
        if r.comp != ci || r.u != u || !follows {
            return None;
        }
        let o2 = a.next(r.o, class?);
        (!Automaton::is_terminal(o2) && learned[o2].is_some() && r.k + 1 < limit)
            .then_some((o2, r.k + 1))
    }

    /// The option the plan chooses at `u` (of composition `ci`) from the
    /// observation of `q` (features `fs`): exactly on the craft world, else from
    /// rollouts in a copy of `q.here`.
    fn chosen_option(
        &mut self,
        py: Python<'_>,
        ci: usize,
        u: StateId,
        q: &Query<'_, '_>,
        fs: &[f32],
    ) -> PyResult<StateId> {
        let ccfg = comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps);
        let choice = match q.craft_state {
            Some(s) if matches!(self.comps[ci].source, Source::Exact(_)) => {
                let c = &mut self.comps[ci];
                let Source::Exact(ex) = &mut c.source else {
                    unreachable!()
                };
                let adapter = self.world.adapter();
                let agent = discrete_agent(self.agent.as_mut())?;
                comp::exact_choice(ex, &c.matching, agent, adapter, ccfg, u, s)?
            }
            _ => {
                let s =
                    self.sampled_state(py, ci, q.here.as_ref(), fs.to_vec(), q.state, q.bits)?;
                let Source::Rollout(r) = &mut self.comps[ci].source else {
                    unreachable!("a rollout composition")
                };
                comp::rollout_choice(r, self.agent.as_mut(), u, s).map_err(|e| py_error(py, &e))?
            }
        };
        choice.ok_or_else(|| {
            PyKeyError::new_err(format!(
                "no composed plan for `{}` from here: no sequence of the model's \
                 sub-tasks satisfies it without a risk of falsifying it \
                 (model.plan(formula) shows the missing edges)",
                q.formula
            ))
        })
    }

    /// The plan for `q.formula` from the observation of `q` (see `model.plan`).
    pub(crate) fn compose_plan<'py>(
        &mut self,
        py: Python<'py>,
        mut q: Query<'_, 'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.check_composable()?;
        let fs = comp::features_of(q.features.take());
        let world = self.exact_world(q.craft.take());
        let s0 = world.as_ref().map(|w| {
            q.craft_state
                .unwrap_or_else(|| lpopl::env::Model::start_state(w))
        });
        let rcfg = comp::rollout_config(q.rollouts.max(1), q.depth.max(1), self.cfg.train.seed);
        let (ci, u) = self.composition(py, q.formula, world, rcfg, q.label_set()?)?;
        let covered = {
            let m = &self.comps[ci].matching;
            !Automaton::is_terminal(u) && m.learned[u].is_some() && m.coverage(u).covered()
        };
        if Automaton::is_terminal(u) || covered {
            return self.learned_plan(py, q.formula, ci, u, covered, s0.is_some());
        }
        let (view, exact, r) = match s0 {
            Some(s0) => {
                let ccfg = comp::compose_config(self.cfg.train.gamma, self.cfg.train.test_steps);
                let c = &mut self.comps[ci];
                let Source::Exact(ex) = &mut c.source else {
                    unreachable!()
                };
                let v = comp::exact_plan(
                    ex,
                    &c.matching,
                    discrete_agent(self.agent.as_mut())?,
                    self.world.adapter(),
                    ccfg,
                    u,
                    s0,
                )?;
                (v, true, None)
            }
            None => {
                let s = self.sampled_state(py, ci, q.here.as_ref(), fs, q.state, q.bits)?;
                let Source::Rollout(r) = &mut self.comps[ci].source else {
                    unreachable!("a rollout composition")
                };
                let v = comp::rollout_plan(r, self.agent.as_mut(), u, s)
                    .map_err(|e| py_error(py, &e))?;
                (v, false, Some(rcfg))
            }
        };
        let counts = match &self.comps[ci].source {
            Source::Exact(_) => (0, 0),
            Source::Rollout(r) => (r.num_models(), r.rollouts_run),
        };
        let kind = if view.value > 0.0 { "composed" } else { "none" };
        comp::plan_dict(
            py,
            q.formula,
            &self.comps[ci].matching,
            kind,
            Some(&view),
            exact,
            r,
            counts,
        )
    }

    /// The plan of a formula that needs none (state `u` of composition `ci`):
    /// already decided (a terminal `u`), or `covered` by the model's own
    /// sub-tasks, each then a state of the plan.
    fn learned_plan<'py>(
        &self,
        py: Python<'py>,
        formula: &str,
        ci: usize,
        u: StateId,
        covered: bool,
        exact: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.comps[ci];
        let d = comp::plan_dict(
            py,
            formula,
            &c.matching,
            if covered { "learned" } else { "none" },
            None,
            exact,
            None,
            (0, 0),
        )?;
        if covered {
            let states = PyList::empty(py);
            for q in c.matching.coverage(u).subtasks {
                let r = PyDict::new(py);
                let t = c.matching.text(q).to_string();
                r.set_item("formula", &t)?;
                r.set_item("allowed", vec![t.clone()])?;
                r.set_item("chosen", vec![t])?;
                r.set_item("value", py.None())?;
                states.append(r)?;
            }
            d.set_item("states", states)?;
        }
        Ok(d)
    }
}
