//! One training run on tasks that never end (`--semantics ltl`, the craft world):
//! LPOPL over the states of the tasks' limit-deterministic automata
//! ([`crate::algo::omega`]), tested exactly ([`crate::eval::omega`]); DQN-L
//! (tabular) over each task's own states, each learning only in its own task's
//! episodes.
//!
//! The run folder holds `config.toml`, `curve.csv` (at every test, each task's
//! score: the greedy policy's expected accepting transitions in the first
//! `omega.horizon` steps over the most any policy has), `summary.json` and, with
//! `--save`, `agent.bin`, which [`load_saved`] reads back. Such a run has no
//! checkpoints: started again before it finished, it starts afresh; a finished
//! run is left as it is unless `--fresh` ([`run`]).

use std::fs;
use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use crate::algo::omega::{omega_successors, train_omega, GreedyTable, OmegaAgent};
use crate::algo::Tasks;
use crate::algo::{Algo, TestPoint};
use crate::env::craft::{self, CraftConfig, CraftMap, CraftWorld};
use crate::env::{Env, Model};
use crate::eval::omega::{max_probability, max_visits, policy_probability, policy_visits};
use crate::learn::{DqnQ, Members, QFunctions, TabularQ};
use crate::ltl::{Label, Ldba, Semantics, TaskLdba};
use crate::run::{
    parse_automaton, AutomatonTask, Learner, RunConfig, Summary, AGENT_FILE, CONFIG_FILE,
    CURVE_FILE, SUMMARY_FILE,
};

use super::agents::auto_threads;
use super::run_folder::{existing_run, lock_run_folder};

/// The world, the tasks' automaton and what is best there.
pub struct OmegaSetup {
    /// The craft world.
    pub env: CraftWorld,
    /// The automaton of the tasks.
    pub ldba: TaskLdba,
    /// The tasks' names.
    pub names: Vec<String>,
    /// The largest probability of satisfying each task.
    pub optimal_probability: Vec<f64>,
    /// The largest expected accepting transitions of each task in the first
    /// `omega.horizon` steps.
    pub optimal_visits: Vec<f64>,
}

/// Refuses what is not there for tasks that never end: other worlds, algorithms
/// and learners.
pub fn check(cfg: &RunConfig) -> Result<()> {
    if !cfg.world.is_craft() {
        bail!(
            "--semantics ltl is learned in the craft world only (not `{}`)",
            cfg.world.name()
        );
    }
    match (cfg.algo, cfg.learner) {
        (Algo::Lpopl, _) | (Algo::DqnL, Learner::Tabular) => {}
        (Algo::DqnL, _) => bail!(
            "--semantics ltl: DQN-L learns tasks that never end with the tabular learner \
             only (`--learner tabular`; its DQN over limit-deterministic automata is not \
             there yet)"
        ),
        (algo, _) => bail!(
            "--semantics ltl: LPOPL and DQN-L learn tasks that never end (not `{}`: HRL \
             over limit-deterministic automata is not there yet)",
            algo.name()
        ),
    }
    if !matches!(cfg.learner, Learner::Tabular | Learner::Dqn) {
        bail!(
            "--semantics ltl: the learner is `tabular` or `dqn` (not `{}`)",
            cfg.learner.as_str()
        );
    }
    if !cfg.train.arrivals.is_empty() || cfg.init_from.is_some() {
        bail!("--semantics ltl: no arriving tasks and no warm start (not there yet)");
    }
    Ok(())
}

