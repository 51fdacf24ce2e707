//! A run's settings: the schema of `config.toml` ([`RunConfig`]) and how settings
//! are layered into one ([`Settings`]).
//!
//! Every key is optional and defaults to the paper's value. Layers, lowest first:
//! the defaults, a [`Preset`], a TOML file in the schema that `config.toml` is
//! written in, then single-key [`Override`]s in order (the command line's flags and
//! its `--set KEY=VALUE`s). An unknown key or a value of the wrong type is an error
//! that names the key and where it came from (for a misspelt key, with the valid
//! keys of its table). A run's own `config.toml`, read back as the file layer,
//! gives the same run bit for bit.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};
use thiserror::Error;

use crate::algo::hrl::HrlConfig;
use crate::algo::{Algo, Tasks, TrainConfig};
use crate::env::zones::{Observation, ZonesConfig};
use crate::learn::sac::SacConfig;
use crate::learn::shared::SharedDqnConfig;
use crate::learn::{DqnConfig, TabularConfig};

use super::automata::{read_automata, AutomatonFileError, AutomatonTask};

/// The function approximator of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Learner {
    /// Tabular Q-learning (exact, fast on small maps).
    Tabular,
    /// Deep Q-networks, as in the paper.
    Dqn,
    /// Soft actor-critic, for continuous actions (an environment whose actions
    /// are a box).
    Sac,
    /// Deep Q-networks whose members share one torso, one linear head each: for
    /// many members over a wide observation (the letter world).
    #[serde(rename = "shared-dqn")]
    #[value(name = "shared-dqn")]
    SharedDqn,
}

impl Learner {
    /// The name used on the command line and in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Learner::Tabular => "tabular",
            Learner::Dqn => "dqn",
            Learner::Sac => "sac",
            Learner::SharedDqn => "shared-dqn",
        }
    }
}

/// The world a run trains in.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum WorldKind {
    /// The paper's craft world (`map`: `0`..`9` or a map file).
    #[default]
    Craft,
    /// The continuous zones world (`map`: `random`, a new layout every episode,
    /// or one layout for every episode, `0`..`3`, `random:SEED`, `field:SEED` or
    /// a layout file); see `docs/zones.md`.
    Zones,
    /// The letter world, a 7×7 torus of letters (`map`: `random`, a new layout
    /// every episode, `random:SEED` or a layout file, one layout for every
    /// episode); see `docs/letter.md`.
    Letter,
}

impl WorldKind {
    /// Whether this is the craft world (the default, which `config.toml` leaves
    /// out).
    pub fn is_craft(&self) -> bool {
        *self == WorldKind::Craft
    }

    /// The task set and the learner a run in this world takes where its settings
    /// name none ([`Settings::resolve`]): the craft world's are the paper's
    /// (`sequence`, DQN), the zones world's its own sequence tasks and SAC (its
    /// actions are continuous), the letter world's its training family
    /// (`letter-train-pairs`) and the shared-torso DQN.
    pub fn defaults(self) -> (&'static str, Learner) {
        match self {
            WorldKind::Craft => ("sequence", Learner::Dqn),
            WorldKind::Zones => ("zones-train", Learner::Sac),
            WorldKind::Letter => ("letter-train-pairs", Learner::SharedDqn),
        }
    }

    /// The `map` a run in this world takes where its settings name none
    /// ([`Settings::resolve`]): map `0` in the craft world, `random` (a new layout
    /// every episode) in the zones and the letter world.
    pub fn default_map(self) -> &'static str {
        match self {
            WorldKind::Craft => "0",
            WorldKind::Zones | WorldKind::Letter => "random",
        }
    }

    /// The name of the world in settings and on the command line: `craft`,
    /// `zones` or `letter`.
    pub fn name(self) -> &'static str {
        match self {
            WorldKind::Craft => "craft",
            WorldKind::Zones => "zones",
            WorldKind::Letter => "letter",
        }
    }

    /// What a run's `map` key is in this world, in words: a `map` of the craft
    /// world, a `layout` of the zones and the letter world.
    pub fn map_noun(self) -> &'static str {
        match self {
            WorldKind::Craft => "map",
            WorldKind::Zones | WorldKind::Letter => "layout",
        }
    }
}

