//! The experiment grid: which runs there are, where they live, which shard runs
//! them, and a parallel runner that skips finished runs.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use thiserror::Error;

use crate::run::{Learner, ALGOS, EXPERIMENTS, SUMMARY_FILE};

/// The file that receives a spawned run's stdout and stderr.
pub const LOG_FILE: &str = "run.log";

/// What went wrong while describing a grid.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum GridError {
    /// A shard was not of the form `I/N` with `0 <= I < N`.
    #[error("bad shard `{input}`: {reason} (expected I/N with 0 <= I < N, e.g. 0/4)")]
    BadShard {
        /// The text given.
        input: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A map selection was not a list of numbers and ranges.
    #[error("bad map selection `{input}`: {reason} (expected e.g. `0-9`, `0,5` or `3`)")]
    BadMaps {
        /// The text given.
        input: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A task set that is not one of [`EXPERIMENTS`].
    #[error("unknown experiment `{0}` (expected one of: {names}, all)", names = EXPERIMENTS.join(", "))]
    UnknownExperiment(String),
    /// An algorithm that is not one of [`ALGOS`].
    #[error("unknown algorithm `{0}` (expected one of: {names})", names = ALGOS.join(", "))]
    UnknownAlgo(String),
    /// A learner that is neither `tabular` nor `dqn`.
    #[error("unknown learner `{0}` (expected tabular or dqn)")]
    UnknownLearner(String),
    /// A grid with no runs in it.
    #[error("the grid is empty: {0}")]
    Empty(&'static str),
}

impl fmt::Display for Learner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Learner {
    type Err = GridError;

    fn from_str(s: &str) -> Result<Self, GridError> {
        match s {
            "tabular" => Ok(Learner::Tabular),
            "dqn" => Ok(Learner::Dqn),
            "sac" => Ok(Learner::Sac),
            "shared-dqn" => Ok(Learner::SharedDqn),
            _ => Err(GridError::UnknownLearner(s.to_string())),
        }
    }
}

/// A whole experiment grid: every combination of its lists is one run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GridSpec {
    /// Task sets (members of [`EXPERIMENTS`]).
    pub experiments: Vec<String>,
    /// Algorithms (members of [`ALGOS`]).
    pub algos: Vec<String>,
    /// Map numbers (0–4 random, 5–9 adversarial in the paper).
    pub maps: Vec<u32>,
    /// The number of seeds per map; the seeds are `0..seeds`. The paper: 3.
    pub seeds: u32,
    /// The learner of every run.
    pub learner: Learner,
    /// Training steps per run.
    pub steps: u64,
    /// Further arguments passed verbatim to every `lpopl train`.
    pub extra: Vec<String>,
}

impl GridSpec {
    /// Checks the names of experiments and algorithms and that the grid is not empty.
    pub fn validate(&self) -> Result<(), GridError> {
        if let Some(e) = self
            .experiments
            .iter()
            .find(|e| !EXPERIMENTS.contains(&e.as_str()))
        {
            return Err(GridError::UnknownExperiment(e.clone()));
        }
        if let Some(a) = self.algos.iter().find(|a| !ALGOS.contains(&a.as_str())) {
            return Err(GridError::UnknownAlgo(a.clone()));
        }
        if self.experiments.is_empty() {
            return Err(GridError::Empty("no experiments"));
        }
        if self.algos.is_empty() {
            return Err(GridError::Empty("no algorithms"));
        }
        if self.maps.is_empty() {
            return Err(GridError::Empty("no maps"));
        }
        if self.seeds == 0 {
            return Err(GridError::Empty("zero seeds"));
        }
        Ok(())
    }

    /// Every run of the grid, ordered by experiment, then algorithm, then map, then
    /// seed (each list in the order given). The order is what shards index into.
    pub fn runs(&self) -> Vec<RunSpec> {
        let mut runs = Vec::with_capacity(
            self.experiments.len() * self.algos.len() * self.maps.len() * self.seeds as usize,
        );
        for experiment in &self.experiments {
            for algo in &self.algos {
                for &map in &self.maps {
                    for seed in 0..self.seeds {
                        runs.push(RunSpec {
                            experiment: experiment.clone(),
                            algo: algo.clone(),
                            map,
                            seed,
                            learner: self.learner,
                            steps: self.steps,
                            extra: self.extra.clone(),
                        });
                    }
                }
            }
        }
        runs
    }
}

/// One training run of the grid.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct RunSpec {
    /// The task set.
    pub experiment: String,
    /// The algorithm.
    pub algo: String,
    /// The map number.
    pub map: u32,
    /// The seed.
    pub seed: u32,
    /// The learner.
    pub learner: Learner,
    /// Training steps.
    pub steps: u64,
    /// Further arguments for `lpopl train`.
    pub extra: Vec<String>,
}

impl RunSpec {
    /// The run folder: `root/<tasks>/<algo>/map<m>/seed<s>`.
    pub fn dir(&self, root: &Path) -> PathBuf {
        root.join(&self.experiment)
            .join(&self.algo)
            .join(format!("map{}", self.map))
            .join(format!("seed{}", self.seed))
    }

