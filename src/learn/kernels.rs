//! The bank's matrix product, `C ← A·B`, on strided row-major views.
//!
//! On x86-64 CPUs with AVX-512F (detected at run time, so the build needs no
//! `target-cpu` flag) a product whose B has contiguous rows runs on a
//! register-blocked kernel that reads A and B where they lie: the bank's matrices
//! are small (32 rows, 64-wide blocks), and copying them into packed panels, as a
//! general GEMM does, cost about a fifth of a training step. Every other case goes
//! to `matrixmultiply`.
//!
//! The kernel keeps a block of C in sixteen registers — 4×64 while 64 columns
//! remain (the bank's hidden widths), then 8×32 and 8×16 — and adds one rank-1
//! update per element of the shared dimension, in order; a column remainder
//! narrower than 16 uses masked loads and stores. The 4×64 block needs 4 loads of
//! B and 4 broadcasts of A per 16 multiply-adds where 8×32 needs 2 and 8, which
//! made a training step 10-20% faster. The order of the float
//! operations depends only on the shapes, so results are the same on every call.

/// Whether the AVX-512 paths run (the bank's kernel here, and the vectorised copy
/// of the training step in `bank`): the CPU has AVX-512F and the environment
/// variable `LPOPL_PORTABLE` is unset or empty. Setting it forces the portable
/// code, to test it or to compare speeds on one machine.
#[inline]
pub(crate) fn avx512() -> bool {
    static FAST: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FAST.get_or_init(|| {
        let forced_off = std::env::var_os("LPOPL_PORTABLE").is_some_and(|v| !v.is_empty());
        #[cfg(target_arch = "x86_64")]
        let has = std::arch::is_x86_feature_detected!("avx512f");
        #[cfg(not(target_arch = "x86_64"))]
        let has = false;
        has && !forced_off
    })
}

/// `C ← A·B`: A is `m×k` with strides `(rsa, csa)`, B is `k×n` with strides
/// `(rsb, csb)`, C is `m×n` row-major with row stride `rsc ≥ n`.
///
/// Bounds-checked, so the unsafe calls below are sound whatever the arguments.
/// The slices borrow-check as disjoint, so `C` cannot alias `A` or `B`.
///
/// # Panics
/// If a view reaches outside its slice.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: usize,
    csa: usize,
    b: &[f32],
    rsb: usize,
    csb: usize,
    c: &mut [f32],
    rsc: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(
        rsc >= n && (m - 1) * rsc + n <= c.len(),
        "gemm: C out of bounds"
    );
    if k == 0 {
        for r in 0..m {
            c[r * rsc..r * rsc + n].fill(0.0);
        }
        return;
    }
    assert!(
        (m - 1) * rsa + (k - 1) * csa < a.len(),
        "gemm: A out of bounds"
    );
    assert!(
        (k - 1) * rsb + (n - 1) * csb < b.len(),
        "gemm: B out of bounds"
    );
    #[cfg(target_arch = "x86_64")]
    if csb == 1 && avx512() {
        // SAFETY: AVX-512F is present (checked above); every element the kernel
        // reads in `a` and `b` and writes in `c` lies inside the slices (the
        // asserts above), and `c` is a unique borrow disjoint from `a` and `b`.
        unsafe {
            let views = avx512::Views {
                a: a.as_ptr(),
                rsa,
                csa,
                b: b.as_ptr(),
                rsb,
                c: c.as_mut_ptr(),
                rsc,
            };
            avx512::gemm(m, k, n, views);
        }
        return;
    }
    // SAFETY: as above; no element of `c` is addressed twice (unit column stride,
    // row stride ≥ n). matrixmultiply is built without its threading feature.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            0.0,
            c.as_mut_ptr(),
            rsc as isize,
            1,
        );
    }
}

