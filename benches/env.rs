//! Craft world: a step with and without features, and the exact optimal search.

use criterion::{black_box, criterion_group, criterion_main, Criterion};

use lpopl::env::craft::{vocab, CraftConfig, CraftMap, CraftWorld};
use lpopl::env::Env;
use lpopl::eval::optimal::{model_labels, optimal_steps};
use lpopl::ltl::{Alphabet, Automaton, TaskSet};

fn world(clock: bool) -> CraftWorld {
    let map = CraftMap::load("0").expect("map 0");
    CraftWorld::new(map, CraftConfig { clock, slip: 0.0 }).expect("world")
}

fn bench(c: &mut Criterion) {
    let mut w = world(true);
    w.reset(0);
    let mut i = 0usize;
    c.bench_function("craft step (clock)", |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            black_box(w.step(&black_box(((i * 7) >> 2) & 3)))
        })
    });
    let mut f = vec![0.0f32; w.num_features()];
    c.bench_function("craft step + features (clock)", |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            let s = w.step(&black_box(((i * 7) >> 2) & 3));
            w.features(&mut f);
            black_box((s, &f));
        })
    });

    let mut set = TaskSet::load("safety", Some(&vocab())).expect("safety");
    let fs = set.formulas();
    let w = world(true);
    let a = Automaton::build(
        &mut set.store,
        &set.vocab,
        &fs,
        &Alphabet::Labels(model_labels(&w)),
    )
    .expect("automaton");
    c.bench_function("optimal steps, safety set, map 0", |b| {
        b.iter(|| {
            a.tasks()
                .iter()
                .map(|&t| optimal_steps(&w, &a, t))
                .collect::<Vec<_>>()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
