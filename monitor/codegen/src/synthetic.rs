//! Timing and accuracy test certificates: a committed certificate with V extended to a
//! higher degree by random terms, or with a dense transform. They have the shape and cost
//! of real certificates of that degree but not their margins, so they are never written
//! to disk as certificates or used as such. Used by the evaluation tests, the benches and
//! the Cortex-M4 firmware's build script.

use roaguard_shared::{encode, graded_lex_count, Certificate};
use std::path::{Path, PathBuf};

/// `base` with V extended to `degree` by terms uniform in `[-size/2, size/2]`.
pub fn extended(base: &[u8], degree: u8, size: f64) -> Vec<u8> {
    let mut c: Certificate = roaguard_shared::decode(base).expect("fixture decodes");
    let n = c.dim();
    let total = graded_lex_count(n, c.v_degree_lo as u32, degree as u32).unwrap();
    let mut seed = 12345u64;
    while c.v_coeffs.len() < total {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let r = (seed >> 11) as f64 / (1u64 << 53) as f64;
        c.v_coeffs.push(size * (r - 0.5)).expect("capacity");
    }
    c.v_degree_hi = degree;
    let mut buf = vec![0u8; 65536];
    let len = encode(&c, &mut buf).expect("encodes");
    buf.truncate(len);
    buf
}

/// `base` with its transform's zero entries filled with random values of up to `size`
/// times the largest entry (a dense, still invertible T for small `size`; V unchanged in
/// certificate coordinates).
pub fn dense_transform(base: &[u8], size: f64) -> Vec<u8> {
    let mut c: Certificate = roaguard_shared::decode(base).expect("fixture decodes");
    let big = c.transform.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut seed = 99u64;
    for t in c.transform.iter_mut().filter(|t| **t == 0.0) {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let r = (seed >> 11) as f64 / (1u64 << 53) as f64;
        *t = size * big * (r - 0.5);
    }
    let mut buf = vec![0u8; 65536];
    let len = encode(&c, &mut buf).expect("encodes");
    buf.truncate(len);
    buf
}

/// Writes the certificates the tests and benches measure, each as `NAME.cert` with its
/// generated `NAME.rs` (for `roaguard_monitor::include_compiled!`), into `out`: committed
/// fixtures from `fixtures` and two timing-only extensions. Returns the files read (for
/// `cargo:rerun-if-changed`).
pub fn write_standard_cases(fixtures: &Path, out: &Path) -> Result<Vec<PathBuf>, String> {
    let mut read = Vec::new();
    let mut fixture = |name: &str| -> Result<Vec<u8>, String> {
        let path = fixtures.join(name);
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        read.push(path);
        Ok(bytes)
    };
    let long2 = fixture("gtm-long-deg2.cert")?;
    let f18_2 = fixture("f18-baseline-deg2.cert")?;
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("sp_quartic", fixture("gtm-sp-cubic-N1-deg4.cert")?),
        ("sp_sextic", fixture("gtm-sp-cubic-N1-deg6.cert")?),
        ("long_quartic", fixture("gtm-long-deg4.cert")?),
        ("design_quartic", fixture("gtm-design-deg4.cert")?),
        ("long_degree6_synthetic", extended(&long2, 6, 2e-6)),
        ("f18_quartic_synthetic", extended(&f18_2, 4, 2e-6)),
        ("long_quadratic", long2),
        ("f18_quadratic", f18_2),
    ];
    for (name, bytes) in cases {
        let code = crate::rust_source(&bytes)?;
        let write = |ext: &str, data: &[u8]| {
            let path = out.join(format!("{name}.{ext}"));
            std::fs::write(&path, data).map_err(|e| format!("{}: {e}", path.display()))
        };
        write("cert", &bytes)?;
        write("rs", code.as_bytes())?;
    }
    Ok(read)
}
