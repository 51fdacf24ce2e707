//! Soft actor-critic for continuous actions: a bank of K members, each a
//! squashed-Gaussian actor, two Q critics with Polyak-averaged target copies and
//! its own entropy temperature, all trained on one shared minibatch per step.
//!
//! # One member
//!
//! The actor maps features to a mean μ and a log standard deviation (clamped to
//! [`SacConfig::log_std_min`], [`SacConfig::log_std_max`]); an action is
//! `tanh(μ + σ·ε)` with ε standard normal, a point of [−1, 1]^d, which the agent
//! scales to the environment's bounds. Its log-probability carries the tanh
//! correction, `Σ_i log N(u_i; μ_i, σ_i) − log(1 − tanh(u_i)² + 10⁻⁶)`. The critics
//! read the features and the action in [−1, 1]^d (the replay buffer stores
//! actions there). The temperature α = exp(log α) starts at
//! [`SacConfig::init_alpha`] and is tuned to the target entropy −dim(A), the
//! default of Stable-Baselines3's SAC and of CleanRL's: these settings follow
//! Stable-Baselines3 (log-std clamped to [−20, 2], one update of every network
//! per training step, τ = 0.005, one learning rate 3·10⁻⁴ for the actor, the
//! critics and α), whose single-network SAC is the usual reference, but for the
//! starting α: 0.05 rather than its 1 (see the field for why).
//!
//! # The successor bootstrap
//!
//! Member m's critic target on a transition (s, a, s′) whose s′ label has class c
//! is, by the successor table: 1 when m's formula becomes true, 0 when it becomes
//! false (no bootstrap either way), and otherwise `γ · V_j(s′)` where j is m's
//! successor on c and `V_j(s′) = min_i Q̄_{j,i}(s′, a′) − α_j log π_j(a′|s′)`,
//! a′ ~ π_j(·|s′): the successor's own soft value, read from *its* actor, its
//! target critics and its temperature. That is the DQN bank's reading (which
//! bootstraps from the successor's target values): the value of being in s′ is
//! the value of the sub-task left there, and only the successor's networks
//! estimate it. Every member's soft value is computed once per step on the batch
//! (each member is the successor of many), then every member trains on it.
//!
//! # One step
//!
//! As Stable-Baselines3 orders it, per member, with every network as the step
//! found it unless said: the soft values of all members at s′ (all actors and
//! target critics); then per member, the actor samples ã at s; the temperature's
//! loss `−log α · (log π(ã|s) − d)` (mean over the batch, the log-probability held
//! fixed); the critics' loss `½ Σ_i mean (Q_i(s, a) − y)²`; the actor's loss
//! `mean (α log π(ã|s) − min_i Q_i(s, ã))` with the critics just updated (α as
//! the step found it); Adam on the critics, the actor and log α; Polyak averaging
//! of the target critics.
//!
//! # Speed and determinism
//!
//! Members are stepped as in the DQN bank: one member's passes and update
//! before the next's, the bank's products and Adam, the element-wise loops
//! compiled for the kernel path's vectors ([`crate::learn::kernels::vectorized`]),
//! flush-to-zero during a step. With `threads = 2` a second thread, spawned with
//! the bank and waiting between steps, joins the caller's, and each thread
//! takes the next member not yet stepped when it has finished the last, so the
//! one the machine runs faster does more. All noise of a step is drawn first, on
//! the caller, from the bank's own ChaCha stream, and a member goes through the
//! same operations whichever thread takes it, so results are bit-identical
//! whatever the number of threads.

mod learner;
#[cfg(test)]
mod tests;

use std::io::{self, Read, Write};
use std::sync::{Mutex, PoisonError};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{self as ck, invalid};
use crate::learn::bank::step::{adam_update, AdamStep};
use crate::learn::kernels::{vectorized, Kernel, Vectorized};
use crate::learn::net::{Net, Scratch};
use crate::learn::team::Team;
use crate::learn::{Next, Successors};
pub use learner::SacLearner;

/// The tanh correction's ε (Stable-Baselines3's and CleanRL's).
const TANH_EPS: f32 = 1e-6;
/// ½ log 2π.
const HALF_LOG_TAU: f32 = 0.918_938_5;