    /// The arguments of the `lpopl train` command for this run (without the program
    /// name). `--out` is the run folder under `root` ([`RunSpec::dir`]). Each run
    /// uses one thread: the
    /// grid gets its parallelism from running many runs at once.
    pub fn train_args(&self, root: &Path) -> Vec<String> {
        let mut args: Vec<String> = [
            "train",
            "--algo",
            &self.algo,
            "--learner",
            self.learner.as_str(),
            "--tasks",
            &self.experiment,
            "--map",
            &self.map.to_string(),
            "--seed",
            &self.seed.to_string(),
            "--steps",
            &self.steps.to_string(),
            "--out",
            &self.dir(root).to_string_lossy(),
            "--threads",
            "1",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        args.extend(self.extra.iter().cloned());
        args
    }
}

impl fmt::Display for RunSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}/{}/map{}/seed{}",
            self.experiment, self.algo, self.map, self.seed
        )
    }
}

/// A slice of the grid: shard `index` of `count` takes runs `index`,
/// `index + count`, `index + 2·count`, … of [`GridSpec::runs`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub index: usize,
    /// The number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole grid as one shard.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether the run at position `i` of the grid belongs to this shard.
    pub fn contains(self, i: usize) -> bool {
        i % self.count == self.index
    }

    /// The runs of this shard, in grid order.
    pub fn select<T: Clone>(self, runs: &[T]) -> Vec<T> {
        runs.iter()
            .skip(self.index)
            .step_by(self.count)
            .cloned()
            .collect()
    }
}

impl FromStr for Shard {
    type Err = GridError;

    fn from_str(s: &str) -> Result<Self, GridError> {
        let bad = |reason: &str| GridError::BadShard {
            input: s.to_string(),
            reason: reason.to_string(),
        };
        let (i, n) = s.split_once('/').ok_or_else(|| bad("no `/`"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| bad(&format!("`{}` is not a non-negative integer", i.trim())))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| bad(&format!("`{}` is not a non-negative integer", n.trim())))?;
        if count == 0 {
            return Err(bad("the number of shards must be at least 1"));
        }
        if index >= count {
            return Err(bad(&format!(
                "shard index {index} is not below the shard count {count} (indices are 0-based)"
            )));
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Parses a map selection: comma-separated numbers and inclusive ranges, e.g.
/// `0-9`, `0,5`, `3`, `0-2,7`. Duplicates are dropped, first occurrence kept.
pub fn parse_maps(s: &str) -> Result<Vec<u32>, GridError> {
    let bad = |reason: String| GridError::BadMaps {
        input: s.to_string(),
        reason,
    };
    let num = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| bad(format!("`{}` is not a map number", t.trim())))
    };
    let mut maps = Vec::new();
    for part in s.split(',') {
        if part.trim().is_empty() {
            return Err(bad("empty item".to_string()));
        }
        let (lo, hi) = match part.split_once('-') {
            Some((a, b)) => (num(a)?, num(b)?),
            None => {
                let m = num(part)?;
                (m, m)
            }
        };
        if lo > hi {
            return Err(bad(format!("range {lo}-{hi} is backwards")));
        }
        for m in lo..=hi {
            if !maps.contains(&m) {
                maps.push(m);
            }
        }
    }
    Ok(maps)
}

/// Whether the run in `dir` is finished: its `summary.json` exists and is JSON.
pub fn is_done(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join(SUMMARY_FILE))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .is_some_and(|v| v.is_object())
}

/// What [`run_grid`] did.
#[derive(Debug, Default)]
pub struct GridOutcome {
    /// Runs handed to the runner that succeeded.
    pub succeeded: usize,
    /// Runs skipped because they were already done.
    pub skipped: usize,
    /// Runs whose runner failed, with the error, in grid order.
    pub failed: Vec<(RunSpec, anyhow::Error)>,
}

/// Runs every run that is not yet done (see [`is_done`] on
/// [`RunSpec::dir`]`(root)`), at most `jobs` at a time on scoped threads, with one
/// progress bar on stderr. A failing (or panicking) run does not stop the others;
/// failures are collected in the outcome.
pub fn run_grid(
    runs: &[RunSpec],
    root: &Path,
    jobs: usize,
    runner: &(dyn Fn(&RunSpec) -> anyhow::Result<()> + Sync),
) -> GridOutcome {
    let pending: Vec<&RunSpec> = runs.iter().filter(|r| !is_done(&r.dir(root))).collect();
    let skipped = runs.len() - pending.len();

    let bar = ProgressBar::with_draw_target(Some(runs.len() as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {pos}/{len} runs, ETA {eta} {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar.set_position(skipped as u64);
    bar.reset_eta();
    bar.enable_steady_tick(Duration::from_secs(1));

    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    let succeeded = AtomicUsize::new(0);
    let workers = jobs.clamp(1, pending.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(run) = pending.get(i) else { break };
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| runner(run)))
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("the runner panicked")));
                match result {
                    Ok(()) => {
                        succeeded.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) => {
                        bar.println(format!("run {run} failed: {e:#}"));
                        failures
                            .lock()
                            .expect("no panics under the lock")
                            .push((i, e));
                    }
                }
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();

    let mut failures = failures.into_inner().expect("no panics under the lock");
    failures.sort_by_key(|(i, _)| *i);
    GridOutcome {
        succeeded: succeeded.into_inner(),
        skipped,
        failed: failures
            .into_iter()
            .map(|(i, e)| (pending[i].clone(), e))
            .collect(),
    }
}

