//! The SAC bank's gradients against finite differences of its losses, the
//! successor bootstrap on a hand-made two-member case, and determinism.
// Loops over an index that walks several parallel arrays at once read more
// plainly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use super::*;
use crate::learn::Next;

const N: usize = 3;
const D: usize = 2;
const B: usize = 5;

fn cfg(threads: usize) -> SacConfig {
    SacConfig {
        hidden: vec![6, 5],
        batch: B,
        threads,
        ..SacConfig::default()
    }
}

fn batch(seed: u64, classes: &[u32]) -> SacBatch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut f = |n: usize, lo: f32, hi: f32| -> Vec<f32> {
        (0..n).map(|_| rng.random_range(lo..hi)).collect()
    };
    SacBatch {
        s: f(B * N, -1.0, 1.0),
        a: f(B * D, -0.9, 0.9),
        s2: f(B * N, -1.0, 1.0),
        class: classes.to_vec(),
    }
}

/// Two members: member 0 moves on to member 1 on class 0 and fails on class 1;
/// member 1 is satisfied on class 0 and stays on class 1.
fn two() -> Successors {
    Successors::from_fn(2, 2, |m, c| match (m, c) {
        (0, 0) => Next::Member(1),
        (0, _) => Next::False,
        (_, 0) => Next::True,
        _ => Next::Member(1),
    })
}

/// The inputs of a step of `bank` on `batch`, with fresh noise and the soft
/// values computed (as `train_step` prepares them).
fn prepare(bank: &mut SacBank, batch: &SacBatch) {
    let nd = bank.k * B * D;
    fill_normal(&mut bank.rng, &mut bank.noise2[..nd]);
    fill_normal(&mut bank.rng, &mut bank.noise[..nd]);
    bank.compute_values(&batch.s2, B);
}

fn step_in<'a>(bank: &'a SacBank, batch: &'a SacBatch, succ: &'a Successors) -> StepIn<'a> {
    StepIn {
        batch,
        b: B,
        values: &bank.values,
        noise: &bank.noise,
        successors: succ,
        gamma: 0.9,
        adam: AdamStep {
            grad_scale: 1.0,
            lr_t: 0.0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        },
        tau: 0.005,
        target_entropy: -(D as f32),
        kernel: Kernel::chosen(),
    }
}

/// Member 0's three losses, recomputed from the forward passes alone (in f64
/// over the f32 outputs), with the targets' values as given.
fn losses(part: &MemberNets, inp: &StepIn) -> (f64, f64, f64) {
    let (lo, hi) = (-20.0, 2.0);
    let kernel = inp.kernel;
    let noise = &inp.noise[..B * D];
    let s = &mut Scratch::new(part, B);
    part.sample(s, kernel, &inp.batch.s, B, noise, lo, hi);
    let logp: Vec<f64> = s.logp[..B].iter().map(|&v| f64::from(v)).collect();
    let act = s.act[..B * D].to_vec();
    let alpha = f64::from(part.log_alpha).exp();
    let mean_logp = logp.iter().sum::<f64>() / B as f64;
    let l_alpha = -f64::from(part.log_alpha) * (mean_logp + f64::from(inp.target_entropy));
    let y: Vec<f64> = (0..B)
        .map(|j| match inp.successors.get(0, inp.batch.class[j]) {
            Next::True => 1.0,
            Next::False => 0.0,
            Next::Member(t) => f64::from(inp.gamma) * f64::from(inp.values[t * B + j]),
        })
        .collect();
    MemberNets::join(&mut s.sa, &inp.batch.s, &inp.batch.a, N, D, B);
    let mut l_critic = 0.0;
    for i in 0..2 {
        part.q[i].forward(kernel, &s.sa, B, &mut s.q[i]);
        for j in 0..B {
            let e = f64::from(s.q[i].out()[j]) - y[j];
            l_critic += 0.5 * e * e / B as f64;
        }
    }
    MemberNets::join(&mut s.sa, &inp.batch.s, &act, N, D, B);
    let mut l_actor = 0.0;
    let mut qs = [vec![0.0f32; B], vec![0.0; B]];
    for i in 0..2 {
        part.q[i].forward(kernel, &s.sa, B, &mut s.q[i]);
        qs[i] = s.q[i].out()[..B].to_vec();
    }
    for j in 0..B {
        let minq = f64::from(qs[0][j].min(qs[1][j]));
        l_actor += (alpha * logp[j] - minq) / B as f64;
    }
    (l_critic, l_actor, l_alpha)
}

