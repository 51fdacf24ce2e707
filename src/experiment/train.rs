//! One training run: build the problem from names, train, and write the run folder
//! (`config.toml`, `curve.csv` as it goes, `summary.json` at the end).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::algo::flat::{FlatAgent, Product};
use crate::algo::hrl::{HrlAgent, HrlConfig};
use crate::algo::{self, Agent, Algo, Problem, TestPoint, TrainConfig};
use crate::env::craft::{self, CraftConfig, CraftMap, CraftWorld};
use crate::env::Env;
use crate::eval::optimal::{optimal_steps, optimal_value, value_of_steps};
use crate::experiment::grid::Learner;
use crate::learn::{DqnConfig, TabularConfig, TabularQ};
use crate::ltl::{Alphabet, Automaton, FormulaId, Prop, Store, TaskSet};

/// Everything that defines a run; written to `config.toml` in the run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// The algorithm.
    pub algo: Algo,
    /// The learner of the Q-functions.
    pub learner: Learner,
    /// The task set: a built-in name or a file.
    pub tasks: String,
    /// The map: `0`..`9` or a file.
    pub map: String,
    /// The probability that another action happens instead. [default: 0.0]
    pub slip: f64,
    /// The training loop.
    pub train: TrainConfig,
    /// The tabular learner.
    pub tabular: TabularConfig,
    /// The HRL meta-controller.
    pub hrl: HrlConfig,
    /// The DQN learner (used with `learner = "dqn"`).
    #[serde(default)]
    pub dqn: DqnConfig,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            algo: Algo::Lpopl,
            learner: Learner::Tabular,
            tasks: "sequence".into(),
            map: "0".into(),
            slip: 0.0,
            train: TrainConfig::default(),
            tabular: TabularConfig::default(),
            hrl: HrlConfig::default(),
            dqn: DqnConfig::default(),
        }
    }
}

/// A built problem, with what the run folder reports about it.
pub struct Setup {
    /// The problem.
    pub problem: Problem<CraftWorld>,
    /// The task set (formulas and names).
    pub tasks: TaskSet,
    /// The fewest steps of each task (None: unsatisfiable).
    pub optimal_steps: Vec<Option<u32>>,
    /// The success threshold of the curriculum.
    pub p_succ: f64,
}

/// Loads the tasks and the map and computes the optimal values.
pub fn setup(cfg: &RunConfig) -> Result<Setup> {
    let vocab = craft::vocab();
    let mut tasks = TaskSet::load(&cfg.tasks, Some(&vocab))?;
    let formulas = tasks.formulas();
    let automaton = Automaton::build(&mut tasks.store, &vocab, &formulas, &Alphabet::AllLabels)?;
    let map = CraftMap::load(&cfg.map)?;
    let world_cfg = CraftConfig {
        slip: cfg.slip,
        ..CraftConfig::for_tasks(automaton.mask())
    };
    let env = CraftWorld::new(map, world_cfg)?;
    let gamma = cfg.train.gamma;
    let steps: Vec<Option<u32>> = automaton
        .tasks()
        .iter()
        .map(|&t| optimal_steps(&env, &automaton, t))
        .collect();
    let optimal = if cfg.slip > 0.0 {
        automaton
            .tasks()
            .iter()
            .map(|&t| optimal_value(&env, &automaton, t, gamma))
            .collect()
    } else {
        steps.iter().map(|&s| value_of_steps(s, gamma)).collect()
    };
    let night = automaton.mask().contains(craft::IS_NIGHT);
    let p_succ = cfg
        .train
        .curriculum
        .p_succ
        .unwrap_or(if night { 0.5 } else { 0.9 });
    Ok(Setup {
        problem: Problem::new(env, automaton, optimal),
        tasks,
        optimal_steps: steps,
        p_succ,
    })
}

/// The option formulas of HRL: `F p` for every object proposition of the tasks, or
/// with the clock its safe version `(is_night -> at_shelter) U (p & (is_night -> at_shelter))`.
pub fn option_formulas(store: &mut Store, mask: crate::ltl::Label) -> (Vec<Prop>, Vec<FormulaId>) {
    let props: Vec<Prop> = mask
        .props()
        .filter(|&p| p != craft::AT_SHELTER && p != craft::IS_NIGHT)
        .collect();
    let night = mask.contains(craft::IS_NIGHT);
    let formulas = props
        .iter()
        .map(|&p| {
            let goal = store.prop(p);
            if night {
                let not_night = store.not_prop(craft::IS_NIGHT);
                let shelter = store.prop(craft::AT_SHELTER);
                let safe = store.or2(not_night, shelter);
                let body = store.and2(goal, safe);
                store.until(safe, body)
            } else {
                store.eventually(goal)
            }
        })
        .collect();
    (props, formulas)
}

