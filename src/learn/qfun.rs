//! Q-functions of many members learned off-policy from every transition.
//!
//! A *member* is one Q-function: a sub-task of LPOPL, an option of HRL, or one
//! (task, automaton state) pair of DQN-L. [`Successors`] says, for a member and the
//! label class of s′, which member's value the target bootstraps from (or that the
//! member's formula became true or false). [`QFunctions`] is implemented by the
//! tabular learner here and by the DQN learner in [`crate::learn::dqn`].

use std::any::Any;
use std::io::{self, Read, Write};

use crate::checkpoint;
use crate::ltl::Label;

use super::tabular::{argmax_random_tie, QTable};

/// The index of a member (one Q-function) of a learner: an LPOPL sub-task, an HRL
/// option or a DQN-L (task, state) pair. The learner interface takes members in this
/// type, so an automaton state or a task index cannot be passed for one by mistake.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Member(pub usize);

/// What an agent sees of a state.
#[derive(Clone, Copy, Debug)]
pub struct Obs<'a> {
    /// The environment's dense state index.
    pub state: usize,
    /// The label of the state.
    pub label: Label,
    /// The feature vector (empty when the learner does not use features).
    pub features: &'a [f32],
}

/// The successor of a member on a label class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Next {
    /// The member's formula progressed to `true`: reward 1, no bootstrap.
    True,
    /// It progressed to `false`: reward 0, no bootstrap.
    False,
    /// Bootstrap from this member.
    Member(usize),
}

const TRUE_CODE: u32 = u32::MAX;
const FALSE_CODE: u32 = u32::MAX - 1;

/// The successor table of a set of members: `members × classes` entries.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Successors {
    members: usize,
    classes: usize,
    /// `table[class * members + member]`: class-major, so the successors of all
    /// members on one class (what a transition reads) are contiguous.
    table: Vec<u32>,
    /// For tasks over infinite traces, the transitions instead of `table`.
    omega: Option<OmegaTable>,
}

/// The successors of members whose tasks never end ([`Successors::omega`]):
/// `edges[start[i]..start[i + 1]]` for `i = class * members + member`, each
/// `(member, accepting)`, the discount γ_B of an accepting transition and its
/// reward (their bits, so that the table stays comparable).
#[derive(Clone, Debug, PartialEq, Eq)]
struct OmegaTable {
    start: Vec<u32>,
    edges: Vec<(u32, bool)>,
    gamma_b: u32,
    reward: u32,
}

impl Successors {
    /// A table from `next(member, class)` for `members` members and `classes` classes.
    pub fn from_fn(
        members: usize,
        classes: usize,
        mut next: impl FnMut(usize, usize) -> Next,
    ) -> Successors {
        let mut table = vec![0; members * classes];
        for m in 0..members {
            for c in 0..classes {
                table[c * members + m] = match next(m, c) {
                    Next::True => TRUE_CODE,
                    Next::False => FALSE_CODE,
                    Next::Member(j) => {
                        assert!(j < members, "successor {j} of member {m} is not a member");
                        j as u32
                    }
                };
            }
        }
        Successors {
            members,
            classes,
            table,
            omega: None,
        }
    }

    /// The successors of members over infinite traces: `edges(member, class)`
    /// lists the transitions `(member, accepting)` the member may take on the
    /// class (the agent chooses one; none: the task is lost). A target is then the
    /// best of its transitions: on an accepting one reward `1 − gamma_b` and
    /// discount `gamma_b` (Bozkurt et al., ICRA 2020), elsewhere reward 0 and the
    /// learner's discount; no transition, 0.
    pub fn omega(
        members: usize,
        classes: usize,
        gamma_b: f32,
        mut edges: impl FnMut(usize, usize) -> Vec<(usize, bool)>,
    ) -> Successors {
        let mut start = vec![0u32];
        let mut all = Vec::new();
        for c in 0..classes {
            for m in 0..members {
                for (j, acc) in edges(m, c) {
                    assert!(j < members, "successor {j} of member {m} is not a member");
                    all.push((j as u32, acc));
                }
                start.push(all.len() as u32);
            }
        }
        Successors {
            members,
            classes,
            table: vec![FALSE_CODE; members * classes],
            omega: Some(OmegaTable {
                start,
                edges: all,
                gamma_b: gamma_b.to_bits(),
                reward: (1.0 - gamma_b).to_bits(),
            }),
        }
    }

