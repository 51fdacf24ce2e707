//! HRL-E and HRL-L: options with a tabular SMDP meta-controller.
//!
//! One option per object proposition p; the option's policy is a Q-function for
//! `F p` (in the safety experiment its safe version), learned off-policy from every
//! transition like LPOPL's members. The meta-controller is tabular over
//! (environment state, progressed task) — in the craft world the cell (and hour)
//! determines the true propositions — and learns by SMDP Q-learning. An option runs
//! until its proposition holds or the episode ends; options whose proposition
//! already holds are not offered. HRL-L offers only options whose proposition
//! would progress the task to something other than itself and other than false.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::learn::{Member, Obs, QFunctions};
use crate::ltl::{Automaton, Label, Prop, StateId};

use super::flat::{lpopl_successors, subtask_member};
use super::{Agent, Mode};

/// Settings of the meta-controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HrlConfig {
    /// Meta-controller learning rate. [default: 0.7, the paper]
    pub alpha: f64,
    /// Meta-controller exploration. [default: 0.1, the paper]
    pub epsilon: f64,
    /// Initial meta Q-value. [default: 1.0, the paper]
    pub init: f64,
}

impl Default for HrlConfig {
    fn default() -> Self {
        HrlConfig {
            alpha: 0.7,
            epsilon: 0.1,
            init: 1.0,
        }
    }
}

/// The option being executed, and what it has gathered so far.
#[derive(Clone, Copy, Debug, Default)]
struct Running {
    option: Option<usize>,
    meta_state: usize,
    reward: f64,
    discount: f64,
}

/// An HRL agent (HRL-E, or HRL-L with `prune`).
pub struct HrlAgent<Q> {
    options_q: Q,
    option_props: Vec<Prop>,
    option_member: Vec<Member>,
    /// The options' automaton (its classes label the options' transitions).
    options: Automaton,
    /// `useful[q * n + o]`: option o progresses task state q (HRL-L's filter).
    useful: Vec<bool>,
    prune: bool,
    nq: usize,
    /// `meta[(state * nq + q) * n + o]`, grown as environment states appear.
    meta: Vec<f64>,
    cfg: HrlConfig,
    gamma: f64,
    train: Running,
    test: Running,
    offered: Vec<usize>,
    /// What the meta-controller learns from at the step's update: the task's state
    /// after the step and the label and state index of s′.
    recorded: Option<(StateId, Label, usize)>,
}

impl<Q: QFunctions> HrlAgent<Q> {
    /// An agent for the tasks of `automaton` on an environment of `states` dense
    /// states (known so far: the meta-controller's table grows), with one option
    /// per proposition of `option_props`, whose formulas are the tasks of
    /// `options` (in the same order). `options_q` must be built with
    /// [`lpopl_successors`] of `options`, every member learning from every
    /// transition.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        states: usize,
        automaton: &Automaton,
        options: &Automaton,
        option_props: Vec<Prop>,
        options_q: Q,
        cfg: HrlConfig,
        gamma: f64,
        prune: bool,
    ) -> HrlAgent<Q> {
        debug_assert_eq!(options_q.successors(), &lpopl_successors(options));
        let n = option_props.len();
        let nq = automaton.num_states();
        let useful = (0..nq)
            .flat_map(|q| {
                option_props.iter().map(move |&p| {
                    let r = automaton
                        .step(q, Label::single(p))
                        .unwrap_or(Automaton::FALSE);
                    r != q && r != Automaton::FALSE
                })
            })
            .collect();
        HrlAgent {
            option_member: options
                .tasks()
                .iter()
                .map(|&q| Member(subtask_member(q)))
                .collect(),
            options_q,
            options: options.clone(),
            useful,
            prune,
            nq,
            meta: vec![cfg.init; states * nq * n],
            cfg,
            gamma,
            train: Running::default(),
            test: Running::default(),
            offered: Vec::with_capacity(n),
            recorded: None,
            option_props,
        }
    }

    fn n(&self) -> usize {
        self.option_props.len()
    }

    /// Fills `self.offered` with the options offered in env state `s`, task state
    /// `q`, with label `label`.
    fn offer(&mut self, q: StateId, label: Label) {
        self.offered.clear();
        let n = self.n();
        for o in 0..n {
            let holds = label.contains(self.option_props[o]);
            if !holds && (!self.prune || self.useful[q * n + o]) {
                self.offered.push(o);
            }
        }
        if self.offered.is_empty() {
            // Nothing useful is on offer (the task cannot progress by any single
            // proposition): offer every option not already done.
            self.offered
                .extend((0..n).filter(|&o| !label.contains(self.option_props[o])));
        }
        if self.offered.is_empty() {
            self.offered.extend(0..n);
        }
    }

    /// A meta Q-value (the initial value for a state not met yet).
    #[inline]
    fn meta_value(&self, i: usize) -> f64 {
        self.meta.get(i).copied().unwrap_or(self.cfg.init)
    }

    fn best_offered(&self, meta_state: usize, tie: Option<f32>) -> (usize, f64) {
        let n = self.n();
        let v = |o: usize| self.meta_value(meta_state * n + o);
        let best = self
            .offered
            .iter()
            .map(|&o| v(o))
            .fold(f64::NEG_INFINITY, f64::max);
        // The ties, in offer order, counted and then picked without allocating.
        let is_best = |o: &usize| v(*o) == best;
        let ties = self.offered.iter().filter(|o| is_best(o)).count();
        let pick = tie.map_or(0, |r| ((r * ties as f32) as usize).min(ties - 1));
        let option = self.offered.iter().copied().filter(is_best).nth(pick);
        (option.expect("at least one option is offered"), best)
    }

    /// The action for `task` in automaton state `q` at `obs` ([`Agent::act`]).
    fn choose(&mut self, _task: usize, q: StateId, obs: &Obs<'_>, mode: Mode<'_>) -> usize {
        let test = matches!(mode, Mode::Test);
        let running = if test { self.test } else { self.train };
        let done = running
            .option
            .is_none_or(|o| obs.label.contains(self.option_props[o]));
        let mut running = running;
        if done {
            self.offer(q, obs.label);
            let meta_state = obs.state * self.nq + q;
            // In a test the best option; in training it is drawn below.
            let option = self.best_offered(meta_state, None).0;
            running = Running {
                option: Some(option),
                meta_state,
                reward: 0.0,
                discount: 1.0,
            };
        }
        match mode {
            Mode::Test => {
                self.test = running;
                let m = self.option_member[running.option.expect("set above")];
                self.options_q.greedy(m, obs, None)
            }
            Mode::Train { epsilon, rng } => {
                if done {
                    let o = if rng.random::<f64>() < self.cfg.epsilon {
                        self.offered[rng.random_range(0..self.offered.len())]
                    } else {
                        self.best_offered(running.meta_state, Some(rng.random::<f32>()))
                            .0
                    };
                    running.option = Some(o);
                }
                self.train = running;
                let m = self.option_member[running.option.expect("set above")];
                if rng.random::<f64>() < epsilon {
                    rng.random_range(0..self.options_q.num_actions())
                } else {
                    let r = rng.random::<f32>();
                    self.options_q.greedy(m, obs, Some(r))
                }
            }
        }
    }
}