/// Builds the agent of `cfg.algo` with the tabular learner.
pub fn tabular_agent(cfg: &RunConfig, setup: &mut Setup) -> Result<Box<dyn Agent>> {
    let p = &setup.problem;
    let states = Env::num_states(&p.env);
    let actions = Env::num_actions(&p.env);
    let gamma = cfg.train.gamma as f32;
    let q = |members| TabularQ::new(cfg.tabular, members, states, actions, gamma);
    Ok(match cfg.algo {
        Algo::Lpopl => Box::new(FlatAgent::lpopl(
            q(p.automaton.num_subtasks()),
            &p.automaton,
        )),
        Algo::DqnL => {
            let product = Product::new(&p.automaton);
            Box::new(FlatAgent::dqn_l(
                q(product.pairs.len()),
                &p.automaton,
                product,
            ))
        }
        Algo::HrlE | Algo::HrlL => {
            let vocab = craft::vocab();
            let (props, formulas) = option_formulas(&mut setup.tasks.store, p.automaton.mask());
            let options = Automaton::build(
                &mut setup.tasks.store,
                &vocab,
                &formulas,
                &Alphabet::AllLabels,
            )?;
            let options_q = q(options.num_subtasks());
            Box::new(HrlAgent::new(
                &p.env,
                &p.automaton,
                &options,
                props,
                options_q,
                cfg.hrl,
                cfg.train.gamma,
                cfg.algo == Algo::HrlL,
            ))
        }
    })
}

/// What `summary.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Mean normalised reward at the last test.
    pub final_score: f64,
    /// The first test step at which the mean reached 1.0 (None: never).
    pub steps_to_1: Option<u64>,
    /// Training steps.
    pub steps: u64,
    /// Training steps per second, tests excluded.
    pub steps_per_second: f64,
    /// Sub-tasks of the task set's automaton.
    pub subtasks: usize,
    /// Q-functions the agent learned.
    pub members: usize,
    /// Wall time of the whole run, seconds.
    pub seconds: f64,
    /// Seconds spent in tests.
    pub test_seconds: f64,
    /// Episodes started.
    pub episodes: u64,
    /// Curriculum visits.
    pub visits: u64,
    /// The algorithm.
    pub algo: String,
    /// The task set.
    pub tasks: String,
    /// The map: its number for the paper's maps, else the path.
    pub map: serde_json::Value,
    /// The seed.
    pub seed: u64,
    /// The learner.
    pub learner: String,
    /// The fewest steps of each task.
    pub optimal_steps: Vec<Option<u32>>,
}

/// Writes `bytes` to `path` atomically (a temporary file, then a rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

/// Trains as `cfg` says and writes the run folder `out`. `progress` is told the
/// step and mean score at every test.
pub fn run(cfg: &RunConfig, out: &Path, mut progress: impl FnMut(&TestPoint)) -> Result<Summary> {
    let started = Instant::now();
    let mut setup = setup(cfg)?;
    let mut agent = match cfg.learner {
        Learner::Tabular => tabular_agent(cfg, &mut setup)?,
        Learner::Dqn => crate::experiment::dqn_agent(cfg, &mut setup)?,
    };
    fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let _ = fs::remove_file(out.join("summary.json"));
    let mut written = cfg.clone();
    if cfg.learner == Learner::Dqn {
        written.dqn = crate::experiment::resolved_dqn_config(cfg, &setup);
    }
    write_atomic(
        &out.join("config.toml"),
        toml::to_string(&written)?.as_bytes(),
    )?;
    let curve_path = out.join("curve.csv");
    let mut curve = std::io::BufWriter::new(
        fs::File::create(&curve_path)
            .with_context(|| format!("cannot create {}", curve_path.display()))?,
    );
    let names: Vec<String> = (0..setup.tasks.tasks.len())
        .map(|i| setup.tasks.task_name(i))
        .collect();
    writeln!(curve, "step,{},mean", names.join(","))?;
    curve.flush()?;
    let mut last: Option<TestPoint> = None;
    let mut steps_to_1 = None;
    let stats = algo::train(
        &setup.problem,
        agent.as_mut(),
        &cfg.train,
        setup.p_succ,
        |point| {
            let cells: Vec<String> = point.rewards.iter().map(|r| format!("{r:.6}")).collect();
            writeln!(
                curve,
                "{},{},{:.6}",
                point.step,
                cells.join(","),
                point.mean()
            )?;
            curve.flush()?;
            if steps_to_1.is_none() && point.mean() >= 1.0 - 1e-9 {
                steps_to_1 = Some(point.step);
            }
            progress(point);
            last = Some(point.clone());
            Ok(())
        },
    )?;
    drop(curve);
    let seconds = started.elapsed().as_secs_f64();
    let summary = Summary {
        final_score: last.as_ref().map_or(0.0, TestPoint::mean),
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
    };
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(summary)
}

/// The default run folder of a configuration: `runs/<tasks>/<algo>/map<m>/seed<s>`.
pub fn default_out(cfg: &RunConfig) -> PathBuf {
    let tasks = Path::new(&cfg.tasks)
        .file_stem()
        .map_or_else(|| cfg.tasks.clone(), |s| s.to_string_lossy().into_owned());
    let map = Path::new(&cfg.map)
        .file_stem()
        .map_or_else(|| cfg.map.clone(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("runs")
        .join(tasks)
        .join(cfg.algo.name())
        .join(format!("map{map}"))
        .join(format!("seed{}", cfg.train.seed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::BankConfig;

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
            tasks: tasks.to_string_lossy().into_owned(),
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
            let s = run(&cfg, &dir.path().join(i.to_string()), |_| {}).unwrap();
            assert_eq!(s.steps, 1_000);
        }
    }
}
