//! `lpopl eval --load RUN --tasks FILE --semantics ltl` on a letter-world run:
//! tasks that never end (`GF`, `FG`, response), composed on every episode's
//! layout from the run's co-safe sub-tasks, by the field's protocol.
//!
//! Each learned sub-task is an option ([`OmegaOption`]): its member's greedy
//! action on every cell of the layout, and the labels on which its co-safe
//! formula progresses (it reacts to them). The task's limit-deterministic
//! automaton is planned for over the layout ([`crate::compose::omega::plan`]),
//! and the plan evaluated exactly on it: the accepting transitions in the
//! episode's [`TIME_LIMIT`] steps, beside the most any policy has, and the
//! probability of satisfying the task for ever. Episode `e` is on the layout of
//! the `e`-th evaluation seed, as for co-safe tasks ([`super::letter_eval`]).

use std::path::Path;
use std::time::Instant;

use anyhow::{ensure, Context, Result};
use serde::Serialize;

use super::protocol::eval_seeds;
use super::AgentGreedy;
use crate::algo::flat::member_subtask;
use crate::algo::Algo;
use crate::compose::omega::{plan, OmegaOption};
use crate::compose::Greedy;
use crate::env::letter::{vocab, Layout, LetterWorld, TIME_LIMIT};
use crate::env::Model;
use crate::eval::omega::{max_probability, max_visits, policy_probability, policy_visits};
use crate::experiment::letter::Letter;
use crate::experiment::saved::load_agent_in;
use crate::ltl::{Ldba, Semantics, TaskLdba, TaskSet};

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

/// The evaluation of a letter run on tasks that never end.
#[derive(Clone, Debug, Serialize)]
pub struct OmegaProtocol {
    /// The steps of an episode.
    pub horizon: u64,
    /// Episodes per task (one layout each).
    pub episodes: u32,
    /// The tasks.
    pub tasks: Vec<OmegaTask>,
    /// Wall time of the evaluation.
    pub seconds: f64,
}

/// Evaluates the LPOPL agent saved in the letter run `dir` on the tasks that
/// never end of `tasks` (read under `--semantics ltl`), each over `episodes`
/// layouts (those of `map` if given, else the run's; see the module).
///
/// # Errors
/// A run that is not LPOPL's, tasks that do not read, or an automaton too large.
pub fn letter_omega_eval(
    dir: &Path,
    tasks: &str,
    map: Option<&str>,
    episodes: u32,
) -> Result<OmegaProtocol> {
    let start = Instant::now();
    ensure!(episodes >= 1, "--episodes must be at least 1");
    let (cfg, setup, mut agent) = load_agent_in(&Letter, dir, |cfg| {
        if let Some(m) = map {
            cfg.map = m.to_string();
        }
    })?;
    ensure!(
        cfg.algo == Algo::Lpopl,
        "composition needs LPOPL: {} holds a {} agent, which has no Q-function per \
         sub-task to run as an option",
        dir.display(),
        cfg.algo.name()
    );
    let vocab = vocab();
    let env0 = setup.problem.env.clone();
    let labels = env0.labels();
    let mut set = TaskSet::load_with(tasks, Some(&vocab), Semantics::Ltl)
        .with_context(|| format!("cannot load tasks `{tasks}`"))?;
    let mut automata = Vec::new();
    let mut out = Vec::new();
    for (i, f) in set.formulas().into_iter().enumerate() {
        let ldba = Ldba::build(&mut set.store, &vocab, f)?;
        automata.push(TaskLdba::merged(&[ldba], &vocab, &labels));
        out.push(OmegaTask {
            task: set.task_name(i),
            formula: set.tasks[i].source.clone(),
            ..OmegaTask::default()
        });
    }
    // What each member's co-safe sub-task reacts to, on every layout alike.
    let old = &setup.problem.automaton;
    let reacts: Vec<Vec<bool>> = (0..agent.num_members())
        .map(|m| {
            let q = member_subtask(m);
            (labels.iter())
                .map(|&l| old.class_of(l).is_some_and(|c| old.next(q, c) != q))
                .collect()
        })
        .collect();
    let (g, gb) = (cfg.train.gamma as f32, cfg.omega.accepting_discount as f32);
    let h = u64::from(TIME_LIMIT);
    let fixed = env0.fixed_layout().then(|| *env0.layout());
    for seed in eval_seeds(cfg.train.seed, episodes) {
        let world = LetterWorld::with_layout(fixed.unwrap_or_else(|| Layout::random(seed)));
        let mut greedy = AgentGreedy::new(agent.as_mut(), &world);
        let options: Vec<OmegaOption> = (reacts.iter().enumerate())
            .map(|(m, r)| OmegaOption {
                action: (0..Model::num_states(&world))
                    .map(|s| greedy.action(m, s) as u8)
                    .collect(),
                reacts: r.clone(),
            })
            .collect();
        for (t, task) in out.iter_mut().zip(&automata) {
            let p = plan(&world, task, &options, &labels, g, gb);
            let visits = policy_visits(&world, task, 0, &p.table, h);
            let best = max_visits(&world, task, 0, h);
            t.accepting_visits += visits;
            t.optimal_accepting_visits += best;
            t.optimal_episodes += u32::from(visits >= best - 1e-9);
            t.probability += policy_probability(&world, task, 0, &p.table);
            t.optimal_probability += max_probability(&world, task, 0);
        }
    }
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
    Ok(OmegaProtocol {
        horizon: h,
        episodes,
        tasks: out,
        seconds: start.elapsed().as_secs_f64(),
    })
}