/// Settings of the SAC networks and their training.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Widths of the hidden ReLU layers of the actor and of each critic.
    /// [default: `[64, 64]`, the DQN bank's]
    pub hidden: Vec<usize>,
    /// Adam learning rate of the actor, the critics and log α. [default: 3e-4,
    /// Stable-Baselines3]
    #[serde(with = "crate::learn::short_f32")]
    pub lr: f32,
    /// Polyak coefficient of the target critics. [default: 0.005]
    #[serde(with = "crate::learn::short_f32")]
    pub tau: f32,
    /// The temperature α at the start. [default: 0.05; Stable-Baselines3's `auto`
    /// starts at 1, but here a reward is 1 at most once an episode, and with
    /// γ = 0.9 an entropy bonus at α = 1 is worth some twenty times it, so the
    /// agent first learns to keep away from the goals that end its bonus]
    #[serde(with = "crate::learn::short_f32")]
    pub init_alpha: f32,
    /// The temperature is tuned to the target entropy `entropy_per_dim · dim(A)`.
    /// [default: −1, the target −dim(A) of Stable-Baselines3 and CleanRL]
    #[serde(with = "crate::learn::short_f32")]
    pub entropy_per_dim: f32,
    /// The actor's log-std is clamped from below here. [default: −20]
    #[serde(with = "crate::learn::short_f32")]
    pub log_std_min: f32,
    /// … and from above here. [default: 2]
    #[serde(with = "crate::learn::short_f32")]
    pub log_std_max: f32,
    /// Replay buffer capacity, transitions. [default: 100 000]
    pub replay: usize,
    /// Minibatch size. [default: 64]
    pub batch: usize,
    /// Environment steps before training starts. [default: 1 000]
    pub learning_starts: u64,
    /// One training step every this many environment steps. [default: 1]
    pub train_every: u64,
    /// Threads of a step (1 or 2; 0 lets a run choose). [default: 0]
    pub threads: usize,
    /// The features are divided by this before they enter a network; 0 means the
    /// environment's own divisor. [default: 0]
    #[serde(with = "crate::learn::short_f32")]
    pub feature_divisor: f32,
    /// Discount γ (a run sets it from `train.gamma`, so it is not written).
    #[serde(skip)]
    pub gamma: f32,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            hidden: vec![64, 64],
            lr: 3e-4,
            tau: 0.005,
            init_alpha: 0.05,
            entropy_per_dim: -1.0,
            log_std_min: -20.0,
            log_std_max: 2.0,
            replay: 100_000,
            batch: 64,
            learning_starts: 1_000,
            train_every: 1,
            threads: 0,
            feature_divisor: 0.0,
            gamma: 0.9,
        }
    }
}

impl SacConfig {
    /// Checks the settings.
    ///
    /// # Errors
    /// A setting out of its range, named.
    pub fn check(&self) -> Result<(), String> {
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!(
                "sac.hidden must list at least one positive width (got {:?})",
                self.hidden
            ));
        }
        if self.batch == 0 || self.replay == 0 || self.train_every == 0 {
            return Err("sac: batch, replay and train_every must be positive".into());
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(format!("sac.lr must be positive (got {})", self.lr));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(format!("sac.tau must lie in (0, 1] (got {})", self.tau));
        }
        if !(self.init_alpha > 0.0 && self.init_alpha.is_finite()) {
            return Err(format!(
                "sac.init_alpha must be positive (got {})",
                self.init_alpha
            ));
        }
        if !self.entropy_per_dim.is_finite() {
            return Err(format!(
                "sac.entropy_per_dim must be a finite number (got {})",
                self.entropy_per_dim
            ));
        }
        if self.log_std_min >= self.log_std_max
            || !self.log_std_min.is_finite()
            || !self.log_std_max.is_finite()
        {
            return Err(format!(
                "sac.log_std_min must be below sac.log_std_max (got {} and {})",
                self.log_std_min, self.log_std_max
            ));
        }
        if self.threads > 2 {
            return Err(format!(
                "sac.threads must be 0, 1 or 2 (got {})",
                self.threads
            ));
        }
        if self.feature_divisor.is_nan() || self.feature_divisor < 0.0 {
            return Err(format!(
                "sac.feature_divisor must be 0 (automatic) or positive (got {})",
                self.feature_divisor
            ));
        }
        Ok(())
    }
}

