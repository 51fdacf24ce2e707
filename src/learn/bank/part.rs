//! A part: a contiguous range of members with their layers and buffers
//! (parameters, both Adam moments, one member's gradient, scratch activations),
//! the flat layout of those buffers, and copying a layer in and out of it.
//!
//! The buffers are member-major: member m's parameters are one contiguous block
//! `m·stride..(m+1)·stride` holding, layer by layer, the weights `[in][out]` and
//! then the bias `[out]`; its Adam moments sit at the same offsets of their
//! arrays. A step works through the members one at a time, so what one member
//! touches (its three blocks, the gradient and one member's activations) stays
//! in the core's own caches, however many members the bank has; the gradient is
//! consumed by the member's Adam update before the next member starts, so the
//! part holds one, not one per member.

use crate::learn::kernels::Kernel;
use crate::learn::pages::Floats;

/// Which per-parameter array to read or write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Buf {
    Params,
    AdamM,
    AdamV,
}

/// A contiguous range of members with everything they need for a step.
#[derive(Clone, Debug)]
pub(super) struct Part {
    /// Global index of the first member.
    pub(super) first: usize,
    /// Number of members.
    pub(super) k: usize,
    /// `[n_in, h₀, …, n_out]`.
    pub(super) widths: Vec<usize>,
    /// Offset of layer l's weights within a member's block.
    pub(super) w_off: Vec<usize>,
    /// Offset of layer l's bias within a member's block.
    pub(super) b_off: Vec<usize>,
    /// Floats per member: its block's length.
    pub(super) stride: usize,
    pub(super) params: Floats,
    /// The gradient of the member being trained, one block (`stride` floats), and
    /// the Adam moments, as long as `params`: empty until the part first trains (a
    /// target bank never does).
    pub(super) grad: Vec<f32>,
    pub(super) adam_m: Floats,
    pub(super) adam_v: Floats,
    /// Batch size the scratch holds.
    pub(super) cap: usize,
    /// Activations after layer l: `[batch][w_{l+1}]` of the member being worked
    /// on for the hidden layers, and `[k][batch][n_out]` of every member for the
    /// output layer (what a forward pass returns).
    pub(super) acts: Vec<Vec<f32>>,
    /// d loss / d z of hidden layer l, `[batch][w_{l+1}]`, of one member.
    pub(super) deltas: Vec<Vec<f32>>,
    /// Per member: sum over the batch of squared errors in the last training step.
    pub(super) loss: Vec<f64>,
    pub(super) one_a: Vec<f32>,
    pub(super) one_b: Vec<f32>,
    /// One layer's weights of one member, transposed (`[out][in]`), for the
    /// backward pass of the output layer and of the hidden layers above the first;
    /// sized for the largest of them.
    pub(super) wt: Vec<f32>,
    /// Its gradient, transposed likewise.
    pub(super) gwt: Vec<f32>,
    /// The path the step runs on ([`Kernel::chosen`] unless a test sets another).
    pub(super) kernel: Kernel,
}

impl Part {
    pub(super) fn new(first: usize, k: usize, widths: &[usize], cap: usize) -> Part {
        let nl = widths.len() - 1;
        let mut w_off = Vec::with_capacity(nl);
        let mut b_off = Vec::with_capacity(nl);
        let mut n = 0;
        for l in 0..nl {
            w_off.push(n);
            n += widths[l] * widths[l + 1];
            b_off.push(n);
            n += widths[l + 1];
        }
        let widest = widths.iter().copied().max().unwrap_or(0);
        let mut part = Part {
            first,
            k,
            widths: widths.to_vec(),
            w_off,
            b_off,
            stride: n,
            params: Floats::zeros(k * n),
            grad: Vec::new(),
            adam_m: Floats::default(),
            adam_v: Floats::default(),
            cap: 0,
            acts: vec![Vec::new(); nl],
            deltas: vec![Vec::new(); nl - 1],
            loss: vec![0.0; k],
            one_a: vec![0.0; widest],
            one_b: vec![0.0; widest],
            wt: vec![
                0.0;
                (1..nl)
                    .map(|l| widths[l] * widths[l + 1])
                    .max()
                    .unwrap_or(0)
            ],
            gwt: vec![0.0; widths[nl - 1] * widths[nl]],
            kernel: Kernel::chosen(),
        };
        part.reserve(cap);
        part
    }

