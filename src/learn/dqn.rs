//! The DQN learner: member Q-functions as neural networks trained from a replay
//! buffer, with target networks (Mnih et al. 2015), in the paper's settings.
//!
//! - [`DqnQ`] — LPOPL's sub-tasks and HRL's options: one [`Bank`] of K networks
//!   (one per member) over the environment features, all trained on every
//!   minibatch, each against the targets of its own successor table row.
//! - [`ProductDqnQ`] — DQN-L: one network per task whose input is the features
//!   followed by a one-hot of the task's automaton state; each task has its own
//!   replay buffer and target network and learns only in its own episodes.
//!
//! Neither allocates per step once built.

use std::io::{self, Read, Write};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::bank::{Bank, BankConfig, BankError};
use super::qfun::{Member, Next, Obs, QFunctions, Successors};
use super::replay::{Minibatch, Replay};
use crate::checkpoint::{self as ck, invalid};

/// Settings of the DQN learner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// The networks (its `threads` is overridden by [`DqnConfig::threads`]).
    /// [default: hidden `[64, 64]` ReLU, Adam lr 1e-4, paper §5]
    pub bank: BankConfig,
    /// Replay buffer capacity, transitions. [default: 25 000, paper §5]
    pub replay: usize,
    /// Minibatch size. [default: 32, paper §5]
    pub batch: usize,
    /// Environment steps before training starts. [default: 1 000, paper §5]
    pub learning_starts: u64,
    /// Copy the online networks into the target networks every this many steps.
    /// [default: 100, paper §5]
    pub target_every: u64,
    /// One training step every this many environment steps. [default: 1, paper §5]
    pub train_every: u64,
    /// Discount γ of the targets. [default: 0.9, paper §5] (A run sets it from
    /// `train.gamma`, so it is not written.)
    #[serde(skip)]
    pub gamma: f32,
    /// Threads of a network bank's step; 0 lets a run choose
    /// (`experiment::auto_threads`), and the run writes what it chose. [default: 0]
    pub threads: usize,
    /// The features (Manhattan distances, hours to sunset) are divided by this
    /// before they enter a network; 0 means the map's width + height (so they lie in
    /// [0, 1]); 1 feeds them raw. The paper does not say how features are scaled;
    /// its public code feeds them raw (the `public-code` preset).
    /// [default: 0, i.e. width + height]
    #[serde(with = "crate::learn::short_f32")]
    pub feature_divisor: f32,
}

impl DqnConfig {
    /// After `steps` environment steps of a learner: whether to train now, and
    /// whether to copy the online network into the target one. Nothing is due
    /// before `learning_starts` steps or while the buffer is empty.
    fn due(&self, steps: u64, buffer_empty: bool) -> (bool, bool) {
        if steps <= self.learning_starts || buffer_empty {
            return (false, false);
        }
        (
            steps.is_multiple_of(self.train_every),
            steps.is_multiple_of(self.target_every),
        )
    }
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            bank: BankConfig::default(),
            replay: 25_000,
            batch: 32,
            learning_starts: 1_000,
            target_every: 100,
            train_every: 1,
            gamma: 0.9,
            threads: 0,
            feature_divisor: 0.0,
        }
    }
}

impl DqnConfig {
    fn bank_config(&self) -> BankConfig {
        BankConfig {
            threads: self.threads.max(1),
            batch: self.batch,
            ..self.bank.clone()
        }
    }

    fn check(&self) -> Result<(), BankError> {
        if self.batch == 0 || self.replay == 0 || self.train_every == 0 || self.target_every == 0 {
            return Err(BankError::Config(
                "dqn: batch, replay, train_every and target_every must be positive".into(),
            ));
        }
        if self.feature_divisor.is_nan() || self.feature_divisor <= 0.0 {
            return Err(BankError::Config(format!(
                "dqn: feature_divisor must be resolved to a positive value (got {})",
                self.feature_divisor
            )));
        }
        Ok(())
    }
}

/// Writes `x · scale` into `out`.
#[inline]
fn scale_into(x: &[f32], scale: f32, out: &mut [f32]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = v * scale;
    }
}

/// The row maxima of `q` (`[rows][a]`) into `out` (`[rows]`).
#[inline]
fn row_max(q: &[f32], a: usize, out: &mut [f32]) {
    for (o, row) in out.iter_mut().zip(q.chunks_exact(a)) {
        *o = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    }
}

/// Writes a bank (weights, Adam state) for a checkpoint.
fn save_bank(w: &mut dyn Write, bank: &Bank) -> io::Result<()> {
    let bytes = bank.to_bytes_full().map_err(io::Error::other)?;
    ck::put_bytes(w, &bytes)
}

