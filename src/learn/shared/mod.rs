//! The DQN learner whose members share one torso: one network
//! `obs → torso (ReLU) → K·A` whose outputs `[k·A .. (k+1)·A)` are member k's
//! action values. Each member is still its own Q-function, learned off-policy
//! from every transition as in the bank ([`crate::learn::DqnQ`]), but the hidden
//! layers are learned by all of them together, so a step costs one network of
//! K·A outputs instead of K networks: for LetterWorld's 637-float observation and
//! about 150 members, a step costs one network instead of 150.
//!
//! # One step
//!
//! A minibatch of B transitions (s, a, s′, class of s′'s label) trains every head.
//! The target network's forward pass on the B next states gives, for member k
//! on transition b, the target `1` if k's successor on the class is
//! [`Next::True`], `0` if [`Next::False`], and `γ · max_a Q̄(s′_b)[j·A + a]` for
//! [`Next::Member`]`(j)`. The online network's forward pass on the B states,
//! the loss over (b, k) of the error at output `k·A + a_b` — the mean of the
//! squares, or with [`Loss::Sum`] half their sum, as [`BankConfig::loss`]
//! reads for the bank — every other output getting no gradient; the backward
//! pass and one Adam step (TensorFlow's form, as the bank's) of every parameter.
//! The target network is the online one copied every
//! [`SharedDqnConfig::target_every`] steps, on the bank's schedule
//! ([`crate::learn::DqnConfig`]: `learning_starts`, `train_every`,
//! `target_every`).
//!
//! # Speed
//!
//! Every layer of a forward pass is one matrix product over the batch and all
//! heads (the crate's kernels, `learn/kernels.rs`), and the step runs in
//! the copy compiled for the CPU's vectors with flush-to-zero set, as the bank's.
//! The input layer of a sparse batch (at most a quarter of its inputs nonzero,
//! by default: [`FirstLayer`]) is instead the sum of the weight rows of the
//! nonzero inputs, and its gradient is scattered into those rows (faster than
//! the product on a one-hot observation: `docs/performance.md`); on inputs of
//! zeros and ones it gives the same floats.
//!
//! With [`SharedDqnConfig::threads`] = 2 the step runs on two threads, the
//! caller and one spawned with the learner, which waits between steps: the
//! target network's forward pass beside the online one's, each layer's weight
//! gradient beside the gradient of its input, and Adam on the input layer
//! beside Adam on the layers above (`learn/shared/step.rs`).
//!
//! # Determinism
//!
//! The weights and the minibatches come from the seed alone, so the same seed
//! and the same transitions give the same networks, bit for bit, on one thread
//! or two (each float is computed by the same operations in the same order
//! either way); a checkpoint
//! ([`QFunctions::save`], [`QFunctions::load`]) holds everything the next steps
//! read.
//!
//! [`BankConfig::loss`]: crate::learn::BankConfig::loss

mod input;
mod io;
mod step;
#[cfg(test)]
mod tests;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::bank::{BankError, Loss};
use super::kernels::{vectorized, Kernel, Vectorized};
use super::net::{Net, NetScratch};
use super::qfun::{Member, Obs, QFunctions, Successors};
use super::replay::{Minibatch, Replay};
use super::team::{Rendezvous, Team};
use input::Input;

/// The file of a run folder that holds the shared network's weights.
const WEIGHTS_FILE: &str = "weights.safetensors";

/// How the torso's input layer runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FirstLayer {
    /// The sum of weight rows when at most a quarter of the batch's inputs are
    /// nonzero, else the matrix product (decided for each batch).
    Auto,
    /// Always the matrix product.
    Dense,
    /// Always the sum of the weight rows of the nonzero inputs.
    Sparse,
}

impl FirstLayer {
    /// Whether the rows `x` go the sparse way.
    fn sparse(self, x: &[f32]) -> bool {
        match self {
            FirstLayer::Dense => false,
            FirstLayer::Sparse => true,
            FirstLayer::Auto => 4 * x.iter().filter(|&&v| v != 0.0).count() <= x.len(),
        }
    }
}

