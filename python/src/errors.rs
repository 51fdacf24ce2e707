//! Library errors as Python exceptions, with the messages the CLI prints.

use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

use lpopl::env::craft::{ConfigError, MapError as RustMapError};
use lpopl::ltl::{AutomatonError, LtlError as RustLtlError, TaskError, VocabError};
use lpopl::run::ConfigError as SettingsError;

create_exception!(
    lpopl,
    LtlError,
    PyValueError,
    "A formula that does not parse, is not co-safe or names an unknown proposition.\n\n\
     ``str(e)`` is the message with the formula and carets under the problem, as\n\
     ``lpopl ltl parse`` prints it. Attributes: ``position`` (the byte span\n\
     ``(start, end)`` of the problem in ``text``), ``message`` (the one-line message),\n\
     ``text`` (the formula), ``line`` (the 1-based line of a task file, else None)."
);

create_exception!(
    lpopl,
    MapError,
    PyValueError,
    "A craft map that cannot be read or is malformed. ``str(e)`` is the CLI's message,\n\
     ``origin:line:column: what is wrong`` for a malformed map."
);

/// An [`LtlError`] with its attributes; `line` for a formula of a task file.
pub fn ltl_error(py: Python<'_>, e: &RustLtlError, prefix: Option<(&str, usize)>) -> PyErr {
    let text = match prefix {
        Some((origin, line)) => format!("{origin}:{line}: {e}"),
        None => e.to_string(),
    };
    let err = PyErr::new::<LtlError, _>(text);
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("position", (e.span.start, e.span.end))?;
        value.setattr("message", e.message())?;
        value.setattr("text", e.input.as_str())?;
        value.setattr("line", prefix.map(|(_, l)| l))?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(other) => other,
    }
}

/// A task-file error: an unreadable file is an `OSError` (`FileNotFoundError` when
/// missing), a bad formula an [`LtlError`] naming the line, an empty file a
/// `ValueError`.
pub fn task_error(py: Python<'_>, e: &TaskError) -> PyErr {
    match e {
        TaskError::Io { source, .. } => io_error(&format!("{e}: {source}"), source),
        TaskError::NotFound { .. } => PyFileNotFoundError::new_err(e.to_string()),
        TaskError::Formula {
            origin,
            line,
            error,
        } => ltl_error(py, error, Some((origin, *line))),
        TaskError::Empty(_) => PyValueError::new_err(e.to_string()),
    }
}

/// A map error: [`MapError`] (a `ValueError`) with the CLI's message.
pub fn map_error(e: &RustMapError) -> PyErr {
    PyErr::new::<MapError, _>(e.to_string())
}

pub fn config_error(e: &ConfigError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A run's settings that do not resolve: an unreadable `config` file is an
/// `OSError` (`FileNotFoundError` when missing), anything else a `ValueError`.
pub fn settings_error(e: &SettingsError) -> PyErr {
    match e {
        SettingsError::Io { cause, .. } => io_error(&e.to_string(), cause),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub fn automaton_error(e: &AutomatonError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub fn vocab_error(e: &VocabError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// `FileNotFoundError` for a missing file, else `OSError`, with `message`.
pub fn io_error(message: &str, source: &std::io::Error) -> PyErr {
    if source.kind() == std::io::ErrorKind::NotFound {
        PyFileNotFoundError::new_err(message.to_string())
    } else {
        PyOSError::new_err(message.to_string())
    }
}
