//! `lpopl train`: one training run, written to a run folder as it goes.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use lpopl::algo::Algo;
use lpopl::experiment::grid::Learner;
use lpopl::experiment::train::{default_out, run_with, RunConfig, RunOptions};

#[derive(Args)]
pub struct TrainArgs {
    /// The algorithm.
    #[arg(long, value_enum, default_value = "lpopl")]
    algo: Algo,
    /// The learner of the Q-functions (the paper's: dqn).
    #[arg(long, value_enum, default_value = "dqn")]
    learner: Learner,
    /// The task set: `sequence`, `interleaving`, `safety` or a task file.
    #[arg(long, default_value = "sequence")]
    tasks: String,
    /// The map: `0`..`9` (the paper's) or a map file.
    #[arg(long, default_value = "0")]
    map: String,
    /// The seed of the run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Training steps.
    #[arg(long, default_value_t = 100_000)]
    steps: u64,
    /// Test every this many steps.
    #[arg(long, default_value_t = 100)]
    test_every: u64,
    /// The probability that another action happens instead of the chosen one.
    #[arg(long, default_value_t = 0.0)]
    slip: f64,
    /// Tabular learning rate.
    #[arg(long, default_value_t = 1.0)]
    alpha: f32,
    /// Initial tabular Q-value (the paper: 0; 1 is optimistic and explores more).
    #[arg(long, default_value_t = 0.0)]
    q_init: f32,
    /// Threads for one DQN run, 1 or 2. [default: 2 for LPOPL with at least 20
    /// sub-tasks on a machine with 2 cores or more, where it pays; else 1]
    #[arg(long)]
    threads: Option<usize>,
    /// The run folder [default: runs/<tasks>/<algo>/map<m>/seed<s>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Save a checkpoint every this many steps (0: never); an interrupted run
    /// started again with the same arguments resumes from its last checkpoint.
    #[arg(long, default_value_t = 10_000)]
    checkpoint_every: u64,
    /// Keep the trained agent in the run folder (`agent.bin`, safetensors weights),
    /// for `lpopl eval --load`.
    #[arg(long)]
    save: bool,
    /// Ignore a checkpoint in the run folder: start afresh.
    #[arg(long)]
    fresh: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

pub fn run_cmd(a: TrainArgs) -> Result<()> {
    let mut cfg = RunConfig {
        algo: a.algo,
        learner: a.learner,
        tasks: a.tasks,
        map: a.map,
        slip: a.slip,
        ..RunConfig::default()
    };
    cfg.train.seed = a.seed;
    cfg.train.steps = a.steps;
    anyhow::ensure!(a.test_every > 0, "--test-every must be at least 1");
    anyhow::ensure!(a.steps > 0, "--steps must be at least 1");
    anyhow::ensure!(a.alpha > 0.0 && a.alpha <= 1.0, "--alpha must be in (0, 1]");
    if let Some(t) = a.threads {
        anyhow::ensure!((1..=2).contains(&t), "--threads must be 1 or 2");
    }
    cfg.train.test_every = a.test_every;
    cfg.train.checkpoint_every = a.checkpoint_every;
    cfg.tabular.alpha = a.alpha;
    cfg.tabular.init = a.q_init;
    cfg.dqn.threads = a.threads.unwrap_or(0);
    let out = a.out.unwrap_or_else(|| default_out(&cfg));
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(cfg.train.steps)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({per_sec}, eta {eta}) {msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    let opts = RunOptions {
        fresh: a.fresh,
        save: a.save,
    };
    let summary = run_with(&cfg, &out, opts, |p| {
        bar.set_position(p.step);
        bar.set_message(format!("score {:.3}", p.mean()));
    })?;
    bar.finish_and_clear();
    outln!(
        "{} {} on {} map {} seed {}: final score {:.3}, first 1.0 at {}, {} sub-tasks, {:.0} steps/s, {:.1} s",
        summary.algo,
        summary.learner,
        summary.tasks,
        summary.map,
        summary.seed,
        summary.final_score,
        summary.steps_to_1.map_or("never".to_string(), |s| format!("step {s}")),
        summary.subtasks,
        summary.steps_per_second,
        summary.seconds,
    );
    outln!("wrote {}", out.display());
    Ok(())
}
