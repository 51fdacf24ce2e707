//! One step of the bank: the members handed out to the threads, each member's
//! forward pass and hand-written backward pass with Adam fused into it, the
//! greedy forward pass of one member; the element-wise helpers they use.

use super::part::{Layout, Part};
use crate::learn::kernels::{gemm_on, transpose_on, vectorized, Kernel, Vectorized};
use crate::learn::team::Deal;

/// Adds the bias to every row and applies ReLU if asked.
#[inline(always)]
pub(crate) fn bias_act(z: &mut [f32], rows: usize, stride: usize, bias: &[f32], relu: bool) {
    let n = bias.len();
    for r in 0..rows {
        let row = &mut z[r * stride..r * stride + n];
        if relu {
            for (v, b) in row.iter_mut().zip(bias) {
                *v = (*v + b).max(0.0);
            }
        } else {
            for (v, b) in row.iter_mut().zip(bias) {
                *v += b;
            }
        }
    }
}

/// `out[c] = Σ_r z[r·stride + c]`.
#[inline(always)]
pub(crate) fn col_sum(z: &[f32], rows: usize, stride: usize, out: &mut [f32]) {
    out.fill(0.0);
    let n = out.len();
    for r in 0..rows {
        for (o, v) in out.iter_mut().zip(&z[r * stride..r * stride + n]) {
            *o += v;
        }
    }
}

/// `y = b + Σ_i x_i·W[i·stride ..][..y.len()]` (one member's layer on one input).
#[inline]
fn matvec(x: &[f32], w: &[f32], stride: usize, b: &[f32], y: &mut [f32], relu: bool) {
    y.copy_from_slice(b);
    for (i, &xi) in x.iter().enumerate() {
        let row = &w[i * stride..i * stride + y.len()];
        for (yv, wv) in y.iter_mut().zip(row) {
            *yv += xi * wv;
        }
    }
    if relu {
        for v in y.iter_mut() {
            *v = v.max(0.0);
        }
    }
}

/// One Adam update (TensorFlow's form: the bias corrections are folded into
/// `lr_t`, ε is added to √v) of a block of parameters.
#[inline(always)]
pub(crate) fn adam_update(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], s: AdamStep) {
    let (b1, b2) = (s.beta1, s.beta2);
    let (c1, c2) = (1.0 - b1, 1.0 - b2);
    let n = p.len();
    let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
    for i in 0..n {
        let gi = g[i];
        m[i] = b1 * m[i] + c1 * gi;
        v[i] = b2 * v[i] + c2 * gi * gi;
        p[i] -= s.lr_t * m[i] / (v[i].sqrt() + s.eps);
    }
}

/// What one thread works in during a step: one member's activations, deltas and
/// gradient, and the small buffers of the greedy forward pass. Each thread has
/// its own, so the members a thread takes can come from any part.
#[derive(Clone, Debug)]
pub(super) struct Scratch {
    lay: Layout,
    /// Batch size the buffers hold.
    cap: usize,
    /// Activations after hidden layer l, `[batch][w_{l+1}]`, of the member being
    /// worked on (the output layer writes into the bank's outputs).
    acts: Vec<Vec<f32>>,
    /// d loss / d z of hidden layer l, `[batch][w_{l+1}]`, of one member.
    deltas: Vec<Vec<f32>>,
    /// The gradient of the member being trained, one block (`stride` floats):
    /// empty until the thread first trains (a target bank never does).
    grad: Vec<f32>,
    one_a: Vec<f32>,
    one_b: Vec<f32>,
    /// One layer's weights of one member, transposed (`[out][in]`), for the
    /// backward pass of the output layer and of the hidden layers above the first;
    /// sized for the largest of them.
    wt: Vec<f32>,
    /// Its gradient, transposed likewise.
    gwt: Vec<f32>,
}

