use super::optimum::{optimum, reach, replay};
use super::reference::{pursuit, reference, steps_of};
use super::*;
use crate::ltl::{parse_formula, Alphabet, Automaton, Names, Store};

fn layout(text: &str) -> Layout {
    Layout::parse("test", text).unwrap()
}

fn world(text: &str) -> ZonesWorld {
    ZonesWorld::new(layout(text))
}

/// The automaton of one formula over the zones' colours, and its task state.
fn automaton(formula: &str) -> (Automaton, usize) {
    let v = vocab();
    let mut store = Store::new();
    let f = parse_formula(formula, &mut Names::Known(&v), &mut store).unwrap();
    let a = Automaton::build(&mut store, &v, &[f], &Alphabet::AllLabels).unwrap();
    let t = a.tasks()[0];
    (a, t)
}

#[test]
fn builtin_layouts_load_and_do_not_overlap() {
    for i in 0..BUILTIN.len() {
        let l = Layout::load(&i.to_string()).unwrap();
        assert!(!l.overlaps(), "layout {i}");
        assert!(l.zones.len() >= 8);
        for c in 0..4u8 {
            assert!(l.zones.iter().any(|z| z.colour == Colour(c)), "layout {i}");
        }
        assert_eq!(label_at(&l, l.start.0, l.start.1), Label::EMPTY);
        // Printed and read back, the same layout.
        assert_eq!(Layout::parse("again", &l.to_string()).unwrap(), l);
    }
}

#[test]
fn random_layouts_are_valid_and_the_same_for_a_seed() {
    for seed in 0..50 {
        let l = Layout::random(seed);
        assert_eq!(l, Layout::load(&format!("random:{seed}")).unwrap());
        assert_eq!(l.zones.len(), 8);
        assert!(!l.overlaps());
        for (i, a) in l.zones.iter().enumerate() {
            assert!(a.x.abs() + a.r <= HALF && a.y.abs() + a.r <= HALF);
            for b in &l.zones[i + 1..] {
                assert!((a.x - b.x).hypot(a.y - b.y) >= a.r + b.r + 0.1 - 1e-12);
            }
            assert!((a.x - l.start.0).hypot(a.y - l.start.1) >= a.r + 0.1 - 1e-12);
        }
    }
    assert_ne!(Layout::random(1), Layout::random(2));
}

#[test]
fn broken_layout_files_name_the_line() {
    let err = |text: &str| Layout::parse("f.zones", text).unwrap_err().to_string();
    assert_eq!(
        err("start 0 0\nzone red 0.5 0.5 0.2\nzone purple 0 0 0.1\n"),
        "f.zones:3: unknown colour `purple` (the colours are red, green, blue, yellow)"
    );
    assert_eq!(
        err("# c\nstart 0 nan\n"),
        "f.zones:2: y `nan` is not a finite number"
    );
    assert_eq!(
        err("start 0 1.5\n"),
        "f.zones:1: y 1.5 is outside the plane [-1, 1]"
    );
    assert_eq!(
        err("start 0 0\nzone red 0 0 0\n"),
        "f.zones:2: radius 0 is not in (0, 1]"
    );
    assert_eq!(
        err("start 0 0\nzone red 0 0\n"),
        "f.zones:2: expected `zone COLOUR X Y R`"
    );
    assert_eq!(
        err("start 0 0\nstart 1 1\n"),
        "f.zones:2: a second `start` (a layout has one)"
    );
    assert!(err("wall 0 0\n").starts_with("f.zones:1: unknown item `wall`"));
    assert_eq!(err("zone red 0 0 0.2\n"), "f.zones: no `start X Y` line");
    assert_eq!(
        err("start 0 0\n"),
        "f.zones: no zones (add `zone COLOUR X Y R` lines)"
    );
    let e = Layout::load("random:x").unwrap_err().to_string();
    assert!(e.contains("after `random:` comes a seed"), "{e}");
    let e = Layout::load("/no/such/layout").unwrap_err().to_string();
    assert!(
        e.starts_with("cannot read layout file /no/such/layout"),
        "{e}"
    );
}

