//! `lpopl eval --tasks` on a letter-world run, by the field's protocol: every
//! episode on its own layout, at most [`TIME_LIMIT`] steps, scored against the
//! exact optimum on that layout ([`optimal_path`]).
//!
//! On a run with `map = "random"`, episode `e` (of every task alike) is on the
//! layout of the `e`-th seed of stream 1 of the ChaCha8 generator keyed by the
//! run's seed; training draws its episodes' seeds from stream 0 of that key, so
//! the two streams are independent (an evaluation seed equals one of a run's
//! training seeds with probability below `n · m / 2^64` for `n` training and `m`
//! evaluation episodes). On a fixed layout every episode is on it.
//!
//! Each episode's layout gets its own planner: tasks covered by the agent's
//! sub-tasks run on their members; the others are composed with exact exit models
//! over that layout ([`Composer`] on [`LetterWorld`], the agent's greedy actions
//! read with the agent placed on each cell, [`AgentGreedy`]).

use std::cell::RefCell;
use std::path::Path;
use std::time::Instant;

use anyhow::{ensure, Result};

use super::protocol::{blank, count_steps, eval_seeds, finish};
use super::{learned_episode, AgentGreedy, EvalOptions, TaskOutcome, Work};
use crate::algo::{self, Problem, TrainConfig};
use crate::compose::{Composer, Outcome, Rule};
use crate::env::letter::{
    first_choice, optimal_path, vocab, Layout, LetterWorld, START, TIME_LIMIT,
};
use crate::env::{Env, Model};
use crate::eval::optimal::value_of_steps;
use crate::experiment::letter::Letter;
use crate::experiment::saved::load_agent_in;
use crate::experiment::transfer::{match_new_tasks_in, NewTasks, Through};
use crate::ltl::Automaton;

/// The first episode of a task in a letter-world evaluation: its layout and the
/// cells the agent visited, the start first (for `--render text`).
#[derive(Clone, Debug)]
pub struct LetterEpisode {
    /// The layout.
    pub layout: Layout,
    /// The cells `(row, col)` visited, the start first.
    pub path: Vec<(usize, usize)>,
}

/// Evaluates the LPOPL agent saved in the letter run `dir` on `tasks` by the
/// protocol of the module doc, on the layouts `map` says if given (`random`,
/// `random:SEED` or a layout file; else the run's): the report (with its
/// [`Protocol`](super::Protocol) and each task's
/// [`TaskProtocol`](super::TaskProtocol)), and each task's first episode.
pub fn letter_eval(
    dir: &Path,
    tasks: &str,
    map: Option<&str>,
    opts: EvalOptions,
) -> Result<(super::ComposeReport, Vec<LetterEpisode>)> {
    let start = Instant::now();
    ensure!(opts.episodes >= 1, "--episodes must be at least 1");
    let opts = opts.world_defaults(true, true);
    ensure!(
        opts.slip.is_none(),
        "--slip is for craft-world runs: the letter world's moves are deterministic"
    );
    let (cfg, mut setup, mut agent) = load_agent_in(&Letter, dir, |cfg| {
        if let Some(m) = map {
            cfg.map = m.to_string();
        }
    })?;
    let env0 = setup.problem.env.clone();
    let labels = env0.labels();
    let new = match_new_tasks_in(&cfg, &mut setup, &vocab(), &labels, tasks, dir, |_| Ok(()))?;
    let automaton = new.matching.automaton.clone();
    let max_steps = (cfg.train.test_steps as u32).min(TIME_LIMIT);
    let ccfg = opts.compose_config(cfg.train.gamma, max_steps);
    let fixed = env0.fixed_layout().then(|| *env0.layout());
    let seeds = eval_seeds(cfg.train.seed, opts.episodes);
    let problem = Problem::new(env0, automaton.clone(), Vec::new());
    let n = new.matching.new.len();
    let mut out: Vec<TaskOutcome> = new.set.tasks.iter().map(|t| blank(&t.source)).collect();
    let mut run = Episodes {
        new: &new,
        automaton: &automaton,
        problem,
        train: &cfg.train,
        opts,
        max_steps,
        features: Vec::new(),
    };
    let mut first = Vec::with_capacity(n);
    let mut work = Work::default();
    for (e, &seed) in seeds.iter().enumerate() {
        let layout = fixed.unwrap_or_else(|| Layout::random(seed));
        let world = LetterWorld::with_layout(layout);
        let mut run_env = world.clone();
        let greedy = AgentGreedy::new(agent.as_mut(), &world);
        let mut composer = Composer::new(&world, &automaton, &new.matching.learned, greedy, ccfg);
        for (i, t) in out.iter_mut().enumerate() {
            let path = run.task(&mut composer, &mut run_env, t, (e as u32, seed), i)?;
            if e == 0 {
                first.push(LetterEpisode { layout, path });
            }
        }
        work.add(Work::of(&composer));
    }
    Ok((finish(opts, out, work, fixed.is_some(), start), first))
}