/// Restores a bank written by [`save_bank`] (same shape).
fn load_bank(r: &mut dyn Read, bank: &mut Bank) -> io::Result<()> {
    let bytes = ck::get_bytes(r, 1 << 36)?;
    bank.load_weights_from_bytes(&bytes)
        .map_err(|e| invalid(e.to_string()))
}

/// Restores a replay buffer written by [`Replay::write_to`] with `like`'s shape.
fn load_replay(r: &mut dyn Read, like: &Replay) -> io::Result<Replay> {
    let replay = Replay::read_from(&mut *r).map_err(|e| invalid(e.to_string()))?;
    if replay.capacity() != like.capacity() || replay.n_features() != like.n_features() {
        return Err(invalid("replay buffer of another shape"));
    }
    Ok(replay)
}

/// Members as one bank of networks over the features, all trained on every
/// minibatch (LPOPL's sub-tasks, HRL's options).
#[derive(Debug)]
pub struct DqnQ {
    cfg: DqnConfig,
    online: Bank,
    target: Bank,
    replay: Replay,
    mb: Minibatch,
    /// `[k][batch]`.
    targets: Vec<f32>,
    /// `[k][batch]` scratch: max_a Q_target(s2) of every member.
    maxes: Vec<f32>,
    successors: Successors,
    rng: ChaCha8Rng,
    steps: u64,
    scale: f32,
    x: Vec<f32>,
    x2: Vec<f32>,
    /// The action values of the last [`QFunctions::values`] call.
    q_out: Vec<f32>,
    last_loss: f32,
}

impl DqnQ {
    /// One network per member of `successors`, over `n_features` features and
    /// `n_actions` actions; `cfg.feature_divisor` must be positive (resolved).
    pub fn new(
        cfg: DqnConfig,
        successors: Successors,
        n_features: usize,
        n_actions: usize,
        seed: u64,
    ) -> Result<DqnQ, BankError> {
        cfg.check()?;
        let k = successors.members();
        let mut online = Bank::new(cfg.bank_config(), k, n_features, n_actions, seed)?;
        let mut target = Bank::new(cfg.bank_config(), k, n_features, n_actions, seed)?;
        target.copy_from(&online);
        online.reserve(cfg.batch);
        target.reserve(cfg.batch);
        Ok(DqnQ {
            replay: Replay::new(cfg.replay, n_features),
            mb: Minibatch::new(cfg.batch, n_features),
            targets: vec![0.0; k * cfg.batch],
            maxes: vec![0.0; k * cfg.batch],
            successors,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0F2E_91A7),
            steps: 0,
            scale: 1.0 / cfg.feature_divisor,
            x: vec![0.0; n_features],
            x2: vec![0.0; n_features],
            q_out: vec![0.0; n_actions],
            last_loss: 0.0,
            online,
            target,
            cfg,
        })
    }

    /// The online networks.
    pub fn online(&self) -> &Bank {
        &self.online
    }

    /// Environment steps counted so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The loss of the last training step (0 before any).
    pub fn last_loss(&self) -> f32 {
        self.last_loss
    }

    /// Takes over what `old` learned: for each `(to, from)` of `pairs`, member `to`
    /// gets `old`'s network `from` (online and target, with their Adam state).
    /// With `classes` (old label class → new one; the same environment), the replay
    /// buffer and the step count come along too, so training goes on at once;
    /// without, they start empty.
    ///
    /// # Errors
    /// If the networks or the buffers differ in shape.
    pub fn inherit(
        &mut self,
        old: &DqnQ,
        pairs: &[(usize, usize)],
        classes: Option<&[u32]>,
    ) -> Result<(), BankError> {
        self.online.graft_members(&old.online, pairs)?;
        self.target.graft_members(&old.target, pairs)?;
        if let Some(map) = classes {
            if old.replay.n_features() != self.replay.n_features() {
                return Err(BankError::Config(
                    "inherit: the replay buffers hold other features".into(),
                ));
            }
            let mut replay = old.replay.clone();
            if replay.capacity() != self.replay.capacity() {
                // Keep the newest transitions that fit.
                let mut r = Replay::new(self.replay.capacity(), replay.n_features());
                let n = replay.len();
                for i in n.saturating_sub(r.capacity())..n {
                    let (s, a, s2, c) = replay.get(i).expect("in range");
                    r.push(s, a, s2, c);
                }
                replay = r;
            }
            replay.map_classes(|c| map[c as usize]);
            self.replay = replay;
            self.steps = old.steps;
        }
        Ok(())
    }

    fn train(&mut self) {
        let b = self.cfg.batch;
        let a = self.online.n_out();
        self.replay.sample(&mut self.rng, &mut self.mb);
        let q2 = self.target.forward_batch(&self.mb.s2, b);
        let gamma = self.cfg.gamma;
        let k = self.successors.members();
        row_max(&q2[..k * b * a], a, &mut self.maxes);
        for m in 0..k {
            let t = &mut self.targets[m * b..(m + 1) * b];
            for (j, tj) in t.iter_mut().enumerate() {
                let class = self.mb.class[j];
                let value = |i: usize| self.maxes[i * b + j];
                if let Some(v) = self.successors.omega_target(m, class, gamma, value) {
                    *tj = v;
                    continue;
                }
                *tj = match self.successors.get(m, class) {
                    Next::True => 1.0,
                    Next::False => 0.0,
                    Next::Member(i) => gamma * self.maxes[i * b + j],
                };
            }
        }
        self.last_loss = self
            .online
            .train_step(&self.mb.s, &self.mb.action, &self.targets, b);
    }
}

