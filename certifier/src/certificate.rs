//! Turning a certified ROA result into the shared certificate file, and back.

use crate::error::Error;
use crate::roa::Certified;
use roaguard_models::{Mono, Poly, PolyModel};
use roaguard_shared::{
    decode, encode, graded_lex_count, CertError, Certificate, ModelKind, MAX_TERMS,
};
use std::path::Path;

/// Version string written into certificates.
pub const CERTIFIER_VERSION: &str = concat!("roaguard ", env!("CARGO_PKG_VERSION"));

fn hstring<const N: usize>(s: &str, what: &str) -> Result<heapless::String<N>, String> {
    heapless::String::try_from(s).map_err(|_| format!("{what} '{s}' is longer than {N} bytes"))
}

fn hvec<const N: usize>(v: &[f64], what: &str) -> Result<heapless::Vec<f64, N>, String> {
    heapless::Vec::from_slice(v)
        .map_err(|_| format!("{what} has {} entries, at most {N} fit", v.len()))
}

/// V's coefficients for every monomial of degree `lo..=hi` in graded-lex order.
pub fn dense_coefficients(v: &Poly, lo: u32, hi: u32) -> Vec<f64> {
    Mono::all_up_to(v.nvars(), lo, hi)
        .into_iter()
        .map(|m| v.coeff(m))
        .collect()
}

/// V from dense graded-lex coefficients.
pub fn poly_from_dense(n: usize, lo: u32, hi: u32, coeffs: &[f64]) -> Poly {
    let mut p = Poly::zero(n);
    for (m, c) in Mono::all_up_to(n, lo, hi).into_iter().zip(coeffs) {
        p.add_term(m, *c);
    }
    p
}

/// Builds the certificate of `cert` for `model` (checked margins included).
pub fn build_certificate(model: &PolyModel, cert: &Certified) -> Result<Certificate, Error> {
    let prob = &cert.problem;
    let n = model.dim();
    let lo = cert.v.min_degree();
    let hi = cert.v.degree();
    let coeffs = dense_coefficients(&cert.v, lo, hi);
    if coeffs.len() > MAX_TERMS {
        return Err(Error::Other(format!(
            "V has {} terms, the certificate format holds at most {MAX_TERMS}",
            coeffs.len()
        )));
    }
    let (vlo, vhi): (Vec<f64>, Vec<f64>) = match &model.validity {
        Some(b) => b.iter().map(|iv| (iv.lo, iv.hi)).unzip(),
        None => (Vec::new(), Vec::new()),
    };
    let mut names = heapless::Vec::new();
    let mut units = heapless::Vec::new();
    for s in &model.states {
        names
            .push(hstring::<16>(&s.name, "state name")?)
            .map_err(|_| "too many states")?;
        units
            .push(hstring::<8>(&s.unit, "unit")?)
            .map_err(|_| "too many states")?;
    }
    let c = Certificate {
        model_name: hstring(&model.name, "model name")?,
        field_digest: model.field_digest(),
        state_names: names,
        state_units: units,
        trim: hvec(&model.trim(), "trim")?,
        transform: hvec(&prob.t, "transform")?,
        v_degree_lo: lo as u8,
        v_degree_hi: hi as u8,
        v_coeffs: hvec(&coeffs, "V")?,
        gamma: cert.gamma.gamma,
        shape: hvec(&prob.shape, "shape")?,
        beta: cert.beta_model(),
        validity_lo: hvec(&vlo, "validity box")?,
        validity_hi: hvec(&vhi, "validity box")?,
        margin_positivity: cert.positivity,
        margin_gamma: cert.gamma.margin,
        margin_beta: cert.beta.margin,
        certifier_version: hstring(CERTIFIER_VERSION, "version")?,
        model_kind: model.kind,
    };
    debug_assert_eq!(graded_lex_count(n, lo, hi), Some(c.v_coeffs.len()));
    c.validate()
        .map_err(|e| format!("the certificate does not validate: {e}"))?;
    Ok(c)
}

