//! The zones world from the command line: its layouts, its references and optima, the
//! discrete learners refused on it with a clear error, and SAC runs that train,
//! report, plot and resume bit for bit.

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
        // The pursuit controller satisfies each task, with its value γ^(P−1).
        let p = t["pursuit_steps"].as_u64().unwrap();
        assert_eq!(
            t["pursuit_value"].as_f64().unwrap(),
            0.9f64.powi(p as i32 - 1)
        );
        assert!(p + 2 >= steps && p <= steps + 12, "{t}");
        // The optimum's bounds lie between; where they meet, its value is printed.
        let (lo, up) = (
            t["optimum_lower"].as_u64().unwrap(),
            t["optimum_upper"].as_u64().unwrap(),
        );
        assert!(lo <= up && up <= p, "{t}");
        match t["optimum_steps"].as_u64() {
            Some(s) => {
                assert_eq!((s, lo), (up, up), "{t}");
                assert_eq!(
                    t["optimum_value"].as_f64().unwrap(),
                    0.9f64.powi(s as i32 - 1)
                );
            }
            None => assert!(t["optimum_value"].is_null() && lo < up, "{t}"),
        }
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
    // Without --tasks too: the world's task set, the learner named still refused.
    let err = stderr_of_failure(&[
        "train",
        "--world",
        "zones",
        "--learner",
        "dqn",
        "--out",
        out,
    ]);
    assert!(
        err.contains(
            "the zones world's actions are continuous (a velocity in [-1, 1]^2): \
             learner = \"dqn\" picks among discrete actions; use --learner sac"
        ),
        "{err}"
    );
    // A craft task set named in the zones world.
    let err = stderr_of_failure(&[
        "train", "--world", "zones", "--tasks", "sequence", "--out", out,
    ]);
    assert!(
        err.contains("tasks = \"sequence\" is a craft-world task set; the zones world's are"),
        "{err}"
    );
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

/// Small networks and a short run, so that a zones run takes seconds.
const SMALL_SAC: &str = "[sac]\nhidden = [16]\nbatch = 16\nlearning_starts = 200\nthreads = 1\n";

/// A SAC run of 600 steps (a test every 300) on layout 1's sequence tasks with
/// [`SMALL_SAC`] (written into `dir`), into `run`, with `extra` flags; its stdout.
fn train_small(dir: &std::path::Path, run: &std::path::Path, extra: &[&str]) -> String {
    let cfg = dir.join("small.toml");
    std::fs::write(&cfg, SMALL_SAC).unwrap();
    let mut args = vec![
        "train",
        "--world",
        "zones",
        "--learner",
        "sac",
        "--tasks",
        "zones-sequence",
        "--layout",
        "1",
        "--steps",
        "600",
        "--test-every",
        "300",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    stdout(&args)
}

#[test]
fn the_zones_world_brings_its_task_set_and_learner_from_the_flags_and_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("small.toml");
    std::fs::write(&small, SMALL_SAC).unwrap();
    let flags = dir.path().join("flags");
    let args = [
        "train",
        "--world",
        "zones",
        "--steps",
        "600",
        "--test-every",
        "300",
        "--config",
        small.to_str().unwrap(),
        "--quiet",
        "--out",
        flags.to_str().unwrap(),
    ];
    let said = stdout(&args);
    assert!(
        said.starts_with("lpopl sac on zones-train layout \"random\" seed 0: final score "),
        "{said}"
    );
    let written = std::fs::read_to_string(flags.join("config.toml")).unwrap();
    assert!(
        written.contains(
            "learner = \"sac\"\ntasks = \"zones-train\"\nworld = \"zones\"\nmap = \"random\"\n"
        ),
        "{written}"
    );
    // The same run from a settings file that names the world alone.
    let file = dir.path().join("zones.toml");
    std::fs::write(&file, format!("world = \"zones\"\n{SMALL_SAC}")).unwrap();
    let from_file = dir.path().join("file");
    let args = [
        "train",
        "--config",
        file.to_str().unwrap(),
        "--steps",
        "600",
        "--test-every",
        "300",
        "--out",
        from_file.to_str().unwrap(),
    ];
    stdout(&args);
    let read = |run: &std::path::Path, f: &str| std::fs::read_to_string(run.join(f)).unwrap();
    assert_eq!(read(&from_file, "config.toml"), written);
    assert_eq!(read(&from_file, "curve.csv"), read(&flags, "curve.csv"));
    // A learner the file names still wins, and is refused as before.
    std::fs::write(&file, "world = \"zones\"\nlearner = \"dqn\"\n").unwrap();
    let refused = dir.path().join("refused");
    let args = [
        "train",
        "--config",
        file.to_str().unwrap(),
        "--out",
        refused.to_str().unwrap(),
    ];
    let err = stderr_of_failure(&args);
    assert!(
        err.contains("learner = \"dqn\" picks among discrete actions"),
        "{err}"
    );
    assert!(!refused.exists(), "nothing written");
}