/// The world of `cfg` and the automaton of its tasks (the formulas of `tasks`,
/// then the `automata`), with their optima.
pub fn setup(cfg: &RunConfig) -> Result<OmegaSetup> {
    check(cfg)?;
    let vocab = craft::vocab();
    let (mut ldbas, mut names) = (Vec::new(), Vec::new());
    let no_formulas = matches!(&cfg.tasks, Tasks::Formulas(fs) if fs.is_empty());
    if !no_formulas {
        let mut tasks = cfg.tasks.load_with("tasks", Some(&vocab), Semantics::Ltl)?;
        for (i, f) in tasks.formulas().into_iter().enumerate() {
            ldbas.push(Ldba::build(&mut tasks.store, &vocab, f)?);
            names.push(tasks.task_name(i));
        }
    }
    for a in &cfg.automata {
        let AutomatonTask::Text { name, hoa } = a else {
            bail!("automata: the file `{a:?}` was not read (settings are resolved first)");
        };
        let ldba = parse_automaton(hoa, Some(&vocab))
            .map_err(|e| anyhow::anyhow!("automaton `{name}`: {e}"))?;
        ldbas.push(ldba);
        names.push(name.clone());
    }
    if ldbas.is_empty() {
        bail!("no tasks: name formulas (--tasks) or automata (--automaton FILE.hoa)");
    }
    let all = ldbas
        .iter()
        .flat_map(|a| a.props())
        .fold(Label::EMPTY, |m, p| {
            vocab.lookup(p).map_or(m, |p| m.with(p))
        });
    let map = CraftMap::load(&cfg.map).with_context(|| format!("cannot load map `{}`", cfg.map))?;
    let world_cfg = CraftConfig {
        slip: cfg.slip,
        ..CraftConfig::for_tasks(all)
    };
    let env = CraftWorld::new(map, world_cfg)?;
    // LPOPL shares the states equal across tasks; DQN-L learns each task's own.
    let ldba = if cfg.algo == Algo::DqnL {
        TaskLdba::apart(&ldbas, &vocab, &env.labels())
    } else {
        TaskLdba::merged(&ldbas, &vocab, &env.labels())
    };
    Ok(with_optima(cfg, env, ldba, names))
}

/// The setup of `env` and `ldba`, its tasks named `names`, with their optima.
fn with_optima(cfg: &RunConfig, env: CraftWorld, ldba: TaskLdba, names: Vec<String>) -> OmegaSetup {
    let n = names.len();
    let optimal_probability = (0..n).map(|t| max_probability(&env, &ldba, t)).collect();
    let h = cfg.omega.horizon;
    let optimal_visits = (0..n).map(|t| max_visits(&env, &ldba, t, h)).collect();
    OmegaSetup {
        env,
        names,
        ldba,
        optimal_probability,
        optimal_visits,
    }
}

/// One task's result: the greedy policy's probability of satisfying it and its
/// expected accepting transitions in the first `omega.horizon` steps, beside the
/// best there are, and the score (visits over the best visits; 1 where the best
/// is 0).
#[derive(Clone, Debug, Serialize)]
pub struct TaskResult {
    /// The task's name.
    pub task: String,
    /// The greedy policy's probability of satisfying the task.
    pub probability: f64,
    /// The largest probability of satisfying it.
    pub optimal_probability: f64,
    /// The greedy policy's expected accepting transitions in H steps.
    pub accepting_visits: f64,
    /// The most expected accepting transitions in H steps.
    pub optimal_accepting_visits: f64,
    /// `accepting_visits / optimal_accepting_visits`.
    pub score: f64,
    /// Whether the task was composed from the run's sub-tasks
    /// ([`crate::compose::omega`]) rather than run as one of them.
    pub composed: bool,
}

/// `visits / best`, 1 where the best is 0.
fn score(visits: f64, best: f64) -> f64 {
    if best > 0.0 {
        visits / best
    } else {
        1.0
    }
}

/// The greedy policy of `agent` over every world state of `env`.
fn table<Q: QFunctions>(agent: &mut OmegaAgent<Q>, env: &CraftWorld) -> GreedyTable {
    let mut world = env.clone();
    let want = agent.q.needs_features();
    agent.greedy_table(Model::num_states(env), |s, features| {
        world.set_state(s);
        if want {
            features.resize(world.num_features(), 0.0);
            world.features(features);
        }
        world.label()
    })
}

/// Every task's scores (visits over the best) for `agent`'s greedy policy.
fn scores<Q: QFunctions>(su: &OmegaSetup, agent: &mut OmegaAgent<Q>, horizon: u64) -> Vec<f64> {
    let t = table(agent, &su.env);
    (0..su.names.len())
        .map(|i| {
            let v = policy_visits(&su.env, &su.ldba, i, &t, horizon);
            score(v, su.optimal_visits[i])
        })
        .collect()
}

/// Every task's result for `agent`.
pub fn results<Q: QFunctions>(
    su: &OmegaSetup,
    agent: &mut OmegaAgent<Q>,
    horizon: u64,
) -> Vec<TaskResult> {
    results_of(su, &table(agent, &su.env), horizon)
}

