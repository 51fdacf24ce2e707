//! New tasks for a trained agent: which sub-tasks of a new task set an LPOPL agent
//! has learned already (*coverage*), greedy runs of the tasks it covers without any
//! training (*zero-shot* evaluation), and the hand-over of learned sub-tasks to an
//! agent for another task set (a *warm start*, and tasks that arrive during a run).
//!
//! # Matching sub-tasks
//!
//! Every sub-task of LPOPL has its own Q-function, learned off-policy from every
//! transition, so a new task can reuse the Q-function of any learned sub-task that
//! *means the same*. Two formulas mean the same here when the project's automaton
//! identifies them: [`match_subtasks`] builds **one** automaton over the old agent's
//! sub-tasks (one representative formula each) and the new formulas together,
//! extracted and minimised over the labels the environment can produce
//! ([`crate::env::craft::CraftWorld::labels`] in the craft world), not over every subset of propositions. Each old
//! sub-task and each new formula is a task of that automaton, so it lands on one of
//! its states; a state reached by an old sub-task is *learned*, by that sub-task's
//! Q-function. Formulas written differently (`F b | F (a & F b)` and `F b`), or that
//! differ only on labels the world never shows (`F (a & !b)` and `F a` when a and
//! b are never true together), are one state. (A formula that can no longer be
//! satisfied but is not `false`, such as `F (a & b)` there, stays a sub-task of its
//! own: minimisation keeps `false` apart from the states that never end.) Several old sub-tasks may land on one
//! state (the agent's own automaton is minimised over all labels, so it keeps apart
//! what the world cannot tell apart); the first of them answers for it — their
//! values agree once learned.
//!
//! A new task is *covered* when every sub-task reachable from it (its state and all
//! states after it, over the environment's labels, `true` and `false` aside) is
//! learned; it then runs greedily on the old Q-functions, through the matching.
//! The old agent's formulas are carried into the new store by their text, which
//! parses back to the same formula (`parse(print(f)) == f`, a property test of
//! `ltl`).

use std::any::Any;
use std::collections::VecDeque;
use std::path::Path;

use anyhow::{bail, ensure, Context, Result};
use serde::Serialize;

use crate::algo::flat::member_subtask;
use crate::algo::{self, Agent, Algo, Mode, Problem};
use crate::env::craft::{self, CraftWorld};
use crate::env::Env;
use crate::eval::optimal::{optimal_steps, optimal_value, value_of_steps};
use crate::learn::{DqnQ, Obs, TabularQ};
use crate::ltl::{
    parse_formula, Alphabet, Automaton, FormulaId, Label, Names, StateId, Store, TaskSet, Vocab,
};
use crate::run::RunConfig;

use super::saved::{load_agent, load_agent_in};
use super::world::{ActionOf, Setup, World};

/// One automaton over an old agent's sub-tasks and new formulas, and which of its
/// states the old agent has learned.
#[derive(Clone, Debug)]
pub struct Matching {
    /// The automaton of the old sub-tasks and the new formulas, minimised over the
    /// environment's labels.
    pub automaton: Automaton,
    /// Per state of [`Matching::automaton`]: the old sub-task (member index) that
    /// has learned it, if any.
    pub learned: Vec<Option<usize>>,
    /// The state of each new formula, in order.
    pub new: Vec<StateId>,
}

/// The sub-tasks of one new task and whether they are learned.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Coverage {
    /// The states reachable from the task (itself first), `true`/`false` aside.
    pub subtasks: Vec<StateId>,
    /// Those of them no old sub-task has learned.
    pub missing: Vec<StateId>,
}

impl Coverage {
    /// Whether every reachable sub-task is learned.
    pub fn covered(&self) -> bool {
        self.missing.is_empty()
    }
}

/// Carries formulas written with the craft vocabulary (an automaton's state texts,
/// a task file's lines) into `store`.
pub fn reparse(store: &mut Store, texts: &[&str]) -> Result<Vec<FormulaId>> {
    reparse_in(store, &craft::vocab(), texts)
}

/// Carries formulas written with the propositions of `vocab` into `store`.
pub fn reparse_in(store: &mut Store, vocab: &Vocab, texts: &[&str]) -> Result<Vec<FormulaId>> {
    texts
        .iter()
        .map(|t| {
            parse_formula(t, &mut Names::Known(vocab), store)
                .with_context(|| format!("cannot read the formula `{t}`"))
        })
        .collect()
}

