//! `lpopl eval`: run a saved agent's greedy policy on each task and show it.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use lpopl::algo::{normalise, run_episode};
use lpopl::env::craft::CraftWorld;
use lpopl::experiment::train::load_agent;
use lpopl::experiment::transfer::zero_shot;

#[derive(Args)]
pub struct EvalArgs {
    /// A run folder trained with `--save`.
    #[arg(long)]
    load: PathBuf,
    /// The map to evaluate on [default: the run's].
    #[arg(long)]
    map: Option<String>,
    /// Evaluate on these tasks instead of the training ones (a built-in set or a
    /// task file), zero-shot: each task's sub-tasks, which of them the agent has
    /// learned, and a greedy run of every task whose sub-tasks are all learned
    /// (LPOPL only).
    #[arg(long, value_name = "FILE")]
    tasks: Option<String>,
    /// With --tasks: print the result as JSON.
    #[arg(long, requires = "tasks")]
    json: bool,
    /// The semantics the run must have been trained under (`cosafe` or `ltlf`); the
    /// run's own is used either way, this only checks it (and `--tasks` are read
    /// under it). [default: the run's]
    #[arg(long, value_enum)]
    semantics: Option<lpopl::ltl::Semantics>,
    /// Show each task's trajectory: `text` draws the map with the path (`*` empty
    /// cells, `+` shelter cells, `@` the last position).
    #[arg(long, value_name = "text")]
    render: Option<String>,
}

pub fn run(a: EvalArgs) -> Result<()> {
    if let Some(r) = &a.render {
        if r != "text" {
            bail!("--render takes `text` (got `{r}`)");
        }
    }
    if let Some(want) = a.semantics {
        let path = a.load.join(lpopl::run::CONFIG_FILE);
        let run = lpopl::run::Settings::from_file(&path).resolve()?;
        if run.train.semantics != want {
            bail!(
                "{} was trained under --semantics {}, not {want}: an agent's sub-tasks \
                 are formulas of its own semantics",
                a.load.display(),
                run.train.semantics
            );
        }
    }
    if let Some(tasks) = &a.tasks {
        if a.render.is_some() {
            bail!("--render is not available with --tasks");
        }
        return new_tasks(&a, tasks);
    }
    let (cfg, setup, mut agent) = load_agent(&a.load, a.map.as_deref())?;
    let p = &setup.problem;
    let mut env = p.env.clone();
    let mut features = Vec::new();
    let mut scores = Vec::new();
    for task in 0..p.num_tasks() {
        let mut path = vec![];
        let reward = run_episode(
            p,
            agent.as_mut(),
            &cfg.train,
            &mut env,
            &mut features,
            task,
            cfg.train.seed,
            |e: &CraftWorld| path.push(e.position()),
        )?;
        let score = normalise(reward, p.optimal[task]);
        scores.push(score);
        let optimal = setup.optimal_steps[task].map_or("—".into(), |s| s.to_string());
        outln!(
            "{:<10} steps {:>3} (optimal {:>3})  normalised reward {:.3}",
            setup.tasks.task_name(task),
            path.len(),
            optimal,
            score
        );
        if a.render.is_some() {
            let map = env.map().to_string();
            let mut grid: Vec<Vec<char>> = map.lines().map(|l| l.chars().collect()).collect();
            for (i, &(r, c)) in path.iter().enumerate() {
                if let Some(cell) = grid.get_mut(r).and_then(|row| row.get_mut(c)) {
                    // `*` a visited empty cell, `+` a visited shelter cell, `@` the
                    // last position; objects stay as they are.
                    *cell = match *cell {
                        _ if i + 1 == path.len() => '@',
                        ' ' | 'A' | '*' => '*',
                        's' | '+' => '+',
                        other => other,
                    };
                }
            }
            for row in grid {
                outln!("  {}", row.into_iter().collect::<String>());
            }
        }
    }
    outln!(
        "mean normalised reward {:.3}",
        scores.iter().sum::<f64>() / scores.len().max(1) as f64
    );
    Ok(())
}

/// `eval --tasks`: coverage and zero-shot scores on another task set.
fn new_tasks(a: &EvalArgs, tasks: &str) -> Result<()> {
    let z = zero_shot(&a.load, tasks, a.map.as_deref())?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&z)?);
        return Ok(());
    }
    for t in &z.tasks {
        let learned = t.learned.iter().filter(|&&l| l).count();
        match t.score {
            Some(score) => outln!(
                "{:<12} covered    {}/{} sub-tasks learned  steps {:>3} (optimal {:>3})  normalised reward {:.3}",
                t.name,
                learned,
                t.subtasks.len(),
                t.steps.unwrap_or(0),
                t.optimal_steps.map_or("—".into(), |s| s.to_string()),
                score
            ),
            None => outln!(
                "{:<12} uncovered  {}/{} sub-tasks learned  not run; missing: {}",
                t.name,
                learned,
                t.subtasks.len(),
                t.missing.join(" ; ")
            ),
        }
        outln!("    {}", t.formula);
        for (s, l) in t.subtasks.iter().zip(&t.learned) {
            outln!("      {} {}", if *l { "learned" } else { "missing" }, s);
        }
    }
    outln!(
        "covered {} of {} tasks; mean normalised reward of the covered: {}",
        z.covered,
        z.tasks.len(),
        z.mean_score.map_or("—".to_string(), |m| format!("{m:.3}"))
    );
    Ok(())
}
