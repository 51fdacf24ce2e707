//! lpopl: teaching many co-safe LTL tasks at once to a reinforcement-learning agent.
//!
//! The pipeline follows the data: [`ltl`] parses tasks, checks they are co-safe,
//! progresses them and extracts the automaton of sub-tasks; [`env`] holds the
//! environments that label states with propositions; [`learn`] holds the learners
//! (tabular Q-functions, the DQN policy bank and its replay buffer); [`eval`]
//! computes exact optimal values by search over environment × automaton, and reads
//! run folders back into tables and figures; [`experiment`] lays out the grid of
//! training runs and runs it. [`run`] is the contract between the last two: a run's
//! settings (`config.toml`) and the files of its folder.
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
