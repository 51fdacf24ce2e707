//! Learning tests on tiny budgets: tabular agents learn, the tester's normalisation
//! is exact, and the same seed gives the same run.

use std::fs;
use std::path::Path;

use lpopl::algo::{self, Agent, Algo, Mode, Problem, TrainConfig};
use lpopl::env::craft::CraftWorld;
use lpopl::env::Model;
use lpopl::experiment::agents::tabular_agent;
use lpopl::experiment::train::run;
use lpopl::experiment::world::{setup, Craft};
use lpopl::learn::Obs;
use lpopl::ltl::{Automaton, StateId};
use lpopl::run::RunConfig;

use crate::common::{SMALL_MAP, TWO_TASKS};

/// A run configuration on the small map and the two-task set, in `dir`.
fn small(dir: &Path, algo: Algo, steps: u64) -> RunConfig {
    let mut cfg = crate::common::config(dir, SMALL_MAP, TWO_TASKS, algo);
    cfg.train.steps = steps;
    cfg.train.test_every = 50;
    cfg
}

#[test]
fn tabular_lpopl_learns_a_small_map_within_a_few_thousand_steps() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = small(dir.path(), Algo::Lpopl, 3_000);
    let s = run(&cfg, &dir.path().join("run"), |_| {}).unwrap();
    assert_eq!(s.final_score, 1.0);
    assert!(s.steps_to_1.unwrap() <= 3_000);
    assert_eq!(s.subtasks, 4);
}

#[test]
fn every_tabular_algorithm_runs_and_scores_in_range() {
    let dir = tempfile::tempdir().unwrap();
    for algo in [Algo::DqnL, Algo::HrlE, Algo::HrlL] {
        let cfg = small(dir.path(), algo, 20_000);
        let s = run(&cfg, &dir.path().join(algo.name()), |_| {}).unwrap();
        assert!(
            (0.0..=1.0).contains(&s.final_score),
            "{}: {}",
            algo.name(),
            s.final_score
        );
        // On a map this small every method finds both objects.
        assert!(s.final_score > 0.5, "{}: {}", algo.name(), s.final_score);
    }
}

#[test]
fn same_seed_same_files() {
    let dir = tempfile::tempdir().unwrap();
    for algo in [Algo::Lpopl, Algo::HrlL] {
        let mut cfg = small(dir.path(), algo, 2_000);
        cfg.train.seed = 7;
        let a = dir.path().join(format!("{}-a", algo.name()));
        let b = dir.path().join(format!("{}-b", algo.name()));
        run(&cfg, &a, |_| {}).unwrap();
        run(&cfg, &b, |_| {}).unwrap();
        for f in ["curve.csv", "config.toml"] {
            assert_eq!(
                fs::read(a.join(f)).unwrap(),
                fs::read(b.join(f)).unwrap(),
                "{f}"
            );
        }
        cfg.train.seed = 8;
        let c = dir.path().join(format!("{}-c", algo.name()));
        run(&cfg, &c, |_| {}).unwrap();
        // A different seed explores differently (the curves differ somewhere).
        assert_ne!(
            fs::read(a.join("curve.csv")).unwrap(),
            fs::read(c.join("curve.csv")).unwrap()
        );
    }
}

/// An agent that follows a shortest path found by breadth-first search backwards
/// over (state, automaton state): the optimal policy of a deterministic world.
struct Oracle {
    dist: Vec<u32>,
    nq: usize,
    next: Vec<usize>,
    na: usize,
}

impl Oracle {
    fn new(p: &Problem<CraftWorld>) -> Oracle {
        let (ns, nq, na) = (
            Model::num_states(&p.env),
            p.automaton.num_states(),
            Model::num_actions(&p.env),
        );
        let mut next = vec![0; ns * na];
        let mut succ = Vec::new();
        for s in 0..ns {
            for a in 0..na {
                succ.clear();
                p.env.successors(s, a, &mut succ);
                next[s * na + a] = succ[0].0;
            }
        }
        // dist[(s, q)]: fewest steps to true from state s with task state q, by
        // value iteration to a fixed point (small enough here).
        let mut dist = vec![u32::MAX; ns * nq];
        loop {
            let mut changed = false;
            for s in 0..ns {
                for q in 2..nq {
                    for a in 0..na {
                        let t = next[s * na + a];
                        let r = p.advance(q, p.env.state_label(t));
                        let d = match r {
                            Automaton::TRUE => 1,
                            Automaton::FALSE => continue,
                            r => dist[t * nq + r].saturating_add(1),
                        };
                        if d < dist[s * nq + q] {
                            dist[s * nq + q] = d;
                            changed = true;
                        }
                    }
                }
            }
            if !changed {
                break;
            }
        }
        Oracle { dist, nq, next, na }
    }
}

