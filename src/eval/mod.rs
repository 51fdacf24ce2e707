//! Evaluation: exact optimal values of tasks on environments ([`optimal`]; of tasks
//! that never end, [`omega`]) and the
//! adversarial map search built on them; the tester that scores greedy policies;
//! reading run folders back as tables ([`report`]) and figures ([`plot`]).

pub mod adversarial;
pub mod omega;
pub mod optimal;

pub mod plot;
pub mod report;
