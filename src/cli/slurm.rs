//! `lpopl reproduce --slurm`: the grid as a Slurm job array script, one shard
//! an array task.

use std::num::NonZeroUsize;
use std::path::Path;

use anyhow::{Context, Result};
use clap::Args;

use lpopl::experiment::grid::{shell_quote, GridSpec};

/// The flags of `--slurm`.
#[derive(Args)]
pub struct SlurmArgs {
    /// Print a Slurm job-array script for the grid on stdout instead of running it:
    /// each array task runs one shard with as many jobs as it has CPUs.
    #[arg(long, conflicts_with_all = ["list", "shard", "jobs"])]
    pub slurm: bool,
    /// With --slurm: the number of array tasks (shards). [default: the runs ÷
    /// --cpus-per-task, rounded up: one wave of runs a task]
    #[arg(long, value_name = "N", requires = "slurm")]
    pub array_tasks: Option<NonZeroUsize>,
    /// With --slurm: CPUs of each array task; its runs go this many at a time.
    #[arg(long, value_name = "C", default_value = "1", requires = "slurm")]
    pub cpus_per_task: NonZeroUsize,
    /// With --slurm: memory of each array task, as `sbatch --mem` takes it.
    /// [default: 1G a CPU]
    #[arg(long, value_name = "SIZE", requires = "slurm")]
    pub mem: Option<String>,
    /// With --slurm: the time limit of each array task, as `sbatch --time` takes it.
    /// [default: none given: the partition's]
    #[arg(long, value_name = "TIME", requires = "slurm")]
    pub time: Option<String>,
    /// With --slurm: the partition to submit to. [default: the cluster's default]
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
}

/// What the script needs besides the grid: where the runs go and which program
/// runs them.
pub struct Target<'a> {
    /// The grid root (made absolute by the caller).
    pub root: &'a Path,
    /// The `lpopl` executable the tasks call unless `$LPOPL` names another.
    pub exe: &'a Path,
    /// `--preset`, `--config` and `--set` arguments of `reproduce`, as given.
    pub settings: &'a [String],
    /// The arguments after `--`.
    pub extra: &'a [String],
}

fn join<T: ToString>(items: &[T]) -> String {
    items.iter().map(T::to_string).collect::<Vec<_>>().join(",")
}

/// Map numbers as `--maps` takes them, consecutive ones as ranges: `0-9`, `0,5`.
fn maps_arg(maps: &[u32]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < maps.len() {
        let mut j = i;
        while j + 1 < maps.len() && maps[j + 1] == maps[j] + 1 {
            j += 1;
        }
        parts.push(if j > i {
            format!("{}-{}", maps[i], maps[j])
        } else {
            maps[i].to_string()
        });
        i = j + 1;
    }
    parts.join(",")
}

/// The job script for `spec` under `t.root`: `#SBATCH` lines (array size from the
/// shards, CPUs and memory per task, output files under `ROOT/slurm/`, appended to
/// when a task is requeued, and `--requeue`), then one `lpopl reproduce` of the
/// task's shard. The shard count is written into the script rather than read from
/// `$SLURM_ARRAY_TASK_COUNT`, so a task resubmitted alone (`sbatch --array=I`)
/// still takes shard `I` of the same slicing.
pub fn script(spec: &GridSpec, args: &SlurmArgs, t: &Target) -> Result<String> {
    let runs = spec.runs().len();
    let cpus = args.cpus_per_task.get();
    let tasks = args.array_tasks.map_or(runs.div_ceil(cpus), |n| n.get());
    if tasks > runs {
        anyhow::bail!(
            "--array-tasks {tasks} is more than the grid's {runs} runs (some tasks would have none)"
        );
    }
    let mem = args.mem.clone().unwrap_or_else(|| format!("{cpus}G"));
    let per_task = runs.div_ceil(tasks);
    let root = t.root.to_string_lossy();
    let q = |s: &str| shell_quote(s);

    let mut s = String::new();
    let mut line = |text: &str| {
        s.push_str(text);
        s.push('\n');
    };
    line("#!/bin/bash");
    line("# The lpopl grid as a Slurm job array, written by `lpopl reproduce --slurm`.");
    line(&format!(
        "# {runs} runs ({} × {} × maps {} × {} seeds, {}, {} steps) in {tasks} array tasks \
         of up to {per_task} runs, {cpus} at a time.",
        join(&spec.experiments),
        join(&spec.algos),
        maps_arg(&spec.maps),
        spec.seeds,
        spec.learner,
        spec.steps,
    ));
    line(
        "# Submit with `sbatch FILE`; `sbatch --array=I FILE` runs task I again (its finished runs",
    );
    line("# are skipped, an interrupted one resumes from its checkpoint).");
    line("#SBATCH --job-name=lpopl-grid");
    line(&format!("#SBATCH --array=0-{}", tasks - 1));
    line(&format!("#SBATCH --cpus-per-task={cpus}"));
    line(&format!("#SBATCH --mem={}", q(&mem)));
    if let Some(time) = &args.time {
        line(&format!("#SBATCH --time={}", q(time)));
    }
    if let Some(p) = &args.partition {
        line(&format!("#SBATCH --partition={}", q(p)));
    }
    line(&format!(
        "#SBATCH --output={}",
        q(&format!("{root}/slurm/%A_%a.out"))
    ));
    line("#SBATCH --open-mode=append");
    line("#SBATCH --requeue");
    line("");
    line("set -euo pipefail");
    line(&format!(
        "LPOPL=${{LPOPL:-{}}}",
        q(&t.exe.to_string_lossy())
    ));
    let mut cmd = vec![
        "exec \"$LPOPL\" reproduce".to_string(),
        format!("--out {}", q(&root)),
        format!(
            "--experiment {} --algos {}",
            q(&join(&spec.experiments)),
            q(&join(&spec.algos))
        ),
        format!(
            "--maps {} --seeds {} --learner {} --steps {}",
            q(&maps_arg(&spec.maps)),
            spec.seeds,
            spec.learner,
            spec.steps
        ),
        format!("--shard \"$SLURM_ARRAY_TASK_ID/{tasks}\" --jobs \"$SLURM_CPUS_PER_TASK\""),
    ];
    if !t.settings.is_empty() {
        cmd.push(
            t.settings
                .iter()
                .map(|a| q(a))
                .collect::<Vec<_>>()
                .join(" "),
        );
    }
    if !t.extra.is_empty() {
        let words: Vec<String> = t.extra.iter().map(|a| q(a)).collect();
        cmd.push(format!("-- {}", words.join(" ")));
    }
    line(&cmd.join(" \\\n    "));
    Ok(s)
}