/// The planner of one episode's layout.
type LayoutComposer<'e, 'g> = Composer<'e, LetterWorld, AgentGreedy<'g, LetterWorld>>;

/// What the episodes of a letter evaluation share.
struct Episodes<'a> {
    new: &'a NewTasks,
    automaton: &'a Automaton,
    /// The new tasks' automaton, for the learned runs.
    problem: Problem<LetterWorld>,
    train: &'a TrainConfig,
    opts: EvalOptions,
    max_steps: u32,
    features: Vec<f32>,
}

impl Episodes<'_> {
    /// Runs episode `e` (of layout seed `seed`) of the `i`-th new task on the
    /// layout of `run_env` (which `composer` plans over) and records it in `t`;
    /// returns the cells visited, the start first.
    fn task(
        &mut self,
        composer: &mut LayoutComposer,
        run_env: &mut LetterWorld,
        t: &mut TaskOutcome,
        (e, seed): (u32, u64),
        i: usize,
    ) -> Result<Vec<(usize, usize)>> {
        let (new, q0) = (self.new, self.new.matching.new[i]);
        let layout = *run_env.layout();
        let optimal = optimal_path(&layout, self.automaton, q0).map(|p| p.len() as u32);
        let best = value_of_steps(optimal, self.train.gamma);
        if e == 0 {
            t.optimal_steps = optimal;
        }
        let mut path = vec![START];
        let s0 = Model::start_state(run_env);
        let (outcome, steps, reward) = if new.matching.coverage(q0).covered() {
            t.plan = "learned";
            let mut through = Through {
                agent: &mut *composer.greedy_mut().agent,
                state: new.state.clone(),
            };
            learned_episode(
                &self.problem,
                &mut through,
                self.train,
                run_env,
                &mut self.features,
                new.old.len() + i,
                seed,
                |w: &LetterWorld| path.push(w.position()),
            )?
        } else {
            let u = self.problem.advance(q0, Model::state_label(run_env, s0));
            let plannable = match self.opts.rule {
                Rule::Safe => {
                    let v = composer.plan(u, s0);
                    if e == 0 {
                        t.planned_score = Some(algo::normalise(v, best));
                    }
                    v > 0.0
                }
                Rule::Relaxed => composer.relaxed_has_path(u),
            };
            if plannable {
                t.plan = "composed";
                composed_episode(composer, run_env, seed, q0, self.max_steps, &mut path)?
            } else {
                if optimal.is_none() {
                    t.missing = vec!["(the task cannot be satisfied on this layout)".to_string()];
                } else if t.plan == "none" && t.missing.is_empty() {
                    let matching = &new.matching;
                    t.missing = composer
                        .missing_edges(u, s0)
                        .into_iter()
                        .map(|(a, b)| format!("{} → {}", matching.text(a), matching.text(b)))
                        .collect();
                }
                (Outcome::NoPlan, 0, 0.0)
            }
        };
        t.record(e, outcome, steps, reward, best, self.opts.episodes);
        let p = count_steps(t, outcome, steps, optimal);
        if let Some(c) = first_choice(
            &layout,
            self.automaton,
            q0,
            &path,
            optimal.map(|n| n as usize),
        ) {
            p.first_choices += 1;
            p.optimal_first_choices += u32::from(c.optimal);
            p.traps += u32::from(c.trap);
            p.optimal_trap_choices += u32::from(c.trap && c.optimal);
        }
        Ok(path)
    }
}

/// Runs one composed episode of the task of automaton state `q0` in `env` (reset
/// with `seed`), pushing the cells it visits onto `path`.
fn composed_episode<G: crate::compose::Greedy>(
    composer: &mut Composer<LetterWorld, G>,
    env: &mut LetterWorld,
    seed: u64,
    q0: usize,
    max_steps: u32,
    path: &mut Vec<(usize, usize)>,
) -> Result<(Outcome, u32, f64)> {
    // The planner reads the state before every choice and every action: the
    // cells before each step, each move changing the cell (the torus has no
    // walls), so repeats are the same cell read twice.
    let seen = RefCell::new(Vec::new());
    let ep = composer.run(env, seed, q0, max_steps, |w: &LetterWorld| {
        seen.borrow_mut().push(w.position());
        w.state_index()
    })?;
    let mut cells = seen.into_inner();
    cells.push(env.position());
    cells.dedup();
    path.clear();
    path.extend(cells);
    Ok((ep.outcome, ep.steps, ep.reward))
}
