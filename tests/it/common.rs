//! What the integration tests share: a small map, a two-task set, a run
//! configuration over them, and a way to run the `lpopl` binary.

use std::ffi::OsStr;
use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use lpopl::algo::Algo;
use lpopl::experiment::train::{run_in, RunOptions};
use lpopl::experiment::world::World;
use lpopl::run::{Learner, RunConfig};
use tempfile::TempDir;

/// A 3×5 room with a tree and a toolshed.
pub const SMALL_MAP: &str = "\
XXXXXXX
X a   X
X  A  X
X   b X
XXXXXXX
";

/// Two sequences over the small map's objects.
pub const TWO_TASKS: &str = "\
F (got_wood & F used_toolshed)  # ab
F (used_toolshed & F got_wood)  # ba
";

/// A tabular run configuration of `algo` on `map` and `tasks`, written into `dir`.
pub fn config(dir: &Path, map: &str, tasks: &str, algo: Algo) -> RunConfig {
    let map_path = dir.join("map.txt");
    let tasks_path = dir.join("tasks.ltl");
    fs::write(&map_path, map).unwrap();
    fs::write(&tasks_path, tasks).unwrap();
    RunConfig {
        algo,
        learner: Learner::Tabular,
        tasks: tasks_path.to_string_lossy().into_owned().into(),
        map: map_path.to_string_lossy().into_owned(),
        ..RunConfig::default()
    }
}

/// Runs this build's `lpopl` with `args` to the end and returns what it printed.
pub fn lpopl<S: AsRef<OsStr>>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lpopl"))
        .args(args)
        .output()
        .expect("run lpopl")
}

/// `lpopl args`: its exit code, standard output and standard error.
pub fn run_cli(args: &[&str]) -> (Option<i32>, String, String) {
    let out = lpopl(args);
    (
        out.status.code(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// `lpopl args`, which must succeed: its standard output.
pub fn ok(args: &[&str]) -> String {
    let (code, out, err) = run_cli(args);
    assert_eq!(code, Some(0), "{args:?}: {err}");
    out
}

/// `lpopl args`, which must fail with exit code 1 and print nothing on standard
/// output: its standard error.
pub fn fails(args: &[&str]) -> String {
    let (code, out, err) = run_cli(args);
    assert_eq!(code, Some(1), "{args:?}: {out}");
    assert_eq!(out, "", "{args:?}");
    err
}

/// Runs `cfg` of `world` whole into one folder, and into another stopped after
/// `stop` steps (asserting that it says so), `between` called on that folder,
/// then resumed. Returns both folders and the first step the resumed run
/// reported.
pub fn whole_and_resumed<W: World>(
    world: &W,
    cfg: &RunConfig,
    stop: u64,
    between: impl FnOnce(&Path),
) -> (TempDir, TempDir, Option<u64>) {
    let whole = tempfile::tempdir().unwrap();
    run_in(
        world,
        cfg,
        whole.path(),
        RunOptions::default(),
        |_| {},
        &mut None,
    )
    .unwrap();
    let cut = tempfile::tempdir().unwrap();
    let mut stopped = cfg.clone();
    stopped.train.stop_after = Some(stop);
    let err = run_in(
        world,
        &stopped,
        cut.path(),
        RunOptions::default(),
        |_| {},
        &mut None,
    )
    .unwrap_err();
    assert!(err.to_string().contains("stopped after"), "{err}");
    between(cut.path());
    let mut first = None;
    run_in(
        world,
        cfg,
        cut.path(),
        RunOptions::default(),
        |p| {
            first.get_or_insert(p.step);
        },
        &mut None,
    )
    .unwrap();
    (whole, cut, first)
}

/// An HOA automaton over the one proposition `prop` that is not limit-deterministic:
/// state 0 reaches the accepting cycle of state 1, and state 1 has two
/// transitions on `prop`.
pub fn not_limit_deterministic(prop: &str) -> String {
    format!(
        r#"HOA: v1
States: 2
Start: 0
AP: 1 "{prop}"
Acceptance: 1 Inf(0)
--BODY--
State: 0
[t] 0
[0] 1
State: 1 {{0}}
[0] 1
[0] 0
--END--
"#
    )
}
