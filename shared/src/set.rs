//! Certificate set files: several certificates, each for a band `[lo, hi)` of a scheduling
//! variable (e.g. the trim airspeed of an envelope sweep), in one file with its own CRC.
//!
//! Layout (little-endian): `ROAS`, u16 version (1), u16 entry count, then per entry
//! f64 `lo`, f64 `hi`, u32 length and that many bytes of a certificate file (with its own
//! header and CRC), then a u32 CRC-32 of everything before it. See `FORMAT.md`.

use crate::{crc32, CertError};

/// The first four bytes of a set file.
pub const SET_MAGIC: [u8; 4] = *b"ROAS";
/// The set format version this build reads and writes.
pub const SET_VERSION: u16 = 1;
const SET_HEADER: usize = 8;
const ENTRY_HEADER: usize = 20;

/// Writes a set of `(lo, hi, certificate bytes)` entries into `out`; returns the length.
pub fn encode_set(entries: &[(f64, f64, &[u8])], out: &mut [u8]) -> Result<usize, CertError> {
    let count = u16::try_from(entries.len()).map_err(|_| CertError::BufferTooSmall)?;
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
    let mut at = 0usize;
    put(out, &SET_MAGIC, &mut at)?;
    put(out, &SET_VERSION.to_le_bytes(), &mut at)?;
    put(out, &count.to_le_bytes(), &mut at)?;
    for (lo, hi, cert) in entries {
        let len = u32::try_from(cert.len()).map_err(|_| CertError::BufferTooSmall)?;
        put(out, &lo.to_le_bytes(), &mut at)?;
        put(out, &hi.to_le_bytes(), &mut at)?;
        put(out, &len.to_le_bytes(), &mut at)?;
        put(out, cert, &mut at)?;
    }
    let crc = crc32(out.get(..at).ok_or(CertError::BufferTooSmall)?);
    put(out, &crc.to_le_bytes(), &mut at)?;
    Ok(at)
}

/// The entries of a checked set file (magic, version, CRC and structure verified; the
/// certificates inside are checked when each is decoded).
#[derive(Clone, Debug)]
pub struct SetEntries<'a> {
    rest: &'a [u8],
    left: u16,
}

impl<'a> Iterator for SetEntries<'a> {
    /// `(lo, hi, certificate bytes)`.
    type Item = (f64, f64, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        let (lo, hi, len) = entry_header(self.rest)?;
        let end = ENTRY_HEADER.checked_add(len)?;
        let cert = self.rest.get(ENTRY_HEADER..end)?;
        self.rest = self.rest.get(end..)?;
        self.left -= 1;
        Some((lo, hi, cert))
    }
}

fn entry_header(b: &[u8]) -> Option<(f64, f64, usize)> {
    let f = |at: usize| -> Option<f64> {
        Some(f64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
    };
    let len = u32::from_le_bytes(b.get(16..20)?.try_into().ok()?) as usize;
    Some((f(0)?, f(8)?, len))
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
    if word(4) != Some(SET_VERSION) {
        return Err(CertError::UnsupportedVersion);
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
    let entries = body.get(SET_HEADER..).ok_or(CertError::Truncated)?;
    let mut rest = entries;
    for _ in 0..count {
        let (_, _, len) = entry_header(rest).ok_or(CertError::Truncated)?;
        let end = ENTRY_HEADER.checked_add(len).ok_or(CertError::Truncated)?;
        rest = rest.get(end..).ok_or(CertError::Truncated)?;
    }
    if !rest.is_empty() {
        return Err(CertError::LengthMismatch);
    }
    Ok(SetEntries {
        rest: entries,
        left: count,
    })
}
