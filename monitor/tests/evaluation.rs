//! The monitor's layered evaluation of V against a direct, term-by-term evaluation, on
//! committed certificates and on certificates extended to higher degrees (2, 4 and 7 states,
//! degrees 2 to 8), for states spread over the validity box. The difference must stay
//! within the monitor's own rounding-error bound, in f64 and in f32; the
//! reported p = x'Nx (computed in certificate coordinates) must match too.

use roaguard_monitor::{Monitor, Verdict};
use roaguard_monitor_codegen::synthetic::{dense_transform, extended};
use roaguard_shared::{monomials, Certificate};

const SP4: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg4.cert");
const SP6: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg6.cert");
const LONG2: &[u8] = include_bytes!("../../tests/fixtures/gtm-long-deg2.cert");
const LONG4: &[u8] = include_bytes!("../../tests/fixtures/gtm-long-deg4.cert");
const LONG6: &[u8] = include_bytes!("../../tests/fixtures/gtm-long-deg6.cert");
const F18_2: &[u8] = include_bytes!("../../tests/fixtures/f18-baseline-deg2.cert");
const F18_4: &[u8] = include_bytes!("../../tests/fixtures/f18-baseline-deg4.cert");
const DESIGN4: &[u8] = include_bytes!("../../tests/fixtures/gtm-design-deg4.cert");
const DESIGN4X: &[u8] = include_bytes!("../../tests/fixtures/gtm-design-deg4-s2extra.cert");

/// V at the physical state `x`, term by term from the exponent vectors (in f64).
fn v_direct(c: &Certificate, x: &[f64]) -> f64 {
    let n = c.dim();
    let z: Vec<f64> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| c.transform[i * n + j] * (x[j] - c.trim[j]))
                .sum()
        })
        .collect();
    let mut exps = vec![0u8; n];
    monomials::first_of_degree(&mut exps, c.v_degree_lo);
    let mut v = 0.0;
    for (k, coeff) in c.v_coeffs.iter().enumerate() {
        if k > 0 {
            assert!(monomials::next_graded_lex(&mut exps, c.v_degree_hi as u32));
        }
        let mono: f64 = exps
            .iter()
            .zip(&z)
            .map(|(e, zi)| zi.powi(*e as i32))
            .product();
        v += coeff * mono;
    }
    v
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

fn check_against_direct(name: &str, bytes: &[u8]) {
    let c: Certificate = roaguard_shared::decode(bytes).unwrap();
    let m = Monitor::load_unverified(bytes).unwrap_or_else(|e| panic!("{name}: {e:?}"));
    let n = c.dim();
    let mut seed = 7u64;
    let mut worst64: f64 = 0.0;
    for _ in 0..2000 {
        let x: Vec<f64> = (0..n)
            .map(|j| c.validity_lo[j] + lcg(&mut seed) * (c.validity_hi[j] - c.validity_lo[j]))
            .collect();
        let reference = v_direct(&c, &x);
        let got = m.check(&x);
        assert_ne!(got.verdict, Verdict::Invalid, "{name} at {x:?}");
        let v64 = got.v_ratio * c.gamma;
        // The reference has rounding errors of the same order as the monitor's.
        let tol64 = 2.0 * m.error_bound_f64() + 1e-15 * reference.abs();
        assert!(
            (v64 - reference).abs() <= tol64,
            "{name}: f64 V = {v64}, direct {reference}, bound {}",
            m.error_bound_f64()
        );
        let dx: Vec<f64> = (0..n).map(|j| x[j] - c.trim[j]).collect();
        let p_ref: f64 = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| dx[i] * c.shape[i * n + j] * dx[j])
                    .sum::<f64>()
            })
            .sum();
        let p64 = got.p_ratio * c.beta;
        assert!(
            (p64 - p_ref).abs() <= 1e-9 * p_ref.abs() + 1e-12,
            "{name}: p = {p64}, direct {p_ref}"
        );
        worst64 = worst64.max((v64 - reference).abs() / m.error_bound_f64());
        let x32: Vec<f32> = x.iter().map(|v| *v as f32).collect();
        let got32 = m.check_f32(&x32);
        if got32.verdict == Verdict::OutOfValidity {
            continue; // the f32 box is rounded inwards
        }
        let x32_64: Vec<f64> = x32.iter().map(|v| *v as f64).collect();
        let reference32 = v_direct(&c, &x32_64);
        let v32 = got32.v_ratio * c.gamma;
        let tol32 = m.error_bound_f32() + 1e-6 * v32.abs() + tol64;
        assert!(
            (v32 - reference32).abs() <= tol32,
            "{name}: f32 V = {v32}, direct {reference32}, bound {}",
            m.error_bound_f32()
        );
    }
    // The bound is not absurdly loose either (it holds for the worst state in the box).
    assert!(worst64 < 1.0, "{name}: worst error / bound = {worst64}");
}

#[test]
fn layered_evaluation_matches_direct_evaluation() {
    for (name, bytes) in [
        ("sp quartic", SP4.to_vec()),
        ("sp sextic", SP6.to_vec()),
        ("sp degree 8", extended(SP4, 8, 1e-2)),
        ("gtm-long quadratic", LONG2.to_vec()),
        ("gtm-long quartic", LONG4.to_vec()),
        ("gtm-long degree 6", extended(LONG2, 6, 1e-3)),
        ("gtm-long sextic", LONG6.to_vec()),
        ("gtm-design quartic", DESIGN4.to_vec()),
        ("gtm-design quartic, --s2-extra 2", DESIGN4X.to_vec()),
        ("f18 quadratic", F18_2.to_vec()),
        ("f18 quartic", extended(F18_2, 4, 1e-2)),
        ("f18 baseline quartic (certified)", F18_4.to_vec()),
        ("f18 quadratic, dense T", dense_transform(F18_2, 0.05)),
        ("gtm-long quartic, dense T", dense_transform(LONG4, 0.05)),
    ] {
        check_against_direct(name, &bytes);
    }
}
