use std::collections::HashMap;

use super::exit::Chain;
use super::*;
use crate::env::{craft, Model};
use crate::experiment::transfer::{match_subtasks, reparse};
use crate::ltl::{Label, Store};

/// A hand-made world: explicit labels and successor lists per (state, action).
struct Toy {
    labels: Vec<Label>,
    next: Vec<Vec<Vec<(usize, f64)>>>,
}

impl Model for Toy {
    fn num_states(&self) -> usize {
        self.labels.len()
    }
    fn num_actions(&self) -> usize {
        self.next[0].len()
    }
    fn start_state(&self) -> usize {
        0
    }
    fn state_label(&self, s: usize) -> Label {
        self.labels[s]
    }
    fn successors(&self, s: usize, a: usize, out: &mut Vec<(usize, f64)>) {
        out.extend_from_slice(&self.next[s][a]);
    }
}

/// A fixed table of greedy actions: `table[member][s]`.
struct Table(Vec<Vec<usize>>);

impl Greedy for Table {
    fn action(&mut self, member: usize, s: usize) -> usize {
        self.0[member][s]
    }
}

fn label(props: &[crate::ltl::Prop]) -> Label {
    props.iter().fold(Label::EMPTY, |l, &p| l.with(p))
}

/// Builds the shared automaton of `old` (learned, member i = old[i]) and `new`.
fn automaton(
    labels: &[Label],
    old: &[&str],
    new: &[&str],
) -> (Automaton, Vec<Option<usize>>, Vec<StateId>) {
    let mut store = Store::new();
    let o = reparse(&mut store, old).unwrap();
    let n = reparse(&mut store, new).unwrap();
    let mut ls = labels.to_vec();
    ls.sort_unstable();
    ls.dedup();
    let m = match_subtasks(&mut store, &ls, &o, &n).unwrap();
    // Member i answers for old[i]'s state and, here, for nothing else: the
    // matching's own choice of member per state.
    (m.automaton, m.learned, m.new)
}

/// The exit model by brute force: every sequence of outcomes to the limit,
/// enumerated depth first, each path's end recorded on its own.
#[allow(clippy::too_many_arguments)]
fn brute(
    w: &Toy,
    a: &Automaton,
    learned: &[Option<usize>],
    g: &mut Table,
    gamma: f64,
    limit: u32,
    o: StateId,
    u: StateId,
    s: usize,
    p: f64,
    k: u32,
    out: &mut Vec<(StateId, usize, f64, f64, f64)>,
    timeout: &mut f64,
) {
    if k == limit {
        *timeout += p;
        return;
    }
    let m = learned[o].unwrap();
    let act = g.action(m, s);
    let mut succ = Vec::new();
    w.successors(s, act, &mut succ);
    for (t, q) in succ {
        let l = w.labels[t];
        let u2 = a.step(u, l).unwrap_or(Automaton::FALSE);
        let o2 = a.step(o, l).unwrap_or(Automaton::FALSE);
        let (pp, kk) = (p * q, k + 1);
        if u2 != u || Automaton::is_terminal(o2) || learned[o2].is_none() {
            let next = if u2 != u { u2 } else { u };
            out.push((next, t, pp, pp * gamma.powi(kk as i32), pp * f64::from(kk)));
        } else {
            brute(
                w, a, learned, g, gamma, limit, o2, u, t, pp, kk, out, timeout,
            );
        }
    }
}

/// A corridor 0..=4 with wood at 1, a workbench at 3 and a toolshed at 4; action 0
/// goes left, 1 right, and slips the other way with probability 0.3.
fn corridor() -> Toy {
    let labels = vec![
        Label::EMPTY,
        label(&[craft::GOT_WOOD]),
        Label::EMPTY,
        label(&[craft::USED_WORKBENCH]),
        label(&[craft::USED_TOOLSHED]),
    ];
    let step = |s: usize, d: i64| (s as i64 + d).clamp(0, 4) as usize;
    let next = (0..5)
        .map(|s| {
            (0..2)
                .map(|a| {
                    let (go, back) = if a == 0 { (-1, 1) } else { (1, -1) };
                    let mut v: Vec<(usize, f64)> = vec![(step(s, go), 0.7)];
                    let b = step(s, back);
                    match v.iter_mut().find(|e| e.0 == b) {
                        Some(e) => e.1 += 0.3,
                        None => v.push((b, 0.3)),
                    }
                    v
                })
                .collect()
        })
        .collect();
    Toy { labels, next }
}

