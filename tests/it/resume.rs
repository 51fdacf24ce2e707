//! Resumable runs: a run interrupted after a checkpoint (in process, or a killed
//! `lpopl train`) and started again ends with the files of an uninterrupted run;
//! a bad checkpoint means a fresh start.

use std::fs;
use std::path::Path;

use lpopl::algo::Algo;
use lpopl::experiment::train::{run, run_with, RunOptions};
use lpopl::learn::BankConfig;
use lpopl::run::{Learner, RunConfig, CHECKPOINT_FILE as CHECKPOINT};

use crate::common::{lpopl, SMALL_MAP, TWO_TASKS};

const TINY_MAP: &str = "XXXXXXX\nXA   aX\nX     X\nX   b X\nXXXXXXX\n";
const TINY_TASKS: &str = "F got_wood  # wood\nF (got_wood & F used_toolshed)  # plank\n";

fn config(dir: &Path, map: &str, tasks: &str, algo: Algo) -> RunConfig {
    let mut cfg = crate::common::config(dir, map, tasks, algo);
    cfg.train.seed = 3;
    cfg
}

fn tabular(dir: &Path, algo: Algo) -> RunConfig {
    let mut cfg = config(dir, SMALL_MAP, TWO_TASKS, algo);
    cfg.train.steps = 3_000;
    cfg.train.test_every = 50;
    // Not a multiple of the test period: checkpoints fall between tests and
    // inside episodes.
    cfg.train.checkpoint_every = 333;
    cfg.train.epsilon.steps = 1_000;
    cfg.train.curriculum.min_steps = 300;
    cfg
}

fn tiny_dqn(dir: &Path) -> RunConfig {
    let mut cfg = config(dir, TINY_MAP, TINY_TASKS, Algo::Lpopl);
    cfg.learner = Learner::Dqn;
    cfg.train.steps = 1_500;
    cfg.train.test_every = 100;
    cfg.train.checkpoint_every = 350;
    cfg.train.epsilon.steps = 500;
    cfg.train.curriculum.min_steps = 300;
    cfg.dqn.learning_starts = 200;
    cfg.dqn.target_every = 50;
    cfg.dqn.replay = 2_000;
    cfg.dqn.bank = BankConfig {
        hidden: vec![16, 16],
        lr: 1e-3,
        ..BankConfig::default()
    };
    cfg
}

fn summary(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let m = v.as_object_mut().unwrap();
    // The wall time counts every process of the run, resumed or not.
    let time = |k: &str| m[k].as_f64().unwrap();
    let train_seconds = time("steps") / time("steps_per_second");
    assert!(
        time("seconds") >= train_seconds + time("test_seconds") - 1e-9,
        "wall time {} < train {train_seconds} + test {}",
        time("seconds"),
        time("test_seconds")
    );
    for timing in ["seconds", "test_seconds", "steps_per_second"] {
        assert!(m.remove(timing).is_some(), "{timing}");
    }
    v
}

fn same_files(a: &Path, b: &Path) {
    assert_eq!(
        fs::read(a.join("curve.csv")).unwrap(),
        fs::read(b.join("curve.csv")).unwrap(),
        "curve.csv"
    );
    assert_eq!(
        fs::read(a.join("config.toml")).unwrap(),
        fs::read(b.join("config.toml")).unwrap(),
        "config.toml"
    );
    assert_eq!(summary(a), summary(b), "summary.json");
    assert!(
        !b.join(CHECKPOINT).exists(),
        "the checkpoint outlives the run"
    );
}

/// Runs `cfg` into `b`, killed right after the checkpoints at or after each of
/// `stops`, then to the end; each interrupted run leaves a stray curve row behind
/// (as if killed after writing it) that the resume must cut.
fn interrupted(cfg: &RunConfig, b: &Path, stops: &[u64]) {
    let mut resumed_after = None;
    for &stop in stops {
        let mut c = cfg.clone();
        c.train.stop_after = Some(stop);
        let mut first = None;
        let err = run(&c, b, |p| {
            first.get_or_insert(p.step);
        })
        .unwrap_err();
        if let Some(prev) = resumed_after {
            assert!(first.unwrap() > prev, "did not resume after step {prev}");
        }
        resumed_after = Some(stop);
        assert!(err.to_string().contains("stopped after"), "{err}");
        assert!(b.join(CHECKPOINT).exists());
        assert!(!b.join("summary.json").exists());
        let mut curve = fs::read_to_string(b.join("curve.csv")).unwrap();
        curve.push_str("999999,0.5,0.5,0.5\n");
        fs::write(b.join("curve.csv"), curve).unwrap();
    }
    let mut first = None;
    run(cfg, b, |p| {
        first.get_or_insert(p.step);
    })
    .unwrap();
    assert!(first.unwrap() > *stops.last().unwrap(), "did not resume");
}

