use super::*;
use crate::compose::{exit_model, Exit, Greedy};
use crate::env::{Model, Step};
use crate::experiment::transfer::{match_subtasks_in, reparse_in};
use crate::ltl::{Label, Store, Vocab};

/// A corridor of `LEN` cells, `a` at the left end and `b` at the right, `h` in
/// cell 1; the agent starts in the middle. Action 0 moves left, 1 right; with
/// probability `slip` the other one happens.
const LEN: usize = 7;

fn vocab() -> Vocab {
    let mut v = Vocab::new();
    for n in ["a", "b", "h"] {
        v.add(n, None).unwrap();
    }
    v
}

fn cell_label(v: &Vocab, s: usize) -> Label {
    match s {
        0 => Label::single(v.get("a").unwrap()),
        1 => Label::single(v.get("h").unwrap()),
        s if s == LEN - 1 => Label::single(v.get("b").unwrap()),
        _ => Label::EMPTY,
    }
}

#[derive(Clone)]
struct Corridor {
    vocab: Vocab,
    slip: f64,
    pos: usize,
    rng: u64,
}

impl Corridor {
    fn new(slip: f64) -> Self {
        Corridor {
            vocab: vocab(),
            slip,
            pos: LEN / 2,
            rng: 1,
        }
    }
    fn uniform(&mut self) -> f64 {
        self.rng = mix(self.rng);
        (self.rng >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl Env for Corridor {
    type Action = usize;
    fn vocab(&self) -> &Vocab {
        &self.vocab
    }
    fn action_space(&self) -> crate::env::ActionSpace {
        crate::env::ActionSpace::Discrete(2)
    }
    fn reset(&mut self, seed: u64) -> Label {
        self.pos = LEN / 2;
        self.rng = seed;
        self.label()
    }
    fn step(&mut self, action: &usize) -> Step {
        let mut a = *action;
        if self.slip > 0.0 && self.uniform() < self.slip {
            a = 1 - a;
        }
        self.pos = if a == 0 {
            self.pos.saturating_sub(1)
        } else {
            (self.pos + 1).min(LEN - 1)
        };
        Step {
            label: self.label(),
            terminated: false,
            truncated: false,
        }
    }
    fn label(&self) -> Label {
        cell_label(&self.vocab, self.pos)
    }
    fn num_features(&self) -> usize {
        0
    }
    fn features(&self, _out: &mut [f32]) {}
    fn num_states(&self) -> usize {
        LEN
    }
    fn state_index(&self) -> usize {
        self.pos
    }
    fn is_dead_end(&self) -> bool {
        false
    }
    fn fork(&self) -> Result<Self> {
        Ok(Corridor::new(self.slip))
    }
}

impl Snapshot for Corridor {
    fn snapshot(&self, seed: u64) -> Result<Self> {
        Ok(Corridor {
            rng: seed,
            ..self.clone()
        })
    }
}

impl Model for Corridor {
    fn num_states(&self) -> usize {
        LEN
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn start_state(&self) -> usize {
        LEN / 2
    }
    fn state_label(&self, s: usize) -> Label {
        cell_label(&self.vocab, s)
    }
    fn successors(&self, s: usize, a: usize, out: &mut Vec<(usize, f64)>) {
        let go = |a: usize| {
            if a == 0 {
                s.saturating_sub(1)
            } else {
                (s + 1).min(LEN - 1)
            }
        };
        if self.slip > 0.0 {
            out.push((go(1 - a), self.slip));
        }
        out.push((go(a), 1.0 - self.slip));
    }
}

/// Member 0 (`F a`) walks left, member 1 (`F b`) right.
struct Walk;

impl EnvGreedy<Corridor> for Walk {
    fn action(&mut self, member: usize, _env: &Corridor) -> usize {
        member
    }
}

impl Greedy for Walk {
    fn action(&mut self, member: usize, _s: usize) -> usize {
        member
    }
}

fn matching(new: &str) -> crate::experiment::transfer::Matching {
    let v = vocab();
    let mut store = Store::new();
    let old = reparse_in(&mut store, &v, &["F a", "F b"]).unwrap();
    let new = reparse_in(&mut store, &v, &[new]).unwrap();
    let labels: Vec<Label> = (0..LEN).map(|s| cell_label(&v, s)).collect();
    match_subtasks_in(&mut store, &v, Some(&labels), &old, &new).unwrap()
}

fn classes(m: &crate::experiment::transfer::Matching) -> Vec<u32> {
    let v = vocab();
    (0..LEN)
        .map(|s| {
            m.automaton
                .class_of(cell_label(&v, s))
                .map_or(NO_CLASS, |c| c as u32)
        })
        .collect()
}

#[test]
fn in_a_deterministic_world_the_rollouts_give_the_exact_exit_model() {
    let m = matching("F b & F a");
    let a = &m.automaton;
    let cfg = ComposeConfig::default();
    let rcfg = RolloutConfig {
        rollouts: 5,
        ..RolloutConfig::default()
    };
    let world = Corridor::new(0.0);
    let mut p = RolloutPlanner::new(a.clone(), m.learned.clone(), cfg, rcfg);
    let s = p.state_of(&world).unwrap();
    let u = m.new[0];
    for o in candidate_options(a, &p.options.clone(), u, false) {
        let est = p.model(&mut Walk, o, u, s).unwrap().clone();
        let exact = exit_model(
            &world,
            a,
            &m.learned,
            &classes(&m),
            &mut Walk,
            cfg.gamma,
            cfg.option_steps,
            None,
            o,
            u,
            LEN / 2,
        );
        assert_eq!(est.exits.len(), 1);
        assert_eq!(exact.exits.len(), 1);
        let (e, x) = (est.exits[0], exact.exits[0]);
        assert_eq!(e.next, x.next);
        // The sampled state of the end is the cell the exact model ends in.
        assert_eq!(p.states[e.state].0.state_index(), x.state);
        assert!((e.prob - 1.0).abs() < 1e-12 && (e.discount - x.discount).abs() < 1e-12);
        assert!((e.steps - x.steps).abs() < 1e-12);
    }
    assert_eq!(p.rollouts_run, 10);
}

#[test]
fn under_slip_the_estimate_is_near_the_exact_distribution_and_repeats_per_seed() {
    // `F a | F b` from the middle under slip 0.3: the first option's runs end at
    // either end of the corridor, after a random number of steps.
    let m = matching("F a | F b");
    let a = &m.automaton;
    let cfg = ComposeConfig::default();
    let world = Corridor::new(0.3);
    let u = m.new[0];
    let o = candidate_options(
        a,
        &(2..a.num_states())
            .filter(|&q| m.learned[q].is_some())
            .collect::<Vec<_>>(),
        u,
        false,
    )[0];
    let exact = exit_model(
        &world,
        a,
        &m.learned,
        &classes(&m),
        &mut Walk,
        cfg.gamma,
        cfg.option_steps,
        None,
        o,
        u,
        LEN / 2,
    );
    let estimate = |seed| {
        let rcfg = RolloutConfig {
            rollouts: 4000,
            depth: 2,
            seed,
            ..RolloutConfig::default()
        };
        let mut p = RolloutPlanner::new(a.clone(), m.learned.clone(), cfg, rcfg);
        let s = p.state_of(&world).unwrap();
        p.model(&mut Walk, o, u, s).unwrap().clone()
    };
    let est = estimate(7);
    assert_eq!(est, estimate(7));
    assert_ne!(est, estimate(8));
    // Both ends satisfy the task (the exact model has an exit at each end, the
    // estimate one `true` exit), after a random number of steps.
    assert!(exact.exits.iter().all(|e| e.next == Automaton::TRUE));
    assert_eq!(exact.exits.len(), 2);
    assert_eq!(est.exits.len(), 1);
    assert_eq!(est.exits[0].next, Automaton::TRUE);
    let sum = |m: &ExitModel, f: fn(&Exit) -> f64| m.exits.iter().map(f).sum::<f64>();
    assert!((sum(&est, |e| e.prob) - 1.0).abs() < 1e-9);
    assert!((sum(&exact, |e| e.prob) - 1.0).abs() < 1e-9);
    let (d, dx) = (sum(&est, |e| e.discount), sum(&exact, |e| e.discount));
    assert!((d - dx).abs() < 0.02, "{d} vs {dx}");
    let (k, kx) = (sum(&est, |e| e.steps), sum(&exact, |e| e.steps));
    assert!((k - kx).abs() < 0.3, "{k} vs {kx}");
    assert!(k > 3.5, "slips lengthen the runs: {k}");
}

#[test]
fn the_planner_orders_two_options_and_never_runs_one_that_falsifies() {
    let cfg = ComposeConfig::default();
    let rcfg = RolloutConfig::default();
    let world = Corridor::new(0.0);
    // `F (b & F a)`: right first, then left.
    let m = matching("F (b & F a)");
    let mut p = RolloutPlanner::new(m.automaton.clone(), m.learned.clone(), cfg, rcfg);
    let s = p.state_of(&world).unwrap();
    let u = m.new[0];
    let v = p.plan(&mut Walk, u, s).unwrap();
    // 3 steps right, then 6 left: satisfied on step 9.
    assert!((v - cfg.gamma.powi(8)).abs() < 1e-12, "{v}");
    assert_eq!(
        m.learned[p.choice(&mut Walk, u, s).unwrap().unwrap()],
        Some(1)
    );
    // `!h U b`: `F a` passes h and falsifies; `F b` is the plan.
    let m = matching("!h U b");
    let mut p = RolloutPlanner::new(m.automaton.clone(), m.learned.clone(), cfg, rcfg);
    let s = p.state_of(&world).unwrap();
    let u = m.new[0];
    let fa = (0..m.automaton.num_states())
        .find(|&q| m.learned[q] == Some(0))
        .unwrap();
    let m_fa = p.model(&mut Walk, fa, u, s).unwrap().clone();
    assert!(m_fa.falsify == 1.0, "{m_fa:?} {:?}", m.automaton.states());
    assert_eq!(
        m.learned[p.choice(&mut Walk, u, s).unwrap().unwrap()],
        Some(1)
    );
    // `!h U a`: `F a` passes h, and `F b` only leads to where `F a` passes h:
    // no plan, and the edge to `true` is missing.
    let m = matching("!h U a");
    let mut p = RolloutPlanner::new(m.automaton.clone(), m.learned.clone(), cfg, rcfg);
    let s = p.state_of(&world).unwrap();
    assert_eq!(p.plan(&mut Walk, m.new[0], s).unwrap(), 0.0);
    assert_eq!(p.choice(&mut Walk, m.new[0], s).unwrap(), None);
    assert_eq!(p.missing_edges(m.new[0]), vec![(m.new[0], Automaton::TRUE)]);
}