/// Encodes a certificate to bytes.
pub fn to_bytes(c: &Certificate) -> Vec<u8> {
    let mut buf = vec![0u8; 64 * 1024];
    let len = encode(c, &mut buf).expect("64 KiB holds any certificate within the capacities");
    buf.truncate(len);
    buf
}

/// Writes a certificate file atomically (temporary file, then rename), so an existing file
/// is never left half-written.
pub fn write_certificate(path: &Path, c: &Certificate) -> std::io::Result<usize> {
    let bytes = to_bytes(c);
    write_atomic(path, &bytes)?;
    Ok(bytes.len())
}

/// Writes `bytes` to `path` atomically: into a temporary file with a unique name in the same
/// folder, synced to disk, then renamed over `path`. A reader sees the old file or the new
/// one, never a half-written one, and two files written at once never share a temporary.
/// A `path` that exists and is not a regular file (a directory, a device such as
/// `/dev/full`, a pipe) is refused, never replaced.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    if let Ok(meta) = std::fs::metadata(path) {
        if !meta.is_file() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a regular file (a directory, device or pipe is not replaced)",
            ));
        }
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".roaguard-")
        .suffix(".tmp")
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// The bytes of a certificate or certificate-set file: a regular file of at most
/// [`MAX_CERTIFICATE_BYTES`](roaguard_models::files::MAX_CERTIFICATE_BYTES) bytes.
pub fn read_certificate_bytes(path: &Path) -> Result<Vec<u8>, Error> {
    roaguard_models::files::read_bytes(
        path,
        roaguard_models::files::MAX_CERTIFICATE_BYTES,
        "a certificate",
    )
    .map_err(|e| Error::Other(e.to_string()))
}

/// Reads and validates a certificate file.
pub fn read_certificate(path: &Path) -> Result<Certificate, Error> {
    read_certificate_file(path).map(|(c, _)| c)
}

/// Reads and validates a certificate file; returns it with its [`certificate_digest`].
///
/// [`certificate_digest`]: roaguard_shared::certificate_digest
pub fn read_certificate_file(path: &Path) -> Result<(Certificate, u64), Error> {
    decode_certificate_file(path, &read_certificate_bytes(path)?)
}

/// As [`read_certificate_file`], for the `bytes` already read from `path` (so that what is
/// proved or loaded next is exactly what was read).
pub fn decode_certificate_file(path: &Path, bytes: &[u8]) -> Result<(Certificate, u64), Error> {
    if let Some(v) = old_version(bytes) {
        let why = match v {
            1 => "whose fingerprint does not cover its own trim and validity box",
            _ => "which does not record whether it is about a polynomial model or the exact equations",
        };
        return Err(Error::Other(format!(
            "{}: a format version {v} certificate, {why}; convert it with `roaguard upgrade {}` (checks it against its model and proves it again)",
            path.display(),
            path.display()
        )));
    }
    let c = decode(bytes).map_err(|e: CertError| format!("{}: {e}", path.display()))?;
    Ok((c, roaguard_shared::certificate_digest(bytes)))
}

/// V of a certificate as a polynomial in the certificate's scaled coordinates `z`.
pub fn certificate_v(c: &Certificate) -> Poly {
    poly_from_dense(
        c.dim(),
        c.v_degree_lo as u32,
        c.v_degree_hi as u32,
        &c.v_coeffs,
    )
}

