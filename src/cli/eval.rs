//! `lpopl eval`: run a saved agent's greedy policy on each task and show it.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

use lpopl::algo::{normalise, run_episode};
use lpopl::env::craft::CraftWorld;
use lpopl::experiment::train::load_agent;

#[derive(Args)]
pub struct EvalArgs {
    /// A run folder trained with `--save`.
    #[arg(long)]
    load: PathBuf,
    /// The map to evaluate on [default: the run's].
    #[arg(long)]
    map: Option<String>,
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
        );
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