#[test]
fn a_zones_run_with_the_sac_learner_trains_and_reports_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("grid");
    for algo in ["lpopl", "dqn-l"] {
        let run = root.join(format!("zones-sequence/{algo}/map1/seed0"));
        train_small(dir.path(), &run, &["--algo", algo]);
        let written = std::fs::read_to_string(run.join("config.toml")).unwrap();
        assert!(
            written.contains("world = \"zones\"")
                && written.contains("learner = \"sac\"")
                && written.contains("[sac]\nhidden = [16]"),
            "{written}"
        );
        let curve = std::fs::read_to_string(run.join("curve.csv")).unwrap();
        assert_eq!(curve.lines().count(), 3, "{curve}");
        assert!(curve.starts_with("step,rg,by,"), "{curve}");
        assert!(run.join("summary.json").is_file());
    }
    let report = stdout(&["report", root.to_str().unwrap()]);
    assert!(
        report.contains("lpopl") && report.contains("dqn-l") && report.contains("zones-sequence"),
        "{report}"
    );
    let fig = dir.path().join("zones.svg");
    stdout(&[
        "plot",
        "--output",
        fig.to_str().unwrap(),
        root.to_str().unwrap(),
    ]);
    let svg = std::fs::read_to_string(&fig).unwrap();
    assert!(svg.starts_with("<svg") || svg.contains("<svg"), "an SVG");
}

#[test]
fn a_saved_zones_agent_is_evaluated_as_its_last_test_scored_it() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    train_small(dir.path(), &run, &["--save", "--quiet"]);
    // The last test's scores, task by task, as curve.csv has them.
    let curve = std::fs::read_to_string(run.join("curve.csv")).unwrap();
    let last: Vec<f64> = curve
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let scores = &last[1..last.len() - 1];
    let out = stdout(&["eval", "--load", run_s]);
    let lines: Vec<&str> = out.lines().filter(|l| l.contains("(optimal")).collect();
    assert_eq!(lines.len(), scores.len(), "{out}");
    for (line, &want) in lines.iter().zip(scores) {
        let got: f64 = line.rsplit(' ').next().unwrap().parse().unwrap();
        assert!((got - want).abs() < 5e-4, "{line} against {want}\n{out}");
    }
    assert!(out.contains("mean normalised reward"), "{out}");
    // The weights alone (no agent.bin, whose replay buffer is most of a run's
    // size) answer as the whole state does.
    let weights = dir.path().join("weights");
    std::fs::create_dir(&weights).unwrap();
    for f in ["config.toml", "subtasks.json", "weights.safetensors"] {
        std::fs::copy(run.join(f), weights.join(f)).unwrap();
    }
    assert_eq!(stdout(&["eval", "--load", weights.to_str().unwrap()]), out);
    // --render text draws the layout with the robot where each test ended.
    let drawn = stdout(&["eval", "--load", run_s, "--render", "text"]);
    let robots = drawn
        .lines()
        .filter(|l| l.contains('A') && l.contains('|'))
        .count();
    assert_eq!(robots, scores.len(), "{drawn}");
    // The run's own tasks by the protocol, on its fixed layout: each on its
    // member, scored as the last test scored it.
    let out = stdout(&[
        "eval",
        "--load",
        run_s,
        "--tasks",
        "zones-sequence",
        "--json",
    ]);
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["layouts"], "fixed", "{r}");
    let ts = r["tasks"].as_array().unwrap();
    assert_eq!(ts.len(), scores.len());
    for (t, &want) in ts.iter().zip(scores) {
        assert_eq!(t["plan"], "learned", "{t}");
        let got = t["mean_score"].as_f64().unwrap();
        assert!((got - want).abs() < 5e-4, "{t} against {want}");
    }
}

/// A small SAC run of `algo` on the zones world's sequence tasks on `map`, with a
/// checkpoint every test.
fn small_sac_run(algo: lpopl::algo::Algo, map: &str) -> lpopl::run::RunConfig {
    use lpopl::run::{Learner, RunConfig, WorldKind};
    let mut cfg = RunConfig {
        algo,
        learner: Learner::Sac,
        world: WorldKind::Zones,
        tasks: "zones-sequence".into(),
        map: map.into(),
        ..RunConfig::default()
    };
    cfg.train.steps = 900;
    cfg.train.test_every = 300;
    cfg.train.checkpoint_every = 300;
    cfg.sac.hidden = vec![16];
    cfg.sac.batch = 16;
    cfg.sac.learning_starts = 100;
    cfg.sac.threads = 1;
    cfg
}

/// Runs `cfg` whole and cut at step 300 then resumed; asserts the two curves are
/// the same (`what` names the case).
fn assert_resumes_alike(cfg: &lpopl::run::RunConfig, what: &str) {
    use crate::common::whole_and_resumed;
    use lpopl::experiment::zones::Zones;
    let (whole, cut, _) = whole_and_resumed(&Zones, cfg, 300, |cut| {
        assert!(cut.join("checkpoint.bin").is_file());
    });
    assert_eq!(
        std::fs::read(whole.path().join("curve.csv")).unwrap(),
        std::fs::read(cut.path().join("curve.csv")).unwrap(),
        "{what}"
    );
}

