//! A multi-layer perceptron with a hand-written backward pass that also gives
//! the gradient of the input: a SAC member's actor and critics (the actor's loss
//! reads the critics' gradient with respect to the action), and the layers above
//! the input layer of the shared-torso DQN ([`crate::learn::shared`]).
//!
//! Its parameters are one block of [`Net::stride`] floats (layer by layer, the
//! weights `[in][out]`, then the bias `[out]`), as a DQN bank member's are, and
//! its Adam moments lie at the same offsets of theirs. The products are the
//! bank's ([`crate::learn::kernels`]), and a network's forward pass, backward
//! pass and update run one after the other on one thread's [`NetScratch`], so
//! what it touches stays in cache.
// Loops over an index that walks several parallel arrays at once read more
// plainly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::learn::bank::step::{adam_update, bias_act, col_sum, AdamStep};
use crate::learn::kernels::{gemm_on, transpose_on, Kernel};

/// An MLP `widths[0] → … → widths[last]`, ReLU between layers, linear output.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Net {
    pub(crate) widths: Vec<usize>,
    /// The number of parameters.
    pub(crate) stride: usize,
    w_off: Vec<usize>,
    b_off: Vec<usize>,
    pub(crate) params: Vec<f32>,
    /// Adam's moments (empty for a target copy, which never trains).
    pub(crate) adam_m: Vec<f32>,
    pub(crate) adam_v: Vec<f32>,
}

/// One member's activations, deltas and gradient, for a batch of up to `batch`.
#[derive(Clone, Debug, Default)]
pub(crate) struct NetScratch {
    /// `acts[l]`: the output of layer l, `[b][widths[l + 1]]` (after ReLU for a
    /// hidden layer).
    pub(crate) acts: Vec<Vec<f32>>,
    pub(crate) deltas: Vec<Vec<f32>>,
    /// One member's gradient, laid out as its parameter block.
    pub(crate) grad: Vec<f32>,
    /// Room for one layer's weights transposed.
    pub(crate) wt: Vec<f32>,
}

impl NetScratch {
    pub(crate) fn new(net: &Net, batch: usize) -> NetScratch {
        let w = &net.widths;
        let widest = w.iter().copied().max().unwrap_or(0);
        NetScratch {
            acts: w[1..].iter().map(|&n| vec![0.0; batch * n]).collect(),
            deltas: w[1..].iter().map(|&n| vec![0.0; batch * n]).collect(),
            grad: vec![0.0; net.stride],
            wt: vec![0.0; widest * widest],
        }
    }

    /// The output of the last forward pass, `[b][n_out]`.
    pub(crate) fn out(&self) -> &[f32] {
        self.acts.last().expect("one layer at least")
    }
}

impl Net {
    /// A network of `widths`, each weight and bias uniform on ±1/√fan_in
    /// (PyTorch's default for a linear layer, which SB3's and CleanRL's SAC keep),
    /// drawn from `rng`.
    pub(crate) fn new(widths: &[usize], rng: &mut ChaCha8Rng, train: bool) -> Net {
        let (mut w_off, mut b_off) = (Vec::new(), Vec::new());
        let mut at = 0;
        for l in 0..widths.len() - 1 {
            w_off.push(at);
            at += widths[l] * widths[l + 1];
            b_off.push(at);
            at += widths[l + 1];
        }
        let stride = at;
        let mut params = vec![0.0; stride];
        for l in 0..widths.len() - 1 {
            let limit = 1.0 / (widths[l] as f32).sqrt();
            let end = b_off[l] + widths[l + 1];
            for v in &mut params[w_off[l]..end] {
                *v = rng.random_range(-limit..limit);
            }
        }
        let moments = if train { stride } else { 0 };
        Net {
            widths: widths.to_vec(),
            stride,
            w_off,
            b_off,
            params,
            adam_m: vec![0.0; moments],
            adam_v: vec![0.0; moments],
        }
    }

