use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::learn::qfun::Next;
use crate::ltl::Label;

fn obs(f: &[f32]) -> Obs<'_> {
    Obs {
        state: 0,
        label: Label::EMPTY,
        features: f,
    }
}

fn tiny(first_layer: FirstLayer, loss: Loss) -> SharedDqnQ {
    let succ = Successors::from_fn(3, 3, |m, c| match (m, c) {
        (0, 0) => Next::True,
        (0, 1) => Next::False,
        (0, _) => Next::Member(1),
        (1, 0) => Next::Member(2),
        (1, 1) => Next::Member(0),
        (1, _) => Next::True,
        (m, _) => Next::Member(m),
    });
    let cfg = SharedDqnConfig {
        torso: vec![5, 4],
        batch: 4,
        replay: 16,
        loss,
        first_layer,
        ..SharedDqnConfig::default()
    };
    SharedDqnQ::new(cfg, succ, 6, 2, 7).unwrap()
}

/// A hand-built minibatch of 4 rows over 6 inputs, some of them zero.
fn fill_batch(q: &mut SharedDqnQ) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mb = &mut q.buf.mb;
    for v in mb.s.iter_mut().chain(mb.s2.iter_mut()) {
        *v = if rng.random_bool(0.5) {
            0.0
        } else {
            rng.random_range(-1.0..1.5)
        };
    }
    mb.action.copy_from_slice(&[0, 1, 1, 0]);
    mb.class.copy_from_slice(&[0, 1, 2, 2]);
}

/// The loss at the online network, in f64, against `q.buf.targets`.
fn loss_at(q: &mut SharedDqnQ) -> f64 {
    let (b, k, a) = (q.cfg.batch, q.k, q.n_actions);
    let sparse = q.cfg.first_layer.sparse(&q.buf.mb.s);
    let buf = &mut q.buf;
    q.online
        .forward(q.kernel, &buf.mb.s, b, sparse, &mut buf.h, &mut buf.scratch);
    let out = buf.scratch.out();
    let mut sum = 0.0;
    for j in 0..b {
        for m in 0..k {
            let o = out[(j * k + m) * a + buf.mb.action[j] as usize];
            let d = f64::from(o) - f64::from(buf.targets[j * k + m]);
            sum += d * d;
        }
    }
    match q.cfg.loss {
        Loss::Mean => sum / (b * k) as f64,
        Loss::Sum => sum / 2.0,
    }
}

/// Parameter `i` of the online network: the input layer's, then the others'.
fn param(q: &mut SharedDqnQ, i: usize) -> &mut f32 {
    let n_in = q.online.input.stride();
    if i < n_in {
        &mut q.online.input.params[i]
    } else {
        &mut q.online.upper.params[i - n_in]
    }
}

#[test]
fn the_masked_loss_gradient_matches_finite_differences() {
    for (first_layer, loss) in [
        (FirstLayer::Dense, Loss::Mean),
        (FirstLayer::Sparse, Loss::Mean),
        (FirstLayer::Sparse, Loss::Sum),
    ] {
        let mut q = tiny(first_layer, loss);
        fill_batch(&mut q);
        // A step that leaves the parameters as they are, its gradient in the
        // buffers, against the target network's targets.
        q.cfg.lr = 0.0;
        q.target.upper.params.iter_mut().for_each(|p| *p *= -1.5);
        q.train_on_batch();
        let (g_in, g_up) = (q.buf.g_in.clone(), q.buf.scratch.grad.clone());
        assert!(
            g_in[..6 * 5].iter().any(|&g| g != 0.0),
            "the input weights learn"
        );
        let mut bad = 0;
        let n_in = q.online.input.stride();
        for i in 0..n_in + q.online.upper.stride {
            let h = 1e-3;
            *param(&mut q, i) += h;
            let up = loss_at(&mut q);
            *param(&mut q, i) -= 2.0 * h;
            let down = loss_at(&mut q);
            *param(&mut q, i) += h;
            let fd = (up - down) / (2.0 * f64::from(h));
            let g = f64::from(if i < n_in { g_in[i] } else { g_up[i - n_in] });
            if (fd - g).abs() > 1e-4 + 0.02 * fd.abs() {
                eprintln!("{first_layer:?} {loss:?} {i}: fd {fd} analytic {g}");
                bad += 1;
            }
        }
        assert_eq!(bad, 0, "{first_layer:?} {loss:?}");
    }
}

