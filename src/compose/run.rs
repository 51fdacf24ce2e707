//! `lpopl eval --tasks` with composition: every new task that the agent covers
//! runs on its learned sub-tasks as without composition; the others are planned
//! for with the agent's sub-tasks as options ([`super::Composer`]).

use std::path::Path;
use std::time::Instant;

use anyhow::{ensure, Context, Result};
use serde::Serialize;

use super::{ComposeConfig, Composer, Greedy, Outcome, Rule};
use crate::algo::{self, Agent, Mode, Problem};
use crate::env::craft::{CraftConfig, CraftWorld};
use crate::env::{Env, Model};
use crate::eval::optimal::{optimal_steps, optimal_value, value_of_steps};
use crate::experiment::saved::load_agent;
use crate::experiment::transfer::{match_new_tasks, NewTasks, Through};
use crate::learn::Obs;
use crate::ltl::Automaton;

/// The greedy actions of an LPOPL agent's members, read at any state of the craft
/// world (placed there for the features), and cached.
pub struct AgentGreedy<'a> {
    /// The agent.
    pub agent: &'a mut dyn Agent,
    world: CraftWorld,
    features: Vec<f32>,
    states: usize,
    cache: Vec<u8>,
}

impl<'a> AgentGreedy<'a> {
    /// The greedy policies of `agent`'s members on `world`.
    pub fn new(agent: &'a mut dyn Agent, world: &CraftWorld) -> Self {
        let states = Model::num_states(world);
        let members = agent.num_members();
        AgentGreedy {
            agent,
            world: world.clone(),
            features: vec![0.0; world.num_features()],
            states,
            cache: vec![u8::MAX; members * states],
        }
    }
}

impl Greedy for AgentGreedy<'_> {
    fn action(&mut self, member: usize, s: usize) -> usize {
        let i = member * self.states + s;
        if let Some(&a) = self.cache.get(i).filter(|&&a| a != u8::MAX) {
            return a as usize;
        }
        self.world.set_state(s);
        let want = self.agent.needs_features();
        if want {
            self.world.features(&mut self.features);
        }
        let obs = Obs {
            state: s,
            label: self.world.label(),
            features: if want { &self.features } else { &[] },
        };
        let mut a = 0;
        self.agent.act(0, member + 2, &obs, Mode::Test, &mut a);
        if let Some(c) = self.cache.get_mut(i) {
            *c = a as u8;
        }
        a
    }
}

/// Settings of a composed evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalOptions {
    /// How uncovered tasks are composed.
    pub rule: Rule,
    /// The slip probability to evaluate under [default: the run's].
    pub slip: Option<f64>,
    /// Episodes per task. Episode `e` of the `i`-th task has seed
    /// `seed + i · episodes + e` (`seed` the run's), so no two episodes of one
    /// evaluation share their slips. [default: 1]
    pub episodes: u32,
    /// The largest falsification probability of an allowed option. [default: 0]
    pub tolerance: f64,
}

/// One task of a composed evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct TaskOutcome {
    /// The formula as written.
    pub formula: String,
    /// `learned` (covered: its own sub-tasks), `composed` or `none`.
    pub plan: &'static str,
    /// How the first episode ended (`no-plan` when not run).
    pub outcome: Outcome,
    /// The steps of the first episode (None: not run).
    pub steps: Option<u32>,
    /// The mean over episodes of the discounted reward over the exact optimum
    /// (0 for an episode that did not satisfy the task).
    pub score: f64,
    /// For `none`: the task's automaton edges no option realises (`from → to`).
    pub missing: Vec<String>,
    /// Episodes that satisfied the task.
    pub satisfied: u32,
    /// Episodes that falsified it.
    pub falsified: u32,
    /// Episodes that ran out of steps or of options.
    pub timeout: u32,
    /// The fewest steps that satisfy it (None: unsatisfiable).
    pub optimal_steps: Option<u32>,
    /// The plan's expected discounted reward from the start over the optimum
    /// (composed tasks only).
    pub planned_score: Option<f64>,
}

