//! One training run: build the problem from names, train, and write the run folder
//! (`config.toml`, `curve.csv` as it goes, `summary.json` at the end).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::algo::flat::{FlatAgent, Product};
use crate::algo::hrl::HrlAgent;
use crate::algo::{self, Agent, Algo, Problem, Resumed, Tasks, TestPoint};
use crate::checkpoint as ck;
use crate::env::craft::{self, CraftConfig, CraftMap, CraftWorld};
use crate::env::Env;
use crate::eval::optimal::{optimal_steps, optimal_value, value_of_steps};
use crate::learn::{QFunctions, TabularQ};
use crate::ltl::{Alphabet, Automaton, FormulaId, Label, Prop, Store, TaskSet};
use crate::run::config::differences;
use crate::run::{
    Learner, RunConfig, Summary, AGENT_FILE, CHECKPOINT_FILE, CONFIG_FILE, CURVE_FILE, LOCK_FILE,
    SUMMARY_FILE,
};

/// A built problem, with what the run folder reports about it.
pub struct Setup<E = CraftWorld> {
    /// The problem.
    pub problem: Problem<E>,
    /// The task set (formulas and names).
    pub tasks: TaskSet,
    /// The fewest steps of each task (None: unsatisfiable).
    pub optimal_steps: Vec<Option<u32>>,
    /// The success threshold of the curriculum.
    pub p_succ: f64,
}

/// Loads the tasks and the map and computes the optimal values: every task of the
/// run, those that arrive during it too ([`run_tasks`]).
pub fn setup(cfg: &RunConfig) -> Result<Setup> {
    let (tasks, present) = run_tasks(cfg)?;
    let n = *present.last().expect("one stage at least");
    setup_of(cfg, tasks, n)
}

/// Where the problems of a run come from: the environment and its tasks. The run
/// folder ([`run_in`]) and the agents are the same whatever the world; [`Craft`]
/// is the paper's, and the Python package brings any Gymnasium environment.
pub trait World {
    /// The environment.
    type Env: Env;
    /// Every task of the run, those that arrive during it too, in one store; and
    /// the number of tasks present in each stage of the run.
    fn run_tasks(&self, cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)>;
    /// The problem of the first `present` tasks of `tasks` (all of a run's tasks).
    fn setup(&self, cfg: &RunConfig, tasks: TaskSet, present: usize) -> Result<Setup<Self::Env>>;
    /// Every label the environment can produce (sub-tasks are matched over them
    /// when tasks arrive during a run).
    fn labels(&self, env: &Self::Env) -> Result<Vec<Label>>;
    /// Warm-starts `agent` (fresh, for `cfg` on `setup`) from the agent saved in
    /// the run folder `dir` ([`RunConfig::init_from`]).
    fn warm_start(
        &self,
        cfg: &RunConfig,
        setup: &Setup<Self::Env>,
        agent: &mut dyn Agent,
        dir: &Path,
    ) -> Result<crate::experiment::transfer::Inherited>;
}

/// The settings a run writes into its `config.toml`: `cfg` with what the run
/// resolves against its environment and automaton (the DQN settings: γ, the
/// feature divisor, the threads) spelled out.
pub fn written_config<E: Env>(cfg: &RunConfig, env: &E, automaton: &Automaton) -> RunConfig {
    let mut written = cfg.clone();
    if cfg.learner == Learner::Dqn {
        written.dqn = crate::experiment::resolved_dqn_config(cfg, env, automaton);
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

/// Whether the run folder `out` holds a run, finished or not, with other settings
/// than `written` (what a run writes, [`config_to_write`]). `None`: no run there,
/// or one with these settings.
pub fn other_settings(out: &Path, written: &RunConfig) -> Option<Clash> {
    let path = out.join(CONFIG_FILE);
    let on_disk = fs::read_to_string(&path).ok()?;
    if on_disk == written.to_toml() {
        return None;
    }
    Some(match crate::run::Settings::from_file(&path).resolve() {
        Ok(theirs) => Clash::Differ(differences(&theirs, written)),
        Err(e) => Clash::Unreadable(e),
    })
}

/// How a run folder's settings clash with a run's ([`other_settings`]).
#[derive(Debug)]
pub enum Clash {
    /// The keys that differ, as `key: there → here` lines; none if the settings
    /// are the same, written differently.
    Differ(Vec<String>),
    /// Its `config.toml` does not read as settings (an older lpopl may have
    /// written it).
    Unreadable(crate::run::ConfigError),
}

impl std::fmt::Display for Clash {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Clash::Differ(d) if d.is_empty() => {
                f.write_str("the same settings written differently")
            }
            Clash::Differ(d) => write!(f, "there → here:\n  {}", d.join("\n  ")),
            Clash::Unreadable(e) => write!(f, "its config.toml is not readable as one ({e})"),
        }
    }
}