impl Scratch {
    pub(super) fn new(lay: &Layout, cap: usize) -> Scratch {
        let w = &lay.widths;
        let nl = w.len() - 1;
        let widest = w.iter().copied().max().unwrap_or(0);
        let mut s = Scratch {
            lay: lay.clone(),
            cap: 0,
            acts: vec![Vec::new(); nl - 1],
            deltas: vec![Vec::new(); nl - 1],
            grad: Vec::new(),
            one_a: vec![0.0; widest],
            one_b: vec![0.0; widest],
            wt: vec![0.0; (1..nl).map(|l| w[l] * w[l + 1]).max().unwrap_or(0)],
            gwt: vec![0.0; w[nl - 1] * w[nl]],
        };
        s.reserve(cap);
        s
    }

    /// Sizes the buffers for batches of up to `batch` rows.
    pub(super) fn reserve(&mut self, batch: usize) {
        if batch <= self.cap {
            return;
        }
        for l in 0..self.acts.len() {
            self.acts[l] = vec![0.0; batch * self.lay.widths[l + 1]];
            self.deltas[l] = vec![0.0; batch * self.lay.widths[l + 1]];
        }
        self.cap = batch;
    }

    /// Floats held in the buffers.
    pub(super) fn floats(&self) -> usize {
        let per = |v: &[Vec<f32>]| v.iter().map(Vec::capacity).sum::<usize>();
        per(&self.acts)
            + per(&self.deltas)
            + self.grad.capacity()
            + self.one_a.capacity()
            + self.one_b.capacity()
            + self.wt.capacity()
            + self.gwt.capacity()
    }

    /// Readies the buffers for a step of `work`.
    fn prepare(&mut self, work: &Work) {
        self.reserve(work.batch);
        if work.task == Task::Train && self.grad.is_empty() {
            self.grad = vec![0.0; self.lay.stride];
        }
    }
}

/// One part's arrays as the step's threads address them.
#[derive(Debug)]
struct PartPtrs {
    first: usize,
    params: *mut f32,
    adam_m: *mut f32,
    adam_v: *mut f32,
    loss: *mut f64,
}

/// One step as every thread sees it: the task and its inputs, where each part's
/// arrays and the bank's outputs are, and which members are still to take.
///
/// The members are dealt out by a [`Deal`] whose runs are the parts: thread i
/// starts on part i, then takes what the others have left. A member goes
/// through the same float operations whichever thread takes it, so the results
/// do not depend on who did what.
#[derive(Debug)]
pub(super) struct Work {
    pub(super) task: Task,
    pub(super) batch: usize,
    pub(super) adam: AdamStep,
    pub(super) kernel: Kernel,
    n_out: usize,
    x: (*const f32, usize),
    actions: (*const u32, usize),
    targets: (*const f32, usize),
    out: *mut f32,
    parts: Vec<PartPtrs>,
    /// Part p's members are run p of the deal.
    deal: Deal,
}

// SAFETY: `Work` is a description of one step; the pointers in it address the
// bank's arrays and the caller's inputs, which outlive the step (the bank waits
// for every thread before `dispatch` returns or unwinds), the inputs are only
// read, and each member's blocks, loss and outputs are written by the one thread
// that took the member.
unsafe impl Send for Work {}
// SAFETY: as above; the counters are atomics.
unsafe impl Sync for Work {}

impl Work {
    pub(super) fn new(n_out: usize, kernel: Kernel) -> Work {
        Work {
            task: Task::Forward,
            batch: 0,
            adam: AdamStep {
                grad_scale: 0.0,
                lr_t: 0.0,
                beta1: 0.0,
                beta2: 0.0,
                eps: 0.0,
            },
            kernel,
            n_out,
            x: (std::ptr::null(), 0),
            actions: (std::ptr::null(), 0),
            targets: (std::ptr::null(), 0),
            out: std::ptr::null_mut(),
            parts: Vec::new(),
            deal: Deal::default(),
        }
    }

