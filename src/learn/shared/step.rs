//! One training step of the shared-torso learner, on one thread or two.
//!
//! The step's work is cut into phases, and within a phase into two shares that
//! write different buffers and read none that the other writes:
//!
//! 1. the target network's forward pass on s′ and every member's target
//!    (share 1), beside the online network's forward pass on s (share 0), each
//!    into its own activations;
//! 2. for each layer above the input layer, from the top: the gradient of its
//!    parameters, Aᵀ·dZ and dZ's column sums (share 1), beside the gradient of
//!    its input, dZ·Wᵀ, for the layer below (share 0); the top layer's dZ, the
//!    loss's gradient at the outputs, is computed by share 0 into the top
//!    layer's deltas and, on two threads, by share 1 as well into a copy of
//!    its own (the same floats: a few µs spent to save a meeting);
//! 3. the input layer's gradient and Adam on its parameters (share 0), beside
//!    Adam on the layers above (share 1).
//!
//! On two threads, thread i takes share i of every phase and the threads meet
//! ([`Rendezvous`]) between phases; on one, the caller takes both in turn. Each
//! float is computed by the same operations in the same order either way, so
//! the networks are the same bit for bit whatever the number of threads. Each
//! thread runs its shares in [`vectorized`] (the CPU's vectors, flush-to-zero).

use std::sync::atomic::{AtomicU32, Ordering};

use super::input::Input;
use super::{FirstLayer, SharedDqnQ, Torso};
use crate::learn::bank::step::AdamStep;
use crate::learn::bank::Loss;
use crate::learn::kernels::{vectorized, Kernel, Vectorized};
use crate::learn::net::Net;
use crate::learn::qfun::{Next, Successors};
use crate::learn::replay::Minibatch;
use crate::learn::team::{Rendezvous, Team};

/// A buffer of the step as its threads address it. The step's phases say who
/// uses it: within a phase, one share writes it and no other share reads it, or
/// any shares read it.
#[derive(Clone, Copy, Debug)]
struct Buf {
    ptr: *mut f32,
    len: usize,
}

impl Buf {
    /// `v`'s floats, addressed from here on through this [`Buf`] only.
    fn of(v: &mut Vec<f32>) -> Buf {
        Buf {
            ptr: v.as_mut_ptr(),
            len: v.len(),
        }
    }

    /// # Safety
    /// The floats live as long as `'a`, and no other share writes them in
    /// this phase.
    #[inline(always)]
    unsafe fn read<'a>(self) -> &'a [f32] {
        // SAFETY: as the caller promises.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }

    /// # Safety
    /// The floats live as long as `'a`, and no other share reads or writes
    /// them in this phase.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    unsafe fn write<'a>(self) -> &'a mut [f32] {
        // SAFETY: as the caller promises.
        unsafe { std::slice::from_raw_parts_mut(self.ptr, self.len) }
    }
}

/// One network's activations: the input layer's output, then each upper
/// layer's.
#[derive(Debug)]
struct Acts {
    h: Buf,
    upper: Vec<Buf>,
}

impl Acts {
    fn of(h: &mut Vec<f32>, upper: &mut [Vec<f32>]) -> Acts {
        Acts {
            h: Buf::of(h),
            upper: upper.iter_mut().map(Buf::of).collect(),
        }
    }
}

/// Everything one step reads and writes, and its settings.
struct Step<'a> {
    kernel: Kernel,
    threads: usize,
    b: usize,
    k: usize,
    a: usize,
    gamma: f32,
    loss: Loss,
    first_layer: FirstLayer,
    adam: AdamStep,
    mb: &'a Minibatch,
    successors: &'a Successors,
    target: &'a Torso,
    /// The online network's layers: read by both shares until phase 3, whose
    /// share 0 updates `input` and share 1 `upper`.
    input: *mut Input,
    upper: *mut Net,
    /// The online network's activations, written by share 0 in phase 1.
    acts: Acts,
    /// d loss / d the pre-activation of every upper layer and of the input
    /// layer (`dh`), written by share 0 in phase 2 (the top layer's before
    /// the others).
    deltas: Vec<Buf>,
    dh: Buf,
    /// Share 1's copy of the top layer's deltas (phase 2, on two threads).
    dout: Buf,
    /// Written by share 0 in phase 2: room for a transposed weight matrix.
    wt: Buf,
    /// The upper layers' gradient (share 1, phase 2), the input layer's
    /// (share 0, phase 3).
    grad: Buf,
    g_in: Buf,
    /// The target network's activations and max_a Q̄(s′) (share 1, phase 1).
    t_acts: Acts,
    maxes: Buf,
    /// Every member's target, `[b][K]` (share 1, phase 1).
    targets: Buf,
    meet: &'a Rendezvous,
    /// The step's loss (f32 bits), written by share 0 in phase 2.
    last_loss: AtomicU32,
}

