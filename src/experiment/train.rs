//! One training run: build the problem, build (or restore) the agent, train stage
//! by stage, and write the run folder (`config.toml`, `curve.csv` as it goes,
//! `summary.json` at the end).
//!
//! [`run_in`] reads as its steps: the stages of the run (`Stages::new`), the
//! run folder claimed (`RunFolder::claim`: a run already done, the folder's
//! lock, the start — a checkpoint restored, or a fresh or warm-started agent:
//! `Stages::build` builds every agent of the run — and the curve), the stages
//! trained, writing the folder through its `RunHooks`, and the folder finished
//! with the summary (`RunHooks::finish`).

use std::fs;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};

use crate::algo::{self, Resumed, TestPoint, TrainStats};
use crate::env::Env;
use crate::ltl::TaskSet;
use crate::run::{
    Learner, RunConfig, Summary, WorldKind, CHECKPOINT_FILE, CONFIG_FILE, CURVE_FILE,
};

use super::agents::{build_agent, written_config};
use super::letter::{self, Letter};
use super::run_folder::{curve_prefix, decode_checkpoint, Claim, RunFolder, RunHooks, RunProgress};
use super::saved::save_agent;
use super::transfer;
use super::world::{BoxedAgent, Craft, Setup, World};
use super::zones::{refuse_learner, Zones};

/// How [`run_with`] treats the run folder.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Start afresh: ignore a checkpoint in the run folder, and overwrite a run
    /// there with other settings, finished or not.
    pub fresh: bool,
    /// Save the trained agent at the end: `agent.bin` (what
    /// [`super::saved::load_agent`] reads), network weights as
    /// `weights*.safetensors`, and `subtasks.json`.
    pub save: bool,
    /// Set from elsewhere (a Ctrl-C handler) to stop the run after the step under
    /// way: a checkpoint of that step is written, and the run returns
    /// [`algo::Interrupted`].
    pub stop: Option<Arc<AtomicBool>>,
}

/// Trains as `cfg` says and writes the run folder `out`. `progress` is told the
/// step and mean score at every test. Resumes from a checkpoint in `out` (see
/// [`run_with`]).
pub fn run(cfg: &RunConfig, out: &Path, progress: impl FnMut(&TestPoint)) -> Result<Summary> {
    run_with(cfg, out, RunOptions::default(), progress)
}

/// Like [`run`]. Unless `opts.fresh`, a checkpoint in `out` (written every
/// `cfg.train.checkpoint_every` steps) whose configuration is `config.toml` and
/// this run's exactly is resumed: `curve.csv` is cut back to the rows it counts and
/// training continues, so the folder ends as an uninterrupted run's would (timings
/// aside). An unusable checkpoint means a fresh start, with a note on stderr. The
/// checkpoint is deleted once `summary.json` is written.
///
/// A run already in `out` is never lost by accident: unless `opts.fresh`, a
/// folder whose `config.toml` holds other settings is an error that names them,
/// and a finished run with these settings is left as it is and its summary
/// returned (with a note on stderr).
///
/// With `cfg.init_from`, a fresh start begins from the agent saved there
/// ([`transfer::warm_start`]); a resumed run does not read it again (its
/// checkpoint holds the whole agent). With `cfg.train.arrivals`, the run trains in
/// stages, one per set of tasks present: at each arrival the automaton is rebuilt
/// over the tasks present, a larger agent takes over the smaller one's sub-tasks
/// ([`transfer::inherit`]), and the curriculum appends the new tasks; a checkpoint
/// records its stage.
pub fn run_with(
    cfg: &RunConfig,
    out: &Path,
    opts: RunOptions,
    progress: impl FnMut(&TestPoint),
) -> Result<Summary> {
    if cfg.train.semantics == crate::ltl::Semantics::Ltl {
        cfg.validate()?;
        return super::omega::run(cfg, out, opts.save, opts.fresh, progress);
    }
    match cfg.world {
        WorldKind::Craft => run_in(&Craft, cfg, out, opts, progress, &mut None),
        // The zones world's actions are continuous: a discrete learner is refused
        // before the run folder is touched.
        WorldKind::Zones => match cfg.learner {
            Learner::Tabular | Learner::Dqn | Learner::SharedDqn => Err(refuse_learner(cfg)),
            Learner::Sac => run_in(&Zones, cfg, out, opts, progress, &mut None),
        },
        // The tabular learner's states are cells of one layout: refused where
        // every episode draws a new one, before the run folder is touched.
        WorldKind::Letter if cfg.learner == Learner::Tabular && letter::random_layouts(cfg) => {
            Err(letter::refuse_tabular())
        }
        WorldKind::Letter => run_in(&Letter, cfg, out, opts, progress, &mut None),
    }
}