#[test]
fn an_interrupted_zones_run_resumes_bit_for_bit() {
    use lpopl::algo::Algo;
    for algo in [Algo::Lpopl, Algo::DqnL] {
        assert_resumes_alike(&small_sac_run(algo, "2"), &format!("{algo:?}"));
    }
}

#[test]
fn a_random_layout_run_resumes_bit_for_bit_and_its_agent_meets_other_layouts() {
    assert_resumes_alike(
        &small_sac_run(lpopl::algo::Algo::Lpopl, "random"),
        "random layouts",
    );
    // A saved agent of random layouts, tested on a layout of its own: it keeps
    // the features it learned on (lidar), where a fixed layout's default is the
    // layout's order.
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("small.toml");
    std::fs::write(&small, SMALL_SAC).unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    stdout(&[
        "train",
        "--world",
        "zones",
        "--tasks",
        "zones-sequence",
        "--layout",
        "random",
        "--steps",
        "600",
        "--test-every",
        "300",
        "--config",
        small.to_str().unwrap(),
        "--save",
        "--quiet",
        "--out",
        run_s,
    ]);
    let text = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        text.contains("map = \"random\"") && !text.contains("[zones]"),
        "{text}"
    );
    let out = stdout(&["eval", "--load", run_s, "--map", "field:3"]);
    assert!(out.contains("mean normalised reward"), "{out}");
    // The test layout is that of the run's seed, 0: the same runs named by seed.
    let test = stdout(&["eval", "--load", run_s, "--render", "text"]);
    let named = stdout(&[
        "eval", "--load", run_s, "--map", "field:0", "--render", "text",
    ]);
    assert_eq!(test, named);
    new_tasks_by_the_protocol(dir.path(), run_s);
    let err = stderr_of_failure(&[
        "train",
        "--world",
        "zones",
        "--layout",
        "random",
        "--set",
        "zones.observation=layout",
    ]);
    assert!(err.contains("use \"sorted\" or \"lidar\""), "{err}");
}

/// `eval --tasks` on the random-layout run `run`: the field's protocol, every
/// episode on a layout of its own, the task outside the run's set composed.
fn new_tasks_by_the_protocol(dir: &std::path::Path, run: &str) {
    let tasks = dir.join("new.ltl");
    // One task of the run's set (covered), one outside it (composed or no plan).
    std::fs::write(&tasks, "F (red & F green)\nF (green & F (blue & F red))\n").unwrap();
    let tasks = tasks.to_str().unwrap();
    let args = [
        "eval",
        "--load",
        run,
        "--tasks",
        tasks,
        "--episodes",
        "3",
        "--json",
    ];
    let out = stdout(&args);
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["layouts"], "random", "{r}");
    assert_eq!(r["episodes"], 3);
    let ts = r["tasks"].as_array().unwrap();
    assert_eq!(ts[0]["plan"], "learned", "{r}");
    assert_ne!(ts[1]["plan"], "learned", "{r}");
    for t in ts {
        let n = ["satisfied", "falsified", "timeout"].map(|k| t[k].as_u64().unwrap());
        assert_eq!(n.iter().sum::<u64>(), 3, "{t}");
        assert!(t["optimal_steps"].as_u64().is_some(), "{t}");
        for k in ["success", "violation", "mean_score"] {
            let x = t[k].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&x), "{k} {t}");
        }
        assert_eq!(t["mean_steps"].is_null(), t["satisfied"] == 0, "{t}");
        assert_eq!(
            t["optimal_mean_steps"].is_null(),
            t["satisfied"] == 0,
            "{t}"
        );
    }
    // Deterministic: the same evaluation again gives the same episodes.
    let again: serde_json::Value = serde_json::from_str(&stdout(&args)).unwrap();
    assert_eq!(again["tasks"], r["tasks"]);
    let err = stderr_of_failure(&[
        "eval",
        "--load",
        run,
        "--tasks",
        tasks,
        "--compose",
        "relaxed",
    ]);
    assert!(err.contains("rollouts under the safe rule"), "{err}");
}

#[test]
fn the_shipped_zones_agent_composes_a_new_task_on_new_layouts() {
    // models/zones: the weights of a run over the 20 primitives of zones-train on
    // random layouts; `F (red & F blue)` is none of them, so it is composed by
    // rollouts, on layouts of the evaluation stream.
    let dir = tempfile::tempdir().unwrap();
    let tasks = dir.path().join("new.ltl");
    std::fs::write(&tasks, "F (red & F blue)\n").unwrap();
    let shipped = format!("{}/models/zones", env!("CARGO_MANIFEST_DIR"));
    let json = stdout(&[
        "eval",
        "--load",
        &shipped,
        "--tasks",
        tasks.to_str().unwrap(),
        "--episodes",
        "4",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["layouts"], "random", "{json}");
    assert_eq!(v["violation"], 0.0, "{json}");
    let t = &v["tasks"][0];
    assert_eq!(t["plan"], "composed", "{json}");
    assert_eq!(t["satisfied"], 4, "{json}");
    // Never faster than the exact optimum of its layouts.
    assert!(
        t["mean_steps"].as_f64().unwrap() >= t["optimal_mean_steps"].as_f64().unwrap(),
        "{json}"
    );
}
