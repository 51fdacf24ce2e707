//! The algorithms: LPOPL and the baselines DQN-L, HRL-E and HRL-L, the curriculum,
//! and the training loop with periodic greedy tests.
//!
//! Every algorithm is an [`Agent`]; the learner of its Q-functions (tabular or DQN)
//! is a parameter. [`train`] runs the paper's loop: the curriculum picks the task,
//! episodes run until the task progresses to true or false, every transition is
//! handed to the agent, and every `test_every` steps each task is run greedily from
//! the start and scored against its exact optimal value.

pub mod curriculum;
pub mod flat;
pub mod hrl;
pub mod sac;

use std::io::{self, Read, Write};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::Env;
use crate::learn::{Obs, Schedule};
use crate::ltl::{Automaton, Label, StateId};

pub use curriculum::{Arrival, Curriculum, CurriculumConfig, Tasks};

/// The algorithms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// LTL progression for off-policy learning: one Q-function per sub-task, all
    /// updated from every transition.
    Lpopl,
    /// Q-learning on the product of the environment and each task's automaton, one
    /// learner per task, from its own episodes only.
    DqnL,
    /// Options for every object proposition with a meta-controller.
    HrlE,
    /// HRL-E offering only options that progress the task.
    #[value(name = "hrl-l")]
    HrlL,
}

impl Algo {
    /// Every algorithm, in the order of the paper's legends.
    pub const ALL: [Algo; 4] = [Algo::Lpopl, Algo::DqnL, Algo::HrlE, Algo::HrlL];

    /// The name used in commands, settings files, run folders and Python: the one
    /// spelling (clap's and serde's kebab-case names agree with it, a unit test
    /// checks).
    pub const fn name(self) -> &'static str {
        match self {
            Algo::Lpopl => "lpopl",
            Algo::DqnL => "dqn-l",
            Algo::HrlE => "hrl-e",
            Algo::HrlL => "hrl-l",
        }
    }
}

/// An algorithm name that is not one of [`Algo::ALL`]'s.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{0}` (expected one of: {names})", names = crate::run::ALGOS.join(", "))]
pub struct UnknownAlgo(pub String);

impl std::str::FromStr for Algo {
    type Err = UnknownAlgo;

    fn from_str(s: &str) -> Result<Algo, UnknownAlgo> {
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAlgo(s.to_string()))
    }
}

/// Settings of the training loop shared by all algorithms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Training steps of a run. [default: 100 000, the paper]
    pub steps: u64,
    /// Discount γ. [default: 0.9, the paper]
    pub gamma: f64,
    /// Test every this many training steps. [default: 100, the paper; its code: 1 000]
    pub test_every: u64,
    /// The most steps of a greedy test episode. [default: 100, the paper]
    pub test_steps: u64,
    /// The seed of the run's random generator. [default: 0]
    pub seed: u64,
    /// How the tasks are read: `cosafe` (the paper's) or `ltlf` (finite traces,
    /// with `G`, `R`, `W`, `WX`; see `docs/ltlf.md`). [default: cosafe, the paper]
    pub semantics: crate::ltl::Semantics,
    /// Exploration ε over the steps of each curriculum visit.
    /// [default: 1.0 → 0.02 over 5 000 steps, the paper]
    pub epsilon: Schedule,
    /// The curriculum. [default: the paper's]
    pub curriculum: CurriculumConfig,
    /// Tasks that arrive during the run, in increasing order of step
    /// (`[[train.arrivals]]`, see [`Arrival`]). [default: none]
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub arrivals: Vec<Arrival>,
    /// Save a checkpoint (the whole state of the run, so that an interrupted run
    /// resumes and ends as if never stopped) every this many training steps; 0:
    /// never. [default: 10 000, for the tabular and the DQN learner]
    pub checkpoint_every: u64,
    /// Test hook (feature `test-hooks`): stop with an error right after the first
    /// checkpoint at or after this step, as if the process were killed there. Not
    /// part of the written configuration. [default: none]
    #[cfg(feature = "test-hooks")]
    #[doc(hidden)]
    #[serde(skip)]
    pub stop_after: Option<u64>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            steps: 100_000,
            gamma: 0.9,
            test_every: 100,
            test_steps: 100,
            seed: 0,
            semantics: crate::ltl::Semantics::Cosafe,
            epsilon: Schedule {
                start: 1.0,
                end: 0.02,
                steps: 5_000,
            },
            curriculum: CurriculumConfig::default(),
            arrivals: Vec::new(),
            checkpoint_every: 10_000,
            #[cfg(feature = "test-hooks")]
            stop_after: None,
        }
    }
}

