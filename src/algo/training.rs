//! The training loop of every algorithm, top to bottom: [`train`] and
//! [`train_with`] (its entries), [`train_stage`] (the loop itself), then its steps
//! in the order they run (the loop's start or resume, an episode's start, one
//! training step, an episode's end, a test, a checkpoint), the greedy tests
//! ([`test`], [`run_episode`]), and the state a checkpoint holds ([`Resumed`],
//! [`restore`]).

use std::io::{self, Read};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::Env;
use crate::learn::Obs;
use crate::ltl::{Automaton, StateId};

use super::curriculum::Curriculum;
use super::{Agent, Hooks, Interrupted, Mode, Problem, TestPoint, TrainConfig, TrainStats};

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

/// Hooks that only hand the test points on.
struct TestOnly<F>(F);

impl<F: FnMut(&TestPoint) -> anyhow::Result<()>> Hooks for TestOnly<F> {
    fn on_test(&mut self, point: &TestPoint) -> anyhow::Result<()> {
        (self.0)(point)
    }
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

/// An episode under way: (task, automaton state, length so far).
type Episode = (usize, StateId, u64);

/// Like [`train_with`], and also returns the loop's state at the end (the episode
/// under way cut there), from which a run whose tasks grow goes on with a larger
/// problem and agent: [`Resumed::add_tasks`], then `train_stage` again with a
/// larger `cfg.steps`.
///
/// One training step, in order: *act* (the agent picks ε-greedily for its task),
/// *step the world* (the environment returns the new label), *progress* the task
/// over that label (this is where the reward comes from: the environment gives
/// none; a formula that progresses to `true` is worth 1), *record* the transition
/// and *update* the agent (`training_step`), *end the episode* if the task is
/// decided, *test* every `test_every` steps and *checkpoint* every
/// `checkpoint_every`.
pub fn train_stage<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    p_succ: f64,
    resumed: Option<Resumed>,
    hooks: &mut dyn Hooks,
) -> anyhow::Result<(TrainStats, Resumed)> {
    let mut world = Worker::new(problem.env.fork()?);
    let mut test_env = problem.env.fork()?;
    let mut test_features = Vec::new();
    let (mut run, mut pending) = Loop::begin(problem, cfg, p_succ, resumed, &mut world.env)?;
    'run: while run.stats.steps < cfg.steps {
        let episode = match pending.take() {
            Some(episode) => Some(episode),
            None => start_episode(problem, agent, &mut world, &mut run)?,
        };
        // None: the start label alone decided the task (a step was counted).
        let Some((task, mut q, mut len)) = episode else {
            continue;
        };
        loop {
            let (q2, ended) = training_step(problem, agent, cfg, &mut world, &mut run, task, q)?;
            len += 1;
            record_episode_end(&mut run.curriculum, ended, q2, len);
            if run.stats.steps.is_multiple_of(cfg.test_every) {
                let t = (&mut test_env, &mut test_features);
                test_now(problem, agent, cfg, t, &mut run.stats, hooks)?;
            }
            let switched = run.curriculum.step();
            if run.stats.steps >= cfg.steps {
                break 'run;
            }
            let under_way = (!(ended || switched)).then_some((task, q2, len));
            checkpoint_if_due(agent, cfg, &run, under_way, &world.env, hooks)?;
            if ended || switched {
                break;
            }
            q = q2;
        }
    }
    run.finish(&world.env)
}

/// The training environment and what a step writes into: the features before and
/// after it, and the action.
struct Worker<E: Env> {
    env: E,
    features: Vec<f32>,
    next_features: Vec<f32>,
    action: E::Action,
}

impl<E: Env> Worker<E> {
    fn new(env: E) -> Worker<E> {
        Worker {
            env,
            features: Vec::new(),
            next_features: Vec::new(),
            action: E::Action::default(),
        }
    }
}

/// The loop's own state: its random generator, the curriculum, the counts so far
/// and its clock.
struct Loop {
    rng: ChaCha8Rng,
    curriculum: Curriculum,
    stats: TrainStats,
    started: Instant,
    /// Seconds spent training and testing before this stage or process.
    prior_train: f64,
    prior_test: f64,
}