/// Everything that defines a run; written to `config.toml` in the run folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// The algorithm. [default: lpopl]
    pub algo: Algo,
    /// The learner of the Q-functions. [default: the world's
    /// ([`WorldKind::defaults`]): dqn (the paper) in the craft world, sac in the
    /// zones world, shared-dqn in the letter world]
    pub learner: Learner,
    /// The task set: a built-in name (`sequence`, `interleaving`, `safety`; in the
    /// zones world `zones-sequence`, `zones-interleaving`, `zones-avoidance`; in
    /// the letter world `letter-train`), a file, or a list of formulas. [default:
    /// the world's: sequence in the craft world, zones-sequence in the zones world,
    /// letter-train in the letter world]
    pub tasks: Tasks,
    /// The world: `craft`, `zones` or `letter`. [default: craft, left out of
    /// `config.toml`]
    #[serde(skip_serializing_if = "WorldKind::is_craft")]
    pub world: WorldKind,
    /// The map: `0`..`9` (the paper's) or a file; in the zones world the layout,
    /// `random` (a new one every episode), `0`..`3`, `random:SEED`, `field:SEED`
    /// or a layout file; in the letter world the layout,
    /// `random` (a new one every episode), `random:SEED` or a layout file.
    /// [default: the world's ([`WorldKind::default_map`]): 0; random in the
    /// letter world]
    #[serde(deserialize_with = "string_or_integer")]
    pub map: String,
    /// The probability that another action happens instead. [default: 0.0]
    pub slip: f64,
    /// A warm start: the run folder of a saved LPOPL agent (`train --save`) whose
    /// learned sub-tasks this run starts from (`train --init-from DIR`). Part of the
    /// settings, so a run started again with it resumes (its checkpoint holds the
    /// whole agent; the folder is read only on a fresh start) and a finished one is
    /// left alone. [default: none, a cold start]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init_from: Option<String>,
    /// The training loop.
    pub train: TrainConfig,
    /// The tabular learner.
    pub tabular: TabularConfig,
    /// The HRL meta-controller.
    pub hrl: HrlConfig,
    /// The DQN learner (used with `learner = "dqn"`).
    pub dqn: DqnConfig,
    /// The SAC learner (used with `learner = "sac"`; written only when it differs
    /// from the defaults, so the settings of other runs read as before).
    #[serde(skip_serializing_if = "is_default_sac")]
    pub sac: SacConfig,
    /// The shared-torso DQN learner (used with `learner = "shared-dqn"`; written
    /// only when it differs from the defaults, as `sac`).
    #[serde(skip_serializing_if = "is_default_shared_dqn")]
    pub shared_dqn: SharedDqnConfig,
    /// The zones world's settings (used with `world = "zones"`; written only when
    /// one is set, as `sac`).
    #[serde(skip_serializing_if = "is_default_zones")]
    pub zones: ZonesConfig,
    /// Learning tasks that never end (`train.semantics = "ltl"`; written when
    /// not the defaults).
    #[serde(skip_serializing_if = "is_default_omega")]
    pub omega: crate::algo::omega::OmegaConfig,
    /// Tasks given as limit-deterministic Büchi automata (`train --automaton
    /// FILE.hoa`, under `train.semantics = "ltl"`): paths of HOA files, which the
    /// resolved settings hold as tables of each task's `name` and the file's text
    /// (`hoa`). With `tasks` named too the run has both, the formulas first;
    /// alone, the automata are the tasks (`tasks = []`). [default: none]
    #[serde(
        deserialize_with = "super::automata::one_or_many",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub automata: Vec<AutomatonTask>,
}

fn is_default_omega(omega: &crate::algo::omega::OmegaConfig) -> bool {
    *omega == crate::algo::omega::OmegaConfig::default()
}

fn is_default_zones(zones: &ZonesConfig) -> bool {
    *zones == ZonesConfig::default()
}

fn is_default_sac(sac: &SacConfig) -> bool {
    *sac == SacConfig::default()
}

fn is_default_shared_dqn(shared: &SharedDqnConfig) -> bool {
    *shared == SharedDqnConfig::default()
}

