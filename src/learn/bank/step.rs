//! One step of a part: the forward pass, the hand-written backward pass with Adam
//! fused into it, and the greedy forward pass of one member; the element-wise
//! helpers they use and the flush-to-zero guard around a step.

use super::part::Part;
use crate::learn::kernels::{gemm_on, transpose_on, Kernel};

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

/// Sets the x86 flush-to-zero and denormals-are-zero modes for the current
/// thread while alive, and restores the previous mode when dropped.
pub(crate) struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

impl FlushDenormals {
    #[inline]
    pub(crate) fn new() -> FlushDenormals {
        #[cfg(target_arch = "x86_64")]
        {
            #[allow(deprecated)]
            // SAFETY: reading and writing MXCSR only changes this thread's
            // floating-point modes; FTZ (bit 15) and DAZ (bit 6) are defined bits.
            unsafe {
                let saved = std::arch::x86_64::_mm_getcsr();
                std::arch::x86_64::_mm_setcsr(saved | 0x8040);
                FlushDenormals { saved }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        FlushDenormals {}
    }
}

impl Drop for FlushDenormals {
    #[inline]
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        #[allow(deprecated)]
        // SAFETY: restores the mode read in `new`.
        unsafe {
            std::arch::x86_64::_mm_setcsr(self.saved);
        }
    }
}

/// What a part's step reads: the task, the batch `x` (`[batch][n_in]`), and for
/// training the taken actions and this part's targets (`[k][batch]`).
pub(super) struct StepArgs<'a> {
    pub(super) task: Task,
    pub(super) x: &'a [f32],
    pub(super) actions: &'a [u32],
    pub(super) targets: &'a [f32],
    pub(super) batch: usize,
    pub(super) adam: AdamStep,
}

/// One training step's constants, the same for every part.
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

impl Part {
    /// Runs one task on this part, on the path `self.kernel`.
    pub(super) fn run(&mut self, s: &StepArgs) {
        let _ftz = FlushDenormals::new();
        self.reserve(s.batch);
        if s.task == Task::Train {
            self.ensure_train_buffers();
        }
        #[cfg(target_arch = "x86_64")]
        match self.kernel {
            Kernel::Avx512 if Kernel::Avx512.available() => {
                // SAFETY: the CPU has AVX-512F (checked just above).
                unsafe { self.run_avx512(s) };
                return;
            }
            Kernel::Avx2 if Kernel::Avx2.available() => {
                // SAFETY: the CPU has AVX2 and FMA (checked just above).
                unsafe { self.run_avx2(s) };
                return;
            }
            _ => {}
        }
        self.step(s);
    }

