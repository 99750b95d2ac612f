//! The certifier's error type: what went wrong and the file, field or value at fault.

/// An error of the certifier library. The command line prints it and exits with code 2.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An option out of its range. `option` names the command-line flag and, in brackets,
    /// the [`crate::roa::RoaOptions`] field.
    #[error("{option} must be {expected}, got {value}")]
    InvalidOption {
        /// `--bisect-tol (bisect_rel_tol)`.
        option: &'static str,
        /// The value given.
        value: String,
        /// What is accepted.
        expected: &'static str,
    },
    /// The SOS program would be too large to solve in reasonable time and memory.
    #[error("{0}")]
    ProgramTooLarge(String),
    /// A certificate file that does not decode or validate.
    #[error("{0}")]
    Certificate(roaguard_shared::CertError),
    /// A file that cannot be read or written, with its path.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the system said.
        source: std::sync::Arc<std::io::Error>,
    },
    /// A certificate that is not bound to the model it is checked against (a refusal, not
    /// bad input: the command line exits with code 1).
    #[error("{0}")]
    NotBound(String),
    /// Anything else, with its message.
    #[error("{0}")]
    Other(String),
}

impl From<roaguard_shared::CertError> for Error {
    fn from(e: roaguard_shared::CertError) -> Self {
        Error::Certificate(e)
    }
}

impl From<&str> for Error {
    fn from(s: &str) -> Self {
        Error::Other(s.to_string())
    }
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: &std::path::Path, e: std::io::Error) -> Error {
        Error::Io {
            path: path.display().to_string(),
            source: std::sync::Arc::new(e),
        }
    }
}

impl From<String> for Error {
    fn from(s: String) -> Self {
        Error::Other(s)
    }
}

impl From<Error> for String {
    fn from(e: Error) -> Self {
        e.to_string()
    }
}

/// `Ok` when `value` is finite and in `[lo, hi]`, else [`Error::InvalidOption`].
pub fn check_range(
    option: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<(), Error> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(Error::InvalidOption {
            option,
            value: show_number(value),
            expected,
        })
    }
}

/// A number as a person would write it: plain for moderate magnitudes, else `1e-20`.
pub fn show_number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}