#[test]
fn targets_follow_the_successor_table() {
    let mut q = tiny(FirstLayer::Dense, Loss::Mean);
    // A target network unlike the online one, so that a target read from the
    // wrong network shows.
    q.target.upper.params.iter_mut().for_each(|p| *p *= -1.5);
    fill_batch(&mut q);
    q.train_on_batch();
    let (b, k, a) = (4, 3, 2);
    let mut scratch = NetScratch::new(&q.target.upper, b);
    let mut h = vec![0.0; b * 5];
    let kernel = q.kernel;
    q.target
        .forward(kernel, &q.buf.mb.s2, b, false, &mut h, &mut scratch);
    let q2 = scratch.out();
    let max = |j: usize, m: usize| -> f32 {
        let row = &q2[(j * k + m) * a..(j * k + m + 1) * a];
        row[0].max(row[1])
    };
    let g = q.cfg.gamma;
    // Classes [0, 1, 2, 2]; member 0: True, False, Member(1); member 1:
    // Member(2), Member(0), True; member 2 stays.
    let want = [
        [1.0, g * max(0, 2), g * max(0, 2)],
        [0.0, g * max(1, 0), g * max(1, 2)],
        [g * max(2, 1), 1.0, g * max(2, 2)],
        [g * max(3, 1), 1.0, g * max(3, 2)],
    ];
    let got: Vec<u32> = q.buf.targets.iter().map(|t| t.to_bits()).collect();
    let want: Vec<u32> = want.iter().flatten().map(|t: &f32| t.to_bits()).collect();
    assert_eq!(got, want);
}

/// A corridor of 5 cells, one-hot observed; action 0 goes left, 1 right.
/// Cell 0 has label class 1 ("a"), cell 4 class 2 ("b"), the others class 0.
const CELLS: usize = 5;

fn one_hot(cell: usize) -> [f32; CELLS] {
    let mut x = [0.0; CELLS];
    x[cell] = 1.0;
    x
}

fn step(cell: usize, action: usize) -> usize {
    if action == 0 {
        cell.saturating_sub(1)
    } else {
        (cell + 1).min(CELLS - 1)
    }
}

fn class(cell: usize) -> u32 {
    match cell {
        0 => 1,
        c if c == CELLS - 1 => 2,
        _ => 0,
    }
}

/// Member 0 is "eventually b", member 1 "a, then eventually b".
fn chain() -> Successors {
    Successors::from_fn(2, 3, |m, c| match (m, c) {
        (0, 2) => Next::True,
        (1, 1) => Next::Member(0),
        (m, _) => Next::Member(m),
    })
}

fn chain_cfg() -> SharedDqnConfig {
    SharedDqnConfig {
        torso: vec![32, 32],
        lr: 3e-3,
        replay: 2_000,
        learning_starts: 100,
        target_every: 50,
        ..SharedDqnConfig::default()
    }
}

/// `steps` steps of uniformly random behaviour, restarting at a random cell
/// every 10 steps.
fn explore(q: &mut SharedDqnQ, rng: &mut ChaCha8Rng, steps: usize) {
    let mut cell = rng.random_range(0..CELLS);
    for i in 0..steps {
        if i % 10 == 0 {
            cell = rng.random_range(0..CELLS);
        }
        let a = rng.random_range(0..2);
        let next = step(cell, a);
        q.record(
            &obs(&one_hot(cell)),
            a,
            &obs(&one_hot(next)),
            class(next),
            Member(1),
        );
        q.update(Member(1));
        cell = next;
    }
}

/// Steps the greedy policy of member 1 (then of its successor) takes from
/// `cell` to finish its task, within 12 steps.
fn greedy_episode(q: &mut SharedDqnQ, mut cell: usize) -> Option<usize> {
    let mut member = 1;
    for t in 1..=12 {
        let a = q.greedy(Member(member), &obs(&one_hot(cell)), None);
        cell = step(cell, a);
        match q.successors().get(member, class(cell)) {
            Next::True => return Some(t),
            Next::False => return None,
            Next::Member(j) => member = j,
        }
    }
    None
}

