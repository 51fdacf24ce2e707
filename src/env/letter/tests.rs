//! Tests of the letter world: moves, observation, label, episode end, state
//! saving, and the exact optimum against brute force.

use super::*;
use crate::eval::optimal::optimal_steps;
use crate::ltl::{parse_formula, Alphabet, Automaton, Names, StateId, Store};

fn grid(rows: [&str; 7]) -> Layout {
    Layout::parse(&rows.join("\n")).unwrap()
}

fn features(w: &LetterWorld) -> Vec<f32> {
    let mut f = vec![f32::NAN; NUM_FEATURES];
    w.features(&mut f);
    f
}

#[test]
fn steps_wrap_in_all_four_directions() {
    let mut w = LetterWorld::with_layout(Layout::random(1));
    w.reset(0);
    assert_eq!(w.position(), START);
    w.step(&UP);
    assert_eq!((w.position(), w.state_index()), ((6, 0), 42));
    w.step(&LEFT);
    assert_eq!((w.position(), w.state_index()), ((6, 6), 48));
    w.step(&DOWN);
    assert_eq!((w.position(), w.state_index()), ((0, 6), 6));
    w.step(&RIGHT);
    assert_eq!(w.position(), START);
    w.step(&7);
    assert_eq!((w.position(), w.steps()), (START, 5));
    assert_eq!(w.action_space(), ActionSpace::Discrete(4));
}

#[test]
fn the_observation_is_one_hot_around_the_agent_and_shifts_with_it() {
    let l = Layout::random(11);
    let mut w = LetterWorld::with_layout(l);
    w.reset(0);
    for a in [RIGHT, RIGHT, DOWN, UP, LEFT, UP, UP, RIGHT] {
        let before = features(&w);
        let (ar, ac) = w.position();
        assert!(before.iter().all(|&x| x == 0.0 || x == 1.0));
        assert_eq!(before.iter().filter(|&&x| x == 1.0).count(), 25);
        let agent = &before[AGENT_CHANNEL * CELLS..];
        assert_eq!(agent.iter().sum::<f32>(), 1.0);
        assert_eq!(agent[CENTRE.0 * SIZE + CENTRE.1], 1.0);
        for (ch, &letter) in LETTERS.iter().enumerate() {
            let bits = &before[ch * CELLS..(ch + 1) * CELLS];
            assert_eq!(bits.iter().sum::<f32>(), 2.0, "{letter}");
            for (r, c) in l.cells_of(letter) {
                let view = ((r + 10 - ar) % 7, (c + 10 - ac) % 7);
                assert_eq!(before[feature_index(ch, view.0, view.1)], 1.0);
            }
        }
        // The letter under the agent is at the centre of its channel.
        if let Some(ch) = w.label().props().next() {
            assert_eq!(before[feature_index(ch.0 as usize, 3, 3)], 1.0);
        }
        w.step(&a);
        let after = features(&w);
        let (dr, dc) = match a {
            UP => (6, 0),
            DOWN => (1, 0),
            LEFT => (0, 6),
            _ => (0, 1),
        };
        // After a move by (dr, dc), view cell v shows what view cell v + d showed.
        for ch in 0..LETTERS.len() {
            for r in 0..SIZE {
                for c in 0..SIZE {
                    let was = feature_index(ch, (r + dr) % 7, (c + dc) % 7);
                    assert_eq!(after[feature_index(ch, r, c)], before[was], "{a} {ch}");
                }
            }
        }
    }
    // A short buffer takes what fits.
    let mut short = [9.0f32; 3];
    w.features(&mut short);
    assert_eq!(w.num_features(), 637);
    assert!(short.iter().all(|&x| x == 0.0 || x == 1.0));
}

#[test]
fn the_label_is_the_letter_under_the_agent() {
    let l = Layout::random(4);
    let mut w = LetterWorld::with_layout(l);
    let v = vocab();
    assert_eq!(v.len(), 12);
    for (i, letter) in LETTERS.iter().enumerate() {
        assert_eq!(v.lookup(&letter.to_string()), Some(Prop(i as u8)));
        assert_eq!(letter_prop(*letter), Some(Prop(i as u8)));
    }
    assert_eq!(w.reset(3), Label::EMPTY);
    for s in 0..CELLS {
        assert!(w.set_state(s));
        let want = l
            .letter(s / 7, s % 7)
            .map_or("{}".to_string(), |c| c.to_string());
        assert_eq!(v.format_label(w.label()), want, "cell {s}");
        assert_eq!(w.state_label(s), w.label());
    }
    assert!(!w.set_state(CELLS));
    let ls = w.labels();
    assert_eq!(ls.len(), 13);
    assert_eq!(ls[0], Label::EMPTY);
}

#[test]
fn episodes_truncate_on_the_seventy_fifth_step() {
    let mut w = LetterWorld::new();
    w.reset(9);
    for t in 1..TIME_LIMIT {
        let s = w.step(&(t as usize % 4));
        assert!(!s.truncated && !s.terminated, "step {t}");
    }
    let s = w.step(&0);
    assert!(s.truncated && !s.terminated);
    assert!(w.step(&0).truncated);
    w.reset(9);
    assert_eq!(w.steps(), 0);
    assert!(!w.step(&0).truncated);
    assert!(!w.is_dead_end());
}

