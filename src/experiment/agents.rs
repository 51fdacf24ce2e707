//! The agent factory: the agent of every algorithm with every learner, built from a
//! run's settings and its problem, and the settings a run resolves against them.

use anyhow::Result;

use crate::algo::flat::{lpopl_successors, FlatAgent, Product};
use crate::algo::hrl::HrlAgent;
use crate::algo::sac::SacAgent;
use crate::algo::{Agent, Algo, Problem};
use crate::env::{ActionSpace, Env};
use crate::learn::sac::SacConfig;
use crate::learn::shared::{SharedDqnConfig, SharedDqnQ};
use crate::learn::{DqnConfig, DqnQ, Members, ProductDqnQ, QFunctions, Successors, TabularQ};
use crate::ltl::{Alphabet, Automaton, Prop};
use crate::run::{Learner, RunConfig};

use super::world::{craft_problem, run_tasks, BoxedAgent, Setup, World};

/// The DQN settings of a run, resolved against its problem: γ from the training
/// loop, the feature divisor (0 = the environment's
/// [`Env::default_feature_divisor`]: in the craft world, the map's width + height).
pub fn resolved_dqn_config<E: Env>(cfg: &RunConfig, env: &E, automaton: &Automaton) -> DqnConfig {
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

/// Threads for one DQN or SAC run when none were asked for: 2 for LPOPL with at
/// least 20 sub-tasks on a machine with 2 cores or more, else 1.
///
/// Two threads split the bank of networks between them; LPOPL's bank has one
/// network per sub-task, so only a large one is worth splitting, while the
/// baselines' banks are small (HRL: one network per proposition; DQN-L: one per
/// task, trained one at a time). The second thread needs a free core: a grid of
/// runs should ask for one thread per run (`lpopl reproduce` does). The
/// measurements behind the threshold are in `docs/performance.md`.
pub fn auto_threads(algo: Algo, subtasks: usize) -> usize {
    if algo == Algo::Lpopl && subtasks >= 20 && cores() >= 2 {
        2
    } else {
        1
    }
}

/// The settings a run writes into its `config.toml`: `cfg` with what the run
/// resolves against its environment and automaton (the DQN settings: γ, the
/// feature divisor, the threads) spelled out.
pub fn written_config<E: Env>(cfg: &RunConfig, env: &E, automaton: &Automaton) -> RunConfig {
    let mut written = cfg.clone();
    if cfg.learner == Learner::Dqn {
        written.dqn = resolved_dqn_config(cfg, env, automaton);
    }
    if cfg.learner == Learner::Sac {
        written.sac = resolved_sac_config(cfg, env, automaton);
    }
    if cfg.learner == Learner::SharedDqn {
        // The threads stay as given (not written, so not compared on reading back).
        written.shared_dqn = SharedDqnConfig {
            threads: cfg.shared_dqn.threads,
            ..resolved_shared_dqn_config(cfg)
        };
    }
    written
}

/// The settings a craft-world run with `cfg` writes into its `config.toml`, without
/// running it (nor computing its optimal values): to tell, as the run itself
/// would, whether a run folder holds a run with these settings.
pub fn config_to_write(cfg: &RunConfig) -> Result<RunConfig> {
    cfg.validate()?;
    let (mut tasks, present) = run_tasks(cfg)?;
    let n = *present.last().expect("one stage at least");
    let (env, automaton, _) = craft_problem(cfg, &mut tasks, n)?;
    Ok(written_config(cfg, &env, &automaton))
}

/// The most actions a learner takes: the replay buffer stores an action in 32 bits.
pub const MAX_ACTIONS: usize = u32::MAX as usize;

/// Whether the learners can take an environment of `actions` discrete actions and
/// (for the tabular learner) a table of `members × states × actions` values.
///
/// # Errors
/// No action at all, more than [`MAX_ACTIONS`], or a table too large to address.
pub fn check_actions(actions: usize, table: Option<(usize, usize)>) -> Result<()> {
    anyhow::ensure!(
        actions > 0,
        "the environment has no action: the learners need at least one discrete action"
    );
    anyhow::ensure!(
        actions <= MAX_ACTIONS,
        "the environment has {actions} actions: the learners take at most {MAX_ACTIONS}"
    );
    if let Some((members, states)) = table {
        let values = members
            .checked_mul(states)
            .and_then(|n| n.checked_mul(actions))
            .filter(|&n| n.checked_mul(4).is_some_and(|b| b <= isize::MAX as usize));
        anyhow::ensure!(
            values.is_some(),
            "a tabular learner of {members} Q-functions over {states} states and {actions} \
             actions is too large to hold"
        );
    }
    Ok(())
}

/// Builds the agent of `cfg` in `world`.
///
/// # Errors
/// An environment the learners cannot take ([`check_actions`]), or settings the
/// learner refuses.
pub fn build_agent<W: World>(
    world: &W,
    cfg: &RunConfig,
    setup: &mut Setup<W::Env>,
) -> Result<BoxedAgent<W::Env>> {
    let space = setup.problem.env.action_space();
    match space {
        ActionSpace::Discrete(n) => {
            check_actions(n, None)?;
            let agent = match cfg.learner {
                Learner::Tabular => tabular_agent(world, cfg, setup)?,
                Learner::Dqn => dqn_agent(world, cfg, setup)?,
                Learner::SharedDqn => shared_dqn_agent(world, cfg, setup)?,
                Learner::Sac => anyhow::bail!(
                    "the environment's actions are {}: the sac learner takes continuous \
                     actions (a box) only; use --learner dqn or tabular",
                    space.describe()
                ),
            };
            agent_of(agent, &space)
        }
        ActionSpace::Box { ref low, ref high } => {
            space.check()?;
            if cfg.learner != Learner::Sac {
                anyhow::bail!(
                    "the environment's actions are {}: the {} learner takes discrete \
                     actions only; use --learner sac",
                    space.describe(),
                    cfg.learner.as_str()
                );
            }
            let agent = sac_agent(cfg, &setup.problem, (low.clone(), high.clone()))?;
            agent_of(agent, &space)
        }
    }
}

/// `agent` (over actions `X`) as an agent over the environment's actions `A`:
/// the factory builds each learner for its own kind of action (`usize` for the
/// discrete learners), and the environment's [`ActionSpace`] says which is built.
///
/// # Errors
/// An environment whose action type is not the one its action space implies (a
/// discrete space with actions other than `usize`, a box with other than
/// `Vec<f32>`).
fn agent_of<X: 'static, A: 'static>(
    agent: Box<dyn Agent<X>>,
    space: &ActionSpace,
) -> Result<Box<dyn Agent<A>>> {
    let any: Box<dyn std::any::Any> = Box::new(agent);
    any.downcast::<Box<dyn Agent<A>>>()
        .map(|b| *b)
        .map_err(|_| {
            anyhow::anyhow!(
                "the environment's actions are {} but its action type is {} (expected {})",
                space.describe(),
                std::any::type_name::<A>(),
                std::any::type_name::<X>()
            )
        })
}

/// The SAC settings of a run, resolved against its problem: γ from the training
/// loop, the feature divisor (0: the environment's), the threads (0: as for DQN).
pub fn resolved_sac_config<E: Env>(cfg: &RunConfig, env: &E, automaton: &Automaton) -> SacConfig {
    let mut sac = cfg.sac.clone();
    sac.gamma = cfg.train.gamma as f32;
    if sac.feature_divisor == 0.0 {
        sac.feature_divisor = env.default_feature_divisor();
    }
    if sac.threads == 0 {
        sac.threads = auto_threads(cfg.algo, automaton.num_subtasks());
    }
    sac
}

/// Builds the agent of `cfg.algo` with the SAC learner, for actions in the box
/// `bounds`: LPOPL or SAC-L (HRL's options take discrete actions only).
///
/// # Errors
/// HRL, or settings the bank refuses.
pub fn sac_agent<E: Env>(
    cfg: &RunConfig,
    p: &Problem<E>,
    bounds: (Vec<f32>, Vec<f32>),
) -> Result<Box<dyn Agent<Vec<f32>>>> {
    let sac = resolved_sac_config(cfg, &p.env, &p.automaton);
    let n = Env::num_features(&p.env);
    anyhow::ensure!(
        n > 0,
        "the sac learner needs features, and the environment has none"
    );
    let seed = cfg.train.seed;
    let agent = match cfg.algo {
        Algo::Lpopl => SacAgent::lpopl(&sac, &p.automaton, n, bounds, seed),
        Algo::DqnL => SacAgent::sac_l(&sac, &p.automaton, n, bounds, seed),
        Algo::HrlE | Algo::HrlL => anyhow::bail!(
            "{} with the sac learner is not built: HRL's options learn with discrete \
             actions only (use lpopl or dqn-l, which is SAC-L with --learner sac)",
            cfg.algo.name()
        ),
    };
    Ok(Box::new(agent.map_err(|e| anyhow::anyhow!("sac: {e}"))?))
}

/// The number of discrete actions of `env`.
///
/// # Errors
/// A continuous environment.
fn discrete_actions<E: Env>(env: &E) -> Result<usize> {
    match env.action_space() {
        ActionSpace::Discrete(n) => Ok(n),
        space => anyhow::bail!(
            "the environment's actions are {}: this learner takes discrete actions only",
            space.describe()
        ),
    }
}

/// Builds the agent of `cfg.algo` with the tabular learner.
pub fn tabular_agent<W: World>(
    world: &W,
    cfg: &RunConfig,
    setup: &mut Setup<W::Env>,
) -> Result<Box<dyn Agent>> {
    let p = &setup.problem;
    let states = Env::num_states(&p.env);
    let actions = discrete_actions(&p.env)?;
    let gamma = cfg.train.gamma as f32;
    let q = |successors: Successors, learn| -> Result<TabularQ> {
        check_actions(actions, Some((successors.members(), states)))?;
        Ok(TabularQ::new(
            cfg.tabular,
            successors,
            learn,
            states,
            actions,
            gamma,
        ))
    };
    Ok(match cfg.algo {
        Algo::Lpopl => Box::new(FlatAgent::lpopl(
            q(lpopl_successors(&p.automaton), Members::All)?,
            &p.automaton,
        )),
        Algo::DqnL => {
            let product = Product::new(&p.automaton);
            Box::new(FlatAgent::dqn_l(
                q(product.successors(&p.automaton), Members::Current)?,
                &p.automaton,
                product,
            ))
        }
        Algo::HrlE | Algo::HrlL => {
            let (props, options) = option_automaton(world, setup)?;
            let options_q = q(lpopl_successors(&options), Members::All)?;
            hrl_agent(cfg, &setup.problem, &options, props, options_q)
        }
    })
}

/// Builds the agent of `cfg.algo` with the DQN learner.
pub fn dqn_agent<W: World>(
    world: &W,
    cfg: &RunConfig,
    setup: &mut Setup<W::Env>,
) -> Result<Box<dyn Agent>> {
    let p = &setup.problem;
    let dqn = resolved_dqn_config(cfg, &p.env, &p.automaton);
    let n_features = Env::num_features(&p.env);
    let actions = discrete_actions(&p.env)?;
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
            let (props, options) = option_automaton(world, setup)?;
            let q = DqnQ::new(dqn, lpopl_successors(&options), n_features, actions, seed)?;
            hrl_agent(cfg, &setup.problem, &options, props, q)
        }
    })
}

