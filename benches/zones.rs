//! Zones world: a step with and without features, and the references of a task set.

use criterion::{black_box, criterion_group, criterion_main, Criterion};

use lpopl::env::zones::reference::reference;
use lpopl::env::zones::{vocab, Layout, ZonesWorld};
use lpopl::ltl::{Alphabet, Automaton, TaskSet};

fn bench(c: &mut Criterion) {
    let mut w = ZonesWorld::new(Layout::load("3").expect("layout 3"));
    w.reset(0);
    let mut i = 0u32;
    // Commands that turn slowly, so the robot roams the plane and meets walls.
    let action = |i: u32| {
        let t = i as f32 * 0.01;
        [t.cos(), (1.3 * t).sin()]
    };
    c.bench_function("zones step (12 zones)", |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            black_box(w.step(black_box(&action(i))).expect("a finite action"))
        })
    });
    let mut f = vec![0.0f32; w.num_features()];
    c.bench_function("zones step + features (12 zones)", |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            let s = w.step(black_box(&action(i))).expect("a finite action");
            w.features(&mut f);
            black_box((s, &f));
        })
    });
    for set_name in ["zones-sequence", "zones-avoidance"] {
        let v = vocab();
        let mut set = TaskSet::load(set_name, Some(&v)).expect("task set");
        let fs = set.formulas();
        let a = Automaton::build(&mut set.store, &v, &fs, &Alphabet::AllLabels).expect("automaton");
        let l = Layout::load("3").expect("layout 3");
        c.bench_function(&format!("references, {set_name}, layout 3"), |b| {
            b.iter(|| {
                a.tasks()
                    .iter()
                    .map(|&t| reference(&l, &a, t))
                    .collect::<Vec<_>>()
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