/// A minibatch for [`SacBank::train_step`]: features of s and s′ (`[b][n]`,
/// already scaled), actions in [−1, 1] (`[b][d]`), label classes of s′.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SacBatch {
    /// Features of s.
    pub s: Vec<f32>,
    /// Actions taken, in [−1, 1].
    pub a: Vec<f32>,
    /// Features of s′.
    pub s2: Vec<f32>,
    /// Label classes of s′.
    pub class: Vec<u32>,
}

impl SacBatch {
    /// The number of transitions.
    pub fn len(&self) -> usize {
        self.class.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.class.is_empty()
    }
}

/// What a training step reports: each member's losses.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SacLosses {
    /// The critics' loss of each member, ½ Σ_i mean (Q_i − y)².
    pub critic: Vec<f32>,
    /// The actor's loss of each member.
    pub actor: Vec<f32>,
    /// The temperature's loss of each member.
    pub alpha: Vec<f32>,
}

/// One member's networks and temperature, and the losses of its last step.
#[derive(Clone, Debug)]
struct Member {
    actor: Net,
    q: [Net; 2],
    target: [Net; 2],
    log_alpha: f32,
    alpha_m: f32,
    alpha_v: f32,
    /// Critic, actor and temperature.
    losses: [f32; 3],
}

/// What one thread works in while it steps a member (any member: they share
/// one shape).
#[derive(Clone, Debug, Default)]
struct Scratchpad {
    actor: Scratch,
    q: [Scratch; 2],
    /// `[b][n + d]`: features and action, the critics' input.
    sa: Vec<f32>,
    /// `[b][d]` sampled actions, `[b]` their log-probabilities.
    act: Vec<f32>,
    logp: Vec<f32>,
    /// `[b][2d]` d loss / d actor output, `[b][n + d]` d loss / d critic input.
    dout_actor: Vec<f32>,
    dx: Vec<f32>,
    /// `[b]` d loss / d Q, per critic.
    dq: [Vec<f32>; 2],
    dq_a: Vec<f32>,
    y: Vec<f32>,
    /// The temperature's gradient of the last member stepped.
    g_alpha: f32,
}

impl Scratchpad {
    /// Room for a batch of `b` on the shape of `member`'s networks.
    fn new(member: &Member, b: usize) -> Scratchpad {
        let (n, d) = (member.n(), member.d());
        Scratchpad {
            actor: Scratch::new(&member.actor, b),
            q: [Scratch::new(&member.q[0], b), Scratch::new(&member.q[1], b)],
            sa: vec![0.0; b * (n + d)],
            act: vec![0.0; b * d],
            logp: vec![0.0; b],
            dout_actor: vec![0.0; b * 2 * d],
            dx: vec![0.0; b * (n + d)],
            dq: [vec![0.0; b], vec![0.0; b]],
            dq_a: vec![0.0; b * d],
            y: vec![0.0; b],
            g_alpha: 0.0,
        }
    }
}

/// What every member's step reads.
struct StepIn<'a> {
    batch: &'a SacBatch,
    b: usize,
    /// All members' soft values at s′, `[K][b]`.
    values: &'a [f32],
    /// Noise for the actions at s, `[K][b][d]`.
    noise: &'a [f32],
    successors: &'a Successors,
    gamma: f32,
    adam: AdamStep,
    tau: f32,
    target_entropy: f32,
    kernel: Kernel,
}

/// The SAC bank: K members of actor, two critics, two target critics and a
/// temperature.
#[derive(Clone, Debug)]
pub struct SacBank {
    cfg: SacConfig,
    k: usize,
    n: usize,
    d: usize,
    /// Handed out to the threads one at a time.
    members: Vec<Member>,
    /// The step's threads, each with its scratchpad (the caller's also acts).
    team: Team<Scratchpad>,
    rng: ChaCha8Rng,
    step: u64,
    noise2: Vec<f32>,
    noise: Vec<f32>,
    values: Vec<f32>,
    /// The path of the products and element-wise loops ([`Kernel::chosen`]).
    kernel: Kernel,
}

