//! LTLf end to end: `ltl check --semantics ltlf`, the errors of each semantics,
//! the LTLf safety set's optimal values, and runs of the paper's sets under LTLf,
//! which must be the co-safe runs bit for bit.

use std::fs;

use crate::common::lpopl;
use lpopl::env::craft::{vocab, CraftConfig, CraftMap, CraftWorld};
use lpopl::eval::optimal::task_optima;
use lpopl::ltl::{Label, Semantics, TaskSet};

fn stdout(args: &[&str]) -> String {
    let out = lpopl(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn fails(args: &[&str]) -> String {
    let out = lpopl(args);
    assert_eq!(out.status.code(), Some(1), "{args:?}");
    String::from_utf8(out.stderr).unwrap()
}

fn check(formula: &str, trace: &str) -> (String, Option<u64>) {
    let text = stdout(&[
        "ltl",
        "check",
        "--semantics",
        "ltlf",
        formula,
        "--trace",
        trace,
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    (
        v["status"].as_str().unwrap().to_string(),
        v["step"].as_u64(),
    )
}

#[test]
fn ltl_check_under_ltlf_gives_the_status_and_the_step() {
    let trace = "a;b,c;;a";
    let cases: &[(&str, &str, Option<u64>)] = &[
        ("F (a & X b)", "satisfied", Some(2)),
        ("G !d & F c", "satisfied", Some(2)),
        ("G !c & F d", "falsified", Some(2)),
        ("a & X (b & X X a)", "satisfied", Some(4)),
        ("F (c & WX false)", "satisfied", Some(2)),
        ("F (d & WX false)", "pending", None),
        ("X X X X true", "pending", None),
        ("G (b -> X d)", "satisfied", Some(1)),
        ("a U (b & X !b)", "satisfied", Some(3)),
        ("G (a -> X b)", "satisfied", Some(2)),
        ("G (a -> WX b)", "satisfied", Some(1)),
        ("!a R b", "falsified", Some(1)),
        ("X[!] (b M c)", "satisfied", Some(2)),
        ("F (a & X true)", "satisfied", Some(2)),
    ];
    for &(f, status, step) in cases {
        assert_eq!(check(f, trace), (status.to_string(), step), "{f}");
    }
    // Co-safe, F (a & X true) is F a: satisfied on the first step.
    let text = stdout(&["ltl", "check", "F (a & X true)", "--trace", trace, "--json"]);
    assert!(
        text.contains("\"status\":\"satisfied\",\"step\":1"),
        "{text}"
    );
}

#[test]
fn each_semantics_refuses_what_it_cannot_read() {
    let e = fails(&["ltl", "parse", "F a & G b"]);
    assert!(e.contains("or use --semantics ltlf"), "{e}");
    let e = fails(&["ltl", "parse", "F (a & WX b)"]);
    assert!(e.contains("`WX b` uses WX (weak next)"), "{e}");
    assert!(e.contains("\n  F (a & WX b)\n         ^^^^\n"), "{e}");
    let e = fails(&["ltl", "parse", "--semantics", "ltlf", "G a & F !a"]);
    assert!(
        e.starts_with("error: formula is unsatisfiable: no finite trace satisfies it"),
        "{e}"
    );
    assert_eq!(
        stdout(&["ltl", "parse", "--semantics", "ltlf", "!(a W b)"]),
        "!b U (!a & !b)\n"
    );
}

#[test]
fn the_ltlf_safety_set_has_the_optimal_values_of_the_cosafe_one_on_every_map() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tasks/safety-ltlf.ltl");
    for m in 0..10 {
        let mut co = TaskSet::load("safety", Some(&vocab())).unwrap();
        let mut lf = TaskSet::load_with(path, Some(&vocab()), Semantics::Ltlf).unwrap();
        let mask = Label(
            co.formulas()
                .iter()
                .fold(0, |a, &f| a | co.store.props(f).0),
        );
        let map = CraftMap::load(&m.to_string()).unwrap();
        let world = CraftWorld::new(map, CraftConfig::for_tasks(mask)).unwrap();
        let optima = |set: &mut TaskSet| {
            let fs = set.formulas();
            task_optima(&world, &mut set.store, &set.vocab, &fs, 0.9, false)
                .unwrap()
                .into_iter()
                .map(|o| (o.steps, o.value.to_bits()))
                .collect::<Vec<_>>()
        };
        let (a, b) = (optima(&mut co), optima(&mut lf));
        assert_eq!(a, b, "map {m}");
        assert!(a.iter().all(|(s, _)| s.is_some()), "map {m}");
    }
}

/// `curve.csv` and the written semantics of a short run of `args`, with and
/// without `--semantics ltlf`.
fn both_runs(args: &[&str]) -> (String, String) {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut all = vec!["train", "--quiet", "--out", out.to_str().unwrap()];
        all.extend_from_slice(args);
        all.extend_from_slice(extra);
        stdout(&all);
        let config = fs::read_to_string(out.join("config.toml")).unwrap();
        let want = if extra.is_empty() { "cosafe" } else { "ltlf" };
        assert!(
            config.contains(&format!("semantics = \"{want}\"")),
            "{config}"
        );
        fs::read_to_string(out.join("curve.csv")).unwrap()
    };
    (run("co", &[]), run("lf", &["--semantics", "ltlf"]))
}

#[test]
fn the_paper_sets_learn_bit_for_bit_alike_under_ltlf_tabular() {
    for tasks in ["sequence", "safety"] {
        let (co, lf) = both_runs(&[
            "--learner",
            "tabular",
            "--tasks",
            tasks,
            "--map",
            "3",
            "--steps",
            "20000",
            "--test-every",
            "1000",
            "--q-init",
            "1",
        ]);
        assert!(co.lines().count() > 10, "{co}");
        assert_eq!(co, lf, "{tasks}");
    }
}

#[test]
fn the_paper_sets_learn_bit_for_bit_alike_under_ltlf_dqn() {
    let (co, lf) = both_runs(&[
        "--tasks",
        "interleaving",
        "--map",
        "1",
        "--steps",
        "1500",
        "--test-every",
        "250",
        "--threads",
        "1",
        "--set",
        "dqn.learning_starts=200",
        "--set",
        "dqn.bank.hidden=[16, 16, 16]",
    ]);
    assert!(co.lines().count() > 3, "{co}");
    assert_eq!(co, lf);
}

#[test]
fn ltlf_runs_warm_start_and_evaluate_zero_shot() {
    // Regression: a warm start read the saved LTLf sub-tasks as co-safe and refused
    // their `G`.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tasks = d.join("t.ltl");
    fs::write(
        &tasks,
        "F (got_wood & F used_toolshed) & G !used_factory\nF got_iron & G !used_factory\n",
    )
    .unwrap();
    let new = d.join("z.ltl");
    fs::write(&new, "F used_toolshed & G !used_factory\n").unwrap();
    let (old, warm) = (d.join("old"), d.join("warm"));
    let common = [
        "--quiet",
        "--semantics",
        "ltlf",
        "--learner",
        "tabular",
        "--map",
        "0",
    ];
    let mut args = vec![
        "train",
        "--save",
        "--steps",
        "30000",
        "--out",
        old.to_str().unwrap(),
    ];
    args.extend(["--tasks", tasks.to_str().unwrap()]);
    args.extend(common);
    stdout(&args);
    let out = lpopl(
        &[
            &["train", "--steps", "2000", "--tasks", new.to_str().unwrap()][..],
            &[
                "--init-from",
                old.to_str().unwrap(),
                "--out",
                warm.to_str().unwrap(),
            ],
            &common,
        ]
        .concat(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("1 of 1 sub-tasks keep their Q-functions"),
        "{err}"
    );
    // The zero-shot report (composition, the default since, is tested in compose.rs).
    let z = stdout(&[
        "eval",
        "--load",
        old.to_str().unwrap(),
        "--tasks",
        new.to_str().unwrap(),
        "--compose",
        "off",
    ]);
    assert!(z.contains("covered 1 of 1 tasks"), "{z}");
    let e = fails(&[
        "eval",
        "--load",
        old.to_str().unwrap(),
        "--semantics",
        "cosafe",
    ]);
    assert!(e.contains("trained under --semantics ltlf"), "{e}");
}
