//! The grid on a cluster: the Slurm script `reproduce --slurm` writes, and a run
//! folder that another process holds. (The end-to-end test on a real Slurm is
//! `scripts/test-slurm.sh`.)

use std::fs;

use crate::common::lpopl;

const ONE_RUN: [&str; 10] = [
    "--experiment",
    "sequence",
    "--algos",
    "lpopl",
    "--maps",
    "0",
    "--seeds",
    "1",
    "--steps",
    "1000",
];

#[test]
fn slurm_script_covers_the_quick_grid() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("runs");
    let root_s = root.to_str().unwrap();
    let out = lpopl(&[
        "reproduce",
        "--quick",
        "--slurm",
        "--cpus-per-task",
        "4",
        "--out",
        root_s,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let script = String::from_utf8(out.stdout).unwrap();
    // The quick grid: 3 task sets × 4 algorithms × 2 maps × 1 seed = 24 runs, 4 a task.
    assert!(script.starts_with("#!/bin/bash\n"), "{script}");
    assert!(script.contains("#SBATCH --array=0-5\n"), "{script}");
    assert!(script.contains("#SBATCH --cpus-per-task=4\n"), "{script}");
    assert!(script.contains("#SBATCH --mem=4G\n"), "{script}");
    assert!(script.contains("#SBATCH --requeue\n"), "{script}");
    assert!(
        script.contains(&format!("#SBATCH --output={root_s}/slurm/%A_%a.out\n")),
        "{script}"
    );
    assert!(
        script.contains("--maps 0,5 --seeds 1 --learner tabular --steps 20000"),
        "{script}"
    );
    assert!(
        script.contains("--shard \"$SLURM_ARRAY_TASK_ID/6\""),
        "{script}"
    );
    // Slurm does not create the output folder; a task could not start without it.
    assert!(root.join("slurm").is_dir());
}

#[test]
fn slurm_flags_are_usage_errors_elsewhere() {
    for args in [
        &["reproduce", "--slurm", "--list", "--out", "r"][..],
        &["reproduce", "--slurm", "--shard", "0/2", "--out", "r"],
        &["reproduce", "--slurm", "--jobs", "2", "--out", "r"],
        &["reproduce", "--array-tasks", "2", "--out", "r"],
    ] {
        let out = lpopl(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    let out = lpopl(&[
        "reproduce",
        "--slurm",
        "--array-tasks",
        "25",
        "--quick",
        "--out",
        "r",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("more than the grid's 24 runs"), "{err}");
}

/// A task retried while its first attempt still trains: the second attempt fails
/// at once with "is in use" and leaves the first attempt's `run.log` as it was;
/// once the folder is free, the next pass trains the run.
#[test]
fn reproduce_refuses_a_run_folder_in_use_and_keeps_its_log() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("runs");
    let run = root.join("sequence/lpopl/map0/seed0");
    fs::create_dir_all(&run).unwrap();
    let held = fs::File::create(run.join(lpopl::run::LOCK_FILE)).unwrap();
    held.lock().unwrap();
    fs::write(run.join("run.log"), "the first attempt's log\n").unwrap();

    let mut args = vec!["reproduce", "--learner", "tabular", "--out"];
    args.push(root.to_str().unwrap());
    args.extend(ONE_RUN);
    let out = lpopl(&args);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is in use"), "{err}");
    assert_eq!(
        fs::read_to_string(run.join("run.log")).unwrap(),
        "the first attempt's log\n"
    );
    assert!(!run.join("summary.json").exists());

    drop(held);
    let out = lpopl(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(run.join("summary.json").exists());
}