/// The shared-torso DQN settings of a run: `cfg.shared_dqn` with the run's γ
/// and its threads (`dqn.threads`, 0: [`auto_shared_threads`]).
pub fn resolved_shared_dqn_config(cfg: &RunConfig) -> SharedDqnConfig {
    let mut shared = cfg.shared_dqn.clone();
    shared.gamma = cfg.train.gamma as f32;
    shared.threads = match cfg.dqn.threads {
        0 => auto_shared_threads(),
        t => t,
    };
    shared
}

/// Threads of a shared-torso DQN step when none were asked for: 2 on a machine
/// with 2 cores or more, else 1.
///
/// The step splits into two shares of about equal work whatever the number of
/// members (the target network's forward pass beside the online one's, each
/// layer's weight gradient beside its input gradient, Adam in two ranges), so a
/// second thread pays where it has a core of its own: 1.6× at LetterWorld's
/// shape on a quiet 2-core machine (`docs/performance.md`). On a machine whose
/// cores are busy with other work it waits for its turn at each of the step's
/// meetings and is slower than one; `--threads 1` is then the better choice.
pub fn auto_shared_threads() -> usize {
    if cores() >= 2 {
        2
    } else {
        1
    }
}

/// The agent of `cfg.algo` over a shared-torso DQN learner: LPOPL's sub-tasks or
/// HRL's options as its heads. DQN-L learns one member at a time from its own
/// episodes, which a shared torso does not serve: it is refused.
pub fn shared_dqn_agent<W: World>(
    world: &W,
    cfg: &RunConfig,
    setup: &mut Setup<W::Env>,
) -> Result<Box<dyn Agent>> {
    let shared = resolved_shared_dqn_config(cfg);
    let p = &setup.problem;
    let n_features = Env::num_features(&p.env);
    let actions = discrete_actions(&p.env)?;
    let seed = cfg.train.seed;
    Ok(match cfg.algo {
        Algo::Lpopl => {
            let successors = lpopl_successors(&p.automaton);
            let q = SharedDqnQ::new(shared, successors, n_features, actions, seed)?;
            Box::new(FlatAgent::lpopl(q, &p.automaton))
        }
        Algo::DqnL => anyhow::bail!(
            "dqn-l learns each (task, state) pair from its own episodes, which the \
             shared-dqn learner's one torso does not serve; use --learner dqn"
        ),
        Algo::HrlE | Algo::HrlL => {
            let (props, options) = option_automaton(world, setup)?;
            let successors = lpopl_successors(&options);
            let q = SharedDqnQ::new(shared, successors, n_features, actions, seed)?;
            hrl_agent(cfg, &setup.problem, &options, props, q)
        }
    })
}