/// A learning problem: an environment, the automaton of the task set, the
/// tasks' initial states and their optimal values.
pub struct Problem<E> {
    /// The environment (a template: training and tests run in forks of it).
    pub env: E,
    /// The automaton of all tasks.
    pub automaton: Automaton,
    /// The optimal discounted return of each task from the start (normaliser; 1
    /// where it is unknown, so scores are then the discounted rewards themselves).
    pub optimal: Vec<f64>,
}

impl<E> Problem<E> {
    /// Builds a problem; `optimal` holds each task's optimal value from the start.
    pub fn new(env: E, automaton: Automaton, optimal: Vec<f64>) -> Problem<E> {
        Problem {
            env,
            automaton,
            optimal,
        }
    }

    /// The number of tasks.
    pub fn num_tasks(&self) -> usize {
        self.automaton.tasks().len()
    }

    /// The automaton's class of `label` ([`NO_CLASS`] outside its alphabet).
    #[inline]
    pub fn class(&self, label: Label) -> u32 {
        self.automaton
            .class_of(label)
            .map_or(NO_CLASS, |c| c as u32)
    }

    /// The automaton state after `q` reads a label of class `class` (a label
    /// outside the alphabet falsifies).
    #[inline]
    pub fn next(&self, q: StateId, class: u32) -> StateId {
        match class {
            NO_CLASS => Automaton::FALSE,
            c => self.automaton.next(q, c as usize),
        }
    }

    /// The automaton state after `q` reads `label`.
    #[inline]
    pub fn advance(&self, q: StateId, label: Label) -> StateId {
        self.next(q, self.class(label))
    }
}

/// The error an environment reported for its last reset or step, if any.
fn env_error<E: Env>(env: &mut E) -> anyhow::Result<()> {
    match env.take_error() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The class code of a label the automaton's alphabet does not hold.
pub const NO_CLASS: u32 = u32::MAX;

/// Whether an action is chosen for training (with exploration) or for a test.
pub enum Mode<'a> {
    /// Training: explore with probability `epsilon`.
    Train {
        /// The exploration rate.
        epsilon: f64,
        /// The run's random generator.
        rng: &'a mut ChaCha8Rng,
    },
    /// A greedy test.
    Test,
}

/// An agent: picks actions for a task and learns from transitions.
///
/// `A` is the action the agent takes, its environment's [`Env::Action`]: `usize`
/// (discrete actions, the default) for every agent over the craft world and the
/// discrete Python environments, `Vec<f32>` for continuous ones.
pub trait Agent<A = usize>: Send {
    /// Whether observations must carry features.
    fn needs_features(&self) -> bool;
    /// An episode of `task` starts in automaton state `q` at `obs`.
    fn begin(&mut self, task: usize, q: StateId, obs: &Obs<'_>, test: bool);
    /// Writes into `action` the action for `task` in automaton state `q` at `obs`
    /// (a buffer the caller keeps from step to step, so that a vector action needs
    /// no allocation).
    fn act(&mut self, task: usize, q: StateId, obs: &Obs<'_>, mode: Mode<'_>, action: &mut A);
    /// Records a training transition: `obs` in `q`, `action`, then `obs2` whose
    /// label has class `class`, the task now in `q2`.
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        task: usize,
        q: StateId,
        obs: &Obs<'_>,
        action: &A,
        obs2: &Obs<'_>,
        class: u32,
        q2: StateId,
    );
    /// Learns from what [`Agent::record`] recorded this step, for `task` in `q`
    /// (the state the transition started from).
    fn update(&mut self, task: usize, q: StateId);
    /// The number of Q-functions the agent learns (sub-tasks, options, ...).
    fn num_members(&self) -> usize;
    /// Writes everything the agent has learned and the state of its current
    /// training episode, for a checkpoint. [default: not supported]
    fn save(&self, _w: &mut dyn Write) -> io::Result<()> {
        Err(crate::checkpoint::unsupported("this agent"))
    }
    /// Restores a state written by [`Agent::save`] into an agent built the same way.
    fn load(&mut self, _r: &mut dyn Read) -> io::Result<()> {
        Err(crate::checkpoint::unsupported("this agent"))
    }
    /// LPOPL's learner of the sub-tasks' Q-functions, by type, so that a warm
    /// start can hand learned sub-tasks from one agent to another. [default: none —
    /// the baselines learn no Q-function per sub-task]
    fn lpopl_learner(&mut self) -> Option<crate::learn::LpoplLearner<'_>> {
        None
    }
    /// Writes network weights into `dir` (safetensors). [default: nothing]
    fn export_weights(&self, _dir: &std::path::Path) -> io::Result<()> {
        Ok(())
    }
}