impl Default for RunConfig {
    fn default() -> Self {
        let (tasks, learner) = WorldKind::Craft.defaults();
        RunConfig {
            algo: Algo::Lpopl,
            learner,
            tasks: tasks.into(),
            world: WorldKind::Craft,
            map: "0".into(),
            slip: 0.0,
            init_from: None,
            train: TrainConfig::default(),
            tabular: TabularConfig::default(),
            hrl: HrlConfig::default(),
            dqn: DqnConfig::default(),
            sac: SacConfig::default(),
            shared_dqn: SharedDqnConfig::default(),
            zones: ZonesConfig::default(),
            omega: crate::algo::omega::OmegaConfig::default(),
            automata: Vec::new(),
        }
    }
}

/// `map = 0` in a file means the map named `0`.
fn string_or_integer<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        S(String),
        I(i64),
    }
    Ok(match Either::deserialize(d) {
        Ok(Either::S(s)) => s,
        Ok(Either::I(i)) => i.to_string(),
        Err(_) => return Err(serde::de::Error::custom("expected a string or an integer")),
    })
}

impl RunConfig {
    /// The resolved settings as the text of `config.toml`.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a run configuration is always TOML")
    }

    /// Refuses `automata` outside `train.semantics = "ltl"`.
    fn check_automata(&self) -> Result<(), ConfigError> {
        if self.automata.is_empty() || self.train.semantics == crate::ltl::Semantics::Ltl {
            return Ok(());
        }
        Err(ConfigError::Invalid {
            key: "automata".into(),
            why: "(--automaton) are tasks over infinite traces: they need \
                  train.semantics = \"ltl\" (--semantics ltl)"
                .into(),
        })
    }

    /// Checks what the types alone do not: counts that must be positive, rates
    /// that must be probabilities. Each error names its key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, why: &str| {
            Err(ConfigError::Invalid {
                key: key.into(),
                why: why.into(),
            })
        };
        let t = &self.train;
        if t.steps == 0 {
            return bad("train.steps", "must be at least 1");
        }
        if t.test_every == 0 {
            return bad("train.test_every", "must be at least 1");
        }
        self.check_automata()?;
        let o = &self.omega;
        if !(o.accepting_discount > 0.0 && o.accepting_discount < 1.0) {
            return bad("omega.accepting_discount", "must be in (0, 1)");
        }
        if o.episode_steps == 0 {
            return bad("omega.episode_steps", "must be at least 1");
        }
        if o.horizon == 0 {
            return bad("omega.horizon", "must be at least 1");
        }
        if !(o.reward_scale > 0.0 && o.reward_scale.is_finite()) {
            return bad("omega.reward_scale", "must be positive and finite");
        }
        if !(t.gamma > 0.0 && t.gamma <= 1.0) {
            return bad("train.gamma", "must be in (0, 1]");
        }
        let mut last = 0;
        for a in &t.arrivals {
            if a.step <= last || a.step >= t.steps {
                return bad(
                    "train.arrivals",
                    "steps must increase, from 1 and below train.steps",
                );
            }
            last = a.step;
        }
        if !t.arrivals.is_empty() && self.algo != Algo::Lpopl {
            return bad("train.arrivals", "need algo = \"lpopl\"");
        }
        if !(0.0..1.0).contains(&self.slip) {
            return bad("slip", "must be in [0, 1)");
        }
        if !(self.tabular.alpha > 0.0 && self.tabular.alpha <= 1.0) {
            return bad("tabular.alpha", "must be in (0, 1]");
        }
        if self.dqn.threads > 2 {
            return bad("dqn.threads", "must be 0 (automatic), 1 or 2");
        }
        let b = &self.dqn.bank;
        if b.hidden.is_empty() || b.hidden.contains(&0) {
            return bad("dqn.bank.hidden", "must list at least one positive width");
        }
        if !(b.lr > 0.0 && b.lr.is_finite()) {
            return bad("dqn.bank.lr", "must be positive");
        }
        if !(b.init_sigma > 0.0 && b.init_sigma.is_finite()) {
            return bad("dqn.bank.init_sigma", "must be positive");
        }
        if self.dqn.feature_divisor.is_nan() || self.dqn.feature_divisor < 0.0 {
            return bad(
                "dqn.feature_divisor",
                "must be positive, or 0 for the map's width + height",
            );
        }
        for (key, v) in [
            ("dqn.batch", self.dqn.batch),
            ("dqn.replay", self.dqn.replay),
        ] {
            if v == 0 {
                return bad(key, "must be at least 1");
            }
        }
        for (key, v) in [
            ("dqn.train_every", self.dqn.train_every),
            ("dqn.target_every", self.dqn.target_every),
        ] {
            if v == 0 {
                return bad(key, "must be at least 1");
            }
        }
        if let Err(why) = self.sac.check() {
            return bad("sac", &why);
        }
        let layout_order = self.zones.observation == Some(Observation::Layout);
        if self.world == WorldKind::Zones && self.map == "random" && layout_order {
            return bad(
                "zones.observation",
                "= \"layout\" lists the zones in the layout's order, which means nothing \
                 with map = \"random\" (a new layout every episode): use \"sorted\" or \"lidar\"",
            );
        }
        Ok(())
    }
}

