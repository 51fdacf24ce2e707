//! The core's own FMA peak, in GFLOP/s on one thread, so that the other speed
//! figures can be given as a fraction of what the machine they ran on can do.
//!
//! Each case runs independent chains of fused multiply-adds on full-width f32
//! vectors (more chains than the FMA latency times the FMA units, so the units
//! never wait), nothing else in the loop but the loop counter; a multiply-add
//! counts as two FLOPs per lane. Cases: 8-lane AVX2 + FMA, and 16-lane AVX-512F
//! where the CPU has it (detected at run time). Other architectures print that
//! nothing is measured.
//!
//! Run with `cargo bench --bench fma_peak` (add `-- --seconds 2` for longer
//! timings). It prints the CPU model, then per case the best and the median of
//! seven timings, each by the CPU time of this thread (Linux,
//! `/proc/thread-self/schedstat`; wall time elsewhere), so that other jobs on a
//! shared machine do not count, though they still share the core's caches and,
//! with SMT, its units.

mod common;
use common::{cpu_model, thread_ns};
use std::hint::black_box;

/// One timed case: `run(iters)` performs `iters` loop trips of `flops_per_iter`
/// FLOPs each. Returns GFLOP/s of the best and the median of seven timings.
fn measure(seconds: f64, flops_per_iter: u64, run: &dyn Fn(u64) -> f32) -> (f64, f64) {
    // Calibrate: grow the trip count until one timing takes a tenth of the goal.
    let mut iters = 1u64 << 16;
    loop {
        let t0 = thread_ns();
        black_box(run(iters));
        let dt = (thread_ns() - t0) as f64 * 1e-9;
        if dt > seconds / 10.0 {
            iters = ((iters as f64) * seconds / dt).max(1.0) as u64;
            break;
        }
        iters *= 4;
    }
    let mut rates: Vec<f64> = (0..7)
        .map(|_| {
            let t0 = thread_ns();
            black_box(run(iters));
            let dt = (thread_ns() - t0) as f64 * 1e-9;
            (iters * flops_per_iter) as f64 / dt / 1e9
        })
        .collect();
    rates.sort_by(f64::total_cmp);
    (rates[6], rates[3])
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// Independent chains per case: enough for 2 FMA units of latency up to 6.
    pub const CHAINS: usize = 12;

    /// `iters` trips of `CHAINS` 8-lane FMAs.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn avx2(iters: u64, m: f32, a: f32) -> f32 {
        let (mv, av) = (_mm256_set1_ps(m), _mm256_set1_ps(a));
        let mut acc = [_mm256_setzero_ps(); CHAINS];
        for (i, v) in acc.iter_mut().enumerate() {
            *v = _mm256_set1_ps(i as f32);
        }
        for _ in 0..iters {
            for v in acc.iter_mut() {
                *v = _mm256_fmadd_ps(*v, mv, av);
            }
        }
        let mut s = _mm256_setzero_ps();
        for v in acc {
            s = _mm256_add_ps(s, v);
        }
        _mm256_cvtss_f32(s)
    }

    /// `iters` trips of `CHAINS` 16-lane FMAs.
    ///
    /// # Safety
    /// The CPU has AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn avx512(iters: u64, m: f32, a: f32) -> f32 {
        let (mv, av) = (_mm512_set1_ps(m), _mm512_set1_ps(a));
        let mut acc = [_mm512_setzero_ps(); CHAINS];
        for (i, v) in acc.iter_mut().enumerate() {
            *v = _mm512_set1_ps(i as f32);
        }
        for _ in 0..iters {
            for v in acc.iter_mut() {
                *v = _mm512_fmadd_ps(*v, mv, av);
            }
        }
        let mut s = _mm512_setzero_ps();
        for v in acc {
            s = _mm512_add_ps(s, v);
        }
        _mm512_reduce_add_ps(s)
    }
}

fn main() {
    let mut seconds = 0.5;
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--seconds") {
        seconds = args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .expect("--seconds takes a number");
    }
    println!("cpu: {}", cpu_model());
    #[cfg(target_arch = "x86_64")]
    {
        let (m, a) = (black_box(0.999_999f32), black_box(1e-6f32));
        let chains = x86::CHAINS as u64;
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: AVX2 and FMA are present (checked just above).
            let (best, med) = measure(seconds, chains * 16, &|n| unsafe { x86::avx2(n, m, a) });
            println!("fma_peak/avx2_fma_8lane: best {best:.1} GFLOP/s, median {med:.1} GFLOP/s (one thread)");
        } else {
            println!("fma_peak/avx2_fma_8lane: not measured (no AVX2 + FMA)");
        }
        if is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F is present (checked just above).
            let (best, med) = measure(seconds, chains * 32, &|n| unsafe { x86::avx512(n, m, a) });
            println!("fma_peak/avx512f_16lane: best {best:.1} GFLOP/s, median {med:.1} GFLOP/s (one thread)");
        } else {
            println!("fma_peak/avx512f_16lane: not measured (no AVX-512F)");
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("fma_peak: no case for this architecture");
}
