//! A bank of K independent multi-layer perceptrons trained in lock-step.
//!
//! Every member has the same shape: `n_in` inputs, the hidden ReLU layers of
//! [`BankConfig::hidden`], and `n_out` linear outputs (one action value per action).
//! All members see the same minibatch; the forward and backward passes are written
//! out by hand, one member at a time, and Adam runs fused over each member's flat
//! block of parameters.
//!
//! # Layout
//!
//! The members are split into contiguous *parts*, one per thread of a step. A
//! part holds its members' parameters, Adam moments and losses; each thread has
//! its own scratch (one member's activations and gradient). The arrays are
//! member-major: member m's parameters are one block (layer by layer, the
//! weights `[in][out]`, then the bias `[out]`), and its moments lie at the same
//! offsets of theirs. A step runs each member's forward pass, backward pass and
//! Adam update before it starts the next, so what a step touches at any time
//! (one member's parameters, both moments and gradient, four blocks of 150 KB
//! in all for 80 → 64 → 64 → 4, and one member's activations) stays in the
//! core's own cache however large the bank: the whole bank streams through once
//! per step. (With the first layer of all members as one matrix product and
//! every layer run over all members before the next, at 300 members that
//! working set, 60 MB, left the caches between the passes, and a member cost
//! 1.3–1.9× what it cost in a bank of 27.)
//!
//! With `threads = n > 1`, the step runs on a team of n threads: the caller and
//! n − 1 threads spawned with the bank, which wait between steps. Thread i
//! starts on the members of part i, one at a time from the front, and once its
//! own part is done takes what is left of the others from the back: a thread
//! that a busy core slows down does less of the step rather than keeping the
//! others waiting. Each member goes through exactly the same float operations
//! whatever the number of threads and whichever thread takes it, so results are
//! bit-identical.
//!
//! # Loss
//!
//! Member k's loss is the mean over the batch of (Q_k(x_j, a_j) − t_kj)² (or, with
//! [`Loss::Sum`], half its sum); only the
//! taken action's output receives gradient. Members do not share a loss: each is
//! trained on its own.
//!
//! # Allocation
//!
//! A training step allocates nothing in this module once the scratch is sized for
//! the batch (at construction for [`BankConfig::batch`], or on the first larger
//! batch). A bank that never trains (a target bank) holds no gradients or Adam
//! moments: they are allocated at its first training step or when a file brings
//! them. On the portable path (CPUs without AVX2 and FMA), `matrixmultiply`
//! allocates its small packing buffer per call.
//!
//! # Speed
//!
//! On x86-64 the step runs in a copy compiled for AVX-512F or for AVX2 and FMA,
//! whichever the CPU has (detected at run time), with the crate's own matrix
//! products (`learn::kernels`). On every path it runs with the flush-to-zero and
//! denormals-are-zero modes set, as TensorFlow sets them: Adam's moments of
//! parameters whose gradient is zero (dead ReLU units) decay into subnormal
//! numbers, each of which costs the CPU a hundred cycles or more, and which made
//! a whole LPOPL run 1.5–2× slower.

mod config;
mod error;
mod io;
mod part;
pub(crate) mod step;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::learn::kernels::Kernel;
use crate::learn::team::{shares, Team};
pub use config::{BankConfig, Init, Loss};
pub use error::BankError;
use part::{Buf, Layout, Part};
use step::{run, AdamStep, Scratch, StepArgs, Task, Work};

/// K MLPs with the same shape, trained together on shared minibatches.
#[derive(Debug)]
pub struct Bank {
    cfg: BankConfig,
    k: usize,
    n_in: usize,
    n_out: usize,
    /// `parts[i]` is where thread i of a step starts (thread 0 the caller).
    parts: Vec<Part>,
    /// The step's threads, each with its scratch.
    team: Team<Scratch>,
    /// The description of the step in flight, read by every thread; it also
    /// holds the path the step runs on ([`Kernel::chosen`] unless a test sets
    /// another).
    work: Work,
    /// Adam steps taken.
    step: u64,
    /// Batch size of the last training step.
    last_batch: usize,
    /// Outputs of all members in the last step, `[k][b][a]`.
    out: Vec<f32>,
}

