//! Zero-shot composition through the command line: a task that needs learned
//! sub-tasks in an order never trained is planned for and solved optimally, and
//! `--compose off` keeps the coverage-only output.

use std::fs;

use lpopl::algo::Algo;
use lpopl::experiment::train::{run_with, RunOptions};

use crate::common::{self, lpopl};

/// A room with one tree, one toolshed and one workbench.
const MAP: &str = "\
XXXXXXXX
X a    X
X   A  X
Xc    bX
XXXXXXXX
";

/// Learns F (a & F b), F b and F c.
const TASKS: &str = "F (got_wood & F used_toolshed)  # ab\nF used_workbench  # c\n";

/// New orders of what it learned: b then c, c then the sequence a-b, and both of
/// c and b in any order.
const NEW: &str = "\
F (used_toolshed & F used_workbench)
F (used_workbench & F (got_wood & F used_toolshed))
F used_workbench & F used_toolshed
";

fn trained(dir: &std::path::Path) -> std::path::PathBuf {
    let mut cfg = common::config(dir, MAP, TASKS, Algo::Lpopl);
    cfg.train.seed = 3;
    cfg.train.steps = 10_000;
    cfg.train.epsilon.steps = 1_000;
    cfg.train.curriculum.min_steps = 300;
    let out = dir.join("run");
    let opts = RunOptions {
        save: true,
        ..RunOptions::default()
    };
    let s = run_with(&cfg, &out, opts, |_| {}).unwrap();
    assert_eq!(s.final_score, 1.0, "the agent did not converge");
    out
}

fn eval(args: &[&str]) -> String {
    let out = lpopl(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn learned_sub_tasks_in_a_new_order_are_composed_optimally() {
    let dir = tempfile::tempdir().unwrap();
    let agent = trained(dir.path());
    let tasks = dir.path().join("new.ltl");
    fs::write(&tasks, NEW).unwrap();
    let (a, t) = (agent.to_str().unwrap(), tasks.to_str().unwrap());
    let v: serde_json::Value =
        serde_json::from_str(&eval(&["eval", "--load", a, "--tasks", t, "--json"])).unwrap();
    for task in v["tasks"].as_array().unwrap() {
        assert_eq!(task["plan"], "composed", "{task}");
        assert_eq!(task["outcome"], "satisfied", "{task}");
        assert_eq!(task["steps"], task["optimal_steps"], "{task}");
        assert_eq!(task["score"], 1.0, "{task}");
        let planned = task["planned_score"].as_f64().unwrap();
        assert!((planned - 1.0).abs() < 1e-9, "{task}");
    }
    assert_eq!(v["satisfied"], 3);
    assert_eq!(v["falsified"], 0);
    assert_eq!(v["no_plan"], 0);
    // Without composition none of them is covered, and none is run.
    let off = eval(&["eval", "--load", a, "--tasks", t, "--compose", "off"]);
    assert!(
        off.contains("covered 0 of 3 tasks; mean normalised reward of the covered: —"),
        "{off}"
    );
    let v: serde_json::Value = serde_json::from_str(&eval(&[
        "eval",
        "--load",
        a,
        "--tasks",
        t,
        "--compose",
        "off",
        "--json",
    ]))
    .unwrap();
    assert_eq!(v["covered"], 0);
    assert_eq!(v["tasks"][0].as_object().unwrap().len(), 4);
}

#[test]
fn a_task_that_cannot_be_satisfied_has_no_plan_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let agent = trained(dir.path());
    let tasks = dir.path().join("new.ltl");
    // Grass is not on the map: no option ever sees it.
    fs::write(&tasks, "F (used_workbench & F got_grass)\n").unwrap();
    let (a, t) = (agent.to_str().unwrap(), tasks.to_str().unwrap());
    let v: serde_json::Value =
        serde_json::from_str(&eval(&["eval", "--load", a, "--tasks", t, "--json"])).unwrap();
    let task = &v["tasks"][0];
    assert_eq!(task["plan"], "none", "{task}");
    assert_eq!(task["outcome"], "no-plan", "{task}");
    assert!(!task["missing"].as_array().unwrap().is_empty(), "{task}");
    assert_eq!(v["no_plan"], 1);
    let e = lpopl(&[
        "eval",
        "--load",
        a,
        "--tasks",
        t,
        "--compose",
        "off",
        "--slip",
        "0.1",
    ]);
    assert_eq!(e.status.code(), Some(1));
}