/// A composed evaluation of a task set.
#[derive(Clone, Debug, Serialize)]
pub struct ComposeReport {
    /// The rule (`safe` or `relaxed`).
    pub rule: Rule,
    /// The slip probability evaluated under.
    pub slip: f64,
    /// Episodes per task.
    pub episodes: u32,
    /// Every task, in file order.
    pub tasks: Vec<TaskOutcome>,
    /// Satisfied episodes.
    pub satisfied: u32,
    /// Falsified episodes.
    pub falsified: u32,
    /// Episodes that timed out.
    pub timeout: u32,
    /// Tasks with no plan (not run).
    pub no_plan: u32,
    /// Tasks covered by learned sub-tasks.
    pub learned: u32,
    /// Satisfied episodes over all episodes (tasks × episodes).
    pub success: f64,
    /// Violations (falsified episodes) over all episodes.
    pub violation: f64,
    /// The mean score over all tasks (0 where not satisfied).
    pub mean_score: f64,
    /// The mean score of the satisfied episodes (None: none).
    pub mean_score_satisfied: Option<f64>,
    /// Exit models built.
    pub exit_models: usize,
    /// (task state, world state) pairs planned for.
    pub pairs: usize,
    /// Seconds spent building exit models.
    pub exit_seconds: f64,
    /// Seconds spent planning.
    pub plan_seconds: f64,
    /// Seconds of the whole evaluation (loading, matching, exact optima and runs
    /// included).
    pub total_seconds: f64,
}

