//! Evaluation: reading run folders back and summarising them as tables
//! ([`report`]) and figures ([`plot`]).

pub mod plot;
pub mod report;