/// One test point: the training step and each task's normalised reward.
#[derive(Clone, Debug, PartialEq)]
pub struct TestPoint {
    /// The training step after which the test ran.
    pub step: u64,
    /// Each task's normalised discounted reward, in task order.
    pub rewards: Vec<f64>,
}

impl TestPoint {
    /// The mean over tasks.
    pub fn mean(&self) -> f64 {
        self.rewards.iter().sum::<f64>() / self.rewards.len().max(1) as f64
    }
}

/// What a finished run reports.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainStats {
    /// Training steps taken.
    pub steps: u64,
    /// Episodes started.
    pub episodes: u64,
    /// Seconds spent training, tests excluded.
    pub train_seconds: f64,
    /// Seconds spent testing.
    pub test_seconds: f64,
    /// Curriculum visits.
    pub visits: u64,
}

/// Runs the greedy policy of every task from the start for at most
/// `cfg.test_steps` steps and returns each task's discounted reward γ^(t−1)
/// (t the step that satisfied it; 0 if none), divided by its optimal value.
///
/// # Errors
/// The environment's, if it failed.
pub fn test<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    env: &mut E,
    features: &mut Vec<f32>,
) -> anyhow::Result<Vec<f64>> {
    (0..problem.num_tasks())
        .map(|task| {
            let reward = run_episode(problem, agent, cfg, env, features, task, cfg.seed, |_| {})?;
            Ok(normalise(reward, problem.optimal[task]))
        })
        .collect()
}

/// `reward / optimal`; a task that cannot be satisfied scores 1 (nothing to gain).
pub fn normalise(reward: f64, optimal: f64) -> f64 {
    if optimal > 0.0 {
        reward / optimal
    } else {
        1.0
    }
}

/// Runs one greedy episode of `task`; returns its discounted reward. `on_step`
/// sees the environment after every step. An episode also ends where the
/// environment terminates or truncates it.
///
/// # Errors
/// The environment's, if it failed.
#[allow(clippy::too_many_arguments)]
pub fn run_episode<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    env: &mut E,
    features: &mut Vec<f32>,
    task: usize,
    seed: u64,
    mut on_step: impl FnMut(&E),
) -> anyhow::Result<f64> {
    let want = agent.needs_features();
    let label = env.reset(seed);
    env_error(env)?;
    let mut q = problem.advance(problem.automaton.tasks()[task], label);
    if q == Automaton::TRUE {
        return Ok(1.0);
    }
    let obs = observe(env, want, features);
    agent.begin(task, q, &obs, true);
    let mut action = E::Action::default();
    let mut discount = 1.0;
    for _ in 0..cfg.test_steps {
        if q == Automaton::FALSE {
            break;
        }
        let obs = observe(env, want, features);
        agent.act(task, q, &obs, Mode::Test, &mut action);
        let step = env.step(&action);
        env_error(env)?;
        on_step(env);
        q = problem.advance(q, step.label);
        if q == Automaton::TRUE {
            return Ok(discount);
        }
        if step.terminated || step.truncated {
            break;
        }
        discount *= cfg.gamma;
    }
    Ok(0.0)
}

fn observe<'a, E: Env>(env: &E, want: bool, features: &'a mut Vec<f32>) -> Obs<'a> {
    if want {
        features.resize(env.num_features(), 0.0);
        env.features(features);
    }
    Obs {
        state: env.state_index(),
        label: env.label(),
        features: if want { features } else { &[] },
    }
}

