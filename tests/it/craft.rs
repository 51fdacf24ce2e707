//! The craft world, the exact optimal search and the CLI on top of them.

use std::process::{Command, Stdio};

use proptest::prelude::*;

use lpopl::env::craft::{
    vocab, CraftConfig, CraftMap, CraftWorld, AT_SHELTER, GOT_GRASS, GOT_IRON, IS_NIGHT,
    USED_TOOLSHED,
};
use lpopl::env::{Env, Model};
use lpopl::eval::optimal::{optimal_steps, optimal_value};
use lpopl::ltl::{parse_formula, Alphabet, Automaton, FormulaId, Label, Names, Store};

const UP: usize = 0;
const RIGHT: usize = 1;
const DOWN: usize = 2;
const LEFT: usize = 3;

fn map0(clock: bool, slip: f64) -> CraftWorld {
    CraftWorld::new(CraftMap::load("0").unwrap(), CraftConfig { clock, slip }).unwrap()
}

fn automaton(tasks: &[&str]) -> Automaton {
    let vocab = vocab();
    let mut store = Store::new();
    let fs: Vec<_> = tasks
        .iter()
        .map(|t| parse_formula(t, &mut Names::Known(&vocab), &mut store).unwrap())
        .collect();
    Automaton::build(&mut store, &vocab, &fs, &Alphabet::AllLabels).unwrap()
}

#[test]
fn labels_on_hand_checked_cells_of_map_0() {
    let mut w = map0(false, 0.0);
    assert_eq!(w.reset(0), Label::EMPTY);
    assert_eq!(w.position(), (10, 10));
    assert_eq!(w.step(&RIGHT).label, Label::single(AT_SHELTER));
    w.reset(0);
    w.step(&DOWN);
    w.step(&DOWN);
    let s = w.step(&DOWN);
    assert_eq!(
        (w.position(), s.label),
        ((13, 10), Label::single(USED_TOOLSHED))
    );
    assert!(!s.terminated && !s.truncated && !w.is_dead_end());
    w.reset(0);
    for _ in 0..5 {
        w.step(&LEFT);
    }
    assert_eq!(
        (w.position(), w.label()),
        ((10, 5), Label::single(GOT_GRASS))
    );
    w.step(&LEFT);
    assert_eq!(w.label(), Label::single(GOT_IRON));
    // Walk into the left wall: the agent stays at column 1.
    for _ in 0..10 {
        w.step(&LEFT);
    }
    assert_eq!(w.position(), (10, 1));
    assert_eq!(w.state_index(), 10 * 21 + 1);
    // An action out of range leaves the agent in place.
    w.step(&7);
    assert_eq!(w.position(), (10, 1));
}

#[test]
fn features_on_hand_checked_positions_of_map_0() {
    let mut w = map0(true, 0.0);
    w.reset(0);
    let objects = 5 * 3 + 2 * 5 + 45;
    assert_eq!(w.num_features(), objects + 1);
    let mut f = vec![-1.0; w.num_features()];
    w.features(&mut f);
    // Row-major: c at (2,9), g at (3,3), d at (3,7), a at (3,11), f at (3,13).
    assert_eq!(&f[..5], &[9.0, 14.0, 10.0, 8.0, 10.0]);
    // The last object is f at (19,8); then the hours until sunset at hour 12.
    assert_eq!(f[objects - 1], 11.0);
    assert_eq!(f[objects], 10.0);
    w.step(&UP);
    w.features(&mut f);
    assert_eq!(&f[..2], &[8.0, 13.0]);
    assert_eq!(f[objects], 9.0);
    // Without the clock there is no time feature.
    assert_eq!(map0(false, 0.0).num_features(), objects);
}