/// Like [`run_with`], in any world. The agent trained (to the end, or to where
/// the run stopped with an error after its start) is left in `trained`.
pub fn run_in<W: World>(
    world: &W,
    cfg: &RunConfig,
    out: &Path,
    opts: RunOptions,
    progress: impl FnMut(&TestPoint),
    trained: &mut Option<BoxedAgent<W::Env>>,
) -> Result<Summary> {
    let started = Instant::now();
    let mut stages = Stages::new(world, cfg)?;
    let folder = stages.folder(&opts);
    let claim = folder.claim(out, progress, || start(&mut stages, out, opts.fresh))?;
    let (mut hooks, mut resumed, mut setup, mut agent) = match claim {
        Claim::Done(summary) => return Ok(summary),
        Claim::Claimed(hooks, s) => (hooks, s.resumed, s.setup, s.agent),
    };
    // Wall time of the run's earlier processes, up to the checkpoint resumed.
    let earlier = resumed.as_ref().map_or(0.0, Resumed::seconds);
    let first = hooks.progress.stage;
    let trainee = (&mut setup, &mut agent, &mut resumed);
    let stats = match train_stages(&mut stages, first, trainee, &mut hooks) {
        Ok(stats) => stats,
        Err(e) => {
            *trained = Some(agent);
            return Err(e);
        }
    };
    let summary = hooks.finish(|so_far, out| {
        let seconds = earlier + started.elapsed().as_secs_f64();
        let summary = summary_of(cfg, &setup, agent.as_ref(), &stats, so_far, seconds);
        if opts.save {
            save_agent(out, &setup.problem.automaton, agent.as_ref())?;
        }
        Ok(summary)
    })?;
    *trained = Some(agent);
    Ok(summary)
}

/// The stages of a run: stage j trains up to step `ends[j]` with the first
/// `present[j]` tasks of `tasks` (every task of the run).
struct Stages<'w, W: World> {
    world: &'w W,
    cfg: &'w RunConfig,
    /// The settings the run writes into `config.toml` ([`written_config`]), which
    /// its agents are built with, and their text.
    written: RunConfig,
    config_text: String,
    tasks: TaskSet,
    present: Vec<usize>,
    ends: Vec<u64>,
    /// The last stage's setup, built first (the run's settings are resolved
    /// against it) and handed out once.
    last: Option<Setup<W::Env>>,
}

/// A stage's problem and its agent.
type Built<E> = (Setup<E>, BoxedAgent<E>);

impl<'w, W: World> Stages<'w, W> {
    /// The stages of `cfg` in `world`, and the settings the run writes, resolved
    /// against its last stage.
    fn new(world: &'w W, cfg: &'w RunConfig) -> Result<Self> {
        cfg.validate()?;
        let (tasks, present) = world.run_tasks(cfg)?;
        let ends: Vec<u64> = cfg
            .train
            .arrivals
            .iter()
            .map(|a| a.step)
            .chain([cfg.train.steps])
            .collect();
        let total = *present.last().expect("one stage at least");
        let last = world.setup(cfg, tasks.clone(), total)?;
        let written = written_config(cfg, &last.problem.env, &last.problem.automaton);
        Ok(Stages {
            world,
            cfg,
            config_text: written.to_toml(),
            written,
            tasks,
            present,
            ends,
            last: Some(last),
        })
    }

