//! `lpopl eval --tasks` with composition: every new task that the agent covers
//! runs on its learned sub-tasks as without composition; the others are planned
//! for with the agent's sub-tasks as options ([`super::Composer`]).

use std::path::Path;
use std::time::Instant;

use anyhow::{ensure, Context, Result};
use serde::Serialize;

use super::{ComposeConfig, Composer, Greedy, Outcome, Rule};
use crate::algo::{self, Agent, Mode, Problem, TrainConfig};
use crate::env::craft::{CraftConfig, CraftWorld};
use crate::env::letter::LetterWorld;
use crate::env::{Env, Model};
use crate::eval::optimal::{optimal_steps, optimal_value, value_of_steps};
use crate::experiment::saved::load_agent;
use crate::experiment::transfer::{match_new_tasks, NewTasks, Through};
use crate::learn::Obs;
use crate::ltl::{Automaton, Label, StateId};

mod cosafe_omega;
mod letter;
mod omega;
mod protocol;
mod zones;
pub use cosafe_omega::{cosafe_omega_eval, OmegaProtocol, OmegaTask};
pub use letter::{letter_eval, LetterEpisode};
pub use omega::omega_eval;
pub use zones::{zones_eval, zones_rollouts};

/// A world whose [`Model`] states an agent can be put in, to read its greedy
/// action there ([`AgentGreedy`]).
pub trait Placeable: Env<Action = usize> + Model + Clone {
    /// Puts the agent in the state [`Model`] numbers `s`, as if it had walked
    /// there; false (and nothing changed) when `s` is out of range.
    fn place(&mut self, s: usize) -> bool;
    /// The labels the world's states can show.
    fn labels(&self) -> Vec<Label>;
}

impl Placeable for CraftWorld {
    fn place(&mut self, s: usize) -> bool {
        self.set_state(s)
    }
    fn labels(&self) -> Vec<Label> {
        CraftWorld::labels(self)
    }
}

impl Placeable for LetterWorld {
    fn place(&mut self, s: usize) -> bool {
        self.set_state(s)
    }
    fn labels(&self) -> Vec<Label> {
        LetterWorld::labels(self)
    }
}

/// The greedy actions of an LPOPL agent's members, read at any state of a world
/// (the craft world unless said: placed there for the features), and cached.
pub struct AgentGreedy<'a, W: Placeable = CraftWorld> {
    /// The agent.
    pub agent: &'a mut dyn Agent,
    world: W,
    features: Vec<f32>,
    states: usize,
    cache: Vec<u8>,
}

