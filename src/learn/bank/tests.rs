//! The bank's unit tests: gradients against finite differences, fitting, the
//! same results on one and two threads, saving and loading.

use super::*;

fn cfg(hidden: &[usize], threads: usize) -> BankConfig {
    BankConfig {
        hidden: hidden.to_vec(),
        threads,
        ..BankConfig::default()
    }
}

/// Deterministic pseudo-random data: inputs, actions and targets.
fn data(k: usize, f: usize, a: usize, b: usize, seed: u64) -> (Vec<f32>, Vec<u32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = (0..b * f).map(|_| rng.random_range(-1.0..1.0)).collect();
    let acts = (0..b).map(|_| rng.random_range(0..a as u32)).collect();
    let t = (0..k * b).map(|_| rng.random_range(-1.0..1.0)).collect();
    (x, acts, t)
}

/// Member `m`'s loss computed in f64 from exported weights.
#[allow(clippy::too_many_arguments)]
fn loss_f64(
    loss: Loss,
    layers: &[(Vec<f64>, Vec<f64>)],
    widths: &[usize],
    m: usize,
    x: &[f32],
    acts: &[u32],
    t: &[f32],
    b: usize,
) -> f64 {
    let nl = widths.len() - 1;
    let mut total = 0.0;
    for j in 0..b {
        let mut h: Vec<f64> = x[j * widths[0]..(j + 1) * widths[0]]
            .iter()
            .map(|&v| f64::from(v))
            .collect();
        for (l, (w, bias)) in layers.iter().enumerate() {
            let (inw, outw) = (widths[l], widths[l + 1]);
            let mut y: Vec<f64> = bias[m * outw..(m + 1) * outw].to_vec();
            for (i, hv) in h.iter().enumerate() {
                for (c, yv) in y.iter_mut().enumerate() {
                    *yv += hv * w[(m * inw + i) * outw + c];
                }
            }
            if l + 1 < nl {
                y.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            h = y;
        }
        let d = h[acts[j] as usize] - f64::from(t[m * b + j]);
        total += d * d;
    }
    if loss == Loss::Sum {
        0.5 * total
    } else {
        total / b as f64
    }
}

fn grad_check(hidden: &[usize], threads: usize, loss: Loss) {
    let (k, f, a, b) = (3, 7, 3, 6);
    let c = BankConfig {
        loss,
        ..cfg(hidden, threads)
    };
    let mut bank = Bank::new(c, k, f, a, 11).unwrap();
    let mut widths = vec![f];
    widths.extend_from_slice(hidden);
    widths.push(a);
    let (x, acts, t) = data(k, f, a, b, 5);
    let layers: Vec<(Vec<f64>, Vec<f64>)> = (0..bank.num_layers())
        .map(|l| {
            let (w, bb) = bank.layer(l);
            let up = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
            (up(w), up(bb))
        })
        .collect();
    bank.train_step(&x, &acts, &t, b);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let eps = 1e-5;
    let mut checked = 0;
    for l in 0..bank.num_layers() {
        // The first step's gradient, from the first Adam moment it left:
        // m₁ = (1 − β₁)·g₁ (the part keeps only one member's gradient).
        let c1 = 1.0 - bank.cfg.beta1;
        let (mw, mb) = bank.export_layer(Buf::AdamM, l);
        let (gw, gb): (Vec<f32>, Vec<f32>) = (
            mw.iter().map(|v| v / c1).collect(),
            mb.iter().map(|v| v / c1).collect(),
        );
        let (inw, outw) = (widths[l], widths[l + 1]);
        for is_bias in [false, true] {
            for _ in 0..12 {
                let n = if is_bias { k * outw } else { k * inw * outw };
                let idx = rng.random_range(0..n);
                let m = if is_bias {
                    idx / outw
                } else {
                    idx / (inw * outw)
                };
                let analytic = f64::from(if is_bias { gb[idx] } else { gw[idx] });
                let mut p = layers.clone();
                let bump = |p: &mut Vec<(Vec<f64>, Vec<f64>)>, d: f64| {
                    if is_bias {
                        p[l].1[idx] += d
                    } else {
                        p[l].0[idx] += d
                    }
                };
                bump(&mut p, eps);
                let up = loss_f64(loss, &p, &widths, m, &x, &acts, &t, b);
                bump(&mut p, -2.0 * eps);
                let down = loss_f64(loss, &p, &widths, m, &x, &acts, &t, b);
                let numeric = (up - down) / (2.0 * eps);
                let err = (analytic - numeric).abs();
                assert!(
                    err <= 1e-3 * numeric.abs() + 1e-5,
                    "hidden {hidden:?} layer {l} bias {is_bias} idx {idx}: \
                     analytic {analytic} numeric {numeric}"
                );
                checked += usize::from(numeric != 0.0);
            }
        }
    }
    assert!(checked > 20, "too few nonzero gradients were checked");
}

#[test]
fn gradients_match_finite_differences() {
    grad_check(&[6], 1, Loss::Mean);
    grad_check(&[5, 4], 1, Loss::Mean);
    grad_check(&[5, 4, 3], 2, Loss::Mean);
    grad_check(&[5, 4], 1, Loss::Sum);
    grad_check(&[5, 4, 3], 2, Loss::Sum);
}

#[test]
fn truncated_normal_init_lies_within_two_sigma_with_the_bias_set() {
    let c = BankConfig {
        init: Init::TruncatedNormal,
        init_sigma: 0.1,
        init_bias: 0.1,
        ..cfg(&[64, 64, 64], 1)
    };
    let bank = Bank::new(c, 4, 80, 4, 3).unwrap();
    let (w, b) = bank.layer(1);
    assert!(w.iter().all(|v| v.abs() <= 0.2), "a weight beyond 2σ");
    let var = w.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / w.len() as f64;
    // A normal truncated at ±2σ has variance 0.774σ².
    assert!((var.sqrt() - 0.088).abs() < 0.005, "std {}", var.sqrt());
    assert!(b.iter().all(|&v| v == 0.1));
}

#[test]
fn fits_a_fixed_target() {
    let (k, f, a, b) = (4, 8, 4, 32);
    let c = BankConfig {
        lr: 1e-3,
        ..cfg(&[32, 32], 1)
    };
    let mut bank = Bank::new(c, k, f, a, 1).unwrap();
    let (x, acts, _) = data(k, f, a, b, 2);
    // A smooth target: t_kj = sin(k + Σ x_j) / 2.
    let t: Vec<f32> = (0..k * b)
        .map(|i| {
            let (m, j) = (i / b, i % b);
            let s: f32 = x[j * f..(j + 1) * f].iter().sum();
            (m as f32 + s).sin() / 2.0
        })
        .collect();
    let first = bank.train_step(&x, &acts, &t, b);
    let mut last = first;
    for _ in 0..400 {
        last = bank.train_step(&x, &acts, &t, b);
    }
    assert!(last < first / 10.0, "loss {first} → {last}");
}

fn train(bank: &mut Bank, steps: usize, seed: u64) -> Vec<f32> {
    let (k, f, a, b) = (bank.k(), bank.n_in(), bank.n_out(), 32);
    let mut losses = Vec::new();
    for s in 0..steps {
        let (x, acts, t) = data(k, f, a, b, seed + s as u64);
        losses.push(bank.train_step(&x, &acts, &t, b));
    }
    losses
}

fn all_layers(bank: &Bank) -> Vec<(Vec<f32>, Vec<f32>)> {
    (0..bank.num_layers()).map(|l| bank.layer(l)).collect()
}

#[test]
fn same_seed_same_weights() {
    let mut a = Bank::new(cfg(&[16, 16], 1), 3, 10, 4, 7).unwrap();
    let mut b = Bank::new(cfg(&[16, 16], 1), 3, 10, 4, 7).unwrap();
    let c = Bank::new(cfg(&[16, 16], 1), 3, 10, 4, 8).unwrap();
    assert_ne!(all_layers(&a), all_layers(&c));
    assert_eq!(train(&mut a, 10, 0), train(&mut b, 10, 0));
    assert_eq!(all_layers(&a), all_layers(&b));
}

#[test]
fn one_and_more_threads_are_bit_identical() {
    for (hidden, k, f, threads) in [
        (vec![64, 64], 5, 80, 2),
        (vec![7, 5, 3], 3, 9, 2),
        (vec![16, 16], 11, 12, 3),
        (vec![16, 16], 7, 12, 4),
    ] {
        let mut one = Bank::new(cfg(&hidden, 1), k, f, 4, 3).unwrap();
        let mut two = Bank::new(cfg(&hidden, threads), k, f, 4, 3).unwrap();
        assert_eq!(all_layers(&one), all_layers(&two));
        let l1 = train(&mut one, 5, 40);
        let l2 = train(&mut two, 5, 40);
        assert_eq!(l1, l2);
        assert_eq!(one.member_losses(), two.member_losses());
        assert_eq!(all_layers(&one), all_layers(&two));
        let (x, _, _) = data(k, f, 4, 32, 77);
        let o1 = one.forward_batch(&x, 32).to_vec();
        assert_eq!(o1, two.forward_batch(&x, 32));
    }
}

/// The training step on every path this CPU can run (`LPOPL_KERNEL` aside):
/// losses, weights and forward passes agree with the portable path's; on a CPU
/// with FMA bit for bit (every path's products are fused sums in order, and the
/// element-wise work is the same operations in the same order).
#[test]
fn every_kernel_path_trains_as_the_portable_one() {
    use crate::learn::kernels::Kernel;
    let has_fma = crate::learn::kernels::cpu_has_fma();
    let on = |kernel: Kernel, hidden: &[usize], k: usize, f: usize, threads: usize| {
        let mut bank = Bank::new(cfg(hidden, threads), k, f, 4, 3).unwrap();
        bank.work.kernel = kernel;
        let losses = train(&mut bank, 6, 40);
        let (x, _, _) = data(k, f, 4, 32, 77);
        let out = bank.forward_batch(&x, 32).to_vec();
        (losses, bank.member_losses(), all_layers(&bank), out)
    };
    let paths: Vec<Kernel> = Kernel::ALL.into_iter().filter(|k| k.available()).collect();
    eprintln!("step paths tested on this CPU: {paths:?}");
    for (hidden, k, f, threads) in [
        (vec![64, 64], 5, 80, 1),
        (vec![64, 64], 5, 80, 2),
        (vec![7, 5, 3], 3, 9, 1),
        (vec![16, 24], 2, 8, 1),
    ] {
        let want = on(Kernel::Portable, &hidden, k, f, threads);
        for &kernel in &paths {
            let got = on(kernel, &hidden, k, f, threads);
            if has_fma {
                assert_eq!(got, want, "{kernel:?} {hidden:?} k={k} threads={threads}");
            } else {
                for (g, w) in got.3.iter().zip(&want.3) {
                    assert!(
                        (g - w).abs() < 1e-4 * (1.0 + w.abs()),
                        "{kernel:?}: {g} vs {w}"
                    );
                }
            }
        }
    }
}

#[test]
fn forward_one_agrees_with_forward_batch() {
    let (k, f, a, b) = (5, 80, 4, 8);
    let mut bank = Bank::new(cfg(&[64, 64], 2), k, f, a, 9).unwrap();
    train(&mut bank, 3, 1);
    let (x, _, _) = data(k, f, a, b, 4);
    let all = bank.forward_batch(&x, b).to_vec();
    let mut out = [0.0; 4];
    for m in 0..k {
        for j in 0..b {
            bank.forward_one(m, &x[j * f..(j + 1) * f], &mut out);
            for c in 0..a {
                let want = all[(m * b + j) * a + c];
                assert!((out[c] - want).abs() <= 1e-5 * (1.0 + want.abs()));
            }
        }
    }
}

#[test]
fn copy_from_across_thread_splits() {
    let mut online = Bank::new(cfg(&[8, 8], 2), 5, 6, 4, 1).unwrap();
    let mut target = Bank::new(cfg(&[8, 8], 1), 5, 6, 4, 2).unwrap();
    train(&mut online, 3, 0);
    target.copy_from(&online);
    assert_eq!(all_layers(&online), all_layers(&target));
    let mut same = Bank::new(cfg(&[8, 8], 2), 5, 6, 4, 2).unwrap();
    same.copy_from(&online);
    assert_eq!(all_layers(&online), all_layers(&same));
}

#[test]
fn save_load_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bank.safetensors");
    let mut bank = Bank::new(cfg(&[12, 10], 1), 4, 9, 4, 5).unwrap();
    train(&mut bank, 4, 0);
    bank.save(&path).unwrap();
    let mut back = Bank::load(&path, cfg(&[1], 2)).unwrap();
    assert_eq!(back.config().hidden, vec![12, 10]);
    assert_eq!(all_layers(&bank), all_layers(&back));
    let (x, _, _) = data(4, 9, 4, 16, 3);
    let o = bank.forward_batch(&x, 16).to_vec();
    assert_eq!(o, back.forward_batch(&x, 16));
}