    /// What the run writes into its folder `out`, treated as `opts` say.
    fn folder(&self, opts: &RunOptions) -> RunFolder {
        let tasks = &self.tasks;
        RunFolder {
            written: self.written.clone(),
            config_text: self.config_text.clone(),
            task_names: (0..tasks.tasks.len()).map(|i| tasks.task_name(i)).collect(),
            columns: self.total(),
            fresh: opts.fresh,
            stop: opts.stop.clone(),
        }
    }

    /// The number of tasks of the whole run.
    fn total(&self) -> usize {
        *self.present.last().expect("one stage at least")
    }

    fn setup(&mut self, j: usize) -> Result<Setup<W::Env>> {
        match self.last.take() {
            Some(s) if j + 1 == self.present.len() => Ok(s),
            _ => self
                .world
                .setup(self.cfg, self.tasks.clone(), self.present[j]),
        }
    }

    /// The problem of stage `j` and a new agent for it: every agent of the run
    /// (restored, fresh, warm-started or grown at an arrival) is built here.
    fn build(&mut self, j: usize) -> Result<Built<W::Env>> {
        let mut setup = self.setup(j)?;
        let agent = build_agent(self.world, &self.written, &mut setup)?;
        Ok((setup, agent))
    }
}

/// What a run starts from: the loop state of a checkpoint resumed, and the
/// problem and agent of its first stage.
struct Start<E: Env> {
    resumed: Option<Resumed>,
    setup: Setup<E>,
    agent: BoxedAgent<E>,
}

/// The start of a run in `out`: its checkpoint unless `fresh` (if there is one and
/// it is usable) and the progress it records, else the agent of the first stage
/// (and no progress yet).
fn start<W: World>(
    stages: &mut Stages<'_, W>,
    out: &Path,
    fresh: bool,
) -> Result<(Option<RunProgress>, Start<W::Env>)> {
    if !fresh && out.join(CHECKPOINT_FILE).exists() {
        if let Some((progress, restored)) = restore_checkpoint(stages, out)? {
            return Ok((Some(progress), restored));
        }
    }
    let (setup, agent) = first_agent(stages, out)?;
    let fresh_start = Start {
        resumed: None,
        setup,
        agent,
    };
    Ok((None, fresh_start))
}

/// Reads the checkpoint of `out` and the progress it records, if it is this run's
/// and whole; else says why not on stderr and returns None.
fn restore_checkpoint<W: World>(
    stages: &mut Stages<'_, W>,
    out: &Path,
) -> Result<Option<(RunProgress, Start<W::Env>)>> {
    let (ckpt_path, curve_path) = (out.join(CHECKPOINT_FILE), out.join(CURVE_FILE));
    let mut attempt = || -> std::result::Result<_, String> {
        let bytes = fs::read(&ckpt_path).map_err(|e| e.to_string())?;
        let (saved, state) = decode_checkpoint(&bytes)?;
        let on_disk = fs::read_to_string(out.join(CONFIG_FILE)).unwrap_or_default();
        if saved.config != stages.config_text || on_disk != stages.config_text {
            return Err("its configuration is not this run's".into());
        }
        if saved.stage >= stages.present.len() {
            return Err("its stage is not one of this run's".into());
        }
        let prefix = curve_prefix(&curve_path, saved.rows)
            .ok_or("curve.csv has fewer rows than the checkpoint counts")?;
        let (setup, mut agent) = stages.build(saved.stage).map_err(|e| format!("{e:#}"))?;
        let r = algo::restore(&setup.problem, agent.as_mut(), &state)
            .map_err(|e| format!("cannot restore: {e}"))?;
        Ok((saved, prefix, r, setup, agent))
    };
    match attempt() {
        Ok((saved, prefix, r, setup, agent)) => {
            fs::write(&curve_path, prefix)
                .with_context(|| format!("cannot write {}", curve_path.display()))?;
            eprintln!(
                "{}: resuming from the checkpoint at step {}",
                out.display(),
                r.step()
            );
            let restored = Start {
                resumed: Some(r),
                setup,
                agent,
            };
            Ok(Some((saved, restored)))
        }
        Err(why) => {
            eprintln!(
                "{}: not resuming from {CHECKPOINT_FILE} ({why}); starting afresh",
                out.display()
            );
            Ok(None)
        }
    }
}