/// Matches the sub-tasks `old` (member `m` is `old[m]`, a formula in `store`)
/// against the formulas `new` over the craft world's `labels` (see the module
/// doc).
pub fn match_subtasks(
    store: &mut Store,
    labels: &[Label],
    old: &[FormulaId],
    new: &[FormulaId],
) -> Result<Matching> {
    match_subtasks_in(store, &craft::vocab(), Some(labels), old, new)
}

/// Like [`match_subtasks`], over the propositions of `vocab` and, if known, the
/// environment's `labels` (else every label of the formulas' propositions).
pub fn match_subtasks_in(
    store: &mut Store,
    vocab: &Vocab,
    labels: Option<&[Label]>,
    old: &[FormulaId],
    new: &[FormulaId],
) -> Result<Matching> {
    let all: Vec<FormulaId> = old.iter().chain(new).copied().collect();
    let alphabet = match labels {
        Some(l) => Alphabet::Labels(l.to_vec()),
        None => Alphabet::AllLabels,
    };
    let automaton = Automaton::build(store, vocab, &all, &alphabet)?;
    let mut learned = vec![None; automaton.num_states()];
    for (m, &q) in automaton.tasks()[..old.len()].iter().enumerate() {
        if !Automaton::is_terminal(q) && learned[q].is_none() {
            learned[q] = Some(m);
        }
    }
    Ok(Matching {
        new: automaton.tasks()[old.len()..].to_vec(),
        automaton,
        learned,
    })
}

impl Matching {
    /// The sub-tasks reachable from state `q0`, breadth-first, and those not learned.
    pub fn coverage(&self, q0: StateId) -> Coverage {
        let a = &self.automaton;
        let mut seen = vec![false; a.num_states()];
        let mut order = Vec::new();
        let mut queue = VecDeque::from([q0]);
        while let Some(q) = queue.pop_front() {
            if Automaton::is_terminal(q) || std::mem::replace(&mut seen[q], true) {
                continue;
            }
            order.push(q);
            queue.extend((0..a.classes().len()).map(|c| a.next(q, c)));
        }
        let missing = order
            .iter()
            .copied()
            .filter(|&q| self.learned[q].is_none())
            .collect();
        Coverage {
            subtasks: order,
            missing,
        }
    }

    /// The text of state `q`.
    pub fn text(&self, q: StateId) -> &str {
        &self.automaton.states()[q].text
    }
}

/// The formulas of an automaton's sub-tasks, in member order
/// ([`crate::algo::flat::subtask_member`]), as text.
pub fn subtask_texts(automaton: &Automaton) -> Vec<String> {
    automaton
        .subtasks()
        .map(|q| automaton.states()[q].text.clone())
        .collect()
}

/// An agent seen through a matching: the automaton states of the matching's
/// automaton are handed to the old agent as the states of its own automaton.
pub(crate) struct Through<'a, A = usize> {
    pub(crate) agent: &'a mut dyn Agent<A>,
    /// Per matching state: the old agent's automaton state (its member's sub-task).
    pub(crate) state: Vec<StateId>,
}

impl<A> Agent<A> for Through<'_, A> {
    fn needs_features(&self) -> bool {
        self.agent.needs_features()
    }
    fn begin(&mut self, task: usize, q: StateId, obs: &Obs<'_>, test: bool) {
        self.agent.begin(task, self.state[q], obs, test);
    }
    fn act(&mut self, task: usize, q: StateId, obs: &Obs<'_>, mode: Mode<'_>, action: &mut A) {
        self.agent.act(task, self.state[q], obs, mode, action);
    }
    fn record(
        &mut self,
        _: usize,
        _: StateId,
        _: &Obs<'_>,
        _: &A,
        _: &Obs<'_>,
        _: u32,
        _: StateId,
    ) {
        unreachable!("a zero-shot agent only acts")
    }
    fn update(&mut self, _: usize, _: StateId) {
        unreachable!("a zero-shot agent only acts")
    }
    fn num_members(&self) -> usize {
        self.agent.num_members()
    }
}

/// One task of a zero-shot evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct TaskResult {
    /// The formula as written in the task file.
    pub formula: String,
    /// Its short name (the comment's first word, else `task<i>`).
    #[serde(skip)]
    pub name: String,
    /// Its sub-tasks (the matching's state texts), itself first.
    #[serde(skip)]
    pub subtasks: Vec<String>,
    /// Whether each of them is learned.
    #[serde(skip)]
    pub learned: Vec<bool>,
    /// Whether every sub-task is learned.
    pub covered: bool,
    /// The sub-tasks not learned.
    pub missing: Vec<String>,
    /// The normalised reward of the greedy run; None when not covered (not run).
    pub score: Option<f64>,
    /// The steps the greedy run took (None: not run).
    #[serde(skip)]
    pub steps: Option<usize>,
    /// The fewest steps that satisfy the task on this map.
    #[serde(skip)]
    pub optimal_steps: Option<u32>,
}

