//! The rounding-error bounds of the evaluation (Higham's `gamma_k`), and directed rounding
//! of f32 thresholds.

use crate::{LoadError, Tables};
use roaguard_shared::{monomials, Certificate, MAX_STATES};

/// `gamma_k = k u / (1 - k u)` (Higham's constant) for unit roundoff `u`.
pub(crate) fn gamma_k(k: usize, u: f64) -> f64 {
    let ku = k as f64 * u;
    ku / (1.0 - ku)
}

/// The bounds `E` of the f64 and f32 evaluations (see [`Monitor::error_bound_f64`]) for
/// any state in the validity box: `c` the certificate, `p64` its numbers as the monitor
/// stores them, `total` the monomials of degree 0 to `hi_deg`.
pub(crate) fn error_bounds(
    c: &Certificate,
    p64: &Tables<f64>,
    n: usize,
    total: usize,
    hi_deg: u32,
) -> Result<(f64, f64), LoadError> {
    let mut zmax = [0.0f64; MAX_STATES];
    let mut zmax32 = [0.0f64; MAX_STATES];
    for (i, (z, z32)) in zmax.iter_mut().zip(zmax32.iter_mut()).enumerate().take(n) {
        for j in 0..n {
            let tij = c.transform.get(i * n + j).copied().unwrap_or(0.0).abs();
            let w = (p64.lo.get(j).copied().unwrap_or(0.0)
                - p64.trim.get(j).copied().unwrap_or(0.0))
            .abs()
            .max(
                (p64.hi.get(j).copied().unwrap_or(0.0) - p64.trim.get(j).copied().unwrap_or(0.0))
                    .abs(),
            );
            *z += tij * w;
            *z32 += tij * (w + p64.trim.get(j).copied().unwrap_or(0.0).abs());
        }
    }
    let u64_ = f64::EPSILON / 2.0;
    let u32_ = f32::EPSILON as f64 / 2.0;
    let k_terms = total;
    let dmax = hi_deg as usize;
    // z-transform relative error (f64), and for f32 an absolute error relative to zmax
    // that also covers the rounding of T and the trim to single precision.
    let rho64 = gamma_k(n + 1, u64_);
    let mut rho32: f64 = 0.0;
    for i in 0..n {
        let z = zmax.get(i).copied().unwrap_or(0.0);
        let z32 = zmax32.get(i).copied().unwrap_or(0.0);
        if z > 0.0 {
            rho32 = rho32.max(2.0 * gamma_k(n + 2, u32_) * z32 / z);
        }
    }
    let mut s64 = 0.0f64;
    let mut s32 = 0.0f64;
    let mut exps = [0u8; MAX_STATES];
    for k in 0..total {
        let active = exps.get_mut(..n).unwrap_or(&mut []);
        if k > 0 && !monomials::next_graded_lex(active, hi_deg) {
            return Err(LoadError::MonomialTable);
        }
        // The monomial at the largest |z| the box allows, and its degree.
        let mut mb = 1.0f64;
        let mut d = 0i32;
        for (e, zm) in exps.iter().zip(zmax.iter()) {
            mb *= powi(*zm, *e as i32);
            d += *e as i32;
        }
        let c = p64.coeff.get(k).copied().unwrap_or(0.0).abs();
        let term = c * mb;
        // ((1+rho)^d - 1) <= d rho (1+rho)^(d-1)
        s64 += term
            * (d as f64 * rho64 * powi(1.0 + rho64, (d - 1).max(0))
                + gamma_k(k_terms + dmax + 1, u64_) * powi(1.0 + rho64, d));
        s32 += term
            * (d as f64 * rho32 * powi(1.0 + rho32, (d - 1).max(0))
                + (gamma_k(k_terms + dmax + 1, u32_) + u32_) * powi(1.0 + rho32, d));
    }
    let (b64, b32) = (
        1.01 * s64 + f64::MIN_POSITIVE,
        1.01 * s32 + f64::MIN_POSITIVE,
    );
    if !(b64.is_finite() && b32.is_finite()) {
        return Err(LoadError::ErrorBoundOverflow);
    }
    Ok((b64, b32))
}

/// `base^e` for a small non-negative `e` (the degree of V, at most 16), by repeated
/// multiplication.
pub(crate) fn powi(base: f64, e: i32) -> f64 {
    let mut r = 1.0;
    for _ in 0..e.clamp(0, 64) {
        r *= base;
    }
    r
}

/// The smallest f32 above `x` (for finite `x`).
pub(crate) fn next_up(x: f32) -> f32 {
    -next_down(-x)
}

/// The largest f32 below `x` (for finite positive or negative `x`).
pub(crate) fn next_down(x: f32) -> f32 {
    if x.is_nan() || x == f32::NEG_INFINITY {
        return x;
    }
    if x == 0.0 {
        return -f32::from_bits(1);
    }
    let bits = x.to_bits();
    if x > 0.0 {
        f32::from_bits(bits - 1)
    } else {
        f32::from_bits(bits + 1)
    }
}