/// The agent of the first stage, fresh or warm-started from `cfg.init_from`.
fn first_agent<W: World>(stages: &mut Stages<'_, W>, out: &Path) -> Result<Built<W::Env>> {
    let (setup, mut agent) = stages.build(0)?;
    if let Some(dir) = &stages.cfg.init_from {
        let got = transfer::warm_start(
            stages.world,
            &stages.written,
            &setup,
            agent.as_mut(),
            Path::new(dir),
        )?;
        eprintln!(
            "{}: warm start from {dir}: {} of {} sub-tasks keep their Q-functions{}",
            out.display(),
            got.kept,
            got.kept + got.fresh,
            if got.replay {
                ", and the replay buffer is kept"
            } else {
                ""
            }
        );
    }
    Ok((setup, agent))
}

/// The problem, agent and loop state the stages train, handed on from stage to
/// stage.
type Trainee<'a, E> = (
    &'a mut Setup<E>,
    &'a mut BoxedAgent<E>,
    &'a mut Option<Resumed>,
);

/// Trains the stages from `first` on. At each arrival of tasks a larger automaton
/// and agent take over what the smaller one learned.
fn train_stages<W: World, P: FnMut(&TestPoint)>(
    stages: &mut Stages<'_, W>,
    first: usize,
    (setup, agent, resumed): Trainee<'_, W::Env>,
    hooks: &mut RunHooks<P>,
) -> Result<TrainStats> {
    let mut stats = None;
    for j in first..stages.present.len() {
        if j > first {
            let (next, mut grown) = stages.build(j)?;
            let env = &next.problem.env;
            transfer::inherit(
                agent.as_mut(),
                &setup.problem.automaton,
                grown.as_mut(),
                &next.problem.automaton,
                env.vocab(),
                stages.world.labels(env)?.as_deref(),
                true,
            )?;
            (*setup, *agent) = (next, grown);
            if let Some(r) = resumed.as_mut() {
                r.add_tasks(stages.present[j] - stages.present[j - 1]);
            }
        }
        hooks.progress.stage = j;
        let stage_cfg = algo::TrainConfig {
            steps: stages.ends[j],
            ..stages.cfg.train.clone()
        };
        let (s, end) = algo::train_stage(
            &setup.problem,
            agent.as_mut(),
            &stage_cfg,
            setup.p_succ,
            resumed.take(),
            hooks,
        )?;
        stats = Some(s);
        *resumed = Some(end);
    }
    Ok(stats.expect("one stage at least"))
}

