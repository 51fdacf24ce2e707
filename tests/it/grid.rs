//! The experiment grid, the report and the plots, on grids of fake run folders.

use std::collections::HashSet;
use std::path::Path;
use std::sync::Mutex;

use lpopl::eval::plot::{per_set_path, plot_dir};
use lpopl::eval::report::{load_runs, markdown, summarise, MapGroup};
use lpopl::experiment::grid::{is_done, run_grid, spawn_train, GridSpec, RunSpec, Shard};
use lpopl::run::{Learner, ALGOS, EXPERIMENTS};

use crate::common::lpopl;

fn paper_grid() -> GridSpec {
    GridSpec {
        experiments: EXPERIMENTS.iter().map(|s| s.to_string()).collect(),
        algos: ALGOS.iter().map(|s| s.to_string()).collect(),
        maps: (0..10).collect(),
        seeds: 3,
        learner: Learner::Dqn,
        steps: 100_000,
        extra: vec![],
    }
}

fn small_grid() -> GridSpec {
    GridSpec {
        experiments: vec!["sequence".into()],
        algos: vec!["lpopl".into(), "hrl-e".into()],
        maps: vec![0, 5],
        seeds: 2,
        learner: Learner::Tabular,
        steps: 1000,
        extra: vec![],
    }
}

/// Writes a run folder by the file contract: a curve of `(step, mean)` points
/// (two tasks, both at the mean) and, if `summary` is `Some((final, seconds))`,
/// a `summary.json`.
fn write_run(
    root: &Path,
    tasks: &str,
    algo: &str,
    map: u32,
    seed: u32,
    curve: &[(u64, f64)],
    summary: Option<(f64, f64)>,
) {
    let dir = root
        .join(tasks)
        .join(algo)
        .join(format!("map{map}"))
        .join(format!("seed{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = String::from("step,task_1,task_2,mean\n");
    for (s, m) in curve {
        csv.push_str(&format!("{s},{m},{m},{m}\n"));
    }
    std::fs::write(dir.join("curve.csv"), csv).unwrap();
    std::fs::write(dir.join("config.toml"), "algo = \"x\"\n").unwrap();
    if let Some((final_score, seconds)) = summary {
        let json = serde_json::json!({
            "final_score": final_score, "steps": curve.last().map_or(0, |p| p.0),
            "steps_per_second": 1000.0, "subtasks": 7, "seconds": seconds,
            "algo": algo, "tasks": tasks, "map": map, "seed": seed, "learner": "tabular",
        });
        std::fs::write(dir.join("summary.json"), json.to_string()).unwrap();
    }
}

#[test]
fn shards_partition_the_grid_exactly_once() {
    let runs = paper_grid().runs();
    assert_eq!(runs.len(), 3 * 4 * 10 * 3);
    let distinct: HashSet<&RunSpec> = runs.iter().collect();
    assert_eq!(distinct.len(), runs.len());
    for n in [1, 2, 3, 7, 8, 64, 360, 500] {
        let mut seen: Vec<RunSpec> = Vec::new();
        for i in 0..n {
            let shard: Shard = format!("{i}/{n}").parse().unwrap();
            let part = shard.select(&runs);
            // Shards differ in size by at most one.
            assert!(part.len() == runs.len() / n || part.len() == runs.len() / n + 1);
            seen.extend(part);
        }
        assert_eq!(seen.len(), runs.len(), "N = {n}");
        let seen: HashSet<&RunSpec> = seen.iter().collect();
        assert_eq!(seen, distinct, "N = {n}");
    }
}

#[test]
fn list_prints_one_train_command_per_run() {
    let out = lpopl(&["reproduce", "--list", "--out", "runs"]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), paper_grid().runs().len());
    assert!(lines.iter().all(|l| l.starts_with("lpopl train --algo ")));
    assert_eq!(
        lines[0],
        "lpopl train --algo lpopl --learner dqn --tasks sequence --map 0 --seed 0 \
         --steps 100000 --out runs/sequence/lpopl/map0/seed0 --threads 1"
    );

    let out = lpopl(&[
        "reproduce",
        "--list",
        "--quick",
        "--out",
        "r",
        "--",
        "--x",
        "1",
    ]);
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(stdout.lines().count(), 3 * 4 * 2);
    assert!(stdout.lines().all(|l| l.contains("--learner tabular")
        && l.contains("--steps 20000")
        && l.ends_with("--threads 1 --x 1")));

    // Shards of the listing add up to the whole listing.
    let total: usize = (0..3)
        .map(|i| {
            let shard = format!("{i}/3");
            let out = lpopl(&["reproduce", "--list", "--shard", &shard, "--out", "runs"]);
            String::from_utf8(out.stdout).unwrap().lines().count()
        })
        .sum();
    assert_eq!(total, paper_grid().runs().len());
}

#[test]
fn bad_shards_and_maps_are_usage_errors() {
    for bad in [
        ["--shard", "3/2"],
        ["--shard", "a/b"],
        ["--shard", "0/0"],
        ["--maps", "9-1"],
    ] {
        let out = lpopl(&["reproduce", "--list", "--out", "r", bad[0], bad[1]]);
        assert!(!out.status.success(), "{bad:?}");
        assert!(out.stdout.is_empty());
    }
    let out = lpopl(&["reproduce", "--list", "--out", "r", "--algos", "ppo"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown algorithm `ppo`"));
}

#[test]
fn run_grid_skips_done_runs_and_survives_failures() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let runs = small_grid().runs();
    // Run 1 is done; run 2 has a broken summary, so it is not done.
    write_run(
        root,
        "sequence",
        "lpopl",
        0,
        1,
        &[(100, 1.0)],
        Some((1.0, 3.0)),
    );
    let broken = runs[2].dir(root);
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("summary.json"), "{\"final_sc").unwrap();
    assert!(is_done(&runs[1].dir(root)));
    assert!(!is_done(&broken));

    let calls = Mutex::new(Vec::new());
    let runner = |run: &RunSpec| -> anyhow::Result<()> {
        calls.lock().unwrap().push(run.clone());
        if run.algo == "hrl-e" && run.map == 5 {
            anyhow::bail!("boom");
        }
        Ok(())
    };
    let outcome = run_grid(&runs, root, 3, &runner);
    let calls = calls.into_inner().unwrap();
    assert_eq!(calls.len(), runs.len() - 1);
    assert!(!calls.contains(&runs[1]));
    assert_eq!(outcome.skipped, 1);
    assert_eq!(outcome.failed.len(), 2);
    assert_eq!(outcome.succeeded, runs.len() - 1 - 2);
    assert!(outcome
        .failed
        .iter()
        .all(|(r, e)| r.map == 5 && e.to_string() == "boom"));
    // Failures come back in grid order.
    assert_eq!(outcome.failed[0].0.seed, 0);
    assert_eq!(outcome.failed[1].0.seed, 1);
}

#[test]
fn run_grid_turns_a_panic_into_a_failure() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = small_grid().runs();
    let outcome = run_grid(&runs, tmp.path(), 2, &|run| {
        if run.seed == 1 {
            panic!("runner bug");
        }
        Ok(())
    });
    assert_eq!(outcome.failed.len(), runs.len() / 2);
    assert_eq!(outcome.succeeded, runs.len() / 2);
}

