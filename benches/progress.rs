//! LTL progression over a random trace (memo warm and cold) and sub-task extraction
//! for the paper's three task sets.

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use lpopl::ltl::{Alphabet, Automaton, FormulaId, Label, Store, TaskSet};

const SETS: [&str; 3] = ["sequence", "interleaving", "safety"];

/// The trace length.
const STEPS: usize = 1000;

/// A trace like the craft world's: at most one proposition true per step, none
/// three times in four.
fn trace(set: &TaskSet, seed: u64) -> Vec<Label> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let props: Vec<_> = set.vocab.props().collect();
    (0..STEPS)
        .map(|_| {
            if rng.random_range(0..4) == 0 {
                Label::single(props[rng.random_range(0..props.len())])
            } else {
                Label::EMPTY
            }
        })
        .collect()
}

/// Progresses every task through the whole trace, starting it again whenever it is
/// satisfied or falsified. Returns a checksum so nothing is optimised away.
fn progress_all(store: &mut Store, tasks: &[FormulaId], trace: &[Label]) -> usize {
    let mut sum = 0;
    for &t in tasks {
        let mut f = t;
        for &l in trace {
            f = store.progress(f, l);
            if f == Store::TRUE || f == Store::FALSE {
                sum += 1;
                f = t;
            }
        }
        sum += f.index();
    }
    sum
}

fn bench(c: &mut Criterion) {
    for name in SETS {
        let set = TaskSet::load(name, None).expect("built-in task set");
        let tasks = set.formulas();
        let tr = trace(&set, 7);

        let mut warm = set.store.clone();
        progress_all(&mut warm, &tasks, &tr);
        c.bench_function(&format!("progress {name}, {STEPS} steps, memo warm"), |b| {
            b.iter(|| black_box(progress_all(&mut warm, &tasks, black_box(&tr))))
        });

        c.bench_function(
            &format!("progress {name}, {STEPS} steps, cold store"),
            |b| {
                b.iter_batched(
                    || set.store.clone(),
                    |mut store| black_box(progress_all(&mut store, &tasks, black_box(&tr))),
                    BatchSize::SmallInput,
                )
            },
        );

        c.bench_function(&format!("Automaton::build {name}"), |b| {
            b.iter_batched(
                || TaskSet::load(name, None).expect("built-in task set"),
                |mut set| {
                    let fs = set.formulas();
                    let a = Automaton::build(&mut set.store, &set.vocab, &fs, &Alphabet::AllLabels)
                        .expect("automaton");
                    black_box(a.num_subtasks())
                },
                BatchSize::SmallInput,
            )
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