    /// [`Part::step`] compiled for AVX-512, so that its element-wise loops (Adam,
    /// biases, masks, the output layer) are vectorised 16 lanes wide. The same
    /// float operations run in the same order as in the portable copy (the
    /// compiler does not fuse a multiply and an add that the source writes apart).
    ///
    /// # Safety
    /// The CPU has AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn run_avx512(&mut self, s: &StepArgs) {
        self.step(s);
    }

    /// [`Part::step`] compiled for AVX2 and FMA: its element-wise loops 8 lanes
    /// wide, the same float operations in the same order as in the portable copy.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&mut self, s: &StepArgs) {
        self.step(s);
    }

    /// The members one after the other: each one's forward pass, and for training
    /// its backward pass and Adam update, before the next member starts, so that
    /// one member's parameters, moments and activations are in cache throughout.
    /// Every member's floats go through the same operations in the same order as
    /// when the layers ran over all members in turn.
    #[inline(always)]
    fn step(&mut self, s: &StepArgs) {
        for m in 0..self.k {
            self.forward(m, s.x, s.batch);
            if s.task == Task::Train {
                let t = &s.targets[m * s.batch..(m + 1) * s.batch];
                self.backward(m, s.x, s.actions, t, s.batch, s.adam);
            }
        }
    }

    /// Member m's forward pass on the batch `x`: its hidden activations into the
    /// per-member scratch, its outputs into `acts[last][m]`.
    #[inline(always)]
    fn forward(&mut self, m: usize, x: &[f32], b: usize) {
        let nl = self.widths.len() - 1;
        let base = m * self.stride;
        let kernel = self.kernel;
        for l in 0..nl {
            let (inw, outw) = (self.widths[l], self.widths[l + 1]);
            let relu = l + 1 < nl;
            let (done, rest) = self.acts.split_at_mut(l);
            let a = if l == 0 { x } else { &done[l - 1][..b * inw] };
            let c = if l + 1 == nl {
                &mut rest[0][m * b * outw..(m + 1) * b * outw]
            } else {
                &mut rest[0][..b * outw]
            };
            let w = &self.params[base + self.w_off[l]..][..inw * outw];
            gemm_on(kernel, b, inw, outw, a, inw, 1, w, outw, 1, c, outw);
            let bias = &self.params[base + self.b_off[l]..][..outw];
            bias_act(c, b, outw, bias, relu);
        }
    }

    /// Member m's gradients (after its [`Part::forward`]), then one Adam update of
    /// its whole block of parameters.
    #[inline(always)]
    fn backward(
        &mut self,
        m: usize,
        x: &[f32],
        actions: &[u32],
        targets: &[f32],
        b: usize,
        adam: AdamStep,
    ) {
        let nl = self.widths.len() - 1;
        let last = nl - 1;
        let n_in = self.widths[0];
        let base = m * self.stride;
        let scale = adam.grad_scale;
        let kernel = self.kernel;
        // Parameter offsets in the bank (`base + …`); the gradient holds one
        // member's block, so its offsets are the layer's own.

        // Output layer: one nonzero error per row (the taken action).
        {
            let (hw, aw) = (self.widths[last], self.widths[last + 1]);
            let (w_off, b_off) = (self.w_off[last], self.b_off[last]);
            let q = &self.acts[last][m * b * aw..(m + 1) * b * aw];
            let hprev = &self.acts[last - 1];
            let dprev = &mut self.deltas[last - 1];
            // Work on Wᵀ so that the taken action's column is contiguous.
            let w = &self.params[base + w_off..][..hw * aw];
            transpose_on(kernel, w, hw, aw, &mut self.wt);
            self.gwt.fill(0.0);
            let gb = &mut self.grad[b_off..][..aw];
            gb.fill(0.0);
            let mut loss = 0.0f64;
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
            self.loss[m] = loss;
        }

        // Hidden layers above the first: deltas[l] (already masked) → gradient, deltas[l-1].
        for l in (1..last).rev() {
            let (inw, outw) = (self.widths[l], self.widths[l + 1]);
            let (lower, upper) = self.deltas.split_at_mut(l);
            let dz = &upper[0][..b * outw];
            let dprev = &mut lower[l - 1];
            let hprev = &self.acts[l - 1];
            let (w_off, b_off) = (self.w_off[l], self.b_off[l]);
            let (gw_all, gb_all) = self.grad.split_at_mut(b_off);
            let gw = &mut gw_all[w_off..][..inw * outw];
            // dW = Hprevᵀ · dZ
            gemm_on(kernel, inw, b, outw, hprev, 1, inw, dz, outw, 1, gw, outw);
            col_sum(dz, b, outw, &mut gb_all[..outw]);
            // dHprev = dZ · Wᵀ (Wᵀ copied out so that its rows are contiguous),
            // then the ReLU mask.
            let w = &self.params[base + w_off..][..inw * outw];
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
            let h0 = self.widths[1];
            let dz0 = &self.deltas[0][..b * h0];
            let (w_off, b_off) = (self.w_off[0], self.b_off[0]);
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

        let r = base..base + self.stride;
        adam_update(
            &mut self.params[r.clone()],
            &self.grad,
            &mut self.adam_m[r.clone()],
            &mut self.adam_v[r],
            adam,
        );
    }

    pub(super) fn forward_one(&mut self, m: usize, x: &[f32], out: &mut [f32]) {
        let nl = self.widths.len() - 1;
        let h0 = self.widths[1];
        let base = m * self.stride;
        let mut a = std::mem::take(&mut self.one_a);
        let mut bb = std::mem::take(&mut self.one_b);
        let w0 = &self.params[base + self.w_off[0]..][..self.widths[0] * h0];
        let b0 = &self.params[base + self.b_off[0]..][..h0];
        matvec(x, w0, h0, b0, &mut a[..h0], true);
        for l in 1..nl {
            let (inw, outw) = (self.widths[l], self.widths[l + 1]);
            let w = &self.params[base + self.w_off[l]..][..inw * outw];
            let bias = &self.params[base + self.b_off[l]..][..outw];
            if l + 1 == nl {
                matvec(&a[..inw], w, outw, bias, out, false);
            } else {
                matvec(&a[..inw], w, outw, bias, &mut bb[..outw], true);
                std::mem::swap(&mut a, &mut bb);
            }
        }
        self.one_a = a;
        self.one_b = bb;
    }
}
