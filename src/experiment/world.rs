//! Where the problems of a run come from: the [`World`] trait (the environment,
//! its tasks, the labels it can produce and HRL's options over it), the
//! [`Setup`] it builds, and the craft world of the paper ([`Craft`]).

use anyhow::{Context, Result};

use crate::algo::Problem;
use crate::env::craft::{self, CraftConfig, CraftMap, CraftWorld};
use crate::env::Env;
use crate::eval::optimal::{optimal_steps, optimal_value, value_of_steps};
use crate::ltl::{Alphabet, Automaton, FormulaId, Label, Names, Prop, Store, TaskSet, Vocab};
use crate::run::RunConfig;

/// A built problem, with what the run folder reports about it.
pub struct Setup<E = CraftWorld> {
    /// The problem.
    pub problem: Problem<E>,
    /// The task set (formulas and names).
    pub tasks: TaskSet,
    /// The fewest steps of each task (None: unsatisfiable or unknown).
    pub optimal_steps: Vec<Option<u32>>,
    /// The success threshold of the curriculum.
    pub p_succ: f64,
}

/// The action of a world's environment.
pub type ActionOf<W> = <<W as World>::Env as Env>::Action;

/// An agent over the environment `E`, as the agent factory builds it.
pub type BoxedAgent<E> = Box<dyn crate::algo::Agent<<E as Env>::Action>>;

/// Where the problems of a run come from: the environment and its tasks. The run
/// folder and the agents are the same whatever the world; [`Craft`] is the
/// paper's, and the Python package brings any Gymnasium environment.
pub trait World {
    /// The environment.
    type Env: Env;
    /// Every task of the run, those that arrive during it too, in one store; and
    /// the number of tasks present in each stage of the run.
    fn run_tasks(&self, cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)>;
    /// The problem of the first `present` tasks of `tasks` (all of a run's tasks).
    fn setup(&self, cfg: &RunConfig, tasks: TaskSet, present: usize) -> Result<Setup<Self::Env>>;
    /// Every label the environment can produce, if known in advance: sub-tasks
    /// handed from one agent to another are matched over them (else over every
    /// label of their propositions, which identifies fewer formulas).
    fn labels(&self, env: &Self::Env) -> Result<Option<Vec<Label>>>;
    /// The world to read a saved agent back in, when it is not this one (the
    /// saved run may have other tasks than this world's settings are made for).
    /// [default: this world]
    fn for_saved(&self) -> Option<Self>
    where
        Self: Sized,
    {
        None
    }
    /// Whether a replay buffer gathered on `old` is valid on `new` (the same
    /// dynamics and labels). [default: no, so a warm start keeps no buffer]
    fn same_env(&self, _old: &Self::Env, _new: &Self::Env) -> bool {
        false
    }
    /// HRL's options over the propositions `mask` of the tasks: the propositions
    /// that name an option and each option's formula, built in `store`.
    /// [default: `F p` for every proposition p]
    fn option_formulas(
        &self,
        store: &mut Store,
        _vocab: &Vocab,
        mask: Label,
    ) -> (Vec<Prop>, Vec<FormulaId>) {
        let props: Vec<Prop> = mask.props().collect();
        let formulas = props
            .iter()
            .map(|&p| {
                let goal = store.prop(p);
                store.eventually(goal)
            })
            .collect();
        (props, formulas)
    }
}

/// Every task of a run: `cfg.tasks`, then the tasks of each of
/// `cfg.train.arrivals` in order, in one store; and the number of tasks present in
/// each stage of the run (before the first arrival, after it, …). With `vocab` the
/// propositions are those; without, they are named as they appear.
pub fn load_run_tasks(cfg: &RunConfig, vocab: Option<&Vocab>) -> Result<(TaskSet, Vec<usize>)> {
    let semantics = cfg.train.semantics;
    let mut tasks = cfg.tasks.load_with("tasks", vocab, semantics)?;
    let mut present = vec![tasks.tasks.len()];
    for (i, a) in cfg.train.arrivals.iter().enumerate() {
        let set = a
            .tasks
            .load_with(&format!("train.arrivals[{i}]"), vocab, semantics)?;
        for t in set.tasks {
            let formula = match vocab {
                Some(v) => {
                    crate::ltl::parse_formula(&t.source, &mut Names::Known(v), &mut tasks.store)?
                }
                None => crate::ltl::parse_formula(
                    &t.source,
                    &mut Names::Infer(&mut tasks.vocab),
                    &mut tasks.store,
                )?,
            };
            tasks.tasks.push(crate::ltl::Task { formula, ..t });
        }
        present.push(tasks.tasks.len());
    }
    Ok((tasks, present))
}

