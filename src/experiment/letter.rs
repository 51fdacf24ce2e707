//! The letter world as a source of problems: its tasks (over the letters `a`–`l`),
//! its layout (the run's `map` key) and the value each task's test scores are
//! divided by.
//!
//! The `map` key says where the letters lie:
//! - `random` (the default): a new layout at every episode. Training resets the
//!   world with a fresh seed from the run's random stream at every episode, so each
//!   episode draws its own layout ([`Layout::random`] of that seed). The periodic
//!   greedy test (`curve.csv`) resets every task with the run's seed
//!   (`train.seed`), so it runs on one fixed *test layout*, `Layout::random` of
//!   `train.seed` ([`test_layout`]), and is scored against that layout's exact
//!   optimum.
//! - `random:SEED`: the layout of `SEED`, the same at every episode.
//! - anything else: a layout file in the text format of [`Layout`], the same at
//!   every episode.
//!
//! The tabular learner indexes states by the agent's cell alone, which is only
//! meaningful within one layout: it is refused with `map = "random"`
//! ([`refuse_tabular`]) and works on a fixed layout.

use anyhow::{bail, Context, Result};

use super::world::{load_run_tasks, Setup, World};
use crate::algo::Problem;
use crate::env::letter::{vocab, Layout, LetterWorld};
use crate::env::Env;
use crate::eval::optimal::{optimal_steps, value_of_steps};
use crate::ltl::{Alphabet, Automaton, Label, TaskSet};
use crate::run::RunConfig;

/// The letter world: tasks by name (`letter-train`) or file, layouts drawn at
/// every episode (`random`), by seed (`random:SEED`) or from a file.
pub struct Letter;

impl World for Letter {
    type Env = LetterWorld;

    fn run_tasks(&self, cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
        run_tasks(cfg)
    }

    fn setup(&self, cfg: &RunConfig, tasks: TaskSet, present: usize) -> Result<Setup<LetterWorld>> {
        setup_of(cfg, tasks, present)
    }

    /// The empty label and each letter alone, on every layout.
    fn labels(&self, env: &LetterWorld) -> Result<Option<Vec<Label>>> {
        Ok(Some(env.labels()))
    }

    /// Both with a new layout every episode, or both on the same fixed layout.
    fn same_env(&self, old: &LetterWorld, new: &LetterWorld) -> bool {
        match (old.fixed_layout(), new.fixed_layout()) {
            (false, false) => true,
            (true, true) => old.layout() == new.layout(),
            _ => false,
        }
    }
}

/// The other worlds' task sets, which a letter run refuses by name.
const OTHER_SETS: [&str; 7] = [
    "sequence",
    "interleaving",
    "safety",
    "zones-sequence",
    "zones-interleaving",
    "zones-avoidance",
    "zones-train",
];

/// Every task of a letter run ([`load_run_tasks`] over the letters); another
/// world's task set is refused by name.
pub fn run_tasks(cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
    if let crate::algo::Tasks::Set(name) = &cfg.tasks {
        if OTHER_SETS.contains(&name.as_str()) && !std::path::Path::new(name).exists() {
            bail!(
                "tasks = \"{name}\" is another world's task set; the letter world's is \
                 letter-train-pairs (or letter-train, or a task file over the letters a-l)"
            );
        }
    }
    load_run_tasks(cfg, Some(&vocab()))
}

/// Whether the run's `map` is `random`: a new layout at every episode.
pub fn random_layouts(cfg: &RunConfig) -> bool {
    cfg.map == "random"
}

/// The fixed layout a `map` key names: `random:SEED` or a layout file (None for
/// `random`).
///
/// # Errors
/// A seed that is not a number, a file that cannot be read or is not a layout.
pub fn fixed_layout(map: &str) -> Result<Option<Layout>> {
    if map == "random" {
        return Ok(None);
    }
    let why = || {
        format!(
            "cannot load letter layout `{map}` (a letter layout is `random`, \
             `random:SEED` or a layout file)"
        )
    };
    if let Some(seed) = map.strip_prefix("random:") {
        let seed: u64 = seed
            .parse()
            .map_err(|_| anyhow::anyhow!("`{seed}` is not a seed"))
            .with_context(why)?;
        return Ok(Some(Layout::random(seed)));
    }
    let text = std::fs::read_to_string(map).with_context(why)?;
    Ok(Some(Layout::parse(&text).with_context(why)?))
}