#[test]
fn heads_learn_a_two_member_chain() {
    let mut q = SharedDqnQ::new(chain_cfg(), chain(), CELLS, 2, 3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    explore(&mut q, &mut rng, 3_000);
    // The shortest way: a step into cell 0 (from cell 0, a step left), then to
    // cell 4.
    for start in 0..CELLS {
        let got = greedy_episode(&mut q, start);
        let shortest = start.max(1) + CELLS - 1;
        assert_eq!(got, Some(shortest), "from cell {start}");
    }
    // Member 0 at cell 3: one step right gives 1, so Q ≈ [0.81, 1].
    let v = q.values(Member(0), &obs(&one_hot(3))).to_vec();
    assert!(
        (v[1] - 1.0).abs() < 0.1 && (v[0] - 0.81).abs() < 0.1,
        "{v:?}"
    );
}

fn bits(q: &SharedDqnQ) -> Vec<u32> {
    let n = &q.online;
    let t = &q.target;
    [
        &n.input.params,
        &n.upper.params,
        &n.upper.adam_v,
        &t.upper.params,
    ]
    .into_iter()
    .flatten()
    .map(|v| v.to_bits())
    .collect()
}

#[test]
fn the_same_seed_gives_the_same_networks_bit_for_bit() {
    let run = |seed| {
        let mut q = SharedDqnQ::new(chain_cfg(), chain(), CELLS, 2, seed).unwrap();
        explore(&mut q, &mut ChaCha8Rng::seed_from_u64(9), 400);
        (bits(&q), q.last_loss().to_bits())
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3).0, run(4).0);
}

#[test]
fn a_checkpoint_round_trip_is_exact() {
    let mut a = SharedDqnQ::new(chain_cfg(), chain(), CELLS, 2, 3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    explore(&mut a, &mut rng, 300);
    let mut saved = Vec::new();
    a.save(&mut saved).unwrap();
    let mut b = SharedDqnQ::new(chain_cfg(), chain(), CELLS, 2, 99).unwrap();
    b.load(&mut saved.as_slice()).unwrap();
    let mut again = Vec::new();
    b.save(&mut again).unwrap();
    assert!(saved == again, "the restored learner writes the same bytes");
    let mut rng_b = rng.clone();
    explore(&mut a, &mut rng, 200);
    explore(&mut b, &mut rng_b, 200);
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.last_loss().to_bits(), b.last_loss().to_bits());
    // A learner of another shape refuses the state and keeps its own.
    let mut other = SharedDqnQ::new(
        SharedDqnConfig {
            torso: vec![16],
            ..chain_cfg()
        },
        chain(),
        CELLS,
        2,
        3,
    )
    .unwrap();
    let before = bits(&other);
    assert!(other.load(&mut saved.as_slice()).is_err());
    assert_eq!(bits(&other), before);
}

#[test]
fn the_sparse_input_layer_gives_the_dense_ones_floats_on_one_hot_inputs() {
    if Kernel::chosen() == Kernel::Portable {
        // matrixmultiply's kernels need not add in order.
        return;
    }
    let run = |first_layer| {
        let cfg = SharedDqnConfig {
            first_layer,
            ..chain_cfg()
        };
        let mut q = SharedDqnQ::new(cfg, chain(), CELLS, 2, 3).unwrap();
        explore(&mut q, &mut ChaCha8Rng::seed_from_u64(9), 400);
        bits(&q)
    };
    assert_eq!(run(FirstLayer::Dense), run(FirstLayer::Sparse));
}

#[test]
fn values_are_read_from_one_forward_pass_until_training_changes_them() {
    let mut q = SharedDqnQ::new(chain_cfg(), chain(), CELLS, 2, 3).unwrap();
    let x = one_hot(2);
    let v1 = q.values(Member(1), &obs(&x)).to_vec();
    let v0 = q.values(Member(0), &obs(&x)).to_vec();
    assert_eq!(&q.q_out[..], [v0.clone(), v1].concat());
    explore(&mut q, &mut ChaCha8Rng::seed_from_u64(1), 200);
    assert_ne!(q.values(Member(0), &obs(&x)), &v0[..]);
}

