//! What can go wrong building, saving or loading a bank ([`BankError`]).

use std::path::PathBuf;

use safetensors::tensor::SafeTensorError;
use thiserror::Error;

/// What went wrong building, saving or loading a [`Bank`](super::Bank).
#[derive(Debug, Error)]
pub enum BankError {
    /// The shape or settings asked for cannot make a bank.
    #[error("invalid bank configuration: {0}")]
    Config(String),
    /// Reading or writing a file failed.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also the error's `source`).
        cause: std::io::Error,
    },
    /// The file is not valid safetensors.
    #[error("{}: not a valid safetensors file: {cause}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also the error's `source`).
        cause: SafeTensorError,
    },
    /// The file's metadata is missing or unreadable.
    #[error("{}: bad metadata: {detail}", path.display())]
    Metadata {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A tensor the bank needs is absent.
    #[error("{}: tensor `{tensor}` is missing", path.display())]
    MissingTensor {
        /// The file.
        path: PathBuf,
        /// The tensor's name.
        tensor: String,
    },
    /// A tensor or the stored architecture does not have the expected shape.
    #[error("{}: `{what}` has shape {found:?}, expected {expected:?}", path.display())]
    Shape {
        /// The file.
        path: PathBuf,
        /// The tensor or setting.
        what: String,
        /// The shape the bank needs.
        expected: Vec<usize>,
        /// The shape in the file.
        found: Vec<usize>,
    },
}
