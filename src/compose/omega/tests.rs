use super::*;
use crate::env::craft::{self, CraftConfig, CraftMap, CraftWorld};
use crate::eval::omega::{max_probability, max_visits, policy_probability, policy_visits};
use crate::ltl::{Semantics, TaskSet};

/// The craft world on map 0 with `slip`.
fn world(slip: f64) -> CraftWorld {
    CraftWorld::new(
        CraftMap::load("0").unwrap(),
        CraftConfig { clock: false, slip },
    )
    .unwrap()
}

/// The automaton of the one task `formula` over the labels of `w`.
fn task(w: &CraftWorld, formula: &str) -> TaskLdba {
    let vocab = craft::vocab();
    let mut set = TaskSet::parse_with("t", formula, Some(&vocab), Semantics::Ltl).unwrap();
    let fs = set.formulas();
    TaskLdba::build(&mut set.store, &vocab, &fs, &w.labels()).unwrap()
}

/// A stand-in for a learned sub-task "go to `prop`": on every cell, the first
/// move (up, right, down, left) that leads nearest to a cell showing `prop`, by
/// the shortest way without slip. It reacts to the labels that hold `prop`.
fn go_to(w: &CraftWorld, prop: &str) -> OmegaOption {
    let p = craft::vocab().lookup(prop).unwrap();
    let ns = Model::num_states(w);
    let flat = world(0.0);
    let step = |s: usize, a: usize| {
        let mut out = Vec::new();
        flat.successors(s, a, &mut out);
        out[0].0
    };
    let mut dist = vec![u32::MAX; ns];
    for (s, d) in dist.iter_mut().enumerate() {
        if flat.state_label(s).contains(p) {
            *d = 0;
        }
    }
    // Bellman–Ford over the grid: few sweeps on a small map.
    for _ in 0..ns {
        let mut changed = false;
        for s in 0..ns {
            let best = (0..4).map(|a| dist[step(s, a)]).min().unwrap();
            if best != u32::MAX && best + 1 < dist[s] {
                dist[s] = best + 1;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let action = (0..ns)
        .map(|s| (0..4u8).min_by_key(|&a| dist[step(s, a as usize)]).unwrap())
        .collect();
    let reacts = w.labels().iter().map(|l| l.contains(p)).collect();
    OmegaOption { action, reacts }
}

/// Every action as an option of its own, reacting to every label: the plan is
/// then over all policies of the product.
fn every_action(w: &CraftWorld) -> Vec<OmegaOption> {
    let ns = Model::num_states(w);
    (0..4)
        .map(|a| OmegaOption {
            action: vec![a; ns],
            reacts: vec![true; w.labels().len()],
        })
        .collect()
}

#[test]
fn with_every_action_as_an_option_the_plan_is_the_optimum() {
    for slip in [0.0, 0.1] {
        let w = world(slip);
        let t = task(&w, "GF got_wood & GF used_workbench & GF used_toolshed");
        let plan = plan(
            &w,
            &t,
            &every_action(&w),
            &w.labels(),
            Discounts::new(0.9, 0.99),
        );
        assert_eq!(policy_probability(&w, &t, 0, &plan.table), 1.0);
        let best = max_visits(&w, &t, 0, 1000);
        let got = policy_visits(&w, &t, 0, &plan.table, 1000);
        assert!(
            got >= 0.99 * best && got <= best + 1e-9,
            "slip {slip}: {got} of {best}"
        );
        assert!(plan.sweeps > 1 && plan.sweeps < 100_000);
    }
}

#[test]
fn a_patrol_over_options_learned_apart_is_satisfied() {
    let w = world(0.0);
    let t = task(&w, "GF got_wood & GF used_workbench & GF used_toolshed");
    let options: Vec<OmegaOption> = ["got_wood", "used_workbench", "used_toolshed"]
        .iter()
        .map(|p| go_to(&w, p))
        .collect();
    let plan = plan(&w, &t, &options, &w.labels(), Discounts::new(0.9, 0.99));
    assert_eq!(policy_probability(&w, &t, 0, &plan.table), 1.0);
    // Each option goes to the nearest object of its kind, which is not always
    // the one on the shortest round: most of the best visits, not all.
    let best = max_visits(&w, &t, 0, 1000);
    let got = policy_visits(&w, &t, 0, &plan.table, 1000);
    assert!(got >= 0.8 * best && got <= best, "{got} of {best}");
}

#[test]
fn an_option_is_tried_only_where_the_task_needs_what_it_reacts_to() {
    let w = world(0.0);
    let t = task(&w, "GF got_wood");
    let options = [go_to(&w, "got_iron"), go_to(&w, "got_wood")];
    for u in 0..t.num_states() {
        assert_eq!(candidates(&t, u, &options, &w.labels()), [1], "state {u}");
    }
}

#[test]
fn without_an_option_for_an_object_a_patrol_has_no_plan() {
    let w = world(0.0);
    let t = task(&w, "GF got_wood & GF used_toolshed");
    let plan = plan(
        &w,
        &t,
        &[go_to(&w, "got_wood")],
        &w.labels(),
        Discounts::new(0.9, 0.99),
    );
    assert_eq!(max_probability(&w, &t, 0), 1.0);
    assert_eq!(policy_probability(&w, &t, 0, &plan.table), 0.0);
    assert_eq!(policy_visits(&w, &t, 0, &plan.table, 200), 0.0);
}