    /// The table with `reward` on an accepting transition instead of `1 − γ_B`
    /// (a scale of every value: the greedy choices stay). Unchanged for a table
    /// of [`Successors::from_fn`].
    pub fn with_accepting_reward(mut self, reward: f32) -> Successors {
        if let Some(o) = &mut self.omega {
            o.reward = reward.to_bits();
        }
        self
    }

    /// Whether the members' tasks never end ([`Successors::omega`]).
    pub fn is_omega(&self) -> bool {
        self.omega.is_some()
    }

    /// The transitions of member `m` on `class` over infinite traces (empty for
    /// a table of [`Successors::from_fn`]).
    pub fn edges(&self, m: usize, class: u32) -> &[(u32, bool)] {
        match &self.omega {
            Some(o) => {
                let i = class as usize * self.members + m;
                &o.edges[o.start[i] as usize..o.start[i + 1] as usize]
            }
            None => &[],
        }
    }

    /// The accepting discount γ_B of a table of [`Successors::omega`].
    pub fn accepting_discount(&self) -> Option<f32> {
        self.omega.as_ref().map(|o| f32::from_bits(o.gamma_b))
    }

    /// The reward of an accepting transition of a table of [`Successors::omega`].
    pub fn accepting_reward(&self) -> Option<f32> {
        self.omega.as_ref().map(|o| f32::from_bits(o.reward))
    }

    /// Over infinite traces, the target of member `m` on `class`: the best of its
    /// transitions (see [`Successors::omega`]), `value(j)` being member `j`'s value
    /// at s′. None for a table of [`Successors::from_fn`].
    #[inline]
    pub fn omega_target(
        &self,
        m: usize,
        class: u32,
        gamma: f32,
        value: impl Fn(usize) -> f32,
    ) -> Option<f32> {
        let o = self.omega.as_ref()?;
        let gamma_b = f32::from_bits(o.gamma_b);
        let reward = f32::from_bits(o.reward);
        let i = class as usize * self.members + m;
        let edges = &o.edges[o.start[i] as usize..o.start[i + 1] as usize];
        Some(edges.iter().fold(0.0f32, |best, &(j, acc)| {
            let v = value(j as usize);
            let t = if acc { reward + gamma_b * v } else { gamma * v };
            best.max(t)
        }))
    }

    /// The number of members.
    pub fn members(&self) -> usize {
        self.members
    }

    /// The number of label classes.
    pub fn classes(&self) -> usize {
        self.classes
    }

    /// The successor of member `m` on class `class`.
    #[inline]
    pub fn get(&self, m: usize, class: u32) -> Next {
        match self.table[class as usize * self.members + m] {
            TRUE_CODE => Next::True,
            FALSE_CODE => Next::False,
            j => Next::Member(j as usize),
        }
    }
}

/// Which members learn from a transition, fixed when a learner is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Members {
    /// Every member (LPOPL, HRL options): learning off-policy from every transition.
    All,
    /// Only the member the behaviour follows (DQN-L: the current task's current
    /// automaton state).
    Current,
}