/// A standard normal draw redrawn until it lies within ±2 (Box–Muller).
fn truncated_normal(rng: &mut ChaCha8Rng) -> f64 {
    loop {
        let u: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
        let v: f64 = rng.random();
        let z = (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos();
        if z.abs() <= 2.0 {
            return z;
        }
    }
}

impl Bank {
    /// Builds a bank of `k` networks `n_in → hidden… → n_out`, initialised
    /// deterministically from `seed` (the same weights whatever `cfg.threads`).
    pub fn new(
        cfg: BankConfig,
        k: usize,
        n_in: usize,
        n_out: usize,
        seed: u64,
    ) -> Result<Bank, BankError> {
        if k == 0 || n_in == 0 || n_out == 0 {
            return Err(BankError::Config(format!(
                "k, n_in and n_out must be positive (got {k}, {n_in}, {n_out})"
            )));
        }
        if cfg.hidden.is_empty() || cfg.hidden.contains(&0) {
            return Err(BankError::Config(format!(
                "hidden must list at least one positive width (got {:?})",
                cfg.hidden
            )));
        }
        if cfg.threads == 0 {
            return Err(BankError::Config("threads must be at least 1".into()));
        }
        let mut widths = vec![n_in];
        widths.extend_from_slice(&cfg.hidden);
        widths.push(n_out);
        let lay = Layout::new(&widths);
        let nparts = cfg.threads.min(k);
        let mut parts = Vec::with_capacity(nparts);
        let mut first = 0;
        // Who takes which member is decided during each step; the parts decide
        // where each thread starts, and group the sum of the members' losses.
        for size in shares(k, nparts) {
            parts.push(Part::new(first, size, &lay));
            first += size;
        }
        let mut bank = Bank {
            k,
            n_in,
            n_out,
            parts,
            team: Team::new(vec![Scratch::new(&lay, cfg.batch); nparts]),
            work: Work::new(n_out, Kernel::chosen()),
            step: 0,
            last_batch: 0,
            out: vec![0.0; k * cfg.batch * n_out],
            cfg,
        };
        bank.init_weights(seed);
        Ok(bank)
    }

    fn init_weights(&mut self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let widths = self.widths();
        for l in 0..widths.len() - 1 {
            let (inw, outw) = (widths[l], widths[l + 1]);
            let n = self.k * inw * outw;
            let w: Vec<f32> = match self.cfg.init {
                Init::GlorotUniform | Init::HeUniform => {
                    let fan = if self.cfg.init == Init::HeUniform {
                        inw
                    } else {
                        inw + outw
                    };
                    let limit = (6.0 / fan as f64).sqrt() as f32;
                    (0..n).map(|_| rng.random_range(-limit..limit)).collect()
                }
                Init::TruncatedNormal => {
                    let sigma = f64::from(self.cfg.init_sigma);
                    (0..n)
                        .map(|_| (sigma * truncated_normal(&mut rng)) as f32)
                        .collect()
                }
            };
            let b = vec![self.cfg.init_bias; self.k * outw];
            self.import_layer(Buf::Params, l, &w, &b);
        }
    }

    /// `[n_in, hidden…, n_out]`.
    fn widths(&self) -> Vec<usize> {
        self.part(0).lay.widths.clone()
    }

    fn part(&self, p: usize) -> &Part {
        &self.parts[p]
    }

    fn part_mut(&mut self, p: usize) -> &mut Part {
        &mut self.parts[p]
    }

    /// Part index and local index of a member.
    fn locate(&self, member: usize) -> (usize, usize) {
        for (p, part) in self.parts.iter().enumerate() {
            if member < part.first + part.k {
                return (p, member - part.first);
            }
        }
        panic!("member {member} out of range (bank has {})", self.k);
    }

    fn export_layer(&self, which: Buf, l: usize) -> (Vec<f32>, Vec<f32>) {
        let widths = self.widths();
        let (inw, outw) = (widths[l], widths[l + 1]);
        let mut w = vec![0.0; self.k * inw * outw];
        let mut b = vec![0.0; self.k * outw];
        for p in 0..self.parts.len() {
            let part = self.part(p);
            let (f, k) = (part.first, part.k);
            part.export(
                which,
                l,
                &mut w[f * inw * outw..(f + k) * inw * outw],
                &mut b[f * outw..(f + k) * outw],
            );
        }
        (w, b)
    }

    fn import_layer(&mut self, which: Buf, l: usize, w: &[f32], b: &[f32]) {
        let widths = self.widths();
        let (inw, outw) = (widths[l], widths[l + 1]);
        for p in 0..self.parts.len() {
            let part = self.part_mut(p);
            let (f, k) = (part.first, part.k);
            part.import(
                which,
                l,
                &w[f * inw * outw..(f + k) * inw * outw],
                &b[f * outw..(f + k) * outw],
            );
        }
    }

    /// Number of networks.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Input width F.
    pub fn n_in(&self) -> usize {
        self.n_in
    }

    /// Output width (number of actions).
    pub fn n_out(&self) -> usize {
        self.n_out
    }

    /// The settings the bank was built with.
    pub fn config(&self) -> &BankConfig {
        &self.cfg
    }

    /// Adam steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Trainable parameters of the whole bank (all members).
    pub fn num_params(&self) -> usize {
        (0..self.parts.len())
            .map(|p| self.part(p).params.len())
            .sum()
    }

    /// Bytes of the float buffers this bank holds: parameters and both Adam
    /// moments of every part, every thread's scratch (with one member's
    /// gradient once the bank trains), and the output buffer (a target bank
    /// holds as much again).
    pub fn memory_bytes(&self) -> usize {
        let parts: usize = self.parts.iter().map(Part::floats).sum();
        let scratch: usize = self.team.states().iter().map(Scratch::floats).sum();
        (parts + scratch + self.out.capacity()) * std::mem::size_of::<f32>()
    }

    /// Sizes the scratch for batches of up to `batch` rows, so that later steps of
    /// that size allocate nothing.
    pub fn reserve(&mut self, batch: usize) {
        for s in self.team.states_mut() {
            s.reserve(batch);
        }
        if self.out.len() < self.k * batch * self.n_out {
            self.out.resize(self.k * batch * self.n_out, 0.0);
        }
    }

    /// The action values of one member for one input: `out[a] = Q_member(x, a)`.
    ///
    /// # Panics
    /// If `member ≥ k`, `x.len() != n_in` or `out.len() != n_out`.
    pub fn forward_one(&mut self, member: usize, x: &[f32], out: &mut [f32]) {
        assert_eq!(x.len(), self.n_in, "forward_one: input width");
        assert_eq!(out.len(), self.n_out, "forward_one: output width");
        let (p, m) = self.locate(member);
        let part = &self.parts[p];
        let n = part.lay.stride;
        self.team.states_mut()[0].forward_one(&part.params[m * n..(m + 1) * n], x, out);
    }

    /// The outputs of all members on a batch `x` (`[batch][n_in]`), laid out
    /// `[k][batch][n_out]`.
    ///
    /// # Panics
    /// If `x.len() != batch · n_in`.
    pub fn forward_batch(&mut self, x: &[f32], batch: usize) -> &[f32] {
        assert_eq!(x.len(), batch * self.n_in, "forward_batch: input size");
        self.dispatch(Task::Forward, x, &[], &[], batch);
        &self.out[..self.k * batch * self.n_out]
    }

    /// One Adam step of every member on the batch `x` (`[batch][n_in]`) with taken
    /// actions `actions` (`[batch]`) and targets `targets` (`[k][batch]`). Returns the
    /// mean over members of each member's mean squared error before the update.
    ///
    /// # Panics
    /// If a slice has the wrong length or an action is `≥ n_out`.
    pub fn train_step(&mut self, x: &[f32], actions: &[u32], targets: &[f32], batch: usize) -> f32 {
        assert!(batch > 0, "train_step: empty batch");
        assert_eq!(x.len(), batch * self.n_in, "train_step: input size");
        assert_eq!(actions.len(), batch, "train_step: actions size");
        assert_eq!(targets.len(), self.k * batch, "train_step: targets size");
        assert!(
            actions.iter().all(|&a| (a as usize) < self.n_out),
            "train_step: action out of range"
        );
        self.step += 1;
        self.last_batch = batch;
        self.dispatch(Task::Train, x, actions, targets, batch);
        let mut sum = 0.0f64;
        for p in 0..self.parts.len() {
            sum += self.part(p).loss.iter().sum::<f64>();
        }
        (sum / (self.k * batch) as f64) as f32
    }

    /// Each member's mean squared error in the last training step, `[k]`.
    pub fn member_losses(&self) -> Vec<f32> {
        let b = self.last_batch.max(1) as f64;
        (0..self.parts.len())
            .flat_map(|p| self.part(p).loss.iter().map(move |&l| (l / b) as f32))
            .collect()
    }

    /// Runs `task` over every member on the team's threads, and waits for all
    /// of them.
    fn dispatch(&mut self, task: Task, x: &[f32], actions: &[u32], targets: &[f32], batch: usize) {
        let t = self.step.max(1) as i32;
        let c = &self.cfg;
        let lr_t = f64::from(c.lr) * (1.0 - f64::from(c.beta2).powi(t)).sqrt()
            / (1.0 - f64::from(c.beta1).powi(t));
        let adam = AdamStep {
            grad_scale: match c.loss {
                Loss::Mean => 2.0 / batch as f32,
                Loss::Sum => 1.0,
            },
            lr_t: lr_t as f32,
            beta1: c.beta1,
            beta2: c.beta2,
            eps: c.eps,
        };
        self.reserve(batch);
        if task == Task::Train {
            self.parts.iter_mut().for_each(Part::ensure_train_buffers);
        }
        let args = StepArgs {
            task,
            x,
            actions,
            targets,
            batch,
            adam,
        };
        self.work.set(&args, &mut self.parts, &mut self.out);
        let work = &self.work;
        self.team
            .run(&|me, scratch: &mut Scratch| run(work, me, scratch));
    }

    fn same_shape(&self, other: &Bank) -> bool {
        self.k == other.k && self.widths() == other.widths()
    }

    /// Copies the weights of `other` (the online network) into `self` (its target
    /// network). Adam state and step count are left alone.
    ///
    /// # Panics
    /// If the two banks do not have the same shape.
    pub fn copy_from(&mut self, other: &Bank) {
        assert!(self.same_shape(other), "copy_from: banks differ in shape");
        let same_split = self.parts.len() == other.parts.len()
            && (0..self.parts.len()).all(|p| self.part(p).k == other.part(p).k);
        if same_split {
            for p in 0..self.parts.len() {
                let src = &other.part(p).params;
                self.part_mut(p).params.copy_from_slice(src);
            }
        } else {
            for l in 0..self.widths().len() - 1 {
                let (w, b) = other.export_layer(Buf::Params, l);
                self.import_layer(Buf::Params, l, &w, &b);
            }
        }
    }

    /// Weights of layer `l` (`[k][in][out]`) and its biases (`[k][out]`).
    pub fn layer(&self, l: usize) -> (Vec<f32>, Vec<f32>) {
        self.export_layer(Buf::Params, l)
    }

    /// Number of layers with weights (hidden layers + output layer).
    pub fn num_layers(&self) -> usize {
        self.cfg.hidden.len() + 1
    }

    /// Copies members of `src` into this bank: for each `(to, from)` of `pairs`,
    /// member `to` takes `src`'s member `from` — weights, biases and both Adam
    /// moments — and the bank takes `src`'s Adam step count; the other members keep
    /// what they have. For a warm start (new tasks for a trained agent): the
    /// sub-tasks an agent already knows keep their networks and optimiser state.
    ///
    /// Members that were not copied have fresh moments but share the step count, so
    /// Adam's bias correction is nearly 1 for them: their first updates are about
    /// 1/√(1−β₂) ≈ 3× larger than a fresh bank's, for the first ~1/(1−β₂) steps.
    ///
    /// # Errors
    /// If the layer widths differ or an index is out of range.
    pub fn graft_members(&mut self, src: &Bank, pairs: &[(usize, usize)]) -> Result<(), BankError> {
        let widths = self.widths();
        if widths != src.widths() {
            return Err(BankError::Config(format!(
                "graft_members: layer widths {:?} and {:?} differ",
                widths,
                src.widths()
            )));
        }
        if let Some(&(to, from)) = pairs.iter().find(|&&(t, f)| t >= self.k || f >= src.k) {
            return Err(BankError::Config(format!(
                "graft_members: member {to} ← {from} is out of range ({} ← {})",
                self.k, src.k
            )));
        }
        for which in [Buf::Params, Buf::AdamM, Buf::AdamV] {
            for l in 0..widths.len() - 1 {
                let n = widths[l] * widths[l + 1];
                let o = widths[l + 1];
                let (mut w, mut b) = self.export_layer(which, l);
                let (sw, sb) = src.export_layer(which, l);
                for &(to, from) in pairs {
                    w[to * n..(to + 1) * n].copy_from_slice(&sw[from * n..(from + 1) * n]);
                    b[to * o..(to + 1) * o].copy_from_slice(&sb[from * o..(from + 1) * o]);
                }
                self.import_layer(which, l, &w, &b);
            }
        }
        self.step = src.step;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