/// What [`train_with`] reports as it goes.
pub trait Hooks {
    /// A test point, as it is measured (so results can be written as they come).
    fn on_test(&mut self, point: &TestPoint) -> anyhow::Result<()>;
    /// A checkpoint at training step `step`: the bytes [`restore`] takes.
    fn on_checkpoint(&mut self, _step: u64, _state: &[u8]) -> anyhow::Result<()> {
        Ok(())
    }
    /// Asked after every training step: stop now? The loop then hands a
    /// checkpoint of this step to [`Hooks::on_checkpoint`] and returns
    /// [`Interrupted`]. [default: never]
    fn should_stop(&mut self) -> bool {
        false
    }
}

/// The error of a training loop stopped by [`Hooks::should_stop`], after its
/// checkpoint was written.
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted at step {step}; the checkpoint is kept, so the same run started again resumes"
)]
pub struct Interrupted {
    /// The training step of the checkpoint.
    pub step: u64,
}

struct TestOnly<F>(F);

impl<F: FnMut(&TestPoint) -> anyhow::Result<()>> Hooks for TestOnly<F> {
    fn on_test(&mut self, point: &TestPoint) -> anyhow::Result<()> {
        (self.0)(point)
    }
}

/// The state of the training loop at a checkpoint (the agent's is separate).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct LoopState {
    rng: ChaCha8Rng,
    curriculum: Curriculum,
    steps: u64,
    episodes: u64,
    train_seconds: f64,
    test_seconds: f64,
    /// The episode under way: (task, automaton state, length so far).
    episode: Option<(usize, StateId, u64)>,
    /// The training environment's state ([`Env::save_state`]).
    env: Vec<u8>,
}

/// A checkpoint read back by [`restore`], to continue with [`train_with`].
#[derive(Debug)]
pub struct Resumed {
    state: LoopState,
}

impl Resumed {
    /// The training step of the checkpoint.
    pub fn step(&self) -> u64 {
        self.state.steps
    }

    /// Seconds spent training and testing before the checkpoint.
    pub fn seconds(&self) -> f64 {
        self.state.train_seconds + self.state.test_seconds
    }

    /// Appends `n` tasks to the curriculum (tasks that arrive: the problem the
    /// loop goes on with has `n` more tasks after the present ones).
    pub fn add_tasks(&mut self, n: usize) {
        self.state.curriculum.add_tasks(n);
    }
}

/// Reads a checkpoint written through [`Hooks::on_checkpoint`]: restores `agent`
/// (built as for the original run) and returns the loop state. On an error the
/// agent may be half restored: build it anew.
pub fn restore<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    mut bytes: &[u8],
) -> io::Result<Resumed> {
    let r: &mut dyn Read = &mut bytes;
    let state: LoopState = crate::checkpoint::get_json(r)?;
    let mut env = problem.env.fork().map_err(io::Error::other)?;
    env.load_state(&mut &state.env[..])?;
    if let Some((task, q, _)) = state.episode {
        if task >= problem.num_tasks() || q >= problem.automaton.num_states() {
            return Err(crate::checkpoint::invalid("episode state out of range"));
        }
    }
    agent.load(r)?;
    if !bytes.is_empty() {
        return Err(crate::checkpoint::invalid("trailing bytes after the agent"));
    }
    Ok(Resumed { state })
}

/// Trains `agent` on `problem` for `cfg.steps` steps; `on_test` receives every test
/// point as it is measured (so results can be written as they come). No checkpoints.
pub fn train<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    p_succ: f64,
    on_test: impl FnMut(&TestPoint) -> anyhow::Result<()>,
) -> anyhow::Result<TrainStats> {
    let cfg = TrainConfig {
        checkpoint_every: 0,
        ..cfg.clone()
    };
    train_with(problem, agent, &cfg, p_succ, None, &mut TestOnly(on_test))
}

/// Like [`train`], continuing from `resumed` if given, and handing a checkpoint to
/// `hooks` every `cfg.checkpoint_every` steps (at a step boundary, after that
/// step's test). Resuming from a checkpoint of the same configuration gives the
/// same test points as the run that wrote it.
pub fn train_with<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    p_succ: f64,
    resumed: Option<Resumed>,
    hooks: &mut dyn Hooks,
) -> anyhow::Result<TrainStats> {
    train_stage(problem, agent, cfg, p_succ, resumed, hooks).map(|(stats, _)| stats)
}

