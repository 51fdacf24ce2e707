//! Experiments: the grid of training runs (task set × algorithm × map × seed), how
//! runs are named on disk, sharded across machines and run in parallel.
//!
//! The grid knows nothing about training itself: a run is handed to a runner
//! closure, which in the binary spawns `lpopl train` as a child process. What a run
//! leaves behind is the file contract of a run folder:
//! `DIR/<tasks>/<algo>/map<m>/seed<s>/` holding `curve.csv`, `summary.json` (its
//! presence means the run is done) and `config.toml`.

pub mod grid;
pub mod train;
pub mod transfer;

use anyhow::Result;

use crate::algo::flat::{lpopl_successors, FlatAgent, Product};
use crate::algo::{Agent, Algo};
use crate::env::Env;
use crate::learn::{DqnConfig, DqnQ, ProductDqnQ};

/// The DQN settings of a run, resolved against its problem: γ from the training
/// loop, the feature divisor (0 = the environment's
/// [`Env::default_feature_divisor`]: in the craft world, the map's width + height).
pub fn resolved_dqn_config<E: Env>(
    cfg: &crate::run::RunConfig,
    env: &E,
    automaton: &crate::ltl::Automaton,
) -> DqnConfig {
    let mut dqn = cfg.dqn.clone();
    dqn.gamma = cfg.train.gamma as f32;
    if dqn.feature_divisor == 0.0 {
        dqn.feature_divisor = env.default_feature_divisor();
    }
    if dqn.threads == 0 {
        dqn.threads = auto_threads(cfg.algo, automaton.num_subtasks());
    }
    dqn
}

/// The cores this process may use (1 if that cannot be told).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Threads for one DQN run when none were asked for: 2 where it pays, else 1.
///
/// Measured on a 2-core machine (`cargo bench --bench dqn`, README "Speed"): with
/// the other core free a second thread speeds a training step up 1.61× at K = 27,
/// 1.48× at 100, 1.66× at 300 and 1.63× at 600, and slows a bank of 10 down.
/// Splitting the bank adds no work: the CPU time of a two-thread step is that of a
/// one-thread step (within 15%). With the other core busy (another run, a build)
/// the second thread has nowhere to run and the step gets slower in wall time
/// (1.0–1.5× at K = 27–600). So LPOPL, whose bank
/// has one network per sub-task, takes 2 threads from 20 sub-tasks on; the
/// baselines' banks are small (HRL: one network per proposition; DQN-L: one per
/// task, trained one at a time), and a grid of runs should ask for one thread
/// per run (`lpopl reproduce` does).
pub fn auto_threads(algo: Algo, subtasks: usize) -> usize {
    if algo == Algo::Lpopl && subtasks >= 20 && cores() >= 2 {
        2
    } else {
        1
    }
}

/// Builds the agent of `cfg.algo` with the DQN learner.
pub fn dqn_agent<E: Env>(
    cfg: &crate::run::RunConfig,
    setup: &mut train::Setup<E>,
) -> Result<Box<dyn Agent>> {
    let p = &setup.problem;
    let dqn = resolved_dqn_config(cfg, &p.env, &p.automaton);
    let n_features = Env::num_features(&p.env);
    let actions = Env::num_actions(&p.env);
    let seed = cfg.train.seed;
    Ok(match cfg.algo {
        Algo::Lpopl => {
            let q = DqnQ::new(
                dqn,
                lpopl_successors(&p.automaton),
                n_features,
                actions,
                seed,
            )?;
            Box::new(FlatAgent::lpopl(q, &p.automaton))
        }
        Algo::DqnL => {
            let product = Product::new(&p.automaton);
            let q = ProductDqnQ::new(
                dqn,
                &product.pairs,
                product.successors(&p.automaton),
                n_features,
                actions,
                seed,
            )?;
            Box::new(FlatAgent::dqn_l(q, &p.automaton, product))
        }
        Algo::HrlE | Algo::HrlL => {
            let (props, options) = train::option_automaton(setup)?;
            let q = DqnQ::new(dqn, lpopl_successors(&options), n_features, actions, seed)?;
            train::hrl_agent(cfg, &setup.problem, &options, props, q)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_thread_only_for_large_lpopl_banks() {
        assert_eq!(auto_threads(Algo::Lpopl, 27), cores().min(2));
        assert_eq!(auto_threads(Algo::Lpopl, 19), 1);
        for algo in [Algo::DqnL, Algo::HrlE, Algo::HrlL] {
            assert_eq!(auto_threads(algo, 34), 1, "{algo:?}");
        }
    }
}