#[test]
fn exit_models_agree_with_brute_force_enumeration() {
    let w = corridor();
    let old = [
        "F (got_wood & F used_toolshed)",
        "F used_toolshed",
        "!got_wood U used_workbench",
    ];
    let new = [
        "F used_workbench & F used_toolshed",
        "!used_workbench U used_toolshed",
    ];
    let (a, learned, new_q) = automaton(&w.labels, &old, &new);
    // Member policies: wood first goes left from 2 and below, the others right;
    // member 2 turns back at 2.
    let mut table = Table(vec![
        vec![0, 1, 0, 1, 1],
        vec![1, 1, 1, 1, 0],
        vec![1, 1, 0, 1, 0],
    ]);
    let classes: Vec<u32> = w
        .labels
        .iter()
        .map(|&l| a.class_of(l).map_or(NO_CLASS, |c| c as u32))
        .collect();
    let (gamma, limit) = (0.9, 7);
    let options: Vec<StateId> = (2..a.num_states())
        .filter(|&q| learned[q].is_some())
        .collect();
    assert!(options.len() >= 3);
    let mut checked = 0;
    for &u in &new_q {
        for &o in &options {
            for s in 0..5 {
                let m = exit_model(
                    &w, &a, &learned, &classes, &mut table, gamma, limit, None, o, u, s,
                );
                let mut paths = Vec::new();
                let mut timeout = 0.0;
                brute(
                    &w,
                    &a,
                    &learned,
                    &mut table,
                    gamma,
                    limit,
                    o,
                    u,
                    s,
                    1.0,
                    0,
                    &mut paths,
                    &mut timeout,
                );
                let total: f64 = m.exits.iter().map(|e| e.prob).sum::<f64>() + m.timeout;
                assert!((total - 1.0).abs() < 1e-12, "mass {total}");
                assert!((m.timeout - timeout).abs() < 1e-12);
                for e in &m.exits {
                    let (mut p, mut d, mut k) = (0.0, 0.0, 0.0);
                    for &(n, t, pp, dd, kk) in &paths {
                        if n == e.next && t == e.state {
                            p += pp;
                            d += dd;
                            k += kk;
                        }
                    }
                    assert!(
                        (p - e.prob).abs() < 1e-12,
                        "o {o} u {u} s {s}: {p} vs {}",
                        e.prob
                    );
                    assert!((d - e.discount).abs() < 1e-12);
                    assert!((k - e.steps).abs() < 1e-12);
                }
                let falsify: f64 = paths
                    .iter()
                    .filter(|e| e.0 == Automaton::FALSE)
                    .map(|e| e.2)
                    .sum();
                assert!((falsify - m.falsify).abs() < 1e-12);
                // Every path end is one of the model's exits.
                for &(n, t, ..) in &paths {
                    assert!(m.exits.iter().any(|e| e.next == n && e.state == t));
                }
                checked += usize::from(m.exits.len() > 1);
                // The backward computation over all start states agrees with the
                // paths from this one: falsification, timeout, the value under
                // arbitrary exit values, and the ends reached.
                let chain = Chain::new(&w, &a, &learned, &classes, &[true; 5], &mut table, o, u);
                let x = |v: StateId, t: usize| 0.1 * (v as f64 + 1.0) + 0.01 * t as f64;
                let b = chain.expected([1.0, 1.0, gamma], limit, |v, t| {
                    [f64::from(v == Automaton::FALSE), 1.0, x(v, t)]
                });
                let value: f64 = paths.iter().map(|&(v, t, _, d, _)| d * x(v, t)).sum();
                assert!((b[s][0] - falsify).abs() < 1e-12, "o {o} u {u} s {s}");
                assert!((1.0 - b[s][1] - timeout).abs() < 1e-12, "o {o} u {u} s {s}");
                assert!((b[s][2] - value).abs() < 1e-12, "o {o} u {u} s {s}");
                let mut ends = chain.ends(s, limit);
                ends.sort_unstable();
                let mut want: Vec<(StateId, usize)> = paths.iter().map(|e| (e.0, e.1)).collect();
                want.sort_unstable();
                want.dedup();
                assert_eq!(ends, want, "o {o} u {u} s {s}");
            }
        }
    }
    assert!(checked > 5, "too few stochastic cases: {checked}");
}

