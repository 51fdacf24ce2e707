//! The shared-torso DQN learner's step at LetterWorld's shape
//! (`cargo bench --bench shared_dqn`), beside the same step in PyTorch
//! (`benches/torch_shared_dqn.py`): K = 150 heads of 4 actions over a 637-float
//! observation with 26 ones (LetterWorld's agent-centric one-hot), a minibatch of
//! 32, on one thread, and the default case on two as well.
//!
//! One iteration is one environment step of a learner that trains every step:
//! the transition recorded, then a minibatch sampled from the buffer, the target
//! network's forward pass on s′ and every member's target from a successor table,
//! the online network's forward pass, the masked loss's backward pass and Adam
//! (and every 100 steps the target copy). Cases: the torso `[64, 64]`,
//! `[128, 128]`, `[256, 256]` (the default) and `[512, 512]` with the input layer
//! as a sum of weight rows (`sparse`), and the default torso with it as a matrix
//! product (`dense`), all on one thread (`threads1/…`), and the default case
//! on two (`threads2/256x256/sparse`). Criterion's throughput line is GFLOP/s ("Gelem/s"), the
//! products counted as dense (the sparse input layer as its dense equivalent).
//!
//! On a shared machine wall time counts the time other jobs hold the core; with
//! `LPOPL_BENCH_CLOCK=cpu` each step is timed by this thread's CPU time instead
//! (on two threads, by the process's: the sum of both threads', not the step's
//! wall time).

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lpopl::learn::shared::{FirstLayer, SharedDqnConfig, SharedDqnQ};
use lpopl::learn::{Member, Next, Obs, QFunctions, Successors};
use lpopl::ltl::Label;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// The CPU's name from the shared module.
#[allow(dead_code)]
mod common;

const F: usize = 637;
const ONES: usize = 26;
const A: usize = 4;
const K: usize = 150;
const B: usize = 32;
const CLASSES: usize = 16;
const STATES: usize = 2_000;

/// FLOPs of one step: the target's forward pass, the online forward pass and
/// its backward pass (dW of every layer, dX of every layer but the first).
fn flops_per_step(torso: &[usize]) -> u64 {
    let mut widths = vec![F];
    widths.extend_from_slice(torso);
    widths.push(K * A);
    let fwd: usize = widths.windows(2).map(|w| 2 * B * w[0] * w[1]).sum();
    let bwd: usize = widths
        .windows(2)
        .enumerate()
        .map(|(l, w)| 2 * B * w[0] * w[1] * if l == 0 { 1 } else { 2 })
        .sum();
    (2 * fwd + bwd) as u64
}

/// This thread's CPU time in nanoseconds (`CLOCK_THREAD_CPUTIME_ID`, exact, where
/// schedstat's figure is only brought up to date at the scheduler's ticks).
#[cfg(target_os = "linux")]
fn thread_cpu_ns() -> u64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to write.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

/// Elsewhere, the shared module's clock.
#[cfg(not(target_os = "linux"))]
fn thread_cpu_ns() -> u64 {
    common::thread_ns()
}

/// The CPU time of all of this process's threads in nanoseconds.
#[cfg(target_os = "linux")]
fn process_cpu_ns() -> u64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to write.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

/// Elsewhere, the shared module's clock (this thread's only).
#[cfg(not(target_os = "linux"))]
fn process_cpu_ns() -> u64 {
    common::thread_ns()
}

/// Observations of `ONES` ones at random places.
fn observations(rng: &mut ChaCha8Rng) -> Vec<Vec<f32>> {
    (0..STATES)
        .map(|_| {
            let mut x = vec![0.0; F];
            let mut set = 0;
            while set < ONES {
                let i = rng.random_range(0..F);
                if x[i] == 0.0 {
                    x[i] = 1.0;
                    set += 1;
                }
            }
            x
        })
        .collect()
}

/// A successor table of reach and reach-avoid primitives' shape: on most classes
/// a member stays, on some it is done or failed, on some it moves to another.
fn successors(rng: &mut ChaCha8Rng) -> Successors {
    Successors::from_fn(K, CLASSES, |m, _| match rng.random_range(0..8) {
        0 => Next::True,
        1 => Next::False,
        2 => Next::Member(rng.random_range(0..K)),
        _ => Next::Member(m),
    })
}

fn obs(x: &[f32]) -> Obs<'_> {
    Obs {
        state: 0,
        label: Label::EMPTY,
        features: x,
    }
}

fn bench_step(c: &mut Criterion) {
    let cpu_clock = std::env::var("LPOPL_BENCH_CLOCK").is_ok_and(|v| v == "cpu");
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let xs = observations(&mut rng);
    let succ = successors(&mut rng);
    let mut group = c.benchmark_group("shared_dqn_step");
    let cases = [
        (vec![64, 64], FirstLayer::Sparse, 1),
        (vec![128, 128], FirstLayer::Sparse, 1),
        (vec![256, 256], FirstLayer::Sparse, 1),
        (vec![256, 256], FirstLayer::Sparse, 2),
        (vec![256, 256], FirstLayer::Dense, 1),
        (vec![512, 512], FirstLayer::Sparse, 1),
    ];
    for (torso, first_layer, threads) in cases {
        let cfg = SharedDqnConfig {
            torso: torso.clone(),
            first_layer,
            learning_starts: 0,
            threads,
            ..SharedDqnConfig::default()
        };
        let clock = if threads == 1 {
            thread_cpu_ns
        } else {
            process_cpu_ns
        };
        let mut q = SharedDqnQ::new(cfg, succ.clone(), F, A, 1).unwrap();
        let params = q.num_params();
        let mut at = 0usize;
        let mut step = || {
            let (s, s2) = (&xs[at % STATES], &xs[(at + 1) % STATES]);
            let class = (at % CLASSES) as u32;
            q.record(&obs(s), at % A, &obs(s2), class, Member(0));
            q.update(Member(0));
            at += 1;
            black_box(q.last_loss())
        };
        for _ in 0..B {
            step();
        }
        let name = format!(
            "{}/{}",
            torso
                .iter()
                .map(|w| w.to_string())
                .collect::<Vec<_>>()
                .join("x"),
            if first_layer == FirstLayer::Dense {
                "dense"
            } else {
                "sparse"
            }
        );
        eprintln!(
            "{name}: {} parameters, {:.1} MFLOP per step",
            params,
            flops_per_step(&torso) as f64 / 1e6
        );
        group.throughput(Throughput::Elements(flops_per_step(&torso)));
        let id = BenchmarkId::new(format!("threads{threads}"), name);
        group.bench_function(id, |bch| {
            if cpu_clock {
                bch.iter_custom(|iters| {
                    let t0 = clock();
                    for _ in 0..iters {
                        step();
                    }
                    std::time::Duration::from_nanos(clock() - t0)
                })
            } else {
                bch.iter(&mut step)
            }
        });
    }
    group.finish();
    println!("cpu: {}", common::cpu_model());
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