/// The environment of a run: [`LetterWorld::new`] with `map = "random"`, else
/// the world on the fixed layout.
pub fn letter_env(cfg: &RunConfig) -> Result<LetterWorld> {
    Ok(match fixed_layout(&cfg.map)? {
        None => LetterWorld::new(),
        Some(l) => LetterWorld::with_layout(l),
    })
}

/// The layout the periodic greedy test runs on: the fixed layout, or with
/// `map = "random"` the layout of the run's seed (`train.seed`), which every
/// test episode is reset with.
pub fn test_layout(cfg: &RunConfig) -> Result<Layout> {
    Ok(fixed_layout(&cfg.map)?.unwrap_or_else(|| Layout::random(cfg.train.seed)))
}

/// The problem of the first `present` tasks of `tasks`: the automaton over the
/// world's labels ([`LetterWorld::labels`]), each task scored against its exact
/// optimum on the test layout ([`test_layout`]): `optimal` holds `γ^(T−1)` of its
/// fewest steps T, `optimal_steps` T (None: unsatisfiable there).
pub fn setup_of(cfg: &RunConfig, mut tasks: TaskSet, present: usize) -> Result<Setup<LetterWorld>> {
    let env = letter_env(cfg)?;
    tasks.tasks.truncate(present);
    let formulas = tasks.formulas();
    let automaton = Automaton::build(
        &mut tasks.store,
        env.vocab(),
        &formulas,
        &Alphabet::Labels(env.labels()),
    )?;
    let on_test = LetterWorld::with_layout(test_layout(cfg)?);
    let gamma = cfg.train.gamma;
    let steps: Vec<Option<u32>> = automaton
        .tasks()
        .iter()
        .map(|&t| optimal_steps(&on_test, &automaton, t))
        .collect();
    let optimal = steps.iter().map(|&s| value_of_steps(s, gamma)).collect();
    let p_succ = cfg.train.curriculum.p_succ.unwrap_or(0.9);
    Ok(Setup {
        problem: Problem::new(env, automaton, optimal),
        tasks,
        optimal_steps: steps,
        p_succ,
    })
}

/// Why a tabular run cannot learn with a new layout every episode.
pub fn refuse_tabular() -> anyhow::Error {
    anyhow::anyhow!(
        "learner = \"tabular\" indexes the letter world's states by the agent's cell, \
         which is only meaningful within one layout, and map = \"random\" draws a new \
         layout every episode: use --learner dqn, or a fixed layout (--map random:SEED \
         or a layout file)"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(tasks: &str, map: &str) -> RunConfig {
        RunConfig {
            world: crate::run::WorldKind::Letter,
            tasks: tasks.into(),
            map: map.into(),
            ..RunConfig::default()
        }
    }

    #[test]
    fn the_training_family_is_built_in_and_scored_on_the_test_layout() {
        let c = cfg("letter-train", "random");
        let (tasks, present) = run_tasks(&c).unwrap();
        assert_eq!(present, vec![156]);
        let s = setup_of(&c, tasks, 156).unwrap();
        assert!(!s.problem.env.fixed_layout());
        assert_eq!(test_layout(&c).unwrap(), Layout::random(c.train.seed));
        // Every training task is satisfiable on a benchmark layout.
        for (v, t) in s.problem.optimal.iter().zip(&s.optimal_steps) {
            let t = t.expect("satisfiable");
            assert_eq!(*v, 0.9f64.powi(t as i32 - 1));
        }
        // The periodic test's reset puts the world on the test layout.
        let mut env = s.problem.env.clone();
        env.reset(c.train.seed);
        assert_eq!(*env.layout(), test_layout(&c).unwrap());
    }

    #[test]
    fn fixed_layouts_by_seed_and_bad_specs_are_read_clearly() {
        let l = fixed_layout("random:7").unwrap().unwrap();
        assert_eq!(l, Layout::random(7));
        assert!(fixed_layout("random").unwrap().is_none());
        let e = fixed_layout("random:x").unwrap_err();
        assert!(format!("{e:#}").contains("`x` is not a seed"), "{e:#}");
        let e = fixed_layout("/no/such/layout").unwrap_err();
        assert!(
            format!("{e:#}").contains("cannot load letter layout `/no/such/layout`"),
            "{e:#}"
        );
        let e = run_tasks(&cfg("sequence", "random"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("letter-train"), "{e}");
    }
}
