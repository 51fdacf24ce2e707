use super::*;
use crate::algo::omega::Discounts;
use crate::env::craft::{CraftConfig, CraftMap, CraftWorld};
use crate::ltl::{Semantics, TaskSet};

/// The craft world on map 0 with `slip`, and the automaton of `tasks`.
fn setup(tasks: &str, slip: f64) -> (CraftWorld, TaskLdba) {
    let world = CraftWorld::new(
        CraftMap::load("0").unwrap(),
        CraftConfig { clock: false, slip },
    )
    .unwrap();
    let vocab = crate::env::craft::vocab();
    let mut set = TaskSet::parse_with("t", tasks, Some(&vocab), Semantics::Ltl).unwrap();
    let fs = set.formulas();
    let ldba = TaskLdba::build(&mut set.store, &vocab, &fs, &world.labels()).unwrap();
    (world, ldba)
}

#[test]
fn without_slip_a_task_is_satisfied_surely_or_never() {
    let tasks =
        "GF got_wood & GF used_toolshed\nF G got_grass\nF G at_shelter & GF used_toolshed\n\
                 G (got_wood -> F used_toolshed)\nF G at_shelter";
    let (world, ldba) = setup(tasks, 0.0);
    let p: Vec<f64> = (0..5).map(|t| max_probability(&world, &ldba, t)).collect();
    // The shelter holds no toolshed: the third task is impossible on the map.
    assert_eq!(p, [1.0, 1.0, 0.0, 1.0, 1.0]);
}

#[test]
fn a_slip_makes_staying_for_ever_impossible_but_not_coming_back() {
    let (world, ldba) = setup("F G got_grass\nF G at_shelter\nGF got_wood", 0.1);
    // Every move may go any of the four ways, and no set of shelter cells is
    // closed under the four: sooner or later the agent slips out, surely.
    assert_eq!(max_probability(&world, &ldba, 0), 0.0);
    assert_eq!(max_probability(&world, &ldba, 1), 0.0);
    // A tree is reached again and again all the same.
    assert!((max_probability(&world, &ldba, 2) - 1.0).abs() < 1e-9);
}

#[test]
fn the_best_visits_follow_the_shortest_cycle() {
    // The nearest trees, (14, 11) and (16, 11), are 2 steps apart and 5 from the
    // start (10, 10): a tree every second step after the fifth.
    let (world, ldba) = setup("GF got_wood\nG !got_wood", 0.0);
    for h in [5, 6, 7, 100, 1000] {
        let want = 1 + (h - 5) / 2;
        assert_eq!(max_visits(&world, &ldba, 0, h), want as f64, "H = {h}");
    }
    // Never touching a tree accepts at every step (the start's label included).
    assert_eq!(max_visits(&world, &ldba, 1, 10), 11.0);
}

#[test]
fn a_greedy_policy_is_evaluated_as_its_chain() {
    let (world, ldba) = setup("F G at_shelter", 0.0);
    let k = ldba.num_states();
    let states = crate::env::Model::num_states(&world);
    let table = |action: u8| GreedyTable {
        states,
        action: vec![action; k * states],
        // The accepting part is worth more: the policy jumps into it.
        value: (0..k * states)
            .map(|i| f32::from(u8::from(ldba.in_accepting_part(i / states))))
            .collect(),
        discounts: Discounts::new(0.9, 0.99),
    };
    // Right from the start is the shelter, up to the wall; up never reaches it.
    assert_eq!(policy_probability(&world, &ldba, 0, &table(1)), 1.0);
    assert_eq!(policy_probability(&world, &ldba, 0, &table(0)), 0.0);
    assert_eq!(policy_visits(&world, &ldba, 0, &table(0), 50), 0.0);
    let best = max_visits(&world, &ldba, 0, 50);
    assert_eq!(policy_visits(&world, &ldba, 0, &table(1), 50), best);
    assert!(best > 45.0, "{best}");
}

/// The score (visits in 1 000 steps over the best) of the exact optimum of the
/// discounted objective with discounts `d`, on task 0.
fn discounted_score(world: &CraftWorld, ldba: &TaskLdba, d: Discounts) -> f64 {
    let t = discounted_table(world, ldba, d);
    policy_visits(world, ldba, 0, &t, 1000) / max_visits(world, ldba, 0, 1000)
}