    /// Sizes the scratch for batches of up to `batch` rows.
    pub(super) fn reserve(&mut self, batch: usize) {
        if batch <= self.cap {
            return;
        }
        let nl = self.widths.len() - 1;
        for l in 0..nl - 1 {
            self.acts[l] = vec![0.0; batch * self.widths[l + 1]];
            self.deltas[l] = vec![0.0; batch * self.widths[l + 1]];
        }
        self.acts[nl - 1] = vec![0.0; batch * self.k * self.widths[nl]];
        self.cap = batch;
    }

    /// Allocates the gradient and Adam moments (zero) if they are not yet.
    pub(super) fn ensure_train_buffers(&mut self) {
        if self.grad.is_empty() {
            let n = self.params.len();
            self.grad = vec![0.0; self.stride];
            self.adam_m = Floats::zeros(n);
            self.adam_v = Floats::zeros(n);
        }
    }

    /// Floats held in this part's buffers.
    pub(super) fn floats(&self) -> usize {
        let per = |v: &[Vec<f32>]| v.iter().map(Vec::capacity).sum::<usize>();
        self.params.len()
            + self.grad.capacity()
            + self.adam_m.len()
            + self.adam_v.len()
            + per(&self.acts)
            + per(&self.deltas)
            + self.one_a.capacity()
            + self.one_b.capacity()
            + self.wt.capacity()
            + self.gwt.capacity()
    }

    /// The array `which`; empty for the moments of a part that has not trained.
    pub(super) fn buf(&self, which: Buf) -> &[f32] {
        match which {
            Buf::Params => &self.params,
            Buf::AdamM => &self.adam_m,
            Buf::AdamV => &self.adam_v,
        }
    }

    fn buf_mut(&mut self, which: Buf) -> &mut [f32] {
        if which != Buf::Params {
            self.ensure_train_buffers();
        }
        match which {
            Buf::Params => &mut self.params,
            Buf::AdamM => &mut self.adam_m,
            Buf::AdamV => &mut self.adam_v,
        }
    }

    /// Index in the flat arrays of weight (i, c) of local member m in layer l.
    #[inline]
    pub(super) fn w_index(&self, l: usize, m: usize, i: usize, c: usize) -> usize {
        m * self.stride + self.w_off[l] + i * self.widths[l + 1] + c
    }

    /// Copies layer l of `which` into `w` (`[k][in][out]`) and `b` (`[k][out]`);
    /// zeros for an array not yet allocated.
    pub(super) fn export(&self, which: Buf, l: usize, w: &mut [f32], b: &mut [f32]) {
        let (inw, outw) = (self.widths[l], self.widths[l + 1]);
        let src = self.buf(which);
        if src.is_empty() {
            w[..self.k * inw * outw].fill(0.0);
            b[..self.k * outw].fill(0.0);
            return;
        }
        for m in 0..self.k {
            let s = self.w_index(l, m, 0, 0);
            w[m * inw * outw..][..inw * outw].copy_from_slice(&src[s..s + inw * outw]);
            let s = m * self.stride + self.b_off[l];
            b[m * outw..][..outw].copy_from_slice(&src[s..s + outw]);
        }
    }

    /// The inverse of [`Part::export`].
    pub(super) fn import(&mut self, which: Buf, l: usize, w: &[f32], b: &[f32]) {
        let (inw, outw) = (self.widths[l], self.widths[l + 1]);
        for m in 0..self.k {
            let d = self.w_index(l, m, 0, 0);
            self.buf_mut(which)[d..d + inw * outw]
                .copy_from_slice(&w[m * inw * outw..][..inw * outw]);
            let d = m * self.stride + self.b_off[l];
            self.buf_mut(which)[d..d + outw].copy_from_slice(&b[m * outw..][..outw]);
        }
    }
}
