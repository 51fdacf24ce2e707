//! Settings as files: `train --config` of a run's own `config.toml` reproduces it,
//! `--set` and `--preset` layer over it, bad keys are named, and a finished run is
//! never overwritten by accident.

use std::fs;
use std::path::Path;

use crate::common::{lpopl, SMALL_MAP, TWO_TASKS};

fn text(out: &std::process::Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `lpopl train` with `args` and the small map and tasks in `dir`.
fn train(dir: &Path, args: &[&str]) -> std::process::Output {
    let map = dir.join("map.txt");
    let tasks = dir.join("tasks.ltl");
    fs::write(&map, SMALL_MAP).unwrap();
    fs::write(&tasks, TWO_TASKS).unwrap();
    let mut all = vec![
        "train".to_string(),
        "--quiet".into(),
        "--map".into(),
        map.to_string_lossy().into_owned(),
        "--tasks".into(),
        tasks.to_string_lossy().into_owned(),
    ];
    all.extend(args.iter().map(|s| s.to_string()));
    lpopl(&all)
}

fn read(dir: &Path, run: &str, file: &str) -> String {
    fs::read_to_string(dir.join(run).join(file)).unwrap()
}

#[test]
fn a_runs_own_config_reproduces_it_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = d.join("a");
    let b = d.join("b");
    let a_s = a.to_string_lossy().into_owned();
    let b_s = b.to_string_lossy().into_owned();
    // A short DQN run with a network set from the command line, and a tabular one.
    let dqn = [
        "--steps",
        "1500",
        "--test-every",
        "100",
        "--set",
        "dqn.learning_starts=200",
        "--set",
        "dqn.bank.hidden=[16, 16, 16]",
        "--preset",
        "public-code",
    ];
    let out = train(d, &[&dqn[..], &["--out", &a_s]].concat());
    assert!(out.status.success(), "{:?}", text(&out));
    let config = a.join("config.toml").to_string_lossy().into_owned();
    let out = lpopl(&["train", "--quiet", "--config", &config, "--out", &b_s]);
    assert!(out.status.success(), "{:?}", text(&out));
    assert_eq!(read(d, "a", "curve.csv"), read(d, "b", "curve.csv"));
    assert_eq!(read(d, "a", "config.toml"), read(d, "b", "config.toml"));
    let written = read(d, "a", "config.toml");
    for line in [
        "hidden = [16, 16, 16]",
        "init = \"truncated-normal\"",
        "init_bias = 0.1",
        "loss = \"sum\"",
        "feature_divisor = 1.0",
        "learning_starts = 200",
        "lr = 0.0001",
    ] {
        assert!(written.contains(line), "{line} not in\n{written}");
    }
}

#[test]
fn a_finished_run_is_not_overwritten_by_other_settings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = d.join("run").to_string_lossy().into_owned();
    let base = ["--learner", "tabular", "--out", &run];
    let out = train(d, &[&base[..], &["--steps", "2000"]].concat());
    assert!(out.status.success(), "{:?}", text(&out));
    let curve = read(d, "run", "curve.csv");

    // The same settings: done, nothing to do.
    let out = train(d, &[&base[..], &["--steps", "2000"]].concat());
    let (_, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("done already"), "{err}");

    // Other settings: refused, naming what differs, and the run is kept.
    let out = train(
        d,
        &[&base[..], &["--steps", "2500", "--seed", "4"]].concat(),
    );
    let (_, err) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("holds a finished run with other settings"),
        "{err}"
    );
    assert!(err.contains("train.steps: 2000 → 2500"), "{err}");
    assert!(err.contains("train.seed: 0 → 4"), "{err}");
    assert!(err.contains("--fresh"), "{err}");
    assert_eq!(read(d, "run", "curve.csv"), curve);

    // --fresh overwrites.
    let out = train(d, &[&base[..], &["--steps", "2500", "--fresh"]].concat());
    assert!(out.status.success(), "{:?}", text(&out));
    assert_ne!(read(d, "run", "curve.csv"), curve);
}

#[test]
fn bad_settings_name_the_key_and_where_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let file = d.join("settings.toml");
    fs::write(
        &file,
        "[train]\nsteps = 10\n\n[dqn.bank]\nlearning_rate = 1e-3\n",
    )
    .unwrap();
    let f = file.to_string_lossy().into_owned();
    let out = train(d, &["--config", &f]);
    let (_, err) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("settings.toml"), "{err}");
    assert!(
        err.contains("`dqn.bank.learning_rate`: unknown field"),
        "{err}"
    );
    assert!(err.contains("expected one of `hidden`, `lr`"), "{err}");

    let out = train(d, &["--set", "train.steps=lots"]);
    let (_, err) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--set train.steps=lots: `train.steps`: invalid type: string \"lots\", expected a non-negative integer"),
        "{err}"
    );
    let out = train(d, &["--set", "dqn.bank.lr=\"fast\""]);
    let (_, err) = text(&out);
    assert!(err.contains("expected a number"), "{err}");

    let out = train(d, &["--config", "/no/such/settings.toml"]);
    let (_, err) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot read /no/such/settings.toml"), "{err}");
    // The cause once, not once from the message and again from the chain.
    assert_eq!(err.matches("os error").count(), 1, "{err}");

    fs::write(&file, "dqn = 3\n").unwrap();
    let out = train(d, &["--config", &f]);
    let (_, err) = text(&out);
    assert!(
        err.contains("`dqn`: invalid type: integer `3`, expected a table"),
        "{err}"
    );

    let out = train(d, &["--set", "nokey"]);
    let (_, err) = text(&out);
    assert!(err.contains("expected KEY=VALUE"), "{err}");
}

#[test]
fn reproduce_hands_its_settings_to_every_run() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("net.toml");
    fs::write(&file, "[dqn.bank]\nhidden = [32]\n").unwrap();
    let f = file.to_string_lossy().into_owned();
    let root = dir.path().join("grid").to_string_lossy().into_owned();
    let out = lpopl(&[
        "reproduce",
        "--list",
        "--quick",
        "--out",
        &root,
        "--preset",
        "public-code",
        "--config",
        &f,
        "--set",
        "train.test_every=1000",
    ]);
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 3 * 4 * 2, "{stdout}");
    for line in lines {
        assert!(
            line.contains(&format!(
                "--preset public-code --config {f} --set train.test_every=1000"
            )),
            "{line}"
        );
    }
    // The settings are checked once, before any run.
    let out = lpopl(&[
        "reproduce",
        "--list",
        "--out",
        &root,
        "--set",
        "dqn.bank.lrr=1",
    ]);
    let (_, err) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("`dqn.bank.lrr`: unknown field"), "{err}");
}