#[test]
fn a_random_world_draws_the_seeds_layout_and_a_fixed_one_keeps_its_own() {
    let mut w = LetterWorld::new();
    assert!(!w.fixed_layout());
    assert_eq!(*w.layout(), Layout::random(0));
    for seed in [5, 6, 5] {
        w.reset(seed);
        assert_eq!(*w.layout(), Layout::random(seed));
    }
    let mut f = LetterWorld::with_layout(Layout::random(5));
    assert!(f.fixed_layout());
    f.reset(6);
    assert_eq!(*f.layout(), Layout::random(5));
    let fork = f.fork().unwrap();
    assert_eq!(*fork.layout(), *f.layout());
}

#[test]
fn the_state_saves_and_loads_back() {
    let mut w = LetterWorld::new();
    w.reset(17);
    for a in [RIGHT, DOWN, DOWN] {
        w.step(&a);
    }
    let mut buf = Vec::new();
    w.save_state(&mut buf).unwrap();
    let mut other = LetterWorld::new();
    other.reset(3);
    assert!(other.load_state(&mut buf.as_slice()).unwrap());
    assert_eq!(
        (other.layout(), other.position(), other.steps()),
        (w.layout(), (2, 1), 3)
    );
    assert_eq!(features(&other), features(&w));
    let mut fixed = LetterWorld::with_layout(Layout::random(18));
    let e = fixed.load_state(&mut buf.as_slice()).unwrap_err();
    assert!(e.to_string().contains("another layout"), "{e}");
    let mut same = LetterWorld::with_layout(Layout::random(17));
    assert!(same.load_state(&mut buf.as_slice()).unwrap());
}

#[test]
fn the_model_moves_like_the_world() {
    let mut w = LetterWorld::with_layout(Layout::random(2));
    assert_eq!(
        (Model::num_states(&w), w.num_actions(), w.start_state()),
        (49, 4, 0)
    );
    let mut out = Vec::new();
    for s in 0..CELLS {
        for a in 0..4 {
            out.clear();
            w.successors(s, a, &mut out);
            w.set_state(s);
            w.step(&a);
            assert_eq!(out, vec![(w.state_index(), 1.0)]);
        }
    }
    out.clear();
    w.successors(49, 0, &mut out);
    w.successors(0, 4, &mut out);
    assert!(out.is_empty());
}

/// The tasks of the optimum tests, their automaton, and the world's vocabulary.
fn tasks(texts: &[&str]) -> (Automaton, Vec<StateId>) {
    let vocab = vocab();
    let mut store = Store::new();
    let fs: Vec<_> = texts
        .iter()
        .map(|t| parse_formula(t, &mut Names::Known(&vocab), &mut store).unwrap())
        .collect();
    let labels = LetterWorld::new().labels();
    let a = Automaton::build(&mut store, &vocab, &fs, &Alphabet::Labels(labels)).unwrap();
    let ts = a.tasks().to_vec();
    (a, ts)
}

/// The fewest steps to `true` over every sequence of at most `depth` actions.
fn brute_force(
    l: &Layout,
    a: &Automaton,
    q: StateId,
    pos: (usize, usize),
    depth: u32,
) -> Option<u32> {
    if depth == 0 {
        return None;
    }
    let mut best: Option<u32> = None;
    for act in 0..4 {
        let next = moved(pos, act);
        let found = match a.step(q, l.label(next.0, next.1)) {
            Some(Automaton::TRUE) => Some(1),
            None | Some(Automaton::FALSE) => None,
            Some(q2) => brute_force(l, a, q2, next, depth - 1).map(|d| d + 1),
        };
        best = match (best, found) {
            (Some(b), Some(f)) => Some(b.min(f)),
            (b, f) => b.or(f),
        };
    }
    best
}

/// Replays `actions` from the start: the automaton state after each step.
fn replay(l: &Layout, a: &Automaton, task: StateId, actions: &[usize]) -> Vec<StateId> {
    let mut q = a.step(task, Label::EMPTY).unwrap();
    path_of(actions)[1..]
        .iter()
        .map(|&(r, c)| {
            q = a.step(q, l.label(r, c)).unwrap();
            q
        })
        .collect()
}

const TASKS: [&str; 9] = [
    "F a",
    "F (a & F b)",
    "F a & F b",
    "!a U b",
    "F (c & F (d & F e))",
    "!(a | b | c) U (d & F e)",
    "F (a & X b)",
    "!a U (b & F c)",
    "F (k & X (l & F a))",
];