/// `dst[c·rows + r] = src[r·cols + c]`: the transpose of the row-major
/// `rows×cols` matrix `src`.
///
/// # Panics
/// If `src` or `dst` is shorter than `rows·cols`.
pub(crate) fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    let (src, dst) = (&src[..rows * cols], &mut dst[..rows * cols]);
    #[cfg(target_arch = "x86_64")]
    if rows.is_multiple_of(16) && cols.is_multiple_of(16) && avx512() {
        // SAFETY: AVX-512F is present; the slices hold rows·cols elements (cut
        // above), which is every element the 16×16 blocks address.
        unsafe { avx512::transpose(src.as_ptr(), rows, cols, dst.as_mut_ptr()) };
        return;
    }
    for (c, out) in dst.chunks_exact_mut(rows).enumerate() {
        for (r, v) in out.iter_mut().enumerate() {
            *v = src[r * cols + c];
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::{
        __m512, __m512i, __mmask16, _mm512_fmadd_ps, _mm512_loadu_ps, _mm512_loadu_si512,
        _mm512_mask_storeu_ps, _mm512_maskz_loadu_ps, _mm512_permutex2var_ps, _mm512_set1_ps,
        _mm512_setzero_ps, _mm512_storeu_ps,
    };

    /// Index vectors of [`transpose16`]'s four stages (half-width 8, 4, 2, 1):
    /// the new row i (bit `h` of i clear) keeps its columns with bit `h` clear and
    /// takes the ones with bit `h` set from row i+h's columns with bit `h` clear; row
    /// i+h gets the rest. Entries ≥ 16 pick from the second row.
    const fn stage(h: usize, low: bool) -> [i32; 16] {
        let mut idx = [0i32; 16];
        let mut c = 0;
        while c < 16 {
            let clear = c & h == 0;
            idx[c] = match (low, clear) {
                (true, true) => c as i32,
                (true, false) => (16 + c - h) as i32,
                (false, true) => (c + h) as i32,
                (false, false) => (16 + c) as i32,
            };
            c += 1;
        }
        idx
    }

    const STAGES: [([i32; 16], [i32; 16], usize); 4] = [
        (stage(8, true), stage(8, false), 8),
        (stage(4, true), stage(4, false), 4),
        (stage(2, true), stage(2, false), 2),
        (stage(1, true), stage(1, false), 1),
    ];

    /// Transposes 16 rows of 16 floats in registers (swapping off-diagonal blocks
    /// of half-width 8, 4, 2, 1 in turn).
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn transpose16(rows: &mut [__m512; 16]) {
        for (lo, hi, h) in STAGES {
            let lo: __m512i = _mm512_loadu_si512(lo.as_ptr().cast());
            let hi: __m512i = _mm512_loadu_si512(hi.as_ptr().cast());
            for i in 0..16 {
                if i & h == 0 {
                    let (a, b) = (rows[i], rows[i + h]);
                    rows[i] = _mm512_permutex2var_ps(a, lo, b);
                    rows[i + h] = _mm512_permutex2var_ps(a, hi, b);
                }
            }
        }
    }

    /// [`super::transpose`] for `rows` and `cols` multiples of 16.
    ///
    /// # Safety
    /// The CPU has AVX-512F; `src` and `dst` hold `rows·cols` floats and do not
    /// overlap.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn transpose(src: *const f32, rows: usize, cols: usize, dst: *mut f32) {
        for r0 in (0..rows).step_by(16) {
            for c0 in (0..cols).step_by(16) {
                let mut block = [_mm512_setzero_ps(); 16];
                for (t, v) in block.iter_mut().enumerate() {
                    *v = _mm512_loadu_ps(src.add((r0 + t) * cols + c0));
                }
                transpose16(&mut block);
                for (t, v) in block.iter().enumerate() {
                    _mm512_storeu_ps(dst.add((c0 + t) * rows + r0), *v);
                }
            }
        }
    }

    /// A, B and C of a product: A with strides `(rsa, csa)`, B with rows `rsb`
    /// apart and contiguous columns, C row-major with rows `rsc` apart.
    #[derive(Clone, Copy)]
    pub(super) struct Views {
        pub a: *const f32,
        pub rsa: usize,
        pub csa: usize,
        pub b: *const f32,
        pub rsb: usize,
        pub c: *mut f32,
        pub rsc: usize,
    }

    impl Views {
        /// The views of the sub-product from row `i` and column `j` of C on.
        ///
        /// # Safety
        /// The offsets stay inside the matrices the pointers address.
        unsafe fn at(self, i: usize, j: usize) -> Views {
            Views {
                a: self.a.add(i * self.rsa),
                b: self.b.add(j),
                c: self.c.add(i * self.rsc + j),
                ..self
            }
        }
    }

    /// The strided product of [`super::gemm`] with `csb = 1` and `k ≥ 1`.
    ///
    /// # Safety
    /// The CPU has AVX-512F; the views are valid for every element of the
    /// `m×k`, `k×n` and `m×n` matrices they address, and C overlaps neither A nor B.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn gemm(m: usize, k: usize, n: usize, v: Views) {
        let mut j = 0;
        while j + 64 <= n {
            rows::<4, 4>(m, k, v.at(0, j), 0xffff);
            j += 64;
        }
        if j + 32 <= n {
            rows::<2, 8>(m, k, v.at(0, j), 0xffff);
            j += 32;
        }
        if j + 16 <= n {
            rows::<1, 8>(m, k, v.at(0, j), 0xffff);
            j += 16;
        }
        if j < n {
            let mask: __mmask16 = (1u16 << (n - j)) - 1;
            rows::<1, 8>(m, k, v.at(0, j), mask);
        }
    }

    /// One column strip of `16·NV` columns (the last vector masked by `last`), all
    /// rows, `MR` at a time (at most 8).
    #[target_feature(enable = "avx512f")]
    unsafe fn rows<const NV: usize, const MR: usize>(
        m: usize,
        k: usize,
        v: Views,
        last: __mmask16,
    ) {
        let mut i = 0;
        while i + MR <= m {
            block::<MR, NV>(k, v.at(i, 0), last);
            i += MR;
        }
        let v = v.at(i, 0);
        match m - i {
            0 => {}
            1 => block::<1, NV>(k, v, last),
            2 => block::<2, NV>(k, v, last),
            3 => block::<3, NV>(k, v, last),
            4 => block::<4, NV>(k, v, last),
            5 => block::<5, NV>(k, v, last),
            6 => block::<6, NV>(k, v, last),
            _ => block::<7, NV>(k, v, last),
        }
    }

    /// `R` rows by `16·NV` columns of C, accumulated in registers over all of k.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn block<const R: usize, const NV: usize>(k: usize, v: Views, last: __mmask16) {
        let Views {
            a,
            rsa,
            csa,
            b,
            rsb,
            c,
            rsc,
        } = v;
        let mut acc: [[__m512; NV]; R] = [[_mm512_setzero_ps(); NV]; R];
        for p in 0..k {
            let bp = b.add(p * rsb);
            let mut bv: [__m512; NV] = [_mm512_setzero_ps(); NV];
            for (v, slot) in bv.iter_mut().enumerate() {
                *slot = if v + 1 == NV {
                    _mm512_maskz_loadu_ps(last, bp.add(16 * v))
                } else {
                    _mm512_loadu_ps(bp.add(16 * v))
                };
            }
            let ap = a.add(p * csa);
            for (r, row) in acc.iter_mut().enumerate() {
                let av = _mm512_set1_ps(*ap.add(r * rsa));
                for (slot, bvv) in row.iter_mut().zip(&bv) {
                    *slot = _mm512_fmadd_ps(av, *bvv, *slot);
                }
            }
        }
        for (r, row) in acc.iter().enumerate() {
            let cp = c.add(r * rsc);
            for (v, val) in row.iter().enumerate() {
                if v + 1 == NV {
                    _mm512_mask_storeu_ps(cp.add(16 * v), last, *val);
                } else {
                    _mm512_storeu_ps(cp.add(16 * v), *val);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transposes() {
        for (rows, cols) in [(64, 64), (16, 48), (80, 32), (3, 5), (17, 16)] {
            let src: Vec<f32> = (0..rows * cols).map(|v| v as f32).collect();
            let mut dst = vec![f32::NAN; rows * cols];
            transpose(&src, rows, cols, &mut dst);
            for r in 0..rows {
                for c in 0..cols {
                    assert_eq!(
                        dst[c * rows + r],
                        src[r * cols + c],
                        "{rows}×{cols} at ({r},{c})"
                    );
                }
            }
        }
    }

    fn naive(
        (m, k, n): (usize, usize, usize),
        a: &[f32],
        (rsa, csa): (usize, usize),
        b: &[f32],
        (rsb, csb): (usize, usize),
    ) -> Vec<f64> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                for p in 0..k {
                    c[i * n + j] +=
                        f64::from(a[i * rsa + p * csa]) * f64::from(b[p * rsb + j * csb]);
                }
            }
        }
        c
    }

    /// Every remainder of rows and columns, both layouts of A and B, against a
    /// product in f64.
    #[test]
    fn matches_a_naive_product() {
        let mut seed = 1u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1 << 24) as f32 - 0.5
        };
        for &(m, k, n) in &[
            (1, 1, 1),
            (9, 5, 3),
            (32, 80, 64),
            (17, 33, 47),
            (80, 32, 96),
            (3, 7, 20),
            (5, 9, 130),
        ] {
            for a_t in [false, true] {
                for b_t in [false, true] {
                    let a: Vec<f32> = (0..m * k + 3).map(|_| next()).collect();
                    let b: Vec<f32> = (0..k * n + 3).map(|_| next()).collect();
                    let sa = if a_t { (1, m) } else { (k, 1) };
                    let sb = if b_t { (1, k) } else { (n, 1) };
                    let rsc = n + 2;
                    let mut c = vec![f32::NAN; m * rsc];
                    gemm(m, k, n, &a, sa.0, sa.1, &b, sb.0, sb.1, &mut c, rsc);
                    let want = naive((m, k, n), &a, sa, &b, sb);
                    for i in 0..m {
                        for j in 0..n {
                            let (got, w) = (f64::from(c[i * rsc + j]), want[i * n + j]);
                            assert!(
                                (got - w).abs() < 1e-5 * (k as f64),
                                "{m}×{k}×{n} at ({i},{j}): {got} vs {w}"
                            );
                        }
                        for j in n..rsc.min(c.len() - i * rsc) {
                            assert!(c[i * rsc + j].is_nan(), "wrote past column {n}");
                        }
                    }
                }
            }
        }
    }
}