#[cfg(unix)]
#[test]
fn spawn_train_logs_the_child_and_reports_its_failure() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let run = &small_grid().runs()[0];
    spawn_train(Path::new("/bin/echo"), root, run).unwrap();
    let log = std::fs::read_to_string(run.dir(root).join("run.log")).unwrap();
    assert_eq!(log.trim_end(), run.train_args(root).join(" "));

    let e = spawn_train(Path::new("/bin/false"), root, run).unwrap_err();
    assert!(format!("{e:#}").contains("run.log"), "{e:#}");
    assert!(spawn_train(Path::new("/nonexistent/lpopl"), root, run).is_err());
}

/// A synthetic grid: lpopl and hrl-e on the sequence tasks, maps 0, 1 and 5, two
/// seeds; hrl-e on map 5 seed 1 is still running.
fn synthetic(root: &Path) {
    // lpopl, random maps: final scores 0.8, 0.9, 1.0, 1.0 → median 0.95,
    // P25 0.875, P75 1.0; first ≥ 0.9 at 300, 200, 200, 100 → median 200.
    let lpopl_random = [
        (
            0,
            0,
            0.8,
            vec![(100, 0.1), (200, 0.5), (300, 0.9), (400, 0.8)],
        ),
        (0, 1, 0.9, vec![(100, 0.2), (200, 0.9), (400, 0.9)]),
        (
            1,
            0,
            1.0,
            vec![(100, 0.5), (200, 0.95), (300, 1.0), (400, 1.0)],
        ),
        (1, 1, 1.0, vec![(100, 0.9), (250, 1.0), (400, 1.0)]),
    ];
    for (map, seed, final_score, curve) in lpopl_random {
        write_run(
            root,
            "sequence",
            "lpopl",
            map,
            seed,
            &curve,
            Some((final_score, 10.0)),
        );
    }
    write_run(
        root,
        "sequence",
        "lpopl",
        5,
        0,
        &[(200, 0.4), (400, 0.6)],
        Some((0.6, 20.0)),
    );
    write_run(
        root,
        "sequence",
        "lpopl",
        5,
        1,
        &[(200, 0.5), (400, 0.7)],
        Some((0.7, 20.0)),
    );
    for map in [0, 1] {
        for seed in 0..2 {
            let c = [(100, 0.1), (200, 0.3), (400, 0.5)];
            write_run(root, "sequence", "hrl-e", map, seed, &c, Some((0.5, 5.0)));
        }
    }
    write_run(
        root,
        "sequence",
        "hrl-e",
        5,
        0,
        &[(200, 0.2), (400, 0.92)],
        Some((0.92, 5.0)),
    );
    // In progress: no summary, a partial last row.
    write_run(root, "sequence", "hrl-e", 5, 1, &[(200, 0.3)], None);
    let dir = root.join("sequence/hrl-e/map5/seed1");
    let mut csv = std::fs::read_to_string(dir.join("curve.csv")).unwrap();
    csv.push_str("300,0.4,0.");
    std::fs::write(dir.join("curve.csv"), csv).unwrap();
}

