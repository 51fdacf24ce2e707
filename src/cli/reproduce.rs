//! `lpopl reproduce`: run (or list) the paper's grid of training runs.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Parser};

use crate::cli::train::SettingsArgs;
use lpopl::experiment::agents::{config_to_write, cores};
use lpopl::experiment::grid::{
    is_done, parse_maps, run_grid, shell_quote, spawn_train, GridSpec, RunSpec, Shard,
};
use lpopl::experiment::run_folder::{other_settings, Clash};
use lpopl::run::{Learner, ALGOS, CONFIG_FILE, EXPERIMENTS, LOCK_FILE};

#[derive(Args)]
pub struct ReproduceArgs {
    /// Task sets: sequence, interleaving, safety, comma-separated, or all.
    #[arg(long, default_value = "all")]
    experiment: String,
    /// Algorithms, comma-separated.
    #[arg(long, default_value = "lpopl,dqn-l,hrl-e,hrl-l")]
    algos: String,
    /// Maps: numbers and ranges, e.g. `0-9`, `0,5`. [default: 0-9; --quick: 0,5]
    #[arg(long)]
    maps: Option<String>,
    /// Seeds per map (seeds 0..N). [default: 3; --quick: 1]
    #[arg(long)]
    seeds: Option<u32>,
    /// `dqn` or `tabular`. [default: dqn; --quick: tabular]
    #[arg(long)]
    learner: Option<Learner>,
    /// Training steps per run. [default: 100000; --quick: 20000]
    #[arg(long)]
    steps: Option<u64>,
    /// Runs at a time. [default: the number of cores]
    #[arg(long)]
    jobs: Option<std::num::NonZeroUsize>,
    /// Only this slice of the grid: `I/N` takes runs I, I+N, I+2N, … (0-based).
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Print one `lpopl train …` command per run on stdout instead of running.
    #[arg(long)]
    list: bool,
    /// With --list: leave out runs that are already done.
    #[arg(long, requires = "list")]
    pending: bool,
    /// A small smoke grid: tabular learner, 20 000 steps, maps 0 and 5, one seed
    /// (each can still be overridden by its own flag).
    #[arg(long)]
    quick: bool,
    /// How every run reads its tasks (`train.semantics`): `cosafe` or `ltlf`
    /// (`ltl`, tasks that never end, is trained one run at a time with `lpopl train`).
    /// [default: cosafe]
    #[arg(long, value_enum)]
    semantics: Option<lpopl::ltl::Semantics>,
    /// Settings of every run, as `lpopl train` takes them.
    #[command(flatten)]
    settings: SettingsArgs,
    /// The grid root; run folders are `DIR/<tasks>/<algo>/map<m>/seed<s>/`.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Instead of running: a Slurm job-array script.
    #[command(flatten)]
    slurm: super::slurm::SlurmArgs,
    /// Further arguments for every `lpopl train`, after `--`.
    #[arg(last = true, value_name = "TRAIN_ARGS")]
    extra: Vec<String>,
}

fn list(s: &str) -> Vec<String> {
    s.split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(str::to_string)
        .collect()
}

impl ReproduceArgs {
    /// `--config`, `--preset` and `--set` as arguments of every `lpopl train`, then
    /// the arguments after `--`.
    fn settings_args(&self) -> Result<Vec<String>> {
        let mut args = self.settings_flags()?;
        args.extend(self.extra.iter().cloned());
        Ok(args)
    }

    /// `--config`, `--preset` and `--set` as arguments. The file's path is made
    /// absolute, and the settings are checked once here rather than in every run.
    fn settings_flags(&self) -> Result<Vec<String>> {
        let s = &self.settings;
        s.settings(Vec::new())?.resolve()?;
        let mut args = Vec::new();
        if let Some(p) = s.preset {
            args.extend(["--preset".to_string(), p.name().to_string()]);
        }
        if let Some(path) = &s.config {
            let abs = std::path::absolute(path)
                .with_context(|| format!("cannot resolve {}", path.display()))?;
            args.extend(["--config".to_string(), abs.to_string_lossy().into_owned()]);
        }
        if let Some(sem) = self.semantics {
            args.extend(["--semantics".to_string(), sem.name().to_string()]);
        }
        for set in &s.set {
            args.extend(["--set".to_string(), set.clone()]);
        }
        Ok(args)
    }

    fn spec(&self) -> Result<GridSpec> {
        let q = self.quick;
        let experiments = if self.experiment.trim() == "all" {
            EXPERIMENTS.iter().map(|s| s.to_string()).collect()
        } else {
            list(&self.experiment)
        };
        let algos = if self.algos.trim() == "all" {
            ALGOS.iter().map(|s| s.to_string()).collect()
        } else {
            list(&self.algos)
        };
        let maps = self
            .maps
            .as_deref()
            .unwrap_or(if q { "0,5" } else { "0-9" });
        let spec = GridSpec {
            experiments,
            algos,
            maps: parse_maps(maps).context("--maps")?,
            seeds: self.seeds.unwrap_or(if q { 1 } else { 3 }),
            learner: self
                .learner
                .unwrap_or(if q { Learner::Tabular } else { Learner::Dqn }),
            steps: self.steps.unwrap_or(if q { 20_000 } else { 100_000 }),
            extra: self.settings_args()?,
        };
        spec.validate()?;
        Ok(spec)
    }
}