#[test]
fn colours_read_by_name_and_alias() {
    assert_eq!(Colour::from_name("blue"), Some(Colour(2)));
    assert_eq!(Colour::from_name("y"), Some(Colour(3)));
    assert_eq!(Colour::from_name("bl"), None);
    let v = vocab();
    assert_eq!(v.lookup("g"), Some(GREEN));
    assert_eq!(v.name(YELLOW), "yellow");
}

#[test]
fn the_robot_accelerates_to_max_speed_and_stops_at_walls() {
    let mut w = world("start 0 0\nzone red 0.5 0.5 0.1\n");
    w.reset(0);
    w.step(&[1.0, 0.0]).unwrap();
    assert!((w.velocity().0 - RESPONSE * MAX_SPEED).abs() < 1e-15);
    assert!((w.position().0 - RESPONSE * MAX_SPEED).abs() < 1e-15);
    for _ in 0..30 {
        w.step(&[1.0, 0.0]).unwrap();
        assert!(w.velocity().0 <= MAX_SPEED);
    }
    // At the east wall: x is 1, the velocity towards it 0.
    assert_eq!(w.position().0, HALF);
    assert_eq!(w.velocity().0, 0.0);
    // A diagonal command is scaled to length 1: no faster than a straight one.
    let mut w = world("start 0 0\nzone red 0.5 0.5 0.1\n");
    for _ in 0..5 {
        w.step(&[1.0, 1.0]).unwrap();
    }
    let (vx, vy) = w.velocity();
    assert!(vx.hypot(vy) <= MAX_SPEED + 1e-15);
    assert!((vx - vy).abs() < 1e-15);
    // Components beyond [-1, 1] are clamped: [5, 0] is [1, 0].
    let (mut a, mut b) = (w.fork(), w.fork());
    a.step(&[5.0, 0.0]).unwrap();
    b.step(&[1.0, 0.0]).unwrap();
    assert_eq!(a.position(), b.position());
}

#[test]
fn bad_actions_are_errors_and_move_nothing() {
    let mut w = world("start 0 0\nzone red 0.5 0.5 0.1\n");
    w.step(&[0.5, 0.5]).unwrap();
    let (p, v) = (w.position(), w.velocity());
    let e = w.step(&[0.0, f32::INFINITY]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "action component 1 is inf: a zones action must be finite"
    );
    let e = w.step(&[f32::NAN, 0.0]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "action component 0 is NaN: a zones action must be finite"
    );
    assert_eq!(w.step(&[1.0]).unwrap_err(), ActionError::Length(1));
    assert_eq!(
        ActionError::Length(3).to_string(),
        "a zones action has 2 components (a velocity command), not 3"
    );
    assert_eq!((w.position(), w.velocity()), (p, v));
}

#[test]
fn labels_are_the_colours_the_robot_stands_in() {
    let mut w = world("start 0 0\nzone red 0.35 0 0.2\nzone blue 0.45 0 0.2\n");
    assert_eq!(w.reset(0), Label::EMPTY);
    let mut seen = Vec::new();
    for _ in 0..8 {
        seen.push(w.step(&[1.0, 0.0]).unwrap().label);
    }
    let both = Label::single(RED).with(BLUE);
    assert!(seen.contains(&Label::single(RED)));
    assert!(seen.contains(&both));
    // Overlapping zones: every subset of the colours.
    assert_eq!(w.labels().len(), 4);
    let w = ZonesWorld::new(Layout::load("0").unwrap());
    let ls = w.labels();
    assert_eq!(ls.len(), 5);
    assert_eq!(ls[0], Label::EMPTY);
}

