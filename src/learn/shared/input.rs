//! The torso's input layer, `x → ReLU(x·W + b)`, on one of two paths: one matrix
//! product over the batch, or, for sparse inputs (LetterWorld's one-hot
//! observation has about 26 ones among 637 floats), a sum of the weight rows of
//! each row's nonzero inputs, with its gradient scattered into those rows.
//!
//! On inputs of zeros and ones the two paths give the same floats: the product
//! accumulates `fma(x_i, w_i, acc)` over the inputs in order, which leaves `acc`
//! as it is where `x_i = 0` and rounds `acc + w_i` once where `x_i = 1`, which is
//! what the sum computes.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::learn::bank::step::{adam_update, bias_act, col_sum, AdamStep};
use crate::learn::kernels::{gemm_on, Kernel};

/// The input layer's parameters (the weights `[n_in][width]`, then the bias
/// `[width]`) and their Adam moments (empty for a target copy).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Input {
    pub(super) n_in: usize,
    pub(super) width: usize,
    pub(super) params: Vec<f32>,
    pub(super) adam_m: Vec<f32>,
    pub(super) adam_v: Vec<f32>,
}

impl Input {
    /// Weights and biases uniform on ±1/√n_in, as [`crate::learn::net`]'s layers.
    pub(super) fn new(n_in: usize, width: usize, rng: &mut ChaCha8Rng, train: bool) -> Input {
        let limit = 1.0 / (n_in as f32).sqrt();
        let n = (n_in + 1) * width;
        let params = (0..n).map(|_| rng.random_range(-limit..limit)).collect();
        let moments = if train { n } else { 0 };
        Input {
            n_in,
            width,
            params,
            adam_m: vec![0.0; moments],
            adam_v: vec![0.0; moments],
        }
    }

    /// A copy of the parameters only (a target network).
    pub(super) fn target_copy(&self) -> Input {
        Input {
            adam_m: Vec::new(),
            adam_v: Vec::new(),
            ..self.clone()
        }
    }

    /// The number of parameters.
    pub(super) fn stride(&self) -> usize {
        self.params.len()
    }

    /// `out = ReLU(x·W + b)` for the `b` rows of `x` (`[b][n_in]`) into `out`
    /// (`[b][width]`); `sparse` sums the weight rows of the nonzero inputs.
    #[inline(always)]
    pub(super) fn forward(
        &self,
        kernel: Kernel,
        x: &[f32],
        b: usize,
        sparse: bool,
        out: &mut [f32],
    ) {
        let (n, h) = (self.n_in, self.width);
        let (w, bias) = self.params.split_at(n * h);
        let out = &mut out[..b * h];
        if sparse {
            for (row, o) in x[..b * n].chunks_exact(n).zip(out.chunks_exact_mut(h)) {
                o.fill(0.0);
                for (i, &xi) in row.iter().enumerate() {
                    if xi != 0.0 {
                        for (ov, &wv) in o.iter_mut().zip(&w[i * h..(i + 1) * h]) {
                            *ov += xi * wv;
                        }
                    }
                }
            }
        } else {
            gemm_on(kernel, b, n, h, &x[..b * n], n, 1, w, h, 1, out, h);
        }
        bias_act(out, b, h, bias, true);
    }

    /// The gradient of the parameters into `grad` (laid out as the parameters),
    /// from `dz` (`[b][width]`), d loss / d (x·W + b), after a forward pass on `x`.
    #[inline(always)]
    pub(super) fn backward(
        &self,
        kernel: Kernel,
        x: &[f32],
        b: usize,
        sparse: bool,
        dz: &[f32],
        grad: &mut [f32],
    ) {
        let (n, h) = (self.n_in, self.width);
        let (gw, gb) = grad.split_at_mut(n * h);
        let dz = &dz[..b * h];
        if sparse {
            gw.fill(0.0);
            for (row, d) in x[..b * n].chunks_exact(n).zip(dz.chunks_exact(h)) {
                for (i, &xi) in row.iter().enumerate() {
                    if xi != 0.0 {
                        for (g, &dv) in gw[i * h..(i + 1) * h].iter_mut().zip(d) {
                            *g += xi * dv;
                        }
                    }
                }
            }
        } else {
            // dW = Xᵀ · dZ
            gemm_on(kernel, n, b, h, &x[..b * n], 1, n, dz, h, 1, gw, h);
        }
        col_sum(dz, b, h, &mut gb[..h]);
    }

    /// One Adam update from `grad`.
    #[inline(always)]
    pub(super) fn adam(&mut self, grad: &[f32], step: AdamStep) {
        adam_update(
            &mut self.params,
            grad,
            &mut self.adam_m,
            &mut self.adam_v,
            step,
        );
    }
}