/// Every way in which the fields of `cert` that are copies of the model (name, state
/// names, units, trim, validity box, field digest) differ from `model`'s, one message per
/// field; empty when the certificate is bound to `model`, which is exactly when
/// `cert.model_fingerprint() == model.fingerprint()`.
pub fn binding_mismatches(cert: &Certificate, model: &PolyModel) -> Vec<String> {
    let mut out = Vec::new();
    if cert.model_name.as_str() != model.name {
        out.push(format!(
            "model name: the certificate says '{}', the model is '{}'",
            cert.model_name, model.name
        ));
    }
    if cert.model_kind != model.kind {
        out.push(format!(
            "model kind: the certificate is about the {}, model '{}' is about the {}",
            cert.model_kind.describe(),
            model.name,
            model.kind.describe()
        ));
    }
    if cert.dim() != model.dim() {
        out.push(format!(
            "state count: the certificate has {}, model '{}' has {}",
            cert.dim(),
            model.name,
            model.dim()
        ));
        return out;
    }
    for (i, s) in model.states.iter().enumerate() {
        let (name, unit, trim) = (&cert.state_names[i], &cert.state_units[i], cert.trim[i]);
        if name.as_str() != s.name {
            out.push(format!(
                "state {i} name: the certificate says '{name}', the model '{}'",
                s.name
            ));
        }
        if unit.as_str() != s.unit {
            out.push(format!(
                "unit of '{}': the certificate says '{unit}', the model '{}'",
                s.name, s.unit
            ));
        }
        if trim.to_bits() != s.trim.to_bits() {
            out.push(format!(
                "trim of '{}': the certificate says {trim:e} {}, the model {:e} {}",
                s.name, s.unit, s.trim, s.unit
            ));
        }
    }
    match &model.validity {
        None if !cert.validity_lo.is_empty() => out.push(format!(
            "validity box: the certificate gives one, model '{}' has none",
            model.name
        )),
        Some(_) if cert.validity_lo.is_empty() => out.push(format!(
            "validity box: the certificate gives none, model '{}' has one",
            model.name
        )),
        Some(b) => {
            for (i, iv) in b.iter().enumerate() {
                let (lo, hi) = (cert.validity_lo[i], cert.validity_hi[i]);
                if lo.to_bits() != iv.lo.to_bits() || hi.to_bits() != iv.hi.to_bits() {
                    let s = &model.states[i];
                    out.push(format!(
                        "validity box of '{}': the certificate says [{lo:e}, {hi:e}] {}, the model [{:e}, {:e}] {}",
                        s.name, s.unit, iv.lo, iv.hi, s.unit
                    ));
                }
            }
        }
        None => {}
    }
    if cert.field_digest != model.field_digest() {
        out.push(format!(
            "vector field: the certificate's field digest {:016x} is not model '{}''s {:016x} (the certificate was computed for another version of the model)",
            cert.field_digest,
            model.name,
            model.field_digest()
        ));
    }
    out
}

/// The FNV-1a model fingerprint of format version 1 (the state count, the trims and the
/// field's terms, not the box, names or units), kept only to check version 1 files that
/// [`upgrade_v1`] converts.
fn fingerprint_v1(model: &PolyModel) -> u64 {
    let mut h = roaguard_shared::Fnv1a::new();
    h.write(&(model.dim() as u64).to_le_bytes());
    for s in &model.states {
        h.write(&s.trim.to_bits().to_le_bytes());
    }
    for p in &model.f {
        h.write(&(p.len() as u64).to_le_bytes());
        for (m, c) in p.terms() {
            // Version 1 models have at most 8 states.
            h.write(&m.packed_u64().unwrap_or(u64::MAX).to_le_bytes());
            h.write(&c.to_bits().to_le_bytes());
        }
    }
    h.finish()
}

/// Whether `bytes` is a version 1 certificate file (magic, then version 1).
pub fn is_v1(bytes: &[u8]) -> bool {
    old_version(bytes) == Some(1)
}

/// The format version of a certificate file older than this build's (1 or 2), if it is one.
pub fn old_version(bytes: &[u8]) -> Option<u16> {
    if bytes.len() < 6 || bytes[0..4] != roaguard_shared::MAGIC {
        return None;
    }
    let v = u16::from_le_bytes([bytes[4], bytes[5]]);
    (1..roaguard_shared::FORMAT_VERSION)
        .contains(&v)
        .then_some(v)
}