#[test]
fn report_medians_are_right_on_hand_made_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    synthetic(root);
    // Broken run folders are warnings; stray folders are ignored.
    let bad = root.join("sequence/hrl-l/map0/seed0");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("curve.csv"), "nonsense\n").unwrap();
    std::fs::create_dir_all(root.join("sequence/hrl-l/map3/seed0")).unwrap();
    std::fs::create_dir_all(root.join("sequence/lpopl/notamap/seed0")).unwrap();

    let loaded = load_runs(root).unwrap();
    assert_eq!(loaded.runs.len(), 12);
    assert_eq!(loaded.warnings.len(), 2, "{:?}", loaded.warnings);

    let rows = summarise(&loaded.runs);
    let keys: Vec<(&str, MapGroup)> = rows.iter().map(|r| (r.algo.as_str(), r.group)).collect();
    assert_eq!(
        keys,
        vec![
            ("lpopl", MapGroup::Random),
            ("hrl-e", MapGroup::Random),
            ("lpopl", MapGroup::Adversarial),
            ("hrl-e", MapGroup::Adversarial),
        ]
    );
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    let r = &rows[0];
    assert!(
        close(r.median, 0.95) && close(r.p25, 0.875) && close(r.p75, 1.0),
        "{r:?}"
    );
    assert_eq!(r.steps_to_threshold, Some(200.0));
    assert_eq!((r.runs, r.in_progress), (4, 0));
    assert!(close(r.seconds, 40.0));

    let r = &rows[1];
    assert!(close(r.median, 0.5));
    assert_eq!(r.steps_to_threshold, None); // never reaches 0.9

    let r = &rows[2];
    assert!(close(r.median, 0.65) && close(r.p25, 0.625) && close(r.p75, 0.675));
    // The mean of each curve's tests (all within the last 20 000 steps): 0.5 and 0.6.
    assert!(close(r.last_window, 0.55), "{r:?}");
    assert_eq!(r.steps_to_threshold, None);

    // The in-progress run counts with its last complete test point (0.3).
    let r = &rows[3];
    assert!(close(r.median, (0.92 + 0.3) / 2.0), "{r:?}");
    // One of the two reaches 0.9 (at 400), the other never: the median is infinite.
    assert_eq!(r.steps_to_threshold, None);
    assert_eq!((r.runs, r.in_progress), (2, 1));
    assert!(close(r.seconds, 5.0));

    let table = markdown(&rows);
    // 4 + 4 + 2 + 1 done runs, 40 + 20 + 40 + 5 seconds.
    assert!(
        table.ends_with(
            "\n11 runs done; their compute time (the sum of their wall times): 1m 45s.\n"
        ),
        "{table}"
    );
    assert_eq!(table.lines().count(), 2 + 4 + 2);
    assert!(
        table.contains(
            "| sequence | random (0–4) | lpopl | 0.950 | 0.875 | 1.000 | 0.765 | 200 | 40.0s | 4 |"
        ),
        "{table}"
    );
    assert!(table.contains("| — |"));
    assert!(table.contains("2 (1 in progress)"));
}

/// A root assembled from symbolic links (one algorithm's folder of another root,
/// say) reads as if the folders were there.
#[cfg(unix)]
#[test]
fn report_follows_symbolic_links_to_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let (full, linked) = (tmp.path().join("full"), tmp.path().join("linked"));
    synthetic(&full);
    std::fs::create_dir_all(linked.join("sequence")).unwrap();
    std::os::unix::fs::symlink(full.join("sequence/lpopl"), linked.join("sequence/lpopl")).unwrap();
    let loaded = load_runs(&linked).unwrap();
    assert_eq!(loaded.runs.len(), 6, "{:?}", loaded.warnings);
    assert!(loaded.runs.iter().all(|r| r.algo == "lpopl"));
}