/// A zero-shot evaluation of a task set.
#[derive(Clone, Debug, Serialize)]
pub struct ZeroShot {
    /// Every task, in file order.
    pub tasks: Vec<TaskResult>,
    /// The number of covered tasks.
    pub covered: usize,
    /// The mean score of the covered tasks (None: none covered).
    pub mean_score: Option<f64>,
}

/// New tasks matched against the sub-tasks a saved LPOPL agent has learned.
pub(crate) struct NewTasks {
    /// The new tasks, read under the run's semantics.
    pub(crate) set: TaskSet,
    /// The agent's sub-tasks, in member order.
    pub(crate) old: Vec<FormulaId>,
    /// The matching of the new tasks' sub-tasks with the agent's.
    pub(crate) matching: Matching,
    /// Per matching state: the agent's automaton state of the same sub-task
    /// ([`Automaton::FALSE`] where the agent has not learned it).
    pub(crate) state: Vec<StateId>,
}

/// Reads `tasks` into the store of the agent saved in `dir` (set up as `setup`,
/// trained as `cfg`) and matches their sub-tasks with the agent's over the labels
/// of `env` (zero-shot evaluation and composition).
pub(crate) fn match_new_tasks(
    cfg: &RunConfig,
    setup: &mut Setup,
    env: &CraftWorld,
    tasks: &str,
    dir: &Path,
) -> Result<NewTasks> {
    let check = |mask: Label| {
        if mask.contains(craft::IS_NIGHT) && !env.config().clock {
            bail!(
                "the tasks mention is_night, but {} was trained without the day/night clock",
                dir.display()
            );
        }
        Ok(())
    };
    match_new_tasks_in(
        cfg,
        setup,
        &craft::vocab(),
        &env.labels(),
        tasks,
        dir,
        check,
    )
}

/// Like [`match_new_tasks`], in any world: the tasks are read over `vocab` and
/// matched over `labels`; `check` sees the propositions of the new tasks before
/// they are matched, and may refuse them.
pub(crate) fn match_new_tasks_in<E: Env>(
    cfg: &RunConfig,
    setup: &mut Setup<E>,
    vocab: &Vocab,
    labels: &[Label],
    tasks: &str,
    dir: &Path,
    check: impl FnOnce(Label) -> Result<()>,
) -> Result<NewTasks> {
    ensure!(
        cfg.algo == Algo::Lpopl,
        "zero-shot evaluation needs LPOPL: {} holds a {} agent, which has no \
         Q-function per sub-task to reuse on other tasks",
        dir.display(),
        cfg.algo.name()
    );
    // The tasks are read under the run's semantics, into its store.
    let set = TaskSet::load_with(tasks, Some(vocab), cfg.train.semantics)
        .with_context(|| format!("cannot load tasks `{tasks}`"))?;
    let old_auto = setup.problem.automaton.clone();
    let store = &mut setup.tasks.store;
    let old: Vec<FormulaId> = old_auto
        .subtasks()
        .map(|q| old_auto.states()[q].formula)
        .collect();
    let sources: Vec<&str> = set.tasks.iter().map(|t| t.source.as_str()).collect();
    let new = reparse_in(store, vocab, &sources)?;
    let mask = Label(new.iter().fold(0, |m, &f| m | store.props(f).0));
    check(mask)?;
    let matching = match_subtasks_in(store, vocab, Some(labels), &old, &new)?;
    let state: Vec<StateId> = matching
        .learned
        .iter()
        .map(|m| m.map_or(Automaton::FALSE, member_subtask))
        .collect();
    Ok(NewTasks {
        set,
        old,
        matching,
        state,
    })
}