/// The craft world of the paper: tasks by name or file, maps by number or file.
pub struct Craft;

impl World for Craft {
    type Env = CraftWorld;

    fn run_tasks(&self, cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
        run_tasks(cfg)
    }

    fn setup(&self, cfg: &RunConfig, tasks: TaskSet, present: usize) -> Result<Setup> {
        setup_of(cfg, tasks, present)
    }

    fn labels(&self, env: &CraftWorld) -> Result<Vec<Label>> {
        Ok(env.labels())
    }

    fn warm_start(
        &self,
        cfg: &RunConfig,
        setup: &Setup,
        agent: &mut dyn Agent,
        dir: &Path,
    ) -> Result<crate::experiment::transfer::Inherited> {
        let p = &setup.problem;
        crate::experiment::transfer::warm_start(cfg, &p.env, &p.automaton, agent, dir)
    }
}

/// Every task of a run: `cfg.tasks`, then the tasks of each of
/// `cfg.train.arrivals` in order, in one store; and the number of tasks present in
/// each stage of the run (before the first arrival, after it, …).
pub fn run_tasks(cfg: &RunConfig) -> Result<(TaskSet, Vec<usize>)> {
    let vocab = craft::vocab();
    let semantics = cfg.train.semantics;
    let mut tasks = cfg.tasks.load_with("tasks", Some(&vocab), semantics)?;
    let mut present = vec![tasks.tasks.len()];
    for (i, a) in cfg.train.arrivals.iter().enumerate() {
        let set = a
            .tasks
            .load_with(&format!("train.arrivals[{i}]"), Some(&vocab), semantics)?;
        for t in set.tasks {
            let formula = crate::ltl::parse_formula(
                &t.source,
                &mut crate::ltl::Names::Known(&vocab),
                &mut tasks.store,
            )?;
            tasks.tasks.push(crate::ltl::tasks::Task { formula, ..t });
        }
        present.push(tasks.tasks.len());
    }
    Ok((tasks, present))
}

/// The problem of the first `present` tasks of `tasks` (all of a run's tasks). The
/// world is the same whichever tasks are present: with the clock when any task of
/// the run mentions `is_night`.
pub fn setup_of(cfg: &RunConfig, mut tasks: TaskSet, present: usize) -> Result<Setup> {
    let (env, automaton, all) = craft_problem(cfg, &mut tasks, present)?;
    let gamma = cfg.train.gamma;
    let steps: Vec<Option<u32>> = automaton
        .tasks()
        .iter()
        .map(|&t| optimal_steps(&env, &automaton, t))
        .collect();
    let optimal = if cfg.slip > 0.0 {
        automaton
            .tasks()
            .iter()
            .map(|&t| optimal_value(&env, &automaton, t, gamma))
            .collect()
    } else {
        steps.iter().map(|&s| value_of_steps(s, gamma)).collect()
    };
    let night = all.contains(craft::IS_NIGHT);
    let p_succ = cfg
        .train
        .curriculum
        .p_succ
        .unwrap_or(if night { 0.5 } else { 0.9 });
    Ok(Setup {
        problem: Problem::new(env, automaton, optimal),
        tasks,
        optimal_steps: steps,
        p_succ,
    })
}

/// The craft world and the automaton of the first `present` tasks of `tasks`
/// (which keeps only those), and every proposition of all of them.
fn craft_problem(
    cfg: &RunConfig,
    tasks: &mut TaskSet,
    present: usize,
) -> Result<(CraftWorld, Automaton, Label)> {
    let vocab = craft::vocab();
    let all = Label(
        tasks
            .formulas()
            .iter()
            .fold(0, |m, &f| m | tasks.store.props(f).0),
    );
    tasks.tasks.truncate(present);
    let formulas = tasks.formulas();
    let automaton = Automaton::build(&mut tasks.store, &vocab, &formulas, &Alphabet::AllLabels)?;
    let map = CraftMap::load(&cfg.map).with_context(|| format!("cannot load map `{}`", cfg.map))?;
    let world_cfg = CraftConfig {
        slip: cfg.slip,
        ..CraftConfig::for_tasks(all)
    };
    Ok((CraftWorld::new(map, world_cfg)?, automaton, all))
}