    /// A copy of the parameters only (a target network).
    pub(crate) fn target_copy(&self) -> Net {
        Net {
            adam_m: Vec::new(),
            adam_v: Vec::new(),
            ..self.clone()
        }
    }

    pub(crate) fn n_in(&self) -> usize {
        self.widths[0]
    }

    pub(crate) fn n_out(&self) -> usize {
        *self.widths.last().expect("one layer at least")
    }

    /// The forward pass on `x` (`[b][n_in]`) into `s.acts`.
    #[inline(always)]
    pub(crate) fn forward(&self, kernel: Kernel, x: &[f32], b: usize, s: &mut NetScratch) {
        let nl = self.widths.len() - 1;
        for l in 0..nl {
            let (done, rest) = s.acts.split_at_mut(l);
            let a = if l == 0 { x } else { &done[l - 1][..] };
            self.layer_forward(kernel, l, b, a, &mut rest[0]);
        }
    }

    /// Layer l's forward pass on `a` (`[b][widths[l]]`) into `c`
    /// (`[b][widths[l + 1]]`), ReLU unless it is the last layer.
    #[inline(always)]
    pub(crate) fn layer_forward(
        &self,
        kernel: Kernel,
        l: usize,
        b: usize,
        a: &[f32],
        c: &mut [f32],
    ) {
        let nl = self.widths.len() - 1;
        let p = &self.params;
        let (inw, outw) = (self.widths[l], self.widths[l + 1]);
        let c = &mut c[..b * outw];
        let w = &p[self.w_off[l]..][..inw * outw];
        gemm_on(
            kernel,
            b,
            inw,
            outw,
            &a[..b * inw],
            inw,
            1,
            w,
            outw,
            1,
            c,
            outw,
        );
        bias_act(c, b, outw, &p[self.b_off[l]..][..outw], l + 1 < nl);
    }

