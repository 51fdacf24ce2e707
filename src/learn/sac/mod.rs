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
//! compiled for the kernel path's vectors (`learn::kernels`),
//! flush-to-zero during a step. With `threads = 2` a second thread, spawned with
//! the bank and waiting between steps, joins the caller's in each phase (the
//! soft values, then the members' training), and the members are dealt out as
//! the DQN bank's are: each thread starts on a half of its own and then takes
//! what the other has left, so the one the machine runs faster does more. All
//! noise of a step is drawn first, on the caller, from the bank's own ChaCha
//! stream, and a member goes through the same operations whichever thread
//! takes it, so results are bit-identical whatever the number of threads.

mod config;
mod learner;
mod member;
#[cfg(test)]
mod tests;
mod weights;

use std::io::{self, Read, Write};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self as ck, invalid};
use crate::learn::bank::step::AdamStep;
use crate::learn::kernels::{vectorized, Kernel, Vectorized};
use crate::learn::team::{Deal, Dealt, Team};
use crate::learn::Successors;
pub use config::SacConfig;
pub use learner::SacLearner;
pub use member::SacBatch;
use member::{squash, MemberNets, Scratch, StepIn};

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

/// The SAC bank: K members of actor, two critics, two target critics and a
/// temperature.
#[derive(Clone, Debug)]
pub struct SacBank {
    cfg: SacConfig,
    k: usize,
    n: usize,
    d: usize,
    /// Handed out to the threads one at a time.
    members: Vec<MemberNets>,
    /// The step's threads, each with its scratch (the caller's also acts).
    team: Team<Scratch>,
    /// Hands the members out to the team's threads in each phase of a step.
    deal: Deal,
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

/// What each thread does with each member of a phase of a step, given the
/// member's index, its networks and its row of the phase's output.
trait EachMember: Sync {
    /// Must be `#[inline(always)]`, to be compiled into [`OnThread`]'s copies
    /// for the path's vectors.
    fn each(&self, m: usize, member: &mut MemberNets, row: &mut [f32], s: &mut Scratch);
}

/// One thread's share of a phase: the members the deal gives it, one at a
/// time.
struct OnThread<'a, E> {
    dealt: &'a Dealt<'a, MemberNets, f32>,
    me: usize,
    scratch: &'a mut Scratch,
    each: &'a E,
}

impl<E: EachMember> Vectorized for OnThread<'_, E> {
    type Out = ();
    #[inline(always)]
    fn run(self) {
        while let Some((m, member, row)) = self.dealt.take(self.me) {
            self.each.each(m, member, row, self.scratch);
        }
    }
}

/// `each` on every member, member m with `rows[m·width..(m+1)·width]`, dealt
/// out between the team's threads, each in `kernel`'s vectors.
#[allow(clippy::too_many_arguments)]
fn on_threads<E: EachMember>(
    kernel: Kernel,
    team: &mut Team<Scratch>,
    deal: &mut Deal,
    members: &mut [MemberNets],
    rows: &mut [f32],
    width: usize,
    each: &E,
) {
    let dealt = Dealt::new(deal, team.states().len(), members, rows, width);
    team.run(&|me, scratch: &mut Scratch| {
        vectorized(
            kernel,
            OnThread {
                dealt: &dealt,
                me,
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

impl EachMember for SoftValues<'_> {
    #[inline(always)]
    fn each(&self, m: usize, member: &mut MemberNets, values: &mut [f32], s: &mut Scratch) {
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
        MemberNets::join(&mut s.sa, s2, &s.act, n, d, b);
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

impl EachMember for Train<'_> {
    #[inline(always)]
    fn each(&self, m: usize, member: &mut MemberNets, _: &mut [f32], s: &mut Scratch) {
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
        let members: Vec<MemberNets> = (0..k)
            .map(|_| MemberNets::new(n, d, cfg, &mut rngs))
            .collect();
        let b = cfg.batch;
        let threads = cfg.threads.clamp(1, 2).min(k);
        let team = Team::new(vec![Scratch::new(&members[0], b); threads]);
        Ok(SacBank {
            cfg: cfg.clone(),
            k,
            n,
            d,
            members,
            team,
            deal: Deal::default(),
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
        on_threads(
            self.kernel,
            &mut self.team,
            &mut self.deal,
            &mut self.members,
            &mut self.values,
            b,
            &each,
        );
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
                *s = Scratch::new(&self.members[0], b);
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
        on_threads(
            self.kernel,
            &mut self.team,
            &mut self.deal,
            &mut self.members,
            &mut [],
            0,
            &each,
        );
        let ms = &self.members;
        SacLosses {
            critic: ms.iter().map(|m| m.losses[0]).collect(),
            actor: ms.iter().map(|m| m.losses[1]).collect(),
            alpha: ms.iter().map(|m| m.losses[2]).collect(),
        }
    }

    /// A member's arrays, in the order of a checkpoint (the bank writes, for
    /// each, the members' slices in member order).
    fn arrays(p: &MemberNets) -> [&[f32]; 14] {
        member_arrays!(p, [&], from_ref)
    }

    /// [`SacBank::arrays`], to be written into.
    fn arrays_mut(p: &mut MemberNets) -> [&mut [f32]; 14] {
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
