//! The bank's matrix products, one at a time, on every kernel this CPU can run:
//! lpopl's own paths (`avx512`, `avx2`, `portable` = `matrixmultiply`) and the
//! `gemm` crate (its own run-time dispatch; built without its `x86-v4` feature,
//! so it takes AVX2 + FMA on x86-64 and NEON on ARM), all on one thread.
//!
//! The shapes are a training step's, batch 32, layers 80 → 64 → 64 → 4:
//! the forward products `X·W₀` (32×80×64), `H₀·W₁` (32×64×64), `H₁·W₂` (32×64×4),
//! and the backward ones `Xᵀ·dZ₀` (80×32×64, A read transposed in place),
//! `H₀ᵀ·dZ₁` (64×32×64, likewise) and `dZ₁·W₁ᵀ` (32×64×64, with `W₁ᵀ` copied
//! out first, as the step does). The output layer's backward pass is not a
//! product (one error per row), so it is not here.
//!
//! Run with `cargo bench --bench kernels` (`-- --seconds 0.5` per timing; the
//! default is 0.2). Prints the CPU model, then per shape and kernel the median
//! and best of five timings in GFLOP/s (2·m·k·n per product), each timed by this
//! thread's CPU time (Linux, `/proc/thread-self/schedstat`), and the ratio of the
//! median to the fastest kernel's on that shape.

mod common;
use common::{cpu_model, thread_ns};
use lpopl::learn::kernels::{gemm_on, Kernel};
use std::hint::black_box;

/// One product: C (m×n, row stride n) ← A (m×k, strides rsa, csa) · B (k×n,
/// row-major).
#[derive(Clone, Copy)]
struct Shape {
    name: &'static str,
    m: usize,
    k: usize,
    n: usize,
    a_transposed: bool,
}

const SHAPES: [Shape; 6] = [
    Shape {
        name: "fwd X·W0",
        m: 32,
        k: 80,
        n: 64,
        a_transposed: false,
    },
    Shape {
        name: "fwd H0·W1",
        m: 32,
        k: 64,
        n: 64,
        a_transposed: false,
    },
    Shape {
        name: "fwd H1·W2",
        m: 32,
        k: 64,
        n: 4,
        a_transposed: false,
    },
    Shape {
        name: "bwd Xt·dZ0",
        m: 80,
        k: 32,
        n: 64,
        a_transposed: true,
    },
    Shape {
        name: "bwd H0t·dZ1",
        m: 64,
        k: 32,
        n: 64,
        a_transposed: true,
    },
    Shape {
        name: "bwd dZ1·W1t",
        m: 32,
        k: 64,
        n: 64,
        a_transposed: false,
    },
];

#[derive(Clone, Copy, PartialEq)]
enum Which {
    Lpopl(Kernel),
    GemmCrate,
}

impl Which {
    fn label(self) -> String {
        match self {
            Which::Lpopl(Kernel::Portable) => "matrixmultiply".into(),
            Which::Lpopl(k) => format!("lpopl {}", k.name()),
            Which::GemmCrate => "gemm crate".into(),
        }
    }
}

fn run(w: Which, s: Shape, a: &[f32], b: &[f32], c: &mut [f32]) {
    let (rsa, csa) = if s.a_transposed { (1, s.m) } else { (s.k, 1) };
    match w {
        Which::Lpopl(kernel) => gemm_on(kernel, s.m, s.k, s.n, a, rsa, csa, b, s.n, 1, c, s.n),
        // SAFETY: the views lie inside `a`, `b` and `c` (sized for the shape by
        // the caller), and `c` does not overlap them.
        Which::GemmCrate => unsafe {
            gemm::gemm(
                s.m,
                s.n,
                s.k,
                c.as_mut_ptr(),
                1,
                s.n as isize,
                false,
                a.as_ptr(),
                csa as isize,
                rsa as isize,
                b.as_ptr(),
                1,
                s.n as isize,
                0.0,
                1.0,
                false,
                false,
                false,
                gemm::Parallelism::None,
            )
        },
    }
}

fn main() {
    let mut seconds = 0.2;
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--seconds") {
        seconds = args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .expect("--seconds takes a number");
    }
    println!("cpu: {}", cpu_model());
    let mut kernels: Vec<Which> = Kernel::ALL
        .into_iter()
        .filter(|k| k.available())
        .map(Which::Lpopl)
        .collect();
    kernels.push(Which::GemmCrate);
    for s in SHAPES {
        let a: Vec<f32> = (0..s.m * s.k)
            .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
            .collect();
        let b: Vec<f32> = (0..s.k * s.n)
            .map(|i| ((i * 104_729) % 1000) as f32 / 1000.0 - 0.5)
            .collect();
        let mut c = vec![0.0f32; s.m * s.n];
        let flops = 2 * s.m * s.k * s.n;
        let mut rows = Vec::new();
        for &w in &kernels {
            // Calibrate the repetitions to about `seconds` per timing.
            let mut reps = 256u64;
            loop {
                let t0 = thread_ns();
                for _ in 0..reps {
                    run(w, s, black_box(&a), black_box(&b), black_box(&mut c));
                }
                let dt = (thread_ns() - t0) as f64 * 1e-9;
                if dt > seconds / 8.0 {
                    reps = ((reps as f64) * seconds / dt).max(1.0) as u64;
                    break;
                }
                reps *= 4;
            }
            let mut rates: Vec<f64> = (0..5)
                .map(|_| {
                    let t0 = thread_ns();
                    for _ in 0..reps {
                        run(w, s, black_box(&a), black_box(&b), black_box(&mut c));
                    }
                    let dt = (thread_ns() - t0) as f64 * 1e-9;
                    (reps as f64 * flops as f64) / dt / 1e9
                })
                .collect();
            rates.sort_by(f64::total_cmp);
            rows.push((w, rates[2], rates[4]));
        }
        let top = rows.iter().map(|r| r.1).fold(0.0, f64::max);
        for (w, med, best) in rows {
            println!(
                "kernels/{} ({}x{}x{}): {:<16} median {med:6.1} GFLOP/s, best {best:6.1}, {:.2}x the fastest",
                s.name,
                s.m,
                s.k,
                s.n,
                w.label(),
                med / top
            );
        }
    }
}
