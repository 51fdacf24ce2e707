//! One member of the SAC bank: its networks and temperature, the buffers a
//! thread steps a member in, and a member's sampling and training step.

use rand_chacha::ChaCha8Rng;

use super::SacConfig;
use crate::learn::bank::step::{adam_update, AdamStep};
use crate::learn::kernels::Kernel;
use crate::learn::net::{Net, NetScratch};
use crate::learn::{Next, Successors};

/// A minibatch for [`super::SacBank::train_step`]: features of s and s′ (`[b][n]`,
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

/// The tanh correction's ε (Stable-Baselines3's and CleanRL's).
const TANH_EPS: f32 = 1e-6;
/// ½ log 2π.
const HALF_LOG_TAU: f32 = 0.918_938_5;

/// One member's networks and temperature, and the losses of its last step.
#[derive(Clone, Debug)]
pub(super) struct MemberNets {
    pub(super) actor: Net,
    pub(super) q: [Net; 2],
    pub(super) target: [Net; 2],
    pub(super) log_alpha: f32,
    pub(super) alpha_m: f32,
    pub(super) alpha_v: f32,
    /// Critic, actor and temperature.
    pub(super) losses: [f32; 3],
}

/// What one thread works in while it steps a member (any member: they share
/// one shape).
#[derive(Clone, Debug, Default)]
pub(super) struct Scratch {
    pub(super) actor: NetScratch,
    pub(super) q: [NetScratch; 2],
    /// `[b][n + d]`: features and action, the critics' input.
    pub(super) sa: Vec<f32>,
    /// `[b][d]` sampled actions, `[b]` their log-probabilities.
    pub(super) act: Vec<f32>,
    pub(super) logp: Vec<f32>,
    /// `[b][2d]` d loss / d actor output, `[b][n + d]` d loss / d critic input.
    pub(super) dout_actor: Vec<f32>,
    pub(super) dx: Vec<f32>,
    /// `[b]` d loss / d Q, per critic.
    pub(super) dq: [Vec<f32>; 2],
    pub(super) dq_a: Vec<f32>,
    pub(super) y: Vec<f32>,
    /// The temperature's gradient of the last member stepped.
    pub(super) g_alpha: f32,
}

impl Scratch {
    /// Room for a batch of `b` on the shape of `member`'s networks.
    pub(super) fn new(member: &MemberNets, b: usize) -> Scratch {
        let (n, d) = (member.n(), member.d());
        Scratch {
            actor: NetScratch::new(&member.actor, b),
            q: [
                NetScratch::new(&member.q[0], b),
                NetScratch::new(&member.q[1], b),
            ],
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
pub(super) struct StepIn<'a> {
    pub(super) batch: &'a SacBatch,
    pub(super) b: usize,
    /// All members' soft values at s′, `[K][b]`.
    pub(super) values: &'a [f32],
    /// Noise for the actions at s, `[K][b][d]`.
    pub(super) noise: &'a [f32],
    pub(super) successors: &'a Successors,
    pub(super) gamma: f32,
    pub(super) adam: AdamStep,
    pub(super) tau: f32,
    pub(super) target_entropy: f32,
    pub(super) kernel: Kernel,
}

/// The squashed action and its log-probability from the actor's output
/// `out = [μ (d), log σ (d)]` and the noise ε: writes tanh(μ + σε) into `a`.
#[inline(always)]
pub(super) fn squash(out: &[f32], eps: &[f32], lo: f32, hi: f32, a: &mut [f32]) -> f32 {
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

impl MemberNets {
    pub(super) fn new(
        n: usize,
        d: usize,
        cfg: &SacConfig,
        rngs: &mut [ChaCha8Rng; 3],
    ) -> MemberNets {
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
        MemberNets {
            actor,
            q,
            target,
            log_alpha: cfg.init_alpha.ln(),
            alpha_m: 0.0,
            alpha_v: 0.0,
            losses: [0.0; 3],
        }
    }

    pub(super) fn d(&self) -> usize {
        self.actor.n_out() / 2
    }

    pub(super) fn n(&self) -> usize {
        self.actor.n_in()
    }

    /// Writes `[x_j, a_j]` rows into `sa`.
    #[inline(always)]
    pub(super) fn join(sa: &mut [f32], x: &[f32], a: &[f32], n: usize, d: usize, b: usize) {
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
    pub(super) fn sample(
        &self,
        s: &mut Scratch,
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
    pub(super) fn step(
        &mut self,
        s: &mut Scratch,
        m: usize,
        inp: &StepIn,
        lo: f32,
        hi: f32,
        apply: bool,
    ) {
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
            self.critics(s, m, inp, apply);
            // The actor at s: mean(α log π(ã|s) − min_i Q_i(s, ã)), the critics updated.
            MemberNets::join(&mut s.sa, &inp.batch.s, &s.act, n, d, b);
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
            self.squash_backward(s, noise, alpha, lo, hi);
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

    /// The critics' step of member `m`: its targets, the critics' loss
    /// `½ Σ_i mean (Q_i(s, a) − y)²` and gradients, and with `apply` their Adam
    /// updates.
    #[inline(always)]
    fn critics(&mut self, s: &mut Scratch, m: usize, inp: &StepIn, apply: bool) {
        let (n, d, b) = (self.n(), self.d(), inp.b);
        let kernel = inp.kernel;
        let inv_b = 1.0 / b as f32;
        // Targets.
        for j in 0..b {
            s.y[j] = match inp.successors.get(m, inp.batch.class[j]) {
                Next::True => 1.0,
                Next::False => 0.0,
                Next::Member(t) => inp.gamma * inp.values[t * b + j],
            };
        }
        // The critics at (s, a): ½ Σ_i mean (Q_i − y)².
        MemberNets::join(&mut s.sa, &inp.batch.s, &inp.batch.a, n, d, b);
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
    }

    /// The gradient of the actor's loss with respect to the actor's outputs
    /// (`s.dout_actor`), through the squashing of its sample (`s.act`, drawn with
    /// `noise`, `[b][d]`) and the critics' gradient with respect to the action (`s.dq_a`).
    #[inline(always)]
    fn squash_backward(&self, s: &mut Scratch, noise: &[f32], alpha: f32, lo: f32, hi: f32) {
        let d = self.d();
        let b = noise.len() / d;
        let inv_b = 1.0 / b as f32;
        let out = s.actor.out();
        for j in 0..b {
            for i in 0..d {
                let t = s.act[j * d + i];
                let e = noise[j * d + i];
                let raw = out[j * 2 * d + d + i];
                let one = 1.0 - t * t;
                // d/du of α·(−log(1 − t² + ε)) and of −min Q (through t).
                let g_u =
                    alpha * inv_b * 2.0 * t * one / (one + TANH_EPS) + s.dq_a[j * d + i] * one;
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
}