/// Prints the script of `spec` and creates `ROOT/slurm/` for the tasks' output
/// (Slurm does not create it, and a task whose output file cannot be opened fails).
pub fn emit(spec: &GridSpec, args: &SlurmArgs, t: &Target) -> Result<()> {
    let text = script(spec, args, t)?;
    let dir = t.root.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    out!("{text}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use lpopl::run::Learner;

    fn spec() -> GridSpec {
        GridSpec {
            experiments: vec!["sequence".into()],
            algos: vec!["lpopl".into(), "hrl-e".into()],
            maps: vec![0, 5],
            seeds: 2,
            learner: Learner::Tabular,
            steps: 400_000,
            extra: vec![],
        }
    }

    fn args(tasks: Option<usize>, cpus: usize) -> SlurmArgs {
        SlurmArgs {
            slurm: true,
            array_tasks: tasks.and_then(NonZeroUsize::new),
            cpus_per_task: NonZeroUsize::new(cpus).unwrap(),
            mem: None,
            time: None,
            partition: None,
        }
    }

    fn target<'a>(settings: &'a [String], extra: &'a [String]) -> Target<'a> {
        Target {
            root: Path::new("/data/my runs"),
            exe: Path::new("/opt/lpopl"),
            settings,
            extra,
        }
    }

    #[test]
    fn the_array_comes_from_the_shards_and_the_cpus() {
        let s = script(&spec(), &args(None, 3), &target(&[], &[])).unwrap();
        // 8 runs, 3 at a time: 3 tasks, shard count written in.
        assert!(s.contains("#SBATCH --array=0-2\n"), "{s}");
        assert!(s.contains("#SBATCH --cpus-per-task=3\n"), "{s}");
        assert!(s.contains("#SBATCH --mem=3G\n"), "{s}");
        assert!(s.contains("--shard \"$SLURM_ARRAY_TASK_ID/3\""), "{s}");
        assert!(s.contains("#SBATCH --requeue\n"), "{s}");
        assert!(
            s.contains("#SBATCH --output='/data/my runs/slurm/%A_%a.out'\n"),
            "{s}"
        );
        assert!(!s.contains("--time"), "{s}");
        let s = script(&spec(), &args(Some(4), 1), &target(&[], &[])).unwrap();
        assert!(s.contains("#SBATCH --array=0-3\n"), "{s}");
        assert!(s.contains("$SLURM_ARRAY_TASK_ID/4\""), "{s}");
    }

    #[test]
    fn the_command_names_the_whole_grid() {
        let settings = ["--set".to_string(), "tabular.lr=0.5".to_string()];
        let extra = ["--checkpoint-every".to_string(), "20000".to_string()];
        let s = script(&spec(), &args(Some(4), 1), &target(&settings, &extra)).unwrap();
        let cmd = s.split("exec ").nth(1).unwrap().replace(" \\\n    ", " ");
        assert_eq!(
            cmd.trim_end(),
            "\"$LPOPL\" reproduce --out '/data/my runs' --experiment sequence \
             --algos lpopl,hrl-e --maps 0,5 --seeds 2 --learner tabular --steps 400000 \
             --shard \"$SLURM_ARRAY_TASK_ID/4\" --jobs \"$SLURM_CPUS_PER_TASK\" \
             --set tabular.lr=0.5 -- --checkpoint-every 20000"
        );
        assert!(s.contains("LPOPL=${LPOPL:-/opt/lpopl}\n"), "{s}");
    }

    #[test]
    fn maps_are_written_as_ranges() {
        assert_eq!(maps_arg(&(0..10).collect::<Vec<_>>()), "0-9");
        assert_eq!(maps_arg(&[0, 5]), "0,5");
        assert_eq!(maps_arg(&[0, 1, 2, 7, 3]), "0-2,7,3");
        assert_eq!(maps_arg(&[4]), "4");
    }

    #[test]
    fn more_tasks_than_runs_is_an_error() {
        let e = script(&spec(), &args(Some(9), 1), &target(&[], &[])).unwrap_err();
        assert!(e.to_string().contains("more than the grid's 8 runs"), "{e}");
    }
}
