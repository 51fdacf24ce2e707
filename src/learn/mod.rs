//! The learners: tabular Q-functions ([`tabular`]), the batched DQN policy bank and
//! its replay buffer, and schedules ([`schedule`]).
//!
//! LPOPL keeps one Q-function per sub-task (one per formula of Φ⁺) and updates all
//! of them from every transition. With a deep network that is K independent MLPs
//! trained on the same minibatch, each against its own targets. [`bank::Bank`] holds
//! those K networks side by side so that the work shared between them (every member
//! reads the same input features) is done as one matrix product, and
//! [`replay::Replay`] stores the transitions they are trained on.
//!
//! Neither module knows about formulas: the caller turns the stored label class of
//! s′ into each member's next sub-task and its target value.

pub mod bank;
pub mod dqn;
mod kernels;
pub mod qfun;
pub mod replay;
pub mod schedule;
pub mod tabular;

pub use bank::{Bank, BankConfig, BankError, Init};
pub use dqn::{DqnConfig, DqnQ, ProductDqnQ};
pub use qfun::{Members, Next, Obs, QFunctions, Successors, TabularConfig, TabularQ};
pub use replay::{Minibatch, Replay, ReplayError};
pub use schedule::{Schedule, Steps};
pub use tabular::QTable;