/// A standard normal draw (Box–Muller, one of the pair).
fn normal(rng: &mut ChaCha8Rng) -> f32 {
    let u: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let v: f64 = rng.random();
    ((-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()) as f32
}

/// Fills `out` with standard normal draws.
pub fn fill_normal(rng: &mut ChaCha8Rng, out: &mut [f32]) {
    for v in out {
        *v = normal(rng);
    }
}

/// The squashed action and its log-probability from the actor's output
/// `out = [μ (d), log σ (d)]` and the noise ε: writes tanh(μ + σε) into `a`.
#[inline(always)]
fn squash(out: &[f32], eps: &[f32], lo: f32, hi: f32, a: &mut [f32]) -> f32 {
    let d = a.len();
    let mut logp = 0.0;
    for i in 0..d {
        let log_std = out[d + i].clamp(lo, hi);
        let u = out[i] + log_std.exp() * eps[i];
        let t = u.tanh();
        a[i] = t;
        logp += -0.5 * eps[i] * eps[i] - log_std - HALF_LOG_TAU - (1.0 - t * t + TANH_EPS).ln();
    }
    logp
}

impl Member {
    fn new(n: usize, d: usize, cfg: &SacConfig, rngs: &mut [ChaCha8Rng; 3]) -> Member {
        let mut aw = vec![n];
        aw.extend_from_slice(&cfg.hidden);
        aw.push(2 * d);
        let mut qw = vec![n + d];
        qw.extend_from_slice(&cfg.hidden);
        qw.push(1);
        let actor = Net::new(&aw, &mut rngs[0], true);
        let q = [
            Net::new(&qw, &mut rngs[1], true),
            Net::new(&qw, &mut rngs[2], true),
        ];
        let target = [q[0].target_copy(), q[1].target_copy()];
        Member {
            actor,
            q,
            target,
            log_alpha: cfg.init_alpha.ln(),
            alpha_m: 0.0,
            alpha_v: 0.0,
            losses: [0.0; 3],
        }
    }

    fn d(&self) -> usize {
        self.actor.n_out() / 2
    }

    fn n(&self) -> usize {
        self.actor.n_in()
    }

    /// Writes `[x_j, a_j]` rows into `sa`.
    #[inline(always)]
    fn join(sa: &mut [f32], x: &[f32], a: &[f32], n: usize, d: usize, b: usize) {
        for j in 0..b {
            let row = &mut sa[j * (n + d)..(j + 1) * (n + d)];
            row[..n].copy_from_slice(&x[j * n..(j + 1) * n]);
            row[n..].copy_from_slice(&a[j * d..(j + 1) * d]);
        }
    }

    /// Samples the member's actions at `x` with `noise` (`[b][d]`) into `s.act`
    /// and their log-probabilities into `s.logp`, leaving the actor's
    /// activations in `s.actor`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn sample(
        &self,
        s: &mut Scratchpad,
        kernel: Kernel,
        x: &[f32],
        b: usize,
        noise: &[f32],
        lo: f32,
        hi: f32,
    ) {
        let d = self.d();
        self.actor.forward(kernel, x, b, &mut s.actor);
        let out = s.actor.out();
        for j in 0..b {
            s.logp[j] = squash(
                &out[j * 2 * d..(j + 1) * 2 * d],
                &noise[j * d..(j + 1) * d],
                lo,
                hi,
                &mut s.act[j * d..(j + 1) * d],
            );
        }
    }

    /// The losses and gradients of this member, member `m` of the bank, and with
    /// `apply` its updates. Without `apply` (the gradient checks), the gradients
    /// are left in `s` (the critics' in `q[i].grad`, the actor's in
    /// `actor.grad`, the temperature's in `g_alpha`) and the actor's loss reads
    /// the critics as they were.
    #[inline(always)]
    fn step(&mut self, s: &mut Scratchpad, m: usize, inp: &StepIn, lo: f32, hi: f32, apply: bool) {
        let (n, d, b) = (self.n(), self.d(), inp.b);
        let kernel = inp.kernel;
        let inv_b = 1.0 / b as f32;
        {
            let noise = &inp.noise[m * b * d..(m + 1) * b * d];
            // The actor's sample at s (its activations stay for its backward pass).
            self.sample(s, kernel, &inp.batch.s, b, noise, lo, hi);
            let alpha = self.log_alpha.exp();
            // The temperature's gradient: −mean(log π + d_target) (α's own log).
            let mean_logp: f32 = s.logp[..b].iter().sum::<f32>() * inv_b;
            let g_alpha = -(mean_logp + inp.target_entropy);
            self.losses[2] = -self.log_alpha * (mean_logp + inp.target_entropy);
            s.g_alpha = g_alpha;
            // Targets.
            for j in 0..b {
                s.y[j] = match inp.successors.get(m, inp.batch.class[j]) {
                    Next::True => 1.0,
                    Next::False => 0.0,
                    Next::Member(t) => inp.gamma * inp.values[t * b + j],
                };
            }
            // The critics at (s, a): ½ Σ_i mean (Q_i − y)².
            Member::join(&mut s.sa, &inp.batch.s, &inp.batch.a, n, d, b);
            let mut closs = 0.0f64;
            for i in 0..2 {
                self.q[i].forward(kernel, &s.sa, b, &mut s.q[i]);
                let q = s.q[i].out();
                for (j, &qj) in q.iter().enumerate().take(b) {
                    let e = qj - s.y[j];
                    closs += 0.5 * f64::from(e) * f64::from(e) / b as f64;
                    s.dq[i][j] = e * inv_b;
                }
                self.q[i].backward(kernel, &s.sa, b, &s.dq[i], &mut s.q[i], true, None);
                if apply {
                    let grad = std::mem::take(&mut s.q[i].grad);
                    self.q[i].adam(&grad, inp.adam);
                    s.q[i].grad = grad;
                }
            }
            self.losses[0] = closs as f32;
            // The actor at s: mean(α log π(ã|s) − min_i Q_i(s, ã)), the critics updated.
            Member::join(&mut s.sa, &inp.batch.s, &s.act, n, d, b);
            self.q[0].forward(kernel, &s.sa, b, &mut s.q[0]);
            self.q[1].forward(kernel, &s.sa, b, &mut s.q[1]);
            let mut aloss = 0.0f64;
            {
                let (q1, q2) = (s.q[0].out(), s.q[1].out());
                for j in 0..b {
                    let first = q1[j] <= q2[j];
                    let minq = if first { q1[j] } else { q2[j] };
                    aloss += f64::from(alpha * s.logp[j] - minq) / b as f64;
                    s.dq[0][j] = if first { -inv_b } else { 0.0 };
                    s.dq[1][j] = if first { 0.0 } else { -inv_b };
                }
            }
            self.losses[1] = aloss as f32;
            s.dq_a[..b * d].fill(0.0);
            for i in 0..2 {
                self.q[i].backward(
                    kernel,
                    &s.sa,
                    b,
                    &s.dq[i],
                    &mut s.q[i],
                    false,
                    Some(&mut s.dx),
                );
                for j in 0..b {
                    let row = &s.dx[j * (n + d) + n..(j + 1) * (n + d)];
                    for (g, &v) in s.dq_a[j * d..(j + 1) * d].iter_mut().zip(row) {
                        *g += v;
                    }
                }
            }
            // Through the squashing into the actor's outputs.
            {
                let out = s.actor.out();
                for j in 0..b {
                    for i in 0..d {
                        let t = s.act[j * d + i];
                        let e = noise[j * d + i];
                        let raw = out[j * 2 * d + d + i];
                        let one = 1.0 - t * t;
                        // d/du of α·(−log(1 − t² + ε)) and of −min Q (through t).
                        let g_u = alpha * inv_b * 2.0 * t * one / (one + TANH_EPS)
                            + s.dq_a[j * d + i] * one;
                        s.dout_actor[j * 2 * d + i] = g_u;
                        let std = raw.clamp(lo, hi).exp();
                        s.dout_actor[j * 2 * d + d + i] = if (lo..=hi).contains(&raw) {
                            -alpha * inv_b + g_u * std * e
                        } else {
                            0.0
                        };
                    }
                }
            }
            let x = &inp.batch.s;
            self.actor
                .backward(kernel, x, b, &s.dout_actor, &mut s.actor, true, None);
            if !apply {
                return;
            }
            let grad = std::mem::take(&mut s.actor.grad);
            self.actor.adam(&grad, inp.adam);
            s.actor.grad = grad;
            // The temperature.
            adam_update(
                std::slice::from_mut(&mut self.log_alpha),
                &[g_alpha],
                std::slice::from_mut(&mut self.alpha_m),
                std::slice::from_mut(&mut self.alpha_v),
                inp.adam,
            );
            // The target critics.
            for i in 0..2 {
                self.target[i].polyak(&self.q[i], inp.tau);
            }
        }
    }
}