/// The option formulas of HRL: `F p` for every proposition of the tasks; in the
/// craft world (a vocabulary with `is_night` and `at_shelter`), for its object
/// propositions, and with the clock their safe version
/// `(is_night -> at_shelter) U (p & (is_night -> at_shelter))`.
pub fn option_formulas(
    store: &mut Store,
    vocab: &crate::ltl::Vocab,
    mask: crate::ltl::Label,
) -> (Vec<Prop>, Vec<FormulaId>) {
    let clock = vocab
        .lookup("is_night")
        .zip(vocab.lookup("at_shelter"))
        .filter(|&(n, s)| n == craft::IS_NIGHT && s == craft::AT_SHELTER);
    let props: Vec<Prop> = mask
        .props()
        .filter(|&p| clock.is_none_or(|(n, s)| p != n && p != s))
        .collect();
    let night = clock.filter(|&(n, _)| mask.contains(n));
    let formulas = props
        .iter()
        .map(|&p| {
            let goal = store.prop(p);
            if let Some((is_night, at_shelter)) = night {
                let not_night = store.not_prop(is_night);
                let shelter = store.prop(at_shelter);
                let safe = store.or2(not_night, shelter);
                let body = store.and2(goal, safe);
                store.until(safe, body)
            } else {
                store.eventually(goal)
            }
        })
        .collect();
    (props, formulas)
}

/// The options of HRL: their propositions and the automaton of their formulas.
pub fn option_automaton<E: Env>(setup: &mut Setup<E>) -> Result<(Vec<Prop>, Automaton)> {
    let mask = setup.problem.automaton.mask();
    let vocab = setup.problem.env.vocab().clone();
    let (props, formulas) = option_formulas(&mut setup.tasks.store, &vocab, mask);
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

/// Builds the agent of `cfg.algo` with the tabular learner.
pub fn tabular_agent<E: Env>(cfg: &RunConfig, setup: &mut Setup<E>) -> Result<Box<dyn Agent>> {
    let p = &setup.problem;
    let states = Env::num_states(&p.env);
    let actions = Env::num_actions(&p.env);
    let gamma = cfg.train.gamma as f32;
    let q = |members| TabularQ::new(cfg.tabular, members, states, actions, gamma);
    Ok(match cfg.algo {
        Algo::Lpopl => Box::new(FlatAgent::lpopl(
            q(p.automaton.num_subtasks()),
            &p.automaton,
        )),
        Algo::DqnL => {
            let product = Product::new(&p.automaton);
            Box::new(FlatAgent::dqn_l(
                q(product.pairs.len()),
                &p.automaton,
                product,
            ))
        }
        Algo::HrlE | Algo::HrlL => {
            let (props, options) = option_automaton(setup)?;
            let options_q = q(options.num_subtasks());
            hrl_agent(cfg, &setup.problem, &options, props, options_q)
        }
    })
}

/// Writes `bytes` to `path` atomically (a temporary file, then a rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

/// How [`run_with`] treats the run folder.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Start afresh: ignore a checkpoint in the run folder, and overwrite a run
    /// there with other settings, finished or not.
    pub fresh: bool,
    /// Save the trained agent at the end: `agent.bin` (what [`load_agent`] reads),
    /// network weights as `weights*.safetensors`, and `subtasks.json`.
    pub save: bool,
    /// Set from elsewhere (a Ctrl-C handler) to stop the run after the step under
    /// way: a checkpoint of that step is written, and the run returns
    /// [`algo::Interrupted`].
    pub stop: Option<Arc<AtomicBool>>,
}

/// Rebuilds the agent saved in the run folder `dir` (by a run with
/// [`RunOptions::save`]), on the map `map` if given (it must have the same objects'
/// layout size for a DQN agent, and the same size for a tabular one).
pub fn load_agent(dir: &Path, map: Option<&str>) -> Result<(RunConfig, Setup, Box<dyn Agent>)> {
    load_agent_in(&Craft, dir, |cfg| {
        if let Some(m) = map {
            cfg.map = m.to_string();
        }
    })
}

/// A saved agent read back: its configuration, problem and agent.
pub type Loaded<E> = (RunConfig, Setup<E>, Box<dyn Agent>);