#[test]
fn the_testers_normalisation_is_one_for_an_optimal_policy() {
    let dir = tempfile::tempdir().unwrap();
    for tasks in ["sequence", "safety"] {
        let mut cfg = small(dir.path(), Algo::Lpopl, 1);
        cfg.tasks = tasks.into();
        cfg.map = "0".into();
        let su = setup(&cfg).unwrap();
        let p = &su.problem;
        let mut oracle = Oracle::new(p);
        let mut env = p.env.clone();
        let mut features = Vec::new();
        let scores = algo::test(
            p,
            &mut OracleBy(&mut oracle, p),
            &cfg.train,
            &mut env,
            &mut features,
        )
        .unwrap();
        assert!(
            scores.iter().all(|&s| (s - 1.0).abs() < 1e-12),
            "{tasks}: {scores:?}"
        );
    }
    // And a policy that never moves towards anything scores 0.
    let cfg = small(dir.path(), Algo::Lpopl, 1);
    let mut su = setup(&cfg).unwrap();
    let mut agent = tabular_agent(&Craft, &cfg, &mut su).unwrap();
    let mut env = su.problem.env.clone();
    let scores = algo::test(
        &su.problem,
        agent.as_mut(),
        &TrainConfig::default(),
        &mut env,
        &mut Vec::new(),
    )
    .unwrap();
    assert_eq!(scores, vec![0.0, 0.0]);
}

/// The oracle's choice: the action whose successor is closest to `true`.
struct OracleBy<'a>(&'a mut Oracle, &'a Problem<CraftWorld>);

impl Agent for OracleBy<'_> {
    fn needs_features(&self) -> bool {
        false
    }
    fn begin(&mut self, _: usize, _: StateId, _: &Obs<'_>, _: bool) {}
    fn act(&mut self, _: usize, q: StateId, obs: &Obs<'_>, _: Mode<'_>, action: &mut usize) {
        let o = &*self.0;
        *action = (0..o.na)
            .min_by_key(|&a| {
                let t = o.next[obs.state * o.na + a];
                match self.1.advance(q, self.1.env.state_label(t)) {
                    Automaton::TRUE => 0,
                    Automaton::FALSE => u32::MAX,
                    r => o.dist[t * o.nq + r].saturating_add(1),
                }
            })
            .expect("at least one action");
    }
    fn record(
        &mut self,
        _: usize,
        _: StateId,
        _: &Obs<'_>,
        _: &usize,
        _: &Obs<'_>,
        _: u32,
        _: StateId,
    ) {
    }
    fn update(&mut self, _: usize, _: StateId) {}
    fn num_members(&self) -> usize {
        0
    }
}

/// The last row of a run's `curve.csv`, as numbers (the mean left out).
fn last_test(dir: &Path) -> Vec<f64> {
    let text = fs::read_to_string(dir.join("curve.csv")).unwrap();
    let row = text.lines().last().unwrap();
    let cells: Vec<f64> = row.split(',').skip(1).map(|c| c.parse().unwrap()).collect();
    cells[..cells.len() - 1].to_vec()
}

#[test]
fn save_then_load_gives_the_same_greedy_policy() {
    use lpopl::experiment::saved::load_agent;
    use lpopl::experiment::train::{run_with, RunOptions};
    use lpopl::run::Learner;
    let dir = tempfile::tempdir().unwrap();
    for (learner, algo) in [
        (Learner::Tabular, Algo::Lpopl),
        (Learner::Tabular, Algo::HrlL),
        (Learner::Dqn, Algo::Lpopl),
    ] {
        let mut cfg = small(dir.path(), algo, 1_500);
        cfg.learner = learner;
        cfg.train.test_every = 1_500;
        let out = dir
            .path()
            .join(format!("{}-{}", learner.as_str(), algo.name()));
        run_with(
            &cfg,
            &out,
            RunOptions {
                fresh: true,
                save: true,
                ..RunOptions::default()
            },
            |_| {},
        )
        .unwrap();
        assert_eq!(
            out.join("weights.safetensors").exists(),
            learner == Learner::Dqn
        );
        let (cfg2, su, mut agent) = load_agent(&out, None).unwrap();
        assert_eq!(
            (cfg2.algo, cfg2.learner, &cfg2.train),
            (cfg.algo, cfg.learner, &cfg.train)
        );
        let mut env = su.problem.env.clone();
        let scores = algo::test(
            &su.problem,
            agent.as_mut(),
            &cfg.train,
            &mut env,
            &mut Vec::new(),
        )
        .unwrap();
        let rounded: Vec<f64> = scores.iter().map(|s| (s * 1e6).round() / 1e6).collect();
        assert_eq!(
            rounded,
            last_test(&out),
            "{} {}",
            learner.as_str(),
            algo.name()
        );
    }
}