/// What each thread does with each item of a phase of a step.
trait EachItem<T>: Sync {
    /// Must be `#[inline(always)]`, to be compiled into [`Shared`]'s copies
    /// for the path's vectors.
    fn each(&self, item: T, s: &mut Scratchpad);
}

/// One thread's share of a phase: it takes the next item not yet taken when
/// it has finished the last, so a thread the host slows does less.
struct Shared<'a, I, E> {
    items: &'a Mutex<I>,
    scratch: &'a mut Scratchpad,
    each: &'a E,
}

impl<I: Iterator, E: EachItem<I::Item>> Vectorized for Shared<'_, I, E> {
    type Out = ();
    #[inline(always)]
    fn run(self) {
        // A thread that panicked leaves the iterator as it was, and the
        // team hands the panic to the caller.
        let next = || {
            self.items
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .next()
        };
        while let Some(item) = next() {
            self.each.each(item, self.scratch);
        }
    }
}

/// `each` on every item of `items`, shared out between the team's threads,
/// each in `kernel`'s vectors.
fn on_threads<I, E>(kernel: Kernel, items: I, team: &mut Team<Scratchpad>, each: &E)
where
    I: Iterator + Send,
    E: EachItem<I::Item>,
{
    let items = Mutex::new(items);
    team.run(&|_, scratch: &mut Scratchpad| {
        vectorized(
            kernel,
            Shared {
                items: &items,
                scratch,
                each,
            },
        )
    });
}