/// Like [`train_with`], and also returns the loop's state at the end (the episode
/// under way cut there), from which a run whose tasks grow goes on with a larger
/// problem and agent: [`Resumed::add_tasks`], then `train_stage` again with a
/// larger `cfg.steps`.
///
/// One training step, in order: *act* (the agent picks ε-greedily for its task),
/// *step the world* (the environment returns the new label), *progress* the task
/// over that label (this is where the reward comes from: the environment gives
/// none; a formula that progresses to `true` is worth 1), *record* the transition
/// and *update* the agent, *end the episode* if the task is decided, *test* every
/// `test_every` steps and *checkpoint* every `checkpoint_every`.
pub fn train_stage<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    p_succ: f64,
    resumed: Option<Resumed>,
    hooks: &mut dyn Hooks,
) -> anyhow::Result<(TrainStats, Resumed)> {
    let mut env = problem.env.fork()?;
    let mut test_env = problem.env.fork()?;
    let want = agent.needs_features();
    let (mut f1, mut f2, mut ft) = (Vec::new(), Vec::new(), Vec::new());
    let mut action = E::Action::default();
    let mut stats = TrainStats {
        steps: 0,
        episodes: 0,
        train_seconds: 0.0,
        test_seconds: 0.0,
        visits: 0,
    };
    let (mut rng, mut curriculum, mut pending, prior_train) = match resumed {
        Some(Resumed { state }) => {
            // An environment that cannot restore an episode starts a new one.
            let restored = env.load_state(&mut &state.env[..])?;
            stats.steps = state.steps;
            stats.episodes = state.episodes;
            stats.test_seconds = state.test_seconds;
            (
                state.rng,
                state.curriculum,
                state.episode.filter(|_| restored),
                state.train_seconds,
            )
        }
        None => (
            ChaCha8Rng::seed_from_u64(cfg.seed),
            Curriculum::new(cfg.curriculum, problem.num_tasks(), p_succ),
            None,
            0.0,
        ),
    };
    let started = Instant::now();
    let prior_test = stats.test_seconds;
    let train_seconds = |stats: &TrainStats| {
        prior_train + started.elapsed().as_secs_f64() - (stats.test_seconds - prior_test)
    };
    'run: while stats.steps < cfg.steps {
        let episode = match pending.take() {
            Some(episode) => Some(episode),
            None => start_episode(
                problem,
                agent,
                &mut env,
                &mut curriculum,
                &mut rng,
                &mut stats,
                &mut f1,
            )?,
        };
        // None: the start label alone decided the task (a step was counted).
        let Some((task, mut q, mut len)) = episode else {
            continue;
        };
        loop {
            // Act.
            let obs = observe(&env, want, &mut f1);
            let epsilon = cfg.epsilon.at(curriculum.visit_steps());
            let mode = Mode::Train {
                epsilon,
                rng: &mut rng,
            };
            agent.act(task, q, &obs, mode, &mut action);
            // Step the world: it reports the new label, never a reward.
            let step = env.step(&action);
            env_error(&mut env)?;
            // Progress the task over the label: the rewards (1 where a formula
            // becomes true) and the episode's end follow from the automaton.
            let class = problem.class(step.label);
            let q2 = problem.next(q, class);
            // Record the transition, then update.
            let obs2 = observe(&env, want, &mut f2);
            agent.record(task, q, &obs, &action, &obs2, class, q2);
            agent.update(task, q);
            stats.steps += 1;
            len += 1;
            let ended = Automaton::is_terminal(q2) || step.terminated || step.truncated;
            record_episode_end(&mut curriculum, ended, q2, len);
            // Test.
            if stats.steps.is_multiple_of(cfg.test_every) {
                test_now(
                    problem,
                    agent,
                    cfg,
                    &mut test_env,
                    &mut ft,
                    &mut stats,
                    hooks,
                )?;
            }
            let switched = curriculum.step();
            if stats.steps >= cfg.steps {
                break 'run;
            }
            // Checkpoint.
            let stop = hooks.should_stop();
            if stop || cfg.checkpoint_every > 0 && stats.steps.is_multiple_of(cfg.checkpoint_every)
            {
                let under_way = (!(ended || switched)).then_some((task, q2, len));
                let state = LoopState::of(
                    &rng,
                    &curriculum,
                    &stats,
                    train_seconds(&stats),
                    under_way,
                    &env,
                )?;
                checkpoint_now(&state, agent, hooks)?;
                if stop {
                    return Err(Interrupted { step: stats.steps }.into());
                }
                #[cfg(feature = "test-hooks")]
                if cfg.stop_after.is_some_and(|n| stats.steps >= n) {
                    anyhow::bail!("stopped after the checkpoint at step {}", stats.steps);
                }
            }
            if ended || switched {
                break;
            }
            q = q2;
        }
    }
    stats.visits = curriculum.visits();
    stats.train_seconds = train_seconds(&stats);
    let state = LoopState::of(&rng, &curriculum, &stats, stats.train_seconds, None, &env)?;
    Ok((stats, Resumed { state }))
}