// SAFETY: the pointers address the learner's buffers and layers, borrowed
// mutably for `'a` by `Step::new`; the phases (module docs, and each field's)
// keep one share's writes apart from every other share's reads and writes, and
// the threads meet between phases, so what one share wrote is complete before
// another reads it.
unsafe impl Sync for Step<'_> {}

impl<'a> Step<'a> {
    /// The step on the minibatch `q.buf.mb` (sampled), with `adam` its update,
    /// and the team of threads to run it on.
    fn new(q: &'a mut SharedDqnQ, adam: AdamStep) -> (Step<'a>, &'a mut Team<()>) {
        let SharedDqnQ {
            cfg,
            buf,
            online,
            target,
            successors,
            team,
            meet,
            kernel,
            k,
            n_actions,
            ..
        } = q;
        meet.reset();
        let s = &mut buf.scratch;
        let step = Step {
            kernel: *kernel,
            threads: team.states().len(),
            b: cfg.batch,
            k: *k,
            a: *n_actions,
            gamma: cfg.gamma,
            loss: cfg.loss,
            first_layer: cfg.first_layer,
            adam,
            input: &mut online.input,
            upper: &mut online.upper,
            acts: Acts::of(&mut buf.h, &mut s.acts),
            deltas: s.deltas.iter_mut().map(Buf::of).collect(),
            dh: Buf::of(&mut buf.dh),
            dout: Buf::of(&mut buf.dout),
            wt: Buf::of(&mut s.wt),
            grad: Buf::of(&mut s.grad),
            g_in: Buf::of(&mut buf.g_in),
            t_acts: Acts::of(&mut buf.t_h, &mut buf.t_acts),
            maxes: Buf::of(&mut buf.maxes),
            targets: Buf::of(&mut buf.targets),
            mb: &buf.mb,
            successors,
            target,
            meet,
            last_loss: AtomicU32::new(0),
        };
        (step, team)
    }

    /// The step's loss: the mean over the minibatch and the members of the
    /// squared error.
    fn loss(&self) -> f32 {
        f32::from_bits(self.last_loss.load(Ordering::Acquire))
    }

    /// Thread `me`'s part of the step (every share on one thread), in the
    /// CPU's vectors.
    fn run(&self, me: usize) {
        vectorized(self.kernel, OnThread { step: self, me });
    }

    /// The forward pass of `net` on the rows `x` into `acts`.
    ///
    /// # Safety
    /// This share alone uses `acts` in this phase, and nothing writes `net`.
    #[inline(always)]
    unsafe fn forward(&self, net: (&Input, &Net), x: &[f32], sparse: bool, acts: &Acts) {
        let (kernel, b) = (self.kernel, self.b);
        // SAFETY (each buffer): as the caller promises.
        unsafe {
            net.0.forward(kernel, x, b, sparse, acts.h.write());
            for (l, out) in acts.upper.iter().enumerate() {
                let a = if l == 0 { acts.h } else { acts.upper[l - 1] };
                net.1.layer_forward(kernel, l, b, a.read(), out.write());
            }
        }
    }

    /// Share 1 of phase 1: the target network's forward pass on s′, then every
    /// member's target into `targets`.
    ///
    /// # Safety
    /// As phase 1 says.
    #[inline(always)]
    unsafe fn targets(&self) {
        let (b, k, a) = (self.b, self.k, self.a);
        let t = self.target;
        // SAFETY: share 1 alone uses the target's activations, `maxes` and
        // `targets` in phase 1; the target network is never written.
        let sparse = self.first_layer.sparse(&self.mb.s2);
        let (q2, maxes, targets) = unsafe {
            self.forward((&t.input, &t.upper), &self.mb.s2, sparse, &self.t_acts);
            let out = self.t_acts.upper.last().expect("one layer at least");
            (
                &out.read()[..b * k * a],
                self.maxes.write(),
                self.targets.write(),
            )
        };
        for (m, row) in maxes.iter_mut().zip(q2.chunks_exact(a)) {
            *m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        }
        for j in 0..b {
            let class = self.mb.class[j];
            let maxes = &maxes[j * k..(j + 1) * k];
            for (m, t) in targets[j * k..(j + 1) * k].iter_mut().enumerate() {
                *t = match self.successors.get(m, class) {
                    Next::True => 1.0,
                    Next::False => 0.0,
                    Next::Member(i) => self.gamma * maxes[i],
                };
            }
        }
    }