#[test]
fn features_are_position_velocity_and_offsets() {
    let mut w = world("start 0.5 -0.5\nzone red 0 0 0.2\nzone green -1 1 0.3\n");
    assert_eq!(w.num_features(), 8);
    w.reset(0);
    w.step(&[0.0, 1.0]).unwrap();
    let mut f = vec![0.0f32; 8];
    w.features(&mut f);
    let y = -0.5 + RESPONSE * MAX_SPEED;
    let expect = [
        0.5,
        y as f32,
        0.0,
        RESPONSE as f32,
        -0.5,
        (0.0 - y) as f32,
        -1.5,
        (1.0 - y) as f32,
    ];
    assert_eq!(f, expect);
    let (low, high) = w.feature_bounds();
    assert_eq!(low, [-1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -2.0, 0.0]);
    assert_eq!(high, [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 2.0]);
    for (v, (lo, hi)) in f.iter().zip(low.iter().zip(&high)) {
        assert!(lo <= v && v <= hi);
    }
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    let mut a = ZonesWorld::new(Layout::random(3));
    a.reset(0);
    for k in 0..17 {
        a.step(&[(k as f32 * 0.37).sin(), (k as f32 * 0.11).cos()])
            .unwrap();
    }
    let mut buf = Vec::new();
    a.save_state(&mut buf).unwrap();
    let mut b = ZonesWorld::new(Layout::random(3));
    b.reset(0);
    assert!(b.load_state(&mut buf.as_slice()).unwrap());
    let (mut fa, mut fb) = (vec![0.0; a.num_features()], vec![0.0; b.num_features()]);
    for k in 0..40 {
        let act = [(k as f32 * 0.7).cos(), (k as f32 * 0.3).sin()];
        assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap());
        a.features(&mut fa);
        b.features(&mut fb);
        assert_eq!(fa, fb);
    }
    // A state off the plane is refused.
    let mut bad = Vec::new();
    crate::checkpoint::put_f64s(&mut bad, &[3.0, 0.0, 0.0, 0.0]).unwrap();
    assert!(b.load_state(&mut bad.as_slice()).is_err());
}

#[test]
fn reference_of_one_zone_straight_ahead() {
    // From (0, 0) to the red disc at (0.55, 0) of radius 0.2: 0.35, 3.5 steps → 4.
    let l = layout("start 0 0\nzone red 0.55 0 0.2\n");
    let (a, t) = automaton("F red");
    let r = reference(&l, &a, t);
    assert!((r.length - 0.35).abs() < 1e-9, "{r:?}");
    assert_eq!(r.steps, Some(4));
    assert!(r.checked && !r.detour);
    assert_eq!(r.value(0.9), 0.9f64.powi(3));
    // A colour the layout lacks: unsatisfiable, value 0.
    let (a, t) = automaton("F green");
    assert_eq!(reference(&l, &a, t).steps, None);
    assert_eq!(steps_of(0.8), 8);
}

#[test]
fn reference_picks_the_best_order_of_zones() {
    // F(red & F green): the near red (at distance 0.2 from the start) leads to a
    // green far away (1.2 between edges); the far red (0.5 away) is next to a
    // green (0.1 between edges). Chains along the axes: 0.2 + 1.2 + … vs 0.5 + 0.1.
    let l = layout(
        "start 0 0\n\
         zone red -0.3 0 0.1\n\
         zone green 0.9 0 0.1\n\
         zone red 0 0.6 0.1\n\
         zone green 0 0.9 0.1\n",
    );
    let (a, t) = automaton("F (red & F green)");
    let r = reference(&l, &a, t);
    assert_eq!(r.order, vec![2, 3]);
    assert!((r.length - 0.8).abs() < 1e-9, "{r:?}");
    assert_eq!(r.steps, Some(8));
    // Two zones off the line: the chain bends through the red disc's edge. The
    // start (0, 0), red at (0.5, 0.3) r 0.1, green at (1, 0) r 0.1: by symmetry the
    // entry point is (0.5, 0.2) and the chain √(0.25 + 0.04) twice, less 0.1.
    let l = layout("start 0 0\nzone red 0.5 0.3 0.1\nzone green 1 0 0.1\n");
    let r = reference(&l, &a, t);
    let expect = 2.0 * (0.25f64 + 0.04).sqrt() - 0.1;
    assert!((r.length - expect).abs() < 1e-7, "{} vs {expect}", r.length);
}

