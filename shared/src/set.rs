//! Certificate set files: several certificates, each for a cell of the scheduling variables
//! (a band `[lo, hi)` of one variable such as the trim airspeed, or a box of
//! `[lo_k, hi_k)` over up to [`MAX_SCHED_DIMS`] variables, such as airspeed and centre of
//! gravity), in one file with its own CRC.
//!
//! Layout (little-endian): `ROAS`, u16 version, u16 entry count; version 2 then a u16
//! number of scheduling variables `d` and a u16 zero (version 1 has `d = 1` and neither);
//! then per entry `d` pairs of f64 `lo`, `hi`, a u32 length and that many bytes of a
//! certificate file (with its own header and CRC), then a u32 CRC-32 of everything before
//! it. See `FORMAT.md`.

use crate::{crc32, CertError};

/// The first four bytes of a set file.
pub const SET_MAGIC: [u8; 4] = *b"ROAS";
/// The set format version of one scheduling variable (written for those, and read).
pub const SET_VERSION: u16 = 1;
/// The set format version of cells in several scheduling variables (written, and read).
pub const SET_VERSION_CELLS: u16 = 2;
/// The most scheduling variables a set file schedules on.
pub const MAX_SCHED_DIMS: usize = 4;
const SET_HEADER: usize = 8;
const SET_HEADER_CELLS: usize = 12;

/// A cell of the scheduling variables: `[lo_k, hi_k)` for the first `dims` of them.
pub type Cell = [(f64, f64); MAX_SCHED_DIMS];

/// An entry to encode: its cell (one `(lo, hi)` per scheduling variable) and the
/// certificate file's bytes.
pub type CellEntry<'a> = (&'a [(f64, f64)], &'a [u8]);

/// One entry of a set file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetEntry<'a> {
    /// The cell; only `cell[..dims]` is meaningful.
    pub cell: Cell,
    /// The number of scheduling variables.
    pub dims: usize,
    /// The certificate file's bytes.
    pub cert: &'a [u8],
}

impl SetEntry<'_> {
    /// The band `[lo, hi)` of the first scheduling variable (the whole cell of a
    /// one-variable set).
    pub fn band(&self) -> (f64, f64) {
        self.cell[0]
    }
}

fn put(out: &mut [u8], bytes: &[u8], at: &mut usize) -> Result<(), CertError> {
    let end = at
        .checked_add(bytes.len())
        .ok_or(CertError::BufferTooSmall)?;
    out.get_mut(*at..end)
        .ok_or(CertError::BufferTooSmall)?
        .copy_from_slice(bytes);
    *at = end;
    Ok(())
}

/// Writes a set of `(lo, hi, certificate bytes)` entries, scheduled on one variable, into
/// `out` (format version 1); returns the length.
pub fn encode_set(entries: &[(f64, f64, &[u8])], out: &mut [u8]) -> Result<usize, CertError> {
    let count = u16::try_from(entries.len()).map_err(|_| CertError::BufferTooSmall)?;
    let mut at = 0usize;
    put(out, &SET_MAGIC, &mut at)?;
    put(out, &SET_VERSION.to_le_bytes(), &mut at)?;
    put(out, &count.to_le_bytes(), &mut at)?;
    for (lo, hi, cert) in entries {
        put_entry(out, &[(*lo, *hi)], cert, &mut at)?;
    }
    let crc = crc32(out.get(..at).ok_or(CertError::BufferTooSmall)?);
    put(out, &crc.to_le_bytes(), &mut at)?;
    Ok(at)
}

