//! Environments with more (or fewer) actions than the craft world's four: the
//! learners take any number of discrete actions, and an environment they cannot
//! take is refused when the agent is built.

use lpopl::algo::Tasks;
use lpopl::algo::{self, Algo, Problem};
use lpopl::env::{ActionSpace, Env, Step};
use lpopl::experiment::agents::build_agent;
use lpopl::experiment::world::{Setup, World};
use lpopl::ltl::{Alphabet, Automaton, Label, TaskSet, Vocab};
use lpopl::run::{Learner, RunConfig};

/// A corridor of `len` cells: the last action moves right, the first left, the
/// others stay; `goal` holds at the far end. Features: a one-hot of the cell.
#[derive(Clone)]
struct Corridor {
    vocab: Vocab,
    len: usize,
    actions: usize,
    at: usize,
}

impl Corridor {
    fn new(len: usize, actions: usize) -> Corridor {
        let mut vocab = Vocab::new();
        vocab.add("goal", None).unwrap();
        Corridor {
            vocab,
            len,
            actions,
            at: 0,
        }
    }
}

impl Env for Corridor {
    type Action = usize;
    fn vocab(&self) -> &Vocab {
        &self.vocab
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(self.actions)
    }
    fn reset(&mut self, _seed: u64) -> Label {
        self.at = 0;
        self.label()
    }
    fn step(&mut self, &action: &usize) -> Step {
        if action + 1 == self.actions {
            self.at = (self.at + 1).min(self.len - 1);
        } else if action == 0 {
            self.at = self.at.saturating_sub(1);
        }
        Step {
            label: self.label(),
            terminated: false,
            truncated: false,
        }
    }
    fn label(&self) -> Label {
        if self.at + 1 == self.len {
            Label::single(self.vocab.lookup("goal").unwrap())
        } else {
            Label::EMPTY
        }
    }
    fn num_features(&self) -> usize {
        self.len
    }
    fn features(&self, out: &mut [f32]) {
        out.fill(0.0);
        out[self.at] = 1.0;
    }
    fn num_states(&self) -> usize {
        self.len
    }
    fn state_index(&self) -> usize {
        self.at
    }
    fn is_dead_end(&self) -> bool {
        false
    }
    fn fork(&self) -> anyhow::Result<Corridor> {
        Ok(self.clone())
    }
}

/// The world of a corridor: its tasks are the configuration's formulas.
struct Corridors(Corridor);

impl World for Corridors {
    type Env = Corridor;
    fn run_tasks(&self, cfg: &RunConfig) -> anyhow::Result<(TaskSet, Vec<usize>)> {
        lpopl::experiment::world::load_run_tasks(cfg, Some(&self.0.vocab))
    }
    fn setup(
        &self,
        cfg: &RunConfig,
        tasks: TaskSet,
        _present: usize,
    ) -> anyhow::Result<Setup<Corridor>> {
        Ok(corridor_setup(cfg, tasks, self.0.clone()))
    }
    fn labels(&self, _env: &Corridor) -> anyhow::Result<Option<Vec<Label>>> {
        Ok(None)
    }
}

fn corridor_setup(cfg: &RunConfig, mut tasks: TaskSet, env: Corridor) -> Setup<Corridor> {
    let formulas = tasks.formulas();
    let automaton = Automaton::build(
        &mut tasks.store,
        &env.vocab,
        &formulas,
        &Alphabet::AllLabels,
    )
    .unwrap();
    // The fewest steps: walk right from cell 0 to the last cell.
    let optimal = vec![cfg.train.gamma.powi(env.len as i32 - 2)];
    Setup {
        problem: Problem::new(env, automaton, optimal),
        tasks,
        optimal_steps: vec![None],
        p_succ: 0.9,
    }
}

fn corridor_config(learner: Learner) -> RunConfig {
    let mut cfg = RunConfig {
        algo: Algo::Lpopl,
        learner,
        tasks: Tasks::Formulas(vec!["F goal".into()]),
        ..RunConfig::default()
    };
    cfg.train.steps = 3_000;
    cfg.train.test_every = 500;
    cfg.train.epsilon.steps = 1_000;
    cfg.dqn.learning_starts = 200;
    cfg.dqn.bank.hidden = vec![32];
    cfg.dqn.bank.lr = 1e-3;
    cfg
}

#[test]
fn eighteen_actions_are_learned_by_tabular_and_dqn_lpopl() {
    for learner in [Learner::Tabular, Learner::Dqn] {
        let cfg = corridor_config(learner);
        let world = Corridors(Corridor::new(4, 18));
        let (tasks, _) = world.run_tasks(&cfg).unwrap();
        let mut setup = world.setup(&cfg, tasks, 1).unwrap();
        let mut agent = build_agent(&world, &cfg, &mut setup).unwrap();
        let mut last = None;
        algo::train(
            &setup.problem,
            agent.as_mut(),
            &cfg.train,
            setup.p_succ,
            |p| {
                last = Some(p.mean());
                Ok(())
            },
        )
        .unwrap();
        // Only action 17 moves towards the goal: a learner that saw 16 actions
        // could not reach it.
        assert_eq!(last, Some(1.0), "{learner:?}");
    }
}

#[test]
fn an_environment_without_actions_is_refused_when_the_agent_is_built() {
    for learner in [Learner::Tabular, Learner::Dqn] {
        let cfg = corridor_config(learner);
        let world = Corridors(Corridor::new(4, 0));
        let (tasks, _) = world.run_tasks(&cfg).unwrap();
        let mut setup = world.setup(&cfg, tasks, 1).unwrap();
        let err = build_agent(&world, &cfg, &mut setup)
            .err()
            .expect("refused");
        assert!(
            format!("{err:#}").contains("no action"),
            "{learner:?}: {err:#}"
        );
    }
}