/// Settings of the shared-torso DQN learner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SharedDqnConfig {
    /// Widths of the torso's hidden ReLU layers, shared by every member.
    /// [default: `[256, 256]`, the narrowest not much narrower than the 600
    /// outputs of LetterWorld's 150 heads; its cost against other widths:
    /// `docs/performance.md`]
    pub torso: Vec<usize>,
    /// Adam learning rate. [default: 1e-4, the bank's]
    #[serde(with = "crate::learn::short_f32")]
    pub lr: f32,
    /// Adam β₁. [default: 0.9]
    #[serde(with = "crate::learn::short_f32")]
    pub beta1: f32,
    /// Adam β₂. [default: 0.999]
    #[serde(with = "crate::learn::short_f32")]
    pub beta2: f32,
    /// Adam ε, added to √v. [default: 1e-8]
    #[serde(with = "crate::learn::short_f32")]
    pub eps: f32,
    /// The loss over the (transition, member) pairs of a minibatch: the mean of
    /// the squared errors, or half their sum. [default: mean]
    pub loss: Loss,
    /// How the input layer runs. [default: auto]
    pub first_layer: FirstLayer,
    /// Replay buffer capacity, transitions. [default: 25 000]
    pub replay: usize,
    /// Minibatch size. [default: 32]
    pub batch: usize,
    /// Environment steps before training starts. [default: 1 000]
    pub learning_starts: u64,
    /// Copy the online network into the target network every this many steps.
    /// [default: 100]
    pub target_every: u64,
    /// One training step every this many environment steps. [default: 1]
    pub train_every: u64,
    /// Discount γ of the targets. [default: 0.9] (A run sets it from
    /// `train.gamma`, so it is not written.)
    #[serde(skip)]
    pub gamma: f32,
    /// The features are divided by this before they enter the network; it must be
    /// positive. [default: 1, the features raw (a one-hot observation)]
    #[serde(with = "crate::learn::short_f32")]
    pub feature_divisor: f32,
    /// Threads of a training step, 1 or 2: with 2, the step's phases are split
    /// between the caller and a thread spawned with the learner (`step.rs`),
    /// with the same floats as on one. [default: 1] (A run sets it from
    /// `dqn.threads`, so it is not written; 0 there picks
    /// `experiment::auto_shared_threads`.)
    #[serde(skip)]
    pub threads: usize,
}

impl Default for SharedDqnConfig {
    fn default() -> Self {
        SharedDqnConfig {
            torso: vec![256, 256],
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            loss: Loss::Mean,
            first_layer: FirstLayer::Auto,
            replay: 25_000,
            batch: 32,
            learning_starts: 1_000,
            target_every: 100,
            train_every: 1,
            gamma: 0.9,
            feature_divisor: 1.0,
            threads: 1,
        }
    }
}

impl SharedDqnConfig {
    fn check(&self) -> Result<(), BankError> {
        if self.batch == 0 || self.replay == 0 || self.train_every == 0 || self.target_every == 0 {
            return Err(BankError::Config(
                "shared dqn: batch, replay, train_every and target_every must be positive".into(),
            ));
        }
        if self.torso.is_empty() || self.torso.contains(&0) {
            return Err(BankError::Config(format!(
                "shared dqn: torso must list at least one positive width (got {:?})",
                self.torso
            )));
        }
        if !(1..=2).contains(&self.threads) {
            return Err(BankError::Config(format!(
                "shared dqn: threads must be 1 or 2 (got {})",
                self.threads
            )));
        }
        if self.feature_divisor.is_nan() || self.feature_divisor <= 0.0 {
            return Err(BankError::Config(format!(
                "shared dqn: feature_divisor must be positive (got {})",
                self.feature_divisor
            )));
        }
        Ok(())
    }

    /// After `steps` environment steps: whether to train now, and whether to copy
    /// the online network into the target one (the bank's schedule).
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

/// One network: the input layer, then the layers above it (the rest of the
/// torso and the heads, `[torso[0], …, K·A]`).
#[derive(Clone, Debug, PartialEq)]
struct Torso {
    input: Input,
    upper: Net,
}

impl Torso {
    fn target_copy(&self) -> Torso {
        Torso {
            input: self.input.target_copy(),
            upper: self.upper.target_copy(),
        }
    }

    /// Copies the parameters of `online` (not its Adam moments).
    fn copy_params(&mut self, online: &Torso) {
        self.input.params.copy_from_slice(&online.input.params);
        self.upper.params.copy_from_slice(&online.upper.params);
    }