#[test]
fn reference_goes_around_a_forbidden_zone() {
    // !blue U red with blue across the straight way: tangent, arc, tangent.
    let text = "start -0.8 0\nzone blue 0 0 0.2\nzone red 0.8 0 0.1\n";
    let l = layout(text);
    let (a, t) = automaton("!blue U red");
    let r = reference(&l, &a, t);
    assert!(r.checked && r.detour, "{r:?}");
    let (rr, da, db) = (0.2f64 * (1.0 + 1e-6), 0.8f64, 0.7f64);
    let arc = std::f64::consts::PI - (rr / da).acos() - (rr / db).acos();
    let expect = (da * da - rr * rr).sqrt() + (db * db - rr * rr).sqrt() + rr * arc;
    assert!((r.length - expect).abs() < 1e-9, "{} vs {expect}", r.length);
    assert_eq!(r.steps, Some(16));
    // F red may cross blue: the straight 1.5.
    let (a, t) = automaton("F red");
    let r = reference(&l, &a, t);
    assert!((r.length - 1.5).abs() < 1e-9 && !r.detour, "{r:?}");
    // A red zone enclosed by blue cannot be reached without blue: unchecked, the
    // chain that ignores blue.
    let l = layout("start -0.8 0\nzone blue 0.5 0 0.5\nzone red 0.5 0 0.1\n");
    let (a, t) = automaton("!blue U red");
    let r = reference(&l, &a, t);
    assert!(!r.checked, "{r:?}");
    assert!((r.length - 1.2).abs() < 1e-9);
}

#[test]
fn pursuit_brackets_the_optimum_from_the_other_side() {
    // One zone straight ahead, 0.35 away: from rest at full command the robot is
    // at 0.075, 0.169, 0.267, 0.367, inside at step 4, the reference's steps.
    let l = layout("start 0 0\nzone red 0.55 0 0.2\n");
    let (a, t) = automaton("F red");
    assert_eq!(pursuit(&l, &a, t, &reference(&l, &a, t), 100), Some(4));
    assert_eq!(
        pursuit(&l, &a, t, &reference(&l, &a, t), 3),
        None,
        "not within 3 steps"
    );
    let (a, t) = automaton("F green");
    assert_eq!(
        pursuit(&l, &a, t, &reference(&l, &a, t), 100),
        None,
        "unsatisfiable"
    );
    // Around a forbidden zone: satisfied without touching blue, a little slower
    // than the reference's detour; a goal enclosed by blue: never.
    let l = layout("start -0.8 0\nzone blue 0 0 0.2\nzone red 0.8 0 0.1\n");
    let (a, t) = automaton("!blue U red");
    let p = pursuit(&l, &a, t, &reference(&l, &a, t), 100).expect("a way around");
    assert!((16..=22).contains(&p), "{p}");
    let l = layout("start -0.8 0\nzone blue 0.5 0 0.5\nzone red 0.5 0 0.1\n");
    assert_eq!(pursuit(&l, &a, t, &reference(&l, &a, t), 100), None);
    // Every task of the three sets on the built-in layouts: satisfied, and never
    // faster than the reference where it is a bound (no detour).
    every_builtin_task(|set, spec, l, a, t| {
        let r = reference(l, a, t);
        let p = pursuit(l, a, t, &r, 100);
        let (Some(p), Some(steps)) = (p, r.steps) else {
            panic!("{set} on {spec}: {p:?} {r:?}");
        };
        if !r.detour {
            assert!(p >= steps, "{set} on {spec}: {p} < {steps}");
        }
        assert!(p <= steps + 12, "{set} on {spec}: {p} vs {steps}");
    });
}

#[test]
fn optimum_of_one_zone_straight_ahead_is_exact() {
    // From rest at full command the robot is at 0.075, 0.16875, 0.2671875 and
    // 0.366796875: the disc's edge, 0.35 away, is first passed at step 4, and no
    // run does better (the certificates prove steps 1–3 impossible).
    for (t, x) in [(1, 0.075), (2, 0.16875), (3, 0.2671875), (4, 0.366796875)] {
        assert!((reach(t) - x).abs() < 1e-12, "{t}: {}", reach(t));
    }
    let l = layout("start 0 0\nzone red 0.55 0 0.2\n");
    let (a, t) = automaton("F red");
    let o = optimum(&l, &a, t, None, 100);
    assert_eq!(o.exact(), Some(4), "{o:?}");
    assert!(o.certified && o.walls_excluded);
    assert_eq!(replay(&l, &a, t, &o.actions), Some(4));
    // A run already known in 4 steps: nothing fewer to find, and the bounds meet.
    let o = optimum(&l, &a, t, Some(4), 100);
    assert_eq!((o.exact(), o.actions.len()), (Some(4), 0));
    // Within 3 steps there is no witness, and the lower bound says why.
    let o = optimum(&l, &a, t, None, 3);
    assert_eq!((o.lower, o.upper), (4, None));
    // A colour the layout lacks: no run.
    let (a, t) = automaton("F green");
    let o = optimum(&l, &a, t, None, 100);
    assert_eq!((o.lower, o.upper, o.exact()), (u32::MAX, None, None));
}

