//! Python bindings of lpopl: a thin layer that converts and delegates to the
//! library. The native module is `lpopl._lpopl`; the pure-Python package `lpopl`
//! re-exports it and adds the Gymnasium environment class and the run reader's
//! Python side.
//!
//! Rust panics never cross into Python as an abort: PyO3 turns a panic in any entry
//! point into a `pyo3_runtime.PanicException`, and the process-wide tables
//! recover from a poisoned lock.

use pyo3::prelude::*;

mod compose;
mod craft;
mod episode;
mod errors;
mod letter;
mod ltl;
mod model;
mod optimal;
mod progress;
mod run;
mod zones;

/// The native part of lpopl; use the `lpopl` package, which re-exports it.
#[pymodule]
fn _lpopl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("LtlError", py.get_type::<errors::LtlError>())?;
    m.add("MapError", py.get_type::<errors::MapError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    ltl::register(m)?;
    craft::register(m)?;
    zones::register(m)?;
    letter::register(m)?;
    optimal::register(m)?;
    run::register(m)?;
    model::register(m)?;
    Ok(())
}