/// The soft values at s′: member m's into its `[b]` row of the bank's values,
/// with its rows of the noise `noise2` (`[K][b][d]`).
struct SoftValues<'a> {
    kernel: Kernel,
    s2: &'a [f32],
    b: usize,
    noise2: &'a [f32],
    lo: f32,
    hi: f32,
}

impl EachItem<((usize, &mut Member), &mut [f32])> for SoftValues<'_> {
    #[inline(always)]
    fn each(&self, ((m, member), values): ((usize, &mut Member), &mut [f32]), s: &mut Scratchpad) {
        let SoftValues {
            kernel,
            s2,
            b,
            noise2,
            lo,
            hi,
        } = *self;
        let (n, d) = (member.n(), member.d());
        let noise = &noise2[m * b * d..(m + 1) * b * d];
        member.sample(s, kernel, s2, b, noise, lo, hi);
        Member::join(&mut s.sa, s2, &s.act, n, d, b);
        member.target[0].forward(kernel, &s.sa, b, &mut s.q[0]);
        member.target[1].forward(kernel, &s.sa, b, &mut s.q[1]);
        let alpha = member.log_alpha.exp();
        let (q1, q2) = (s.q[0].out(), s.q[1].out());
        for j in 0..b {
            values[j] = q1[j].min(q2[j]) - alpha * s.logp[j];
        }
    }
}

/// The training step of member m.
struct Train<'a> {
    inp: &'a StepIn<'a>,
    lo: f32,
    hi: f32,
}

impl EachItem<(usize, &mut Member)> for Train<'_> {
    #[inline(always)]
    fn each(&self, (m, member): (usize, &mut Member), s: &mut Scratchpad) {
        member.step(s, m, self.inp, self.lo, self.hi, true);
    }
}

/// A member's fourteen arrays as `[$r [f32]; 14]` (`$r` is `&` or `&mut`, and
/// `$one` the matching `std::slice::from_ref` or `from_mut` for the three
/// scalars of the temperature): one list for reading and for writing a
/// checkpoint.
macro_rules! member_arrays {
    ($p:expr, [$($r:tt)+], $one:ident) => {{
        let p = $p;
        let [q0, q1] = $($r)+ p.q;
        let [t0, t1] = $($r)+ p.target;
        [
            $($r)+ p.actor.params[..],
            $($r)+ p.actor.adam_m[..],
            $($r)+ p.actor.adam_v[..],
            $($r)+ q0.params[..],
            $($r)+ q0.adam_m[..],
            $($r)+ q0.adam_v[..],
            $($r)+ q1.params[..],
            $($r)+ q1.adam_m[..],
            $($r)+ q1.adam_v[..],
            $($r)+ t0.params[..],
            $($r)+ t1.params[..],
            std::slice::$one($($r)+ p.log_alpha),
            std::slice::$one($($r)+ p.alpha_m),
            std::slice::$one($($r)+ p.alpha_v),
        ]
    }};
}