/// The grass cell by the left wall, (18, 1): walking into the wall stays.
const WALL_GRASS: usize = 18 * 21 + 1;

#[test]
fn with_slip_the_discounted_optimum_jumps_on_the_grass_by_the_wall() {
    // F G got_grass at slip 0.1: only at (18, 1) may the agent stay (0.9 a step,
    // walking into the wall); from any other grass cell every move leaves. The
    // best policy jumps there, for 10 accepting transitions in expectation, and
    // so does the exact optimum of the discounted objective with the default
    // discounts: a learned policy with 1 (a jump on the first grass cell, then
    // lost) is short of learning, not of the objective or the evaluation.
    let (world, ldba) = setup("F G got_grass", 0.1);
    let best = max_visits(&world, &ldba, 0, 1000);
    assert!((best - 10.0).abs() < 1e-3, "{best}");
    let score = discounted_score(&world, &ldba, Discounts::new(0.9, 0.99));
    assert!((score - 1.0).abs() < 1e-6, "{score}");
}

#[test]
fn at_the_wall_waiting_costs_one_minus_gamma_of_a_jump() {
    // At (18, 1) the best choice is the jump, worth r + γ_B V_acc, against
    // waiting's γ V_init. They are 11 % apart at γ = 0.9 and 1 % at γ = 0.99
    // (with γ_B = 0.99 or 0.995): there a learned value 1 % off is enough for
    // the greedy policy to wait for ever (visits and probability 0).
    let (world, ldba) = setup("F G got_grass", 0.1);
    let u0 = ldba.tasks()[0][0];
    let u1 = (0..ldba.num_states())
        .find(|&u| ldba.in_accepting_part(u))
        .unwrap();
    let margin = |g: f32, gb: f32| {
        let d = Discounts::new(g, gb);
        let t = discounted_table(&world, &ldba, d);
        let value = |u: usize| t.value[u * t.states + WALL_GRASS];
        let jump = d.reward + d.gamma_b * value(u1);
        (jump - d.gamma * value(u0)) / jump
    };
    let wide = margin(0.9, 0.99);
    assert!(wide > 0.1 && wide < 0.12, "{wide}");
    for gb in [0.99, 0.995] {
        let narrow = margin(0.99, gb);
        assert!(narrow > 0.005 && narrow < 0.02, "{gb}: {narrow}");
    }
}

#[test]
fn at_gamma_0_9_the_discounted_optimum_falls_short_of_the_best_visits() {
    // With slip, the discounted optimum at γ = 0.9 takes a shorter, riskier way
    // than the best over 1 000 steps; at γ = 0.99 it is the best.
    let (world, ldba) = setup("F used_axe & F G at_shelter & G !used_factory", 0.1);
    let low = discounted_score(&world, &ldba, Discounts::new(0.9, 0.99));
    let high = discounted_score(&world, &ldba, Discounts::new(0.99, 0.995));
    assert!(low < 0.95 && high > 0.99, "{low} {high}");
}

#[test]
fn a_scale_of_the_accepting_reward_scales_the_values_and_keeps_the_policy() {
    let (world, ldba) = setup("GF got_wood & GF used_toolshed\nF G got_grass", 0.1);
    let d = Discounts::new(0.9, 0.99);
    let one = Discounts { reward: 1.0, ..d };
    let (a, b) = (
        discounted_table(&world, &ldba, d),
        discounted_table(&world, &ldba, one),
    );
    assert_eq!(a.action, b.action);
    for (x, y) in a.value.iter().zip(&b.value) {
        assert!((y * d.reward - x).abs() < 1e-6 * (1.0 + x.abs()), "{x} {y}");
    }
    for task in 0..2 {
        let (va, vb) = (
            policy_visits(&world, &ldba, task, &a, 1000),
            policy_visits(&world, &ldba, task, &b, 1000),
        );
        assert!((va - vb).abs() < 1e-9 && va > 5.0, "{va} {vb}");
    }
}
