//! The zones world from the command line: its layouts, its references, and runs
//! on it refused with a clear error while no learner takes continuous actions.

use crate::common::lpopl;

fn stdout(args: &[&str]) -> String {
    let out = lpopl(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn stderr_of_failure(args: &[&str]) -> String {
    let out = lpopl(args);
    assert_eq!(out.status.code(), Some(1), "{args:?}");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn zones_show_prints_a_layout_that_reads_back() {
    let text = stdout(&["zones", "show", "2"]);
    let file: String = text
        .lines()
        .filter(|l| l.starts_with("start") || l.starts_with("zone"))
        .map(|l| format!("{l}\n"))
        .collect();
    let again = lpopl::env::zones::Layout::parse("shown", &file).unwrap();
    assert_eq!(again, lpopl::env::zones::Layout::load("2").unwrap());
    assert!(text.contains('A') && text.contains('r') && text.contains('y'));
}

#[test]
fn zones_reference_agrees_with_the_library() {
    let json = stdout(&[
        "zones",
        "reference",
        "--tasks",
        "zones-avoidance",
        "--layout",
        "1",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let tasks = v["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 10);
    // `!blue U (red & F green)` on layout 1: blue lies on the way to each red zone,
    // so its reference goes around one.
    assert_eq!(tasks[0]["formula"], "!blue U (red & F green)");
    assert_eq!(tasks[0]["detour"], true);
    assert_eq!(tasks[0]["checked"], true);
    for t in tasks {
        let steps = t["steps"].as_u64().unwrap();
        let value = t["value"].as_f64().unwrap();
        assert_eq!(value, 0.9f64.powi(steps as i32 - 1));
    }
}

#[test]
fn a_zones_run_refuses_discrete_learners_and_bad_layouts_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let out = out.to_str().unwrap();
    let base = [
        "train",
        "--world",
        "zones",
        "--tasks",
        "zones-sequence",
        "--out",
        out,
    ];
    for learner in ["dqn", "tabular"] {
        let mut args = base.to_vec();
        args.extend(["--learner", learner]);
        let err = stderr_of_failure(&args);
        assert!(
            err.contains(&format!(
                "the zones world's actions are continuous (a velocity in [-1, 1]^2): \
                 learner = \"{learner}\" picks among discrete actions"
            )),
            "{err}"
        );
    }
    assert!(!std::path::Path::new(out).exists(), "nothing written");
    let err = stderr_of_failure(&["zones", "show", "random:seven"]);
    assert!(err.contains("after `random:` comes a seed"), "{err}");
    let bad = dir.path().join("bad.zones");
    std::fs::write(&bad, "start 0 0\nzone red 0 0 -1\n").unwrap();
    let err = stderr_of_failure(&["zones", "show", bad.to_str().unwrap()]);
    assert!(
        err.contains("bad.zones:2: radius -1 is not in (0, 1]"),
        "{err}"
    );
}
