//! The letter world from the command line: a run of its training family on a new
//! layout every episode, the same run from a settings file, the tabular learner
//! refused on random layouts, the field's evaluation protocol, composition on
//! a fixed layout that is exactly optimal, a run read back from its weights alone,
//! and the shipped agent (`models/letter`) answering new tasks.

use std::fs;
use std::path::Path;

use crate::common::lpopl;

fn stdout(args: &[&str]) -> String {
    let out = lpopl(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A layout with one `a` and one `b`: the shortest way to `a`, then `b`, is 3 +
/// 5 steps, and to `b`, then `a`, 8 + 3.
const AB_LAYOUT: &str = "\
.......
..a....
.......
.......
....b..
.......
.......
";

#[test]
fn a_letter_run_from_flags_and_from_a_settings_file_is_the_same_run() {
    let dir = tempfile::tempdir().unwrap();
    let flags = dir.path().join("flags");
    stdout(&[
        "train",
        "--world",
        "letter",
        "--steps",
        "200",
        "--test-every",
        "200",
        "--save",
        "--quiet",
        "--out",
        path(&flags),
    ]);
    let config = fs::read_to_string(flags.join("config.toml")).unwrap();
    for line in [
        "world = \"letter\"",
        "tasks = \"letter-train-pairs\"",
        "learner = \"shared-dqn\"",
        "map = \"random\"",
    ] {
        assert!(config.contains(line), "{line} in\n{config}");
    }
    let curve = fs::read_to_string(flags.join("curve.csv")).unwrap();
    // The header: the step, the 288 training tasks and their mean; then one
    // test row.
    assert_eq!(curve.lines().next().unwrap().split(',').count(), 290);
    assert_eq!(curve.lines().count(), 2);

    let settings = dir.path().join("letter.toml");
    fs::write(
        &settings,
        "world = \"letter\"\n[train]\nsteps = 200\ntest_every = 200\n",
    )
    .unwrap();
    let file = dir.path().join("file");
    stdout(&[
        "train",
        "--config",
        path(&settings),
        "--quiet",
        "--out",
        path(&file),
    ]);
    assert_eq!(
        fs::read_to_string(file.join("config.toml")).unwrap(),
        config
    );
    assert_eq!(fs::read_to_string(file.join("curve.csv")).unwrap(), curve);

    // The field's protocol: every episode on its own layout.
    let tasks = dir.path().join("new.ltl");
    fs::write(&tasks, "F (a & F (b & F c))\nF c\n").unwrap();
    let json = stdout(&[
        "eval",
        "--load",
        path(&flags),
        "--tasks",
        path(&tasks),
        "--episodes",
        "3",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["layouts"], "random");
    assert_eq!(v["episodes"], 3);
    let keys = [
        "success",
        "violation",
        "timeout",
        "mean_steps",
        "optimal_mean_steps",
        "mean_score",
    ];
    for k in keys {
        assert!(v.get(k).is_some(), "no {k} in the totals: {json}");
    }
    let t = v["tasks"].as_array().unwrap();
    assert_eq!(t.len(), 2);
    for task in t {
        for k in keys {
            assert!(task.get(k).is_some(), "no {k} in a task: {json}");
        }
        let done = task["satisfied"].as_u64().unwrap()
            + task["falsified"].as_u64().unwrap()
            + task["timeout"].as_u64().unwrap();
        assert_eq!(done, 3);
    }
    // `F c` is a training task: it runs on its own member.
    assert_eq!(t[1]["plan"], "learned");
}

#[test]
fn the_tabular_learner_is_refused_on_random_layouts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = lpopl(&[
        "train",
        "--world",
        "letter",
        "--learner",
        "tabular",
        "--steps",
        "100",
        "--quiet",
        "--out",
        path(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("learner = \"tabular\"") && err.contains("map = \"random\""),
        "{err}"
    );
    // Refused before the run folder is touched.
    assert!(!out.exists());
}

#[test]
fn composition_on_a_fixed_layout_is_exactly_optimal() {
    let dir = tempfile::tempdir().unwrap();
    let layout = dir.path().join("ab.txt");
    fs::write(&layout, AB_LAYOUT).unwrap();
    let train = dir.path().join("prim.ltl");
    fs::write(&train, "F a\nF b\n").unwrap();
    let run = dir.path().join("run");
    // 3000 steps learn both reach tasks exactly on every cell the plans visit
    // (1000 do not, for the run seeds tried).
    stdout(&[
        "train",
        "--world",
        "letter",
        "--map",
        path(&layout),
        "--learner",
        "tabular",
        "--tasks",
        path(&train),
        "--steps",
        "3000",
        "--save",
        "--quiet",
        "--out",
        path(&run),
    ]);
    let tasks = dir.path().join("new.ltl");
    fs::write(&tasks, "F (a & F b)\nF (b & F a)\n").unwrap();
    let json = stdout(&[
        "eval",
        "--load",
        path(&run),
        "--tasks",
        path(&tasks),
        "--episodes",
        "2",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["layouts"], "fixed");
    assert_eq!(v["success"], 1.0);
    for (t, optimum) in v["tasks"].as_array().unwrap().iter().zip([8, 11]) {
        assert_eq!(t["plan"], "composed", "{json}");
        assert_eq!(t["steps"], optimum, "{json}");
        assert_eq!(t["optimal_steps"], optimum, "{json}");
        assert_eq!(t["mean_steps"], f64::from(optimum), "{json}");
        assert_eq!(t["optimal_mean_steps"], f64::from(optimum), "{json}");
        assert_eq!(t["mean_score"], 1.0, "{json}");
    }
    // The first episode drawn on its layout.
    let text = stdout(&[
        "eval",
        "--load",
        path(&run),
        "--tasks",
        path(&tasks),
        "--render",
        "text",
    ]);
    assert!(
        text.contains("F (a & F b) (first episode, 8 steps)"),
        "{text}"
    );
}

/// The shipped agent: the weights, settings and sub-tasks of a training run.
fn shipped() -> String {
    format!("{}/models/letter", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_shipped_agent_composes_new_tasks_on_layouts_it_never_saw() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = dir.path().join("new.ltl");
    // None is a training task: all four are composed from its primitives.
    fs::write(
        &tasks,
        "F (a & F (b & F c))\n!c U (d & F e)\nF f & F g\nF (h & (!i U j))\n",
    )
    .unwrap();
    let eval = |interrupt: &str| {
        let json = stdout(&[
            "eval",
            "--load",
            &shipped(),
            "--tasks",
            path(&tasks),
            "--episodes",
            "10",
            "--interrupt",
            interrupt,
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        (json, v)
    };
    let (json, v) = eval("on");
    // Every episode on a layout from the evaluation stream, which no training
    // episode drew from.
    assert_eq!(v["layouts"], "random");
    assert_eq!(v["interrupt"], true);
    assert_eq!(v["success"], 1.0, "{json}");
    assert_eq!(v["violation"], 0.0, "{json}");
    let (_, committed) = eval("off");
    assert_eq!(committed["interrupt"], false);
    let steps = |t: &serde_json::Value, key: &str| t[key].as_f64().unwrap();
    for (t, c) in v["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .zip(committed["tasks"].as_array().unwrap())
    {
        assert_eq!(t["plan"], "composed", "{json}");
        // The first episode, exactly optimal on its layout.
        assert_eq!(t["steps"], t["optimal_steps"], "{json}");
        assert!(
            steps(t, "mean_steps") <= 1.15 * steps(t, "optimal_mean_steps"),
            "{json}"
        );
        assert_eq!(t["first_choices"], 10, "{json}");
        // In a deterministic world, an episode run with interruption is never
        // longer than the committed plan's.
        assert!(steps(t, "mean_steps") <= steps(c, "mean_steps"), "{json}");
    }
}

#[test]
fn waypoints_never_lengthen_a_plan_and_bring_the_fifth_task_to_its_optimum() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = dir.path().join("fifth.ltl");
    // The fifth benchmark task: its shortest paths reach `h` avoiding `a`-`d`,
    // which no member does alone; by way of a letter the task ignores they do.
    fs::write(
        &tasks,
        "((a | b | c | d) -> F (e & F (f & F g))) U (h & F i)\n",
    )
    .unwrap();
    let agent = shipped();
    let eval = |waypoints: Option<&str>| {
        let mut args = vec!["eval", "--load", &agent[..], "--tasks", path(&tasks)];
        args.extend(["--episodes", "30", "--json"]);
        if let Some(w) = waypoints {
            args.extend(["--waypoints", w]);
        }
        let v: serde_json::Value = serde_json::from_str(&stdout(&args)).unwrap();
        v
    };
    let (on, off) = (eval(None), eval(Some("off")));
    assert_eq!(on["waypoints"], true, "the letter world's default");
    assert_eq!(off["waypoints"], false);
    let f = |v: &serde_json::Value, key: &str| v["tasks"][0][key].as_f64().unwrap();
    assert_eq!(f(&on, "success"), 1.0);
    // More options under exact exit models: a plan worth at least as much from
    // every cell; on these episodes, runs no longer either.
    assert!(f(&on, "mean_score") >= f(&off, "mean_score"), "{on} {off}");
    assert!(f(&on, "mean_steps") <= f(&off, "mean_steps"), "{on} {off}");
    assert!(
        f(&on, "mean_steps") <= 1.05 * f(&on, "optimal_mean_steps"),
        "{on}"
    );
}

#[test]
fn a_run_reads_back_from_its_weights_alone_as_from_its_whole_state() {
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("prim.ltl");
    fs::write(&train, "F a\nF b\n!a U b\n").unwrap();
    let run = dir.path().join("run");
    stdout(&[
        "train",
        "--world",
        "letter",
        "--tasks",
        path(&train),
        "--steps",
        "300",
        "--test-every",
        "300",
        "--save",
        "--quiet",
        "--out",
        path(&run),
    ]);
    let weights = dir.path().join("weights");
    fs::create_dir(&weights).unwrap();
    for f in ["config.toml", "subtasks.json", "weights.safetensors"] {
        fs::copy(run.join(f), weights.join(f)).unwrap();
    }
    let tasks = dir.path().join("new.ltl");
    fs::write(&tasks, "F (a & F b)\nF b\n").unwrap();
    let answer = |d: &Path| {
        let json = stdout(&[
            "eval",
            "--load",
            path(d),
            "--tasks",
            path(&tasks),
            "--episodes",
            "3",
            "--json",
        ]);
        let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let o = v.as_object_mut().unwrap();
        o.retain(|k, _| !k.ends_with("seconds"));
        v
    };
    assert_eq!(answer(&run), answer(&weights));
    // Weights of another network are refused, saying which key differs.
    let mut other = fs::read_to_string(run.join("config.toml")).unwrap();
    other.push_str("\n[shared_dqn]\ntorso = [32, 32]\n");
    fs::write(weights.join("config.toml"), other).unwrap();
    let out = crate::common::lpopl(&["eval", "--load", path(&weights), "--tasks", path(&tasks)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("cannot read the network weights") && err.contains("torso"),
        "{err}"
    );
}

#[test]
fn the_shipped_agent_composes_tasks_that_never_end_near_the_best() {
    let tasks = format!("{}/tasks/letter-omega.ltl", env!("CARGO_MANIFEST_DIR"));
    let args = [
        "eval",
        "--load",
        &shipped(),
        "--tasks",
        &tasks,
        "--semantics",
        "ltl",
        "--episodes",
        "4",
        "--json",
    ];
    let json: serde_json::Value = serde_json::from_str(&stdout(&args)).unwrap();
    assert_eq!(json["horizon"], 75);
    assert_eq!(json["episodes"], 4);
    let t = json["tasks"].as_array().unwrap();
    assert_eq!(t.len(), 2);
    for t in t {
        // Every layout of the world lets both tasks be satisfied for ever.
        assert_eq!(t["optimal_probability"], 1.0, "{t}");
        assert_eq!(t["probability"], 1.0, "{t}");
        let score = t["score"].as_f64().unwrap();
        assert!((0.95..=1.0 + 1e-9).contains(&score), "{t}");
        assert!(t["accepting_visits"].as_f64().unwrap() > 2.0, "{t}");
    }
    // The same seeds, the same layouts: the same numbers but for the seconds.
    let again: serde_json::Value = serde_json::from_str(&stdout(&args)).unwrap();
    assert_eq!(again["tasks"], json["tasks"]);
    // What belongs to co-safe composition is refused, with the reason.
    let out = lpopl(&[&args[..9], &["--compose", "off"]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("not for tasks that never end"),
        "{err}"
    );
    // So are the rollout planner's, which these tasks would otherwise ignore.
    let out = lpopl(&[&args[..9], &["--depth", "5"]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--depth: not for tasks"),
        "{err}"
    );
}