impl<'a, W: Placeable> AgentGreedy<'a, W> {
    /// The greedy policies of `agent`'s members on `world`.
    pub fn new(agent: &'a mut dyn Agent, world: &W) -> Self {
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

impl<W: Placeable> Greedy for AgentGreedy<'_, W> {
    fn action(&mut self, member: usize, s: usize) -> usize {
        let i = member * self.states + s;
        if let Some(&a) = self.cache.get(i).filter(|&&a| a != u8::MAX) {
            return a as usize;
        }
        self.world.place(s);
        let want = self.agent.needs_features();
        if want {
            self.world.features(&mut self.features);
        }
        let obs = Obs {
            state: s,
            label: self.world.label(),
            features: if want { &self.features } else { &[] },
        };
        // Where one pass serves every member (the shared torso), every member's
        // action at `s` while the world stands there: the planner asks for most
        // members at the states it reaches.
        let members = match self.agent.one_pass_serves_all() {
            true => self.cache.len() / self.states.max(1),
            false => 0,
        };
        for m in (0..members).filter(|&m| m != member) {
            let mut a = 0;
            self.agent.act(0, m + 2, &obs, Mode::Test, &mut a);
            self.cache[m * self.states + s] = a as u8;
        }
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
    /// Whether a running option is interrupted as soon as another is worth more
    /// ([`ComposeConfig::interrupt`]). [default: the world's: on in the letter
    /// world, off in the craft world, where the zero-shot studies ran without]
    pub interrupt: Option<bool>,
    /// Whether options that end at a label the task ignores are tried too
    /// ([`ComposeConfig::waypoints`]; the zones world's rollout planner tries
    /// them only where the others give no plan). [default: the world's: on in the
    /// letter and zones worlds, off in the craft world, where the zero-shot
    /// studies ran without]
    pub waypoints: Option<bool>,
}

impl EvalOptions {
    /// These options with `interrupt` and `waypoints` set to `on` where they are
    /// not given (each world's defaults).
    fn world_defaults(self, interrupt: bool, waypoints: bool) -> EvalOptions {
        EvalOptions {
            interrupt: Some(self.interrupt.unwrap_or(interrupt)),
            waypoints: Some(self.waypoints.unwrap_or(waypoints)),
            ..self
        }
    }

    /// The composition settings of these options, with discount `gamma` and
    /// options cut off after `option_steps`.
    fn compose_config(&self, gamma: f64, option_steps: u32) -> ComposeConfig {
        ComposeConfig {
            gamma,
            option_steps,
            tolerance: self.tolerance,
            rule: self.rule,
            interrupt: self.interrupt == Some(true),
            waypoints: self.waypoints == Some(true),
        }
    }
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
    /// The letter world's protocol (every episode on its own layout): written
    /// beside the fields above on a letter run only.
    #[serde(flatten)]
    pub protocol: Option<TaskProtocol>,
}

/// One task of a letter-world evaluation, by the field's protocol: every episode
/// on its own layout, scored against that layout's exact optimum.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TaskProtocol {
    /// Satisfied episodes over all episodes of the task.
    pub success: f64,
    /// Falsified episodes over all episodes of the task.
    pub violation: f64,
    /// The mean steps of the satisfied episodes (None: none).
    pub mean_steps: Option<f64>,
    /// The mean of the exact optimum's steps over the same (satisfied) episodes,
    /// each on its own layout (None: none satisfied).
    pub optimal_mean_steps: Option<f64>,
    /// The mean over episodes of the discounted reward over the episode's exact
    /// optimum (0 where not satisfied; the same as `score`).
    pub mean_score: f64,
    /// The steps of the satisfied episodes, summed.
    #[serde(skip)]
    pub steps_sum: u64,
    /// The optimum's steps over the satisfied episodes, summed.
    #[serde(skip)]
    pub optimal_sum: u64,
    /// The episodes whose path progressed the task at all (so made a first
    /// choice: the letter it first progressed the task on).
    pub first_choices: u32,
    /// Of those, the episodes whose first choice is that of some shortest
    /// satisfying path on their layout.
    pub optimal_first_choices: u32,
    /// Of those, the episodes on a trap layout: every nearest first progression
    /// from the start makes the whole task longer than its optimum.
    pub traps: u32,
    /// Of the trap episodes, those whose first choice was optimal.
    pub optimal_trap_choices: u32,
}

/// The totals of a letter-world evaluation beside [`ComposeReport`]'s
/// (`success`, `violation`, `timeout` and `mean_score` are those).
#[derive(Clone, Debug, Serialize)]
pub struct Protocol {
    /// The mean steps of the satisfied episodes of every task (None: none).
    pub mean_steps: Option<f64>,
    /// The mean of the exact optimum's steps over the same episodes.
    pub optimal_mean_steps: Option<f64>,
    /// The tasks' [`TaskProtocol::first_choices`], summed.
    pub first_choices: u32,
    /// The tasks' [`TaskProtocol::optimal_first_choices`], summed.
    pub optimal_first_choices: u32,
    /// The tasks' [`TaskProtocol::traps`], summed.
    pub traps: u32,
    /// The tasks' [`TaskProtocol::optimal_trap_choices`], summed.
    pub optimal_trap_choices: u32,
    /// Where the episodes' layouts came from: `random` (a new layout every
    /// episode, from seeds no training episode drew) or `fixed` (the run's).
    pub layouts: &'static str,
}

/// A composed evaluation of a task set.
#[derive(Clone, Debug, Serialize)]
pub struct ComposeReport {
    /// The rule (`safe` or `relaxed`).
    pub rule: Rule,
    /// The slip probability evaluated under.
    pub slip: f64,
    /// Whether options were interrupted ([`EvalOptions::interrupt`]; on a zones
    /// run, whether every K steps, `--interrupt-every`).
    pub interrupt: bool,
    /// Whether options could end at waypoints ([`EvalOptions::waypoints`]).
    pub waypoints: bool,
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
    /// (task state, world state) pairs planned for (on a zones run, the world
    /// states the rollouts reached, summed over the episodes' planners).
    pub pairs: usize,
    /// Seconds spent building exit models.
    pub exit_seconds: f64,
    /// Seconds spent planning.
    pub plan_seconds: f64,
    /// Seconds of the whole evaluation (loading, matching, exact optima and runs
    /// included).
    pub total_seconds: f64,
    /// The letter world's protocol: written beside the fields above on a letter
    /// run only.
    #[serde(flatten)]
    pub protocol: Option<Protocol>,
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
    let opts = opts.world_defaults(false, false);
    let (cfg, mut setup, mut agent) = load_agent(dir, map)?;
    let env = with_slip(setup.problem.env.clone(), opts.slip)?;
    let new = match_new_tasks(&cfg, &mut setup, &env, tasks, dir)?;
    let automaton = new.matching.automaton.clone();
    let ccfg = opts.compose_config(cfg.train.gamma, cfg.train.test_steps as u32);
    let greedy = AgentGreedy::new(agent.as_mut(), &env);
    let mut composer = Composer::new(&env, &automaton, &new.matching.learned, greedy, ccfg);
    let s0 = Model::start_state(&env);
    let mut eval = Eval {
        train: &cfg.train,
        opts,
        new: &new,
        env: &env,
        automaton: &automaton,
        problem: Problem::new(env.clone(), automaton.clone(), Vec::new()),
        run_env: env.clone(),
        features: Vec::new(),
        s0,
        label0: Model::state_label(&env, s0),
    };
    let mut out = Vec::new();
    for (i, &q0) in new.matching.new.iter().enumerate() {
        out.push(eval.task(&mut composer, i, q0)?);
    }
    let slip = env.config().slip;
    let work = Work::of(&composer);
    Ok(report(opts, slip, out, work, start))
}

/// The run's world, under slip probability `slip` where one is given.
fn with_slip(base: CraftWorld, slip: Option<f64>) -> Result<CraftWorld> {
    Ok(match slip {
        Some(p) => CraftWorld::new(
            base.map().clone(),
            CraftConfig {
                slip: p,
                ..base.config()
            },
        )
        .context("--slip")?,
        None => base,
    })
}

/// The planner of a composed evaluation.
type EvalComposer<'e, 'g> = Composer<'e, CraftWorld, AgentGreedy<'g>>;

/// A composed evaluation under way: what every task's evaluation shares.
struct Eval<'e> {
    train: &'e TrainConfig,
    opts: EvalOptions,
    new: &'e NewTasks,
    env: &'e CraftWorld,
    automaton: &'e Automaton,
    /// The new tasks' automaton on the world, for the learned runs.
    problem: Problem<CraftWorld>,
    /// The world the episodes run in.
    run_env: CraftWorld,
    features: Vec<f32>,
    /// The start state and its label.
    s0: usize,
    label0: Label,
}