#[test]
fn plot_writes_png_and_svg() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("runs");
    synthetic(&root);

    let png = tmp.path().join("fig.png");
    let (written, warnings) = plot_dir(&[root.as_path().into()], &png, None).unwrap();
    assert_eq!(written, vec![png.clone()]);
    assert!(warnings.is_empty());
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.len() > 1000);
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");

    let svg = tmp.path().join("fig.svg");
    plot_dir(&[root.as_path().into()], &svg, Some("sequence")).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.trim_start().starts_with("<svg"),
        "{}",
        &text[..80.min(text.len())]
    );
    assert!(text.trim_end().ends_with("</svg>"));
    assert!(text.contains("sequence tasks"));
    assert!(text.contains("lpopl (4)"));
    assert!(text.matches('<').count() == text.matches('>').count());

    // Several task sets: one file per set.
    write_run(
        &root,
        "safety",
        "lpopl",
        0,
        0,
        &[(100, 0.1), (200, 0.2)],
        None,
    );
    let (written, _) = plot_dir(&[root.as_path().into()], &png, None).unwrap();
    assert_eq!(
        written,
        vec![per_set_path(&png, "sequence"), per_set_path(&png, "safety")]
    );
    for path in &written {
        assert!(std::fs::metadata(path).unwrap().len() > 0);
    }

    assert!(plot_dir(&[root.as_path().into()], &tmp.path().join("fig.pdf"), None).is_err());
    assert!(plot_dir(&[root.as_path().into()], &png, Some("interleaving")).is_err());
}

#[test]
fn report_and_plot_commands_print_and_fail_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("runs");
    synthetic(&root);
    let root_s = root.to_str().unwrap();
    let out = lpopl(&["report", root_s]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.starts_with("| tasks | maps | algorithm |"));
    assert_eq!(stdout.lines().count(), 8);

    let fig = tmp.path().join("f.svg");
    let out = lpopl(&["plot", root_s, "-o", fig.to_str().unwrap()]);
    assert!(out.status.success());
    assert!(fig.exists());

    let out = lpopl(&["report", tmp.path().join("missing").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot read ") && err.contains("missing"),
        "{err}"
    );
    // The cause once (not in the message and again as the chain's next link).
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    let out = lpopl(&["plot", root_s, "-o", "f.jpg"]);
    assert_eq!(out.status.code(), Some(1));
    let out = lpopl(&["reproduce", "--quick", "--jobs", "0", "--out", root_s]);
    assert_eq!(out.status.code(), Some(2), "--jobs 0 is a usage error");
}

#[test]
fn quick_preset_runs_end_to_end_and_a_second_call_skips_everything() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("runs");
    let root_s = root.to_str().unwrap();
    let out = lpopl(&[
        "reproduce",
        "--quick",
        "--steps",
        "2000",
        "--jobs",
        "2",
        "--out",
        root_s,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summaries = lpopl::eval::report::load_runs(&root).unwrap();
    // 3 task sets × 4 algorithms × maps 0 and 5 × 1 seed, each with a summary.
    assert_eq!(summaries.runs.len(), 24);
    let out = lpopl(&["report", root_s]);
    assert!(out.status.success());
    assert!(String::from_utf8(out.stdout)
        .unwrap()
        .contains("| sequence | random (0–4) | lpopl |"));
    let png = dir.path().join("fig.png");
    assert!(lpopl(&[
        "plot",
        root_s,
        "-o",
        png.to_str().unwrap(),
        "--tasks",
        "sequence"
    ])
    .status
    .success());
    assert!(png.exists());
    let again = lpopl(&["reproduce", "--quick", "--steps", "2000", "--out", root_s]);
    assert!(String::from_utf8_lossy(&again.stderr).contains("24 were done already"));

    // Other settings over finished runs: refused before any run starts, naming the
    // differences; the runs are kept as they were.
    let curve = root.join("sequence/lpopl/map0/seed0/curve.csv");
    let before = std::fs::read(&curve).unwrap();
    let other = lpopl(&["reproduce", "--quick", "--steps", "3000", "--out", root_s]);
    let err = String::from_utf8_lossy(&other.stderr);
    assert_eq!(other.status.code(), Some(1), "{err}");
    assert!(err.contains("24 run folder(s)"), "{err}");
    assert!(
        err.contains("sequence/lpopl/map0/seed0: train.steps: 2000 → 3000"),
        "{err}"
    );
    assert!(!err.contains("runs done now"), "nothing ran: {err}");
    assert_eq!(std::fs::read(&curve).unwrap(), before);
}