/// From 0, action 0 reaches the toolshed (2) in one step but passes the wood (1)
/// with probability 0.1; action 1 goes round by 3 and 4 (three steps, safe).
fn shortcut() -> Toy {
    let labels = vec![
        Label::EMPTY,
        label(&[craft::GOT_WOOD]),
        label(&[craft::USED_TOOLSHED]),
        Label::EMPTY,
        Label::EMPTY,
    ];
    let next = vec![
        vec![vec![(2, 0.9), (1, 0.1)], vec![(3, 1.0)]],
        vec![vec![(0, 1.0)], vec![(0, 1.0)]],
        vec![vec![(0, 1.0)], vec![(0, 1.0)]],
        vec![vec![(4, 1.0)], vec![(4, 1.0)]],
        vec![vec![(2, 1.0)], vec![(2, 1.0)]],
    ];
    Toy { labels, next }
}

#[test]
fn an_option_that_may_falsify_the_task_is_never_chosen() {
    let w = shortcut();
    let old = ["F used_toolshed", "!got_wood U used_toolshed"];
    let new = ["!got_wood U used_toolshed"];
    let (a, learned, new_q) = automaton(&w.labels, &old, &new);
    let fast = a.tasks()[0];
    let safe = a.tasks()[1];
    // The fast option takes the shortcut, the safe one goes round.
    let table = || Table(vec![vec![0; 5], vec![1; 5]]);
    let u = a.step(new_q[0], w.labels[0]).unwrap();
    let cfg = ComposeConfig::default();
    let mut c = Composer::new(&w, &a, &learned, table(), cfg);
    assert!((c.model(fast, u, 0).falsify - 0.1).abs() < 1e-12);
    assert_eq!(c.model(safe, u, 0).falsify, 0.0);
    assert!((c.summary(fast, u).falsify[0] - 0.1).abs() < 1e-12);
    assert_eq!(c.summary(safe, u).falsify[0], 0.0);
    assert_eq!(c.summary(safe, u).timeout[0], 0.0);
    let v = c.plan(u, 0);
    assert_eq!(c.choice(u, 0), Some(safe));
    assert!((v - 0.9f64.powi(2)).abs() < 1e-12, "{v}");
    // Allowed to, the planner would take the shortcut: 0.9 > 0.81.
    let mut c = Composer::new(
        &w,
        &a,
        &learned,
        table(),
        ComposeConfig {
            tolerance: 1.0,
            ..cfg
        },
    );
    assert!((c.plan(u, 0) - 0.9).abs() < 1e-12);
    assert_eq!(c.choice(u, 0), Some(fast));
    // With only the fast option there is no plan, and the edge to `true` is
    // reported as not realised.
    let only_fast: Vec<Option<usize>> = learned
        .iter()
        .enumerate()
        .map(|(q, m)| if q == safe { None } else { *m })
        .collect();
    let mut c = Composer::new(&w, &a, &only_fast, table(), cfg);
    assert_eq!(c.plan(u, 0), 0.0);
    assert_eq!(c.choice(u, 0), None);
    assert_eq!(c.missing_edges(u, 0), vec![(u, Automaton::TRUE)]);
}

/// The corridor with the wood and the workbench swapped: workbench at 1, wood at
/// 3, toolshed at 4 (wood and toolshed adjacent).
fn corridor_swapped() -> Toy {
    let mut w = corridor();
    w.labels[1] = label(&[craft::USED_WORKBENCH]);
    w.labels[3] = label(&[craft::GOT_WOOD]);
    w
}