/// Checks the path, `optimal_steps` and brute force up to `depth` agree.
fn check(l: &Layout, depth: u32) {
    let (a, ts) = tasks(&TASKS);
    let world = LetterWorld::with_layout(*l);
    for (text, &t) in TASKS.iter().zip(&ts) {
        let path = optimal_path(l, &a, t);
        let steps = optimal_steps(&world, &a, t);
        assert_eq!(
            path.as_ref().map(|p| p.len() as u32),
            steps,
            "{text} on {l:?}"
        );
        let brute = brute_force(l, &a, a.step(t, Label::EMPTY).unwrap(), START, depth);
        match steps {
            Some(s) if s <= depth => assert_eq!(brute, Some(s), "{text} on {l:?}"),
            _ => assert_eq!(brute, None, "{text} on {l:?}"),
        }
        if let Some(p) = path {
            let qs = replay(l, &a, t, &p);
            assert_eq!(qs.last(), Some(&Automaton::TRUE), "{text} on {l:?}");
            assert!(qs[..qs.len() - 1]
                .iter()
                .all(|&q| !Automaton::is_terminal(q)));
        }
    }
}

#[test]
fn the_exact_optimum_matches_brute_force_on_small_layouts() {
    let small = [
        grid([
            ".a.....", ".......", ".......", "...b...", ".......", ".......", ".......",
        ]),
        grid([
            "......b", ".......", ".......", ".......", ".......", ".......", "a......",
        ]),
        grid([
            ".ab....", "c......", "d......", ".......", "....e..", ".......", "l.....k",
        ]),
        grid([
            ".......", ".......", ".......", "...a...", ".......", ".......", ".......",
        ]),
        grid([
            ".bbb...", "b.....a", "b......", ".......", ".......", ".......", "b......",
        ]),
    ];
    for l in &small {
        check(l, 9);
    }
    // Known optima: `F a` one step right; `F (a & F b)` then down-right to (3, 3).
    let (a, ts) = tasks(&TASKS[..2]);
    assert_eq!(optimal_path(&small[0], &a, ts[0]), Some(vec![RIGHT]));
    assert_eq!(optimal_path(&small[0], &a, ts[1]).map(|p| p.len()), Some(6));
    // Wrapping is the short way: `a` at (6, 0) is one step up from the start.
    assert_eq!(optimal_path(&small[1], &a, ts[0]), Some(vec![UP]));
    // `b` walls in the left and top of the start; `!a U b` is one step.
    let (a2, ts2) = tasks(&["!a U b", "!b U a"]);
    assert_eq!(
        optimal_path(&small[4], &a2, ts2[0]).map(|p| p.len()),
        Some(1)
    );
    // `a` at (1, 6) is reached without `b` only through (0, 6): left, down.
    assert_eq!(optimal_path(&small[4], &a2, ts2[1]), Some(vec![LEFT, DOWN]));
}

#[test]
fn the_exact_optimum_matches_brute_force_on_random_layouts() {
    for seed in 0..6 {
        check(&Layout::random(seed), 7);
    }
}

#[test]
fn the_bfs_path_and_optimal_steps_agree_over_many_layouts() {
    let (a, ts) = tasks(&TASKS);
    for seed in 0..300 {
        let l = Layout::random(seed);
        let w = LetterWorld::with_layout(l);
        for &t in &ts {
            let p = optimal_path(&l, &a, t).map(|p| p.len() as u32);
            assert_eq!(p, optimal_steps(&w, &a, t), "seed {seed}");
        }
    }
    // Every letter of a benchmark layout is within reach: `F x` always holds.
    let texts: Vec<String> = LETTERS.iter().map(|l| format!("F {l}")).collect();
    let (a, ts) = tasks(&texts.iter().map(String::as_str).collect::<Vec<_>>());
    for seed in 0..300 {
        let l = Layout::random(seed);
        for &t in &ts {
            assert!(optimal_path(&l, &a, t).is_some_and(|p| p.len() <= 12));
        }
    }
}

#[test]
fn the_first_choice_is_the_letter_entered_and_a_trap_is_seen() {
    // `a` is one step away, `b` two; `c` is one step past `b` but three past `a`.
    let l = grid([
        ".a.....", ".......", "b......", "c......", ".......", ".......", ".......",
    ]);
    let (a, ts) = tasks(&["F (a & F c) | F (b & F c)", "F c"]);
    assert_eq!(optimal_path(&l, &a, ts[0]).map(|p| p.len()), Some(3));
    let via_b = [(0, 0), (1, 0), (2, 0), (3, 0)];
    let via_a = [(0, 0), (0, 1), (1, 1), (2, 1), (3, 1), (3, 0)];
    let optimum = |t| optimal_path(&l, &a, t).map(|p| p.len());
    let chosen = |cells: &[(usize, usize)]| first_choice(&l, &a, ts[0], cells, optimum(ts[0]));
    let best = FirstChoice {
        optimal: true,
        trap: true,
    };
    assert_eq!(chosen(&via_b), Some(best));
    assert_eq!(
        chosen(&via_a),
        Some(FirstChoice {
            optimal: false,
            ..best
        })
    );
    // A path that never progresses the task has no choice.
    assert_eq!(chosen(&[(0, 0), (1, 0)]), None);
    // `F c` alone: the nearest `c` is the optimal choice, no trap.
    let only = first_choice(&l, &a, ts[1], &via_b, optimum(ts[1])).unwrap();
    assert_eq!((only.optimal, only.trap), (true, false));
}