/// Like [`load_agent`], in any world; `adjust` may change the configuration read
/// from the folder before the problem is built.
pub fn load_agent_in<W: World>(
    world: &W,
    dir: &Path,
    adjust: impl FnOnce(&mut RunConfig),
) -> Result<Loaded<W::Env>> {
    let path = dir.join(CONFIG_FILE);
    let mut cfg = crate::run::Settings::from_file(&path)
        .resolve()
        .with_context(|| format!("{} is not a run configuration", dir.display()))?;
    adjust(&mut cfg);
    let (tasks, present) = world.run_tasks(&cfg)?;
    let n = *present.last().expect("one stage at least");
    let mut su = world.setup(&cfg, tasks, n)?;
    let mut agent = build_agent(&cfg, &mut su)?;
    let path = dir.join(AGENT_FILE);
    let bytes = fs::read(&path).with_context(|| {
        format!(
            "cannot read {} (train with --save to keep the agent)",
            path.display()
        )
    })?;
    // The run names its tasks by file: the sub-tasks the agent was saved with must
    // be the ones that file gives now.
    if let Ok(text) = fs::read_to_string(dir.join("subtasks.json")) {
        let saved: Vec<String> = serde_json::from_str(&text).with_context(|| {
            format!(
                "{} is not a list of formulas",
                dir.join("subtasks.json").display()
            )
        })?;
        let a = &su.problem.automaton;
        let now: Vec<&str> = a.subtasks().map(|q| a.states()[q].text.as_str()).collect();
        anyhow::ensure!(
            saved == now,
            "{}: the agent was saved with other sub-tasks than its task file `{}` gives now \
             ({} then, {} now): has the file changed?",
            dir.display(),
            cfg.tasks,
            saved.len(),
            now.len()
        );
    }
    agent
        .load(&mut bytes.as_slice())
        .with_context(|| format!("{} does not fit this configuration and map", path.display()))?;
    Ok((cfg, su, agent))
}

const CHECKPOINT_MAGIC: &[u8; 8] = b"LPOPLCK\0";
const CHECKPOINT_VERSION: u64 = 1;

/// FNV-1a over `bytes` (detects a corrupt checkpoint body).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// What a checkpoint holds besides the training state: what `run` needs to
/// finish the run folder as an uninterrupted run would.
#[derive(Debug, Serialize, Deserialize)]
struct RunProgress {
    /// `config.toml` as written.
    config: String,
    /// Curve rows (after the header) written up to the checkpoint.
    rows: u64,
    steps_to_1: Option<u64>,
    /// The last test point (step, rewards).
    last: Option<(u64, Vec<f64>)>,
    /// The stage of the run (0 before the first arrival of tasks, 1 after it, …).
    #[serde(default)]
    stage: usize,
}

