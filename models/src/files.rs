//! Reading the files a user names: only regular files, and only up to a size fixed for each
//! kind of file, so that a device (`/dev/zero`), a FIFO or a huge file is refused at once
//! instead of being read until memory runs out.

use std::io::Read;
use std::path::Path;

/// The largest certificate or certificate-set file read (bytes).
pub const MAX_CERTIFICATE_BYTES: u64 = 16 << 20;
/// The largest model, shape or JSON file read (bytes).
pub const MAX_TEXT_BYTES: u64 = 16 << 20;
/// The largest table of states (`roaguard check --states`) read (bytes).
pub const MAX_TABLE_BYTES: u64 = 1 << 30;

/// Why a file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The system refused (missing file, permissions, ...).
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file as given.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// A directory, device, FIFO or socket.
    #[error("{path}: not a regular file (a directory, device, pipe or socket is not read)")]
    NotRegular {
        /// The file as given.
        path: String,
    },
    /// Larger than the cap for its kind.
    #[error("{path}: {size} bytes, more than the {cap} bytes accepted for {what}")]
    TooLarge {
        /// The file as given.
        path: String,
        /// Its size (at least), bytes.
        size: u64,
        /// The cap, bytes.
        cap: u64,
        /// What kind of file (`a certificate`).
        what: &'static str,
    },
    /// Not UTF-8 text.
    #[error("{path}: not UTF-8 text")]
    NotText {
        /// The file as given.
        path: String,
    },
}

impl ReadError {
    /// The message without the file's path (for errors that name the file themselves).
    pub fn reason(&self) -> String {
        let full = self.to_string();
        let path = match self {
            ReadError::Io { path, .. }
            | ReadError::NotRegular { path }
            | ReadError::TooLarge { path, .. }
            | ReadError::NotText { path } => path,
        };
        full.strip_prefix(&format!("{path}: "))
            .map_or(full.clone(), str::to_string)
    }
}

/// The bytes of the regular file `path`, at most `cap` of them; `what` names the kind of
/// file in the error (`a certificate`).
pub fn read_bytes(path: &Path, cap: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let shown = || path.display().to_string();
    let io = |source| ReadError::Io {
        path: shown(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(ReadError::NotRegular { path: shown() });
    }
    let too_large = |size| ReadError::TooLarge {
        path: shown(),
        size,
        cap,
        what,
    };
    if meta.len() > cap {
        return Err(too_large(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // One byte past the cap tells a file that grew since `metadata` from one that did not.
    file.take(cap + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > cap {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// As [`read_bytes`], as UTF-8 text.
pub fn read_text(path: &Path, cap: u64, what: &'static str) -> Result<String, ReadError> {
    String::from_utf8(read_bytes(path, cap, what)?).map_err(|_| ReadError::NotText {
        path: path.display().to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_large_files_are_refused() {
        let e = read_bytes(Path::new("/dev/zero"), 100, "a certificate").unwrap_err();
        assert!(matches!(e, ReadError::NotRegular { .. }), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = read_bytes(dir.path(), 100, "a certificate").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let f = dir.path().join("big");
        std::fs::write(&f, vec![7u8; 101]).unwrap();
        let e = read_bytes(&f, 100, "a certificate").unwrap_err();
        assert!(e.to_string().contains("101 bytes"), "{e}");
        std::fs::write(&f, vec![7u8; 100]).unwrap();
        assert_eq!(read_bytes(&f, 100, "a certificate").unwrap().len(), 100);
        std::fs::write(&f, [0xffu8, 0xfe]).unwrap();
        assert!(matches!(
            read_text(&f, 100, "a model file"),
            Err(ReadError::NotText { .. })
        ));
    }
}
