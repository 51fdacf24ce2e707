//! `lpopl ltl` over infinite traces: lasso checks, the limit-deterministic
//! automaton in HOA and back, learning tasks that never end and its exact
//! evaluation, and the errors of each.

use std::fs;

use crate::common::{fails, not_limit_deterministic, ok};

fn lasso(f: &str, trace: &str, cycle: &str) -> String {
    ok(&[
        "ltl",
        "check",
        f,
        "--semantics",
        "ltl",
        "--trace",
        trace,
        "--loop",
        cycle,
        "--json",
    ])
}

#[test]
fn check_decides_lasso_words() {
    let sat = "{\"status\":\"satisfied\"}\n";
    let vio = "{\"status\":\"violated\"}\n";
    assert_eq!(lasso("G F a", "a;b", "c;;a"), sat);
    assert_eq!(lasso("F G a", "a;b", "c;;a"), vio);
    assert_eq!(lasso("F G a", "", "a"), sat);
    assert_eq!(lasso("G (a -> F b)", "a;b", "a;;b"), sat);
    assert_eq!(lasso("G (a -> F b)", "b", "a"), vio);
    assert_eq!(lasso("a U b", "a,c;a", "b"), sat);
    assert_eq!(lasso("GF (e & (!a U f))", "", "e,f"), sat);
    assert_eq!(
        ok(&[
            "ltl",
            "check",
            "G F a",
            "--semantics",
            "ltl",
            "--trace",
            "",
            "--loop",
            "b"
        ]),
        "violated\n"
    );
}

#[test]
fn lasso_errors_are_clear() {
    let e = fails(&[
        "ltl",
        "check",
        "G F a",
        "--semantics",
        "ltl",
        "--trace",
        "a",
        "--loop",
        "",
    ]);
    assert!(
        e.contains("--loop is empty: the loop of a lasso needs at least one step"),
        "{e}"
    );
    let e = fails(&[
        "ltl",
        "check",
        "G F a",
        "--semantics",
        "ltl",
        "--trace",
        "a",
    ]);
    assert!(e.contains("--semantics ltl needs --loop"), "{e}");
    let e = fails(&["ltl", "check", "F a", "--trace", "a", "--loop", "a"]);
    assert!(e.contains("--loop is for --semantics ltl"), "{e}");
    let e = fails(&[
        "ltl",
        "check",
        "G F zz",
        "--semantics",
        "ltl",
        "--props",
        "a",
        "--trace",
        "",
        "--loop",
        "a",
    ]);
    assert!(e.contains("unknown proposition `zz`"), "{e}");
}

#[test]
fn the_automaton_goes_to_hoa_and_back() {
    let dir = tempfile::tempdir().unwrap();
    let f = "G ((green | yellow) -> F blue) & FG (green | magenta)";
    let hoa = ok(&["ltl", "automaton", f, "--semantics", "ltl", "--hoa"]);
    assert!(hoa.starts_with("HOA: v1\n"), "{hoa}");
    assert!(hoa.contains("Acceptance: 1 Inf(0)\n"), "{hoa}");
    assert!(hoa.ends_with("--END--\n"), "{hoa}");
    let path = dir.path().join("a.hoa");
    fs::write(&path, &hoa).unwrap();
    let p = path.to_str().unwrap();
    let summary = ok(&["ltl", "automaton", f, "--semantics", "ltl", "--json"]);
    assert_eq!(
        ok(&["ltl", "automaton", "--from-hoa", p, "--json"]),
        summary
    );
    // Read back and written again, the file is the same but for its name.
    let again = ok(&["ltl", "automaton", "--from-hoa", p, "--hoa"]);
    let body = |t: &str| t[t.find("tool:").unwrap()..].to_string();
    assert_eq!(body(&again), body(&hoa));
    let props = "blue,green,magenta,yellow";
    assert_eq!(
        ok(&[
            "ltl",
            "automaton",
            "--from-hoa",
            p,
            "--props",
            props,
            "--json"
        ]),
        summary
    );
    let text = ok(&["ltl", "automaton", "F G blue", "--semantics", "ltl"]);
    assert!(
        text.starts_with("2 states (1 in the accepting part)"),
        "{text}"
    );
}

#[test]
fn bad_automata_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.hoa");
    fs::write(&path, not_limit_deterministic("a")).unwrap();
    let p = path.to_str().unwrap();
    let e = fails(&["ltl", "automaton", "--from-hoa", p]);
    assert!(
        e.contains("is not a limit-deterministic Büchi automaton"),
        "{e}"
    );
    assert!(
        e.contains("line 7: the automaton is not limit-deterministic"),
        "{e}"
    );
    let e = fails(&["ltl", "automaton", "--from-hoa", p, "--props", "b,c"]);
    assert!(
        e.contains("line 4: unknown proposition `a` (the known ones: b, c)"),
        "{e}"
    );
    // Past the limit of states: `a` fifteen steps before `b`.
    let f = format!("F (a & {}b)", "X ".repeat(15));
    let e = fails(&["ltl", "automaton", &f, "--semantics", "ltl", "--hoa"]);
    assert!(e.contains("has more than 20000 states (the limit)"), "{e}");
    let e = fails(&["ltl", "automaton", "F a"]);
    assert!(e.contains("add --semantics ltl"), "{e}");
}

