//! Tasks given as automata (`automata` in `config.toml`, `train --automaton
//! FILE.hoa`): limit-deterministic Büchi automata in the HOA format, for runs under
//! `train.semantics = "ltl"`.
//!
//! In a settings file an entry is the path of an HOA file (or, as a run's own
//! `config.toml` writes it, a table of the task's `name` and the file's text,
//! `hoa`). [`read_automata`] reads every path when the settings are resolved and
//! keeps the text instead, so that `config.toml` holds the automata themselves:
//! the run does not depend on the files staying where they were.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};
use thiserror::Error;

use crate::ltl::{Ldba, Vocab};

/// A file of `automata` that cannot be read, or is not a limit-deterministic
/// Büchi automaton over the world's propositions.
#[derive(Debug, Error)]
pub enum AutomatonFileError {
    /// The file could not be read.
    #[error("cannot read {}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// The file is not such an automaton.
    #[error("{}: {message}", path.display())]
    Hoa {
        /// The file.
        path: PathBuf,
        /// What is wrong, with its line.
        message: String,
    },
}

/// One task given as an automaton.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AutomatonTask {
    /// The path of an HOA file, read when the settings are resolved.
    File(String),
    /// The task's name and the text of its HOA file.
    Text {
        /// The task's name: the file's `name:`, else the file's stem (commas and
        /// line breaks made spaces).
        name: String,
        /// The automaton, in the HOA format (v1).
        hoa: String,
    },
}

/// `automata` in a file: one entry or a list of them.
pub(super) fn one_or_many<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<AutomatonTask>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        One(AutomatonTask),
        Many(Vec<AutomatonTask>),
    }
    match Either::deserialize(d) {
        Ok(Either::One(a)) => Ok(vec![a]),
        Ok(Either::Many(v)) => Ok(v),
        Err(_) => Err(serde::de::Error::custom(
            "expected the path of an HOA file, a table of `name` and `hoa`, or a list of them",
        )),
    }
}

/// Reads each [`AutomatonTask::File`] of `automata` into an
/// [`AutomatonTask::Text`], checking that it is a limit-deterministic Büchi
/// automaton (over `known`'s propositions, if given).
///
/// # Errors
/// A file that cannot be read, is not HOA, not limit-deterministic, or names a
/// proposition outside `known`: the error names the file and its line.
pub fn read_automata(
    automata: &mut [AutomatonTask],
    known: Option<&Vocab>,
) -> Result<(), AutomatonFileError> {
    for a in automata.iter_mut() {
        let AutomatonTask::File(path) = a else {
            continue;
        };
        let path = PathBuf::from(path.as_str());
        let hoa = std::fs::read_to_string(&path).map_err(|cause| AutomatonFileError::Io {
            path: path.clone(),
            cause,
        })?;
        parse_automaton(&hoa, known).map_err(|message| AutomatonFileError::Hoa {
            path: path.clone(),
            message,
        })?;
        // One field of `curve.csv`: no comma, one line.
        let name = Ldba::hoa_name(&hoa)
            .unwrap_or_else(|| stem(&path))
            .replace([',', '\n', '\r'], " ");
        *a = AutomatonTask::Text { name, hoa };
    }
    Ok(())
}

/// The automaton of `hoa`, reduced ([`Ldba::reduce`]), its propositions checked
/// against `known`; the error as a message (`line N: …`).
pub fn parse_automaton(hoa: &str, known: Option<&Vocab>) -> Result<Ldba, String> {
    let mut ldba = Ldba::from_hoa(hoa, known).map_err(|e| e.to_string())?;
    ldba.reduce();
    Ok(ldba)
}

/// The file's name without its extension.
fn stem(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into(),
    )
}
