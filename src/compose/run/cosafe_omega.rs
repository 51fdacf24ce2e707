//! `lpopl eval --load RUN --tasks FILE --semantics ltl` on a run of co-safe tasks
//! (the craft or the letter world): tasks that never end (`GF`, `FG`, response),
//! composed from the run's co-safe sub-tasks.
//!
//! Each learned sub-task is an option ([`OmegaOption`]): its member's greedy
//! action in every world state, and the labels on which its co-safe formula
//! progresses (it reacts to them). The task's limit-deterministic automaton is
//! planned for over the world ([`crate::compose::omega::plan`]), and the plan
//! evaluated exactly on it: the accepting transitions in H steps, beside the most
//! any policy has, and the probability of satisfying the task for ever.
//!
//! - **Craft world**: the run's map (or `--map`), under its slip (or `--slip`),
//!   H = `omega.horizon` (1 000): one exact evaluation.
//! - **Letter world**: by the field's protocol, episode `e` on the layout of the
//!   `e`-th evaluation seed, as for co-safe tasks ([`super::letter_eval`]), H =
//!   the episode's [`TIME_LIMIT`] steps; the results are means over the episodes.

use std::path::Path;
use std::time::Instant;

use anyhow::{ensure, Context, Result};
use serde::Serialize;

use super::protocol::eval_seeds;
use super::{AgentGreedy, Placeable};
use crate::algo::flat::member_subtask;
use crate::algo::omega::Discounts;
use crate::algo::{Agent, Algo};
use crate::compose::omega::{plan, OmegaOption};
use crate::compose::Greedy;
use crate::env::letter::{Layout, LetterWorld, TIME_LIMIT};
use crate::env::Model;
use crate::eval::omega::{max_probability, max_visits, policy_probability, policy_visits};
use crate::experiment::letter::Letter;
use crate::experiment::saved::load_agent_in;
use crate::experiment::world::{Craft, Setup};
use crate::ltl::{Automaton, Label, Ldba, Semantics, TaskLdba, TaskSet, Vocab};
use crate::run::{RunConfig, WorldKind};

/// One task of the evaluation: means over its episodes.
#[derive(Clone, Debug, Default, Serialize)]
pub struct OmegaTask {
    /// The task's name.
    pub task: String,
    /// Its formula.
    pub formula: String,
    /// The plan's expected accepting transitions in an episode.
    pub accepting_visits: f64,
    /// The most expected accepting transitions of any policy on each layout.
    pub optimal_accepting_visits: f64,
    /// `accepting_visits / optimal_accepting_visits` (1 where the best is 0).
    pub score: f64,
    /// The plan's probability of satisfying the task for ever.
    pub probability: f64,
    /// The largest probability of satisfying it.
    pub optimal_probability: f64,
    /// Episodes on which the plan's visits are the best's.
    pub optimal_episodes: u32,
}

/// The evaluation of a co-safe run on tasks that never end.
#[derive(Clone, Debug, Serialize)]
pub struct OmegaProtocol {
    /// The steps H over which accepting transitions are counted (an episode's).
    pub horizon: u64,
    /// Episodes per task (one layout each in the letter world; one exact
    /// evaluation in the craft world).
    pub episodes: u32,
    /// The tasks.
    pub tasks: Vec<OmegaTask>,
    /// Wall time of the evaluation.
    pub seconds: f64,
}

/// Evaluates the LPOPL agent saved in the run folder `dir` (of co-safe tasks, in
/// `world`, the craft or the letter world, as its settings say) on the tasks that never end of `tasks` (read
/// under `--semantics ltl`), on `map` if given (else the run's): see the module.
/// `slip` (craft only) replaces the run's; `episodes` is the letter world's
/// number of layouts.
///
/// # Errors
/// A run that is not LPOPL's or of another world, tasks that do not read, an
/// automaton too large, or a setting of the other world.
pub fn cosafe_omega_eval(
    dir: &Path,
    world: WorldKind,
    tasks: &str,
    map: Option<&str>,
    slip: Option<f64>,
    episodes: u32,
) -> Result<OmegaProtocol> {
    let start = Instant::now();
    ensure!(episodes >= 1, "--episodes must be at least 1");
    let mut r = match world {
        WorldKind::Letter => {
            ensure!(
                slip.is_none(),
                "--slip is for craft-world runs: the letter world's moves are deterministic"
            );
            let map = |cfg: &mut RunConfig| {
                if let Some(m) = map {
                    cfg.map = m.to_string();
                }
            };
            let (cfg, setup, mut agent) = load_agent_in(&Letter, dir, map)?;
            let su = Tasks::read(dir, &cfg, &setup, tasks, &crate::env::letter::vocab())?;
            let env0 = &setup.problem.env;
            let fixed = env0.fixed_layout().then(|| *env0.layout());
            let mut out = su.blank();
            for seed in eval_seeds(cfg.train.seed, episodes) {
                let layout = fixed.unwrap_or_else(|| Layout::random(seed));
                let world = LetterWorld::with_layout(layout);
                su.add(&world, agent.as_mut(), u64::from(TIME_LIMIT), &mut out);
            }
            su.finish(out, u64::from(TIME_LIMIT), episodes)
        }
        WorldKind::Craft => {
            ensure!(
                episodes == 1,
                "--episodes is for letter-world runs: a craft-world evaluation is exact"
            );
            let (cfg, setup, mut agent) = load_agent_in(&Craft, dir, |cfg| {
                if let Some(m) = map {
                    cfg.map = m.to_string();
                }
                if let Some(p) = slip {
                    cfg.slip = p;
                }
            })?;
            let su = Tasks::read(dir, &cfg, &setup, tasks, &crate::env::craft::vocab())?;
            let mut out = su.blank();
            let h = cfg.omega.horizon;
            su.add(&setup.problem.env, agent.as_mut(), h, &mut out);
            su.finish(out, h, 1)
        }
        WorldKind::Zones => anyhow::bail!(
            "tasks that never end are composed in the craft and the letter worlds; {} is a \
             zones run",
            dir.display()
        ),
    };
    r.seconds = start.elapsed().as_secs_f64();
    Ok(r)
}

