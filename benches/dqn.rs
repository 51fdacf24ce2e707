//! DQN policy bank: one training step of the whole bank and the greedy forward.
//!
//! A step is what LPOPL does per environment step: the target bank's forward pass
//! on s′ (all members), then the online bank's forward on s, backward and Adam.
//! Run with `cargo bench --bench dqn` (or `-- train_step/threads1/300` for one
//! case). K covers the paper's task sets (27) up to a set of 600 sub-tasks, on one
//! thread and two; criterion's throughput line is GFLOP/s ("Gelem/s"). The FLOP
//! count per step and the memory the two banks hold are printed to stderr.
//!
//! On a shared machine wall time counts the time other jobs hold the core; with
//! `LPOPL_BENCH_CLOCK=cpu` the train steps are timed by the CPU time of this
//! process's threads instead (Linux, `/proc/self/task/*/schedstat`), which for two
//! threads is their sum, not the step's wall time.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lpopl::learn::{Bank, BankConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const F: usize = 80;
const A: usize = 4;
const B: usize = 32;
const HIDDEN: [usize; 2] = [64, 64];

/// FLOPs of one step (2·m·n·k per matrix product; the sparse output-layer
/// backward counted as its dense equivalent).
fn flops_per_step(k: usize) -> u64 {
    let mut widths = vec![F];
    widths.extend(HIDDEN);
    widths.push(A);
    let fwd: usize = widths.windows(2).map(|w| 2 * B * w[0] * w[1]).sum();
    // backward: dW for every layer, dX for every layer but the first
    let bwd: usize = widths
        .windows(2)
        .enumerate()
        .map(|(l, w)| 2 * B * w[0] * w[1] * if l == 0 { 1 } else { 2 })
        .sum();
    (k * (2 * fwd + bwd)) as u64
}

/// Nanoseconds all threads of this process have run (Linux's schedstat).
fn cpu_ns() -> u64 {
    let tasks = std::fs::read_dir("/proc/self/task").expect("/proc/self/task");
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

fn bench_train(c: &mut Criterion) {
    let cpu_clock = std::env::var("LPOPL_BENCH_CLOCK").is_ok_and(|v| v == "cpu");
    let mut group = c.benchmark_group("train_step");
    for threads in [1, 2] {
        for k in [27, 100, 300, 600] {
            let cfg = BankConfig {
                hidden: HIDDEN.to_vec(),
                threads,
                ..BankConfig::default()
            };
            let mut online = Bank::new(cfg.clone(), k, F, A, 1).unwrap();
            let mut target = Bank::new(cfg, k, F, A, 2).unwrap();
            target.copy_from(&online);
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let s: Vec<f32> = (0..B * F).map(|_| rng.random_range(0.0..1.0)).collect();
            let s2: Vec<f32> = (0..B * F).map(|_| rng.random_range(0.0..1.0)).collect();
            let actions: Vec<u32> = (0..B).map(|_| rng.random_range(0..A as u32)).collect();
            let mut targets = vec![0.0f32; k * B];
            let flops = flops_per_step(k);
            // One step first, so that the online bank holds its gradients and moments.
            online.train_step(&s, &actions, &targets, B);
            eprintln!(
                "train_step k={k} threads={threads}: {:.1} MFLOP per step; memory {:.1} MB \
                 (online {:.1} MB: parameters, both Adam moments, one gradient, scratch; \
                 target {:.1} MB)",
                flops as f64 / 1e6,
                (online.memory_bytes() + target.memory_bytes()) as f64 / 1e6,
                online.memory_bytes() as f64 / 1e6,
                target.memory_bytes() as f64 / 1e6,
            );
            group.throughput(Throughput::Elements(flops));
            group.bench_function(BenchmarkId::new(format!("threads{threads}"), k), |bch| {
                let mut step = || {
                    let q2 = target.forward_batch(&s2, B);
                    for (t, row) in targets.iter_mut().zip(q2.chunks_exact(A)) {
                        *t = 0.9 * row.iter().copied().fold(f32::MIN, f32::max);
                    }
                    black_box(online.train_step(&s, &actions, &targets, B))
                };
                if cpu_clock {
                    bch.iter_custom(|iters| {
                        let t0 = cpu_ns();
                        for _ in 0..iters {
                            step();
                        }
                        std::time::Duration::from_nanos(cpu_ns() - t0)
                    })
                } else {
                    bch.iter(step)
                }
            });
        }
    }
    group.finish();
}

fn bench_forward_one(c: &mut Criterion) {
    let mut bank = Bank::new(BankConfig::default(), 27, F, A, 1).unwrap();
    let x: Vec<f32> = (0..F).map(|i| (i % 7) as f32 / 7.0).collect();
    let mut out = [0.0f32; A];
    c.bench_function("forward_one/k27_f80", |b| {
        b.iter(|| {
            bank.forward_one(black_box(13), black_box(&x), &mut out);
            black_box(out[0])
        })
    });
}

criterion_group!(benches, bench_train, bench_forward_one);
criterion_main!(benches);
