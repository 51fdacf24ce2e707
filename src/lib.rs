//! lpopl: teaching many LTL tasks at once to a reinforcement-learning agent.
//!
//! The pipeline follows the data, each module importing only those before it:
//! [`ltl`] parses tasks (co-safe or finite-trace), progresses them and extracts the
//! automaton of sub-tasks; [`checkpoint`] holds the binary helpers every part of a
//! checkpoint writes itself with; [`env`](mod@env) holds the environments that label their
//! states with propositions (the craft, zones and letter worlds) and the exact
//! [`Model`](crate::env::Model) that planning reads; [`learn`] holds the learners of the sub-tasks'
//! Q-functions (tabular, the DQN and SAC banks, their kernels, replay buffer and
//! threads); [`algo`] holds the agents (LPOPL and the baselines), the curriculum and
//! the training loop; [`run`] is a run's contract: its settings (`config.toml`) and
//! the files of its folder; [`eval`] computes exact optimal values by search over
//! environment × automaton and reads run folders back into tables and figures;
//! [`experiment`] builds a run from a world, trains it into its folder and lays out
//! grids of runs; [`compose`] answers new tasks zero-shot by planning with the
//! learned sub-tasks as options. `scripts/structure.py` checks the order.
#![deny(missing_docs)]

pub mod algo;
pub mod checkpoint;
pub mod compose;
pub mod env;
pub mod eval;
pub mod experiment;
pub mod learn;
pub mod ltl;
pub mod run;
