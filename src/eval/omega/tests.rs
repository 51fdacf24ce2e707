use super::*;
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
        discounts: (0.9, 0.99),
    };
    // Right from the start is the shelter, up to the wall; up never reaches it.
    assert_eq!(policy_probability(&world, &ldba, 0, &table(1)), 1.0);
    assert_eq!(policy_probability(&world, &ldba, 0, &table(0)), 0.0);
    assert_eq!(policy_visits(&world, &ldba, 0, &table(0), 50), 0.0);
    let best = max_visits(&world, &ldba, 0, 50);
    assert_eq!(policy_visits(&world, &ldba, 0, &table(1), 50), best);
    assert!(best > 45.0, "{best}");
}
