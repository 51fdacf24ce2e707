//! The zones world as a source of problems: its tasks (over the colours), its
//! layout (the run's `map` key), its features (`[zones] observation`), and the
//! value each task's test scores are divided by: the best run known of it
//! ([`crate::env::zones::optimum`]), the exact optimum wherever the bounds meet,
//! as the craft world's scores are divided by its exact optimum.
//!
//! The `map` key says where the zones lie:
//! - `random`: a new layout at every episode. Training resets the world with a
//!   fresh seed from the run's random stream at every episode, so each episode
//!   draws its own layout ([`Layout::field`] of that seed). The periodic greedy
//!   test (`curve.csv`) resets every task with the run's seed (`train.seed`), so
//!   it runs on one fixed *test layout*, `Layout::field` of `train.seed`
//!   ([`test_layout`]), and is scored against that layout's optimum. The world
//!   truncates a training episode on its 100th step
//!   ([`crate::env::zones::RANDOM_TIME_LIMIT`]), so that training meets a new
//!   layout at least that often.
//! - `0`..`3`, `random:SEED`, `field:SEED` or a layout file
//!   ([`Layout::load`]): that layout at every episode.

use anyhow::{bail, Context, Result};

use super::world::{load_run_tasks, Setup, World};
use crate::algo::Problem;
use crate::env::zones::optimum::{bounds, Bounds};
use crate::env::zones::reference::value_of;
use crate::env::zones::{vocab, Layout, Observation, ZonesWorld};
use crate::ltl::{Alphabet, Automaton, Label, TaskSet};
use crate::run::RunConfig;

/// The zones world: tasks by name (`zones-sequence`, `zones-interleaving`,
/// `zones-avoidance`) or file, layouts drawn at every episode (`random`) or
/// fixed, by number, seed or file.
pub struct Zones;

impl World for Zones {
    type Env = ZonesWorld;

    fn run_tasks(&self, cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
        run_tasks(cfg)
    }

    fn setup(&self, cfg: &RunConfig, tasks: TaskSet, present: usize) -> Result<Setup<ZonesWorld>> {
        setup_of(cfg, tasks, present)
    }

    /// Exact without overlapping zones, a superset with them
    /// ([`ZonesWorld::labels`]).
    fn labels(&self, env: &ZonesWorld) -> Result<Option<Vec<Label>>> {
        Ok(Some(env.labels()))
    }

    /// The same features, and both with a new layout every episode or both on
    /// the same fixed layout: the same dynamics and labels.
    fn same_env(&self, old: &ZonesWorld, new: &ZonesWorld) -> bool {
        let layouts = match (old.fixed_layout(), new.fixed_layout()) {
            (false, false) => true,
            (true, true) => old.layout() == new.layout(),
            _ => false,
        };
        layouts && old.observation() == new.observation()
    }
}

/// The craft world's task sets, which a zones run refuses by name.
const CRAFT_SETS: [&str; 3] = ["sequence", "interleaving", "safety"];

/// Every task of a zones run ([`load_run_tasks`] over the colours); a craft task
/// set's name is refused with the zones sets' names.
pub fn run_tasks(cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
    if let crate::algo::Tasks::Set(name) = &cfg.tasks {
        if CRAFT_SETS.contains(&name.as_str()) && !std::path::Path::new(name).exists() {
            bail!(
                "tasks = \"{name}\" is a craft-world task set; the zones world's are \
                 zones-train, zones-sequence, zones-interleaving and zones-avoidance (or a task file \
                 over red, green, blue, yellow)"
            );
        }
    }
    load_run_tasks(cfg, Some(&vocab()))
}

/// Whether the run's `map` is `random`: a new layout at every episode.
pub fn random_layouts(cfg: &RunConfig) -> bool {
    cfg.map == "random"
}

/// The run's configuration `cfg` set to evaluate on `map`: the agent keeps the
/// features it learned on (`zones.observation`, by default the run's layout's),
/// whichever layout it meets.
pub fn evaluate_on(cfg: &mut RunConfig, map: &str) {
    let learned = cfg.zones.observation;
    cfg.zones.observation = Some(learned.unwrap_or(Observation::default_for(!random_layouts(cfg))));
    cfg.map = map.to_string();
}