/// Evaluates the LPOPL agent saved in the run folder `dir` on the task set `tasks`
/// (a built-in name or a file), on `map` if given (else the run's): coverage of
/// every task, and greedy runs of the covered ones scored against their exact
/// optimum, as in training.
pub fn zero_shot(dir: &Path, tasks: &str, map: Option<&str>) -> Result<ZeroShot> {
    let (cfg, mut setup, mut agent) = load_agent(dir, map)?;
    let env = setup.problem.env.clone();
    let NewTasks {
        set,
        old,
        matching,
        state,
    } = match_new_tasks(&cfg, &mut setup, &env, tasks, dir)?;
    let problem = Problem::new(env.clone(), matching.automaton.clone(), Vec::new());
    let mut through = Through {
        agent: agent.as_mut(),
        state,
    };
    let mut run_env = env.clone();
    let mut features = Vec::new();
    let gamma = cfg.train.gamma;
    let mut results = Vec::new();
    for (i, &q0) in matching.new.iter().enumerate() {
        let cov = matching.coverage(q0);
        let task = old.len() + i;
        let optimal = optimal_steps(&env, &problem.automaton, q0);
        let (score, steps) = if cov.covered() {
            let mut steps = 0;
            let reward = algo::run_episode(
                &problem,
                &mut through,
                &cfg.train,
                &mut run_env,
                &mut features,
                task,
                cfg.train.seed,
                |_| steps += 1,
            )?;
            let best = if cfg.slip > 0.0 {
                optimal_value(&env, &problem.automaton, q0, gamma)
            } else {
                value_of_steps(optimal, gamma)
            };
            (Some(algo::normalise(reward, best)), Some(steps))
        } else {
            (None, None)
        };
        results.push(TaskResult {
            formula: set.tasks[i].source.clone(),
            name: set.task_name(i),
            subtasks: cov
                .subtasks
                .iter()
                .map(|&q| matching.text(q).to_string())
                .collect(),
            learned: cov
                .subtasks
                .iter()
                .map(|&q| matching.learned[q].is_some())
                .collect(),
            covered: cov.covered(),
            missing: cov
                .missing
                .iter()
                .map(|&q| matching.text(q).to_string())
                .collect(),
            score,
            steps,
            optimal_steps: optimal,
        });
    }
    let scores: Vec<f64> = results.iter().filter_map(|r| r.score).collect();
    Ok(ZeroShot {
        covered: scores.len(),
        mean_score: (!scores.is_empty()).then(|| scores.iter().sum::<f64>() / scores.len() as f64),
        tasks: results,
    })
}

/// What [`inherit`] handed over.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Inherited {
    /// Sub-tasks of the new agent that kept an old Q-function.
    pub kept: usize,
    /// Sub-tasks that start fresh.
    pub fresh: usize,
    /// Whether the replay buffer came along (DQN).
    pub replay: bool,
}

/// Hands what the LPOPL agent `old` (over `old_automaton`) learned to `new` (a
/// fresh LPOPL agent over `new_automaton`, same learner, propositions of `vocab`):
/// every sub-task of the new automaton that the old agent has learned (in the sense
/// of [`match_subtasks_in`], over the environment's `labels` when known) takes its
/// Q-function — a table row, or a
/// network with its Adam state — and the others stay fresh. With `same_env` (the
/// same map and settings), a DQN agent's replay buffer comes along too, when every
/// proposition of the new tasks is one of the old tasks' (the buffer stores labels
/// as classes of the old automaton, which hold only the old propositions).
pub fn inherit<A>(
    old: &mut dyn Agent<A>,
    old_automaton: &Automaton,
    new: &mut dyn Agent<A>,
    new_automaton: &Automaton,
    vocab: &Vocab,
    labels: Option<&[Label]>,
    same_env: bool,
) -> Result<Inherited> {
    // The old sub-tasks are read under the new run's semantics.
    let mut store = Store::with_semantics(new_automaton.semantics());
    let texts = subtask_texts(old_automaton);
    let old_f = reparse_in(
        &mut store,
        vocab,
        &texts.iter().map(String::as_str).collect::<Vec<_>>(),
    )?;
    let texts = subtask_texts(new_automaton);
    let new_f = reparse_in(
        &mut store,
        vocab,
        &texts.iter().map(String::as_str).collect::<Vec<_>>(),
    )?;
    let matching = match_subtasks_in(&mut store, vocab, labels, &old_f, &new_f)?;
    let pairs: Vec<(usize, usize)> = matching
        .new
        .iter()
        .enumerate()
        .filter_map(|(to, &q)| matching.learned[q].map(|from| (to, from)))
        .collect();
    let (Some(o), Some(n)) = (old.lpopl_learner(), new.lpopl_learner()) else {
        bail!("a warm start needs LPOPL agents (the baselines learn no Q-function per sub-task)");
    };
    let mut replay = false;
    if let Some((o, n)) = both::<TabularQ>(o, n) {
        n.copy_members_from(o, &pairs)
            .map_err(|e| anyhow::anyhow!("cannot warm-start: {e}"))?;
    } else if let Some((o, n)) = both::<DqnQ>(o, n) {
        let subset = new_automaton.mask().0 & !old_automaton.mask().0 == 0;
        let classes: Option<Vec<u32>> = (same_env && subset).then(|| {
            old_automaton
                .classes()
                .iter()
                .map(|&l| {
                    new_automaton
                        .class_of(l)
                        .map_or(algo::NO_CLASS, |c| c as u32)
                })
                .collect()
        });
        replay = classes.is_some();
        n.inherit(o, &pairs, classes.as_deref())
            .context("cannot warm-start the networks")?;
    } else {
        bail!("a warm start needs the same learner (tabular or DQN) on both sides");
    }
    Ok(Inherited {
        kept: pairs.len(),
        fresh: new_automaton.num_subtasks() - pairs.len(),
        replay,
    })
}

