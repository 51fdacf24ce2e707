//! The SAC bank's training step (`cargo bench --bench sac [K ...] [n=N]`), beside
//! the same step in PyTorch (`benches/torch_sac.py --k K --n N`): K members (27
//! unless given) over N features (20 unless given; the zones world's random
//! layouts are K = 20, N = 68: `cargo bench --bench sac -- 20 n=68`) and D action
//! dimensions, hidden layers 64, 64, a minibatch of 64 shared by all members, each
//! member bootstrapping from its successor (a chain: member m's successor is m + 1
//! on class 1, its formula becomes true on class 2, stays m on class 0).
//!
//! A step is what LPOPL-SAC does per environment step: every member's soft value
//! at s′ (actor sample, both target critics), then per member the critics' loss
//! and Adam, the actor's loss through the updated critics and Adam, the
//! temperature and the Polyak average. Hand-timed (the median of `REPEATS`
//! timings of about `SECONDS` each), by wall time and by this process's CPU time
//! (all its threads, `/proc/self/stat`, 10 ms ticks), since the machine may be
//! shared. Prints one line per case and the CPU's name.

use std::time::Instant;

use lpopl::learn::sac::{SacBank, SacBatch, SacConfig};
use lpopl::learn::{Next, Successors};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// The CPU's name from the shared module (its thread clock is for one-thread benches).
#[allow(dead_code)]
mod common;

const D: usize = 2;
const B: usize = 64;
const REPEATS: usize = 5;
const SECONDS: f64 = 1.5;

/// Nanoseconds of CPU time this process has used, its exited threads included
/// (`/proc/self/stat`'s utime + stime, at 100 ticks a second): a two-thread step
/// spawns its second thread per step, so summing the live threads would miss it.
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // The fields after the command's closing parenthesis; utime and stime
            // are the 14th and 15th of the line, the 12th and 13th after it.
            let rest = &s[s.rfind(')')? + 2..];
            let f: Vec<&str> = rest.split_whitespace().collect();
            let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
            Some(ticks * 10_000_000)
        })
        .unwrap_or(0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ks: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let n_features = args
        .iter()
        .find_map(|a| a.strip_prefix("n=")?.parse::<usize>().ok())
        .unwrap_or(20);
    let ks = if ks.is_empty() { vec![27] } else { ks };
    println!("cpu: {}", common::cpu_model());
    for threads in [1, 2] {
        for &k in &ks {
            let cfg = SacConfig {
                threads,
                batch: B,
                ..SacConfig::default()
            };
            let mut bank = SacBank::new(&cfg, k, n_features, D, 1).expect("a bank");
            let succ = Successors::from_fn(k, 3, |m, c| match c {
                0 => Next::Member(m),
                1 if m + 1 < k => Next::Member(m + 1),
                1 => Next::True,
                _ => Next::True,
            });
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let mut v = |n: usize, lo: f32, hi: f32| -> Vec<f32> {
                (0..n).map(|_| rng.random_range(lo..hi)).collect()
            };
            let batch = SacBatch {
                s: v(B * n_features, -1.0, 1.0),
                a: v(B * D, -1.0, 1.0),
                s2: v(B * n_features, -1.0, 1.0),
                class: (0..B).map(|j| (j % 3) as u32).collect(),
            };
            for _ in 0..20 {
                bank.train_step(&batch, &succ, 0.9);
            }
            let (mut wall, mut cpu) = (Vec::new(), Vec::new());
            for _ in 0..REPEATS {
                let (t0, c0, mut n) = (Instant::now(), cpu_ns(), 0u32);
                while t0.elapsed().as_secs_f64() < SECONDS {
                    std::hint::black_box(bank.train_step(&batch, &succ, 0.9));
                    n += 1;
                }
                wall.push(t0.elapsed().as_secs_f64() * 1e3 / f64::from(n));
                cpu.push((cpu_ns() - c0) as f64 / 1e6 / f64::from(n));
            }
            let median = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            println!(
                "lpopl sac train_step k={k} n={n_features} d={D} batch={B} threads={threads}: \
                 {:.3} ms wall, {:.3} ms cpu (median of {REPEATS})",
                median(&mut wall),
                median(&mut cpu)
            );
        }
    }
}
