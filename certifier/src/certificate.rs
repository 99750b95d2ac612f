//! Turning a certified ROA result into the shared certificate file, and back.

use crate::roa::Certified;
use roaguard_models::{Mono, Poly, PolyModel};
use roaguard_shared::{decode, encode, graded_lex_count, CertError, Certificate, MAX_TERMS};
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
pub fn build_certificate(model: &PolyModel, cert: &Certified) -> Result<Certificate, String> {
    let prob = &cert.problem;
    let n = model.dim();
    let lo = cert.v.min_degree();
    let hi = cert.v.degree();
    let coeffs = dense_coefficients(&cert.v, lo, hi);
    if coeffs.len() > MAX_TERMS {
        return Err(format!(
            "V has {} terms, the certificate format holds at most {MAX_TERMS}",
            coeffs.len()
        ));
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
        model_fingerprint: model.fingerprint(),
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

/// Writes `bytes` to `path` through a temporary file in the same folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    let tmp = path.with_extension("tmp-roaguard");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// Reads and validates a certificate file.
pub fn read_certificate(path: &Path) -> Result<Certificate, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    decode(&bytes).map_err(|e: CertError| format!("{}: {e}", path.display()))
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