impl QFunctions for DqnQ {
    fn as_any(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }

    fn successors(&self) -> &Successors {
        &self.successors
    }

    fn export_weights(&self, dir: &std::path::Path) -> io::Result<()> {
        self.online
            .save(&dir.join("weights.safetensors"))
            .map_err(io::Error::other)
    }

    fn needs_features(&self) -> bool {
        true
    }

    fn members(&self) -> usize {
        self.online.k()
    }

    fn num_actions(&self) -> usize {
        self.online.n_out()
    }

    fn values(&mut self, member: Member, obs: &Obs<'_>) -> &[f32] {
        scale_into(obs.features, self.scale, &mut self.x);
        self.online.forward_one(member.0, &self.x, &mut self.q_out);
        &self.q_out
    }

    fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        save_bank(w, &self.online)?;
        save_bank(w, &self.target)?;
        self.replay.write_to(&mut *w).map_err(io::Error::other)?;
        ck::put_json(w, &(&self.rng, self.steps, self.last_loss.to_bits()))
    }

    fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        load_bank(r, &mut self.online)?;
        load_bank(r, &mut self.target)?;
        self.replay = load_replay(r, &self.replay)?;
        let loss: u32;
        (self.rng, self.steps, loss) = ck::get_json(r)?;
        self.last_loss = f32::from_bits(loss);
        Ok(())
    }

    /// Every member learns from every transition (the buffer holds the label
    /// class; each member's target follows its own successor).
    fn record(&mut self, s: &Obs<'_>, action: usize, s2: &Obs<'_>, class: u32, _current: Member) {
        scale_into(s.features, self.scale, &mut self.x);
        scale_into(s2.features, self.scale, &mut self.x2);
        self.replay.push(&self.x, action as u32, &self.x2, class);
    }

    fn update(&mut self, _current: Member) {
        self.steps += 1;
        let (train, copy) = self.cfg.due(self.steps, self.replay.is_empty());
        if train {
            self.train();
        }
        if copy {
            self.target.copy_from(&self.online);
        }
    }
}

/// The stored "class" of a DQN-L transition: what the successor is.
const BOOTSTRAP: u32 = 0;
const DONE_TRUE: u32 = 1;
const DONE_FALSE: u32 = 2;

/// One task's network, target, buffer and schedule.
#[derive(Debug)]
struct TaskNet {
    online: Bank,
    target: Bank,
    replay: Replay,
    mb: Minibatch,
    targets: Vec<f32>,
    steps: u64,
    /// Number of the task's automaton states (width of its one-hot).
    states: usize,
}

/// DQN-L: one network per task over features ++ one-hot of the task's automaton
/// state. Member `m` is the pair `pairs[m] = (task, q)` of the product.
#[derive(Debug)]
pub struct ProductDqnQ {
    cfg: DqnConfig,
    nets: Vec<TaskNet>,
    /// `(task, local state index)` of every member.
    members: Vec<(usize, usize)>,
    successors: Successors,
    rng: ChaCha8Rng,
    scale: f32,
    n_features: usize,
    n_actions: usize,
    x: Vec<f32>,
    x2: Vec<f32>,
    /// The action values of the last [`QFunctions::values`] call.
    q_out: Vec<f32>,
    maxes: Vec<f32>,
}