/// The fixed layout of a run, its `map` key (None for `random`).
pub fn fixed_layout(cfg: &RunConfig) -> Result<Option<Layout>> {
    if random_layouts(cfg) {
        return Ok(None);
    }
    Layout::load(&cfg.map)
        .map(Some)
        .with_context(|| format!("cannot load zones layout `{}`", cfg.map))
}

/// The layout the periodic greedy test runs on: the fixed layout, or with
/// `map = "random"` the layout of the run's seed (`train.seed`), which every
/// test episode is reset with.
pub fn test_layout(cfg: &RunConfig) -> Result<Layout> {
    Ok(fixed_layout(cfg)?.unwrap_or_else(|| Layout::field(cfg.train.seed)))
}

/// The environment of a run: [`ZonesWorld::with_random_layouts`] with
/// `map = "random"`, else the world on the fixed layout; with the features of
/// `zones.observation` (by default [`Observation::default_for`] the layout).
pub fn zones_env(cfg: &RunConfig) -> Result<ZonesWorld> {
    let world = match fixed_layout(cfg)? {
        None => ZonesWorld::with_random_layouts(),
        Some(l) => ZonesWorld::new(l),
    };
    let fixed = world.fixed_layout();
    let observation = cfg
        .zones
        .observation
        .unwrap_or(Observation::default_for(fixed));
    Ok(world.with_observation(observation)?)
}

/// The zones world, the automaton of the first `present` tasks of `tasks` (which
/// keeps only those), and each task's bounds on the test layout ([`test_layout`])
/// within a test episode's steps.
pub fn zones_problem(
    cfg: &RunConfig,
    tasks: &mut TaskSet,
    present: usize,
) -> Result<(ZonesWorld, Automaton, Vec<Bounds>)> {
    let world = zones_env(cfg)?;
    tasks.tasks.truncate(present);
    let formulas = tasks.formulas();
    let automaton = Automaton::build(
        &mut tasks.store,
        world.vocab(),
        &formulas,
        &Alphabet::AllLabels,
    )?;
    let max_steps = u32::try_from(cfg.train.test_steps).unwrap_or(u32::MAX);
    // The test layout: the world's fixed one, or that of the run's seed.
    let on_test = if world.fixed_layout() {
        world.layout().clone()
    } else {
        Layout::field(cfg.train.seed)
    };
    let b = bounds(&on_test, &automaton, max_steps);
    Ok((world, automaton, b))
}

/// The problem of the first `present` tasks of `tasks`, scored against the best
/// run known of each: `optimal` holds `γ^(T−1)` of its steps T, `optimal_steps`
/// T ([`Bounds::scoring_steps`]; None: no order of zones satisfies the task).
pub fn setup_of(cfg: &RunConfig, mut tasks: TaskSet, present: usize) -> Result<Setup<ZonesWorld>> {
    let (world, automaton, bounds) = zones_problem(cfg, &mut tasks, present)?;
    let gamma = cfg.train.gamma;
    let steps: Vec<Option<u32>> = bounds.iter().map(Bounds::scoring_steps).collect();
    let optimal = steps.iter().map(|&t| value_of(t, gamma)).collect();
    let p_succ = cfg.train.curriculum.p_succ.unwrap_or(0.9);
    Ok(Setup {
        problem: Problem::new(world, automaton, optimal),
        tasks,
        optimal_steps: steps,
        p_succ,
    })
}