impl SacBank {
    /// A bank of `k` members over `n` features and `d` action dimensions,
    /// initialised from `seed` (the same weights whatever `cfg.threads`).
    ///
    /// # Errors
    /// Settings out of range ([`SacConfig::check`]), or no member, feature or
    /// action dimension.
    pub fn new(
        cfg: &SacConfig,
        k: usize,
        n: usize,
        d: usize,
        seed: u64,
    ) -> Result<SacBank, String> {
        cfg.check()?;
        if k == 0 || n == 0 || d == 0 {
            return Err(format!(
                "a SAC bank needs members, features and action dimensions (got {k}, {n}, {d})"
            ));
        }
        let mut root = ChaCha8Rng::seed_from_u64(seed);
        let mut rngs = [
            ChaCha8Rng::seed_from_u64(root.random()),
            ChaCha8Rng::seed_from_u64(root.random()),
            ChaCha8Rng::seed_from_u64(root.random()),
        ];
        let noise_rng = ChaCha8Rng::seed_from_u64(root.random());
        // Member by member, each network from its own stream.
        let members: Vec<Member> = (0..k).map(|_| Member::new(n, d, cfg, &mut rngs)).collect();
        let b = cfg.batch;
        let threads = cfg.threads.clamp(1, 2).min(k);
        let team = Team::new(vec![Scratchpad::new(&members[0], b); threads]);
        Ok(SacBank {
            cfg: cfg.clone(),
            k,
            n,
            d,
            members,
            team,
            rng: noise_rng,
            step: 0,
            noise2: vec![0.0; k * b * d],
            noise: vec![0.0; k * b * d],
            values: vec![0.0; k * b],
            kernel: Kernel::chosen(),
        })
    }

    /// The number of members.
    pub fn k(&self) -> usize {
        self.k
    }

    /// The number of features.
    pub fn n_features(&self) -> usize {
        self.n
    }

    /// The action dimensions.
    pub fn dim(&self) -> usize {
        self.d
    }

    /// Training steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The settings.
    pub fn config(&self) -> &SacConfig {
        &self.cfg
    }

    /// Member m's temperature α.
    pub fn alpha(&self, m: usize) -> f32 {
        self.members[m].log_alpha.exp()
    }

    /// Member m's action at the features `x` into `out` (in [−1, 1]^d): with
    /// `noise` (d standard normal draws) a sample, without it tanh(μ).
    pub fn act(&mut self, m: usize, x: &[f32], noise: Option<&[f32]>, out: &mut [f32]) {
        let (lo, hi) = (self.cfg.log_std_min, self.cfg.log_std_max);
        let s = &mut self.team.states_mut()[0].actor;
        let d = self.d;
        self.members[m].actor.forward(self.kernel, x, 1, s);
        let o = s.out();
        match noise {
            Some(e) => {
                squash(&o[..2 * d], e, lo, hi, out);
            }
            None => {
                for (a, &mu) in out.iter_mut().zip(&o[..d]) {
                    *a = mu.tanh();
                }
            }
        }
    }

    /// Every member's soft value `V_j(s′_b)` on the batch, `[K][b]`, with the
    /// noise `noise2` (`[K][b][d]`).
    fn compute_values(&mut self, s2: &[f32], b: usize) {
        let each = SoftValues {
            kernel: self.kernel,
            s2,
            b,
            noise2: &self.noise2,
            lo: self.cfg.log_std_min,
            hi: self.cfg.log_std_max,
        };
        let items = self
            .members
            .iter_mut()
            .enumerate()
            .zip(self.values.chunks_mut(b));
        on_threads(self.kernel, items, &mut self.team, &each);
    }