pub fn run(args: ReproduceArgs) -> Result<()> {
    if args.semantics == Some(lpopl::ltl::Semantics::Ltl) {
        anyhow::bail!(
            "--semantics ltl: the paper's grid has no infinite-trace tasks; train them one \
             run at a time (`lpopl train --semantics ltl --tasks recurrence`)"
        );
    }
    let spec = args.spec()?;
    if args.slurm.slurm {
        let root = std::path::absolute(&args.out)
            .with_context(|| format!("cannot resolve {}", args.out.display()))?;
        let exe = std::env::current_exe().context("finding the lpopl executable")?;
        let target = super::slurm::Target {
            root: &root,
            exe: &exe,
            settings: &args.settings_flags()?,
            extra: &args.extra,
        };
        return super::slurm::emit(&spec, &args.slurm, &target);
    }
    let runs = args.shard.unwrap_or(Shard::ALL).select(&spec.runs());
    let root = &args.out;
    if args.list {
        for run in runs
            .iter()
            .filter(|r| !args.pending || !is_done(&r.dir(root)))
        {
            let words: Vec<String> = std::iter::once("lpopl".to_string())
                .chain(run.train_args(root).iter().map(|a| shell_quote(a)))
                .collect();
            outln!("{}", words.join(" "));
        }
        return Ok(());
    }
    refuse_other_settings(&runs, root)?;
    let jobs = args.jobs.map_or_else(cores, |j| j.get());
    let exe = std::env::current_exe().context("finding the lpopl executable")?;
    std::fs::create_dir_all(root).with_context(|| format!("creating {}", root.display()))?;
    eprintln!(
        "{} runs ({} jobs at a time) under {}",
        runs.len(),
        jobs,
        root.display()
    );
    let outcome = run_grid(&runs, root, jobs, &|run| {
        refuse_in_use(&run.dir(root))?;
        spawn_train(&exe, root, run)
    });
    eprintln!(
        "{} runs done now, {} were done already, {} failed",
        outcome.succeeded,
        outcome.skipped,
        outcome.failed.len()
    );
    if !outcome.failed.is_empty() {
        for (run, e) in &outcome.failed {
            eprintln!("  {run}: {e:#}");
        }
        anyhow::bail!("{} of {} runs failed", outcome.failed.len(), runs.len());
    }
    Ok(())
}

/// Fails with "is in use" while another process holds the run folder's lock (a
/// second attempt at a run, e.g. a task that a scheduler retried while the first
/// still runs), before `run.log` is opened: the first attempt's log must not be
/// cut short. `lpopl train` takes the lock itself, so a race past this check still
/// fails the same way.
fn refuse_in_use(dir: &Path) -> Result<()> {
    let Ok(file) = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join(LOCK_FILE))
    else {
        return Ok(()); // no lock file: no run has started here
    };
    match file.try_lock() {
        Err(std::fs::TryLockError::WouldBlock) => anyhow::bail!(
            "{} is in use: another process is training into it (wait for it, or stop it)",
            dir.display()
        ),
        // Locked by us (released as `file` is dropped), or unlockable: `lpopl
        // train` will say why.
        _ => Ok(()),
    }
}

/// Fails, before any run starts, if a run folder of the grid holds a run (finished
/// or not) with other settings than the grid gives it, naming the differences: a
/// finished run would otherwise count as done, and an unfinished one would fail.
/// A finished run whose `config.toml` an older lpopl wrote (a schema this one does
/// not read) counts as done, as before, with a warning.
fn refuse_other_settings(runs: &[RunSpec], root: &Path) -> Result<()> {
    let mut clashes = Vec::new();
    let mut older = 0;
    for run in runs {
        let dir = run.dir(root);
        if !dir.join(CONFIG_FILE).exists() {
            continue;
        }
        // The grid's arguments for the run, parsed as the child process will.
        let words = std::iter::once("lpopl".to_string()).chain(run.train_args(root));
        let super::Command::Train(args) = super::Cli::try_parse_from(words)
            .context("the grid's arguments for train")?
            .command
        else {
            unreachable!("train_args starts with `train`")
        };
        let ours = config_to_write(&args.settings()?.resolve()?)?;
        match other_settings(&dir, &ours) {
            None => {}
            Some(Clash::Unreadable(_)) if is_done(&dir) => older += 1,
            Some(Clash::Differ(d)) if !d.is_empty() => {
                clashes.push(format!("{run}: {}", d.join(", ")))
            }
            Some(clash) => clashes.push(format!("{run}: {clash}")),
        }
    }
    if older > 0 {
        eprintln!(
            "warning: {older} finished run(s) under {} have a config.toml this lpopl does \
             not read (an older one wrote it); counted as done without comparing settings",
            root.display()
        );
    }
    if clashes.is_empty() {
        return Ok(());
    }
    let n = clashes.len();
    let shown: String = clashes.iter().take(5).map(|c| format!("\n  {c}")).collect();
    let more = if n > 5 {
        format!("\n  … and {} more", n - 5)
    } else {
        String::new()
    };
    anyhow::bail!(
        "{n} run folder(s) under {} hold runs with other settings (there → here):{shown}{more}\n\
         (use another --out, or delete those folders)",
        root.display()
    )
}
