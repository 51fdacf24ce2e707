//! Evaluation: exact optimal values of tasks on environments, and the adversarial
//! map search built on them.

pub mod adversarial;
pub mod optimal;