    /// One training step of every member on `batch` (features already scaled),
    /// each against its own successor-table targets with discount `gamma`.
    pub fn train_step(
        &mut self,
        batch: &SacBatch,
        successors: &Successors,
        gamma: f32,
    ) -> SacLosses {
        let b = batch.len();
        assert_eq!(successors.members(), self.k, "one successor row per member");
        assert_eq!(batch.s.len(), b * self.n);
        assert_eq!(batch.s2.len(), b * self.n);
        assert_eq!(batch.a.len(), b * self.d);
        if self.values.len() < self.k * b {
            self.values = vec![0.0; self.k * b];
            self.noise = vec![0.0; self.k * b * self.d];
            self.noise2 = vec![0.0; self.k * b * self.d];
        }
        if self.team.states()[0].y.len() < b {
            for s in self.team.states_mut() {
                *s = Scratchpad::new(&self.members[0], b);
            }
        }
        let nd = self.k * b * self.d;
        fill_normal(&mut self.rng, &mut self.noise2[..nd]);
        fill_normal(&mut self.rng, &mut self.noise[..nd]);
        self.compute_values(&batch.s2, b);
        self.step += 1;
        let t = self.step as i32;
        let c = &self.cfg;
        let (beta1, beta2) = (0.9f32, 0.999f32);
        let lr_t = f64::from(c.lr) * (1.0 - f64::from(beta2).powi(t)).sqrt()
            / (1.0 - f64::from(beta1).powi(t));
        let inp = StepIn {
            batch,
            b,
            values: &self.values,
            noise: &self.noise,
            successors,
            gamma,
            adam: AdamStep {
                grad_scale: 1.0,
                lr_t: lr_t as f32,
                beta1,
                beta2,
                eps: 1e-8,
            },
            tau: c.tau,
            target_entropy: c.entropy_per_dim * self.d as f32,
            kernel: self.kernel,
        };
        let each = Train {
            inp: &inp,
            lo: c.log_std_min,
            hi: c.log_std_max,
        };
        let items = self.members.iter_mut().enumerate();
        on_threads(self.kernel, items, &mut self.team, &each);
        let ms = &self.members;
        SacLosses {
            critic: ms.iter().map(|m| m.losses[0]).collect(),
            actor: ms.iter().map(|m| m.losses[1]).collect(),
            alpha: ms.iter().map(|m| m.losses[2]).collect(),
        }
    }

    /// A member's arrays, in the order of a checkpoint (the bank writes, for
    /// each, the members' slices in member order).
    fn arrays(p: &Member) -> [&[f32]; 14] {
        member_arrays!(p, [&], from_ref)
    }

    /// [`SacBank::arrays`], to be written into.
    fn arrays_mut(p: &mut Member) -> [&mut [f32]; 14] {
        member_arrays!(p, [&mut], from_mut)
    }

    /// Writes the whole bank (networks, moments, temperatures, noise stream,
    /// step count) for a checkpoint: the same bytes whatever the threads.
    pub fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        ck::put_u64(w, self.k as u64)?;
        ck::put_u64(w, self.n as u64)?;
        ck::put_u64(w, self.d as u64)?;
        ck::put_u64(w, self.step)?;
        ck::put_json(w, &self.rng)?;
        for i in 0..14 {
            let mut all = Vec::new();
            for p in &self.members {
                all.extend_from_slice(Self::arrays(p)[i]);
            }
            ck::put_f32s(w, &all)?;
        }
        Ok(())
    }

    /// Restores a bank written by [`SacBank::save`] into one of the same shape.
    pub fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let shape = (ck::get_u64(r)?, ck::get_u64(r)?, ck::get_u64(r)?);
        if shape != (self.k as u64, self.n as u64, self.d as u64) {
            return Err(invalid(format!(
                "a SAC bank of {shape:?} (members, features, dimensions), this one is {:?}",
                (self.k, self.n, self.d)
            )));
        }
        let step = ck::get_u64(r)?;
        let rng = ck::get_json(r)?;
        for i in 0..14 {
            let all = ck::get_f32s(r)?;
            let want: usize = self.members.iter().map(|p| Self::arrays(p)[i].len()).sum();
            if all.len() != want {
                return Err(invalid("a SAC bank of another size"));
            }
            let mut at = 0;
            for p in &mut self.members {
                let dst = Self::arrays_mut(p);
                let n = dst[i].len();
                dst[i].copy_from_slice(&all[at..at + n]);
                at += n;
            }
        }
        (self.step, self.rng) = (step, rng);
        Ok(())
    }
}
