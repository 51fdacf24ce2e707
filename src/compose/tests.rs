use super::*;
use crate::env::craft;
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
    assert_eq!(c.missing_edges(u), vec![(u, Automaton::TRUE)]);
}