impl Eval<'_> {
    /// Evaluates the `i`-th new task, whose automaton state is `q0`: with its
    /// learned sub-tasks where the agent covers it, else by composition.
    fn task(&mut self, composer: &mut EvalComposer, i: usize, q0: StateId) -> Result<TaskOutcome> {
        let gamma = self.train.gamma;
        let optimal = optimal_steps(self.env, self.automaton, q0);
        let best = if self.env.config().slip > 0.0 {
            optimal_value(self.env, self.automaton, q0, gamma)
        } else {
            value_of_steps(optimal, gamma)
        };
        let mut t = TaskOutcome {
            plan: "learned",
            optimal_steps: optimal,
            protocol: None,
            ..protocol::blank(&self.new.set.tasks[i].source)
        };
        if self.new.matching.coverage(q0).covered() {
            self.run_learned(composer, &mut t, i, best)?;
        } else {
            self.run_composed(composer, &mut t, i, q0, best)?;
        }
        Ok(t)
    }

    /// Runs the episodes of the covered `i`-th task on the agent's own sub-tasks
    /// (`best` the optimal discounted reward).
    fn run_learned(
        &mut self,
        composer: &mut EvalComposer,
        t: &mut TaskOutcome,
        i: usize,
        best: f64,
    ) -> Result<()> {
        let task = self.new.old.len() + i;
        for e in 0..self.opts.episodes {
            let mut through = Through {
                agent: &mut *composer.greedy_mut().agent,
                state: self.new.state.clone(),
            };
            let (outcome, steps, reward) = learned_episode(
                &self.problem,
                &mut through,
                self.train,
                &mut self.run_env,
                &mut self.features,
                task,
                episode_seed(self.train.seed, i, self.opts.episodes, e),
                |_| {},
            )?;
            t.record(e, outcome, steps, reward, best, self.opts.episodes);
        }
        Ok(())
    }

    /// Plans for the uncovered `i`-th task (automaton state `q0`) and runs the
    /// plan's episodes; where there is no plan, records the task edges no option
    /// realises instead.
    fn run_composed(
        &mut self,
        composer: &mut EvalComposer,
        t: &mut TaskOutcome,
        i: usize,
        q0: StateId,
        best: f64,
    ) -> Result<()> {
        let (s0, episodes) = (self.s0, self.opts.episodes);
        let u = self.problem.advance(q0, self.label0);
        let plannable = match self.opts.rule {
            Rule::Safe => {
                let v = composer.plan(u, s0);
                t.planned_score = Some(algo::normalise(v, best));
                v > 0.0
            }
            Rule::Relaxed => composer.relaxed_has_path(u),
        };
        if !plannable {
            t.plan = "none";
            if t.optimal_steps.is_none() {
                t.planned_score = None;
                t.missing = vec!["(the task cannot be satisfied on this map)".to_string()];
                return Ok(());
            }
            let matching = &self.new.matching;
            t.missing = composer
                .missing_edges(u, s0)
                .into_iter()
                .map(|(a, b)| format!("{} → {}", matching.text(a), matching.text(b)))
                .collect();
            return Ok(());
        }
        t.plan = "composed";
        for e in 0..episodes {
            let ep = composer.run(
                &mut self.run_env,
                episode_seed(self.train.seed, i, episodes, e),
                q0,
                self.train.test_steps as u32,
                |w: &CraftWorld| w.state_index(),
            )?;
            t.record(e, ep.outcome, ep.steps, ep.reward, best, episodes);
        }
        Ok(())
    }
}

