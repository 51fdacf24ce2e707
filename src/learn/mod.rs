//! The learners: the Q-function interface [`QFunctions`] and the tabular learner
//! [`TabularQ`] (`qfun.rs`, on the value tables of `tabular.rs`), the DQN learners
//! [`DqnQ`] and [`ProductDqnQ`] (`dqn.rs`) on the batched policy bank [`Bank`]
//! (`bank/`) and its replay buffer [`Replay`] (`replay.rs`), the shared-torso DQN
//! learner ([`shared`]), soft actor-critic for continuous actions ([`sac`]), and
//! schedules ([`Schedule`], `schedule.rs`).
//!
//! LPOPL keeps one Q-function per sub-task (one per formula of Φ⁺) and updates all
//! of them from every transition. With a deep network that is K independent MLPs
//! trained on the same minibatch, each against its own targets. [`bank::Bank`] holds
//! those K networks side by side and trains them one member at a time, on as many
//! threads as it is given, and [`replay::Replay`] stores the transitions they are
//! trained on. [`shared::SharedDqnQ`] instead gives the K members one network
//! with a shared torso and one linear head each, for many members over a wide
//! observation.
//!
//! Neither the bank nor the replay buffer knows about formulas: the caller turns
//! the stored label class of s′ into each member's next sub-task and its target
//! value.

mod bank;
mod dqn;
/// Public with the `bench` feature only, for the benches (`benches/kernels.rs`).
#[cfg(feature = "bench")]
pub mod kernels;
#[cfg(not(feature = "bench"))]
mod kernels;
mod net;
mod pages;
mod qfun;
mod replay;
pub mod sac;
mod schedule;
pub mod shared;
mod tabular;
mod team;

pub use bank::{Bank, BankConfig, BankError, Init, Loss};
pub use dqn::{DqnConfig, DqnQ, ProductDqnQ};
pub use qfun::{Member, Members, Next, Obs, QFunctions, Successors, TabularConfig, TabularQ};
pub use replay::{Minibatch, Replay, ReplayError};
pub use schedule::{Schedule, Steps};
pub use tabular::QTable;

/// Serde for an `f32` setting written as the shortest decimal that reads back to
/// it (`lr = 0.0001`, not `0.00009999999747378752`, which is what the `f32` widened
/// to `f64` prints).
pub mod short_f32 {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes `x` as the `f64` whose shortest decimal is `x`'s.
    pub fn serialize<S: Serializer>(x: &f32, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(widen(*x))
    }

    /// Reads any number into an `f32`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        f64::deserialize(d).map(|x| x as f32)
    }

    /// `x` as the `f64` with the same shortest decimal.
    pub fn widen(x: f32) -> f64 {
        x.to_string().parse().unwrap_or(f64::from(x))
    }
}