/// A checkpoint file: magic, version, body length, body checksum, body; the body
/// is the [`RunProgress`] then the training state.
fn encode_checkpoint(progress: &RunProgress, state: &[u8]) -> Result<Vec<u8>> {
    let mut body = Vec::with_capacity(state.len() + 1024);
    ck::put_json(&mut body, progress)?;
    ck::put_bytes(&mut body, state)?;
    let mut out = Vec::with_capacity(body.len() + 32);
    out.extend_from_slice(CHECKPOINT_MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a(&body).to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// Reads a checkpoint file; any defect is an error (never a panic).
fn decode_checkpoint(bytes: &[u8]) -> std::result::Result<(RunProgress, Vec<u8>), String> {
    if bytes.len() < 32 || &bytes[..8] != CHECKPOINT_MAGIC {
        return Err("not a checkpoint (bad magic or too short)".into());
    }
    let word = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    if word(8) != CHECKPOINT_VERSION {
        return Err(format!(
            "checkpoint version {} (expected {CHECKPOINT_VERSION})",
            word(8)
        ));
    }
    let body = &bytes[32..];
    if word(16) != body.len() as u64 {
        return Err(format!(
            "truncated checkpoint ({} of {} bytes)",
            body.len(),
            word(16)
        ));
    }
    if word(24) != fnv1a(body) {
        return Err("corrupt checkpoint (checksum mismatch)".into());
    }
    let mut r = body;
    let progress: RunProgress = ck::get_json(&mut r).map_err(|e| e.to_string())?;
    let state = ck::get_bytes(&mut r, u64::MAX).map_err(|e| e.to_string())?;
    Ok((progress, state))
}

/// Writes `bytes` to `path` through `path.tmp`, synced, then a rename.
fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut name = path.as_os_str().to_owned();
    name.push(".tmp");
    let tmp = PathBuf::from(name);
    let mut f =
        fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    fs::rename(&tmp, path)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

/// The first `1 + rows` lines of `curve.csv` (header and rows), if it has them.
fn curve_prefix(path: &Path, rows: u64) -> Option<String> {
    let text = fs::read_to_string(path).ok()?;
    let mut end = 0;
    for _ in 0..=rows {
        let nl = text[end..].find('\n')?;
        end += nl + 1;
    }
    Some(text[..end].to_string())
}

/// The run folder's writers, called by the training loop.
struct RunHooks<P> {
    curve: std::io::BufWriter<fs::File>,
    checkpoint: PathBuf,
    progress: RunProgress,
    report: P,
    stop: Option<Arc<AtomicBool>>,
    /// Task columns of the curve: every task of the run, those that have not
    /// arrived yet empty.
    columns: usize,
}

impl<P: FnMut(&TestPoint)> algo::Hooks for RunHooks<P> {
    fn on_test(&mut self, point: &TestPoint) -> Result<()> {
        let mut cells: Vec<String> = point.rewards.iter().map(|r| format!("{r:.6}")).collect();
        cells.resize(self.columns.max(cells.len()), String::new());
        writeln!(
            self.curve,
            "{},{},{:.6}",
            point.step,
            cells.join(","),
            point.mean()
        )?;
        self.curve.flush()?;
        self.progress.rows += 1;
        if self.progress.steps_to_1.is_none() && point.mean() >= 1.0 - 1e-9 {
            self.progress.steps_to_1 = Some(point.step);
        }
        (self.report)(point);
        self.progress.last = Some((point.step, point.rewards.clone()));
        Ok(())
    }

    fn on_checkpoint(&mut self, _step: u64, state: &[u8]) -> Result<()> {
        // The curve rows the checkpoint counts must survive a power loss too.
        self.curve.get_ref().sync_data()?;
        write_synced(&self.checkpoint, &encode_checkpoint(&self.progress, state)?)
    }

    fn should_stop(&mut self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }
}

/// Builds the agent of `cfg`.
pub fn build_agent<E: Env>(cfg: &RunConfig, setup: &mut Setup<E>) -> Result<Box<dyn Agent>> {
    match cfg.learner {
        Learner::Tabular => tabular_agent(cfg, setup),
        Learner::Dqn => crate::experiment::dqn_agent(cfg, setup),
    }
}

/// Trains as `cfg` says and writes the run folder `out`. `progress` is told the
/// step and mean score at every test. Resumes from a checkpoint in `out` (see
/// [`run_with`]).
pub fn run(cfg: &RunConfig, out: &Path, progress: impl FnMut(&TestPoint)) -> Result<Summary> {
    run_with(cfg, out, RunOptions::default(), progress)
}

/// Takes the run folder's lock file, held until the returned file is dropped (or
/// the process ends, however it ends), so that two processes never train into one
/// folder: a second `lpopl train` or `lpopl reproduce` on it fails at once.
fn lock_run_folder(out: &Path) -> Result<fs::File> {
    let path = out.join(LOCK_FILE);
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(fs::TryLockError::WouldBlock) => anyhow::bail!(
            "{} is in use: another process is training into it (wait for it, or stop it)",
            out.display()
        ),
        Err(fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("cannot lock {}", path.display()))
        }
    }
}

/// Like [`run`]. Unless `opts.fresh`, a checkpoint in `out` (written every
/// `cfg.train.checkpoint_every` steps) whose configuration is `config.toml` and
/// this run's exactly is resumed: `curve.csv` is cut back to the rows it counts and
/// training continues, so the folder ends as an uninterrupted run's would (timings
/// aside). An unusable checkpoint means a fresh start, with a note on stderr. The
/// checkpoint is deleted once `summary.json` is written.
///
/// A run already in `out` is never lost by accident: unless `opts.fresh`, a
/// folder whose `config.toml` holds other settings is an error that names them,
/// and a finished run with these settings is left as it is and its summary
/// returned (with a note on stderr).
///
/// With `cfg.init_from`, a fresh start begins from the agent saved there
/// ([`crate::experiment::transfer::warm_start`]); a resumed run does not read it
/// again (its checkpoint holds the whole agent). With `cfg.train.arrivals`, the
/// run trains in stages, one per set of tasks present: at each arrival the
/// automaton is rebuilt over the tasks present, a larger agent takes over the
/// smaller one's sub-tasks ([`crate::experiment::transfer::inherit`]), and the
/// curriculum appends the new tasks; a checkpoint records its stage.
pub fn run_with(
    cfg: &RunConfig,
    out: &Path,
    opts: RunOptions,
    progress: impl FnMut(&TestPoint),
) -> Result<Summary> {
    run_in(&Craft, cfg, out, opts, progress, &mut None)
}

