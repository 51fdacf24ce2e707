//! Experiments: the grid of training runs (task set × algorithm × map × seed), how
//! runs are named on disk, sharded across machines and run in parallel.
//!
//! The grid knows nothing about training itself: a run is handed to a runner
//! closure, which in the binary spawns `lpopl train` as a child process. What a run
//! leaves behind is the file contract of a run folder:
//! `DIR/<tasks>/<algo>/map<m>/seed<s>/` holding `curve.csv`, `summary.json` (its
//! presence means the run is done) and `config.toml`.
//!
//! The modules, in the order they import one another: [`world`] (where problems
//! come from: the [`world::World`] trait and the craft world; [`zones`] and
//! [`letter`] beside it, the zones and the letter world), [`agents`] (the
//! agent of every algorithm with every learner), [`run_folder`] (the checkpoint
//! format, the lock, atomic writes), [`saved`] (saving and loading agents),
//! [`transfer`] (sub-tasks handed from one agent to another), [`train`] (one run,
//! stage by stage; [`omega`] a run on tasks that never end), and [`grid`] (many
//! runs).

pub mod agents;
pub mod grid;
pub mod letter;
pub mod omega;
pub mod run_folder;
pub mod saved;
pub mod train;
pub mod transfer;
pub mod world;
pub mod zones;
