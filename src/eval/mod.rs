//! Evaluation: exact optimal values of tasks on environments ([`optimal`]) and the
//! adversarial map search built on them; the tester that scores greedy policies;
//! reading run folders back as tables ([`report`]) and figures ([`plot`]).

pub mod adversarial;
pub mod optimal;

pub mod plot;
pub mod report;