/// The options of HRL: their propositions and the automaton of their formulas
/// ([`World::option_formulas`]).
pub fn option_automaton<W: World>(
    world: &W,
    setup: &mut Setup<W::Env>,
) -> Result<(Vec<Prop>, Automaton)> {
    let mask = setup.problem.automaton.mask();
    let vocab = setup.problem.env.vocab().clone();
    let (props, formulas) = world.option_formulas(&mut setup.tasks.store, &vocab, mask);
    anyhow::ensure!(
        !props.is_empty(),
        "HRL needs a proposition to make an option of, and the tasks have none"
    );
    let options = Automaton::build(
        &mut setup.tasks.store,
        &vocab,
        &formulas,
        &Alphabet::AllLabels,
    )?;
    Ok((props, options))
}

/// An HRL-E or HRL-L agent (as `cfg.algo` says) whose options learn with `q`.
pub fn hrl_agent<E: Env, Q: QFunctions + 'static>(
    cfg: &RunConfig,
    problem: &Problem<E>,
    options: &Automaton,
    props: Vec<Prop>,
    q: Q,
) -> Box<dyn Agent> {
    Box::new(HrlAgent::new(
        problem.env.num_states(),
        &problem.automaton,
        options,
        props,
        q,
        cfg.hrl,
        cfg.train.gamma,
        cfg.algo == Algo::HrlL,
    ))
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

    #[test]
    fn the_shared_torso_step_takes_the_dqn_threads_or_the_cores() {
        let mut cfg = RunConfig::default();
        cfg.train.gamma = 0.5;
        cfg.dqn.threads = 0;
        let auto = resolved_shared_dqn_config(&cfg);
        assert_eq!(auto.threads, cores().min(2));
        assert_eq!(auto.gamma, 0.5);
        for t in [1, 2] {
            cfg.dqn.threads = t;
            assert_eq!(resolved_shared_dqn_config(&cfg).threads, t);
        }
        // Not written: a run's settings read back are the same on any count.
        let toml = toml::to_string(&resolved_shared_dqn_config(&cfg)).unwrap();
        assert!(!toml.contains("threads"), "{toml}");
    }
}
