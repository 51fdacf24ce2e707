//! Golden tests of `lpopl ltl`: exact stdout, exit codes and error displays.

use crate::common::lpopl;

/// Runs `args`, expects exit code 0 and returns stdout.
fn ok(args: &[&str]) -> String {
    let out = lpopl(args);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs `args`, expects exit code `code` and empty stdout, and returns stderr.
fn fails(args: &[&str], code: i32) -> String {
    let out = lpopl(args);
    assert_eq!(out.status.code(), Some(code), "{args:?}");
    assert_eq!(String::from_utf8_lossy(&out.stdout), "", "{args:?}");
    String::from_utf8(out.stderr).unwrap()
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn parse_prints_the_simplified_formula() {
    assert_eq!(ok(&["ltl", "parse", "F (a & F b)"]), "F (a & F b)\n");
    assert_eq!(ok(&["ltl", "parse", "a & (a | b)"]), "a\n");
    assert_eq!(ok(&["ltl", "parse", "F b | F (a & F b)"]), "F b\n");
    assert_eq!(
        ok(&["ltl", "parse", "F (a & F b)", "--json"]),
        "{\"formula\":\"F (a & F b)\",\"props\":[\"a\",\"b\"]}\n"
    );
}

#[test]
fn progress_over_a_label() {
    let f = "F (a & F b)";
    assert_eq!(ok(&["ltl", "progress", f, "--label", "a"]), "F b\n");
    assert_eq!(ok(&["ltl", "progress", f, "--label", ""]), "F (a & F b)\n");
    assert_eq!(ok(&["ltl", "progress", "F b", "--label", "a,b"]), "true\n");
    assert_eq!(
        ok(&["ltl", "progress", f, "--label", "a", "--json"]),
        "{\"formula\":\"F (a & F b)\",\"label\":[\"a\"],\"progressed\":\"F b\"}\n"
    );
}

#[test]
fn check_a_trace_with_an_empty_step() {
    let f = "F (a & F b)";
    assert_eq!(
        ok(&["ltl", "check", f, "--trace", "a;;b"]),
        "satisfied at step 3\n"
    );
    assert_eq!(
        ok(&["ltl", "check", f, "--trace", "a;;b", "--json"]),
        "{\"formula\":\"true\",\"status\":\"satisfied\",\"step\":3}\n"
    );
    assert_eq!(
        ok(&["ltl", "check", "!a U b", "--trace", "a;b", "--json"]),
        "{\"formula\":\"false\",\"status\":\"falsified\",\"step\":1}\n"
    );
    assert_eq!(
        ok(&["ltl", "check", "!a U b", "--trace", "a;b"]),
        "falsified at step 1\n"
    );
}

/// Regression: Spot prints `F(a & Fb)`; `Fb` was read as one proposition named `Fb`,
/// so the trace was left pending.
#[test]
fn check_reads_spot_run_in_operators() {
    assert_eq!(
        ok(&["ltl", "check", "F(a & Fb)", "--trace", "a;b"]),
        "satisfied at step 2\n"
    );
    assert_eq!(ok(&["ltl", "parse", "F(a & XFb)"]), "F (a & X F b)\n");
    // A proposition named Fb is written quoted, and printed so.
    assert_eq!(ok(&["ltl", "parse", r#"F "Fb""#]), "F \"Fb\"\n");
    assert_eq!(
        ok(&["ltl", "check", r#"F "Fb""#, "--trace", "Fb"]),
        "satisfied at step 1\n"
    );
    let err = fails(&["ltl", "parse", "F a & GFb"], 1);
    assert!(err.contains("\n  F a & GFb\n        ^^^\n"), "{err}");
}

#[test]
fn check_a_pending_trace() {
    let f = "F (a & F b)";
    assert_eq!(ok(&["ltl", "check", f, "--trace", "a;c"]), "pending: F b\n");
    assert_eq!(
        ok(&["ltl", "check", f, "--trace", "a;c", "--json"]),
        "{\"formula\":\"F b\",\"status\":\"pending\",\"step\":null}\n"
    );
}

#[test]
fn subtasks_of_the_sequence_set_as_json() {
    let v = json(&ok(&["ltl", "subtasks", "sequence", "--json"]));
    assert_eq!(v["count"], 27);
    let subtasks = v["subtasks"].as_array().unwrap();
    assert_eq!(subtasks.len(), 27);
    assert_eq!(subtasks[0]["id"], 2);
    assert_eq!(subtasks[0]["formula"], "F (got_wood & F used_toolshed)");
    assert!(subtasks.iter().all(|s| s["formula"].is_string()));
    assert_eq!(v["tasks"].as_array().unwrap().len(), 10);
}

#[test]
fn subtasks_dot_to_stdout() {
    let dot = ok(&["ltl", "subtasks", "sequence", "--dot", "-"]);
    assert!(dot.starts_with("digraph"), "{dot}");
    assert!(dot.trim_end().ends_with('}'));
}

/// Regression: progression of `F c U (!b U !a)` used to nest without end and hang
/// `subtasks`.
#[test]
fn subtasks_of_a_nested_until_terminate() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nested.ltl");
    std::fs::write(&path, "F c U (!b U !a)\n").unwrap();
    assert_eq!(
        ok(&["ltl", "subtasks", path.to_str().unwrap()]),
        "  2  F c U !b U !a\n  3  F c & F c U !b U !a\n  4  F c\n\
         3 sub-tasks (4 formulas before merging)\n"
    );
}

#[test]
fn too_many_subtasks_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.ltl");
    // 2^17 sub-tasks: each of the last 17 steps where `a` held is remembered.
    let f = format!("F (a & {}b)\n", "X ".repeat(17));
    std::fs::write(&path, f).unwrap();
    let err = fails(&["ltl", "subtasks", path.to_str().unwrap()], 1);
    assert!(
        err.starts_with("error: sub-task extraction stopped after "),
        "{err}"
    );
    assert!(err.contains("limit of 100000 formulas"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn non_cosafe_formula_shows_a_caret() {
    let err = fails(&["ltl", "parse", "F a & G b"], 1);
    assert!(err.starts_with("error: formula is not co-safe"), "{err}");
    assert!(err.contains("`G b`"), "{err}");
    assert!(err.contains("\n  F a & G b\n        ^^^\n"), "{err}");
}

#[test]
fn malformed_formula_shows_the_position() {
    let err = fails(&["ltl", "parse", "F (a &"], 1);
    assert_eq!(
        err,
        "error: unexpected end of formula: expected a formula\n  F (a &\n        ^\n"
    );
}

#[test]
fn unknown_proposition_with_props_is_an_error() {
    let err = fails(&["ltl", "parse", "F (a & c)", "--props", "a,b"], 1);
    assert_eq!(
        err,
        "error: unknown proposition `c` (known: a, b)\n  F (a & c)\n         ^\n"
    );
    let err = fails(
        &["ltl", "progress", "F a", "--label", "c", "--props", "a,b"],
        1,
    );
    assert!(err.contains("unknown proposition `c`"), "{err}");
    // Known propositions are fine.
    assert_eq!(
        ok(&["ltl", "progress", "F a", "--label", "b", "--props", "a,b"]),
        "F a\n"
    );
}

#[test]
fn bad_flag_is_a_usage_error() {
    let err = fails(&["ltl", "parse", "F a", "--bogus"], 2);
    assert!(err.contains("--bogus"), "{err}");
}

#[test]
fn missing_task_file_is_a_clear_error() {
    let err = fails(&["ltl", "subtasks", "/no/such/tasks.ltl"], 1);
    // The cause is said once, and the built-in sets are named.
    assert_eq!(
        err,
        "error: cannot load tasks `/no/such/tasks.ltl`: /no/such/tasks.ltl: no such file, \
         and not a built-in task set (the built-in sets are sequence, interleaving, safety, \
         zones-sequence, zones-interleaving, zones-avoidance, zones-train, letter-train, letter-train-pairs, recurrence)\n"
    );
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let err = fails(&["ltl", "subtasks", d], 1);
    assert!(
        err.starts_with(&format!(
            "error: cannot load tasks `{d}`: cannot read task file {d}: "
        )),
        "{err}"
    );
    let cause = err.rsplit(": ").next().unwrap().trim_end();
    assert_eq!(err.matches(cause).count(), 1, "{err}");
}