    /// The backward pass after a [`Net::forward`] on `x`: `dout` is
    /// d loss / d output (`[b][n_out]`). With `grads`, the parameters' gradient
    /// goes to `s.grad`; with `dx`, the input's (`[b][n_in]`).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn backward(
        &self,
        kernel: Kernel,
        x: &[f32],
        b: usize,
        dout: &[f32],
        s: &mut NetScratch,
        grads: bool,
        mut dx: Option<&mut [f32]>,
    ) {
        let nl = self.widths.len() - 1;
        let last = nl - 1;
        s.deltas[last][..b * self.n_out()].copy_from_slice(&dout[..b * self.n_out()]);
        for l in (0..nl).rev() {
            let (lower, upper) = s.deltas.split_at_mut(l);
            let dz = &upper[0][..];
            let a_prev = if l == 0 { x } else { &s.acts[l - 1][..] };
            if grads {
                self.layer_grad(kernel, l, b, a_prev, dz, &mut s.grad);
            }
            let (target, relu_of): (&mut [f32], _) = if l > 0 {
                (&mut lower[l - 1], Some(a_prev))
            } else if let Some(d) = dx.as_deref_mut() {
                (d, None)
            } else {
                break;
            };
            self.layer_dx(kernel, l, b, dz, &mut s.wt, target, relu_of);
        }
    }

    /// Layer l's part of the parameters' gradient `grad` (laid out as the
    /// parameter block), from its input `a_prev` (`[b][widths[l]]`) and
    /// `dz` = d loss / d its output before ReLU (`[b][widths[l + 1]]`):
    /// dW = A_prevᵀ · dZ and the bias's, dZ's column sums.
    #[inline(always)]
    pub(crate) fn layer_grad(
        &self,
        kernel: Kernel,
        l: usize,
        b: usize,
        a_prev: &[f32],
        dz: &[f32],
        grad: &mut [f32],
    ) {
        let (inw, outw) = (self.widths[l], self.widths[l + 1]);
        let (a_prev, dz) = (&a_prev[..b * inw], &dz[..b * outw]);
        let (gw_all, gb_all) = grad.split_at_mut(self.b_off[l]);
        let gw = &mut gw_all[self.w_off[l]..][..inw * outw];
        gemm_on(kernel, inw, b, outw, a_prev, 1, inw, dz, outw, 1, gw, outw);
        col_sum(dz, b, outw, &mut gb_all[..outw]);
    }

    /// d loss / d layer l's input, dZ · Wᵀ, into `dx` (`[b][widths[l]]`), from
    /// `dz` as for [`Net::layer_grad`], Wᵀ copied into `wt` (so that its rows
    /// are contiguous); with `relu_of`, the layer's input (the output of a ReLU),
    /// zero where that is, so that `dx` is d loss / d the ReLU's input.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn layer_dx(
        &self,
        kernel: Kernel,
        l: usize,
        b: usize,
        dz: &[f32],
        wt: &mut [f32],
        dx: &mut [f32],
        relu_of: Option<&[f32]>,
    ) {
        let (inw, outw) = (self.widths[l], self.widths[l + 1]);
        let (dz, dx) = (&dz[..b * outw], &mut dx[..b * inw]);
        let w = &self.params[self.w_off[l]..][..inw * outw];
        let wt = &mut wt[..inw * outw];
        transpose_on(kernel, w, inw, outw, wt);
        gemm_on(kernel, b, outw, inw, dz, outw, 1, wt, inw, 1, dx, inw);
        if let Some(a) = relu_of {
            // A select, not a conditional store, so that it vectorises.
            for (dv, hv) in dx.iter_mut().zip(a) {
                *dv = if *hv <= 0.0 { 0.0 } else { *dv };
            }
        }
    }

    /// One Adam update from `grad` (the gradient of the parameter block).
    #[inline(always)]
    pub(crate) fn adam(&mut self, grad: &[f32], step: AdamStep) {
        adam_update(
            &mut self.params,
            grad,
            &mut self.adam_m,
            &mut self.adam_v,
            step,
        );
    }

    /// Polyak averaging of this target copy towards `online`:
    /// θ̄ ← (1 − τ) θ̄ + τ θ.
    #[inline(always)]
    pub(crate) fn polyak(&mut self, online: &Net, tau: f32) {
        for (t, &o) in self.params.iter_mut().zip(&online.params) {
            *t = (1.0 - tau) * *t + tau * o;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn backward_matches_finite_differences_of_a_linear_loss() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (b, widths) = (5, [5, 6, 5, 1]);
        let mut net = Net::new(&widths, &mut rng, true);
        let x: Vec<f32> = (0..b * 5).map(|_| rng.random_range(-1.0..1.0)).collect();
        let c: Vec<f32> = (0..b).map(|_| rng.random_range(-1.0..1.0)).collect();
        let k = Kernel::chosen();
        let mut s = NetScratch::new(&net, b);
        let loss = |net: &Net, s: &mut NetScratch| -> f64 {
            net.forward(k, &x, b, s);
            s.out().iter().zip(&c).map(|(o, c)| f64::from(o * c)).sum()
        };
        loss(&net, &mut s);
        let mut dx = vec![0.0; b * 5];
        net.backward(k, &x, b, &c, &mut s, true, Some(&mut dx));
        let g = s.grad.clone();
        let mut bad = 0;
        for i in 0..net.stride {
            let h = 1e-3;
            net.params[i] += h;
            let up = loss(&net, &mut s);
            net.params[i] -= 2.0 * h;
            let down = loss(&net, &mut s);
            net.params[i] += h;
            let fd = (up - down) / (2.0 * f64::from(h));
            if (fd - f64::from(g[i])).abs() > 1e-3 + 0.02 * fd.abs() {
                eprintln!("{i}: fd {fd} analytic {}", g[i]);
                bad += 1;
            }
        }
        assert_eq!(bad, 0);
    }
}
