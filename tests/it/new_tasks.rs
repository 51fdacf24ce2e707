//! New tasks for a trained agent: zero-shot evaluation of the tasks whose
//! sub-tasks it has learned, warm starts from a saved agent, and tasks that arrive
//! during a run (resumed bit for bit after a stop).

use std::fs;
use std::path::{Path, PathBuf};

use lpopl::algo::{Algo, Arrival, Tasks};
use lpopl::experiment::train::{run, run_with, RunOptions};
use lpopl::experiment::transfer::zero_shot;
use lpopl::learn::BankConfig;
use lpopl::run::{Learner, RunConfig, CHECKPOINT_FILE};

use crate::common::{lpopl, SMALL_MAP, TWO_TASKS};

const TINY_MAP: &str = "XXXXXXX\nXA   aX\nX     X\nX   b X\nXXXXXXX\n";
const TINY_TASKS: &str = "F got_wood  # wood\nF (got_wood & F used_toolshed)  # plank\n";

fn tabular(dir: &Path, tasks: &str) -> RunConfig {
    let mut cfg = crate::common::config(dir, SMALL_MAP, tasks, Algo::Lpopl);
    cfg.train.seed = 5;
    cfg.train.steps = 10_000;
    cfg.train.test_every = 100;
    cfg.train.epsilon.steps = 1_000;
    cfg.train.curriculum.min_steps = 300;
    cfg
}

fn tiny_dqn(dir: &Path, tasks: &str) -> RunConfig {
    let mut cfg = crate::common::config(dir, TINY_MAP, tasks, Algo::Lpopl);
    cfg.learner = Learner::Dqn;
    cfg.train.seed = 7;
    cfg.train.steps = 4_000;
    cfg.train.test_every = 500;
    cfg.train.epsilon.steps = 1_000;
    cfg.train.curriculum.min_steps = 500;
    cfg.dqn.learning_starts = 200;
    cfg.dqn.bank = BankConfig {
        hidden: vec![32, 32],
        lr: 1e-3,
        ..BankConfig::default()
    };
    cfg
}

/// Trains `cfg` into `dir/name` with the agent saved; it must converge.
fn trained(cfg: &RunConfig, dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    let opts = RunOptions {
        save: true,
        ..RunOptions::default()
    };
    let s = run_with(cfg, &out, opts, |_| {}).unwrap();
    assert_eq!(
        s.final_score, 1.0,
        "the agent to start from did not converge"
    );
    out
}