/// A named bundle of settings, applied below the file and the overrides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// The paper's text (the defaults): two hidden layers of 64, features divided by
    /// the map's width + height, Glorot-uniform weights, zero biases, mean loss.
    Paper,
    /// The network of the paper's public code: three hidden ReLU layers of 64, raw
    /// features (distances 0–40, hours 0–18), weights from a normal truncated at 2σ
    /// with σ = 0.1, biases 0.1, and the loss half the sum over the minibatch. The
    /// public code computes in float64; lpopl stays in float32.
    PublicCode,
}

impl std::str::FromStr for Preset {
    type Err = ConfigError;

    /// A preset by its [`Preset::name`].
    fn from_str(s: &str) -> Result<Preset, ConfigError> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Preset::ALL.iter().map(|p| p.name()).collect();
                ConfigError::Invalid {
                    key: "preset".into(),
                    why: format!("`{s}` is not one of `{}`", names.join("`, `")),
                }
            })
    }
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 2] = [Preset::Paper, Preset::PublicCode];

    /// The name on the command line and in Python (clap's kebab-case name agrees).
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::PublicCode => "public-code",
        }
    }

    /// The settings the preset changes, in `config.toml`'s schema.
    pub fn toml(self) -> &'static str {
        match self {
            Preset::Paper => "",
            Preset::PublicCode => {
                "[dqn]\nfeature_divisor = 1\n\n[dqn.bank]\nhidden = [64, 64, 64]\n\
                 init = \"truncated-normal\"\ninit_sigma = 0.1\ninit_bias = 0.1\nloss = \"sum\"\n"
            }
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The options of `lpopl train` (and `lpopl.train` in Python) that stand for one
/// key each: (option, key).
pub const OPTION_KEYS: [(&str, &str); 15] = [
    ("algo", "algo"),
    ("learner", "learner"),
    ("tasks", "tasks"),
    ("map", "map"),
    ("seed", "train.seed"),
    ("steps", "train.steps"),
    ("test_every", "train.test_every"),
    ("checkpoint_every", "train.checkpoint_every"),
    ("threads", "dqn.threads"),
    ("slip", "slip"),
    ("alpha", "tabular.alpha"),
    ("q_init", "tabular.init"),
    ("init_from", "init_from"),
    ("semantics", "train.semantics"),
    ("automaton", "automata"),
];

/// The key an option of [`OPTION_KEYS`] sets.
pub fn option_key(option: &str) -> Option<&'static str> {
    OPTION_KEYS
        .iter()
        .find(|(o, _)| *o == option)
        .map(|&(_, k)| k)
}

/// One key set to one value: a flag of the command line or a `--set KEY=VALUE`.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// The dotted key, e.g. `dqn.bank.hidden`.
    pub key: String,
    /// The value.
    pub value: toml::Value,
    /// Where it came from, for errors: `--set`, `--steps`, ….
    pub source: String,
}

impl Override {
    /// `key` set to `value`, from `source`.
    pub fn new(key: &str, value: impl Into<toml::Value>, source: &str) -> Override {
        Override {
            key: key.into(),
            value: value.into(),
            source: source.into(),
        }
    }

