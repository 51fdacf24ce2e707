//! The bank's matrix product, `C ← A·B`, on strided row-major views, and the
//! transpose it needs, on three paths chosen once at run time ([`Kernel`]).
//!
//! On x86-64 CPUs with AVX-512F, or with AVX2 and FMA (detected at run time, so
//! the build needs no `target-cpu` flag), a product whose B has contiguous rows
//! runs on a register-blocked kernel that reads A and B where they lie: the
//! bank's matrices are small (32 rows, 64-wide blocks), and copying them into
//! packed panels, as a general GEMM does, cost about a fifth of a training step.
//! Every other case, and every other CPU, goes to `matrixmultiply`.
//!
//! Both kernels keep a block of C in registers and add one rank-1 update per
//! element of the shared dimension, in order, with a fused multiply-add: the
//! AVX-512 one 4×64 while 64 columns remain (the bank's hidden widths), then 8×32
//! and 8×16, in sixteen 16-lane registers; the AVX2 one 6×16 (then 4×16, and
//! 6×8 for a strip of 8 columns), in twelve 8-lane registers, leaving two
//! for B and one for A (a 4×24 block, sixteen registers, spilled one
//! accumulator and ran at half the speed), and 12×4 in 4-lane registers for a
//! strip of 4 columns (the output layer's 4 actions). A column
//! remainder narrower than that uses masked loads and stores. Each element of
//! C is therefore `fma(a_{k−1}, b_{k−1}, … fma(a_0, b_0, 0))`, which is also what
//! `matrixmultiply` computes on a CPU with FMA (its kernels accumulate over the
//! shared dimension in order, for k up to its 256-deep blocks), so on such a
//! CPU the three paths give the same floats, bit for bit; the order depends only
//! on the shapes, so results are the same on every call.

/// A path for the bank's products and the element-wise work of its step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// x86-64 with AVX-512F: 16-lane kernel and a 16-lane copy of the step.
    Avx512,
    /// x86-64 with AVX2 and FMA: 8-lane kernel and an 8-lane copy of the step.
    Avx2,
    /// Any CPU: `matrixmultiply` (which picks its own SIMD kernel at run time)
    /// and the step compiled for the build's baseline target (4 lanes on x86-64).
    Portable,
}

impl Kernel {
    /// Every path, fastest first.
    pub const ALL: [Kernel; 3] = [Kernel::Avx512, Kernel::Avx2, Kernel::Portable];

    /// Whether this CPU can run the path.
    pub fn available(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Kernel::Avx512 | Kernel::Avx2 => false,
            Kernel::Portable => true,
        }
    }

    /// The name `LPOPL_KERNEL` takes.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
            Kernel::Portable => "portable",
        }
    }

    /// The path this process uses: the one `LPOPL_KERNEL` names (`avx512`, `avx2`
    /// or `portable`) if the CPU can run it, else the fastest the CPU can run.
    /// `LPOPL_PORTABLE` set and not empty means `LPOPL_KERNEL=portable`. A value
    /// that names no path, or one this CPU cannot run, is reported once on stderr
    /// and the fastest available path is used. Decided on the first call.
    pub fn chosen() -> Kernel {
        static CHOSEN: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();
        *CHOSEN.get_or_init(|| {
            let best = Kernel::ALL
                .into_iter()
                .find(|k| k.available())
                .unwrap_or(Kernel::Portable);
            if std::env::var_os("LPOPL_PORTABLE").is_some_and(|v| !v.is_empty()) {
                return Kernel::Portable;
            }
            let Some(want) = std::env::var_os("LPOPL_KERNEL").filter(|v| !v.is_empty()) else {
                return best;
            };
            let want = want.to_string_lossy();
            match Kernel::ALL.into_iter().find(|k| k.name() == want) {
                Some(k) if k.available() => k,
                Some(k) => {
                    eprintln!(
                        "warning: LPOPL_KERNEL={} needs a CPU feature this one lacks; using {}",
                        k.name(),
                        best.name()
                    );
                    best
                }
                None => {
                    eprintln!(
                        "warning: LPOPL_KERNEL={want:?} is none of avx512, avx2, portable; \
                         using {}",
                        best.name()
                    );
                    best
                }
            }
        })
    }
}