/// The runner of the binary: spawns `exe` with [`RunSpec::train_args`] as a child
/// process, its stdout and stderr going to `run.log` in the run folder (created
/// if needed). Fails if the child cannot start or exits unsuccessfully.
pub fn spawn_train(exe: &Path, root: &Path, run: &RunSpec) -> anyhow::Result<()> {
    use anyhow::Context;
    let dir = run.dir(root);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let log_path = dir.join(LOG_FILE);
    let log = std::fs::File::create(&log_path)
        .with_context(|| format!("creating {}", log_path.display()))?;
    let err = log.try_clone().context("duplicating the log handle")?;
    let status = std::process::Command::new(exe)
        .args(run.train_args(root))
        .stdin(std::process::Stdio::null())
        .stdout(log)
        .stderr(err)
        .status()
        .with_context(|| format!("starting {}", exe.display()))?;
    if !status.success() {
        anyhow::bail!("{status}; see {}", log_path.display());
    }
    Ok(())
}

/// Quotes `arg` for a POSIX shell if it needs it.
pub fn shell_quote(arg: &str) -> String {
    let safe = !arg.is_empty()
        && arg
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if safe {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> GridSpec {
        GridSpec {
            experiments: vec!["sequence".into(), "safety".into()],
            algos: vec!["lpopl".into(), "hrl-e".into()],
            maps: vec![0, 5],
            seeds: 3,
            learner: Learner::Tabular,
            steps: 1000,
            extra: vec![],
        }
    }

    #[test]
    fn runs_are_ordered_experiment_algo_map_seed() {
        let runs = spec().runs();
        assert_eq!(runs.len(), 24);
        assert_eq!(runs[0].to_string(), "sequence/lpopl/map0/seed0");
        assert_eq!(runs[1].to_string(), "sequence/lpopl/map0/seed1");
        assert_eq!(runs[3].to_string(), "sequence/lpopl/map5/seed0");
        assert_eq!(runs[6].to_string(), "sequence/hrl-e/map0/seed0");
        assert_eq!(runs[12].to_string(), "safety/lpopl/map0/seed0");
    }

    #[test]
    fn dir_follows_the_contract() {
        let run = &spec().runs()[4];
        assert_eq!(
            run.dir(Path::new("runs")),
            Path::new("runs/sequence/lpopl/map5/seed1")
        );
    }

    #[test]
    fn train_args_name_everything() {
        let mut s = spec();
        s.extra = vec!["--gamma".into(), "0.9".into()];
        let args = s.runs()[4].train_args(Path::new("out"));
        assert_eq!(
            args.join(" "),
            "train --algo lpopl --learner tabular --tasks sequence --map 5 --seed 1 \
             --steps 1000 --out out/sequence/lpopl/map5/seed1 --threads 1 --gamma 0.9"
        );
    }

    #[test]
    fn shards_parse_and_reject() {
        assert_eq!("1/4".parse::<Shard>(), Ok(Shard { index: 1, count: 4 }));
        assert_eq!("0/1".parse::<Shard>(), Ok(Shard::ALL));
        for bad in ["3/2", "2/2", "a/b", "0/0", "1", "", "-1/3", "1/-3", "1/2/3"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(matches!(e, GridError::BadShard { .. }), "{bad}: {e}");
        }
        let msg = "3/2".parse::<Shard>().unwrap_err().to_string();
        assert!(msg.contains("not below the shard count 2"), "{msg}");
        let msg = "0/0".parse::<Shard>().unwrap_err().to_string();
        assert!(msg.contains("at least 1"), "{msg}");
    }

    #[test]
    fn maps_parse_and_reject() {
        assert_eq!(parse_maps("0-9").unwrap(), (0..10).collect::<Vec<_>>());
        assert_eq!(parse_maps("0,5").unwrap(), vec![0, 5]);
        assert_eq!(parse_maps("3").unwrap(), vec![3]);
        assert_eq!(parse_maps(" 0-2, 7,1 ").unwrap(), vec![0, 1, 2, 7]);
        for bad in ["", "a", "5-3", "1,,2", "1-", "-1", "1-2-3"] {
            assert!(parse_maps(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn validate_rejects_unknown_names() {
        let mut s = spec();
        s.algos.push("ppo".into());
        assert_eq!(s.validate(), Err(GridError::UnknownAlgo("ppo".into())));
        let mut s = spec();
        s.seeds = 0;
        assert!(s.validate().is_err());
        assert!(spec().validate().is_ok());
    }

    #[test]
    fn shell_quote_quotes_only_when_needed() {
        assert_eq!(shell_quote("runs/a-b"), "runs/a-b");
        assert_eq!(shell_quote("my runs"), "'my runs'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }
}