#[test]
fn save_full_resumes_training_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ckpt.safetensors");
    let mut bank = Bank::new(cfg(&[12, 10], 1), 4, 9, 4, 5).unwrap();
    train(&mut bank, 4, 0);
    bank.save_full(&path).unwrap();
    let mut back = Bank::load(&path, cfg(&[12, 10], 1)).unwrap();
    assert_eq!(back.steps(), 4);
    assert_eq!(train(&mut bank, 3, 10), train(&mut back, 3, 10));
    assert_eq!(all_layers(&bank), all_layers(&back));
}

#[test]
fn broken_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let c = || cfg(&[8], 1);
    let missing = dir.path().join("nope.safetensors");
    assert!(matches!(
        Bank::load(&missing, c()),
        Err(BankError::Io { .. })
    ));
    let garbage = dir.path().join("garbage.safetensors");
    std::fs::write(&garbage, b"\xff\xff\xff\xff\xff\xff\xff\x00not a header").unwrap();
    assert!(matches!(
        Bank::load(&garbage, c()),
        Err(BankError::Format { .. })
    ));
    std::fs::write(&garbage, b"abc").unwrap();
    assert!(Bank::load(&garbage, c()).is_err());

    let good = dir.path().join("good.safetensors");
    let bank = Bank::new(c(), 2, 5, 4, 0).unwrap();
    bank.save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    assert!(matches!(
        Bank::load(&cut, c()),
        Err(BankError::Format { .. })
    ));

    let mut other = Bank::new(c(), 3, 5, 4, 0).unwrap();
    let err = other.load_weights(&good).unwrap_err();
    assert!(matches!(err, BankError::Shape { .. }), "{err}");
    assert!(err.to_string().contains("layer0.weight"), "{err}");
}

