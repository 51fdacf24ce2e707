//! The integration tests, one crate (the library is linked once): each module
//! tests one area through the public API or the `lpopl` binary.

mod actions;
mod cli_ltl;
mod cluster;
mod common;
mod compose;
mod config;
mod continuous;
mod craft;
mod grid;
mod hoa_tasks;
mod learn;
mod letter;
mod ltl_props;
mod ltlf;
mod ltlf_props;
mod new_tasks;
mod omega;
mod resume;
mod zones;
