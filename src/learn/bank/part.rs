//! A part: a contiguous range of members with their parameters, both Adam
//! moments and losses, the flat layout of a member's block, and copying a layer
//! in and out of a part.
//!
//! The buffers are member-major: member m's parameters are one contiguous block
//! `m·stride..(m+1)·stride` holding, layer by layer, the weights `[in][out]` and
//! then the bias `[out]`; its Adam moments sit at the same offsets of their
//! arrays. A step works through the members one at a time, so what one member
//! touches (its three blocks, and the thread's scratch: one member's
//! activations and gradient) stays in the core's own caches, however many
//! members the bank has.

use crate::learn::pages::Floats;

/// Which per-parameter array to read or write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Buf {
    Params,
    AdamM,
    AdamV,
}

/// The flat layout of one member's block: `[n_in, h₀, …, n_out]`, where each
/// layer's weights and bias start, and the block's length.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct Layout {
    pub(super) widths: Vec<usize>,
    /// Offset of layer l's weights within a member's block.
    pub(super) w_off: Vec<usize>,
    /// Offset of layer l's bias within a member's block.
    pub(super) b_off: Vec<usize>,
    /// Floats per member: its block's length.
    pub(super) stride: usize,
}

impl Layout {
    pub(super) fn new(widths: &[usize]) -> Layout {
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
        Layout {
            widths: widths.to_vec(),
            w_off,
            b_off,
            stride: n,
        }
    }
}

/// A contiguous range of members: their parameters, Adam moments and losses.
/// (What a step works in besides them, its scratch, belongs to the thread.)
#[derive(Clone, Debug)]
pub(super) struct Part {
    /// Global index of the first member.
    pub(super) first: usize,
    /// Number of members.
    pub(super) k: usize,
    pub(super) lay: Layout,
    pub(super) params: Floats,
    /// The Adam moments, as long as `params`: empty until the part first trains
    /// (a target bank never does).
    pub(super) adam_m: Floats,
    pub(super) adam_v: Floats,
    /// Per member: sum over the batch of squared errors in the last training step.
    pub(super) loss: Vec<f64>,
}

impl Part {
    pub(super) fn new(first: usize, k: usize, lay: &Layout) -> Part {
        Part {
            first,
            k,
            lay: lay.clone(),
            params: Floats::zeros(k * lay.stride),
            adam_m: Floats::default(),
            adam_v: Floats::default(),
            loss: vec![0.0; k],
        }
    }

    /// Allocates the Adam moments (zero) if they are not yet.
    pub(super) fn ensure_train_buffers(&mut self) {
        if self.adam_m.is_empty() {
            let n = self.params.len();
            self.adam_m = Floats::zeros(n);
            self.adam_v = Floats::zeros(n);
        }
    }

    /// Floats held in this part's buffers.
    pub(super) fn floats(&self) -> usize {
        self.params.len() + self.adam_m.len() + self.adam_v.len()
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
        m * self.lay.stride + self.lay.w_off[l] + i * self.lay.widths[l + 1] + c
    }

    /// Copies layer l of `which` into `w` (`[k][in][out]`) and `b` (`[k][out]`);
    /// zeros for an array not yet allocated.
    pub(super) fn export(&self, which: Buf, l: usize, w: &mut [f32], b: &mut [f32]) {
        let (inw, outw) = (self.lay.widths[l], self.lay.widths[l + 1]);
        let src = self.buf(which);
        if src.is_empty() {
            w[..self.k * inw * outw].fill(0.0);
            b[..self.k * outw].fill(0.0);
            return;
        }
        for m in 0..self.k {
            let s = self.w_index(l, m, 0, 0);
            w[m * inw * outw..][..inw * outw].copy_from_slice(&src[s..s + inw * outw]);
            let s = m * self.lay.stride + self.lay.b_off[l];
            b[m * outw..][..outw].copy_from_slice(&src[s..s + outw]);
        }
    }

    /// The inverse of [`Part::export`].
    pub(super) fn import(&mut self, which: Buf, l: usize, w: &[f32], b: &[f32]) {
        let (inw, outw) = (self.lay.widths[l], self.lay.widths[l + 1]);
        for m in 0..self.k {
            let d = self.w_index(l, m, 0, 0);
            self.buf_mut(which)[d..d + inw * outw]
                .copy_from_slice(&w[m * inw * outw..][..inw * outw]);
            let d = m * self.lay.stride + self.lay.b_off[l];
            self.buf_mut(which)[d..d + outw].copy_from_slice(&b[m * outw..][..outw]);
        }
    }
}