#[test]
fn optimum_pays_for_turning_back() {
    // Out to red and back past the start to green: 0.4 + 0.6 of path, 10 steps
    // for the reference; reversing the velocity costs steps it does not count.
    let l = layout("start 0 0\nzone red 0.5 0 0.1\nzone green -0.3 0 0.1\n");
    let (a, t) = automaton("F (red & F green)");
    let r = reference(&l, &a, t);
    assert_eq!(r.steps, Some(10));
    let p = pursuit(&l, &a, t, &r, 100);
    let o = optimum(&l, &a, t, None, 100);
    let best = o.exact().expect("the bounds meet");
    assert!(best > 10 && Some(best) <= p, "{o:?} {p:?}");
    assert_eq!(replay(&l, &a, t, &o.actions), Some(best));
    // Overlapping zones: no lower bound is claimed, a run is still found.
    let l = layout("start 0 0\nzone red 0.5 0 0.2\nzone green 0.7 0 0.2\n");
    let o = optimum(&l, &a, t, None, 100);
    assert!(!o.certified && o.lower == 0 && o.upper.is_some(), "{o:?}");
    assert_eq!(o.exact(), None);
}

#[test]
fn optima_of_the_task_sets_on_the_built_in_layouts() {
    // Between the reference (a bound where there is no detour) and the pursuit
    // controller; exact on every sequence and interleaving task; a witness of the
    // descent replays on the world in its steps; on layout 0 the sequences are
    // proven without the walls' help too.
    every_builtin_task(|set, spec, l, a, t| {
        let r = reference(l, a, t);
        let p = pursuit(l, a, t, &r, 100);
        let o = optimum(l, a, t, p, 100);
        let upper = o.upper.expect("a run within 100 steps");
        assert!(
            o.lower <= upper && Some(upper) <= p,
            "{set} on {spec}: {o:?} {p:?}"
        );
        if !r.detour {
            assert!(o.lower >= r.steps.unwrap(), "{set} on {spec}: {o:?} {r:?}");
        }
        if set != "zones-avoidance" {
            assert_eq!(o.exact(), Some(upper), "{set} on {spec}");
        }
        if !o.actions.is_empty() {
            assert_eq!(replay(l, a, t, &o.actions), Some(upper), "{set} on {spec}");
        }
        if set == "zones-sequence" && spec == "0" {
            assert!(o.walls_excluded, "{o:?}");
        }
    });
}

/// `f(set, layout spec, layout, automaton, task)` for every task of the three
/// built-in task sets on every built-in layout.
fn every_builtin_task(mut f: impl FnMut(&str, &str, &Layout, &Automaton, usize)) {
    for set in ["zones-sequence", "zones-interleaving", "zones-avoidance"] {
        let v = vocab();
        let mut tasks = crate::ltl::TaskSet::load(set, Some(&v)).unwrap();
        let fs = tasks.formulas();
        let a = Automaton::build(&mut tasks.store, &v, &fs, &Alphabet::AllLabels).unwrap();
        for spec in ["0", "1", "2", "3"] {
            let l = Layout::load(spec).unwrap();
            for &t in a.tasks() {
                f(set, spec, &l, &a, t);
            }
        }
    }
}