/// Runs `cfg` into `b` and asserts that it started from step 0.
fn fresh_run(cfg: &RunConfig, b: &Path) {
    let mut first = None;
    run_with(cfg, b, RunOptions::default(), |p| {
        first.get_or_insert(p.step);
    })
    .unwrap();
    assert_eq!(first, Some(cfg.train.test_every), "did not start afresh");
}

#[test]
fn tabular_lpopl_and_hrl_l_resume_to_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    for algo in [Algo::Lpopl, Algo::HrlL] {
        let cfg = tabular(dir.path(), algo);
        let a = dir.path().join(format!("{}-a", algo.name()));
        let b = dir.path().join(format!("{}-b", algo.name()));
        run(&cfg, &a, |_| {}).unwrap();
        assert!(!a.join(CHECKPOINT).exists());
        interrupted(&cfg, &b, &[700, 1_500, 2_400]);
        same_files(&a, &b);
    }
}

#[test]
fn dqn_lpopl_and_dqn_l_resume_to_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    for algo in [Algo::Lpopl, Algo::DqnL] {
        let mut cfg = tiny_dqn(dir.path());
        cfg.algo = algo;
        let a = dir.path().join(format!("{}-a", algo.name()));
        let b = dir.path().join(format!("{}-b", algo.name()));
        run(&cfg, &a, |_| {}).unwrap();
        // Both checkpoints fall after learning starts (Adam state, replay in use).
        interrupted(&cfg, &b, &[300, 1_000]);
        same_files(&a, &b);
    }
}

#[test]
fn a_bad_checkpoint_means_a_fresh_start() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tabular(dir.path(), Algo::Lpopl);
    let a = dir.path().join("a");
    run(&cfg, &a, |_| {}).unwrap();
    let stopped = |b: &Path| {
        let mut c = cfg.clone();
        c.train.stop_after = Some(1_000);
        run(&c, b, |_| {}).unwrap_err();
        fs::read(b.join(CHECKPOINT)).unwrap()
    };
    type Damage = fn(&mut Vec<u8>);
    let damages: [(&str, Damage); 4] = [
        ("truncated", |b| b.truncate(b.len() / 2)),
        ("flipped", |b| {
            let i = b.len() - 5;
            b[i] ^= 0x40;
        }),
        ("empty", |b| b.clear()),
        ("garbage", |b| *b = vec![7; 100]),
    ];
    for (name, damage) in damages {
        let b = dir.path().join(name);
        let mut bytes = stopped(&b);
        damage(&mut bytes);
        fs::write(b.join(CHECKPOINT), bytes).unwrap();
        fresh_run(&cfg, &b);
        same_files(&a, &b);
    }
    // A leftover temporary file is ignored.
    let b = dir.path().join("tmp");
    stopped(&b);
    fs::write(b.join("checkpoint.bin.tmp"), b"half").unwrap();
    let mut first = None;
    run(&cfg, &b, |p| {
        first.get_or_insert(p.step);
    })
    .unwrap();
    assert!(first.unwrap() > 1_000, "did not resume");
    same_files(&a, &b);
}

#[test]
fn another_configuration_is_refused_and_fresh_ignores_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tabular(dir.path(), Algo::Lpopl);
    let a = dir.path().join("a");
    run(&cfg, &a, |_| {}).unwrap();
    // An unfinished run of seed 4 in the folder: the seed-3 run refuses to
    // overwrite it, naming the difference, and starts afresh with `fresh`.
    let b = dir.path().join("b");
    let mut other = cfg.clone();
    other.train.seed = 4;
    other.train.stop_after = Some(1_000);
    run(&other, &b, |_| {}).unwrap_err();
    let e = run(&cfg, &b, |_| {}).unwrap_err().to_string();
    assert!(
        e.contains("holds an unfinished run with other settings"),
        "{e}"
    );
    assert!(e.contains("train.seed: 4 → 3"), "{e}");
    assert!(
        b.join(CHECKPOINT).exists(),
        "the refused run touched the checkpoint"
    );
    let fresh = RunOptions {
        fresh: true,
        ..RunOptions::default()
    };
    let mut first = None;
    run_with(&cfg, &b, fresh, |p| {
        first.get_or_insert(p.step);
    })
    .unwrap();
    assert_eq!(first, Some(cfg.train.test_every), "did not start afresh");
    same_files(&a, &b);
    // `fresh` ignores a good checkpoint (and the result is the same).
    let c = dir.path().join("c");
    let mut stop = cfg.clone();
    stop.train.stop_after = Some(1_000);
    run(&stop, &c, |_| {}).unwrap_err();
    let mut first = None;
    run_with(
        &cfg,
        &c,
        RunOptions {
            fresh: true,
            ..RunOptions::default()
        },
        |p| {
            first.get_or_insert(p.step);
        },
    )
    .unwrap();
    assert_eq!(
        first,
        Some(cfg.train.test_every),
        "fresh did not start afresh"
    );
    same_files(&a, &c);
}

