//! lpopl: teaching many co-safe LTL tasks at once to a reinforcement-learning agent.
//!
//! The pipeline follows the data: [`ltl`] parses tasks, checks they are co-safe,
//! progresses them and extracts the automaton of sub-tasks; [`env`] holds the
//! environments that label states with propositions; [`learn`] holds the
//! function approximators (the DQN policy bank) and the replay buffer.
#![deny(missing_docs)]

pub mod env;
pub mod learn;
pub mod ltl;