/// Q-functions of many members. A learner owns its members and their successor
/// table from construction; training is two calls a step: [`QFunctions::record`]
/// hands it the transition, [`QFunctions::update`] learns.
pub trait QFunctions: Send {
    /// Whether observations must carry features.
    fn needs_features(&self) -> bool;
    /// The number of members.
    fn members(&self) -> usize;
    /// Whether one evaluation at an observation gives every member's values (a
    /// shared torso), so that asking for all members at one observation costs one
    /// pass. [default: no]
    fn one_pass_serves_all(&self) -> bool {
        false
    }
    /// The successor table of the members.
    fn successors(&self) -> &Successors;
    /// The action values of `member` at `obs`, one per action (a view into the
    /// learner's own table or output buffer, valid until the next call).
    fn values(&mut self, member: Member, obs: &Obs<'_>) -> &[f32];
    /// Records the transition (s, a, s′) whose s′ label has class `class`, taken
    /// while the behaviour followed member `current`.
    fn record(&mut self, s: &Obs<'_>, action: usize, s2: &Obs<'_>, class: u32, current: Member);
    /// Learns, once per environment step after [`QFunctions::record`]: the tabular
    /// learner updates from the transition recorded, the DQN learner trains from its
    /// replay buffer on its schedule. `current` is the member the behaviour follows.
    fn update(&mut self, current: Member);

    /// The greedy action of `member` (ties: the first), or with `rand01` in [0, 1),
    /// a uniformly random one among the ties.
    fn greedy(&mut self, member: Member, obs: &Obs<'_>, rand01: Option<f32>) -> usize {
        let v = self.values(member, obs);
        match rand01 {
            Some(r) => argmax_random_tie(v, r),
            None => super::tabular::argmax(v),
        }
    }
    /// The number of actions.
    fn num_actions(&self) -> usize;
    /// Writes the learned state (values, networks, buffers, counters) for a
    /// checkpoint.
    fn save(&self, w: &mut dyn Write) -> io::Result<()>;
    /// Writes the network weights into `dir` in safetensors format, for tools
    /// outside lpopl. [default: nothing to write (tabular)]
    fn export_weights(&self, _dir: &std::path::Path) -> io::Result<()> {
        Ok(())
    }
    /// Restores a state written by [`QFunctions::save`] into a learner built with
    /// the same settings.
    fn load(&mut self, r: &mut dyn Read) -> io::Result<()>;
    /// Reads the network weights written by [`QFunctions::export_weights`] into
    /// `dir` back into a learner built with the same settings: it then acts as
    /// the saved one did, without the rest of its training state.
    /// [default: not supported]
    fn import_weights(&mut self, _dir: &std::path::Path) -> io::Result<()> {
        Err(io::Error::new(
            io::ErrorKind::Unsupported,
            "this learner is read back from its full state (agent.bin) only",
        ))
    }
    /// The learner itself, for a warm start that hands its members to another
    /// learner of the same type, which reads it back by downcasting (the learners
    /// with members to hand over: [`TabularQ`] and [`crate::learn::DqnQ`]).
    /// [default: none]
    fn as_any(&mut self) -> Option<&mut dyn Any> {
        None
    }
}

/// Settings of the tabular learner.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TabularConfig {
    /// Learning rate α. [default: 1.0 — exact for this deterministic world]
    #[serde(with = "crate::learn::short_f32")]
    pub alpha: f32,
    /// Initial Q-value. [default: 0.0]
    #[serde(with = "crate::learn::short_f32")]
    pub init: f32,
}

impl Default for TabularConfig {
    fn default() -> Self {
        TabularConfig {
            alpha: 1.0,
            init: 0.0,
        }
    }
}

/// A transition recorded for the next update: (s, a, s′, class, current member).
type Recorded = (usize, usize, usize, u32, usize);

/// Tabular Q-functions over the environment's dense state index.
#[derive(Clone, Debug)]
pub struct TabularQ {
    table: QTable,
    gamma: f32,
    alpha: f32,
    members: usize,
    successors: Successors,
    learn: Members,
    recorded: Option<Recorded>,
    targets: Vec<f32>,
}

impl TabularQ {
    /// One Q-function per member of `successors` over `states` states and `actions`
    /// actions; `learn` says which members learn from a transition.
    pub fn new(
        cfg: TabularConfig,
        successors: Successors,
        learn: Members,
        states: usize,
        actions: usize,
        gamma: f32,
    ) -> TabularQ {
        let members = successors.members();
        TabularQ {
            table: QTable::new(members, states, actions, cfg.init),
            gamma,
            alpha: cfg.alpha,
            members,
            successors,
            learn,
            recorded: None,
            targets: vec![0.0; members],
        }
    }