/// Runs one greedy episode of the `task`-th task of `problem` (an automaton of
/// the agent's sub-tasks and the new tasks) with the agent seen `through` the
/// matching, in `env` reset with `seed`: how it ended, its steps and its
/// discounted reward. `on_step` sees the world after every step.
#[allow(clippy::too_many_arguments)]
fn learned_episode<W: Env>(
    problem: &Problem<W>,
    through: &mut Through<W::Action>,
    train: &TrainConfig,
    env: &mut W,
    features: &mut Vec<f32>,
    task: usize,
    seed: u64,
    mut on_step: impl FnMut(&W),
) -> Result<(Outcome, u32, f64)> {
    let mut steps = 0u32;
    // The start's label (the episode below resets with the same seed again).
    let label0 = env.reset(seed);
    let mut q = problem.advance(problem.automaton.tasks()[task], label0);
    let reward = algo::run_episode(
        problem,
        through,
        train,
        env,
        features,
        task,
        seed,
        |w: &W| {
            steps += 1;
            q = problem.advance(q, w.label());
            on_step(w);
        },
    )?;
    let outcome = match q {
        Automaton::TRUE => Outcome::Satisfied,
        Automaton::FALSE => Outcome::Falsified,
        _ => Outcome::Timeout,
    };
    Ok((outcome, steps, reward))
}

impl TaskOutcome {
    /// Counts episode `e` of `episodes`, which ended as `outcome` after `steps`
    /// steps with discounted reward `reward` (`best` the optimum).
    fn record(
        &mut self,
        e: u32,
        outcome: Outcome,
        steps: u32,
        reward: f64,
        best: f64,
        episodes: u32,
    ) {
        if e == 0 {
            self.outcome = outcome;
            self.steps = Some(steps);
        }
        match outcome {
            Outcome::Satisfied => {
                self.satisfied += 1;
                self.score += algo::normalise(reward, best) / f64::from(episodes);
            }
            Outcome::Falsified => self.falsified += 1,
            _ => self.timeout += 1,
        }
    }
}

/// The planners' work of an evaluation: exit models, pairs, seconds.
#[derive(Clone, Copy, Debug, Default)]
struct Work {
    models: usize,
    pairs: usize,
    exit_seconds: f64,
    plan_seconds: f64,
}

impl Work {
    /// The work `composer` has done.
    fn of<W: Model, G: super::Greedy>(composer: &Composer<W, G>) -> Work {
        Work {
            models: composer.num_models(),
            pairs: composer.num_pairs(),
            exit_seconds: composer.exit_seconds,
            plan_seconds: composer.plan_seconds,
        }
    }

    /// Adds `other`'s work.
    fn add(&mut self, other: Work) {
        self.models += other.models;
        self.pairs += other.pairs;
        self.exit_seconds += other.exit_seconds;
        self.plan_seconds += other.plan_seconds;
    }
}

/// The report of the tasks evaluated, `out` (`start` the evaluation's start).
fn report(
    opts: EvalOptions,
    slip: f64,
    out: Vec<TaskOutcome>,
    work: Work,
    start: Instant,
) -> ComposeReport {
    let n = (out.len() as u32 * opts.episodes).max(1);
    let sum = |f: fn(&TaskOutcome) -> u32| out.iter().map(f).sum::<u32>();
    let satisfied = sum(|t| t.satisfied);
    let sat_scores: Vec<f64> = out
        .iter()
        .filter(|t| t.satisfied > 0)
        .map(|t| t.score * f64::from(opts.episodes) / f64::from(t.satisfied))
        .collect();
    ComposeReport {
        rule: opts.rule,
        slip,
        interrupt: opts.interrupt == Some(true),
        waypoints: opts.waypoints == Some(true),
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
        exit_models: work.models,
        pairs: work.pairs,
        exit_seconds: work.exit_seconds,
        plan_seconds: work.plan_seconds,
        total_seconds: start.elapsed().as_secs_f64(),
        protocol: None,
        tasks: out,
    }
}

/// The seed of episode `e` of the `i`-th task of an evaluation of `episodes`
/// episodes a task (see [`EvalOptions::episodes`]).
fn episode_seed(seed: u64, i: usize, episodes: u32, e: u32) -> u64 {
    seed.wrapping_add((i as u64).wrapping_mul(u64::from(episodes)))
        .wrapping_add(u64::from(e))
}
