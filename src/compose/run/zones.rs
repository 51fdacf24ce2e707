//! `lpopl eval --tasks` on a zones run, by the field's protocol: every episode
//! on its own layout, at most [`RANDOM_TIME_LIMIT`] steps, scored against the
//! exact optimum of its task on that layout ([`task_bounds`]).
//!
//! On a run with `map = "random"`, episode `e` (of every task alike) is on the
//! layout `field:s` of the `e`-th seed `s` of stream 1 of the ChaCha8 generator
//! keyed by the run's seed, the seeds the letter protocol uses: training draws
//! its episodes' seeds from stream 0 of that key and tests on `field:<seed>`, so
//! no training episode drew them (but with probability below `n · m / 2^64`). On
//! a fixed layout every episode is on it.
//!
//! Tasks covered by the agent's sub-tasks run on their members; the others are
//! composed by rollouts ([`RolloutPlanner`] on a copy of the world in its state,
//! the members' test policies the actor's mean): the world and the policies are
//! deterministic, so one rollout of an option is its exit, exactly. Each
//! episode gets its own planner.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, ensure, Result};

use super::protocol::{blank, count_steps, eval_seeds, finish};
use super::{learned_episode, ComposeReport, EvalOptions, TaskOutcome, Work};
use crate::algo::{self, Problem, TrainConfig};
use crate::compose::rollout::{AgentActs, RolloutConfig, RolloutPlanner};
use crate::compose::{Outcome, Rule};
use crate::env::zones::optimum::task_bounds;
use crate::env::zones::reference::value_of;
use crate::env::zones::{vocab, Layout, ZonesWorld, RANDOM_TIME_LIMIT};
use crate::experiment::saved::load_agent_in;
use crate::experiment::transfer::{match_new_tasks_in, NewTasks, Through};
use crate::experiment::zones::{evaluate_on, Zones};

/// The rollout settings of a zones evaluation: one rollout per exit (the world
/// and the policies are deterministic), `depth` options ahead, leaves valued as
/// if each task edge left took `leaf_steps` steps, a running option interrupted
/// every `interrupt_every` steps (0: never).
pub fn zones_rollouts(depth: u32, leaf_steps: u32, interrupt_every: u32) -> RolloutConfig {
    RolloutConfig {
        rollouts: 1,
        depth,
        seed: 0,
        leaf_steps,
        interrupt_every,
    }
}

/// Evaluates the LPOPL agent saved in the zones run `dir` on `tasks` by the
/// protocol of the module doc, on the layouts `map` says if given (else the
/// run's), composing with the rollout settings `rcfg` ([`zones_rollouts`]).
pub fn zones_eval(
    dir: &Path,
    tasks: &str,
    map: Option<&str>,
    opts: EvalOptions,
    rcfg: RolloutConfig,
) -> Result<ComposeReport> {
    let start = Instant::now();
    ensure!(opts.episodes >= 1, "--episodes must be at least 1");
    ensure!(
        opts.slip.is_none(),
        "--slip is for craft-world runs: the zones world's moves are deterministic"
    );
    if opts.rule != Rule::Safe {
        bail!(
            "--compose relaxed matches options over an enumerable world's exact exit models; \
             a zones run composes by rollouts under the safe rule"
        );
    }
    if opts.interrupt.is_some() {
        bail!(
            "--interrupt is for the exact planners of the craft and letter worlds; a zones run \
             interrupts an option every K steps with --interrupt-every K"
        );
    }
    ensure!(rcfg.depth >= 1, "--depth must be at least 1");
    let opts = opts.world_defaults(false, true);
    let (cfg, mut setup, mut agent) = load_agent_in(&Zones, dir, |cfg| {
        if let Some(m) = map {
            evaluate_on(cfg, m);
        }
    })?;
    let env0 = setup.problem.env.clone();
    let labels = env0.labels();
    let new = match_new_tasks_in(&cfg, &mut setup, &vocab(), &labels, tasks, dir, |_| Ok(()))?;
    let fixed = env0.fixed_layout();
    let test_steps = u32::try_from(cfg.train.test_steps).unwrap_or(u32::MAX);
    let max_steps = if fixed {
        test_steps
    } else {
        test_steps.min(RANDOM_TIME_LIMIT)
    };
    let mut run = Episodes {
        problem: Problem::new(env0, new.matching.automaton.clone(), Vec::new()),
        new: &new,
        train: &cfg.train,
        opts,
        rcfg,
        max_steps,
        features: Vec::new(),
        work: Work::default(),
    };
    let mut out: Vec<TaskOutcome> = new.set.tasks.iter().map(|t| blank(&t.source)).collect();
    for (e, &seed) in eval_seeds(cfg.train.seed, opts.episodes).iter().enumerate() {
        let layout = if fixed {
            run.problem.env.layout().clone()
        } else {
            Layout::field(seed)
        };
        for (i, t) in out.iter_mut().enumerate() {
            run.task(agent.as_mut(), t, (e as u32, seed), &layout, i)?;
        }
    }
    let work = run.work;
    let mut r = finish(opts, out, work, fixed, start);
    r.interrupt = rcfg.interrupt_every > 0;
    Ok(r)
}