/// Like [`run_with`], in any world. The agent trained (to the end, or to where
/// the run stopped with an error after its start) is left in `trained`.
pub fn run_in<W: World>(
    world: &W,
    cfg: &RunConfig,
    out: &Path,
    opts: RunOptions,
    progress: impl FnMut(&TestPoint),
    trained: &mut Option<Box<dyn Agent>>,
) -> Result<Summary> {
    let started = Instant::now();
    cfg.validate()?;
    let (all_tasks, present) = world.run_tasks(cfg)?;
    // Stage j trains up to `ends[j]` with the first `present[j]` tasks.
    let ends: Vec<u64> = cfg
        .train
        .arrivals
        .iter()
        .map(|a| a.step)
        .chain([cfg.train.steps])
        .collect();
    let total = *present.last().expect("one stage at least");
    let mut final_setup = Some(world.setup(cfg, all_tasks.clone(), total)?);
    let written = {
        let p = &final_setup.as_ref().expect("just built").problem;
        written_config(cfg, &p.env, &p.automaton)
    };
    let mut stage_setup = |j: usize| -> Result<Setup<W::Env>> {
        match final_setup.take() {
            Some(s) if j + 1 == present.len() => Ok(s),
            _ => world.setup(cfg, all_tasks.clone(), present[j]),
        }
    };
    let config_text = written.to_toml();
    let config_path = out.join(CONFIG_FILE);
    let ckpt_path = out.join(CHECKPOINT_FILE);
    let curve_path = out.join(CURVE_FILE);
    let summary_path = out.join(SUMMARY_FILE);
    if !opts.fresh {
        if let Some(done) = existing_run(out, &written)? {
            eprintln!(
                "{}: this run is done already (summary.json, same settings); nothing to do",
                out.display()
            );
            return Ok(done);
        }
    }
    fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let _lock = lock_run_folder(out)?;
    let _ = fs::remove_file(&summary_path);

    let mut resumed = None;
    let mut run_progress = RunProgress {
        config: config_text.clone(),
        rows: 0,
        steps_to_1: None,
        last: None,
        stage: 0,
    };
    let mut restored = None;
    if !opts.fresh && ckpt_path.exists() {
        let attempt = (|| -> std::result::Result<_, String> {
            let bytes = fs::read(&ckpt_path).map_err(|e| e.to_string())?;
            let (saved, state) = decode_checkpoint(&bytes)?;
            let on_disk = fs::read_to_string(&config_path).unwrap_or_default();
            if saved.config != config_text || on_disk != config_text {
                return Err("its configuration is not this run's".into());
            }
            if saved.stage >= present.len() {
                return Err("its stage is not one of this run's".into());
            }
            let prefix = curve_prefix(&curve_path, saved.rows)
                .ok_or("curve.csv has fewer rows than the checkpoint counts")?;
            let mut setup = stage_setup(saved.stage).map_err(|e| format!("{e:#}"))?;
            let mut agent = build_agent(&written, &mut setup).map_err(|e| format!("{e:#}"))?;
            let r = algo::restore(&setup.problem, agent.as_mut(), &state)
                .map_err(|e| format!("cannot restore: {e}"))?;
            Ok((saved, prefix, r, setup, agent))
        })();
        match attempt {
            Ok((saved, prefix, r, setup, agent)) => {
                fs::write(&curve_path, prefix)
                    .with_context(|| format!("cannot write {}", curve_path.display()))?;
                eprintln!(
                    "{}: resuming from the checkpoint at step {}",
                    out.display(),
                    r.step()
                );
                run_progress = saved;
                resumed = Some(r);
                restored = Some((setup, agent));
            }
            Err(why) => {
                eprintln!(
                    "{}: not resuming from {CHECKPOINT_FILE} ({why}); starting afresh",
                    out.display()
                );
            }
        }
    }
    let first_stage = run_progress.stage;
    let (mut setup, mut agent) = match restored {
        Some(r) => r,
        None => {
            let mut setup = stage_setup(0)?;
            let mut agent = build_agent(&written, &mut setup)?;
            if let Some(dir) = &cfg.init_from {
                let got = world.warm_start(&written, &setup, agent.as_mut(), Path::new(dir))?;
                eprintln!(
                    "{}: warm start from {dir}: {} of {} sub-tasks keep their Q-functions{}",
                    out.display(),
                    got.kept,
                    got.kept + got.fresh,
                    if got.replay {
                        ", and the replay buffer is kept"
                    } else {
                        ""
                    }
                );
            }
            (setup, agent)
        }
    };
    // Wall time of the run's earlier processes, up to the checkpoint resumed.
    let earlier = resumed.as_ref().map_or(0.0, Resumed::seconds);
    let curve = if resumed.is_some() {
        fs::OpenOptions::new()
            .append(true)
            .open(&curve_path)
            .with_context(|| format!("cannot open {}", curve_path.display()))?
    } else {
        let _ = fs::remove_file(&ckpt_path);
        write_atomic(&config_path, config_text.as_bytes())?;
        let mut f = fs::File::create(&curve_path)
            .with_context(|| format!("cannot create {}", curve_path.display()))?;
        let names: Vec<String> = (0..all_tasks.tasks.len())
            .map(|i| all_tasks.task_name(i))
            .collect();
        writeln!(f, "step,{},mean", names.join(","))?;
        f
    };
    let mut hooks = RunHooks {
        curve: std::io::BufWriter::new(curve),
        checkpoint: ckpt_path.clone(),
        progress: run_progress,
        report: progress,
        stop: opts.stop.clone(),
        columns: total,
    };
    let mut stats = None;
    let result = (|| -> Result<()> {
        for j in first_stage..present.len() {
            if j > first_stage {
                // Tasks arrive: a larger automaton and agent, which keeps what the
                // smaller one learned.
                let mut next = stage_setup(j)?;
                let mut grown = build_agent(&written, &mut next)?;
                crate::experiment::transfer::inherit(
                    agent.as_mut(),
                    &setup.problem.automaton,
                    grown.as_mut(),
                    &next.problem.automaton,
                    &world.labels(&next.problem.env)?,
                    true,
                )?;
                (setup, agent) = (next, grown);
                if let Some(r) = resumed.as_mut() {
                    r.add_tasks(present[j] - present[j - 1]);
                }
            }
            hooks.progress.stage = j;
            let stage_cfg = algo::TrainConfig {
                steps: ends[j],
                ..cfg.train.clone()
            };
            let (s, end) = algo::train_stage(
                &setup.problem,
                agent.as_mut(),
                &stage_cfg,
                setup.p_succ,
                resumed.take(),
                &mut hooks,
            )?;
            stats = Some(s);
            resumed = Some(end);
        }
        Ok(())
    })();
    if let Err(e) = result {
        *trained = Some(agent);
        return Err(e);
    }
    let stats = stats.expect("one stage at least");
    hooks.curve.flush()?;
    let RunProgress {
        steps_to_1, last, ..
    } = hooks.progress;
    drop(hooks.curve);
    let seconds = earlier + started.elapsed().as_secs_f64();
    let summary = Summary {
        final_score: last.as_ref().map_or(0.0, |(step, rewards)| {
            TestPoint {
                step: *step,
                rewards: rewards.clone(),
            }
            .mean()
        }),
        steps_to_1,
        steps: stats.steps,
        steps_per_second: stats.steps as f64 / stats.train_seconds.max(1e-9),
        subtasks: setup.problem.automaton.num_subtasks(),
        members: agent.num_members(),
        seconds,
        test_seconds: stats.test_seconds,
        episodes: stats.episodes,
        visits: stats.visits,
        algo: cfg.algo.name().into(),
        tasks: setup.tasks.name.clone(),
        map: cfg
            .map
            .parse::<u32>()
            .map_or_else(|_| cfg.map.clone().into(), Into::into),
        seed: cfg.train.seed,
        learner: cfg.learner.as_str().into(),
        optimal_steps: setup.optimal_steps.clone(),
    };
    if opts.save {
        save_agent(out, &setup.problem.automaton, agent.as_ref())?;
    }
    write_atomic(
        &summary_path,
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    let _ = fs::remove_file(&ckpt_path);
    *trained = Some(agent);
    Ok(summary)
}

/// Writes what [`load_agent`] reads of a trained agent into the run folder `out`:
/// `agent.bin`, the network weights (`weights*.safetensors`) and `subtasks.json`
/// (the sub-tasks of `automaton`, in member order).
pub fn save_agent(out: &Path, automaton: &Automaton, agent: &dyn Agent) -> Result<()> {
    let mut bytes = Vec::new();
    agent.save(&mut bytes).context("cannot save the agent")?;
    write_atomic(&out.join(AGENT_FILE), &bytes)?;
    agent
        .export_weights(out)
        .context("cannot write the network weights")?;
    let a = automaton;
    let subtasks: Vec<&str> = a.subtasks().map(|q| a.states()[q].text.as_str()).collect();
    write_atomic(
        &out.join("subtasks.json"),
        serde_json::to_string_pretty(&subtasks)?.as_bytes(),
    )
}

/// What `out` holds of an earlier run: `Ok(Some(summary))` for a finished run with
/// the settings `written`, `Ok(None)` for no run or an unfinished one with these
/// settings (to resume), and an error naming the differences for a run with other
/// settings.
fn existing_run(out: &Path, written: &RunConfig) -> Result<Option<Summary>> {
    let finished = out.join(SUMMARY_FILE);
    if let Some(clash) = other_settings(out, written) {
        let what = if finished.exists() {
            "a finished run"
        } else {
            "an unfinished run"
        };
        anyhow::bail!(
            "{} holds {what} with other settings; {clash}\n\
             (use --fresh to overwrite it, or another --out)",
            out.display()
        );
    }
    if !finished.exists() {
        return Ok(None);
    }
    let text = fs::read_to_string(&finished)
        .with_context(|| format!("cannot read {}", finished.display()))?;
    match serde_json::from_str(&text) {
        Ok(summary) => Ok(Some(summary)),
        // A damaged summary: the run is redone (its checkpoint is gone).
        Err(_) => Ok(None),
    }
}

/// The default run folder of a configuration: `runs/<tasks>/<algo>/map<m>/seed<s>`.
pub fn default_out(cfg: &RunConfig) -> PathBuf {
    let tasks = match &cfg.tasks {
        Tasks::Set(t) => Path::new(t)
            .file_stem()
            .map_or_else(|| t.clone(), |s| s.to_string_lossy().into_owned()),
        Tasks::Formulas(_) => "tasks".into(),
    };
    let map = Path::new(&cfg.map)
        .file_stem()
        .map_or_else(|| cfg.map.clone(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("runs")
        .join(tasks)
        .join(cfg.algo.name())
        .join(format!("map{map}"))
        .join(format!("seed{}", cfg.train.seed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::BankConfig;

    const MAP: &str = "XXXXXXX\nXA   aX\nX     X\nX   b X\nXXXXXXX\n";
    const TASKS: &str = "F got_wood  # wood\nF (got_wood & F used_toolshed)  # plank\n";

    fn tiny_dqn(dir: &Path, algo: Algo) -> RunConfig {
        let map = dir.join("tiny.map");
        let tasks = dir.join("tiny.ltl");
        fs::write(&map, MAP).unwrap();
        fs::write(&tasks, TASKS).unwrap();
        let mut cfg = RunConfig {
            algo,
            learner: Learner::Dqn,
            tasks: tasks.to_string_lossy().into_owned().into(),
            map: map.to_string_lossy().into_owned(),
            ..RunConfig::default()
        };
        cfg.train.steps = 4_000;
        cfg.train.test_every = 500;
        cfg.train.seed = 7;
        cfg.train.epsilon.steps = 1_000;
        cfg.train.curriculum.min_steps = 500;
        cfg.dqn.learning_starts = 200;
        cfg.dqn.bank = BankConfig {
            hidden: vec![32, 32],
            lr: 1e-3,
            ..BankConfig::default()
        };
        cfg
    }

    #[test]
    fn dqn_lpopl_solves_a_tiny_map_deterministically() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = tiny_dqn(dir.path(), Algo::Lpopl);
        let a = run(&cfg, &dir.path().join("a"), |_| {}).unwrap();
        assert_eq!(a.final_score, 1.0, "DQN LPOPL did not learn the tiny map");
        run(&cfg, &dir.path().join("b"), |_| {}).unwrap();
        let curve = |r: &str| fs::read_to_string(dir.path().join(r).join("curve.csv")).unwrap();
        assert_eq!(curve("a"), curve("b"), "same seed, different curves");
        let written = fs::read_to_string(dir.path().join("a").join("config.toml")).unwrap();
        let back: RunConfig = toml::from_str(&written).unwrap();
        assert_eq!(back.dqn.feature_divisor, 12.0);
        assert_eq!(back.dqn.learning_starts, 200);
    }

    #[test]
    fn dqn_l_and_hrl_run_with_the_dqn_learner() {
        let dir = tempfile::tempdir().unwrap();
        for (i, algo) in [Algo::DqnL, Algo::HrlE, Algo::HrlL].into_iter().enumerate() {
            let mut cfg = tiny_dqn(dir.path(), algo);
            cfg.train.steps = 1_000;
            let s = run(&cfg, &dir.path().join(i.to_string()), |_| {}).unwrap();
            assert_eq!(s.steps, 1_000);
        }
    }
}