/// Work whose element-wise loops (Adam, biases, masks, …) [`vectorized`] compiles
/// for a path's vectors. `run` must be `#[inline(always)]`, and so must what it
/// calls that should be vectorised with it: what is not inlined into the copy
/// stays compiled for the baseline. (A closure would not do: it cannot be marked
/// `#[inline(always)]`, and the compiler leaves a large one out of line.)
pub(crate) trait Vectorized {
    type Out;
    fn run(self) -> Self::Out;
}

/// `work.run()` in a copy compiled for `kernel`'s vectors: AVX-512F (16 lanes)
/// or AVX2 and FMA (8 lanes); on the portable path, or a CPU without the path's
/// features, for the build's baseline (4 lanes on x86-64). The compiler does not
/// fuse a multiply and an add that the source writes apart, so the work computes
/// the same floats on every path.
///
/// It runs with the flush-to-zero and denormals-are-zero modes set, on every
/// path (why: [`crate::learn::bank`], "Speed").
#[inline(always)]
pub(crate) fn vectorized<W: Vectorized>(kernel: Kernel, work: W) -> W::Out {
    let _ftz = FlushDenormals::new();
    #[cfg(target_arch = "x86_64")]
    match kernel {
        // SAFETY: the CPU has AVX-512F (checked just here).
        Kernel::Avx512 if Kernel::Avx512.available() => return unsafe { on_avx512(work) },
        // SAFETY: the CPU has AVX2 and FMA (checked just here).
        Kernel::Avx2 if Kernel::Avx2.available() => return unsafe { on_avx2(work) },
        _ => {}
    }
    let _ = kernel;
    work.run()
}

/// Sets the x86 flush-to-zero and denormals-are-zero modes for the current
/// thread while alive, and restores the previous mode when dropped.
struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

impl FlushDenormals {
    #[inline]
    fn new() -> FlushDenormals {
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

/// `work.run()` compiled for AVX-512F.
///
/// # Safety
/// The CPU has AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn on_avx512<W: Vectorized>(work: W) -> W::Out {
    work.run()
}

/// `work.run()` compiled for AVX2 and FMA.
///
/// # Safety
/// The CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn on_avx2<W: Vectorized>(work: W) -> W::Out {
    work.run()
}