    /// The forward pass of `b` rows of `x`: the input layer's output into `h`, the
    /// outputs (`[b][K·A]`) into `s.out()`.
    #[inline(always)]
    fn forward(
        &self,
        kernel: Kernel,
        x: &[f32],
        b: usize,
        sparse: bool,
        h: &mut [f32],
        s: &mut NetScratch,
    ) {
        self.input.forward(kernel, x, b, sparse, h);
        self.upper.forward(kernel, h, b, s);
    }
}

/// The buffers of a step, sized for one batch.
#[derive(Clone, Debug)]
struct Buffers {
    mb: Minibatch,
    scratch: NetScratch,
    /// `[b][torso[0]]`: the input layer's output, then d loss / d its input to ReLU.
    h: Vec<f32>,
    dh: Vec<f32>,
    /// `[b][K·A]`: d loss / d output, on two threads the second's copy.
    dout: Vec<f32>,
    /// The target network's activations: the input layer's output, and each
    /// upper layer's (`[b][width]`).
    t_h: Vec<f32>,
    t_acts: Vec<Vec<f32>>,
    /// The input layer's gradient.
    g_in: Vec<f32>,
    /// `[b][K]`: every member's target, and max_a Q̄(s′) of every member.
    targets: Vec<f32>,
    maxes: Vec<f32>,
}

/// Members as the heads of one network over a shared torso, all trained on every
/// minibatch (LPOPL's sub-tasks, HRL's options); see the [module](self) docs.
#[derive(Debug)]
pub struct SharedDqnQ {
    cfg: SharedDqnConfig,
    k: usize,
    n_actions: usize,
    online: Torso,
    target: Torso,
    buf: Buffers,
    replay: Replay,
    successors: Successors,
    rng: ChaCha8Rng,
    /// Environment steps counted, and Adam steps taken.
    steps: u64,
    adam_steps: u64,
    scale: f32,
    x: Vec<f32>,
    x2: Vec<f32>,
    /// The outputs `[K·A]` at the features `q_at`, while `q_valid`.
    q_out: Vec<f32>,
    q_at: Vec<f32>,
    q_valid: bool,
    last_loss: f32,
    kernel: Kernel,
    /// The step's threads, and where they meet between its phases.
    team: Team<()>,
    meet: Rendezvous,
}

impl SharedDqnQ {
    /// One head per member of `successors` over a torso of `cfg.torso`, on
    /// `n_features` features and `n_actions` actions, initialised from `seed`
    /// (every weight and bias uniform on ±1/√fan_in, PyTorch's default for a
    /// linear layer).
    pub fn new(
        cfg: SharedDqnConfig,
        successors: Successors,
        n_features: usize,
        n_actions: usize,
        seed: u64,
    ) -> Result<SharedDqnQ, BankError> {
        cfg.check()?;
        let k = successors.members();
        if k == 0 || n_features == 0 || n_actions == 0 {
            return Err(BankError::Config(format!(
                "shared dqn: members, features and actions must be positive \
                 (got {k}, {n_features}, {n_actions})"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let input = Input::new(n_features, cfg.torso[0], &mut rng, true);
        let mut widths = cfg.torso.clone();
        widths.push(k * n_actions);
        let upper = Net::new(&widths, &mut rng, true);
        let team = Team::new(vec![(); cfg.threads]);
        let online = Torso { input, upper };
        let b = cfg.batch;
        let buf = Buffers {
            mb: Minibatch::new(b, n_features),
            scratch: NetScratch::new(&online.upper, b),
            h: vec![0.0; b * cfg.torso[0]],
            dh: vec![0.0; b * cfg.torso[0]],
            dout: vec![0.0; b * k * n_actions],
            t_h: vec![0.0; b * cfg.torso[0]],
            t_acts: widths[1..].iter().map(|&n| vec![0.0; b * n]).collect(),
            g_in: vec![0.0; online.input.stride()],
            targets: vec![0.0; b * k],
            maxes: vec![0.0; b * k],
        };
        Ok(SharedDqnQ {
            target: online.target_copy(),
            online,
            buf,
            replay: Replay::new(cfg.replay, n_features),
            successors,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0F2E_91A7),
            steps: 0,
            adam_steps: 0,
            scale: 1.0 / cfg.feature_divisor,
            x: vec![0.0; n_features],
            x2: vec![0.0; n_features],
            q_out: vec![0.0; k * n_actions],
            q_at: vec![0.0; n_features],
            q_valid: false,
            last_loss: 0.0,
            kernel: Kernel::chosen(),
            meet: Rendezvous::new(cfg.threads),
            team,
            k,
            n_actions,
            cfg,
        })
    }

    /// The settings.
    pub fn config(&self) -> &SharedDqnConfig {
        &self.cfg
    }

    /// Environment steps counted so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Training steps taken so far.
    pub fn train_steps(&self) -> u64 {
        self.adam_steps
    }

    /// The loss of the last training step (the mean over the minibatch and the
    /// members of the squared error; 0 before any).
    pub fn last_loss(&self) -> f32 {
        self.last_loss
    }

    /// Trainable parameters of the network.
    pub fn num_params(&self) -> usize {
        self.online.input.stride() + self.online.upper.stride
    }

    /// One training step on a minibatch from the buffer.
    fn train_now(&mut self) {
        self.replay.sample(&mut self.rng, &mut self.buf.mb);
        self.train_on_batch();
    }

    /// Writes `x · scale` into `out`.
    fn scaled(x: &[f32], scale: f32, out: &mut [f32]) {
        for (o, &v) in out.iter_mut().zip(x) {
            *o = v * scale;
        }
    }
}

/// The outputs of the online network at one input, as work for [`vectorized`].
struct ForwardOne<'a>(&'a mut SharedDqnQ);

impl Vectorized for ForwardOne<'_> {
    type Out = ();
    #[inline(always)]
    fn run(self) {
        let q = self.0;
        let (k, a) = (q.k, q.n_actions);
        let sparse = q.cfg.first_layer.sparse(&q.x);
        let buf = &mut q.buf;
        q.online
            .forward(q.kernel, &q.x, 1, sparse, &mut buf.h, &mut buf.scratch);
        q.q_out.copy_from_slice(&buf.scratch.out()[..k * a]);
        q.q_at.copy_from_slice(&q.x);
        q.q_valid = true;
    }
}

impl QFunctions for SharedDqnQ {
    fn needs_features(&self) -> bool {
        true
    }