/// What the episodes of a zones evaluation share.
struct Episodes<'a> {
    /// The world and the new tasks' automaton, for the learned runs.
    problem: Problem<ZonesWorld>,
    new: &'a NewTasks,
    train: &'a TrainConfig,
    opts: EvalOptions,
    rcfg: RolloutConfig,
    max_steps: u32,
    features: Vec<f32>,
    work: Work,
}

impl Episodes<'_> {
    /// Runs episode `e` (of layout seed `seed`, on `layout`) of the `i`-th new
    /// task and records it in `t`.
    fn task(
        &mut self,
        agent: &mut dyn algo::Agent<Vec<f32>>,
        t: &mut TaskOutcome,
        (e, seed): (u32, u64),
        layout: &Layout,
        i: usize,
    ) -> Result<()> {
        let (new, q0) = (self.new, self.new.matching.new[i]);
        let automaton = &self.problem.automaton;
        let optimal = task_bounds(layout, automaton, q0, self.max_steps).scoring_steps();
        let best = value_of(optimal, self.train.gamma);
        if e == 0 {
            t.optimal_steps = optimal;
        }
        let mut env = self.problem.env.clone();
        let (outcome, steps, reward) = if new.matching.coverage(q0).covered() {
            t.plan = "learned";
            let mut through = Through {
                agent,
                state: new.state.clone(),
            };
            learned_episode(
                &self.problem,
                &mut through,
                self.train,
                &mut env,
                &mut self.features,
                new.old.len() + i,
                seed,
                |_| {},
            )?
        } else {
            let ccfg = self.opts.compose_config(self.train.gamma, self.max_steps);
            let learned = new.matching.learned.clone();
            let mut planner = RolloutPlanner::new(automaton.clone(), learned, ccfg, self.rcfg);
            let mut greedy = AgentActs::new(agent);
            env.reset(seed);
            let u = self.problem.advance(q0, env.label());
            let s0 = planner.state_of(&env)?;
            let v = planner.plan(&mut greedy, u, s0)?;
            if e == 0 {
                t.planned_score = Some(algo::normalise(v, best));
            }
            let r = if v > 0.0 {
                t.plan = "composed";
                let ep = planner.run(&mut greedy, &mut env, seed, q0, self.max_steps, |_| {})?;
                (ep.outcome, ep.steps, ep.reward)
            } else {
                if optimal.is_none() {
                    t.missing = vec!["(the task cannot be satisfied on this layout)".to_string()];
                } else if t.plan == "none" && t.missing.is_empty() {
                    let m = &new.matching;
                    t.missing = planner
                        .missing_edges(u)
                        .into_iter()
                        .map(|(a, b)| format!("{} → {}", m.text(a), m.text(b)))
                        .collect();
                }
                (Outcome::NoPlan, 0, 0.0)
            };
            self.work.add(Work {
                models: planner.num_models(),
                pairs: planner.num_states(),
                exit_seconds: planner.exit_seconds,
                plan_seconds: planner.plan_seconds,
            });
            r
        };
        t.record(e, outcome, steps, reward, best, self.opts.episodes);
        count_steps(t, outcome, steps, optimal);
        Ok(())
    }
}