impl<Q: QFunctions> Agent for HrlAgent<Q> {
    fn needs_features(&self) -> bool {
        self.options_q.needs_features()
    }

    fn one_pass_serves_all(&self) -> bool {
        self.options_q.one_pass_serves_all()
    }

    fn begin(&mut self, _task: usize, _q: StateId, _obs: &Obs<'_>, test: bool) {
        let slot = if test {
            &mut self.test
        } else {
            &mut self.train
        };
        *slot = Running::default();
    }

    fn act(&mut self, task: usize, q: StateId, obs: &Obs<'_>, mode: Mode<'_>, action: &mut usize) {
        *action = self.choose(task, q, obs, mode);
    }

    /// The options learn off-policy from every transition whose label the options'
    /// automaton knows.
    fn record(
        &mut self,
        _task: usize,
        _q: StateId,
        obs: &Obs<'_>,
        action: &usize,
        obs2: &Obs<'_>,
        _class: u32,
        q2: StateId,
    ) {
        let current = self
            .train
            .option
            .map_or(Member(0), |o| self.option_member[o]);
        if let Some(c) = self.options.class_of(obs2.label) {
            self.options_q.record(obs, *action, obs2, c as u32, current);
        }
        self.recorded = Some((q2, obs2.label, obs2.state));
    }

    /// The options' learner, then the meta-controller (SMDP Q-learning, when the
    /// option under way ends).
    fn update(&mut self, _task: usize, _q: StateId) {
        let Some((q2, label2, state2)) = self.recorded.take() else {
            return;
        };
        let Some(o) = self.train.option else {
            return;
        };
        self.options_q.update(self.option_member[o]);
        let r = if q2 == Automaton::TRUE { 1.0 } else { 0.0 };
        self.train.reward += self.train.discount * r;
        self.train.discount *= self.gamma;
        let terminal = Automaton::is_terminal(q2);
        if terminal || label2.contains(self.option_props[o]) {
            let bootstrap = if terminal {
                0.0
            } else {
                self.offer(q2, label2);
                let m2 = state2 * self.nq + q2;
                self.train.discount * self.best_offered(m2, None).1
            };
            let i = self.train.meta_state * self.n() + o;
            if i >= self.meta.len() {
                // A state met for the first time: grow by whole states.
                let row = self.nq * self.n();
                self.meta.resize((i / row + 1) * row, self.cfg.init);
            }
            let target = self.train.reward + bootstrap;
            self.meta[i] += self.cfg.alpha * (target - self.meta[i]);
            self.train.option = None;
        }
    }

    fn num_members(&self) -> usize {
        self.options_q.members()
    }

    fn save(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        use crate::checkpoint as ck;
        self.options_q.save(w)?;
        ck::put_f64s(w, &self.meta)?;
        let t = self.train;
        ck::put_u64(w, t.option.map_or(u64::MAX, |o| o as u64))?;
        ck::put_u64(w, t.meta_state as u64)?;
        ck::put_f64(w, t.reward)?;
        ck::put_f64(w, t.discount)
    }

    fn export_weights(&self, dir: &std::path::Path) -> std::io::Result<()> {
        self.options_q.export_weights(dir)
    }

    fn load(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<()> {
        use crate::checkpoint as ck;
        self.options_q.load(r)?;
        let meta = ck::get_f64s(r)?;
        let row = self.nq * self.n();
        if meta.len() < self.meta.len() || !meta.len().is_multiple_of(row.max(1)) {
            return Err(ck::invalid(format!(
                "{} meta values where at least {} (a multiple of {row}) expected",
                meta.len(),
                self.meta.len()
            )));
        }
        self.meta = meta;
        let option = match ck::get_u64(r)? {
            u64::MAX => None,
            o if (o as usize) < self.n() => Some(o as usize),
            _ => return Err(ck::invalid("option out of range")),
        };
        let meta_state = ck::get_u64(r)? as usize;
        if option.is_some() && meta_state * self.n() >= self.meta.len().max(1) {
            return Err(ck::invalid("meta state out of range"));
        }
        self.train = Running {
            option,
            meta_state,
            reward: ck::get_f64(r)?,
            discount: ck::get_f64(r)?,
        };
        Ok(())
    }
}
