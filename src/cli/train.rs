//! `lpopl train`: one training run, written to a run folder as it goes.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use lpopl::algo::Algo;
use lpopl::experiment::run_folder::default_out;
use lpopl::experiment::train::{run_with, RunOptions};
use lpopl::run::option_key;
use lpopl::run::{Learner, Override, Preset, Settings};

/// The settings of a run beyond its flags (`train` and `reproduce` take them).
#[derive(Args)]
pub struct SettingsArgs {
    /// A settings file in the schema `config.toml` is written in (every key
    /// optional; a run's own `config.toml` reproduces it).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// A named bundle of settings under the file: `paper` (the defaults) or
    /// `public-code` (the network of the paper's public code).
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// Set one key, TOML value, after --config and the flags; repeatable:
    /// `--set dqn.bank.hidden=[64,64,64] --set dqn.bank.lr=3e-4`.
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl SettingsArgs {
    /// The layers these say, with `flags` between the file and the `--set`s.
    pub fn settings(&self, mut flags: Vec<Override>) -> Result<Settings> {
        for s in &self.set {
            flags.push(Override::parse(s)?);
        }
        Ok(Settings {
            preset: self.preset,
            file: self.config.clone(),
            overrides: flags,
        })
    }
}

#[derive(Args)]
pub struct TrainArgs {
    #[command(flatten)]
    settings: SettingsArgs,
    /// How the tasks are read (`train.semantics`): `cosafe`, the paper's, or
    /// `ltlf`, over finite traces, or `ltl`, infinite traces (tasks that never end:
    /// LPOPL, tabular or DQN, in the craft world; docs/ltl.md).
    /// [default: cosafe]
    #[arg(long, value_enum)]
    semantics: Option<lpopl::ltl::Semantics>,
    /// The algorithm (`algo`). [default: lpopl]
    #[arg(long, value_enum)]
    algo: Option<Algo>,
    /// The learner of the Q-functions (`learner`). [default: the world's: dqn, the
    /// paper's, in the craft world; sac in the zones world; shared-dqn in the letter
    /// world]
    #[arg(long, value_enum)]
    learner: Option<Learner>,
    /// The task set (`tasks`): `sequence`, `interleaving`, `safety` or a task file;
    /// in the zones world `zones-sequence`, `zones-interleaving`, `zones-avoidance`;
    /// in the letter world `letter-train`. [default: the world's: sequence;
    /// zones-sequence with --world zones; letter-train with --world letter]
    #[arg(long)]
    tasks: Option<String>,
    /// A task given as a limit-deterministic Büchi automaton, an HOA file (from
    /// Spot, Owl, Rabinizer or `lpopl ltl automaton F --semantics ltl --hoa`);
    /// repeatable; with --semantics ltl (`automata`: the files' text is kept in
    /// the settings). Alone, the automata are the tasks; with --tasks, both.
    #[arg(long, value_name = "FILE.hoa")]
    automaton: Vec<PathBuf>,
    /// The world (`world`): `craft`, the paper's, `zones`, the continuous one
    /// (docs/zones.md), or `letter`, the 7×7 torus of letters (docs/letter.md);
    /// the latter two bring their own task set, learner and layout unless they are
    /// named. [default: craft]
    #[arg(long, value_enum)]
    world: Option<lpopl::run::WorldKind>,
    /// The map (`map`): `0`..`9` (the paper's) or a map file; with `--world zones`
    /// the layout, `random` (a new one every episode), `0`..`3`, `random:SEED`,
    /// `field:SEED` or a layout file (`--layout` says the same); with `--world
    /// letter` the layout, `random` (a new one every episode), `random:SEED` or a
    /// layout file. [default: 0; random with --world letter]
    #[arg(long, visible_alias = "layout")]
    map: Option<String>,
    /// The seed of the run (`train.seed`). [default: 0]
    #[arg(long)]
    seed: Option<u64>,
    /// Training steps (`train.steps`). [default: 100000]
    #[arg(long)]
    steps: Option<u64>,
    /// Test every this many steps (`train.test_every`). [default: 100]
    #[arg(long)]
    test_every: Option<u64>,
    /// The probability that another action happens instead of the chosen one
    /// (`slip`). [default: 0]
    #[arg(long)]
    slip: Option<f64>,
    /// Tabular learning rate (`tabular.alpha`). [default: 1]
    #[arg(long)]
    alpha: Option<f32>,
    /// Initial tabular Q-value (`tabular.init`; the paper: 0; 1 is optimistic and
    /// explores more). [default: 0]
    #[arg(long)]
    q_init: Option<f32>,
    /// Threads for one DQN run, 1 or 2 (`dqn.threads`; the `shared-dqn` learner's
    /// too). [default: 2 for LPOPL with at least 20 sub-tasks on a machine with 2
    /// cores or more, where it pays; else 1]
    #[arg(long)]
    threads: Option<usize>,
    /// Save a checkpoint every this many steps, 0: never (`train.checkpoint_every`);
    /// an interrupted run started again with the same arguments resumes from its
    /// last checkpoint. [default: 10000]
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Warm start (`init_from`): begin from the LPOPL agent saved in this run
    /// folder (`train --save`): the sub-tasks it has learned keep their
    /// Q-functions, the others start fresh; on the same map a DQN agent's replay
    /// buffer is kept too.
    #[arg(long, value_name = "DIR")]
    init_from: Option<PathBuf>,
    /// The run folder [default: runs/<tasks>/<algo>/map<m>/seed<s>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Keep the trained agent in the run folder (`agent.bin`, safetensors weights),
    /// for `lpopl eval --load`.
    #[arg(long)]
    save: bool,
    /// Start afresh: ignore a checkpoint in the run folder, and overwrite a run
    /// there with other settings, finished or not.
    #[arg(long)]
    fresh: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

impl TrainArgs {
    /// The layers of settings: preset, file, then the flags, then every `--set`.
    pub fn settings(&self) -> Result<Settings> {
        let mut overrides = Vec::new();
        let mut flag = |option: &str, value: Option<toml::Value>| {
            if let Some(v) = value {
                let key = option_key(option).expect("an option with a key");
                let name = format!("--{}", option.replace('_', "-"));
                overrides.push(Override::new(key, v, &name));
            }
        };
        let name = |v: &dyn ToString| toml::Value::String(v.to_string());
        flag("algo", self.algo.map(|a| name(&a.name())));
        flag("learner", self.learner.map(|l| name(&l.as_str())));
        flag("tasks", self.tasks.as_ref().map(|t| name(t)));
        flag("map", self.map.as_ref().map(|m| name(m)));
        flag("semantics", self.semantics.map(|s| name(&s.name())));
        let files = self.automaton.iter().map(|p| name(&p.display())).collect();
        flag(
            "automaton",
            (!self.automaton.is_empty()).then_some(toml::Value::Array(files)),
        );
        flag(
            "init_from",
            self.init_from.as_ref().map(|d| name(&d.display())),
        );
        let int = |v: Option<u64>| v.map(|v| toml::Value::Integer(v as i64));
        flag("seed", int(self.seed));
        flag("steps", int(self.steps));
        flag("test_every", int(self.test_every));
        flag("checkpoint_every", int(self.checkpoint_every));
        flag("threads", int(self.threads.map(|t| t as u64)));
        let float = |v: Option<f64>| v.map(toml::Value::Float);
        flag("slip", float(self.slip));
        let short = |v: Option<f32>| float(v.map(lpopl::learn::short_f32::widen));
        flag("alpha", short(self.alpha));
        flag("q_init", short(self.q_init));
        if let Some(w) = self.world {
            overrides.push(Override::new("world", w.name(), "--world"));
        }
        self.settings.settings(overrides)
    }
}

pub fn run_cmd(a: TrainArgs) -> Result<()> {
    if let Some(t) = a.threads {
        anyhow::ensure!((1..=2).contains(&t), "--threads must be 1 or 2");
    }
    let cfg = a.settings()?.resolve()?;
    let out = a.out.unwrap_or_else(|| default_out(&cfg));
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(cfg.train.steps)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({per_sec}, eta {eta}) {msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    let opts = RunOptions {
        fresh: a.fresh,
        save: a.save,
        stop: None,
    };
    let summary = run_with(&cfg, &out, opts, |p| {
        bar.set_position(p.step);
        bar.set_message(format!("score {:.3}", p.mean()));
    })?;
    bar.finish_and_clear();
    outln!(
        "{} {} on {} {} {} seed {}: final score {:.3}, first 1.0 at {}, {} sub-tasks, {:.0} steps/s, {:.1} s",
        summary.algo,
        summary.learner,
        summary.tasks,
        cfg.world.map_noun(),
        summary.map,
        summary.seed,
        summary.final_score,
        summary.steps_to_1.map_or("never".to_string(), |s| format!("step {s}")),
        summary.subtasks,
        summary.steps_per_second,
        summary.seconds,
    );
    outln!("wrote {}", out.display());
    Ok(())
}