/// Starts an episode of the curriculum's task: `(task, automaton state, length
/// 0)`, or None when the start label alone satisfies or falsifies the task (nothing
/// to learn there; the step is counted so that the run still ends).
fn start_episode<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    env: &mut E,
    curriculum: &mut Curriculum,
    rng: &mut ChaCha8Rng,
    stats: &mut TrainStats,
    features: &mut Vec<f32>,
) -> anyhow::Result<Option<(usize, StateId, u64)>> {
    let task = curriculum.task();
    let label = env.reset(rng.random());
    env_error(env)?;
    stats.episodes += 1;
    let q = problem.advance(problem.automaton.tasks()[task], label);
    if Automaton::is_terminal(q) {
        curriculum.record_episode(q == Automaton::TRUE);
        curriculum.step();
        stats.steps += 1;
        return Ok(None);
    }
    let want = agent.needs_features();
    agent.begin(task, q, &observe(env, want, features), false);
    Ok(Some((task, q, 0)))
}

/// Tells the curriculum how an episode of `len` steps so far went: decided (or
/// ended by the environment) within its `n_max` steps, or cut at `n_max`.
fn record_episode_end(curriculum: &mut Curriculum, ended: bool, q2: StateId, len: u64) {
    let n_max = curriculum.n_max();
    if ended && len <= n_max {
        curriculum.record_episode(q2 == Automaton::TRUE);
    } else if !ended && len == n_max {
        curriculum.record_episode(false);
    }
}

/// Runs the greedy tests of every task and hands the point to the hooks.
fn test_now<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    test_env: &mut E,
    features: &mut Vec<f32>,
    stats: &mut TrainStats,
    hooks: &mut dyn Hooks,
) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let rewards = test(problem, agent, cfg, test_env, features)?;
    stats.test_seconds += t0.elapsed().as_secs_f64();
    hooks.on_test(&TestPoint {
        step: stats.steps,
        rewards,
    })
}

/// Writes the loop state and the agent, and hands the bytes to the hooks.
fn checkpoint_now<X, A: Agent<X> + ?Sized>(
    state: &LoopState,
    agent: &mut A,
    hooks: &mut dyn Hooks,
) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    crate::checkpoint::put_json(&mut bytes, state)?;
    agent.save(&mut bytes)?;
    hooks.on_checkpoint(state.steps, &bytes)
}

impl LoopState {
    /// The loop's state now, with the episode under way if any.
    fn of<E: Env>(
        rng: &ChaCha8Rng,
        curriculum: &Curriculum,
        stats: &TrainStats,
        train_seconds: f64,
        episode: Option<(usize, StateId, u64)>,
        env: &E,
    ) -> io::Result<LoopState> {
        let mut b = Vec::new();
        env.save_state(&mut b)?;
        Ok(LoopState {
            rng: rng.clone(),
            curriculum: curriculum.clone(),
            steps: stats.steps,
            episodes: stats.episodes,
            train_seconds,
            test_seconds: stats.test_seconds,
            episode,
            env: b,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_algorithm_has_one_name_on_the_command_line_in_files_and_in_python() {
        for algo in Algo::ALL {
            let clap = clap::ValueEnum::to_possible_value(&algo).expect("a value");
            assert_eq!(clap.get_name(), algo.name());
            let toml = toml::Value::try_from(algo).expect("serialises");
            assert_eq!(toml.as_str(), Some(algo.name()));
            assert_eq!(algo.name().parse::<Algo>(), Ok(algo));
        }
        let err = "ppo".parse::<Algo>().unwrap_err().to_string();
        assert!(err.contains("lpopl, dqn-l, hrl-e, hrl-l"), "{err}");
    }
}