    /// The table.
    pub fn table(&self) -> &QTable {
        &self.table
    }

    /// Copies members of `old` into this learner: for each `(to, from)` of
    /// `pairs`, member `to` takes `old`'s member `from` (its whole table row).
    ///
    /// # Errors
    /// If the two tables have other state or action counts, or an index is out of
    /// range.
    pub fn copy_members_from(
        &mut self,
        old: &TabularQ,
        pairs: &[(usize, usize)],
    ) -> Result<(), String> {
        let row = self.table.as_slice().len() / self.members.max(1);
        let old_row = old.table.as_slice().len() / old.members.max(1);
        if row != old_row || self.num_actions() != old.num_actions() {
            return Err(format!(
                "the tables differ in shape ({row} and {old_row} values per sub-task): \
                 another map size"
            ));
        }
        for &(to, from) in pairs {
            if to >= self.members || from >= old.members {
                return Err(format!("member {to} ← {from} is out of range"));
            }
            self.table.as_mut_slice()[to * row..(to + 1) * row]
                .copy_from_slice(&old.table.as_slice()[from * row..(from + 1) * row]);
        }
        Ok(())
    }

    #[inline]
    fn target(&self, m: usize, class: u32, s2: usize) -> f32 {
        let value = |j| self.table.max(j, s2);
        if let Some(t) = self.successors.omega_target(m, class, self.gamma, value) {
            return t;
        }
        match self.successors.get(m, class) {
            Next::True => 1.0,
            Next::False => 0.0,
            Next::Member(j) => self.gamma * self.table.max(j, s2),
        }
    }
}

impl QFunctions for TabularQ {
    fn needs_features(&self) -> bool {
        false
    }

    fn members(&self) -> usize {
        self.members
    }

    fn successors(&self) -> &Successors {
        &self.successors
    }

    fn num_actions(&self) -> usize {
        self.table.num_actions()
    }

    fn values(&mut self, member: Member, obs: &Obs<'_>) -> &[f32] {
        self.table.ensure(obs.state);
        self.table.values(member.0, obs.state)
    }

    fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        checkpoint::put_f32s(w, self.table.as_slice())
    }

    fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let values = checkpoint::get_f32s(r)?;
        self.table.set_values(values).map_err(checkpoint::invalid)
    }

    fn as_any(&mut self) -> Option<&mut dyn Any> {
        Some(self)
    }

    fn record(&mut self, s: &Obs<'_>, action: usize, s2: &Obs<'_>, class: u32, current: Member) {
        self.recorded = Some((s.state, action, s2.state, class, current.0));
    }

    fn update(&mut self, _current: Member) {
        let Some((s, action, s2, class, current)) = self.recorded.take() else {
            return;
        };
        // Targets first, then updates: every member bootstraps from the values
        // before this transition (a synchronous update, as one batch).
        self.table.ensure(s.max(s2));
        match self.learn {
            Members::All => {
                for m in 0..self.members {
                    self.targets[m] = self.target(m, class, s2);
                }
                for m in 0..self.members {
                    let t = self.targets[m];
                    self.table.update(m, s, action, t, self.alpha);
                }
            }
            Members::Current => {
                let t = self.target(current, class, s2);
                self.table.update(current, s, action, t, self.alpha);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn omega_targets_take_the_best_transition() {
        // Member 0 may stay (not accepting) or move to 1 (accepting); member 1 is
        // lost on the class.
        let succ = Successors::omega(2, 1, 0.99, |m, _| match m {
            0 => vec![(0, false), (1, true)],
            _ => vec![],
        });
        assert!(succ.is_omega());
        assert_eq!(succ.edges(0, 0), &[(0, false), (1, true)]);
        let mut q = TabularQ::new(TabularConfig::default(), succ, Members::All, 2, 1, 0.9);
        let obs = |s| Obs {
            state: s,
            label: Label::EMPTY,
            features: &[],
        };
        q.record(&obs(0), 0, &obs(1), 0, Member(0));
        q.update(Member(0));
        // The accepting transition is worth 1 − γ_B; staying, γ · 0.
        assert!((q.table().values(0, 0)[0] - 0.01).abs() < 1e-6);
        assert_eq!(q.table().values(1, 0), &[0.0]);
        // Now staying at s′ = 0 is worth γ · 0.01, less than 1 − γ_B + γ_B · 0.
        q.record(&obs(1), 0, &obs(0), 0, Member(0));
        q.update(Member(0));
        assert!((q.table().values(0, 1)[0] - 0.01).abs() < 1e-6);
    }

    #[test]
    fn an_accepting_reward_replaces_one_minus_gamma_b() {
        let edges = |m: usize, _| match m {
            0 => vec![(0, false), (1, true)],
            _ => vec![(1, true)],
        };
        let plain = Successors::omega(2, 1, 0.99, edges);
        assert_eq!(plain.accepting_reward(), Some(1.0 - 0.99f32));
        let one = plain.clone().with_accepting_reward(1.0);
        assert_eq!(one.accepting_reward(), Some(1.0));
        assert_eq!(one.accepting_discount(), Some(0.99));
        // Member 1 worth 2 at s′: the accepting transition, r + 0.99 · 2.
        let value = |j: usize| [0.5f32, 2.0][j];
        let t = one.omega_target(0, 0, 0.9, value).unwrap();
        assert!((t - (1.0 + 0.99 * 2.0)).abs() < 1e-6, "{t}");
        let t = plain.omega_target(0, 0, 0.9, value).unwrap();
        assert!((t - (0.01 + 0.99 * 2.0)).abs() < 1e-6, "{t}");
        // A co-safe table has no accepting reward to set.
        let cosafe = Successors::from_fn(1, 1, |_, _| Next::True).with_accepting_reward(1.0);
        assert_eq!(cosafe.accepting_reward(), None);
    }

    #[test]
    fn targets_follow_the_successor_table() {
        // Member 0 is done on class 1, else stays; member 1 moves to 0 on class 1.
        let succ = Successors::from_fn(2, 2, |m, c| match (m, c) {
            (0, 1) => Next::True,
            (1, 1) => Next::Member(0),
            (m, _) => Next::Member(m),
        });
        let mut q = TabularQ::new(
            TabularConfig::default(),
            succ.clone(),
            Members::All,
            3,
            2,
            0.9,
        );
        let obs = |s| Obs {
            state: s,
            label: Label::EMPTY,
            features: &[],
        };
        let learn = |q: &mut TabularQ, s, a, s2, current: Member| {
            q.record(&obs(s), a, &obs(s2), 1, current);
            // Recorded, not learned yet.
            let before = q.table().clone();
            q.update(current);
            assert_ne!(&before, q.table(), "the update changes the table");
        };
        learn(&mut q, 0, 1, 1, Member(0));
        assert_eq!(q.table().values(0, 0), &[0.0, 1.0]);
        // Member 1 bootstraps from member 0 at s′ = 1 (still 0 before this step).
        assert_eq!(q.table().values(1, 0), &[0.0, 0.0]);
        learn(&mut q, 2, 0, 0, Member(0));
        assert_eq!(q.table().values(1, 2), &[0.9, 0.0]);
        // Only the current member (1) learns: member 0's action 1 at state 2 stays.
        let mut only = TabularQ::new(TabularConfig::default(), succ, Members::Current, 3, 2, 0.9);
        only.record(&obs(0), 1, &obs(1), 1, Member(0));
        only.update(Member(0));
        only.record(&obs(2), 1, &obs(0), 1, Member(0));
        only.update(Member(0));
        assert_eq!(only.table().values(0, 2), &[0.0, 1.0]);
        // Member 1 would bootstrap 0.9 from member 0 at s′ = 0, but it is not current.
        assert_eq!(only.table().values(1, 2), &[0.0, 0.0]);
    }
}
