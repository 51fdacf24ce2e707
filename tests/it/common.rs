//! What the integration tests share: a small map, a two-task set, a run
//! configuration over them, and a way to run the `lpopl` binary.

use std::ffi::OsStr;
use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use lpopl::algo::Algo;
use lpopl::run::{Learner, RunConfig};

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