#[test]
fn clock_turns_to_night_after_ten_steps() {
    let mut w = map0(true, 0.0);
    w.reset(0);
    assert_eq!(w.hour(), Some(12));
    let mut f = vec![0.0; w.num_features()];
    let last = f.len() - 1;
    for step in 1..=24 {
        let s = w.step(&UP);
        let hour = (12 + step) % 24;
        assert_eq!(w.hour(), Some(hour as u8));
        assert_eq!(
            s.label.contains(IS_NIGHT),
            !(5..=21).contains(&hour),
            "hour {hour}"
        );
        w.features(&mut f);
        let want = if (4..=21).contains(&hour) {
            22 - hour
        } else {
            0
        };
        assert_eq!(f[last], want as f32, "hour {hour}");
        let (r, c) = w.position();
        assert_eq!(w.state_index(), (r * 21 + c) * 24 + hour);
    }
    // Hour 22 is the first night hour: ten steps after reset.
    w.reset(0);
    for _ in 0..9 {
        w.step(&UP);
    }
    assert!(!w.label().contains(IS_NIGHT));
    assert!(w.step(&UP).label.contains(IS_NIGHT));
    assert_eq!(map0(false, 0.0).hour(), None);
}

#[test]
fn same_seed_same_rollout_with_slip() {
    let rollout = |seed| {
        let mut w = map0(true, 0.3);
        w.reset(seed);
        (0..300)
            .map(|i| {
                w.step(&(i % 4));
                w.state_index()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(rollout(5), rollout(5));
    assert_ne!(rollout(5), rollout(6));
    // Without slip the actions are followed exactly.
    let mut w = map0(false, 0.0);
    w.reset(1);
    w.step(&UP);
    assert_eq!(w.position(), (9, 10));
}

#[test]
fn optimal_of_obvious_tasks_on_map_0() {
    let w = map0(false, 0.0);
    let a = automaton(&["F a", "F s", "F (a & F b)", "!a", "a", "F (a & b)"]);
    let steps: Vec<_> = a
        .tasks()
        .iter()
        .map(|&t| optimal_steps(&w, &a, t))
        .collect();
    // The nearest tree is at (14,11): 4 down, 1 right. A shelter cell is right of
    // the start. Tree then the toolshed at (13,10): 5 + 2. `!a` holds at the start,
    // `a` fails there, and no cell is a tree and a toolshed.
    assert_eq!(steps, [Some(5), Some(1), Some(7), Some(0), None, None]);
    let v = optimal_value(&w, &a, a.tasks()[2], 0.9);
    assert!((v - 0.9f64.powi(6)).abs() < 1e-12);
    assert_eq!(optimal_value(&w, &a, a.tasks()[3], 0.9), 1.0);
    assert_eq!(optimal_value(&w, &a, a.tasks()[4], 0.9), 0.0);
}

#[test]
fn the_clock_counts_in_the_optimal_search() {
    let w = map0(true, 0.0);
    let a = automaton(&[
        "(is_night -> s) U (d & (is_night -> s))",
        "F (is_night & a)",
    ]);
    // Grass at (10,5) is 5 steps away, reached in daylight.
    assert_eq!(optimal_steps(&w, &a, a.tasks()[0]), Some(5));
    // The first night step is the tenth; a tree at (3,11) is 8 away, step off and on.
    assert_eq!(optimal_steps(&w, &a, a.tasks()[1]), Some(10));
}

/// A small map: a 5×5 interior with a few walls and objects a, b, c.
fn small_map() -> impl Strategy<Value = CraftMap> {
    (proptest::collection::vec(0u8..10, 25), 0usize..25).prop_map(|(cells, agent)| {
        let mut text = String::from("XXXXXXX\n");
        for r in 0..5 {
            text.push('X');
            for c in 0..5 {
                let i = r * 5 + c;
                text.push(if i == agent {
                    'A'
                } else {
                    match cells[i] {
                        0 => 'a',
                        1 => 'b',
                        2 => 'c',
                        3 => 'X',
                        _ => ' ',
                    }
                });
            }
            text.push_str("X\n");
        }
        text.push_str("XXXXXXX\n");
        CraftMap::parse(&text, "proptest").unwrap()
    })
}

/// The fewest actions after which progressing `f0` over the labels gives `true`,
/// by trying every action sequence of length up to `depth`, shortest first.
fn brute_force(world: &CraftWorld, store: &mut Store, f0: FormulaId, depth: u32) -> Option<u32> {
    let mut w = world.clone();
    let f = store.progress(f0, w.reset(0));
    if f == Store::TRUE {
        return Some(0);
    }
    for d in 1..=depth {
        for seq in 0..4usize.pow(d) {
            let mut w = world.clone();
            w.reset(0);
            let mut g = f;
            let mut code = seq;
            for _ in 0..d {
                g = store.progress(g, w.step(&(code % 4)).label);
                code /= 4;
                if g == Store::FALSE || g == Store::TRUE {
                    break;
                }
            }
            if g == Store::TRUE {
                return Some(d);
            }
        }
    }
    None
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn optimal_steps_agree_with_brute_force(
        map in small_map(),
        letters in proptest::collection::vec(0usize..3, 1..=3),
    ) {
        let names = ['a', 'b', 'c'];
        let mut text = String::new();
        for (i, &l) in letters.iter().enumerate() {
            if i + 1 == letters.len() {
                text.push_str(&format!("F {}", names[l]));
            } else {
                text.push_str(&format!("F ({} & ", names[l]));
            }
        }
        text.push_str(&")".repeat(letters.len() - 1));
        let vocab = vocab();
        let mut store = Store::new();
        let f = parse_formula(&text, &mut Names::Known(&vocab), &mut store).unwrap();
        let a = Automaton::build(&mut store, &vocab, &[f], &Alphabet::AllLabels).unwrap();
        let w = CraftWorld::new(map, CraftConfig::default()).unwrap();
        let fast = optimal_steps(&w, &a, a.tasks()[0]);
        let depth = 7;
        let slow = brute_force(&w, &mut store, f, depth);
        match fast {
            Some(t) if t <= depth => prop_assert_eq!(slow, Some(t), "{}", text),
            _ => prop_assert_eq!(slow, None, "{}", text),
        }
    }
}

fn lpopl(args: &[&str], stdin: &str) -> (i32, String, String) {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_lpopl"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The child may exit before reading everything: ignore a broken pipe.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn cli_optimal_json_has_one_entry_per_task_in_order() {
    let (code, out, err) = lpopl(
        &["optimal", "--tasks", "sequence", "--map", "0", "--json"],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let tasks = v["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 10);
    assert_eq!(tasks[0]["formula"], "F (got_wood & F used_toolshed)");
    let steps: Vec<u64> = tasks.iter().map(|t| t["steps"].as_u64().unwrap()).collect();
    assert_eq!(steps, [7, 8, 15, 13, 18, 22, 19, 20, 31, 25]);
    for (t, s) in tasks.iter().zip(&steps) {
        let value = t["value"].as_f64().unwrap();
        assert!((value - 0.9f64.powi(*s as i32 - 1)).abs() < 1e-12);
        assert_eq!(t.as_object().unwrap().len(), 3);
    }
}

#[test]
fn cli_errors_exit_with_one() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.ltl");
    std::fs::write(&bad, "F (a & F zz)\n").unwrap();
    let (code, _, err) = lpopl(
        &["optimal", "--tasks", bad.to_str().unwrap(), "--map", "0"],
        "",
    );
    assert_eq!(code, 1);
    assert!(err.contains("zz"), "{err}");
    let (code, _, err) = lpopl(
        &["optimal", "--tasks", "sequence", "--map", "/no/map.txt"],
        "",
    );
    assert_eq!(code, 1);
    assert!(err.contains("/no/map.txt"), "{err}");
    let ragged = dir.path().join("ragged.txt");
    std::fs::write(&ragged, "XXXX\nXA X\nXX\nXXXX\n").unwrap();
    let (code, _, err) = lpopl(&["map", "show", ragged.to_str().unwrap()], "");
    assert_eq!(code, 1);
    assert!(err.contains(":3:3: ragged"), "{err}");
}

/// Regression: a missing map printed its cause twice ("No such file or directory
/// (os error 2): No such file or directory (os error 2)") and did not say which maps
/// are built in.
#[test]
fn cli_missing_map_or_task_file_says_its_cause_once_and_names_the_built_ins() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("runs");
    let out = out.to_str().unwrap();
    let map_11 = "error: cannot load map `11`: 11: no such file, and not a built-in map \
                  (the built-in maps are 0-9)\n";
    let nosuch = "error: cannot load tasks `nosuch`: nosuch: no such file, and not a \
                  built-in task set (the built-in sets are sequence, interleaving, safety, \
                  zones-sequence, zones-interleaving, zones-avoidance, zones-train, letter-train, letter-train-pairs, recurrence)\n";
    let cases: &[(&[&str], &str)] = &[
        (&["optimal", "--tasks", "sequence", "--map", "11"], map_11),
        (&["optimal", "--tasks", "nosuch", "--map", "0"], nosuch),
        (
            &["train", "--map", "11", "--learner", "tabular", "--out", out],
            map_11,
        ),
        (
            &[
                "train",
                "--tasks",
                "nosuch",
                "--learner",
                "tabular",
                "--out",
                out,
            ],
            nosuch,
        ),
        (&["map", "show", "11"], map_11),
    ];
    for (args, want) in cases {
        let (code, stdout, err) = lpopl(args, "");
        assert_eq!((code, stdout.as_str()), (1, ""), "{args:?}: {err}");
        assert_eq!(err, *want, "{args:?}");
    }
    assert!(
        !dir.path().join("runs").exists(),
        "a failed run left a folder"
    );
    // Any other I/O error is said once too, with its cause.
    let d = dir.path().to_str().unwrap();
    let (code, _, err) = lpopl(&["optimal", "--tasks", "sequence", "--map", d], "");
    assert_eq!(code, 1);
    assert!(
        err.starts_with(&format!(
            "error: cannot load map `{d}`: cannot read map file {d}: "
        )),
        "{err}"
    );
    let cause = err.rsplit(": ").next().unwrap().trim_end();
    assert_eq!(err.matches(cause).count(), 1, "{err}");
}

#[test]
fn cli_play_is_driven_by_a_pipe_and_survives_eof() {
    // Down 4 and right 1 is the tree; then up 1, left 1 is the toolshed.
    let (code, out, err) = lpopl(
        &["play", "--map", "0", "--task", "F (a & F b)"],
        "ssss\ndwa\n",
    );
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("task satisfied"), "{out}");
    assert!(out.contains("reward 1"), "{out}");
    let (code, out, _) = lpopl(
        &["play", "--map", "0", "--tasks", "safety", "--index", "0"],
        "wx",
    );
    assert_eq!(code, 0);
    assert!(
        out.contains("hour 13") && out.contains("end of input"),
        "{out}"
    );
    let (code, out, _) = lpopl(&["play", "--map", "0", "--task", "F a"], "");
    assert_eq!(code, 0);
    assert!(out.contains("end of input"), "{out}");
}

#[test]
fn cli_map_generate_is_a_valid_map_and_show_writes_svg() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.txt");
    let p = path.to_str().unwrap();
    let (code, _, err) = lpopl(&["map", "generate", "--seed", "4", "-o", p], "");
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        CraftMap::load(p).unwrap(),
        lpopl::env::generate::generate(4)
    );
    let svg = dir.path().join("m.svg");
    let (code, out, _) = lpopl(&["map", "show", p, "--svg", svg.to_str().unwrap()], "");
    assert_eq!(code, 0);
    assert!(out.contains("s shelter"));
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let d = dir.path().to_str().unwrap();
    let (code, out, _) = lpopl(
        &[
            "map",
            "adversarial",
            "--candidates",
            "10",
            "--keep",
            "2",
            "--out",
            d,
        ],
        "",
    );
    assert_eq!(code, 0);
    assert_eq!(out.lines().count(), 3, "{out}");
    assert!(CraftMap::load(dir.path().join("adversarial_1.txt").to_str().unwrap()).is_ok());
}

#[test]
fn model_start_state_matches_the_env() {
    for clock in [false, true] {
        let mut w = map0(clock, 0.0);
        w.reset(0);
        assert_eq!(w.start_state(), w.state_index());
        assert_eq!(w.state_label(w.start_state()), w.label());
        assert_eq!(Model::num_states(&w), 441 * if clock { 24 } else { 1 });
    }
}