/// The payload of a version 1 or 2 file, after checking its frame and CRC.
fn old_payload(bytes: &[u8]) -> Result<&[u8], Error> {
    let len = u32::from_le_bytes([bytes[6], bytes[7], bytes[8], bytes[9]]) as usize;
    let end = roaguard_shared::HEADER_LEN + len;
    if bytes.len() != end + roaguard_shared::TRAILER_LEN {
        return Err(Error::Other(format!(
            "the length field says {len} payload bytes, the file has {}",
            bytes
                .len()
                .saturating_sub(roaguard_shared::HEADER_LEN + roaguard_shared::TRAILER_LEN)
        )));
    }
    let stored = u32::from_le_bytes([bytes[end], bytes[end + 1], bytes[end + 2], bytes[end + 3]]);
    if roaguard_shared::crc32(&bytes[..end]) != stored {
        return Err(CertError::CrcMismatch.into());
    }
    Ok(&bytes[roaguard_shared::HEADER_LEN..end])
}

/// Decodes an old payload: versions 1 and 2 are version 3 without its last field, the
/// model kind, which the caller supplies (the kind of the model the file is checked against).
fn decode_old(payload: &[u8], kind: ModelKind) -> Result<Certificate, Error> {
    let mut v3 = payload.to_vec();
    v3.push(kind as u8);
    let c: Certificate = postcard::from_bytes(&v3).map_err(|_| CertError::Malformed.to_string())?;
    c.validate().map_err(|e| e.to_string())?;
    Ok(c)
}

/// Converts a version 2 certificate file to the current format, for a model of `kind`: the
/// frame and CRC are checked and the kind is recorded. Nothing else changes; the caller
/// checks the binding and proves the file again (`verify`) before writing it.
pub fn upgrade_v2(bytes: &[u8], kind: ModelKind) -> Result<Certificate, Error> {
    if old_version(bytes) != Some(2) {
        return Err("not a version 2 certificate file".into());
    }
    decode_old(old_payload(bytes)?, kind)
}

/// Converts a version 1 certificate file to the current format for `model` (version 1
/// files are all of polynomial models): the frame and
/// CRC are checked, the version 1 fingerprint must be `model`'s, and every field copied
/// from the model (trim, box, names, units) must be the model's. V, the levels and the
/// shape are carried over unchanged (the caller proves them again with `verify`).
pub fn upgrade_v1(bytes: &[u8], model: &PolyModel) -> Result<Certificate, Error> {
    if !is_v1(bytes) {
        return Err("not a version 1 certificate file".into());
    }
    // Version 1 has the layout of version 2, with the v1 fingerprint where the field
    // digest is now.
    let mut c = decode_old(old_payload(bytes)?, model.kind)?;
    if c.field_digest != fingerprint_v1(model) {
        return Err(Error::NotBound(format!(
            "the certificate's version 1 fingerprint {:016x} is not model '{}''s {:016x}",
            c.field_digest,
            model.name,
            fingerprint_v1(model)
        )));
    }
    c.field_digest = model.field_digest();
    let why = binding_mismatches(&c, model);
    if !why.is_empty() {
        return Err(Error::NotBound(format!(
            "the certificate is not bound to model '{}': {}",
            model.name,
            why.join("; ")
        )));
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two files written at once in one folder (`x.cert`, `x.json`, which used to share the
    /// temporary `x.tmp-roaguard`) both end up whole, and nothing temporary is left.
    #[test]
    fn concurrent_atomic_writes_do_not_share_a_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("x.cert"), dir.path().join("x.json"));
        std::thread::scope(|s| {
            for (path, byte) in [(&a, 1u8), (&b, 2u8)] {
                s.spawn(move || {
                    for k in 0..200 {
                        write_atomic(path, &vec![byte; 1000 + k]).unwrap();
                    }
                });
            }
        });
        assert_eq!(std::fs::read(&a).unwrap(), vec![1u8; 1199]);
        assert_eq!(std::fs::read(&b).unwrap(), vec![2u8; 1199]);
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 2);
    }
}