/// `C ← A·B` on the path `kernel`: A is `m×k` with strides `(rsa, csa)`, B is
/// `k×n` with strides `(rsb, csb)`, C is `m×n` row-major with row stride `rsc ≥ n`.
/// A path the CPU cannot run falls back to the portable one.
///
/// Bounds-checked, so the unsafe calls below are sound whatever the arguments.
/// The slices borrow-check as disjoint, so `C` cannot alias `A` or `B`.
///
/// # Panics
/// If a view reaches outside its slice.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn gemm_on(
    kernel: Kernel,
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
    if csb == 1 && kernel != Kernel::Portable && kernel.available() {
        // SAFETY: the kernel's CPU features are present (checked just above);
        // every element the kernel reads in `a` and `b` and writes in `c` lies
        // inside the slices (the asserts above), and `c` is a unique borrow
        // disjoint from `a` and `b`.
        unsafe {
            let views = Views {
                a: a.as_ptr(),
                rsa,
                csa,
                b: b.as_ptr(),
                rsb,
                c: c.as_mut_ptr(),
                rsc,
            };
            if kernel == Kernel::Avx512 {
                avx512::gemm(m, k, n, views);
            } else {
                avx2::gemm(m, k, n, views);
            }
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
/// `rows×cols` matrix `src`, on the path `kernel` (16×16 register blocks on
/// AVX-512 when both sides are multiples of 16, 8×8 ones on AVX2 when they are
/// multiples of 8, else element by element).
///
/// # Panics
/// If `src` or `dst` is shorter than `rows·cols`.
pub(crate) fn transpose_on(kernel: Kernel, src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    let (src, dst) = (&src[..rows * cols], &mut dst[..rows * cols]);
    #[cfg(target_arch = "x86_64")]
    {
        if kernel == Kernel::Avx512
            && rows.is_multiple_of(16)
            && cols.is_multiple_of(16)
            && kernel.available()
        {
            // SAFETY: AVX-512F is present; the slices hold rows·cols elements (cut
            // above), which is every element the 16×16 blocks address.
            unsafe { avx512::transpose(src.as_ptr(), rows, cols, dst.as_mut_ptr()) };
            return;
        }
        if kernel != Kernel::Portable
            && rows.is_multiple_of(8)
            && cols.is_multiple_of(8)
            && Kernel::Avx2.available()
        {
            // SAFETY: AVX2 is present; the slices hold rows·cols elements (cut
            // above), which is every element the 8×8 blocks address.
            unsafe { avx2::transpose(src.as_ptr(), rows, cols, dst.as_mut_ptr()) };
            return;
        }
    }
    let _ = kernel;
    for (c, out) in dst.chunks_exact_mut(rows).enumerate() {
        for (r, v) in out.iter_mut().enumerate() {
            *v = src[r * cols + c];
        }
    }
}

/// A, B and C of a product: A with strides `(rsa, csa)`, B with rows `rsb`
/// apart and contiguous columns, C row-major with rows `rsc` apart.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Views {
    a: *const f32,
    rsa: usize,
    csa: usize,
    b: *const f32,
    rsb: usize,
    c: *mut f32,
    rsc: usize,
}

#[cfg(target_arch = "x86_64")]
impl Views {
    /// The views of the sub-product from row `i` and column `j` of C on.
    ///
    /// # Safety
    /// The offsets stay inside the matrices the pointers address.
    #[inline(always)]
    unsafe fn at(self, i: usize, j: usize) -> Views {
        Views {
            a: self.a.add(i * self.rsa),
            b: self.b.add(j),
            c: self.c.add(i * self.rsc + j),
            ..self
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Views;
    use std::arch::x86_64::{
        __m256, __m256i, _mm256_cmpgt_epi32, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_maskload_ps,
        _mm256_maskstore_ps, _mm256_permute2f128_ps, _mm256_set1_epi32, _mm256_set1_ps,
        _mm256_setr_epi32, _mm256_setzero_ps, _mm256_shuffle_ps, _mm256_storeu_ps,
        _mm256_unpackhi_ps, _mm256_unpacklo_ps, _mm_fmadd_ps, _mm_loadu_ps, _mm_set1_ps,
        _mm_setzero_ps, _mm_storeu_ps,
    };

    /// [`super::transpose_on`] for `rows` and `cols` multiples of 8.
    ///
    /// # Safety
    /// The CPU has AVX2; `src` and `dst` hold `rows·cols` floats and do not
    /// overlap.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn transpose(src: *const f32, rows: usize, cols: usize, dst: *mut f32) {
        for r0 in (0..rows).step_by(8) {
            for c0 in (0..cols).step_by(8) {
                let mut r = [_mm256_setzero_ps(); 8];
                for (t, v) in r.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(src.add((r0 + t) * cols + c0));
                }
                // Interleave pairs of rows, then pairs of pairs, then swap the
                // 128-bit halves: row t of the result is column t of the block.
                let t0 = _mm256_unpacklo_ps(r[0], r[1]);
                let t1 = _mm256_unpackhi_ps(r[0], r[1]);
                let t2 = _mm256_unpacklo_ps(r[2], r[3]);
                let t3 = _mm256_unpackhi_ps(r[2], r[3]);
                let t4 = _mm256_unpacklo_ps(r[4], r[5]);
                let t5 = _mm256_unpackhi_ps(r[4], r[5]);
                let t6 = _mm256_unpacklo_ps(r[6], r[7]);
                let t7 = _mm256_unpackhi_ps(r[6], r[7]);
                let s0 = _mm256_shuffle_ps::<0x44>(t0, t2);
                let s1 = _mm256_shuffle_ps::<0xee>(t0, t2);
                let s2 = _mm256_shuffle_ps::<0x44>(t1, t3);
                let s3 = _mm256_shuffle_ps::<0xee>(t1, t3);
                let s4 = _mm256_shuffle_ps::<0x44>(t4, t6);
                let s5 = _mm256_shuffle_ps::<0xee>(t4, t6);
                let s6 = _mm256_shuffle_ps::<0x44>(t5, t7);
                let s7 = _mm256_shuffle_ps::<0xee>(t5, t7);
                let out = [
                    _mm256_permute2f128_ps::<0x20>(s0, s4),
                    _mm256_permute2f128_ps::<0x20>(s1, s5),
                    _mm256_permute2f128_ps::<0x20>(s2, s6),
                    _mm256_permute2f128_ps::<0x20>(s3, s7),
                    _mm256_permute2f128_ps::<0x31>(s0, s4),
                    _mm256_permute2f128_ps::<0x31>(s1, s5),
                    _mm256_permute2f128_ps::<0x31>(s2, s6),
                    _mm256_permute2f128_ps::<0x31>(s3, s7),
                ];
                for (t, v) in out.iter().enumerate() {
                    _mm256_storeu_ps(dst.add((c0 + t) * rows + r0), *v);
                }
            }
        }
    }

    /// The lanes below `n` (at most 8) set, as a mask for masked loads and stores.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn lanes_below(n: usize) -> __m256i {
        _mm256_cmpgt_epi32(
            _mm256_set1_epi32(n as i32),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        )
    }

    /// The strided product of [`super::gemm_on`] with `csb = 1` and `k ≥ 1`.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; the views are valid for every element of the
    /// `m×k`, `k×n` and `m×n` matrices they address, and C overlaps neither A nor B.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn gemm(m: usize, k: usize, n: usize, v: Views) {
        let full = lanes_below(8);
        let mut j = 0;
        while j + 16 <= n {
            rows::<2>(m, k, v.at(0, j), full);
            j += 16;
        }
        if j + 8 <= n {
            rows::<1>(m, k, v.at(0, j), full);
            j += 8;
        }
        if j + 4 <= n {
            rows4(m, k, v.at(0, j));
            j += 4;
        }
        if j < n {
            rows::<1>(m, k, v.at(0, j), lanes_below(n - j));
        }
    }

    /// One column strip of `8·NV` columns (the last vector masked by `last`), all
    /// rows: six at a time (twelve accumulators, two vectors of B and one of A:
    /// fifteen of the sixteen registers, so nothing spills), except that eight
    /// remaining rows go four and four, then the rest.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn rows<const NV: usize>(m: usize, k: usize, v: Views, last: __m256i) {
        let mut i = 0;
        while m - i >= 6 && m - i != 8 {
            block::<6, NV>(k, v.at(i, 0), last);
            i += 6;
        }
        while m - i >= 4 {
            block::<4, NV>(k, v.at(i, 0), last);
            i += 4;
        }
        let v = v.at(i, 0);
        match m - i {
            0 => {}
            1 => block::<1, NV>(k, v, last),
            2 => block::<2, NV>(k, v, last),
            _ => block::<3, NV>(k, v, last),
        }
    }

    /// One column strip of 4 columns, all rows, in 128-bit vectors: twelve rows
    /// at a time (twelve independent sums, as many as it takes to keep two FMA
    /// units busy through their latency), then four, then the rest. The output
    /// layer's product (4 actions) is this strip; in 8 lanes, half of them
    /// masked off, it ran at a fifth of the kernel's speed on the wider strips.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn rows4(m: usize, k: usize, v: Views) {
        let mut i = 0;
        while m - i >= 12 {
            block4::<12>(k, v.at(i, 0));
            i += 12;
        }
        while m - i >= 4 {
            block4::<4>(k, v.at(i, 0));
            i += 4;
        }
        let v = v.at(i, 0);
        match m - i {
            0 => {}
            1 => block4::<1>(k, v),
            2 => block4::<2>(k, v),
            _ => block4::<3>(k, v),
        }
    }

    /// `R` rows by 4 columns of C, accumulated in registers over all of k.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn block4<const R: usize>(k: usize, v: Views) {
        let Views {
            a,
            rsa,
            csa,
            b,
            rsb,
            c,
            rsc,
        } = v;
        let mut acc = [_mm_setzero_ps(); R];
        for p in 0..k {
            let bv = _mm_loadu_ps(b.add(p * rsb));
            let ap = a.add(p * csa);
            for (r, slot) in acc.iter_mut().enumerate() {
                *slot = _mm_fmadd_ps(_mm_set1_ps(*ap.add(r * rsa)), bv, *slot);
            }
        }
        for (r, val) in acc.iter().enumerate() {
            _mm_storeu_ps(c.add(r * rsc), *val);
        }
    }

    /// `R` rows by `8·NV` columns of C, accumulated in registers over all of k.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn block<const R: usize, const NV: usize>(k: usize, v: Views, last: __m256i) {
        let Views {
            a,
            rsa,
            csa,
            b,
            rsb,
            c,
            rsc,
        } = v;
        let mut acc: [[__m256; NV]; R] = [[_mm256_setzero_ps(); NV]; R];
        for p in 0..k {
            let bp = b.add(p * rsb);
            let mut bv: [__m256; NV] = [_mm256_setzero_ps(); NV];
            for (v, slot) in bv.iter_mut().enumerate() {
                *slot = if v + 1 == NV {
                    _mm256_maskload_ps(bp.add(8 * v), last)
                } else {
                    _mm256_loadu_ps(bp.add(8 * v))
                };
            }
            let ap = a.add(p * csa);
            for (r, row) in acc.iter_mut().enumerate() {
                let av = _mm256_set1_ps(*ap.add(r * rsa));
                for (slot, bvv) in row.iter_mut().zip(&bv) {
                    *slot = _mm256_fmadd_ps(av, *bvv, *slot);
                }
            }
        }
        for (r, row) in acc.iter().enumerate() {
            let cp = c.add(r * rsc);
            for (v, val) in row.iter().enumerate() {
                if v + 1 == NV {
                    _mm256_maskstore_ps(cp.add(8 * v), last, *val);
                } else {
                    _mm256_storeu_ps(cp.add(8 * v), *val);
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::Views;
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

    /// [`super::transpose_on`] for `rows` and `cols` multiples of 16.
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

    /// The strided product of [`super::gemm_on`] with `csb = 1` and `k ≥ 1`.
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

/// Whether the CPU fuses multiply-adds: where it does, every path gives the same
/// floats bit for bit, and the tests of every path assert it.
#[cfg(test)]
pub(crate) fn cpu_has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paths this CPU can run; each test below runs on every one of them,
    /// whatever `LPOPL_KERNEL` says.
    fn paths() -> Vec<Kernel> {
        let paths: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.available()).collect();
        eprintln!("kernel paths tested on this CPU: {paths:?}");
        paths
    }

    #[test]
    fn transposes_on_every_path() {
        for kernel in paths() {
            for (rows, cols) in [
                (64, 64),
                (16, 48),
                (80, 32),
                (3, 5),
                (17, 16),
                (8, 24),
                (64, 4),
            ] {
                let src: Vec<f32> = (0..rows * cols).map(|v| v as f32).collect();
                let mut dst = vec![f32::NAN; rows * cols];
                transpose_on(kernel, &src, rows, cols, &mut dst);
                for r in 0..rows {
                    for c in 0..cols {
                        assert_eq!(
                            dst[c * rows + r],
                            src[r * cols + c],
                            "{kernel:?} {rows}×{cols} at ({r},{c})"
                        );
                    }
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

    /// `fma(a_{k−1}, b_{k−1}, … fma(a_0, b_0, 0))` per element: what the kernels
    /// promise to compute, bit for bit.
    fn fused_in_order(
        (m, k, n): (usize, usize, usize),
        a: &[f32],
        (rsa, csa): (usize, usize),
        b: &[f32],
        (rsb, csb): (usize, usize),
    ) -> Vec<f32> {
        let mut c = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f32;
                for p in 0..k {
                    s = a[i * rsa + p * csa].mul_add(b[p * rsb + j * csb], s);
                }
                c[i * n + j] = s;
            }
        }
        c
    }

    const SHAPES: [(usize, usize, usize); 14] = [
        (1, 1, 1),
        (9, 5, 3),
        (32, 80, 64),
        (32, 64, 64),
        (32, 64, 4),
        (64, 32, 64),
        (80, 32, 64),
        (17, 33, 47),
        (80, 32, 96),
        (3, 7, 20),
        (5, 9, 130),
        (6, 3, 41),
        (14, 6, 12),
        (26, 5, 6),
    ];

    /// Every remainder of rows and columns, both layouts of A and B, on every
    /// path this CPU can run, against a product in f64; and on a CPU with FMA,
    /// every path equal bit for bit to fused multiply-adds in order.
    #[test]
    fn matches_a_naive_product_on_every_path() {
        let mut seed = 1u32;
        let mut next = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1 << 24) as f32 - 0.5
        };
        let has_fma = cpu_has_fma();
        for kernel in paths() {
            for &(m, k, n) in &SHAPES {
                for a_t in [false, true] {
                    for b_t in [false, true] {
                        let a: Vec<f32> = (0..m * k + 3).map(|_| next()).collect();
                        let b: Vec<f32> = (0..k * n + 3).map(|_| next()).collect();
                        let sa = if a_t { (1, m) } else { (k, 1) };
                        let sb = if b_t { (1, k) } else { (n, 1) };
                        let rsc = n + 2;
                        let mut c = vec![f32::NAN; m * rsc];
                        gemm_on(kernel, m, k, n, &a, sa.0, sa.1, &b, sb.0, sb.1, &mut c, rsc);
                        let want = naive((m, k, n), &a, sa, &b, sb);
                        let fused = fused_in_order((m, k, n), &a, sa, &b, sb);
                        for i in 0..m {
                            for j in 0..n {
                                let (got, w) = (f64::from(c[i * rsc + j]), want[i * n + j]);
                                assert!(
                                    (got - w).abs() < 1e-5 * (k as f64),
                                    "{kernel:?} {m}×{k}×{n} at ({i},{j}): {got} vs {w}"
                                );
                                if has_fma {
                                    assert_eq!(
                                        c[i * rsc + j].to_bits(),
                                        fused[i * n + j].to_bits(),
                                        "{kernel:?} {m}×{k}×{n} at ({i},{j}): not the fused sum in order"
                                    );
                                }
                            }
                            for j in n..rsc.min(c.len() - i * rsc) {
                                assert!(
                                    c[i * rsc + j].is_nan(),
                                    "{kernel:?} wrote past column {n}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn kernel_names_round_trip() {
        for k in Kernel::ALL {
            assert_eq!(
                Kernel::ALL.into_iter().find(|j| j.name() == k.name()),
                Some(k)
            );
        }
        assert!(Kernel::Portable.available());
        assert!(Kernel::chosen().available());
    }
}