#[test]
fn no_straight_driver_beats_the_reference() {
    // A driver that heads at full speed to each zone's nearest point in turn
    // needs at least the reference's steps, and on layout 0 at most 3 more.
    for spec in ["0", "2", "random:5"] {
        let l = Layout::load(spec).unwrap();
        let (a, t) = automaton("F (red & F (green & F blue))");
        let r = reference(&l, &a, t);
        let mut w = ZonesWorld::new(l.clone());
        w.reset(0);
        let mut q = t;
        let mut steps = 0;
        for &zi in &r.order {
            let z = l.zones[zi];
            loop {
                let (x, y) = w.position();
                let (dx, dy) = (z.x - x, z.y - y);
                let d = dx.hypot(dy);
                let s = w.step(&[(dx / d) as f32, (dy / d) as f32]).unwrap();
                steps += 1;
                q = a.step(q, s.label).unwrap();
                if z.contains(w.position().0, w.position().1) || steps > 500 {
                    break;
                }
            }
        }
        assert_eq!(q, Automaton::TRUE, "layout {spec}");
        let best = r.steps.unwrap();
        assert!(steps >= best, "layout {spec}: {steps} < {best}");
        assert!(steps <= best + 8, "layout {spec}: {steps} vs {best}");
    }
}

#[test]
fn references_of_the_task_sets_on_the_built_in_layouts() {
    every_builtin_task(|set, spec, l, a, t| {
        let r = reference(l, a, t);
        assert!(r.checked, "{set} on {spec}: {r:?}");
        assert!(
            r.steps.is_some_and(|s| s > 0 && s < 100),
            "{set} {spec} {r:?}"
        );
    });
}

#[test]
fn through_env_a_bad_action_ends_the_episode_with_its_error() {
    let mut w = ZonesWorld::new(Layout::load("0").unwrap());
    Env::reset(&mut w, 0);
    assert_eq!(
        w.action_space(),
        ActionSpace::Box {
            low: vec![-1.0; 2],
            high: vec![1.0; 2]
        }
    );
    let s = Env::step(&mut w, &vec![1.0, 0.0]);
    assert!(!s.terminated && Env::take_error(&mut w).is_none());
    let s = Env::step(&mut w, &vec![f32::NAN, 0.0]);
    assert!(s.terminated);
    let e = Env::take_error(&mut w).expect("the error");
    assert_eq!(
        e.to_string(),
        "action component 0 is NaN: a zones action must be finite"
    );
    assert!(Env::take_error(&mut w).is_none());
    // A fork steps on its own.
    let mut f = Env::fork(&w).unwrap();
    Env::step(&mut f, &vec![0.0, 1.0]);
    assert_ne!(f.position(), w.position());
}

#[test]
fn field_layouts_of_ten_thousand_seeds_are_valid() {
    // Eight zones, two of each colour, of the field's radius; centres in the
    // placement square, every zone inside the walls; no two overlapping; the
    // start in the square, a radius outside every zone; a seed's layout again
    // from `field:SEED`.
    let (e, r) = (FIELD_EXTENT, FIELD_RADIUS);
    let mut starts = std::collections::HashSet::new();
    for seed in 0..10_000u64 {
        let l = Layout::field(seed);
        assert_eq!(l.zones.len(), 8, "seed {seed}");
        for c in 0..4u8 {
            let n = l.zones.iter().filter(|z| z.colour == Colour(c)).count();
            assert_eq!(n, 2, "seed {seed}: colour {c}");
        }
        for (i, a) in l.zones.iter().enumerate() {
            assert_eq!(a.r, r);
            assert!(a.x.abs() <= e && a.y.abs() <= e, "seed {seed}: {a:?}");
            assert!(a.x.abs() + a.r < HALF && a.y.abs() + a.r < HALF);
            for b in &l.zones[i + 1..] {
                assert!((a.x - b.x).hypot(a.y - b.y) >= a.r + b.r, "seed {seed}");
            }
            assert!((a.x - l.start.0).hypot(a.y - l.start.1) >= 2.0 * a.r);
        }
        assert!(!l.overlaps(), "seed {seed}");
        assert!(l.start.0.abs() <= e && l.start.1.abs() <= e);
        assert_eq!(label_at(&l, l.start.0, l.start.1), Label::EMPTY);
        if seed % 100 == 0 {
            assert_eq!(l, Layout::load(&format!("field:{seed}")).unwrap());
            assert_eq!(Layout::parse("again", &l.to_string()).unwrap(), l);
        }
        starts.insert((l.start.0.to_bits(), l.start.1.to_bits()));
    }
    assert_eq!(starts.len(), 10_000, "every seed its own layout");
    let e = Layout::load("field:x").unwrap_err().to_string();
    assert!(e.contains("after `field:` comes a seed"), "{e}");
    let e = Layout::load("random").unwrap_err().to_string();
    assert!(e.contains("`field:SEED` is the layout it draws"), "{e}");
}

