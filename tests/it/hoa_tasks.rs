//! Tasks given as automata (`train --automaton FILE.hoa`, `eval --automaton`):
//! the same run as from the formula, runs that outlive their files, sharing with
//! formula tasks, zero-shot evaluation, and the errors of each.

use std::fs;
use std::path::Path;

use crate::common::{fails, not_limit_deterministic, ok};

const PATROL: &str = "G F got_wood & G F used_toolshed";

/// Writes lpopl's own HOA of `formula` to `dir/file` and returns its path.
fn hoa_of(dir: &Path, formula: &str, file: &str) -> String {
    let hoa = ok(&["ltl", "automaton", formula, "--semantics", "ltl", "--hoa"]);
    let path = dir.join(file);
    fs::write(&path, hoa).unwrap();
    path.to_str().unwrap().to_string()
}

/// Trains a short tabular LPOPL run under `--semantics ltl` with `tasks` (flags)
/// into `dir/out` and returns the folder.
fn train(dir: &Path, out: &str, tasks: &[&str]) -> String {
    let out = dir.join(out).to_str().unwrap().to_string();
    let mut args = vec!["train", "--semantics", "ltl", "--learner", "tabular"];
    args.extend(tasks);
    args.extend([
        "--steps",
        "20000",
        "--test-every",
        "2000",
        "--set",
        "omega.horizon=200",
        "--out",
        &out,
        "--save",
        "--quiet",
    ]);
    ok(&args);
    out
}

fn curve(run: &str) -> (String, String) {
    let text = fs::read_to_string(format!("{run}/curve.csv")).unwrap();
    let (head, rows) = text.split_once('\n').unwrap();
    (head.to_string(), rows.to_string())
}

fn eval_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["eval"];
    all.extend(args);
    all.push("--json");
    serde_json::from_str(&ok(&all)).unwrap()
}

#[test]
fn a_run_from_an_automaton_is_the_run_from_its_formula() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hoa = hoa_of(d, PATROL, "patrol.hoa");
    let formulas = d.join("patrol.ltl");
    fs::write(&formulas, format!("{PATROL}  # patrol\n")).unwrap();
    let from_formula = train(d, "formula", &["--tasks", formulas.to_str().unwrap()]);
    let from_hoa = train(d, "hoa", &["--automaton", &hoa]);
    let (head_f, rows_f) = curve(&from_formula);
    let (head_h, rows_h) = curve(&from_hoa);
    // Bit for bit, but for the task's name: the file's `name:`.
    assert_eq!(rows_h, rows_f);
    // Ten tests, and the patrol learned by the last.
    assert_eq!(rows_f.lines().count(), 10);
    let last: f64 = rows_f
        .lines()
        .last()
        .unwrap()
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    assert!(last > 0.9, "{rows_f}");
    assert_eq!(head_f, "step,patrol,mean");
    assert_eq!(head_h, format!("step,{PATROL},mean"));
    // The run keeps the file's text: it is evaluated again once the file is gone.
    let on_file = eval_json(&["--load", &from_formula, "--automaton", &hoa]);
    fs::remove_file(&hoa).unwrap();
    let config = fs::read_to_string(format!("{from_hoa}/config.toml")).unwrap();
    assert!(config.contains("tasks = []"), "{config}");
    assert!(config.contains("[[automata]]"), "{config}");
    let own = eval_json(&["--load", &from_hoa]);
    let formula = eval_json(&["--load", &from_formula]);
    assert_eq!(own["tasks"][0]["task"], PATROL);
    for key in ["probability", "optimal_probability", "accepting_visits"] {
        assert_eq!(own["tasks"][0][key], formula["tasks"][0][key], "{key}");
        assert_eq!(on_file["tasks"][0][key], formula["tasks"][0][key], "{key}");
    }
    assert_eq!(own["tasks"][0]["probability"], 1.0);
    // `train --config` of the run's own settings needs no file either.
    let again = d.join("again");
    let again = again.to_str().unwrap();
    let config = format!("{from_hoa}/config.toml");
    ok(&["train", "--config", &config, "--out", again, "--quiet"]);
    assert_eq!(curve(again), curve(&from_hoa));
}

#[test]
fn an_automaton_beside_formulas_shares_their_sub_tasks() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hoa = hoa_of(d, PATROL, "patrol.hoa");
    let formulas = d.join("t.ltl");
    fs::write(&formulas, format!("{PATROL}  # patrol\n")).unwrap();
    let f = formulas.to_str().unwrap();
    let both = train(d, "both", &["--tasks", f, "--automaton", &hoa]);
    let alone = train(d, "alone", &["--tasks", f]);
    let (head, rows) = curve(&both);
    assert_eq!(head, format!("step,patrol,{PATROL},mean"));
    let summary = |run: &str| -> serde_json::Value {
        serde_json::from_str(&fs::read_to_string(format!("{run}/summary.json")).unwrap()).unwrap()
    };
    // The automaton's states behave as the formula's: no sub-task of its own.
    assert_eq!(summary(&both)["subtasks"], summary(&alone)["subtasks"]);
    for row in rows.lines() {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells[1], cells[2], "{row}");
    }
}