    fn one_pass_serves_all(&self) -> bool {
        true
    }

    fn members(&self) -> usize {
        self.k
    }

    fn successors(&self) -> &Successors {
        &self.successors
    }

    fn num_actions(&self) -> usize {
        self.n_actions
    }

    /// One forward pass gives every member's values at `obs`, so asking for
    /// another member at the same features (until the next training step) reads
    /// the same outputs.
    fn values(&mut self, member: Member, obs: &Obs<'_>) -> &[f32] {
        SharedDqnQ::scaled(obs.features, self.scale, &mut self.x);
        if !(self.q_valid && self.q_at == self.x) {
            vectorized(self.kernel, ForwardOne(self));
        }
        let a = self.n_actions;
        &self.q_out[member.0 * a..(member.0 + 1) * a]
    }

    /// Every member learns from every transition (the buffer holds the label
    /// class; each member's target follows its own successor).
    fn record(&mut self, s: &Obs<'_>, action: usize, s2: &Obs<'_>, class: u32, _current: Member) {
        SharedDqnQ::scaled(s.features, self.scale, &mut self.x);
        SharedDqnQ::scaled(s2.features, self.scale, &mut self.x2);
        self.replay.push(&self.x, action as u32, &self.x2, class);
    }

    fn update(&mut self, _current: Member) {
        self.steps += 1;
        let (train, copy) = self.cfg.due(self.steps, self.replay.is_empty());
        if train {
            self.train_now();
        }
        if copy {
            self.target.copy_params(&self.online);
        }
    }

    fn save(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        self.write_state(w)
    }

    fn load(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<()> {
        self.read_state(r)
    }

    fn export_weights(&self, dir: &std::path::Path) -> std::io::Result<()> {
        self.export(&dir.join(WEIGHTS_FILE))
    }

    fn import_weights(&mut self, dir: &std::path::Path) -> std::io::Result<()> {
        self.import(&dir.join(WEIGHTS_FILE))
    }
}