#[test]
fn what_is_not_learned_over_infinite_traces_is_refused() {
    let cases = [
        (["--algo", "hrl-e"], "HRL over limit-deterministic automata"),
        (["--algo", "dqn-l"], "with the tabular learner only"),
        (["--world", "zones"], "craft world only"),
    ];
    for (flags, said) in cases {
        let mut args = vec!["train", "--semantics", "ltl", "--tasks", "recurrence"];
        args.extend(flags);
        args.extend(["--steps", "10"]);
        let e = fails(&args);
        assert!(e.contains(said), "{args:?}: {e}");
    }
    let e = fails(&[
        "reproduce",
        "--semantics",
        "ltl",
        "--quick",
        "--out",
        "nowhere",
    ]);
    assert!(
        e.contains("the paper's grid has no infinite-trace tasks"),
        "{e}"
    );
    let e = fails(&["ltl", "subtasks", "sequence", "--semantics", "ltl"]);
    assert!(
        e.contains("their sub-tasks are the states of their limit-deterministic"),
        "{e}"
    );
}

#[test]
fn lpopl_learns_a_patrol_to_its_exact_optimum() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = dir.path().join("t.ltl");
    fs::write(
        &tasks,
        "GF got_wood & GF used_toolshed  # patrol\nF G at_shelter & GF used_toolshed  # never\n",
    )
    .unwrap();
    let tasks = tasks.to_str().unwrap();
    let out = dir.path().join("run");
    let out = out.to_str().unwrap();
    let horizon = "omega.horizon=200";
    ok(&[
        "train",
        "--semantics",
        "ltl",
        "--tasks",
        tasks,
        "--learner",
        "tabular",
        "--steps",
        "20000",
        "--test-every",
        "10000",
        "--set",
        horizon,
        "--out",
        out,
        "--save",
        "--quiet",
    ]);
    let curve = fs::read_to_string(format!("{out}/curve.csv")).unwrap();
    assert!(
        curve.starts_with("step,patrol,never,mean\n10000,"),
        "{curve}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["eval", "--load", out, "--json"])).unwrap();
    assert_eq!(json["horizon"], 200);
    let t = &json["tasks"];
    assert_eq!(t[0]["probability"], 1.0);
    assert_eq!(t[0]["optimal_probability"], 1.0);
    assert_eq!(t[0]["accepting_visits"], t[0]["optimal_accepting_visits"]);
    // No toolshed is in the shelter: nothing satisfies the second task.
    assert_eq!(t[1]["optimal_probability"], 0.0);
    assert_eq!(t[1]["optimal_accepting_visits"], 0.0);
    let opt: serde_json::Value = serde_json::from_str(&ok(&[
        "optimal",
        "--semantics",
        "ltl",
        "--tasks",
        tasks,
        "--map",
        "0",
        "--horizon",
        "200",
        "--json",
    ]))
    .unwrap();
    assert_eq!(
        opt["tasks"][0]["optimal_accepting_visits"],
        t[0]["optimal_accepting_visits"]
    );
}

/// Trains a tabular LPOPL run with `args` into `dir/run`, saving the agent, and
/// returns the folder.
fn saved_run(dir: &std::path::Path, args: &[&str]) -> String {
    let out = dir.join("run").to_str().unwrap().to_string();
    let mut all = vec!["train", "--learner", "tabular"];
    all.extend(args);
    all.extend(["--out", &out, "--save", "--quiet"]);
    ok(&all);
    out
}

#[test]
fn a_patrol_no_task_of_the_run_holds_is_composed_near_its_optimum() {
    let dir = tempfile::tempdir().unwrap();
    let run = saved_run(
        dir.path(),
        &[
            "--semantics",
            "ltl",
            "--tasks",
            "recurrence",
            "--steps",
            "200000",
            "--test-every",
            "200000",
        ],
    );
    let out = run.as_str();
    let new = "tasks/recurrence-new.ltl";
    for slip in ["0", "0.1"] {
        let args = [
            "eval", "--load", out, "--tasks", new, "--slip", slip, "--json",
        ];
        let json: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
        let t = &json["tasks"][0];
        assert_eq!(t["task"], "patrol-acb");
        assert_eq!(t["composed"], true);
        assert_eq!(t["probability"], 1.0, "slip {slip}");
        let score = t["score"].as_f64().unwrap();
        assert!((0.95..=1.0 + 1e-9).contains(&score), "slip {slip}: {t}");
    }
}