/// Writes a set of `(cell, certificate bytes)` entries scheduled on `dims` variables (each
/// cell `dims` pairs `(lo, hi)`) into `out` (format version 2); returns the length.
pub fn encode_set_cells(
    dims: usize,
    entries: &[CellEntry<'_>],
    out: &mut [u8],
) -> Result<usize, CertError> {
    if dims == 0 || dims > MAX_SCHED_DIMS || entries.iter().any(|(c, _)| c.len() != dims) {
        return Err(CertError::DimensionMismatch);
    }
    let count = u16::try_from(entries.len()).map_err(|_| CertError::BufferTooSmall)?;
    let mut at = 0usize;
    put(out, &SET_MAGIC, &mut at)?;
    put(out, &SET_VERSION_CELLS.to_le_bytes(), &mut at)?;
    put(out, &count.to_le_bytes(), &mut at)?;
    put(out, &(dims as u16).to_le_bytes(), &mut at)?;
    put(out, &0u16.to_le_bytes(), &mut at)?;
    for (cell, cert) in entries {
        put_entry(out, cell, cert, &mut at)?;
    }
    let crc = crc32(out.get(..at).ok_or(CertError::BufferTooSmall)?);
    put(out, &crc.to_le_bytes(), &mut at)?;
    Ok(at)
}

fn put_entry(
    out: &mut [u8],
    cell: &[(f64, f64)],
    cert: &[u8],
    at: &mut usize,
) -> Result<(), CertError> {
    let len = u32::try_from(cert.len()).map_err(|_| CertError::BufferTooSmall)?;
    for (lo, hi) in cell {
        put(out, &lo.to_le_bytes(), at)?;
        put(out, &hi.to_le_bytes(), at)?;
    }
    put(out, &len.to_le_bytes(), at)?;
    put(out, cert, at)
}

/// The entries of a checked set file (magic, version, CRC and structure verified; the
/// certificates inside are checked when each is decoded).
#[derive(Clone, Debug)]
pub struct SetEntries<'a> {
    rest: &'a [u8],
    left: u16,
    dims: usize,
}

impl SetEntries<'_> {
    /// The number of scheduling variables of every cell.
    pub fn dims(&self) -> usize {
        self.dims
    }
}

impl<'a> Iterator for SetEntries<'a> {
    type Item = SetEntry<'a>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        let (cell, len) = entry_header(self.rest, self.dims)?;
        let head = entry_header_len(self.dims);
        let end = head.checked_add(len)?;
        let cert = self.rest.get(head..end)?;
        self.rest = self.rest.get(end..)?;
        self.left -= 1;
        Some(SetEntry {
            cell,
            dims: self.dims,
            cert,
        })
    }
}

const fn entry_header_len(dims: usize) -> usize {
    16 * dims + 4
}

fn entry_header(b: &[u8], dims: usize) -> Option<(Cell, usize)> {
    let f = |at: usize| -> Option<f64> {
        Some(f64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
    };
    let mut cell = [(0.0, 0.0); MAX_SCHED_DIMS];
    for (k, c) in cell.iter_mut().enumerate().take(dims) {
        *c = (f(16 * k)?, f(16 * k + 8)?);
    }
    let at = 16 * dims;
    let len = u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?) as usize;
    Some((cell, len))
}

/// Checks a set file and returns its entries.
pub fn decode_set(bytes: &[u8]) -> Result<SetEntries<'_>, CertError> {
    if bytes.len() < SET_HEADER + 4 {
        return Err(CertError::Truncated);
    }
    if bytes.get(0..4) != Some(&SET_MAGIC[..]) {
        return Err(CertError::BadMagic);
    }
    let word = |at: usize| {
        bytes
            .get(at..at + 2)
            .and_then(|s| s.try_into().ok())
            .map(u16::from_le_bytes)
    };
    let (dims, header) = match word(4) {
        Some(SET_VERSION) => (1, SET_HEADER),
        Some(SET_VERSION_CELLS) => {
            let d = word(8).ok_or(CertError::Truncated)? as usize;
            if d == 0 || d > MAX_SCHED_DIMS || word(10) != Some(0) {
                return Err(CertError::Malformed);
            }
            (d, SET_HEADER_CELLS)
        }
        _ => return Err(CertError::UnsupportedVersion),
    };
    if bytes.len() < header + 4 {
        return Err(CertError::Truncated);
    }
    let count = word(6).ok_or(CertError::Truncated)?;
    let body_end = bytes.len() - 4;
    let stored = bytes
        .get(body_end..)
        .and_then(|s| s.try_into().ok())
        .map(u32::from_le_bytes)
        .ok_or(CertError::Truncated)?;
    let body = bytes.get(..body_end).ok_or(CertError::Truncated)?;
    if crc32(body) != stored {
        return Err(CertError::CrcMismatch);
    }
    // Walk the entries once so that iteration cannot stop early.
    let entries = body.get(header..).ok_or(CertError::Truncated)?;
    let mut rest = entries;
    for _ in 0..count {
        let (_, len) = entry_header(rest, dims).ok_or(CertError::Truncated)?;
        let end = entry_header_len(dims)
            .checked_add(len)
            .ok_or(CertError::Truncated)?;
        rest = rest.get(end..).ok_or(CertError::Truncated)?;
    }
    if !rest.is_empty() {
        return Err(CertError::LengthMismatch);
    }
    Ok(SetEntries {
        rest: entries,
        left: count,
        dims,
    })
}