/// Checks `analytic` against central differences of `loss` in each of the `n`
/// parameters that `nudge(i, h)` moves by h.
fn check(
    name: &str,
    analytic: &[f32],
    n: usize,
    mut nudge: impl FnMut(usize, f32),
    mut loss: impl FnMut() -> f64,
) {
    // Small enough that few ReLU units switch within ±h, large enough that the
    // f32 forward passes' rounding stays far below the tolerance.
    let h = 3e-4f32;
    let mut worst = 0.0f64;
    let mut checked = 0;
    for i in 0..n {
        nudge(i, h);
        let up = loss();
        nudge(i, -2.0 * h);
        let down = loss();
        nudge(i, h);
        let fd = (up - down) / (2.0 * f64::from(h));
        let a = f64::from(analytic[i]);
        let err = (fd - a).abs();
        // A ReLU kink or a min switch inside ±h spoils the difference, not the
        // gradient: those few are let through, counted below.
        if err > 2e-4 + 0.03 * a.abs() {
            worst = worst.max(err);
            continue;
        }
        checked += 1;
    }
    assert!(
        checked * 10 >= n * 9,
        "{name}: only {checked} of {n} gradient entries agree with finite differences (worst error {worst})"
    );
}

fn bank_and_batch() -> (SacBank, SacBatch, Successors) {
    let mut bank = SacBank::new(&cfg(1), 2, N, D, 7).unwrap();
    // A temperature other than 1 so that α's terms are not hidden.
    bank.members[0].log_alpha = -0.7;
    bank.members[1].log_alpha = 0.3;
    let b = batch(3, &[0, 1, 0, 1, 0]);
    (bank, b, two())
}

#[test]
fn the_critic_gradient_matches_finite_differences() {
    let (mut bank, b, succ) = bank_and_batch();
    prepare(&mut bank, &b);
    let (mut part, mut s) = (bank.members[0].clone(), bank.team.states()[0].clone());
    let inp = step_in(&bank, &b, &succ);
    part.step(&mut s, 0, &inp, -20.0, 2.0, false);
    for i in 0..2 {
        let analytic = s.q[i].grad.clone();
        let n = part.q[i].stride;
        let cell = std::cell::RefCell::new(part.clone());
        check(
            &format!("critic {i}"),
            &analytic,
            n,
            |k, h| cell.borrow_mut().q[i].params[k] += h,
            || losses(&cell.borrow(), &inp).0,
        );
    }
}

#[test]
fn the_actor_gradient_matches_finite_differences() {
    let (mut bank, b, succ) = bank_and_batch();
    prepare(&mut bank, &b);
    let (mut part, mut s) = (bank.members[0].clone(), bank.team.states()[0].clone());
    let inp = step_in(&bank, &b, &succ);
    part.step(&mut s, 0, &inp, -20.0, 2.0, false);
    let analytic = s.actor.grad.clone();
    assert!(analytic.iter().any(|&g| g != 0.0));
    let n = part.actor.stride;
    let cell = std::cell::RefCell::new(part);
    check(
        "actor",
        &analytic,
        n,
        |k, h| cell.borrow_mut().actor.params[k] += h,
        || losses(&cell.borrow(), &inp).1,
    );
}

#[test]
fn the_temperature_gradient_matches_finite_differences() {
    let (mut bank, b, succ) = bank_and_batch();
    prepare(&mut bank, &b);
    let (mut part, mut s) = (bank.members[0].clone(), bank.team.states()[0].clone());
    let inp = step_in(&bank, &b, &succ);
    part.step(&mut s, 0, &inp, -20.0, 2.0, false);
    let analytic = [s.g_alpha];
    let cell = std::cell::RefCell::new(part);
    check(
        "alpha",
        &analytic,
        1,
        |_, h| cell.borrow_mut().log_alpha += h,
        || losses(&cell.borrow(), &inp).2,
    );
}