/// The size and cost of one checkpoint of a DQN sequence run (K = 27) and a
/// tabular safety run on map 0 (`cargo test --release --test it checkpoint_cost --
/// --ignored --nocapture`).
#[test]
#[ignore]
fn checkpoint_cost() {
    use lpopl::algo::{self, Hooks, TestPoint};
    use lpopl::experiment::agents::{dqn_agent, tabular_agent};
    use lpopl::experiment::world::{setup, Craft};
    use std::io::Write;
    use std::time::Instant;

    struct Timer {
        tested: Instant,
        file: std::path::PathBuf,
        report: Option<(usize, f64, f64)>,
    }
    impl Hooks for Timer {
        fn on_test(&mut self, _: &TestPoint) -> anyhow::Result<()> {
            self.tested = Instant::now();
            Ok(())
        }
        fn on_checkpoint(&mut self, _: u64, state: &[u8]) -> anyhow::Result<()> {
            let serialise = self.tested.elapsed().as_secs_f64();
            let t = Instant::now();
            let mut f = fs::File::create(&self.file)?;
            f.write_all(state)?;
            f.sync_all()?;
            self.report = Some((state.len(), serialise, t.elapsed().as_secs_f64()));
            Ok(())
        }
    }
    let dir = tempfile::tempdir().unwrap();
    for (tasks, learner, at) in [
        ("sequence", Learner::Dqn, 2_000),
        ("safety", Learner::Tabular, 10_000),
    ] {
        let mut cfg = RunConfig {
            tasks: tasks.into(),
            learner,
            ..RunConfig::default()
        };
        cfg.train.checkpoint_every = at;
        cfg.train.test_every = at;
        cfg.train.stop_after = Some(at);
        let mut su = setup(&cfg).unwrap();
        let mut agent = match learner {
            Learner::Dqn => dqn_agent(&Craft, &cfg, &mut su).unwrap(),
            Learner::Tabular => tabular_agent(&Craft, &cfg, &mut su).unwrap(),
            Learner::Sac | Learner::SharedDqn => unreachable!("not in this list"),
        };
        let mut timer = Timer {
            tested: Instant::now(),
            file: dir.path().join("ck"),
            report: None,
        };
        let r = algo::train_with(
            &su.problem,
            agent.as_mut(),
            &cfg.train,
            su.p_succ,
            None,
            &mut timer,
        );
        assert!(r.is_err());
        let (bytes, ser, write) = timer.report.unwrap();
        println!(
            "{tasks} {}: K = {}, checkpoint {:.2} MB, serialise {:.1} ms, write+sync {:.1} ms",
            learner.as_str(),
            agent.num_members(),
            bytes as f64 / 1e6,
            ser * 1e3,
            write * 1e3
        );
    }
}

#[test]
fn a_run_folder_in_use_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tabular(dir.path(), Algo::Lpopl);
    let out = dir.path().join("run");
    fs::create_dir_all(&out).unwrap();
    let held = fs::File::create(out.join(lpopl::run::LOCK_FILE)).unwrap();
    held.lock().unwrap();
    let err = run(&cfg, &out, |_| {}).unwrap_err();
    assert!(format!("{err:#}").contains("is in use"), "{err:#}");
    assert!(!out.join("curve.csv").exists());
    drop(held);
    run(&cfg, &out, |_| {}).unwrap();
    assert!(out.join("summary.json").exists());
}

/// Starts `lpopl train` with `args` and SIGKILLs it once its checkpoint file
/// differs from `prev` (it has moved past the previous kill); returns the new
/// checkpoint's bytes.
fn kill_after_a_new_checkpoint(args: &[String], out: &Path, prev: &[u8]) -> Vec<u8> {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_lpopl"))
        .args(args)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let ckpt = out.join(CHECKPOINT);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let bytes = loop {
        match fs::read(&ckpt) {
            Ok(b) if b != prev => break b,
            _ if std::time::Instant::now() > deadline => panic!("no new checkpoint"),
            _ => std::thread::sleep(std::time::Duration::from_millis(5)),
        }
    };
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !out.join("summary.json").exists(),
        "the run ended before it was killed: make it longer"
    );
    bytes
}

/// The real thing, through the command line: a run killed (SIGKILL, at whatever
/// point it has reached) twice and started again ends with the files of a run
/// never interrupted.
#[test]
fn a_killed_train_process_resumes_to_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let args = |out: &Path| -> Vec<String> {
        "train --learner tabular --map 0 --seed 4 --steps 2000000 --test-every 1000 \
         --checkpoint-every 20000 --quiet --out"
            .split_whitespace()
            .map(String::from)
            .chain([out.display().to_string()])
            .collect()
    };
    let train = |out: &Path| {
        let o = lpopl(&args(out));
        assert!(o.status.success());
        String::from_utf8(o.stderr).unwrap()
    };
    train(&a);
    let args_b = args(&b);
    let first = kill_after_a_new_checkpoint(&args_b, &b, &[]);
    kill_after_a_new_checkpoint(&args_b, &b, &first);
    let log = train(&b);
    assert!(
        log.contains("resuming from the checkpoint at step"),
        "{log}"
    );
    same_files(&a, &b);
}
