//! A tiny continuous world: a point in the unit square moved by actions in
//! [−1, 1]², with two labelled regions. LPOPL with the SAC learner learns each
//! task, SAC-L runs, a run resumes bit for bit, and bad combinations are refused.

use std::fs;
use std::path::Path;

use lpopl::algo::{Algo, Problem, Tasks};
use lpopl::env::{ActionSpace, Env, Step};
use lpopl::experiment::agents::build_agent;
use lpopl::experiment::train::{run_in, RunOptions};
use lpopl::experiment::world::{Setup, World};
use lpopl::ltl::{Alphabet, Automaton, Label, TaskSet, Vocab};
use lpopl::run::{Learner, RunConfig};

use crate::common::whole_and_resumed;

/// The region `a` is a disc on the left, `b` one on the right; the point starts
/// between them and moves by at most 0.1 per axis a step.
#[derive(Clone)]
struct Point {
    vocab: Vocab,
    pos: [f32; 2],
    steps: u32,
    /// The bounds of its box (the test of infinite ones changes them).
    high: f32,
}

const A: [f32; 2] = [0.15, 0.5];
const B: [f32; 2] = [0.85, 0.5];
const RADIUS: f32 = 0.1;
const START: [f32; 2] = [0.5, 0.5];
/// A training episode the environment cuts at this many steps.
const LIMIT: u32 = 40;

impl Point {
    fn new() -> Point {
        let mut vocab = Vocab::new();
        vocab.add("a", None).unwrap();
        vocab.add("b", None).unwrap();
        Point {
            vocab,
            pos: START,
            steps: 0,
            high: 1.0,
        }
    }

    fn within(&self, c: [f32; 2]) -> bool {
        let (dx, dy) = (self.pos[0] - c[0], self.pos[1] - c[1]);
        dx * dx + dy * dy <= RADIUS * RADIUS
    }
}

