//! LPOPL and DQN-L: agents that act ε-greedily on one Q-function per
//! (task, automaton state), and differ in which Q-functions learn from a transition.
//!
//! - **LPOPL** (the paper's Algorithms 1 and 3): one member per sub-task of the
//!   minimised automaton, shared by all tasks; every transition updates every
//!   member, each with the reward and bootstrap of its own progression.
//! - **DQN-L**: one member per (task, automaton state reachable from the task), the
//!   product MDP of each task; a transition updates only the current task's current
//!   state, and only in that task's episodes. With the DQN learner each task has one
//!   network whose input is the features plus a one-hot of the automaton state.

use rand::Rng;

use crate::learn::{Member, Next, Obs, QFunctions, Successors};
use crate::ltl::{Automaton, StateId};

use super::{Agent, Mode};

/// The first sub-task's automaton state: states 0 and 1 are `true` and `false`.
const FIRST_SUBTASK: StateId = 2;

/// LPOPL's member of sub-task `q` (an automaton state neither `true` nor `false`):
/// members number the sub-tasks in automaton order.
#[inline]
pub fn subtask_member(q: StateId) -> usize {
    debug_assert!(!Automaton::is_terminal(q), "true and false are no sub-task");
    q - FIRST_SUBTASK
}

/// The sub-task (automaton state) of LPOPL's member `m` ([`subtask_member`]'s inverse).
#[inline]
pub fn member_subtask(m: usize) -> StateId {
    m + FIRST_SUBTASK
}

/// The members of LPOPL: one per sub-task ([`subtask_member`]).
pub fn lpopl_successors(automaton: &Automaton) -> Successors {
    let k = automaton.num_subtasks();
    Successors::from_fn(k, automaton.classes().len(), |m, c| {
        code(automaton.next(member_subtask(m), c), subtask_member)
    })
}

fn code(r: StateId, member: impl Fn(StateId) -> usize) -> Next {
    match r {
        Automaton::TRUE => Next::True,
        Automaton::FALSE => Next::False,
        r => Next::Member(member(r)),
    }
}

/// The members of DQN-L: (task, state) pairs for the states reachable from each task.
#[derive(Clone, Debug)]
pub struct Product {
    /// `index[task][q]`: the member of (task, q), if q is reachable from the task.
    pub index: Vec<Vec<Option<usize>>>,
    /// The (task, q) of every member.
    pub pairs: Vec<(usize, StateId)>,
}

impl Product {
    /// The reachable (task, state) pairs of every task.
    pub fn new(automaton: &Automaton) -> Product {
        let nq = automaton.num_states();
        let mut index = vec![vec![None; nq]; automaton.tasks().len()];
        let mut pairs = Vec::new();
        for (t, &q0) in automaton.tasks().iter().enumerate() {
            let mut stack = vec![q0];
            while let Some(q) = stack.pop() {
                if Automaton::is_terminal(q) || index[t][q].is_some() {
                    continue;
                }
                index[t][q] = Some(pairs.len());
                pairs.push((t, q));
                stack.extend((0..automaton.classes().len()).map(|c| automaton.next(q, c)));
            }
        }
        Product { index, pairs }
    }

    /// The successor table over the pairs.
    pub fn successors(&self, automaton: &Automaton) -> Successors {
        Successors::from_fn(self.pairs.len(), automaton.classes().len(), |m, c| {
            let (t, q) = self.pairs[m];
            code(automaton.next(q, c), |r| {
                self.index[t][r].expect("successors of reachable states are reachable")
            })
        })
    }
}

/// Which members an agent updates.
#[derive(Clone, Debug)]
enum Kind {
    Lpopl,
    DqnL(Product),
}

/// An ε-greedy agent over member Q-functions: LPOPL or DQN-L.
pub struct FlatAgent<Q> {
    q: Q,
    kind: Kind,
}

impl<Q: QFunctions> FlatAgent<Q> {
    /// LPOPL over the sub-tasks of `automaton`; `q` must be built with
    /// [`lpopl_successors`] of it, every member learning from every transition.
    pub fn lpopl(q: Q, automaton: &Automaton) -> FlatAgent<Q> {
        debug_assert_eq!(q.successors(), &lpopl_successors(automaton));
        FlatAgent {
            q,
            kind: Kind::Lpopl,
        }
    }

    /// DQN-L over `product`; `q` must be built with its
    /// [`Product::successors`], only the current member learning.
    pub fn dqn_l(q: Q, automaton: &Automaton, product: Product) -> FlatAgent<Q> {
        debug_assert_eq!(q.successors(), &product.successors(automaton));
        FlatAgent {
            q,
            kind: Kind::DqnL(product),
        }
    }

    fn member(&self, task: usize, q: StateId) -> Member {
        Member(match &self.kind {
            Kind::Lpopl => subtask_member(q),
            Kind::DqnL(p) => p.index[task][q].expect("the task's current state is reachable"),
        })
    }

    /// The action for `task` in automaton state `q` at `obs` ([`Agent::act`]).
    fn choose(&mut self, task: usize, q: StateId, obs: &Obs<'_>, mode: Mode<'_>) -> usize {
        let m = self.member(task, q);
        match mode {
            Mode::Test => self.q.greedy(m, obs, None),
            Mode::Train { epsilon, rng } => {
                if rng.random::<f64>() < epsilon {
                    rng.random_range(0..self.q.num_actions())
                } else {
                    let r = rng.random::<f32>();
                    self.q.greedy(m, obs, Some(r))
                }
            }
        }
    }
}

impl<Q: QFunctions> Agent for FlatAgent<Q> {
    fn needs_features(&self) -> bool {
        self.q.needs_features()
    }

    fn one_pass_serves_all(&self) -> bool {
        self.q.one_pass_serves_all()
    }

    fn begin(&mut self, _task: usize, _q: StateId, _obs: &Obs<'_>, _test: bool) {}

    fn act(&mut self, task: usize, q: StateId, obs: &Obs<'_>, mode: Mode<'_>, action: &mut usize) {
        *action = self.choose(task, q, obs, mode);
    }

    fn record(
        &mut self,
        task: usize,
        q: StateId,
        obs: &Obs<'_>,
        action: &usize,
        obs2: &Obs<'_>,
        class: u32,
        _q2: StateId,
    ) {
        let m = self.member(task, q);
        self.q.record(obs, *action, obs2, class, m);
    }

    fn update(&mut self, task: usize, q: StateId) {
        let m = self.member(task, q);
        self.q.update(m);
    }

    fn num_members(&self) -> usize {
        self.q.members()
    }

    fn save(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        self.q.save(w)
    }

    fn export_weights(&self, dir: &std::path::Path) -> std::io::Result<()> {
        self.q.export_weights(dir)
    }

    fn import_weights(&mut self, dir: &std::path::Path) -> std::io::Result<()> {
        self.q.import_weights(dir)
    }

    fn lpopl_learner(&mut self) -> Option<&mut dyn std::any::Any> {
        match self.kind {
            Kind::Lpopl => self.q.as_any(),
            Kind::DqnL(_) => None,
        }
    }

    fn load(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<()> {
        self.q.load(r)
    }
}