    /// Every leaf of `table` as an override from `source`, in the table's order
    /// (`{dqn = {bank = {lr = 1e-3}}}` sets `dqn.bank.lr`).
    pub fn all_of(table: &toml::Table, source: &str) -> Vec<Override> {
        fn walk(prefix: &str, t: &toml::Table, source: &str, out: &mut Vec<Override>) {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    toml::Value::Table(inner) => walk(&key, inner, source, out),
                    v => out.push(Override::new(&key, v.clone(), source)),
                }
            }
        }
        let mut out = Vec::new();
        walk("", table, source, &mut out);
        out
    }

    /// Reads `KEY=VALUE`, VALUE in TOML (`[64, 64, 64]`, `1e-4`, `"x"`, `true`); a
    /// VALUE that is not TOML is taken as a string (`tasks=sequence`).
    pub fn parse(text: &str) -> Result<Override, ConfigError> {
        let (key, raw) = text.split_once('=').ok_or_else(|| ConfigError::Set {
            text: text.into(),
            why: "expected KEY=VALUE".into(),
        })?;
        let key = key.trim();
        let valid = !key.is_empty()
            && key.split('.').all(|part| {
                !part.is_empty()
                    && part
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            });
        if !valid {
            return Err(ConfigError::Set {
                text: text.into(),
                why: format!("`{key}` is not a dotted key (e.g. dqn.bank.lr)"),
            });
        }
        let raw = raw.trim();
        let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
            Ok(mut t) => t.remove("v").expect("the key just parsed"),
            Err(_) => toml::Value::String(raw.to_string()),
        };
        Ok(Override::new(key, value, &format!("--set {text}")))
    }
}

/// Where a run's settings come from; [`Settings::resolve`] layers them.
#[derive(Clone, Debug, Default)]
pub struct Settings {
    /// A preset, over the defaults.
    pub preset: Option<Preset>,
    /// A TOML file in `config.toml`'s schema, over the preset.
    pub file: Option<PathBuf>,
    /// Single keys, over the file, applied in order.
    pub overrides: Vec<Override>,
}

/// What is wrong with a run's settings.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also the error's `source`).
        cause: std::io::Error,
    },
    /// The file is not TOML.
    #[error("{}: not valid TOML: {message}", path.display())]
    Syntax {
        /// The file.
        path: PathBuf,
        /// The parser's message, with the line and column.
        message: String,
    },
    /// A key is unknown or its value has the wrong type.
    #[error("{origin}: `{key}`: {message}")]
    Key {
        /// The file, or the flag (`--set`, `--preset`, …).
        origin: String,
        /// The dotted key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A `--set` that is not `KEY=VALUE`.
    #[error("--set `{text}`: {why}")]
    Set {
        /// The argument.
        text: String,
        /// What is wrong.
        why: String,
    },
    /// A file of `automata` that cannot be read or is not an automaton lpopl
    /// learns.
    #[error(transparent)]
    Automaton(#[from] AutomatonFileError),
    /// A value of the right type that is out of range.
    #[error("`{key}` {why}")]
    Invalid {
        /// The dotted key.
        key: String,
        /// What is wrong.
        why: String,
    },
}

impl Settings {
    /// The settings of `file` alone.
    pub fn from_file(path: &Path) -> Settings {
        Settings {
            file: Some(path.to_path_buf()),
            ..Settings::default()
        }
    }

    /// Layers the settings into one configuration and validates it. The task set,
    /// the learner and the map, where no layer names them, are the world's
    /// ([`WorldKind::defaults`], [`WorldKind::default_map`]).
    pub fn resolve(&self) -> Result<RunConfig, ConfigError> {
        let mut table = toml::Table::new();
        if let Some(p) = self.preset {
            let layer: toml::Table = toml::from_str(p.toml()).expect("a preset is valid TOML");
            check(&layer, &format!("--preset {p}"))?;
            merge(&mut table, layer);
        }
        if let Some(path) = &self.file {
            let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
                path: path.clone(),
                cause: source,
            })?;
            let layer: toml::Table = toml::from_str(&text).map_err(|e| ConfigError::Syntax {
                path: path.clone(),
                message: e.to_string().trim_end().to_string(),
            })?;
            check(&layer, &path.display().to_string())?;
            merge(&mut table, layer);
        }
        for o in &self.overrides {
            set(&mut table, o)?;
            check(&table, &o.source)?;
        }
        let mut cfg = deserialize(&table, "the settings")?;
        let (tasks, learner) = cfg.world.defaults();
        if !table.contains_key("tasks") {
            cfg.tasks = match cfg.automata.is_empty() {
                true => tasks.into(),
                false => Tasks::Formulas(Vec::new()),
            };
        }
        if !table.contains_key("learner") {
            cfg.learner = learner;
        }
        if !table.contains_key("map") {
            cfg.map = cfg.world.default_map().into();
        }
        cfg.validate()?;
        let known = cfg.world.is_craft().then(crate::env::craft::vocab);
        read_automata(&mut cfg.automata, known.as_ref())?;
        Ok(cfg)
    }
}