#[test]
fn export_writes_every_layer_with_the_heads_apart() {
    let q = SharedDqnQ::new(chain_cfg(), chain(), CELLS, 2, 3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    q.export_weights(dir.path()).unwrap();
    let bytes = std::fs::read(dir.path().join("weights.safetensors")).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let shape = |name: &str| st.tensor(name).unwrap().shape().to_vec();
    assert_eq!(shape("layer0.weight"), [CELLS, 32]);
    assert_eq!(shape("layer1.weight"), [32, 32]);
    assert_eq!(shape("layer2.weight"), [32, 2, 2]);
    assert_eq!(shape("layer2.bias"), [2, 2]);
    let w = st.tensor("layer2.weight").unwrap();
    let first = f32::from_le_bytes(w.data()[..4].try_into().unwrap());
    // The upper layers' block: torso layer 1 (32 × 32 and 32), then the heads.
    assert_eq!(first, q.online.upper.params[32 * 32 + 32]);
    let (_, md) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let md = md.metadata().clone().unwrap();
    assert_eq!(md["torso"], "32,32");
    assert_eq!(md["k"], "2");
}

/// `steps` steps of [`explore`] on a learner of `cfg` on `threads` threads:
/// its networks' bits and its last loss's.
fn explored_on(cfg: &SharedDqnConfig, threads: usize, steps: usize) -> (Vec<u32>, u32) {
    let cfg = SharedDqnConfig {
        threads,
        ..cfg.clone()
    };
    let mut q = SharedDqnQ::new(cfg, chain(), CELLS, 2, 3).unwrap();
    explore(&mut q, &mut ChaCha8Rng::seed_from_u64(9), steps);
    assert_eq!(
        q.train_steps() as usize,
        steps - 100,
        "training from step 101"
    );
    (bits(&q), q.last_loss().to_bits())
}

#[test]
fn one_and_two_threads_give_the_same_networks_bit_for_bit() {
    for (torso, first_layer) in [
        (vec![32, 32], FirstLayer::Sparse),
        (vec![32, 32], FirstLayer::Dense),
        (vec![24, 16, 8], FirstLayer::Sparse),
    ] {
        let cfg = SharedDqnConfig {
            torso,
            first_layer,
            ..chain_cfg()
        };
        let one = explored_on(&cfg, 1, 400);
        let two = explored_on(&cfg, 2, 400);
        assert!(one.1 != 0, "a loss was computed");
        assert_eq!(one, two, "{:?} {first_layer:?}", cfg.torso);
    }
}

#[test]
fn a_checkpoint_continues_the_same_on_another_thread_count() {
    for (from, to) in [(1, 2), (2, 1)] {
        let on = |threads| SharedDqnConfig {
            threads,
            ..chain_cfg()
        };
        let mut a = SharedDqnQ::new(on(from), chain(), CELLS, 2, 3).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        explore(&mut a, &mut rng, 300);
        let mut saved = Vec::new();
        a.save(&mut saved).unwrap();
        let mut b = SharedDqnQ::new(on(to), chain(), CELLS, 2, 99).unwrap();
        b.load(&mut saved.as_slice()).unwrap();
        let mut rng_b = rng.clone();
        explore(&mut a, &mut rng, 200);
        explore(&mut b, &mut rng_b, 200);
        assert_eq!(bits(&a), bits(&b), "{from} then {to} threads");
        assert_eq!(a.last_loss().to_bits(), b.last_loss().to_bits());
    }
}

#[test]
fn a_thread_count_other_than_one_or_two_is_refused() {
    for threads in [0, 3] {
        let cfg = SharedDqnConfig {
            threads,
            ..chain_cfg()
        };
        let err = SharedDqnQ::new(cfg, chain(), CELLS, 2, 3).unwrap_err();
        assert!(err.to_string().contains("threads must be 1 or 2"), "{err}");
    }
}