/// Evaluates the LPOPL agent saved in `dir` on `tasks` (on `map` if given), with
/// composition for the tasks it does not cover (see the module doc).
pub fn compose_eval(
    dir: &Path,
    tasks: &str,
    map: Option<&str>,
    opts: EvalOptions,
) -> Result<ComposeReport> {
    let start = Instant::now();
    ensure!(opts.episodes >= 1, "--episodes must be at least 1");
    let (cfg, mut setup, mut agent) = load_agent(dir, map)?;
    let base = setup.problem.env.clone();
    let env = match opts.slip {
        Some(p) => CraftWorld::new(
            base.map().clone(),
            CraftConfig {
                slip: p,
                ..base.config()
            },
        )
        .context("--slip")?,
        None => base,
    };
    let slip = env.config().slip;
    let NewTasks {
        set,
        old,
        matching,
        state,
    } = match_new_tasks(&cfg, &mut setup, &env, tasks, dir)?;
    let automaton = matching.automaton.clone();
    let problem = Problem::new(env.clone(), automaton.clone(), Vec::new());
    let gamma = cfg.train.gamma;
    let ccfg = ComposeConfig {
        gamma,
        option_steps: cfg.train.test_steps as u32,
        tolerance: opts.tolerance,
        rule: opts.rule,
    };
    let greedy = AgentGreedy::new(agent.as_mut(), &env);
    let mut composer = Composer::new(&env, &automaton, &matching.learned, greedy, ccfg);
    let mut run_env = env.clone();
    let mut features = Vec::new();
    let s0 = Model::start_state(&env);
    let label0 = Model::state_label(&env, s0);
    let mut out = Vec::new();
    for (i, &q0) in matching.new.iter().enumerate() {
        let cov = matching.coverage(q0);
        let optimal = optimal_steps(&env, &automaton, q0);
        let best = if slip > 0.0 {
            optimal_value(&env, &automaton, q0, gamma)
        } else {
            value_of_steps(optimal, gamma)
        };
        let mut t = TaskOutcome {
            formula: set.tasks[i].source.clone(),
            plan: "learned",
            outcome: Outcome::NoPlan,
            steps: None,
            score: 0.0,
            missing: Vec::new(),
            satisfied: 0,
            falsified: 0,
            timeout: 0,
            optimal_steps: optimal,
            planned_score: None,
        };
        let record = |t: &mut TaskOutcome, e: u32, outcome: Outcome, steps: u32, reward| {
            if e == 0 {
                t.outcome = outcome;
                t.steps = Some(steps);
            }
            match outcome {
                Outcome::Satisfied => {
                    t.satisfied += 1;
                    t.score += algo::normalise(reward, best) / f64::from(opts.episodes);
                }
                Outcome::Falsified => t.falsified += 1,
                _ => t.timeout += 1,
            }
        };
        if cov.covered() {
            let task = old.len() + i;
            for e in 0..opts.episodes {
                let mut through = Through {
                    agent: &mut *composer.greedy_mut().agent,
                    state: state.clone(),
                };
                let mut steps = 0u32;
                let mut q = problem.advance(automaton.tasks()[task], label0);
                let reward = algo::run_episode(
                    &problem,
                    &mut through,
                    &cfg.train,
                    &mut run_env,
                    &mut features,
                    task,
                    episode_seed(cfg.train.seed, i, opts.episodes, e),
                    |w: &CraftWorld| {
                        steps += 1;
                        q = problem.advance(q, w.label());
                    },
                )?;
                let outcome = match q {
                    Automaton::TRUE => Outcome::Satisfied,
                    Automaton::FALSE => Outcome::Falsified,
                    _ => Outcome::Timeout,
                };
                record(&mut t, e, outcome, steps, reward);
            }
            out.push(t);
            continue;
        }
        let u = problem.advance(q0, label0);
        let plannable = match opts.rule {
            Rule::Safe => {
                let v = composer.plan(u, s0);
                t.planned_score = Some(algo::normalise(v, best));
                v > 0.0
            }
            Rule::Relaxed => composer.relaxed_has_path(u),
        };
        if !plannable {
            t.plan = "none";
            if optimal.is_none() {
                t.planned_score = None;
                t.missing = vec!["(the task cannot be satisfied on this map)".to_string()];
                out.push(t);
                continue;
            }
            t.missing = composer
                .missing_edges(u, s0)
                .into_iter()
                .map(|(a, b)| format!("{} → {}", matching.text(a), matching.text(b)))
                .collect();
            out.push(t);
            continue;
        }
        t.plan = "composed";
        for e in 0..opts.episodes {
            let ep = composer.run(
                &mut run_env,
                episode_seed(cfg.train.seed, i, opts.episodes, e),
                q0,
                cfg.train.test_steps as u32,
                |w: &CraftWorld| w.state_index(),
            )?;
            record(&mut t, e, ep.outcome, ep.steps, ep.reward);
        }
        out.push(t);
    }
    let n = (out.len() as u32 * opts.episodes).max(1);
    let sum = |f: fn(&TaskOutcome) -> u32| out.iter().map(f).sum::<u32>();
    let satisfied = sum(|t| t.satisfied);
    let sat_scores: Vec<f64> = out
        .iter()
        .filter(|t| t.satisfied > 0)
        .map(|t| t.score * f64::from(opts.episodes) / f64::from(t.satisfied))
        .collect();
    Ok(ComposeReport {
        rule: opts.rule,
        slip,
        episodes: opts.episodes,
        satisfied,
        falsified: sum(|t| t.falsified),
        timeout: sum(|t| t.timeout),
        no_plan: out.iter().filter(|t| t.plan == "none").count() as u32,
        learned: out.iter().filter(|t| t.plan == "learned").count() as u32,
        success: f64::from(satisfied) / f64::from(n),
        violation: f64::from(sum(|t| t.falsified)) / f64::from(n),
        mean_score: out.iter().map(|t| t.score).sum::<f64>() / out.len().max(1) as f64,
        mean_score_satisfied: (!sat_scores.is_empty())
            .then(|| sat_scores.iter().sum::<f64>() / sat_scores.len() as f64),
        exit_models: composer.num_models(),
        pairs: composer.num_pairs(),
        exit_seconds: composer.exit_seconds,
        plan_seconds: composer.plan_seconds,
        total_seconds: start.elapsed().as_secs_f64(),
        tasks: out,
    })
}

/// The seed of episode `e` of the `i`-th task of an evaluation of `episodes`
/// episodes a task (see [`EvalOptions::episodes`]).
fn episode_seed(seed: u64, i: usize, episodes: u32, e: u32) -> u64 {
    seed.wrapping_add((i as u64).wrapping_mul(u64::from(episodes)))
        .wrapping_add(u64::from(e))
}
