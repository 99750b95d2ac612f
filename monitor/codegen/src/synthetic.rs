//! Accuracy test certificates: a committed certificate with V extended to a higher degree
//! by random terms, or with a dense transform. They have the shape and cost of real
//! certificates of that degree but not their margins, so they are never written to disk as
//! certificates or used as such. Used by the monitor's evaluation tests.

use roaguard_shared::{encode, graded_lex_count, Certificate};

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