#[test]
fn a_finished_run_is_never_overwritten_by_accident() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let out = out.to_str().unwrap();
    let curve = || fs::read_to_string(format!("{out}/curve.csv")).unwrap();
    let mut args = vec![
        "train",
        "--semantics",
        "ltl",
        "--tasks",
        "recurrence",
        "--learner",
        "tabular",
        "--test-every",
        "1000",
        "--out",
        out,
        "--quiet",
        "--steps",
        "2000",
    ];
    ok(&args);
    let first = curve();
    // Again with the same settings: nothing to do, nothing rewritten.
    ok(&args);
    assert_eq!(curve(), first);
    *args.last_mut().unwrap() = "3000";
    let e = fails(&args);
    assert!(
        e.contains("holds a finished run with other settings") && e.contains("--fresh"),
        "{e}"
    );
    assert_eq!(curve(), first);
    args.push("--fresh");
    ok(&args);
    assert_ne!(curve(), first);
}

#[test]
fn a_run_of_co_safe_tasks_composes_patrols_at_their_optimum() {
    let dir = tempfile::tempdir().unwrap();
    let run = saved_run(dir.path(), &["--tasks", "sequence", "--steps", "100000"]);
    let out = run.as_str();
    let base = [
        "eval",
        "--load",
        out,
        "--tasks",
        "recurrence",
        "--semantics",
        "ltl",
    ];
    let eval = |extra: &[&str]| {
        let args = [&base[..], extra, &["--json"]].concat();
        serde_json::from_str::<serde_json::Value>(&ok(&args)).unwrap()
    };
    let json = eval(&[]);
    assert_eq!(json["horizon"], 1000);
    let t = json["tasks"].as_array().unwrap();
    // The paper's sequences teach reaching each object: every patrol and
    // response is planned to the best visits.
    for t in &t[..5] {
        assert_eq!(t["probability"], 1.0, "{t}");
        assert_eq!(t["score"], 1.0, "{t}");
    }
    // None of them stays anywhere: persistence fails.
    assert_eq!(t[5]["task"], "persist-s");
    assert_eq!(t[5]["probability"], 0.0);
    assert_eq!(t[5]["optimal_probability"], 1.0);
    // Under slip the patrols keep most of the best.
    let slip = eval(&["--slip", "0.1"]);
    let score = slip["tasks"][0]["score"].as_f64().unwrap();
    assert!((0.9..1.0).contains(&score), "{score}");
    // A craft evaluation is exact: one episode.
    let e = fails(&[&base[..], &["--episodes", "3"]].concat());
    assert!(e.contains("--episodes is for letter-world runs"), "{e}");
}

#[test]
fn optimal_gives_the_discounted_optimum_beside_the_best() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = dir.path().join("t.ltl");
    let three = "F G got_grass\nF used_axe & F G at_shelter & G !used_factory\nGF got_wood\n";
    fs::write(&tasks, three).unwrap();
    let t = tasks.to_str().unwrap();
    let args = |d: &'static str| {
        let base = ["optimal", "--semantics", "ltl", "--tasks", t, "--map", "0"];
        let mut v: Vec<&str> = base.to_vec();
        v.extend(["--slip", "0.1", "--json", "--discounted", d]);
        v
    };
    let at = |d: &'static str| -> Vec<(f64, f64)> {
        let out: serde_json::Value = serde_json::from_str(&ok(&args(d))).unwrap();
        let tasks = out["tasks"].as_array().unwrap().clone();
        tasks
            .iter()
            .map(|r| {
                let best = r["optimal_accepting_visits"].as_f64().unwrap();
                (r["discounted_accepting_visits"].as_f64().unwrap(), best)
            })
            .collect()
    };
    let (low, high) = (at("0.9,0.99"), at("0.99,0.995"));
    for (v, best) in low.iter().chain(&high) {
        assert!(*v <= best + 1e-6, "{v} {best}");
    }
    // At γ = 0.9 the discounted optimum takes a riskier way to the shelter.
    assert!(
        low[1].0 < 0.95 * low[1].1 && high[1].0 > 0.99 * high[1].1,
        "{low:?} {high:?}"
    );
    assert!((low[0].0 - low[0].1).abs() < 1e-3, "{low:?}");
    let e = fails(&args("0.9"));
    assert!(e.contains("takes two numbers"), "{e}");
    let e = fails(&args("1.5,0.9"));
    assert!(e.contains("must be in (0, 1)"), "{e}");
    let e = fails(&[
        "train",
        "--semantics",
        "ltl",
        "--tasks",
        t,
        "--steps",
        "10",
        "--set",
        "omega.reward_scale=0",
    ]);
    assert!(e.contains("omega.reward_scale"), "{e}");
}