/// `G F got_wood`, state-based and unnamed, as Spot writes it.
const STATE_BASED: &str = r#"HOA: v1
States: 2
Start: 0
AP: 1 "got_wood"
acc-name: Buchi
Acceptance: 1 Inf(0)
properties: trans-labels explicit-labels state-acc
--BODY--
State: 0 {0}
[0] 0
[!0] 1
State: 1
[0] 0
[!0] 1
--END--
"#;

#[test]
fn an_unnamed_automaton_takes_its_file_stem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let wood = d.join("wood.hoa");
    fs::write(&wood, STATE_BASED).unwrap();
    let run = train(d, "run", &["--automaton", wood.to_str().unwrap()]);
    let (head, _) = curve(&run);
    assert_eq!(head, "step,wood,mean");
    let json = eval_json(&["--load", &run]);
    assert_eq!(json["tasks"][0]["probability"], 1.0);
}

#[test]
fn an_automaton_no_sub_task_learned_is_composed_or_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hoa = hoa_of(d, PATROL, "patrol.hoa");
    let run = train(d, "run", &["--automaton", &hoa]);
    let shelter = hoa_of(d, "F G at_shelter", "shelter.hoa");
    let e = fails(&["eval", "--load", &run, "--automaton", &shelter]);
    assert!(
        e.contains("cannot be evaluated zero-shot")
            && e.contains("it reads `at_shelter`, which none of the tasks does"),
        "{e}"
    );
    // A task of the run's propositions that is none of its sub-tasks is composed
    // from them, unless composition is off.
    let wood = hoa_of(d, "G F got_wood", "wood.hoa");
    let json = eval_json(&["--load", &run, "--automaton", &wood]);
    assert_eq!(json["tasks"][0]["composed"], true);
    assert_eq!(json["tasks"][0]["probability"], 1.0);
    let off = [
        "eval",
        "--load",
        &run,
        "--automaton",
        &wood,
        "--compose",
        "off",
    ];
    let e = fails(&off);
    assert!(
        e.contains("its initial state `G F got_wood` behaves as none of the sub-tasks"),
        "{e}"
    );
    // A formula task (`--tasks`) is evaluated the same way.
    let t = d.join("w.ltl");
    fs::write(&t, "G F got_wood  # wood\n").unwrap();
    let t = t.to_str().unwrap();
    let e = fails(&["eval", "--load", &run, "--tasks", t, "--compose", "off"]);
    assert!(
        e.contains("task `wood` cannot be evaluated zero-shot"),
        "{e}"
    );
    let e = fails(&["eval", "--load", &run, "--tasks", t, "--compose", "relaxed"]);
    assert!(e.contains("composed with --compose safe"), "{e}");
    let cosafe = d.join("cosafe");
    let cosafe = cosafe.to_str().unwrap();
    ok(&[
        "train",
        "--learner",
        "tabular",
        "--steps",
        "200",
        "--out",
        cosafe,
        "--save",
        "--quiet",
    ]);
    let e = fails(&["eval", "--load", cosafe, "--automaton", &hoa]);
    assert!(
        e.contains("--automaton evaluates runs trained under --semantics ltl"),
        "{e}"
    );
}

#[test]
fn bad_automata_are_refused_at_their_cause() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let file = |name: &str, text: &str| {
        let p = d.join(name);
        fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let never = d.join("never");
    let never = never.to_str().unwrap();
    let train = |hoa: &str, more: &[&str]| {
        let mut args = vec!["train", "--automaton", hoa, "--steps", "10", "--quiet"];
        args.extend(more);
        args.extend(["--out", never]);
        fails(&args)
    };
    let ltl = ["--semantics", "ltl"];
    let missing = d.join("missing.hoa");
    let e = train(missing.to_str().unwrap(), &ltl);
    assert!(
        e.contains("cannot read") && e.contains("missing.hoa"),
        "{e}"
    );
    let formula = file("formula.hoa", "G F got_wood\n");
    let e = train(&formula, &ltl);
    assert!(
        e.contains("formula.hoa: line 1: not an HOA file: it must start with `HOA: v1`"),
        "{e}"
    );
    let nd = file("nd.hoa", &not_limit_deterministic("got_wood"));
    let e = train(&nd, &ltl);
    assert!(
        e.contains("nd.hoa: line 7: the automaton is not limit-deterministic"),
        "{e}"
    );
    let unknown = file("u.hoa", &not_limit_deterministic("got_gold"));
    let e = train(&unknown, &ltl);
    assert!(
        e.contains("u.hoa: line 4: unknown proposition `got_gold` (the known ones: got_wood,"),
        "{e}"
    );
    let good = hoa_of(d, PATROL, "patrol.hoa");
    let e = train(&good, &[]);
    assert!(
        e.contains("`automata` (--automaton) are tasks over infinite traces")
            && e.contains("--semantics ltl"),
        "{e}"
    );
    let e = train(&good, &["--semantics", "ltl", "--world", "zones"]);
    assert!(e.contains("craft world only"), "{e}");
    assert!(!Path::new(never).exists());
}