/// `layout` with its zones in another order: reversed, then each pair swapped.
fn reordered(layout: &Layout) -> Layout {
    let mut zones = layout.zones.clone();
    zones.reverse();
    for pair in zones.chunks_mut(2) {
        pair.reverse();
    }
    zones.rotate_left(3);
    Layout {
        start: layout.start,
        zones,
    }
}

#[test]
fn sorted_and_lidar_features_do_not_depend_on_the_zones_order() {
    for seed in [0, 1, 7, 123] {
        let l = Layout::field(seed);
        let other = reordered(&l);
        assert_ne!(l.zones, other.zones);
        for obs in [Observation::Sorted, Observation::Lidar] {
            let mut a = ZonesWorld::new(l.clone()).with_observation(obs).unwrap();
            let mut b = ZonesWorld::new(other.clone())
                .with_observation(obs)
                .unwrap();
            assert_eq!(a.num_features(), b.num_features());
            assert_eq!(a.feature_bounds(), b.feature_bounds());
            let (mut fa, mut fb) = (vec![0.0; a.num_features()], vec![0.0; b.num_features()]);
            a.reset(0);
            b.reset(0);
            for k in 0..60 {
                a.features(&mut fa);
                b.features(&mut fb);
                assert_eq!(fa, fb, "{obs:?} on field:{seed} at step {k}");
                let act = [(k as f32 * 0.41).sin(), (k as f32 * 0.23).cos()];
                assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap());
            }
        }
        // The layout's order is what the default features of a fixed layout show.
        let (a, b) = (ZonesWorld::new(l.clone()), ZonesWorld::new(other));
        let (mut fa, mut fb) = (vec![0.0; 20], vec![0.0; 20]);
        a.features(&mut fa);
        b.features(&mut fb);
        assert_ne!(fa, fb);
    }
}

#[test]
fn sorted_features_list_each_colour_nearest_first_and_lidar_bins_by_direction() {
    let w = world("start 0 0\nzone red 0.5 0 0.1\nzone red -0.2 0 0.1\nzone blue 0 0.3 0.1\n");
    let w = w.with_observation(Observation::Sorted).unwrap();
    let mut f = vec![0.0; w.num_features()];
    w.features(&mut f);
    assert_eq!(f, [0.0, 0.0, 0.0, 0.0, -0.2, 0.0, 0.5, 0.0, 0.0, 0.3]);
    let (low, high) = w.feature_bounds();
    assert_eq!(
        &low[4..],
        [-1.2, -1.0, -1.2, -1.0, -1.0, -0.7].map(|v: f64| v as f32)
    );
    assert_eq!(
        &high[4..],
        [1.5, 1.0, 1.5, 1.0, 1.0, 1.3].map(|v: f64| v as f32)
    );
    let w = w.with_observation(Observation::Lidar).unwrap();
    let mut f = vec![0.0; w.num_features()];
    w.features(&mut f);
    assert_eq!(f.len(), 4 + 64);
    let seen = |d: f64| (1.0 - d / LIDAR_RANGE) as f32;
    // Red: east (bin 0) at 0.5, west (bin 8) at 0.2; blue: north (bin 4).
    let mut want = vec![0.0f32; 68];
    want[4] = seen(0.5);
    want[4 + 8] = seen(0.2);
    want[4 + 2 * LIDAR_BINS + 4] = seen(0.3);
    assert_eq!(f, want);
}