#[test]
fn a_member_bootstraps_from_its_successors_soft_value() {
    let (mut bank, b, succ) = bank_and_batch();
    prepare(&mut bank, &b);
    let inp = step_in(&bank, &b, &succ);
    // Member 1's soft value at s′, recomputed by hand from its own actor, its
    // target critics and its α, with the same noise.
    let (one, s) = (&bank.members[1], &mut bank.team.states()[0].clone());
    let noise2 = &bank.noise2[B * D..2 * B * D];
    one.sample(s, inp.kernel, &b.s2, B, noise2, -20.0, 2.0);
    let (logp, act) = (s.logp.clone(), s.act.clone());
    MemberNets::join(&mut s.sa, &b.s2, &act, N, D, B);
    one.target[0].forward(inp.kernel, &s.sa, B, &mut s.q[0]);
    one.target[1].forward(inp.kernel, &s.sa, B, &mut s.q[1]);
    let alpha1 = 0.3f32.exp();
    for j in 0..B {
        let v = s.q[0].out()[j].min(s.q[1].out()[j]) - alpha1 * logp[j];
        assert!(
            (bank.values[B + j] - v).abs() < 1e-5,
            "{} vs {v}",
            bank.values[B + j]
        );
    }
    // The targets: member 0 on class 0 reads γ·V_1, on class 1 it fails (0);
    // member 1 reaches 1 on class 0 and reads its own soft value on class 1.
    for (m, expect) in [
        (
            0,
            [
                0.9 * bank.values[B],
                0.0,
                0.9 * bank.values[B + 2],
                0.0,
                0.9 * bank.values[B + 4],
            ],
        ),
        (
            1,
            [
                1.0,
                0.9 * bank.values[B + 1],
                1.0,
                0.9 * bank.values[B + 3],
                1.0,
            ],
        ),
    ] {
        bank.members[m].clone().step(s, m, &inp, -20.0, 2.0, false);
        assert_eq!(&s.y[..B], &expect, "member {m}");
    }
    // And the critic of member 0 trained alone on class-0 transitions moves
    // towards γ·V_1.
    let mut bank = SacBank::new(&SacConfig { lr: 1e-2, ..cfg(1) }, 2, N, D, 7).unwrap();
    let b0 = batch(4, &[0; B]);
    let v = |bank: &mut SacBank| {
        prepare(bank, &b0);
        let inp = step_in(bank, &b0, &succ);
        let (mut part, mut s) = (bank.members[0].clone(), bank.team.states()[0].clone());
        part.step(&mut s, 0, &inp, -20.0, 2.0, false);
        let q = s.q[0].out()[..B].to_vec();
        let y = s.y[..B].to_vec();
        q.iter()
            .zip(&y)
            .map(|(q, y)| f64::from((q - y).abs()))
            .sum::<f64>()
    };
    let before = v(&mut bank);
    for _ in 0..200 {
        bank.train_step(&b0, &succ, 0.9);
    }
    let after = v(&mut bank);
    assert!(after < before * 0.5, "|Q − y| {before} → {after}");
}

#[test]
fn a_member_satisfied_on_every_transition_learns_the_value_1() {
    let succ = two();
    let mut bank = SacBank::new(&SacConfig { lr: 3e-3, ..cfg(1) }, 2, N, D, 1).unwrap();
    let b = batch(5, &[0; B]);
    for _ in 0..300 {
        bank.train_step(&b, &succ, 0.9);
    }
    let (k, s) = (Kernel::chosen(), &mut bank.team.states()[0].clone());
    MemberNets::join(&mut s.sa, &b.s, &b.a, N, D, B);
    bank.members[1].q[0].forward(k, &s.sa, B, &mut s.q[0]);
    for &q in &s.q[0].out()[..B] {
        assert!((q - 1.0).abs() < 0.05, "member 1's Q {q}, its target 1");
    }
}