/// What every episode of an evaluation shares: the tasks' automata, what the
/// run's sub-tasks react to, and the discounts of the plans.
struct Tasks {
    names: Vec<(String, String)>,
    automata: Vec<TaskLdba>,
    labels: Vec<Label>,
    reacts: Vec<Vec<bool>>,
    discounts: Discounts,
}

impl Tasks {
    /// Reads `tasks` over `vocab` for the LPOPL run `dir` (`cfg`, `setup`).
    fn read<E: Placeable>(
        dir: &Path,
        cfg: &RunConfig,
        setup: &Setup<E>,
        tasks: &str,
        vocab: &Vocab,
    ) -> Result<Tasks> {
        ensure!(
            cfg.algo == Algo::Lpopl,
            "composition needs LPOPL: {} holds a {} agent, which has no Q-function per \
             sub-task to run as an option",
            dir.display(),
            cfg.algo.name()
        );
        let labels = setup.problem.env.labels();
        let mut set = TaskSet::load_with(tasks, Some(vocab), Semantics::Ltl)
            .with_context(|| format!("cannot load tasks `{tasks}`"))?;
        let mut names = Vec::new();
        let mut automata = Vec::new();
        for (i, f) in set.formulas().into_iter().enumerate() {
            let ldba = Ldba::build(&mut set.store, vocab, f)?;
            automata.push(TaskLdba::merged(&[ldba], vocab, &labels));
            names.push((set.task_name(i), set.tasks[i].source.clone()));
        }
        let old: &Automaton = &setup.problem.automaton;
        let members = old.subtasks().count();
        let reacts = (0..members)
            .map(|m| {
                let q = member_subtask(m);
                (labels.iter())
                    .map(|&l| old.class_of(l).is_some_and(|c| old.next(q, c) != q))
                    .collect()
            })
            .collect();
        Ok(Tasks {
            names,
            automata,
            labels,
            reacts,
            discounts: Discounts {
                gamma: cfg.train.gamma as f32,
                gamma_b: cfg.omega.accepting_discount as f32,
                reward: cfg.omega.accepting_reward(),
            },
        })
    }

    /// The tasks before their first episode.
    fn blank(&self) -> Vec<OmegaTask> {
        (self.names.iter())
            .map(|(task, formula)| OmegaTask {
                task: task.clone(),
                formula: formula.clone(),
                ..OmegaTask::default()
            })
            .collect()
    }

    /// Plans every task on `world` with `agent`'s sub-tasks as options and adds
    /// its exact results over `h` steps to `out`.
    fn add<W: Placeable>(&self, world: &W, agent: &mut dyn Agent, h: u64, out: &mut [OmegaTask]) {
        let mut greedy = AgentGreedy::new(agent, world);
        let options: Vec<OmegaOption> = (self.reacts.iter().enumerate())
            .map(|(m, r)| OmegaOption {
                action: (0..Model::num_states(world))
                    .map(|s| greedy.action(m, s) as u8)
                    .collect(),
                reacts: r.clone(),
            })
            .collect();
        for (t, task) in out.iter_mut().zip(&self.automata) {
            let p = plan(world, task, &options, &self.labels, self.discounts);
            let visits = policy_visits(world, task, 0, &p.table, h);
            let best = max_visits(world, task, 0, h);
            t.accepting_visits += visits;
            t.optimal_accepting_visits += best;
            t.optimal_episodes += u32::from(visits >= best - 1e-9);
            t.probability += policy_probability(world, task, 0, &p.table);
            t.optimal_probability += max_probability(world, task, 0);
        }
    }

    /// The report of `out` summed over `episodes` episodes of `h` steps.
    fn finish(&self, mut out: Vec<OmegaTask>, h: u64, episodes: u32) -> OmegaProtocol {
        let n = f64::from(episodes);
        for t in &mut out {
            t.score = if t.optimal_accepting_visits > 0.0 {
                t.accepting_visits / t.optimal_accepting_visits
            } else {
                1.0
            };
            t.accepting_visits /= n;
            t.optimal_accepting_visits /= n;
            t.probability /= n;
            t.optimal_probability /= n;
        }
        OmegaProtocol {
            horizon: h,
            episodes,
            tasks: out,
            seconds: 0.0,
        }
    }
}
