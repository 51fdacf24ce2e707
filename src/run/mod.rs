//! The run folder's contract, shared by what writes run folders
//! ([`crate::experiment`]) and what reads them ([`crate::eval`]): the schema of
//! `config.toml` and how a run's settings are layered ([`RunConfig`], [`Settings`];
//! in `config.rs`; tasks given as automata, [`AutomatonTask`], in `automata.rs`),
//! and the folder's file names and `summary.json` ([`Summary`]; in `folder.rs`).

mod automata;
mod config;
mod folder;

pub use automata::{parse_automaton, read_automata, AutomatonFileError, AutomatonTask};
pub use config::{
    differences, option_key, ConfigError, Learner, Override, Preset, RunConfig, Settings,
    WorldKind, OPTION_KEYS,
};
pub use folder::{
    Summary, AGENT_FILE, ALGOS, CHECKPOINT_FILE, CONFIG_FILE, CURVE_FILE, EXPERIMENTS, LOCK_FILE,
    SUBTASKS_FILE, SUMMARY_FILE,
};