#[test]
fn a_world_with_random_layouts_draws_the_layout_of_each_seed() {
    let mut w = ZonesWorld::with_random_layouts();
    assert!(!w.fixed_layout());
    assert_eq!(w.observation(), Observation::Lidar);
    assert_eq!(*w.layout(), Layout::field(0));
    let bounds = w.feature_bounds();
    let mut f = vec![0.0; w.num_features()];
    for seed in [5, 9, 5] {
        let label = w.reset(seed);
        assert_eq!(*w.layout(), Layout::field(seed));
        assert_eq!(w.position(), Layout::field(seed).start);
        assert_eq!(label, Label::EMPTY);
        assert_eq!(w.num_features(), 68);
        assert_eq!(
            w.feature_bounds(),
            bounds,
            "the same bounds on every layout"
        );
        assert_eq!(w.labels().len(), 5);
        for k in 0..50 {
            w.step(&[(k as f32 * 0.3).cos(), (k as f32 * 0.17).sin()])
                .unwrap();
            w.features(&mut f);
            for (v, (lo, hi)) in f.iter().zip(bounds.0.iter().zip(&bounds.1)) {
                assert!(lo <= v && v <= hi, "{v} not in [{lo}, {hi}]");
            }
        }
    }
    // Through `Env` the same; the episode truncates on its 100th step.
    Env::reset(&mut w, 11);
    assert_eq!(*w.layout(), Layout::field(11));
    for k in 1..=RANDOM_TIME_LIMIT + 1 {
        let s = Env::step(&mut w, &vec![0.0, 0.0]);
        assert_eq!(s.truncated, k >= RANDOM_TIME_LIMIT, "step {k}");
    }
    Env::reset(&mut w, 11);
    assert!(!Env::step(&mut w, &vec![0.0, 0.0]).truncated);
    // The layout's order is refused; a saved state brings its layout back.
    let e = ZonesWorld::with_random_layouts()
        .with_observation(Observation::Layout)
        .unwrap_err();
    assert!(e.to_string().contains("use \"sorted\" or \"lidar\""), "{e}");
    w.step(&[0.3, -0.2]).unwrap();
    let mut buf = Vec::new();
    w.save_state(&mut buf).unwrap();
    let mut back = ZonesWorld::with_random_layouts();
    assert!(back.load_state(&mut buf.as_slice()).unwrap());
    assert_eq!(back.layout(), w.layout());
    assert_eq!(back.position(), w.position());
    assert_eq!(back.velocity(), w.velocity());
    assert_eq!(back.step(&[0.0, 0.0]), w.step(&[0.0, 0.0]));
    // A fixed layout never truncates.
    let mut f = ZonesWorld::new(Layout::field(11));
    assert!((0..300).all(|_| !f.step(&[0.0, 0.0]).unwrap().truncated));
}

#[test]
fn optima_of_the_task_sets_on_field_layouts() {
    // As on the built-in layouts: between the reference and the pursuit, exact on
    // every sequence and interleaving task, the witnesses replayed; and on the
    // field's six tasks every bound found.
    for set in [
        "zones-sequence",
        "zones-interleaving",
        "zones-avoidance",
        "tasks/zones-bench.ltl",
    ] {
        let v = vocab();
        let mut tasks = crate::ltl::TaskSet::load(set, Some(&v)).unwrap();
        let fs = tasks.formulas();
        let a = Automaton::build(&mut tasks.store, &v, &fs, &Alphabet::AllLabels).unwrap();
        for seed in 0..6 {
            let l = Layout::field(seed);
            for &t in a.tasks() {
                let r = reference(&l, &a, t);
                let p = pursuit(&l, &a, t, &r, 100);
                let o = optimum(&l, &a, t, p, 100);
                let upper = o.upper.expect("a run within 100 steps");
                assert!(o.lower <= upper && Some(upper) <= p, "{set} {seed}: {o:?}");
                if !r.detour {
                    assert!(o.lower >= r.steps.unwrap(), "{set} {seed}: {o:?} {r:?}");
                }
                if !set.starts_with("zones-a") && !set.ends_with(".ltl") {
                    assert_eq!(o.exact(), Some(upper), "{set} on field:{seed}");
                }
                if !o.actions.is_empty() {
                    assert_eq!(replay(&l, &a, t, &o.actions), Some(upper), "{set} {seed}");
                }
            }
        }
    }
}