    /// d loss / d output into `dout` (the error at output `k·A + a_b` for
    /// member k on transition b, every other output none); with `keep`, the
    /// step's loss kept.
    ///
    /// # Safety
    /// In phase 2, before the top layer's shares: this share alone uses `dout`.
    #[inline(always)]
    unsafe fn output_grad(&self, dout: Buf, keep: bool) {
        let (b, k, a) = (self.b, self.k, self.a);
        let top = self.acts.upper.len() - 1;
        // SAFETY: the online outputs and the targets were written in phase 1;
        // this share alone uses `dout` (the caller promises).
        let (q, targets, dout) = unsafe {
            (
                &self.acts.upper[top].read()[..b * k * a],
                self.targets.read(),
                &mut dout.write()[..b * k * a],
            )
        };
        let scale = match self.loss {
            Loss::Mean => 2.0 / (b * k) as f32,
            Loss::Sum => 1.0,
        };
        dout.fill(0.0);
        let mut sum = 0.0f64;
        for j in 0..b {
            let act = self.mb.action[j] as usize;
            for m in 0..k {
                let o = (j * k + m) * a + act;
                let diff = q[o] - targets[j * k + m];
                sum += f64::from(diff) * f64::from(diff);
                dout[o] = scale * diff;
            }
        }
        if keep {
            let loss = (sum / (b * k) as f64) as f32;
            self.last_loss.store(loss.to_bits(), Ordering::Release);
        }
    }

    /// Thread `me`'s shares of the step (both on one thread); `None` if the
    /// other thread panicked.
    #[inline(always)]
    fn shares(&self, me: usize) -> Option<()> {
        let (kernel, b) = (self.kernel, self.b);
        let (zero, one) = (me == 0, me == 1 || self.threads == 1);
        let _guard = self.meet.guard();
        // Decided on this thread, where denormals read as zero as in the rest
        // of the step.
        let sparse = zero && self.first_layer.sparse(&self.mb.s);
        // SAFETY (every block below): each share touches the buffers its
        // phase gives it (the module docs and the fields'), and the threads
        // meet between phases; `Step::new` borrowed everything for the step.
        if one {
            unsafe { self.targets() };
        }
        if zero {
            unsafe {
                let online = (&*self.input, &*self.upper);
                self.forward(online, &self.mb.s, sparse, &self.acts);
            }
        }
        self.meet.wait()?;
        let upper = unsafe { &*self.upper };
        let top = upper.widths.len() - 2;
        let two = self.threads > 1;
        if zero {
            unsafe { self.output_grad(self.deltas[top], true) };
        }
        if me == 1 && two {
            unsafe { self.output_grad(self.dout, false) };
        }
        for l in (0..=top).rev() {
            let a_prev = if l == 0 {
                self.acts.h
            } else {
                self.acts.upper[l - 1]
            };
            let dz = self.deltas[l];
            if one {
                let dz = if l == top && two { self.dout } else { dz };
                unsafe {
                    let (a_prev, dz) = (a_prev.read(), dz.read());
                    upper.layer_grad(kernel, l, b, a_prev, dz, self.grad.write());
                }
            }
            if zero {
                let dx = if l == 0 { self.dh } else { self.deltas[l - 1] };
                unsafe {
                    let (wt, dz) = (self.wt.write(), dz.read());
                    upper.layer_dx(kernel, l, b, dz, wt, dx.write(), Some(a_prev.read()));
                }
            }
            self.meet.wait()?;
        }
        if zero {
            unsafe {
                let input = &mut *self.input;
                let g_in = self.g_in.write();
                input.backward(kernel, &self.mb.s, b, sparse, self.dh.read(), g_in);
                input.adam(g_in, self.adam);
            }
        }
        if one {
            unsafe {
                let upper = &mut *self.upper;
                upper.adam(self.grad.read(), self.adam);
            }
        }
        Some(())
    }
}

impl SharedDqnQ {
    /// One training step on the minibatch in `self.buf.mb`.
    pub(super) fn train_on_batch(&mut self) {
        self.adam_steps += 1;
        let t = self.adam_steps.min(i32::MAX as u64) as i32;
        let c = &self.cfg;
        let lr_t = f64::from(c.lr) * (1.0 - f64::from(c.beta2).powi(t)).sqrt()
            / (1.0 - f64::from(c.beta1).powi(t));
        let adam = AdamStep {
            grad_scale: 1.0,
            lr_t: lr_t as f32,
            beta1: c.beta1,
            beta2: c.beta2,
            eps: c.eps,
        };
        let (step, team) = Step::new(self, adam);
        team.run(&|me, _: &mut ()| step.run(me));
        self.last_loss = step.loss();
        self.q_valid = false;
    }
}

/// A thread's part of the step as work for [`vectorized`].
struct OnThread<'s, 'a> {
    step: &'s Step<'a>,
    me: usize,
}

impl Vectorized for OnThread<'_, '_> {
    type Out = ();
    #[inline(always)]
    fn run(self) {
        // A panic in the other thread: this one leaves the step, the caller
        // gets that panic.
        let _ = self.step.shares(self.me);
    }
}