impl ProductDqnQ {
    /// `pairs[m]` is the task of member `m` and any key of its automaton state
    /// (members of one task are numbered in the one-hot in order of appearance);
    /// `successors` is the product's successor table over the same members.
    pub fn new(
        cfg: DqnConfig,
        pairs: &[(usize, usize)],
        successors: Successors,
        n_features: usize,
        n_actions: usize,
        seed: u64,
    ) -> Result<ProductDqnQ, BankError> {
        cfg.check()?;
        assert_eq!(pairs.len(), successors.members(), "one pair per member");
        let tasks = pairs.iter().map(|p| p.0 + 1).max().unwrap_or(0);
        let mut counts = vec![0usize; tasks];
        let members: Vec<(usize, usize)> = pairs
            .iter()
            .map(|&(t, _)| {
                counts[t] += 1;
                (t, counts[t] - 1)
            })
            .collect();
        for (m, &(t, _)) in members.iter().enumerate() {
            for c in 0..successors.classes() {
                if let Next::Member(j) = successors.get(m, c as u32) {
                    assert_eq!(members[j].0, t, "a successor stays in its task");
                }
            }
        }
        let mut nets = Vec::with_capacity(tasks);
        for (t, &states) in counts.iter().enumerate() {
            let n_in = n_features + states;
            let s = seed.wrapping_add((t as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let mut online = Bank::new(cfg.bank_config(), 1, n_in, n_actions, s)?;
            let mut target = Bank::new(cfg.bank_config(), 1, n_in, n_actions, s)?;
            target.copy_from(&online);
            online.reserve(cfg.batch);
            target.reserve(cfg.batch);
            nets.push(TaskNet {
                online,
                target,
                replay: Replay::new(cfg.replay, n_in),
                mb: Minibatch::new(cfg.batch, n_in),
                targets: vec![0.0; cfg.batch],
                steps: 0,
                states,
            });
        }
        let widest = n_features + counts.iter().copied().max().unwrap_or(0);
        Ok(ProductDqnQ {
            members,
            successors,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0F2E_91A7),
            scale: 1.0 / cfg.feature_divisor,
            n_features,
            n_actions,
            x: vec![0.0; widest],
            x2: vec![0.0; widest],
            q_out: vec![0.0; n_actions],
            maxes: vec![0.0; cfg.batch],
            nets,
            cfg,
        })
    }

    /// Writes features ++ one-hot(local) into `out[..n_features + states]`.
    fn encode(&mut self, features: &[f32], local: Option<usize>, states: usize, second: bool) {
        let f = self.n_features;
        let out = if second { &mut self.x2 } else { &mut self.x };
        scale_into(features, self.scale, &mut out[..f]);
        out[f..f + states].fill(0.0);
        if let Some(l) = local {
            out[f + l] = 1.0;
        }
    }

    fn train(&mut self, t: usize) {
        let b = self.cfg.batch;
        let a = self.n_actions;
        let gamma = self.cfg.gamma;
        let net = &mut self.nets[t];
        net.replay.sample(&mut self.rng, &mut net.mb);
        let q2 = net.target.forward_batch(&net.mb.s2, b);
        row_max(&q2[..b * a], a, &mut self.maxes);
        for j in 0..b {
            net.targets[j] = match net.mb.class[j] {
                DONE_TRUE => 1.0,
                DONE_FALSE => 0.0,
                _ => gamma * self.maxes[j],
            };
        }
        net.online
            .train_step(&net.mb.s, &net.mb.action, &net.targets, b);
    }
}

impl QFunctions for ProductDqnQ {
    fn successors(&self) -> &Successors {
        &self.successors
    }

    fn export_weights(&self, dir: &std::path::Path) -> io::Result<()> {
        for (t, net) in self.nets.iter().enumerate() {
            net.online
                .save(&dir.join(format!("weights-task{t}.safetensors")))
                .map_err(io::Error::other)?;
        }
        Ok(())
    }

    fn needs_features(&self) -> bool {
        true
    }

    fn members(&self) -> usize {
        self.members.len()
    }

    fn num_actions(&self) -> usize {
        self.n_actions
    }

    fn values(&mut self, member: Member, obs: &Obs<'_>) -> &[f32] {
        let (t, l) = self.members[member.0];
        let states = self.nets[t].states;
        self.encode(obs.features, Some(l), states, false);
        let n = self.n_features + states;
        self.nets[t]
            .online
            .forward_one(0, &self.x[..n], &mut self.q_out);
        &self.q_out
    }

    fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        ck::put_u64(w, self.nets.len() as u64)?;
        for net in &self.nets {
            save_bank(w, &net.online)?;
            save_bank(w, &net.target)?;
            net.replay.write_to(&mut *w).map_err(io::Error::other)?;
            ck::put_u64(w, net.steps)?;
        }
        ck::put_json(w, &self.rng)
    }

    fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        if ck::get_u64(r)? != self.nets.len() as u64 {
            return Err(invalid("another number of task networks"));
        }
        for net in &mut self.nets {
            load_bank(r, &mut net.online)?;
            load_bank(r, &mut net.target)?;
            net.replay = load_replay(r, &net.replay)?;
            net.steps = ck::get_u64(r)?;
        }
        self.rng = ck::get_json(r)?;
        Ok(())
    }

    /// Only the current member learns: the transition goes into its task's buffer,
    /// with its automaton state before and after.
    fn record(&mut self, s: &Obs<'_>, action: usize, s2: &Obs<'_>, class: u32, current: Member) {
        let m = current.0;
        let (t, l) = self.members[m];
        let states = self.nets[t].states;
        let (code, next) = match self.successors.get(m, class) {
            Next::True => (DONE_TRUE, None),
            Next::False => (DONE_FALSE, None),
            Next::Member(j) => (BOOTSTRAP, Some(self.members[j].1)),
        };
        self.encode(s.features, Some(l), states, false);
        self.encode(s2.features, next, states, true);
        let n = self.n_features + states;
        self.nets[t]
            .replay
            .push(&self.x[..n], action as u32, &self.x2[..n], code);
    }

    fn update(&mut self, current: Member) {
        let t = self.members[current.0].0;
        let net = &mut self.nets[t];
        net.steps += 1;
        let (train, copy) = self.cfg.due(net.steps, net.replay.is_empty());
        if train {
            self.train(t);
        }
        if copy {
            let net = &mut self.nets[t];
            net.target.copy_from(&net.online);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::Label;

    fn cfg() -> DqnConfig {
        DqnConfig {
            learning_starts: 10,
            target_every: 5,
            feature_divisor: 4.0,
            bank: BankConfig {
                hidden: vec![16],
                lr: 1e-2,
                ..BankConfig::default()
            },
            ..DqnConfig::default()
        }
    }

    fn obs(f: &[f32]) -> Obs<'_> {
        Obs {
            state: 0,
            label: Label::EMPTY,
            features: f,
        }
    }

    #[test]
    fn bank_members_learn_their_targets() {
        // Member 0 is done (true) on class 1; member 1 bootstraps from 0 on class 1.
        let succ = Successors::from_fn(2, 2, |m, c| match (m, c) {
            (0, 1) => Next::True,
            (1, 1) => Next::Member(0),
            (m, _) => Next::Member(m),
        });
        let mut q = DqnQ::new(cfg(), succ.clone(), 1, 2, 3).unwrap();
        // One state: action 1 gives class 1, action 0 class 0.
        for i in 0..3000 {
            let a = i % 2;
            let class = a as u32;
            q.record(&obs(&[1.0]), a, &obs(&[1.0]), class, Member(0));
            q.update(Member(0));
        }
        let v = q.values(Member(0), &obs(&[1.0])).to_vec();
        // Q*_0 = [0.9, 1], Q*_1 = [0.81, 0.9].
        assert!(
            (v[1] - 1.0).abs() < 0.05 && (v[0] - 0.9).abs() < 0.05,
            "member 0: {v:?}"
        );
        let v = q.values(Member(1), &obs(&[1.0])).to_vec();
        assert!(
            (v[1] - 0.9).abs() < 0.05 && (v[0] - 0.81).abs() < 0.05,
            "member 1: {v:?}"
        );
    }

    #[test]
    fn product_learns_per_task() {
        // Two tasks of one state each: task 0 is done on class 1, task 1 on class 0.
        let succ = Successors::from_fn(2, 2, |m, c| match (m, c) {
            (0, 1) | (1, 0) => Next::True,
            (m, _) => Next::Member(m),
        });
        let mut q = ProductDqnQ::new(cfg(), &[(0, 2), (1, 2)], succ.clone(), 1, 2, 3).unwrap();
        for i in 0..4000 {
            let a = i % 2;
            let m = Member((i / 7) % 2);
            q.record(&obs(&[1.0]), a, &obs(&[1.0]), a as u32, m);
            q.update(m);
        }
        let v = q.values(Member(0), &obs(&[1.0])).to_vec();
        // Q*_0 = [0.9, 1], Q*_1 = [1, 0.9].
        assert!(
            (v[1] - 1.0).abs() < 0.05 && (v[0] - 0.9).abs() < 0.05,
            "task 0: {v:?}"
        );
        let v = q.values(Member(1), &obs(&[1.0])).to_vec();
        assert!(
            (v[0] - 1.0).abs() < 0.05 && (v[1] - 0.9).abs() < 0.05,
            "task 1: {v:?}"
        );
    }
}