/// Deserialises `table`, naming the dotted key of a failure.
fn deserialize(table: &toml::Table, source: &str) -> Result<RunConfig, ConfigError> {
    serde_path_to_error::deserialize(toml::Value::Table(table.clone())).map_err(|e| {
        let key = e.path().to_string();
        // The deserialiser appends "in `table`": the key already says where.
        let message = e.into_inner().to_string();
        let message = plain_types(message.lines().next().unwrap_or_default());
        ConfigError::Key {
            origin: source.into(),
            key,
            message,
        }
    })
}

/// serde's message with the Rust type it expected ("expected u64", "expected struct
/// DqnConfig") said in TOML's words ("expected a non-negative integer", "expected a
/// table").
fn plain_types(message: &str) -> String {
    let Some(i) = message.rfind("expected ") else {
        return message.to_string();
    };
    let (head, wanted) = message.split_at(i + "expected ".len());
    let plain = match wanted {
        "u8" | "u16" | "u32" | "u64" | "usize" => "a non-negative integer",
        "i8" | "i16" | "i32" | "i64" | "isize" => "an integer",
        "f32" | "f64" => "a number",
        w if w.starts_with("struct ") => "a table",
        w => w,
    };
    format!("{head}{plain}")
}

/// Checks that `layer` alone is a valid (partial) configuration.
fn check(layer: &toml::Table, source: &str) -> Result<(), ConfigError> {
    deserialize(layer, source).map(drop)
}

/// Merges `layer` into `base`, tables key by key, other values replaced.
fn merge(base: &mut toml::Table, layer: toml::Table) {
    for (k, v) in layer {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(l)) => merge(b, l),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Sets the dotted key of `o` in `table`, making the tables on the way.
fn set(table: &mut toml::Table, o: &Override) -> Result<(), ConfigError> {
    let parts: Vec<&str> = o.key.split('.').collect();
    let (last, path) = parts.split_last().expect("split yields one part at least");
    let mut t = table;
    for (i, part) in path.iter().enumerate() {
        let entry = t
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            _ => {
                return Err(ConfigError::Key {
                    origin: o.source.clone(),
                    key: parts[..=i].join("."),
                    message: "is a value, not a table".into(),
                })
            }
        };
    }
    t.insert(last.to_string(), o.value.clone());
    Ok(())
}

/// The settings that differ between two configurations, as `key: a → b` lines
/// (dotted keys, in the schema's order).
pub fn differences(a: &RunConfig, b: &RunConfig) -> Vec<String> {
    fn flat(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    flat(&key, v, out);
                }
            }
            v => out.push((prefix.to_string(), v.to_string())),
        }
    }
    let (mut fa, mut fb) = (Vec::new(), Vec::new());
    flat("", &toml::Value::try_from(a).expect("TOML"), &mut fa);
    flat("", &toml::Value::try_from(b).expect("TOML"), &mut fb);
    let mut out = Vec::new();
    for (k, va) in &fa {
        match fb.iter().find(|(kb, _)| kb == k) {
            Some((_, vb)) if vb == va => {}
            Some((_, vb)) => out.push(format!("{k}: {va} → {vb}")),
            None => out.push(format!("{k}: {va} → (absent)")),
        }
    }
    for (k, vb) in &fb {
        if !fa.iter().any(|(ka, _)| ka == k) {
            out.push(format!("{k}: (absent) → {vb}"));
        }
    }
    out
}

#[cfg(test)]
mod tests;