/// The `summary.json` of a run that ended with `setup` and `agent`, its loop's
/// `stats`, the curve's `progress` and `seconds` of wall time in all.
fn summary_of<E: Env>(
    cfg: &RunConfig,
    setup: &Setup<E>,
    agent: &dyn algo::Agent<E::Action>,
    stats: &TrainStats,
    progress: RunProgress,
    seconds: f64,
) -> Summary {
    let RunProgress {
        steps_to_1, last, ..
    } = progress;
    Summary {
        final_score: last.as_ref().map_or(0.0, |(step, rewards)| {
            TestPoint {
                step: *step,
                rewards: rewards.clone(),
            }
            .mean()
        }),
        steps_to_1,
        steps: stats.steps,
        steps_per_second: stats.steps as f64 / stats.train_seconds.max(1e-9),
        subtasks: setup.problem.automaton.num_subtasks(),
        members: agent.num_members(),
        seconds,
        test_seconds: stats.test_seconds,
        episodes: stats.episodes,
        visits: stats.visits,
        algo: cfg.algo.name().into(),
        tasks: setup.tasks.name.clone(),
        map: cfg
            .map
            .parse::<u32>()
            .map_or_else(|_| cfg.map.clone().into(), Into::into),
        seed: cfg.train.seed,
        learner: cfg.learner.as_str().into(),
        optimal_steps: setup.optimal_steps.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::Algo;
    use crate::learn::BankConfig;
    use crate::run::Learner;

    const MAP: &str = "XXXXXXX\nXA   aX\nX     X\nX   b X\nXXXXXXX\n";
    const TASKS: &str = "F got_wood  # wood\nF (got_wood & F used_toolshed)  # plank\n";

    fn tiny_dqn(dir: &Path, algo: Algo) -> RunConfig {
        let map = dir.join("tiny.map");
        let tasks = dir.join("tiny.ltl");
        fs::write(&map, MAP).unwrap();
        fs::write(&tasks, TASKS).unwrap();
        let mut cfg = RunConfig {
            algo,
            learner: Learner::Dqn,
            tasks: tasks.to_string_lossy().into_owned().into(),
            map: map.to_string_lossy().into_owned(),
            ..RunConfig::default()
        };
        cfg.train.steps = 4_000;
        cfg.train.test_every = 500;
        cfg.train.seed = 7;
        cfg.train.epsilon.steps = 1_000;
        cfg.train.curriculum.min_steps = 500;
        cfg.dqn.learning_starts = 200;
        cfg.dqn.bank = BankConfig {
            hidden: vec![32, 32],
            lr: 1e-3,
            ..BankConfig::default()
        };
        cfg
    }

    #[test]
    fn dqn_lpopl_solves_a_tiny_map_deterministically() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = tiny_dqn(dir.path(), Algo::Lpopl);
        let a = run(&cfg, &dir.path().join("a"), |_| {}).unwrap();
        assert_eq!(a.final_score, 1.0, "DQN LPOPL did not learn the tiny map");
        run(&cfg, &dir.path().join("b"), |_| {}).unwrap();
        let curve = |r: &str| fs::read_to_string(dir.path().join(r).join("curve.csv")).unwrap();
        assert_eq!(curve("a"), curve("b"), "same seed, different curves");
        let written = fs::read_to_string(dir.path().join("a").join("config.toml")).unwrap();
        let back: RunConfig = toml::from_str(&written).unwrap();
        assert_eq!(back.dqn.feature_divisor, 12.0);
        assert_eq!(back.dqn.learning_starts, 200);
    }

    #[test]
    fn dqn_l_and_hrl_run_with_the_dqn_learner() {
        let dir = tempfile::tempdir().unwrap();
        for (i, algo) in [Algo::DqnL, Algo::HrlE, Algo::HrlL].into_iter().enumerate() {
            let mut cfg = tiny_dqn(dir.path(), algo);
            cfg.train.steps = 1_000;
            let out = dir.path().join(i.to_string());
            let s = run(&cfg, &out, |_| {}).unwrap();
            assert_eq!(s.steps, 1_000);
            // The curve has a row per test (every 500 steps), a score in [0, 1] per task
            // and their mean, and the summary's final score is that last mean.
            let curve = fs::read_to_string(out.join(crate::run::CURVE_FILE)).unwrap();
            let mut lines = curve.lines();
            assert_eq!(lines.next(), Some("step,wood,plank,mean"), "{algo:?}");
            let rows: Vec<Vec<f64>> = lines
                .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
                .collect();
            let steps: Vec<f64> = rows.iter().map(|r| r[0]).collect();
            assert_eq!(steps, [500.0, 1_000.0], "{algo:?}");
            for r in &rows {
                assert!(
                    r[1..].iter().all(|x| (0.0..=1.0).contains(x)),
                    "{algo:?}: {r:?}"
                );
                assert!((r[3] - (r[1] + r[2]) / 2.0).abs() < 1e-6, "{algo:?}: {r:?}");
            }
            assert!((s.final_score - rows[1][3]).abs() < 1e-6, "{algo:?}");
        }
    }

    #[test]
    fn a_zones_run_reaches_the_agent_factory_which_refuses_discrete_learners() {
        let dir = tempfile::tempdir().unwrap();
        let c = RunConfig {
            tasks: "zones-avoidance".into(),
            map: "random:4".into(),
            ..RunConfig::default()
        };
        let err = run_in(
            &Zones,
            &c,
            &dir.path().join("run"),
            Default::default(),
            |_| {},
            &mut None,
        )
        .map(drop)
        .unwrap_err();
        assert!(err.to_string().contains("a box of 2 dimensions"), "{err:#}");
    }
}
