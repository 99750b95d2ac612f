//! Errors as the Python exceptions of `roaguard._errors` (defined in Python, so that
//! `InputError` is both a `RoaguardError` and a `ValueError`), with the command line's
//! messages.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use roaguard_certifier::error::Error;

/// Which exception of `roaguard._errors`.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// Bad input: a model, option, shape or state (the command line's exit code 2).
    Input,
    /// A certificate file that does not decode, validate or belong to the model.
    Certificate,
    /// Nothing was certified (the command line's exit code 1).
    NotCertified,
}

/// The exception `kind` with `message`.
pub fn raise(kind: Kind, message: impl Into<String>) -> PyErr {
    let message = message.into();
    let name = match kind {
        Kind::Input => "InputError",
        Kind::Certificate => "CertificateError",
        Kind::NotCertified => "NotCertifiedError",
    };
    Python::attach(
        |py| match py.import("roaguard._errors").and_then(|m| m.getattr(name)) {
            Ok(cls) => PyErr::from_type(cls.cast_into().expect("an exception class"), message),
            Err(_) => PyRuntimeError::new_err(message),
        },
    )
}

/// A bad-input error with `message`.
pub fn input(message: impl Into<String>) -> PyErr {
    raise(Kind::Input, message)
}

/// The certifier's error as a Python exception.
pub fn from_certifier(e: Error) -> PyErr {
    match &e {
        Error::Certificate(_) => raise(Kind::Certificate, e.to_string()),
        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => input(e.to_string()),
    }
}

/// Maps a certifier result.
pub trait OrRaise<T> {
    /// The value, or the error as a Python exception.
    fn or_raise(self) -> PyResult<T>;
}

impl<T> OrRaise<T> for Result<T, Error> {
    fn or_raise(self) -> PyResult<T> {
        self.map_err(from_certifier)
    }
}
