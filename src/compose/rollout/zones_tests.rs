//! The rollout planner on the zones world, with scripted options: member `i`
//! drives at full command towards the nearest zone of colour `i`.

use super::*;
use crate::compose::Outcome;
use crate::env::zones::{label_at, vocab, Colour, ZonesWorld};
use crate::experiment::transfer::{match_subtasks_in, reparse_in, Matching};
use crate::ltl::Store;

/// Member `i` heads for the centre of the nearest zone of colour `i`.
struct Pursue;

impl EnvGreedy<ZonesWorld> for Pursue {
    fn action(&mut self, member: usize, env: &ZonesWorld) -> Vec<f32> {
        pursue(env, member)
    }
}

fn pursue(env: &ZonesWorld, colour: usize) -> Vec<f32> {
    let (x, y) = env.position();
    let near = env
        .layout()
        .zones
        .iter()
        .filter(|z| z.colour == Colour(colour as u8))
        .map(|z| (z.x - x, z.y - y))
        .min_by(|a, b| a.0.hypot(a.1).total_cmp(&b.0.hypot(b.1)))
        .unwrap();
    let d = near.0.hypot(near.1).max(1e-12);
    vec![(near.0 / d) as f32, (near.1 / d) as f32]
}

/// The agent's sub-tasks `F red` … `F yellow` (members 0–3) matched with `new`.
fn matching(new: &str, world: &ZonesWorld) -> Matching {
    let v = vocab();
    let mut store = Store::new();
    let old = ["F red", "F green", "F blue", "F yellow"];
    let old = reparse_in(&mut store, &v, &old).unwrap();
    let new = reparse_in(&mut store, &v, &[new]).unwrap();
    match_subtasks_in(&mut store, &v, Some(&world.labels()), &old, &new).unwrap()
}

/// A world on the layout of `seed`, reset there.
fn world(seed: u64) -> ZonesWorld {
    let mut w = ZonesWorld::with_random_layouts();
    w.reset(seed);
    w
}

/// Drives `w` towards the nearest zone of `colour` until the robot is in one;
/// the steps taken.
fn drive(w: &mut ZonesWorld, colour: usize) -> u32 {
    let mut k = 0;
    while !w.label().contains(Colour(colour as u8).prop()) {
        w.step(&pursue(w, colour)).unwrap();
        k += 1;
        assert!(k < 100, "never reached {colour}");
    }
    k
}

#[test]
fn one_rollout_of_an_option_is_a_direct_run_of_the_world() {
    let w = world(424_242);
    let m = matching("F (red & F green)", &w);
    let cfg = ComposeConfig::default();
    let rcfg = RolloutConfig {
        rollouts: 1,
        ..RolloutConfig::default()
    };
    let mut p = RolloutPlanner::new(m.automaton.clone(), m.learned.clone(), cfg, rcfg);
    let s = p.state_of(&w).unwrap();
    let u = m.new[0];
    let red = (0..m.automaton.num_states())
        .find(|&q| m.learned[q] == Some(0))
        .unwrap();
    let model = p.model(&mut Pursue, red, u, s).unwrap().clone();
    let mut direct = w.clone();
    let k = drive(&mut direct, 0);
    assert_eq!(model.exits.len(), 1, "{model:?}");
    let e = &model.exits[0];
    assert_eq!((e.prob, e.steps), (1.0, f64::from(k)));
    assert_eq!(e.discount, cfg.gamma.powi(k as i32));
    assert_ne!(e.next, u, "reaching red progresses the task");
    // The exit's world is the direct run's, bit for bit.
    let end = &p.states[e.state].0;
    assert_eq!(end.position(), direct.position());
    assert_eq!(end.velocity(), direct.velocity());
}

#[test]
fn a_composed_sequence_on_new_layouts_runs_as_the_options_in_turn() {
    let cfg = ComposeConfig::default();
    let rcfg = RolloutConfig {
        rollouts: 1,
        depth: 2,
        leaf_steps: 10,
        ..RolloutConfig::default()
    };
    for seed in 1000..1010 {
        let mut w = world(seed);
        let m = matching("F (red & F (green & F blue))", &w);
        let mut p = RolloutPlanner::new(m.automaton.clone(), m.learned.clone(), cfg, rcfg);
        let ep = p
            .run(&mut Pursue, &mut w, seed, m.new[0], 100, |_| {})
            .unwrap();
        // Three options: more than the depth, so the leaves' values lead it.
        let mut direct = world(seed);
        let k: u32 = [0, 1, 2].iter().map(|&c| drive(&mut direct, c)).sum();
        assert_eq!(ep.outcome, Outcome::Satisfied, "seed {seed}");
        assert_eq!((ep.steps, ep.options), (k, 3), "seed {seed}");
        assert_eq!(ep.reward, cfg.gamma.powi(k as i32 - 1));
    }
}

#[test]
fn no_composed_episode_falsifies_an_avoidance_task() {
    let cfg = ComposeConfig::default();
    let rcfg = RolloutConfig {
        rollouts: 1,
        depth: 2,
        leaf_steps: 10,
        ..RolloutConfig::default()
    };
    let (mut satisfied, mut falsified_by_pursuit) = (0, 0);
    for seed in 2000..2020 {
        let mut w = world(seed);
        let m = matching("!yellow U (red & F green)", &w);
        // Driving straight to red may cross yellow on some layouts.
        let mut direct = world(seed);
        let mut crossed = false;
        while !direct.label().contains(Colour(0).prop()) {
            direct.step(&pursue(&direct, 0)).unwrap();
            let (x, y) = direct.position();
            crossed |= label_at(direct.layout(), x, y).contains(Colour(3).prop());
        }
        falsified_by_pursuit += u32::from(crossed);
        let mut p = RolloutPlanner::new(m.automaton.clone(), m.learned.clone(), cfg, rcfg);
        let ep = p
            .run(&mut Pursue, &mut w, seed, m.new[0], 100, |_| {})
            .unwrap();
        assert_ne!(ep.outcome, Outcome::Falsified, "seed {seed}");
        satisfied += u32::from(ep.outcome == Outcome::Satisfied);
    }
    // The only option that progresses the task is `F red`: the plan is it, then
    // `F green`, wherever driving to red keeps out of yellow, and nothing elsewhere.
    assert!(satisfied > 0, "some layouts let the plan through");
    assert_eq!(
        satisfied + falsified_by_pursuit,
        20,
        "satisfied {satisfied}, crossed {falsified_by_pursuit}"
    );
}
