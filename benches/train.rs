//! Training speed of tabular LPOPL: steps per second with every sub-task updated
//! on every step, tests excluded, and a whole run with tests every 100 steps.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use lpopl::algo::{self, Algo};
use lpopl::experiment::agents::tabular_agent;
use lpopl::experiment::world::{setup, Craft};
use lpopl::run::{Learner, RunConfig};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("tabular_lpopl");
    g.sample_size(10);
    for tasks in ["sequence", "interleaving"] {
        let steps = 1_000_000;
        let mut cfg = RunConfig {
            algo: Algo::Lpopl,
            learner: Learner::Tabular,
            tasks: tasks.into(),
            ..RunConfig::default()
        };
        cfg.train.steps = steps;
        cfg.train.test_every = u64::MAX; // no tests: training alone
        let mut su = setup(&cfg).unwrap();
        g.throughput(Throughput::Elements(steps));
        g.bench_function(format!("train_{tasks}_1M_steps_no_tests"), |b| {
            b.iter(|| {
                let mut agent = tabular_agent(&Craft, &cfg, &mut su).unwrap();
                algo::train(&su.problem, agent.as_mut(), &cfg.train, su.p_succ, |_| {
                    Ok(())
                })
                .unwrap()
            })
        });
    }
    // The paper's run: 100 000 steps with a test of all ten tasks every 100 steps.
    let cfg = RunConfig {
        tasks: "interleaving".into(),
        learner: Learner::Tabular,
        ..RunConfig::default()
    };
    let mut su = setup(&cfg).unwrap();
    g.throughput(Throughput::Elements(cfg.train.steps));
    g.bench_function("run_interleaving_100k_tests_every_100", |b| {
        b.iter(|| {
            let mut agent = tabular_agent(&Craft, &cfg, &mut su).unwrap();
            algo::train(&su.problem, agent.as_mut(), &cfg.train, su.p_succ, |_| {
                Ok(())
            })
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