/// A folder of its own for the files of the run to start from.
fn sub(dir: &Path) -> PathBuf {
    let d = dir.join("old");
    fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// The curve's rows as (step, cells).
fn rows(dir: &Path) -> (String, Vec<(u64, Vec<String>)>) {
    let text = fs::read_to_string(dir.join("curve.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| {
            let mut f = l.split(',').map(str::to_string);
            let step = f.next().unwrap().parse().unwrap();
            (step, f.collect())
        })
        .collect();
    (header, rows)
}

#[test]
fn zero_shot_scores_covered_tasks_and_names_what_the_others_miss() {
    let dir = tempfile::tempdir().unwrap();
    let agent = trained(&tabular(dir.path(), TWO_TASKS), dir.path(), "ab-ba");
    // The agent knows F(a & F b), F(b & F a), F a and F b.
    let cases: &[(&str, Option<&[&str]>)] = &[
        ("F got_wood", None),
        ("F used_toolshed", None),
        // Its own task, written otherwise: `F b` is implied.
        ("F (got_wood & F used_toolshed) & F used_toolshed", None),
        // A task of its own two: after the first tree, `F (a & F b)` remains.
        ("F (got_wood & F (got_wood & F used_toolshed))", None),
        // Three steps: the first is new, the rest known.
        (
            "F (got_wood & F (used_toolshed & F got_wood))",
            Some(&["F (got_wood & F (used_toolshed & F got_wood))"]),
        ),
        // Both in any order: new; once one side is done the other `F` remains,
        // which is known.
        (
            "F got_wood & F used_toolshed",
            Some(&["F used_toolshed & F got_wood"]),
        ),
    ];
    let text: String = cases.iter().map(|(f, _)| format!("{f}\n")).collect();
    let tasks = write(dir.path(), "new.ltl", &text);
    let z = zero_shot(&agent, &tasks, None).unwrap();
    for ((formula, missing), t) in cases.iter().zip(&z.tasks) {
        assert_eq!(&t.formula, formula);
        match missing {
            None => {
                assert!(t.covered, "{formula}: missing {:?}", t.missing);
                assert_eq!(t.score, Some(1.0), "{formula}");
            }
            Some(m) => {
                assert!(!t.covered, "{formula}");
                let got: Vec<&str> = t.missing.iter().map(String::as_str).collect();
                assert_eq!(&got, m, "{formula}");
                assert_eq!(t.score, None, "{formula}: an uncovered task is not run");
                assert_eq!(t.steps, None, "{formula}");
            }
        }
    }
    assert_eq!(z.covered, 4);
    assert_eq!(z.mean_score, Some(1.0));

    // The command line's JSON has the documented shape.
    let out = lpopl(&[
        "eval",
        "--load",
        agent.to_str().unwrap(),
        "--tasks",
        &tasks,
        "--compose",
        "off",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["covered"], 4);
    assert_eq!(v["mean_score"], 1.0);
    let t = &v["tasks"][4];
    assert_eq!(t["covered"], false);
    assert!(t["score"].is_null());
    assert_eq!(
        t["missing"][0],
        "F (got_wood & F (used_toolshed & F got_wood))"
    );
    assert_eq!(t.as_object().unwrap().len(), 4, "{t}");
    let out = lpopl(&[
        "eval",
        "--load",
        agent.to_str().unwrap(),
        "--tasks",
        &tasks,
        "--compose",
        "off",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("covered 4 of 6 tasks; mean normalised reward of the covered: 1.000"),
        "{text}"
    );
}

#[test]
fn zero_shot_and_warm_start_need_lpopl() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = tabular(dir.path(), TWO_TASKS);
    cfg.algo = Algo::HrlL;
    cfg.train.steps = 500;
    let out = dir.path().join("hrl");
    let opts = RunOptions {
        save: true,
        ..RunOptions::default()
    };
    run_with(&cfg, &out, opts, |_| {}).unwrap();
    let e = zero_shot(&out, &cfg.tasks.to_string(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("needs LPOPL"), "{e}");
    let mut warm = tabular(dir.path(), TWO_TASKS);
    warm.init_from = Some(out.to_string_lossy().into_owned());
    let e = format!(
        "{:#}",
        run(&warm, &dir.path().join("w"), |_| {}).unwrap_err()
    );
    assert!(e.contains("needs an LPOPL agent"), "{e}");
}

/// A warm start on `new_tasks` from `agent`, against a cold start: the first
/// test's scores of both, per task.
fn warm_and_cold(cfg: &RunConfig, agent: &Path, dir: &Path) -> (Vec<f64>, Vec<f64>) {
    let mut warm = cfg.clone();
    warm.init_from = Some(agent.to_string_lossy().into_owned());
    let mut firsts = Vec::new();
    for (name, c) in [("warm", &warm), ("cold", cfg)] {
        let mut first = None;
        run(c, &dir.join(name), |p| {
            first.get_or_insert(p.rewards.clone());
        })
        .unwrap();
        firsts.push(first.unwrap());
    }
    let cold = firsts.pop().unwrap();
    (firsts.pop().unwrap(), cold)
}

#[test]
fn a_warm_start_keeps_the_old_subtasks_values() {
    let dir = tempfile::tempdir().unwrap();
    let agent = trained(&tabular(&sub(dir.path()), TWO_TASKS), dir.path(), "ab-ba");
    let new = "F (got_wood & F used_toolshed)  # ab\n\
               F (got_wood & F (used_toolshed & F got_wood))  # aba\n";
    let mut cfg = tabular(dir.path(), new);
    cfg.tasks = write(dir.path(), "aba.ltl", new).into();
    cfg.train.test_every = 10;
    cfg.train.steps = 3_000;
    let (warm, cold) = warm_and_cold(&cfg, &agent, dir.path());
    assert_eq!(warm[0], 1.0, "the old task is solved at the first test");
    assert!(cold[0] < 1.0, "a cold start solves it at once: {cold:?}");
    // The run folder says where it started; the same command finds the run done.
    let written = fs::read_to_string(dir.path().join("warm/config.toml")).unwrap();
    assert!(
        written.contains(&format!("init_from = \"{}\"", agent.display())),
        "{written}"
    );
    let mut warm = cfg.clone();
    warm.init_from = Some(agent.to_string_lossy().into_owned());
    let again = run(&warm, &dir.path().join("warm"), |_| panic!("ran again")).unwrap();
    assert_eq!(again.final_score, 1.0);
    // A cold start into the warm run's folder is another run: refused.
    let e = format!(
        "{:#}",
        run(&cfg, &dir.path().join("warm"), |_| {}).unwrap_err()
    );
    assert!(e.contains("init_from"), "{e}");
}

#[test]
fn a_dqn_warm_start_keeps_the_old_networks() {
    let dir = tempfile::tempdir().unwrap();
    let agent = trained(&tiny_dqn(&sub(dir.path()), TINY_TASKS), dir.path(), "tiny");
    let new = "F (got_wood & F used_toolshed)  # plank\n\
               F (used_toolshed & F got_wood)  # ba\n";
    let mut cfg = tiny_dqn(dir.path(), new);
    cfg.tasks = write(dir.path(), "ba.ltl", new).into();
    cfg.train.test_every = 10;
    cfg.train.steps = 200;
    let (warm, cold) = warm_and_cold(&cfg, &agent, dir.path());
    assert_eq!(warm[0], 1.0, "the old task is solved at the first test");
    assert!(cold[0] < 1.0, "{cold:?}");
}

/// Runs `cfg` into `b` stopped after the first checkpoint at or after `stop`,
/// then again to the end.
fn stopped_and_resumed(cfg: &RunConfig, b: &Path, stop: u64) {
    let mut c = cfg.clone();
    c.train.stop_after = Some(stop);
    let err = run(&c, b, |_| {}).unwrap_err();
    assert!(err.to_string().contains("stopped after"), "{err}");
    assert!(b.join(CHECKPOINT_FILE).exists());
    let mut first = None;
    run(cfg, b, |p| {
        first.get_or_insert(p.step);
    })
    .unwrap();
    assert!(first.unwrap() > stop, "did not resume");
}

fn same_files(a: &Path, b: &Path) {
    for f in ["curve.csv", "config.toml"] {
        assert_eq!(
            fs::read(a.join(f)).unwrap(),
            fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let summary = |d: &Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
        for k in ["seconds", "test_seconds", "steps_per_second"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    assert_eq!(summary(a), summary(b), "summary.json");
}

#[test]
fn arriving_tasks_get_columns_from_their_step_and_resume_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let arrivals = |steps: [u64; 2]| {
        vec![
            Arrival {
                step: steps[0],
                tasks: Tasks::Formulas(vec![
                    "F (got_wood & F (used_toolshed & F got_wood))  # aba".into(),
                ]),
            },
            Arrival {
                step: steps[1],
                tasks: Tasks::Set(write(dir.path(), "late.ltl", "F used_toolshed  # b\n")),
            },
        ]
    };
    let mut tab = tabular(dir.path(), TWO_TASKS);
    tab.train.steps = 3_000;
    tab.train.test_every = 50;
    tab.train.checkpoint_every = 333;
    tab.train.arrivals = arrivals([1_000, 2_000]);
    let mut dqn = tiny_dqn(dir.path(), TINY_TASKS);
    dqn.train.steps = 1_500;
    dqn.train.test_every = 100;
    dqn.train.checkpoint_every = 350;
    dqn.dqn.replay = 2_000;
    dqn.dqn.bank.hidden = vec![16, 16];
    dqn.train.arrivals = arrivals([500, 1_000]);
    for (name, cfg, stop) in [("tabular", &tab, 1_300), ("dqn", &dqn, 600)] {
        let a = dir.path().join(format!("{name}-a"));
        let b = dir.path().join(format!("{name}-b"));
        let s = run(cfg, &a, |_| {}).unwrap();
        assert_eq!(s.optimal_steps.len(), 4, "{name}");
        let (header, rows) = rows(&a);
        assert!(header.ends_with(",aba,b,mean"), "{name}: {header}");
        let [first, second] = [cfg.train.arrivals[0].step, cfg.train.arrivals[1].step];
        for (step, cells) in &rows {
            let present = if *step > second {
                4
            } else if *step > first {
                3
            } else {
                2
            };
            assert_eq!(cells.len(), 5, "{name}: four tasks and the mean");
            for (i, c) in cells[..4].iter().enumerate() {
                assert_eq!(c.is_empty(), i >= present, "{name}: step {step}: {cells:?}");
            }
        }
        // The written configuration holds the arrivals and reads back to the run's.
        let written = fs::read_to_string(a.join("config.toml")).unwrap();
        assert!(written.contains("[[train.arrivals]]"), "{written}");
        let back = lpopl::run::Settings::from_file(&a.join("config.toml"))
            .resolve()
            .unwrap();
        assert_eq!(back.train.arrivals, cfg.train.arrivals, "{name}");
        // Stopped past the first arrival, then resumed: the same files.
        stopped_and_resumed(cfg, &b, stop);
        same_files(&a, &b);
        // The report reads the empty cells.
        let curve = lpopl::eval::report::Curve::parse(
            &fs::read_to_string(a.join("curve.csv")).unwrap(),
            &a.join("curve.csv"),
        )
        .unwrap();
        assert_eq!(curve.steps.len(), rows.len());
    }
}