impl Loop {
    /// A fresh loop, or the one of `resumed` with the episode it had under way (an
    /// environment that cannot restore an episode starts a new one).
    fn begin<E: Env>(
        problem: &Problem<E>,
        cfg: &TrainConfig,
        p_succ: f64,
        resumed: Option<Resumed>,
        env: &mut E,
    ) -> anyhow::Result<(Loop, Option<Episode>)> {
        let mut stats = TrainStats {
            steps: 0,
            episodes: 0,
            train_seconds: 0.0,
            test_seconds: 0.0,
            visits: 0,
        };
        let (rng, curriculum, pending, prior_train) = match resumed {
            Some(Resumed { state }) => {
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
        let prior_test = stats.test_seconds;
        let run = Loop {
            rng,
            curriculum,
            stats,
            started: Instant::now(),
            prior_train,
            prior_test,
        };
        Ok((run, pending))
    }

    /// Seconds spent training so far, tests excluded.
    fn train_seconds(&self) -> f64 {
        self.prior_train + self.started.elapsed().as_secs_f64()
            - (self.stats.test_seconds - self.prior_test)
    }

    /// The loop's state now, with the episode under way if any.
    fn state<E: Env>(
        &self,
        train_seconds: f64,
        episode: Option<Episode>,
        env: &E,
    ) -> io::Result<LoopState> {
        let mut b = Vec::new();
        env.save_state(&mut b)?;
        Ok(LoopState {
            rng: self.rng.clone(),
            curriculum: self.curriculum.clone(),
            steps: self.stats.steps,
            episodes: self.stats.episodes,
            train_seconds,
            test_seconds: self.stats.test_seconds,
            episode,
            env: b,
        })
    }

    /// The stage's counts and the loop's state at its end.
    fn finish<E: Env>(mut self, env: &E) -> anyhow::Result<(TrainStats, Resumed)> {
        self.stats.visits = self.curriculum.visits();
        self.stats.train_seconds = self.train_seconds();
        let state = self.state(self.stats.train_seconds, None, env)?;
        Ok((self.stats, Resumed { state }))
    }
}

/// Starts an episode of the curriculum's task: `(task, automaton state, length
/// 0)`, or None when the start label alone satisfies or falsifies the task (nothing
/// to learn there; the step is counted so that the run still ends).
fn start_episode<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    world: &mut Worker<E>,
    run: &mut Loop,
) -> anyhow::Result<Option<Episode>> {
    let task = run.curriculum.task();
    let label = world.env.reset(run.rng.random());
    env_error(&mut world.env)?;
    run.stats.episodes += 1;
    let q = problem.advance(problem.automaton.tasks()[task], label);
    if Automaton::is_terminal(q) {
        run.curriculum.record_episode(q == Automaton::TRUE);
        run.curriculum.step();
        run.stats.steps += 1;
        return Ok(None);
    }
    let want = agent.needs_features();
    agent.begin(
        task,
        q,
        &observe(&world.env, want, &mut world.features),
        false,
    );
    Ok(Some((task, q, 0)))
}

/// One training step of `task` in automaton state `q`: act, step the world,
/// progress the task, record the transition and update the agent. Returns the
/// task's next state and whether the episode ended (the task decided, or the
/// environment ended it).
fn training_step<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    world: &mut Worker<E>,
    run: &mut Loop,
    task: usize,
    q: StateId,
) -> anyhow::Result<(StateId, bool)> {
    let want = agent.needs_features();
    // Act.
    let obs = observe(&world.env, want, &mut world.features);
    let epsilon = cfg.epsilon.at(run.curriculum.visit_steps());
    let mode = Mode::Train {
        epsilon,
        rng: &mut run.rng,
    };
    agent.act(task, q, &obs, mode, &mut world.action);
    // Step the world: it reports the new label, never a reward.
    let step = world.env.step(&world.action);
    env_error(&mut world.env)?;
    // Progress the task over the label: the rewards (1 where a formula becomes
    // true) and the episode's end follow from the automaton.
    let class = problem.class(step.label);
    let q2 = problem.next(q, class);
    // Record the transition, then update.
    let obs2 = observe(&world.env, want, &mut world.next_features);
    agent.record(task, q, &obs, &world.action, &obs2, class, q2);
    agent.update(task, q);
    run.stats.steps += 1;
    let ended = Automaton::is_terminal(q2) || step.terminated || step.truncated;
    Ok((q2, ended))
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

/// Runs the greedy tests of every task in the test environment (and its features'
/// buffer) and hands the point to the hooks.
fn test_now<E: Env, A: Agent<E::Action> + ?Sized>(
    problem: &Problem<E>,
    agent: &mut A,
    cfg: &TrainConfig,
    (test_env, features): (&mut E, &mut Vec<f32>),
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

/// Hands a checkpoint (the loop's state with the episode `under_way`, then the
/// agent's) to the hooks every `cfg.checkpoint_every` steps, and when the hooks ask
/// the loop to stop: it then returns [`Interrupted`].
fn checkpoint_if_due<E: Env, A: Agent<E::Action> + ?Sized>(
    agent: &mut A,
    cfg: &TrainConfig,
    run: &Loop,
    under_way: Option<Episode>,
    env: &E,
    hooks: &mut dyn Hooks,
) -> anyhow::Result<()> {
    let steps = run.stats.steps;
    let stop = hooks.should_stop();
    if !(stop || cfg.checkpoint_every > 0 && steps.is_multiple_of(cfg.checkpoint_every)) {
        return Ok(());
    }
    let state = run.state(run.train_seconds(), under_way, env)?;
    let mut bytes = Vec::new();
    crate::checkpoint::put_json(&mut bytes, &state)?;
    agent.save(&mut bytes)?;
    hooks.on_checkpoint(state.steps, &bytes)?;
    if stop {
        return Err(Interrupted { step: steps }.into());
    }
    #[cfg(feature = "test-hooks")]
    if cfg.stop_after.is_some_and(|n| steps >= n) {
        anyhow::bail!("stopped after the checkpoint at step {steps}");
    }
    Ok(())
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

/// What the agent observes of `env` now: its state, its label and (if `want`)
/// its features, written into `features`.
pub(super) fn observe<'a, E: Env>(env: &E, want: bool, features: &'a mut Vec<f32>) -> Obs<'a> {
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

/// The error an environment reported for its last reset or step, if any.
pub(super) fn env_error<E: Env>(env: &mut E) -> anyhow::Result<()> {
    match env.take_error() {
        Some(e) => Err(e),
        None => Ok(()),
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
    episode: Option<Episode>,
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