/// Every task's result for the greedy policy `t`.
pub fn results_of(su: &OmegaSetup, t: &GreedyTable, horizon: u64) -> Vec<TaskResult> {
    (0..su.names.len())
        .map(|i| {
            let visits = policy_visits(&su.env, &su.ldba, i, t, horizon);
            TaskResult {
                task: su.names[i].clone(),
                probability: policy_probability(&su.env, &su.ldba, i, t),
                optimal_probability: su.optimal_probability[i],
                accepting_visits: visits,
                optimal_accepting_visits: su.optimal_visits[i],
                score: score(visits, su.optimal_visits[i]),
                composed: false,
            }
        })
        .collect()
}

/// The learner of `cfg` over the automaton of `su`, its members learning from
/// every transition.
fn tabular_agent(cfg: &RunConfig, su: &OmegaSetup) -> OmegaAgent<TabularQ> {
    let gamma = cfg.train.gamma as f32;
    let succ = omega_successors(&su.ldba, &cfg.omega);
    let states = Model::num_states(&su.env);
    // DQN-L: only the member the behaviour follows learns, in its task's episodes.
    let learn = match cfg.algo {
        Algo::DqnL => Members::Current,
        _ => Members::All,
    };
    let q = TabularQ::new(cfg.tabular, succ, learn, states, 4, gamma);
    OmegaAgent::new(q, su.ldba.clone(), gamma)
}

/// The DQN learner of `cfg` over the automaton of `su`.
fn dqn_agent(cfg: &RunConfig, su: &OmegaSetup) -> Result<OmegaAgent<DqnQ>> {
    let gamma = cfg.train.gamma as f32;
    let mut dqn = cfg.dqn.clone();
    dqn.gamma = gamma;
    if dqn.feature_divisor == 0.0 {
        dqn.feature_divisor = su.env.default_feature_divisor();
    }
    if dqn.threads == 0 {
        dqn.threads = auto_threads(Algo::Lpopl, su.ldba.num_states());
    }
    let succ = omega_successors(&su.ldba, &cfg.omega);
    let n_features = su.env.num_features();
    let q = DqnQ::new(dqn, succ, n_features, 4, cfg.train.seed)?;
    Ok(OmegaAgent::new(q, su.ldba.clone(), gamma))
}

/// Trains as `cfg` says (its semantics `ltl`) and writes the run folder `out`
/// (see the module); `save` keeps the agent. `progress` sees every test point.
///
/// A run already in `out` is never lost by accident: unless `fresh`, a finished
/// run with these settings is left as it is (its summary returned, with a note on
/// stderr), and a run with other settings is an error that names them.
pub fn run(
    cfg: &RunConfig,
    out: &Path,
    save: bool,
    fresh: bool,
    progress: impl FnMut(&TestPoint),
) -> Result<Summary> {
    if !fresh {
        if let Some(done) = existing_run(out, cfg)? {
            eprintln!(
                "{}: this run is done already (summary.json, same settings); nothing to do",
                out.display()
            );
            return Ok(done);
        }
    }
    let su = setup(cfg)?;
    match cfg.learner {
        Learner::Tabular => run_agent(cfg, out, save, &su, tabular_agent(cfg, &su), progress),
        _ => run_agent(cfg, out, save, &su, dqn_agent(cfg, &su)?, progress),
    }
}