/// Why a run's learner cannot act in the zones world: its actions are continuous
/// (a velocity in `[-1, 1]²`), and the tabular and DQN learners pick among
/// discrete actions.
pub fn refuse_learner(cfg: &RunConfig) -> anyhow::Error {
    anyhow::anyhow!(
        "the zones world's actions are continuous (a velocity in [-1, 1]^2): learner = \
         \"{}\" picks among discrete actions; use --learner sac (learner = \"sac\"), which \
         takes continuous actions",
        cfg.learner.as_str()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(tasks: &str, map: &str) -> RunConfig {
        RunConfig {
            tasks: tasks.into(),
            map: map.into(),
            ..RunConfig::default()
        }
    }

    #[test]
    fn a_zones_setup_scores_against_the_exact_optima() {
        let c = cfg("zones-sequence", "0");
        let (tasks, present) = run_tasks(&c).unwrap();
        assert_eq!(present, vec![10]);
        let s = setup_of(&c, tasks, 10).unwrap();
        assert_eq!(s.problem.optimal.len(), 10);
        let mut tasks = run_tasks(&c).unwrap().0;
        let (_, _, bounds) = zones_problem(&c, &mut tasks, 10).unwrap();
        for ((v, t), b) in s.problem.optimal.iter().zip(&s.optimal_steps).zip(&bounds) {
            let t = t.expect("every sequence task is satisfiable on layout 0");
            assert_eq!(*v, 0.9f64.powi(t as i32 - 1));
            // The exact optimum, never faster than the reference's bound.
            assert_eq!(Some(t), b.optimum.exact());
            assert!(t >= b.reference.steps.unwrap());
        }
    }

    #[test]
    fn random_layouts_train_on_a_new_layout_and_test_on_the_seeds() {
        let mut c = cfg("zones-sequence", "random");
        c.world = crate::run::WorldKind::Zones;
        c.train.seed = 4;
        let (tasks, _) = run_tasks(&c).unwrap();
        let s = setup_of(&c, tasks, 10).unwrap();
        let env = &s.problem.env;
        assert!(!env.fixed_layout());
        assert_eq!(env.observation(), Observation::Lidar);
        assert_eq!(test_layout(&c).unwrap(), Layout::field(4));
        // Scored against the exact optima on the test layout.
        let mut tasks = run_tasks(&c).unwrap().0;
        let (_, _, bounds) = zones_problem(&c, &mut tasks, 10).unwrap();
        let on_test = crate::env::zones::optimum::bounds(
            &Layout::field(4),
            &s.problem.automaton,
            u32::try_from(c.train.test_steps).unwrap(),
        );
        assert_eq!(bounds, on_test);
        for (t, b) in s.optimal_steps.iter().zip(&bounds) {
            assert_eq!(*t, b.optimum.exact());
        }
        // The periodic test's reset puts the world on the test layout.
        let mut env = env.clone();
        crate::env::Env::reset(&mut env, c.train.seed);
        assert_eq!(*env.layout(), Layout::field(4));
        // The observation setting, and the layout's order refused.
        c.zones.observation = Some(Observation::Sorted);
        assert_eq!(zones_env(&c).unwrap().num_features(), 20);
        c.zones.observation = Some(Observation::Layout);
        let e = format!("{:#}", zones_env(&c).unwrap_err());
        assert!(e.contains("use \"sorted\" or \"lidar\""), "{e}");
        // A fixed layout keeps the layout's order unless told.
        let f = cfg("zones-sequence", "field:4");
        let w = zones_env(&f).unwrap();
        assert!(w.fixed_layout() && w.observation() == Observation::Layout);
        assert_eq!(*w.layout(), Layout::field(4));
        let z = Zones;
        let sorted = ZonesWorld::new(Layout::field(4))
            .with_observation(Observation::Sorted)
            .unwrap();
        assert!(World::same_env(&z, &w, &w.clone()));
        assert!(!World::same_env(&z, &w, &sorted));
        assert!(!World::same_env(
            &z,
            &sorted,
            &ZonesWorld::with_random_layouts()
        ));
        let r = ZonesWorld::with_random_layouts();
        assert!(World::same_env(&z, &r, &r.clone()));
    }

    #[test]
    fn the_world_key_is_written_for_zones_only() {
        assert!(!RunConfig::default().to_toml().contains("world"));
        let z = RunConfig {
            world: crate::run::WorldKind::Zones,
            ..RunConfig::default()
        };
        let text = z.to_toml();
        assert!(text.contains("world = \"zones\""), "{text}");
        let back: RunConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, z);
    }

    #[test]
    fn craft_task_sets_and_bad_layouts_are_refused_clearly() {
        let e = run_tasks(&cfg("sequence", "0")).unwrap_err().to_string();
        assert!(
            e.contains("zones-sequence, zones-interleaving and zones-avoidance"),
            "{e}"
        );
        let e = run_tasks(&cfg("F got_wood", "0")).map(drop);
        assert!(e.is_err());
        let e = fixed_layout(&cfg("zones-sequence", "7")).unwrap_err();
        assert!(
            format!("{e:#}").contains("cannot load zones layout `7`"),
            "{e:#}"
        );
        let e = refuse_learner(&cfg("zones-sequence", "0")).to_string();
        assert!(e.contains("learner = \"dqn\""), "{e}");
    }
}