#[test]
fn invalid_configs_are_errors() {
    assert!(Bank::new(cfg(&[], 1), 2, 3, 4, 0).is_err());
    assert!(Bank::new(cfg(&[4, 0], 1), 2, 3, 4, 0).is_err());
    assert!(Bank::new(cfg(&[4], 0), 2, 3, 4, 0).is_err());
    assert!(Bank::new(cfg(&[4], 1), 0, 3, 4, 0).is_err());
}

#[test]
fn bank_is_send() {
    fn send<T: Send>() {}
    send::<Bank>();
}

#[test]
fn num_params_counts_every_member() {
    let bank = Bank::new(cfg(&[64, 64], 2), 27, 80, 4, 0).unwrap();
    let per = 80 * 64 + 64 + 64 * 64 + 64 + 64 * 4 + 4;
    assert_eq!(bank.num_params(), 27 * per);
}

mod graft {
    use super::*;

    #[test]
    fn grafted_members_compute_and_train_as_their_sources() {
        let cfg = |threads| BankConfig {
            hidden: vec![8, 8],
            threads,
            ..BankConfig::default()
        };
        let (f, a, b) = (3, 4, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let x: Vec<f32> = (0..b * f).map(|_| rng.random_range(-1.0..1.0)).collect();
        let acts: Vec<u32> = (0..b).map(|_| rng.random_range(0..a as u32)).collect();
        let mut src = Bank::new(cfg(1), 3, f, a, 1).unwrap();
        let t: Vec<f32> = (0..3 * b).map(|_| rng.random_range(-1.0..1.0)).collect();
        for _ in 0..4 {
            src.train_step(&x, &acts, &t, b);
        }
        // Four members on two threads: 0 ← 2 and 3 ← 0; 1 and 2 stay fresh.
        let mut dst = Bank::new(cfg(2), 4, f, a, 2).unwrap();
        let fresh = Bank::new(cfg(1), 4, f, a, 2).unwrap();
        dst.graft_members(&src, &[(0, 2), (3, 0)]).unwrap();
        assert_eq!(dst.steps(), src.steps());
        let (mut o1, mut o2) = (vec![0.0; a], vec![0.0; a]);
        let mut fresh = fresh;
        for (to, from) in [(0, Some(2)), (3, Some(0)), (1, None), (2, None)] {
            dst.forward_one(to, &x[..f], &mut o1);
            match from {
                Some(m) => src.forward_one(m, &x[..f], &mut o2),
                None => fresh.forward_one(to, &x[..f], &mut o2),
            }
            assert_eq!(o1, o2, "member {to}");
        }
        // With the Adam state along, one more step moves a grafted member exactly as
        // it moves its source.
        let mut t4 = vec![0.0; 4 * b];
        t4[..b].copy_from_slice(&t[2 * b..3 * b]);
        src.train_step(&x, &acts, &t, b);
        dst.train_step(&x, &acts, &t4, b);
        dst.forward_one(0, &x[..f], &mut o1);
        src.forward_one(2, &x[..f], &mut o2);
        assert_eq!(o1, o2);
        let other = Bank::new(
            BankConfig {
                hidden: vec![8],
                ..cfg(1)
            },
            1,
            f,
            a,
            0,
        )
        .unwrap();
        assert!(dst.graft_members(&other, &[(0, 0)]).is_err());
        assert!(dst.graft_members(&src, &[(4, 0)]).is_err());
    }
}