#[test]
fn plans_agree_with_value_iteration_over_forward_exit_models_on_a_cyclic_task() {
    // `F (got_wood & X used_toolshed)`: after the wood the task waits for the
    // toolshed on the next step and goes back to its start otherwise, a cycle
    // the slips take often.
    let w = corridor_swapped();
    let old = ["F got_wood", "F used_toolshed", "F used_workbench"];
    let new = [
        "F (got_wood & X used_toolshed)",
        "!got_wood U used_toolshed",
    ];
    let (a, learned, new_q) = automaton(&w.labels, &old, &new);
    let table = || Table(vec![vec![1, 1, 1, 1, 0], vec![1; 5], vec![0; 5]]);
    let classes: Vec<u32> = w
        .labels
        .iter()
        .map(|&l| a.class_of(l).map_or(NO_CLASS, |c| c as u32))
        .collect();
    for tolerance in [0.0, 0.5, 1.0] {
        let cfg = ComposeConfig {
            tolerance,
            option_steps: 9,
            ..ComposeConfig::default()
        };
        let mut c = Composer::new(&w, &a, &learned, table(), cfg);
        // The task states after each new task's start, and all after them.
        let mut us: Vec<StateId> = new_q
            .iter()
            .map(|&q| a.step(q, w.labels[0]).unwrap())
            .collect();
        let mut i = 0;
        while i < us.len() {
            for cl in 0..a.classes().len() {
                let v = a.next(us[i], cl);
                if !Automaton::is_terminal(v) && !us.contains(&v) {
                    us.push(v);
                }
            }
            i += 1;
        }
        let cyclic = us.iter().any(|&u| {
            (0..a.classes().len()).any(|cl| {
                let v = a.next(u, cl);
                v != u && (0..a.classes().len()).any(|c2| a.next(v, c2) == u)
            })
        });
        assert!(cyclic, "the test task should have a cycle");
        // Value iteration over the forward exit model of every (u, s).
        let mut g = table();
        let mut v: HashMap<(StateId, usize), f64> = HashMap::new();
        let mut models = HashMap::new();
        for &u in &us {
            for o in c.candidates(u) {
                for s in 0..5 {
                    let m = exit_model(&w, &a, &learned, &classes, &mut g, 0.9, 9, None, o, u, s);
                    models.insert((o, u, s), m);
                }
            }
        }
        for _ in 0..10_000 {
            let mut change = 0f64;
            for &u in &us {
                for s in 0..5 {
                    let mut best = 0f64;
                    for o in c.candidates(u) {
                        let m = &models[&(o, u, s)];
                        if m.falsify > tolerance {
                            continue;
                        }
                        let q: f64 = m
                            .exits
                            .iter()
                            .map(|e| match e.next {
                                Automaton::TRUE => e.discount / 0.9,
                                Automaton::FALSE => 0.0,
                                n => e.discount * v.get(&(n, e.state)).copied().unwrap_or(0.0),
                            })
                            .sum();
                        best = best.max(q);
                    }
                    let old = v.insert((u, s), best).unwrap_or(0.0);
                    change = change.max((best - old).abs());
                }
            }
            if change < 1e-14 {
                break;
            }
        }
        let mut positive = 0;
        for &u in &us {
            for s in 0..5 {
                let p = c.plan(u, s);
                let want = v[&(u, s)];
                assert!(
                    (p - want).abs() < 1e-9,
                    "tol {tolerance} u {u} s {s}: {p} vs {want}"
                );
                positive += usize::from(p > 0.0);
                assert_eq!(c.choice(u, s).is_some(), p > 0.0);
            }
        }
        assert!(positive > 5, "tol {tolerance}: {positive}");
    }
}

/// From 0, action 0 goes through iron (1) to the toolshed (2), action 1 to grass
/// (3), then by 4 to the toolshed; every other state has one way on.
fn through_grass() -> Toy {
    let labels = vec![
        Label::EMPTY,
        label(&[craft::GOT_IRON]),
        label(&[craft::USED_TOOLSHED]),
        label(&[craft::GOT_GRASS]),
        Label::EMPTY,
    ];
    let to = |t: usize| vec![vec![(t, 1.0)], vec![(t, 1.0)]];
    let next = vec![
        vec![vec![(1, 1.0)], vec![(3, 1.0)]],
        to(2),
        to(2),
        to(4),
        to(2),
    ];
    Toy { labels, next }
}

#[test]
fn a_waypoint_the_task_ignores_opens_a_plan_no_progressing_option_has() {
    let w = through_grass();
    let old = ["F used_toolshed", "F got_grass"];
    let new = ["!got_iron U used_toolshed"];
    let (a, learned, new_q) = automaton(&w.labels, &old, &new);
    let (toolshed, grass) = (a.tasks()[0], a.tasks()[1]);
    // The toolshed's member goes the short way, through iron; the grass's to grass.
    let table = || Table(vec![vec![0; 5], vec![1; 5]]);
    let u = a.step(new_q[0], w.labels[0]).unwrap();
    let cfg = ComposeConfig::default();
    assert_eq!(
        candidate_options(&a, &[toolshed, grass], u, false),
        vec![toolshed]
    );
    assert_eq!(
        candidate_options(&a, &[toolshed, grass], u, true),
        vec![toolshed, grass]
    );
    let mut c = Composer::new(&w, &a, &learned, table(), cfg);
    assert_eq!(c.plan(u, 0), 0.0, "the only progressing option passes iron");
    let cfg = ComposeConfig {
        waypoints: true,
        ..cfg
    };
    let mut c = Composer::new(&w, &a, &learned, table(), cfg);
    // Grass at step 1, then the toolshed at step 3: γ².
    let v = c.plan(u, 0);
    assert!((v - 0.9f64.powi(2)).abs() < 1e-12, "{v}");
    assert_eq!(c.choice(u, 0), Some(grass));
    assert_eq!(c.choice(u, 3), Some(toolshed));
}