/// Both learners as `T`, if both are.
fn both<'a, T: 'static>(o: &'a mut dyn Any, n: &'a mut dyn Any) -> Option<(&'a mut T, &'a mut T)> {
    Some((o.downcast_mut()?, n.downcast_mut()?))
}

/// Warm-starts `agent` (fresh, for `cfg` on `setup` in `world`) from the agent
/// saved in the run folder `dir` (a run trained with `--save`).
pub fn warm_start<W: World>(
    world: &W,
    cfg: &RunConfig,
    setup: &Setup<W::Env>,
    agent: &mut dyn Agent<ActionOf<W>>,
    dir: &Path,
) -> Result<Inherited> {
    ensure!(
        cfg.algo == Algo::Lpopl,
        "--init-from needs LPOPL (this run is {}): the baselines learn no Q-function \
         per sub-task to carry over",
        cfg.algo.name()
    );
    let saved_world = world.for_saved();
    let (old_cfg, old_setup, mut old_agent) =
        load_agent_in(saved_world.as_ref().unwrap_or(world), dir, |_| {})
            .with_context(|| format!("cannot warm-start from {}", dir.display()))?;
    ensure!(
        old_cfg.algo == Algo::Lpopl,
        "--init-from needs an LPOPL agent: {} holds a {} agent",
        dir.display(),
        old_cfg.algo.name()
    );
    ensure!(
        old_cfg.learner == cfg.learner,
        "--init-from: {} holds a {} agent, this run uses the {} learner",
        dir.display(),
        old_cfg.learner.as_str(),
        cfg.learner.as_str()
    );
    let env = &setup.problem.env;
    let same_env = world.same_env(&old_setup.problem.env, env);
    inherit(
        old_agent.as_mut(),
        &old_setup.problem.automaton,
        agent,
        &setup.problem.automaton,
        env.vocab(),
        world.labels(env)?.as_deref(),
        same_env,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::craft::{CraftConfig, CraftMap, CraftWorld};

    #[test]
    fn formulas_written_differently_match_and_others_do_not() {
        let env = CraftWorld::new(
            CraftMap::parse("XXXXX\nXAabX\nXXXXX\n", "test").unwrap(),
            CraftConfig::default(),
        )
        .unwrap();
        let mut store = Store::new();
        let old = reparse(
            &mut store,
            &[
                "F (got_wood & F used_toolshed)",
                "F got_wood",
                "F used_toolshed",
            ],
        )
        .unwrap();
        let new = reparse(
            &mut store,
            &[
                // The same task written otherwise.
                "F used_toolshed & F (got_wood & F used_toolshed)",
                // The same as `F got_wood` on this map's labels (one object a cell),
                // though not on every label.
                "F (got_wood & !used_toolshed)",
                // A sub-task the agent lacks, then one it has.
                "F (used_toolshed & F got_wood)",
            ],
        )
        .unwrap();
        let m = match_subtasks(&mut store, &env.labels(), &old, &new).unwrap();
        assert_eq!(m.learned[m.new[0]], Some(0));
        assert_eq!(m.learned[m.new[1]], Some(1));
        let c = m.coverage(m.new[2]);
        assert!(!c.covered());
        let missing: Vec<&str> = c.missing.iter().map(|&q| m.text(q)).collect();
        assert_eq!(missing, ["F (used_toolshed & F got_wood)"]);
        assert_eq!(c.subtasks.len(), 2);
        assert!(m.coverage(m.new[0]).covered());
        assert_eq!(m.coverage(m.new[0]).subtasks.len(), 2);
    }
}