    /// Describes a step of `task` over `parts`, writing the outputs to `out`
    /// (`[k][batch][n_out]`); every member is left to take. A training step's
    /// parts have their moments.
    pub(super) fn set(&mut self, args: &StepArgs, parts: &mut [Part], out: &mut [f32]) {
        self.task = args.task;
        self.batch = args.batch;
        self.adam = args.adam;
        self.x = (args.x.as_ptr(), args.x.len());
        self.actions = (args.actions.as_ptr(), args.actions.len());
        self.targets = (args.targets.as_ptr(), args.targets.len());
        let k: usize = parts.iter().map(|p| p.k).sum();
        assert!(
            out.len() >= k * args.batch * self.n_out,
            "bank outputs too short"
        );
        self.out = out.as_mut_ptr();
        self.parts.clear();
        for p in parts.iter_mut() {
            self.parts.push(PartPtrs {
                first: p.first,
                params: p.params.as_mut_ptr(),
                adam_m: p.adam_m.as_mut_ptr(),
                adam_v: p.adam_v.as_mut_ptr(),
                loss: p.loss.as_mut_ptr(),
            });
        }
        self.deal.set(parts.iter().map(|p| p.k));
    }
}

/// What a step reads: the task, the batch `x` (`[batch][n_in]`), and for
/// training the taken actions and every member's targets (`[k][batch]`).
pub(super) struct StepArgs<'a> {
    pub(super) task: Task,
    pub(super) x: &'a [f32],
    pub(super) actions: &'a [u32],
    pub(super) targets: &'a [f32],
    pub(super) batch: usize,
    pub(super) adam: AdamStep,
}

/// One training step's constants, the same for every member.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AdamStep {
    /// d loss / d (Q − t) per unit of error: 2/B for the mean, 1 for half the sum.
    pub(crate) grad_scale: f32,
    pub(crate) lr_t: f32,
    pub(crate) beta1: f32,
    pub(crate) beta2: f32,
    pub(crate) eps: f32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Task {
    Forward,
    Train,
}

/// Thread `me`'s share of the step `work`: members until none is left, on the
/// path `work.kernel`, the element-wise loops in its vectors.
pub(super) fn run(work: &Work, me: usize, scr: &mut Scratch) {
    scr.prepare(work);
    vectorized(work.kernel, OnThread { work, me, scr });
}

/// [`members`] as work for [`vectorized`]: one thread's share of the step.
struct OnThread<'a> {
    work: &'a Work,
    me: usize,
    scr: &'a mut Scratch,
}

impl Vectorized for OnThread<'_> {
    type Out = ();
    #[inline(always)]
    fn run(self) {
        members(self.work, self.me, self.scr);
    }
}

/// The members one after the other: each one's forward pass, and for training
/// its backward pass and Adam update, before the next member starts, so that
/// one member's parameters, moments and activations are in cache throughout.
#[inline(always)]
fn members(work: &Work, me: usize, scr: &mut Scratch) {
    let (b, n) = (work.batch, scr.lay.stride);
    let no = b * work.n_out;
    // SAFETY: the caller's inputs outlive the step and are only read in it.
    let (x, actions, targets) = unsafe {
        (
            std::slice::from_raw_parts(work.x.0, work.x.1),
            std::slice::from_raw_parts(work.actions.0, work.actions.1),
            std::slice::from_raw_parts(work.targets.0, work.targets.1),
        )
    };
    while let Some((p, i)) = work.deal.take(me) {
        let part = &work.parts[p];
        let g = part.first + i;
        // SAFETY: member g was taken by this thread alone (`Deal::take`), so its
        // block of parameters, its outputs and its loss are written by no one
        // else during the step; the arrays are that long (`Work::set`).
        let (params, out) = unsafe {
            (
                std::slice::from_raw_parts_mut(part.params.add(i * n), n),
                std::slice::from_raw_parts_mut(work.out.add(g * no), no),
            )
        };
        scr.forward(work.kernel, params, x, b, out);
        if work.task == Task::Train {
            // SAFETY: as above; a training step's parts have their moments.
            let (m, v, loss) = unsafe {
                (
                    std::slice::from_raw_parts_mut(part.adam_m.add(i * n), n),
                    std::slice::from_raw_parts_mut(part.adam_v.add(i * n), n),
                    &mut *part.loss.add(i),
                )
            };
            let t = &targets[g * b..(g + 1) * b];
            *loss = scr.backward(work.kernel, params, m, v, out, x, actions, t, b, work.adam);
        }
    }
}

