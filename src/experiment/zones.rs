//! The zones world as a source of problems: its tasks (over the colours), its
//! layout (the run's `map` key: `0`..`3`, `random:SEED` or a layout file), and the
//! value each task's test scores are divided by: the best run known of it
//! ([`crate::env::zones::optimum`]), the exact optimum wherever the bounds meet,
//! as the craft world's scores are divided by its exact optimum.

use anyhow::{bail, Context, Result};

use super::world::{load_run_tasks, Setup, World};
use crate::algo::Problem;
use crate::env::zones::optimum::{bounds, Bounds};
use crate::env::zones::reference::value_of;
use crate::env::zones::{vocab, Layout, ZonesWorld};
use crate::ltl::{Alphabet, Automaton, Label, TaskSet};
use crate::run::RunConfig;

/// The zones world: tasks by name (`zones-sequence`, `zones-interleaving`,
/// `zones-avoidance`) or file, layouts by number, seed or file.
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

    /// The same layout: the same dynamics and labels.
    fn same_env(&self, old: &ZonesWorld, new: &ZonesWorld) -> bool {
        old.layout() == new.layout()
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
                 zones-sequence, zones-interleaving and zones-avoidance (or a task file \
                 over red, green, blue, yellow)"
            );
        }
    }
    load_run_tasks(cfg, Some(&vocab()))
}

/// The layout of a run: its `map` key.
pub fn layout(cfg: &RunConfig) -> Result<Layout> {
    Layout::load(&cfg.map).with_context(|| format!("cannot load zones layout `{}`", cfg.map))
}

/// The zones world, the automaton of the first `present` tasks of `tasks` (which
/// keeps only those), and each task's bounds within a test episode's steps.
pub fn zones_problem(
    cfg: &RunConfig,
    tasks: &mut TaskSet,
    present: usize,
) -> Result<(ZonesWorld, Automaton, Vec<Bounds>)> {
    let world = ZonesWorld::new(layout(cfg)?);
    tasks.tasks.truncate(present);
    let formulas = tasks.formulas();
    let automaton = Automaton::build(
        &mut tasks.store,
        world.vocab(),
        &formulas,
        &Alphabet::AllLabels,
    )?;
    let max_steps = u32::try_from(cfg.train.test_steps).unwrap_or(u32::MAX);
    let b = bounds(world.layout(), &automaton, max_steps);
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
        let e = layout(&cfg("zones-sequence", "7")).unwrap_err();
        assert!(
            format!("{e:#}").contains("cannot load zones layout `7`"),
            "{e:#}"
        );
        let e = refuse_learner(&cfg("zones-sequence", "0")).to_string();
        assert!(e.contains("learner = \"dqn\""), "{e}");
    }
}