/// The craft world of the paper: tasks by name or file, maps by number or file.
pub struct Craft;

impl World for Craft {
    type Env = CraftWorld;

    fn run_tasks(&self, cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
        run_tasks(cfg)
    }

    fn setup(&self, cfg: &RunConfig, tasks: TaskSet, present: usize) -> Result<Setup> {
        setup_of(cfg, tasks, present)
    }

    fn labels(&self, env: &CraftWorld) -> Result<Option<Vec<Label>>> {
        Ok(Some(env.labels()))
    }

    fn same_env(&self, old: &CraftWorld, new: &CraftWorld) -> bool {
        old.map().to_string() == new.map().to_string() && old.config() == new.config()
    }

    /// For the object propositions (not `is_night`, `at_shelter`): `F p`, and with
    /// the clock its safe version `(is_night -> at_shelter) U (p & (is_night ->
    /// at_shelter))`.
    fn option_formulas(
        &self,
        store: &mut Store,
        vocab: &Vocab,
        mask: Label,
    ) -> (Vec<Prop>, Vec<FormulaId>) {
        let clock = vocab
            .lookup("is_night")
            .zip(vocab.lookup("at_shelter"))
            .filter(|&(n, s)| n == craft::IS_NIGHT && s == craft::AT_SHELTER);
        let props: Vec<Prop> = mask
            .props()
            .filter(|&p| clock.is_none_or(|(n, s)| p != n && p != s))
            .collect();
        let night = clock.filter(|&(n, _)| mask.contains(n));
        let formulas = props
            .iter()
            .map(|&p| {
                let goal = store.prop(p);
                if let Some((is_night, at_shelter)) = night {
                    let not_night = store.not_prop(is_night);
                    let shelter = store.prop(at_shelter);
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
}

/// Loads the tasks and the map and computes the optimal values: every task of the
/// run, those that arrive during it too ([`run_tasks`]).
pub fn setup(cfg: &RunConfig) -> Result<Setup> {
    let (tasks, present) = run_tasks(cfg)?;
    let n = *present.last().expect("one stage at least");
    setup_of(cfg, tasks, n)
}

/// Every task of a craft-world run ([`load_run_tasks`] with the craft vocabulary).
pub fn run_tasks(cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
    load_run_tasks(cfg, Some(&craft::vocab()))
}

/// The problem of the first `present` tasks of `tasks` (all of a run's tasks). The
/// world is the same whichever tasks are present: with the clock when any task of
/// the run mentions `is_night`.
pub fn setup_of(cfg: &RunConfig, mut tasks: TaskSet, present: usize) -> Result<Setup> {
    let (env, automaton, all) = craft_problem(cfg, &mut tasks, present)?;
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
    let night = all.contains(craft::IS_NIGHT);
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

/// The craft world and the automaton of the first `present` tasks of `tasks`
/// (which keeps only those), and every proposition of all of them.
pub(crate) fn craft_problem(
    cfg: &RunConfig,
    tasks: &mut TaskSet,
    present: usize,
) -> Result<(CraftWorld, Automaton, Label)> {
    let vocab = craft::vocab();
    let all = Label(
        tasks
            .formulas()
            .iter()
            .fold(0, |m, &f| m | tasks.store.props(f).0),
    );
    tasks.tasks.truncate(present);
    let formulas = tasks.formulas();
    let automaton = Automaton::build(&mut tasks.store, &vocab, &formulas, &Alphabet::AllLabels)?;
    let map = CraftMap::load(&cfg.map).with_context(|| format!("cannot load map `{}`", cfg.map))?;
    let world_cfg = CraftConfig {
        slip: cfg.slip,
        ..CraftConfig::for_tasks(all)
    };
    Ok((CraftWorld::new(map, world_cfg)?, automaton, all))
}