impl Scratch {
    /// One member's forward pass on the batch `x`: its hidden activations into
    /// the scratch, its outputs into `out` (`[batch][n_out]`).
    #[inline(always)]
    fn forward(&mut self, kernel: Kernel, params: &[f32], x: &[f32], b: usize, out: &mut [f32]) {
        let lay = &self.lay;
        let nl = lay.widths.len() - 1;
        for l in 0..nl {
            let (inw, outw) = (lay.widths[l], lay.widths[l + 1]);
            let relu = l + 1 < nl;
            let (done, rest) = self.acts.split_at_mut(l);
            let a = if l == 0 { x } else { &done[l - 1][..b * inw] };
            let c = if l + 1 == nl {
                &mut out[..b * outw]
            } else {
                &mut rest[0][..b * outw]
            };
            let w = &params[lay.w_off[l]..][..inw * outw];
            gemm_on(kernel, b, inw, outw, a, inw, 1, w, outw, 1, c, outw);
            let bias = &params[lay.b_off[l]..][..outw];
            bias_act(c, b, outw, bias, relu);
        }
    }

    /// One member's gradients (after its [`Scratch::forward`], whose outputs are
    /// `q`), then one Adam update of its whole block of parameters; returns the
    /// sum over the batch of its squared errors.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn backward(
        &mut self,
        kernel: Kernel,
        params: &mut [f32],
        adam_m: &mut [f32],
        adam_v: &mut [f32],
        q: &[f32],
        x: &[f32],
        actions: &[u32],
        targets: &[f32],
        b: usize,
        adam: AdamStep,
    ) -> f64 {
        // The gradient holds one member's block, so its offsets are the layer's own.

        // Output layer: one nonzero error per row (the taken action).
        let loss = self.backward_output(kernel, params, q, actions, targets, b, adam.grad_scale);

        let lay = &self.lay;
        let nl = lay.widths.len() - 1;
        let last = nl - 1;
        let n_in = lay.widths[0];
        // Hidden layers above the first: deltas[l] (already masked) → gradient, deltas[l-1].
        for l in (1..last).rev() {
            let (inw, outw) = (lay.widths[l], lay.widths[l + 1]);
            let (lower, upper) = self.deltas.split_at_mut(l);
            let dz = &upper[0][..b * outw];
            let dprev = &mut lower[l - 1];
            let hprev = &self.acts[l - 1];
            let (w_off, b_off) = (lay.w_off[l], lay.b_off[l]);
            let (gw_all, gb_all) = self.grad.split_at_mut(b_off);
            let gw = &mut gw_all[w_off..][..inw * outw];
            // dW = Hprevᵀ · dZ
            gemm_on(kernel, inw, b, outw, hprev, 1, inw, dz, outw, 1, gw, outw);
            col_sum(dz, b, outw, &mut gb_all[..outw]);
            // dHprev = dZ · Wᵀ (Wᵀ copied out so that its rows are contiguous),
            // then the ReLU mask.
            let w = &params[w_off..][..inw * outw];
            let wt = &mut self.wt[..inw * outw];
            transpose_on(kernel, w, inw, outw, wt);
            let d = &mut dprev[..b * inw];
            gemm_on(kernel, b, outw, inw, dz, outw, 1, wt, inw, 1, d, inw);
            for (dv, hv) in d.iter_mut().zip(&hprev[..b * inw]) {
                *dv = if *hv > 0.0 { *dv } else { 0.0 };
            }
        }

        // First layer: dW₀ = Xᵀ · dZ₀.
        {
            let h0 = lay.widths[1];
            let dz0 = &self.deltas[0][..b * h0];
            let (w_off, b_off) = (lay.w_off[0], lay.b_off[0]);
            let (gw, gb) = self.grad.split_at_mut(b_off);
            gemm_on(
                kernel,
                n_in,
                b,
                h0,
                x,
                1,
                n_in,
                dz0,
                h0,
                1,
                &mut gw[w_off..],
                h0,
            );
            col_sum(dz0, b, h0, &mut gb[..h0]);
        }

        adam_update(params, &self.grad, adam_m, adam_v, adam);
        loss
    }

    /// The output layer's part of [`Scratch::backward`]: its gradient, and the
    /// deltas of the last hidden layer, from one nonzero error per row (the
    /// taken action's); returns the sum over the batch of the squared errors.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn backward_output(
        &mut self,
        kernel: Kernel,
        params: &[f32],
        q: &[f32],
        actions: &[u32],
        targets: &[f32],
        b: usize,
        scale: f32,
    ) -> f64 {
        let lay = &self.lay;
        let last = lay.widths.len() - 2;
        let mut loss = 0.0f64;
        let (hw, aw) = (lay.widths[last], lay.widths[last + 1]);
        let (w_off, b_off) = (lay.w_off[last], lay.b_off[last]);
        let hprev = &self.acts[last - 1];
        let dprev = &mut self.deltas[last - 1];
        // Work on Wᵀ so that the taken action's column is contiguous.
        let w = &params[w_off..][..hw * aw];
        transpose_on(kernel, w, hw, aw, &mut self.wt);
        self.gwt.fill(0.0);
        let gb = &mut self.grad[b_off..][..aw];
        gb.fill(0.0);
        for j in 0..b {
            let a = actions[j] as usize;
            let diff = q[j * aw + a] - targets[j];
            loss += f64::from(diff) * f64::from(diff);
            let g = scale * diff;
            gb[a] += g;
            let h = &hprev[j * hw..][..hw];
            let d = &mut dprev[j * hw..][..hw];
            let wa = &self.wt[a * hw..][..hw];
            let ga = &mut self.gwt[a * hw..][..hw];
            for (((gu, du), &hu), &wu) in ga.iter_mut().zip(d.iter_mut()).zip(h).zip(wa) {
                *gu += hu * g;
                *du = if hu > 0.0 { g * wu } else { 0.0 };
            }
        }
        let gw = &mut self.grad[w_off..][..hw * aw];
        transpose_on(kernel, &self.gwt, aw, hw, gw);
        loss
    }

    /// The action values of the member whose block is `params` for one input.
    pub(super) fn forward_one(&mut self, params: &[f32], x: &[f32], out: &mut [f32]) {
        let lay = &self.lay;
        let nl = lay.widths.len() - 1;
        let h0 = lay.widths[1];
        let (a, bb) = (&mut self.one_a, &mut self.one_b);
        let w0 = &params[lay.w_off[0]..][..lay.widths[0] * h0];
        let b0 = &params[lay.b_off[0]..][..h0];
        matvec(x, w0, h0, b0, &mut a[..h0], true);
        for l in 1..nl {
            let (inw, outw) = (lay.widths[l], lay.widths[l + 1]);
            let w = &params[lay.w_off[l]..][..inw * outw];
            let bias = &params[lay.b_off[l]..][..outw];
            if l + 1 == nl {
                matvec(&a[..inw], w, outw, bias, out, false);
            } else {
                matvec(&a[..inw], w, outw, bias, &mut bb[..outw], true);
                std::mem::swap(a, bb);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A forward step's description over parts of `sizes` members.
    fn work_over(sizes: &[usize]) -> Work {
        let lay = Layout::new(&[2, 3, 2]);
        let mut first = 0;
        let mut parts = Vec::new();
        for &k in sizes {
            parts.push(Part::new(first, k, &lay));
            first += k;
        }
        let mut out = vec![0.0; first * 2];
        let mut work = Work::new(2, Kernel::Portable);
        let adam = AdamStep {
            grad_scale: 1.0,
            lr_t: 0.0,
            beta1: 0.0,
            beta2: 0.0,
            eps: 0.0,
        };
        let args = StepArgs {
            task: Task::Forward,
            x: &[],
            actions: &[],
            targets: &[],
            batch: 1,
            adam,
        };
        work.set(&args, &mut parts, &mut out);
        work
    }
    #[test]
    fn a_thread_takes_its_own_part_from_the_front_then_the_others_from_the_back() {
        let work = work_over(&[3, 2, 4]);
        let order: Vec<_> = std::iter::from_fn(|| work.deal.take(1)).collect();
        let want = [
            (1, 0),
            (1, 1),
            (2, 3),
            (2, 2),
            (2, 1),
            (2, 0),
            (0, 2),
            (0, 1),
            (0, 0),
        ];
        assert_eq!(order, want);
        assert_eq!(work.deal.take(0), None);
    }
}