impl Env for Point {
    type Action = Vec<f32>;
    fn vocab(&self) -> &Vocab {
        &self.vocab
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Box {
            low: vec![-1.0; 2],
            high: vec![self.high; 2],
        }
    }
    fn reset(&mut self, _seed: u64) -> Label {
        self.pos = START;
        self.steps = 0;
        self.label()
    }
    fn step(&mut self, action: &Vec<f32>) -> Step {
        assert_eq!(action.len(), 2);
        for (p, &a) in self.pos.iter_mut().zip(action) {
            assert!(
                (-1.0..=1.0).contains(&a),
                "an action within the bounds: {a}"
            );
            *p = (*p + 0.1 * a).clamp(0.0, 1.0);
        }
        self.steps += 1;
        Step {
            label: self.label(),
            terminated: false,
            truncated: self.steps >= LIMIT,
        }
    }
    fn label(&self) -> Label {
        let mut l = Label::EMPTY;
        if self.within(A) {
            l = l.with(self.vocab.lookup("a").unwrap());
        }
        if self.within(B) {
            l = l.with(self.vocab.lookup("b").unwrap());
        }
        l
    }
    fn num_features(&self) -> usize {
        2
    }
    fn features(&self, out: &mut [f32]) {
        out.copy_from_slice(&self.pos);
    }
    fn num_states(&self) -> usize {
        1
    }
    fn state_index(&self) -> usize {
        0
    }
    fn is_dead_end(&self) -> bool {
        false
    }
    fn fork(&self) -> anyhow::Result<Point> {
        Ok(self.clone())
    }
    fn save_state(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        w.write_all(&self.pos[0].to_le_bytes())?;
        w.write_all(&self.pos[1].to_le_bytes())?;
        w.write_all(&self.steps.to_le_bytes())
    }
    fn load_state(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<bool> {
        let mut b = [0u8; 12];
        r.read_exact(&mut b)?;
        let f = |i: usize| f32::from_le_bytes(b[i..i + 4].try_into().unwrap());
        self.pos = [f(0), f(4)];
        self.steps = u32::from_le_bytes(b[8..12].try_into().unwrap());
        Ok(true)
    }
}

struct Points(Point);

impl World for Points {
    type Env = Point;
    fn run_tasks(&self, cfg: &RunConfig) -> anyhow::Result<(TaskSet, Vec<usize>)> {
        lpopl::experiment::world::load_run_tasks(cfg, Some(&self.0.vocab))
    }
    fn setup(
        &self,
        cfg: &RunConfig,
        mut tasks: TaskSet,
        present: usize,
    ) -> anyhow::Result<Setup<Point>> {
        tasks.tasks.truncate(present);
        let formulas = tasks.formulas();
        let env = self.0.clone();
        let automaton = Automaton::build(
            &mut tasks.store,
            &env.vocab,
            &formulas,
            &Alphabet::AllLabels,
        )?;
        // The fewest steps to either disc: 0.35 − 0.1 at 0.1 a step, 3 steps.
        let optimal = vec![cfg.train.gamma.powi(2); formulas.len()];
        let n = formulas.len();
        Ok(Setup {
            problem: Problem::new(env, automaton, optimal),
            tasks,
            optimal_steps: vec![Some(3); n],
            p_succ: 0.9,
        })
    }
    fn labels(&self, _env: &Point) -> anyhow::Result<Option<Vec<Label>>> {
        Ok(None)
    }
}

fn config(algo: Algo) -> RunConfig {
    let mut cfg = RunConfig {
        algo,
        learner: Learner::Sac,
        tasks: Tasks::Formulas(vec!["F a".into(), "F b".into()]),
        ..RunConfig::default()
    };
    cfg.train.steps = 4_000;
    cfg.train.test_every = 500;
    cfg.train.test_steps = 30;
    cfg.train.checkpoint_every = 1_000;
    cfg.sac.hidden = vec![32, 32];
    cfg.sac.batch = 32;
    cfg.sac.lr = 1e-3;
    cfg.sac.learning_starts = 200;
    cfg.sac.threads = 1;
    cfg
}

/// The rows of a run's curve: each test's scores per task.
fn curve(dir: &Path) -> Vec<Vec<f64>> {
    fs::read_to_string(dir.join("curve.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|c| c.parse().unwrap()).collect())
        .collect()
}

#[test]
fn lpopl_with_sac_learns_each_task_of_a_continuous_world() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(Algo::Lpopl);
    run_in(
        &Points(Point::new()),
        &cfg,
        dir.path(),
        RunOptions::default(),
        |_| {},
        &mut None,
    )
    .unwrap();
    let rows = curve(dir.path());
    assert_eq!(rows.len(), 8);
    let last = rows.last().unwrap();
    // Each task within two steps of the fewest (γ² of the optimum's value).
    for (t, &score) in last[..2].iter().enumerate() {
        assert!(score >= 0.81 - 1e-9, "task {t} scores {score}: {rows:?}");
    }
    let written = fs::read_to_string(dir.path().join("config.toml")).unwrap();
    assert!(
        written.contains("[sac]") && written.contains("learner = \"sac\""),
        "{written}"
    );
}

#[test]
fn an_interrupted_sac_run_resumes_bit_for_bit_and_sac_l_runs_too() {
    for algo in [Algo::Lpopl, Algo::DqnL] {
        let mut cfg = config(algo);
        cfg.train.steps = 2_500;
        let world = Points(Point::new());
        let (whole, cut, first) = whole_and_resumed(&world, &cfg, 1_000, |_| {});
        assert_eq!(first, Some(1_500), "{algo:?} resumed after step 1 000");
        assert_eq!(
            fs::read(whole.path().join("curve.csv")).unwrap(),
            fs::read(cut.path().join("curve.csv")).unwrap(),
            "{algo:?}"
        );
        // The run learned something (SAC-L too: one of the two tasks at least).
        let rows = curve(whole.path());
        assert!(
            rows.last().unwrap()[..2].iter().any(|&s| s > 0.5),
            "{algo:?}: {rows:?}"
        );
    }
}

#[test]
fn discrete_learners_on_a_box_and_sac_on_discrete_actions_are_refused() {
    let world = Points(Point::new());
    for learner in [Learner::Tabular, Learner::Dqn] {
        let cfg = RunConfig {
            learner,
            ..config(Algo::Lpopl)
        };
        let (tasks, _) = world.run_tasks(&cfg).unwrap();
        let mut setup = world.setup(&cfg, tasks, 2).unwrap();
        let e = build_agent(&world, &cfg, &mut setup)
            .err()
            .expect("refused");
        let e = format!("{e:#}");
        assert!(
            e.contains("a box of 2 dimensions") && e.contains("--learner sac"),
            "{e}"
        );
    }
    // HRL has no SAC form.
    let cfg = config(Algo::HrlE);
    let (tasks, _) = world.run_tasks(&cfg).unwrap();
    let mut setup = world.setup(&cfg, tasks, 2).unwrap();
    let e = format!(
        "{:#}",
        build_agent(&world, &cfg, &mut setup)
            .err()
            .expect("refused")
    );
    assert!(e.contains("hrl-e with the sac learner"), "{e}");
    // Infinite bounds.
    let mut inf = Point::new();
    inf.high = f32::INFINITY;
    let world = Points(inf);
    let cfg = config(Algo::Lpopl);
    let (tasks, _) = world.run_tasks(&cfg).unwrap();
    let mut setup = world.setup(&cfg, tasks, 2).unwrap();
    let e = format!(
        "{:#}",
        build_agent(&world, &cfg, &mut setup)
            .err()
            .expect("refused")
    );
    assert!(e.contains("finite bounds"), "{e}");
}

#[test]
fn sac_on_the_craft_world_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = RunConfig {
        learner: Learner::Sac,
        ..RunConfig::default()
    };
    let e = lpopl::experiment::train::run(&cfg, dir.path(), |_| {}).unwrap_err();
    let e = format!("{e:#}");
    assert!(
        e.contains("4 discrete actions") && e.contains("continuous"),
        "{e}"
    );
}