/// Three members in a chain: on class 0, member m goes on to member m + 1 and
/// the last one is satisfied; on class 1 every member fails.
fn chain_of_three() -> Successors {
    Successors::from_fn(3, 2, |m, c| match (m, c) {
        (2, 0) => Next::True,
        (m, 0) => Next::Member(m + 1),
        _ => Next::False,
    })
}

#[test]
fn one_and_two_threads_train_alike_and_a_saved_bank_resumes_bit_for_bit() {
    let succ = chain_of_three();
    let b = batch(9, &[0, 1, 1, 0, 0]);
    let run = |threads: usize, steps: usize| {
        let mut bank = SacBank::new(&cfg(threads), 3, N, D, 11).unwrap();
        let mut last = SacLosses::default();
        for _ in 0..steps {
            last = bank.train_step(&b, &succ, 0.9);
        }
        (bank, last)
    };
    let (one, l1) = run(1, 20);
    let (two, l2) = run(2, 20);
    assert_eq!(l1, l2);
    let mut b1 = Vec::new();
    let mut b2 = Vec::new();
    one.save(&mut b1).unwrap();
    two.save(&mut b2).unwrap();
    assert_eq!(b1, b2, "the same bytes whatever the threads");
    // Save at 10, go on to 20 from the bytes.
    let (mut half, _) = run(1, 10);
    let mut bytes = Vec::new();
    half.save(&mut bytes).unwrap();
    let mut resumed = SacBank::new(&cfg(1), 3, N, D, 999).unwrap();
    resumed.load(&mut &bytes[..]).unwrap();
    let mut last = SacLosses::default();
    for _ in 0..10 {
        last = resumed.train_step(&b, &succ, 0.9);
        half.train_step(&b, &succ, 0.9);
    }
    assert_eq!(last, l1);
    let mut b3 = Vec::new();
    resumed.save(&mut b3).unwrap();
    assert_eq!(b3, b1);
    // A bank of another shape is refused.
    let mut other = SacBank::new(&cfg(1), 2, N, D, 0).unwrap();
    assert!(other.load(&mut &bytes[..]).is_err());
}

/// Every path this CPU can run trains as the portable one: the same losses and
/// the same saved bytes, bit for bit on a CPU with FMA (the products and the
/// element-wise loops compute the same floats on every path), on 1 and 2 threads.
#[test]
fn every_kernel_path_trains_as_the_portable_one() {
    let has_fma = crate::learn::kernels::cpu_has_fma();
    let succ = chain_of_three();
    let b = batch(4, &[0, 1, 0, 0, 1]);
    let run = |kernel: Kernel, threads: usize| {
        let mut bank = SacBank::new(&cfg(threads), 3, N, D, 5).unwrap();
        bank.kernel = kernel;
        let mut losses = Vec::new();
        for _ in 0..12 {
            losses.push(bank.train_step(&b, &succ, 0.9));
        }
        let mut bytes = Vec::new();
        bank.save(&mut bytes).unwrap();
        (losses, bytes)
    };
    let paths: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.available()).collect();
    eprintln!("SAC step paths tested on this CPU: {paths:?}");
    for threads in [1, 2] {
        let want = run(Kernel::Portable, threads);
        for &kernel in &paths {
            let got = run(kernel, threads);
            if has_fma {
                assert_eq!(got, want, "{kernel:?} threads={threads}");
            } else {
                for (g, w) in got.0.iter().zip(&want.0) {
                    for (x, y) in g.critic.iter().zip(&w.critic) {
                        assert!(
                            (x - y).abs() < 1e-4 * (1.0 + y.abs()),
                            "{kernel:?}: {x} vs {y}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn bad_settings_are_refused_with_their_name() {
    let bad = [
        SacConfig { tau: 0.0, ..cfg(1) },
        SacConfig {
            hidden: vec![],
            ..cfg(1)
        },
        SacConfig {
            log_std_min: 3.0,
            ..cfg(1)
        },
        SacConfig {
            threads: 3,
            ..cfg(1)
        },
    ];
    for (c, word) in bad.iter().zip(["tau", "hidden", "log_std", "threads"]) {
        let e = SacBank::new(c, 2, N, D, 0).unwrap_err();
        assert!(e.contains(word), "{e}");
    }
}