fn run_agent<Q: QFunctions>(
    cfg: &RunConfig,
    out: &Path,
    save: bool,
    su: &OmegaSetup,
    mut agent: OmegaAgent<Q>,
    mut progress: impl FnMut(&TestPoint),
) -> Result<Summary> {
    let started = Instant::now();
    fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let _lock = lock_run_folder(out)?;
    fs::write(out.join(CONFIG_FILE), cfg.to_toml())?;
    let _ = fs::remove_file(out.join(SUMMARY_FILE));
    let mut curve = fs::File::create(out.join(CURVE_FILE))?;
    writeln!(curve, "step,{},mean", su.names.join(","))?;
    let mut env = su.env.clone();
    let horizon = cfg.omega.horizon;
    let mut last = TestPoint {
        step: 0,
        rewards: vec![0.0; su.names.len()],
    };
    let mut steps_to_1 = None;
    let stats = train_omega(&mut env, &mut agent, &cfg.train, &cfg.omega, |step, a| {
        let point = TestPoint {
            step,
            rewards: scores(su, a, horizon),
        };
        let cells: Vec<String> = point.rewards.iter().map(|r| format!("{r:.6}")).collect();
        writeln!(curve, "{step},{},{:.6}", cells.join(","), point.mean())?;
        if steps_to_1.is_none() && point.mean() >= 1.0 - 1e-9 {
            steps_to_1 = Some(step);
        }
        progress(&point);
        last = point;
        Ok(())
    })?;
    curve.flush()?;
    if save {
        let mut bytes = Vec::new();
        agent.q.save(&mut bytes)?;
        fs::write(out.join(AGENT_FILE), bytes)?;
    }
    let summary = Summary {
        final_score: last.mean(),
        steps_to_1,
        steps: stats.steps,
        steps_per_second: stats.steps as f64 / stats.train_seconds.max(1e-9),
        subtasks: su.ldba.num_states(),
        members: agent.q.members(),
        seconds: started.elapsed().as_secs_f64(),
        test_seconds: stats.test_seconds,
        episodes: stats.episodes,
        visits: 0,
        algo: cfg.algo.name().to_string(),
        tasks: su_tasks_name(cfg),
        map: cfg
            .map
            .parse::<u64>()
            .map_or_else(|_| cfg.map.clone().into(), Into::into),
        seed: cfg.train.seed,
        learner: cfg.learner.as_str().to_string(),
        optimal_steps: Vec::new(),
    };
    fs::write(
        out.join(SUMMARY_FILE),
        serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(summary)
}

/// The name of the run's task set.
fn su_tasks_name(cfg: &RunConfig) -> String {
    match &cfg.tasks {
        Tasks::Set(s) => s.clone(),
        Tasks::Formulas(fs) if fs.is_empty() => "automata".into(),
        Tasks::Formulas(_) => "formulas".into(),
    }
}

/// Reads the agent saved in the run folder `dir` (an `ltl` run trained with
/// `--save`): the run's setup and the agent's greedy policy over it.
///
/// # Errors
/// If the folder holds no such run or agent.
pub fn load_saved(dir: &Path, cfg: &RunConfig) -> Result<(OmegaSetup, GreedyTable)> {
    let su = setup(cfg)?;
    let path = dir.join(AGENT_FILE);
    let bytes = fs::read(&path).with_context(|| {
        format!(
            "cannot read {} (train with --save to keep the agent)",
            path.display()
        )
    })?;
    let bad = || format!("{} is not an agent of this run", path.display());
    let table = match cfg.learner {
        Learner::Tabular => {
            let mut agent = tabular_agent(cfg, &su);
            agent.q.load(&mut &bytes[..]).with_context(bad)?;
            table(&mut agent, &su.env)
        }
        _ => {
            let mut agent = dqn_agent(cfg, &su)?;
            agent.q.load(&mut &bytes[..]).with_context(bad)?;
            table(&mut agent, &su.env)
        }
    };
    Ok((su, table))
}

/// Task 0 of `ldba` under the greedy policy `table`, beside the best there is;
/// `composed` says whether the policy is a plan over the run's sub-tasks.
pub fn evaluate(
    env: &CraftWorld,
    ldba: &TaskLdba,
    table: &GreedyTable,
    name: &str,
    horizon: u64,
    composed: bool,
) -> TaskResult {
    let visits = policy_visits(env, ldba, 0, table, horizon);
    let best = max_visits(env, ldba, 0, horizon);
    TaskResult {
        task: name.to_string(),
        probability: policy_probability(env, ldba, 0, table),
        optimal_probability: max_probability(env, ldba, 0),
        accepting_visits: visits,
        optimal_accepting_visits: best,
        score: score(visits, best),
        composed,
    }
}

/// The tasks of `tasks` (formulas read under `--semantics ltl`) and of
/// `automata` (read by [`crate::run::AutomatonTask`]'s rules) as names and
/// automata over the craft world's propositions, for
/// [`crate::compose::run::omega_eval`].
///
/// # Errors
/// A task that does not read, or an automaton too large to build.
pub fn other_tasks(
    tasks: Option<&Tasks>,
    automata: &[AutomatonTask],
) -> Result<Vec<(String, Ldba)>> {
    let vocab = craft::vocab();
    let mut out = Vec::new();
    if let Some(t) = tasks {
        let mut set = t.load_with("--tasks", Some(&vocab), Semantics::Ltl)?;
        for (i, f) in set.formulas().into_iter().enumerate() {
            out.push((set.task_name(i), Ldba::build(&mut set.store, &vocab, f)?));
        }
    }
    for a in automata {
        if let AutomatonTask::Text { name, hoa } = a {
            let ldba = parse_automaton(hoa, Some(&vocab))
                .map_err(|e| anyhow::anyhow!("automaton `{name}`: {e}"))?;
            out.push((name.clone(), ldba));
        }
    }
    Ok(out)
}
