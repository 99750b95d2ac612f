//! The exact verifier on committed certificates (written by `roaguard certify`): they
//! verify, and tampered ones (re-encoded with a valid CRC) do not.

use roaguard_certifier::certificate::read_certificate;
use roaguard_certifier::verify::verify;
use roaguard_shared::Certificate;
use std::path::Path;

fn fixture(name: &str) -> Certificate {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name);
    read_certificate(&p).unwrap()
}

fn verified(c: &Certificate) -> bool {
    let model = roaguard_models::builtin(&c.model_name).unwrap();
    verify(c, &model).unwrap().verified
}

#[test]
fn committed_certificates_verify() {
    for f in [
        "gtm-sp-cubic-N1-deg4.cert",
        "gtm-sp-cubic-N1-deg6.cert",
        "gtm-long-deg2.cert",
        "f18-baseline-deg2.cert",
        "gtm-design-deg2.cert",
        "gtm-long-deg4.cert",
        "gtm-design-deg4.cert",
    ] {
        let c = fixture(f);
        let model = roaguard_models::builtin(&c.model_name).unwrap();
        let r = verify(&c, &model).unwrap();
        assert!(r.verified, "{f}: {r:?}");
        for cond in &r.conditions {
            // The Gram matrix is rounded to a grid worth at most 1/1000 of its margin before
            // the exact step, so the correction E is small against the margin proved.
            assert!(
                cond.min_eig_lower > 0.0 && cond.residual_frobenius < 1e-2 * cond.min_eig_lower,
                "{f}: {cond:?}"
            );
        }
    }
}

/// A gtm-design quadratic certified with CSDP's V steps (beta 0.21179), whose beta
/// containment holds with a Gram margin of only 2.7e-9 (scaled units). The verifier's first,
/// feasibility re-solve lands within the solver's tolerance of the cone's boundary
/// (lambda_min -5.7e-11: not proved); the retry asks for the most interior Gram matrix and
/// proves it (lambda_min >= 1.9e-9).
#[test]
fn a_thin_margin_certificate_verifies_with_the_most_interior_gram_matrix() {
    let c = fixture("gtm-design-deg2-thin.cert");
    let model = roaguard_models::builtin(&c.model_name).unwrap();
    let r = verify(&c, &model).unwrap();
    assert!(r.verified, "{r:?}");
    let beta = r
        .conditions
        .iter()
        .find(|c| c.name == "beta containment")
        .expect("a beta containment condition");
    assert!(
        beta.min_eig_lower > 0.0 && beta.min_eig_lower < 1e-7,
        "{beta:?}"
    );
}

/// The certificates whose gamma-step Gram block is 119, 125 or 209: the gtm-long sextic
/// (beta 3.5664 against 000's 3.36; `roaguard certify gtm-long --degree 6` with the
/// defaults), the gtm-design quartic with s2 two degrees above the minimum (`--s2-extra 2`,
/// beta 1.9570 against 004's 1.86), the F/A-18 quartics (baseline and revised law, with joint
/// V-s2 steps; 003: 2.006 and 4.299) and the gtm-long quartic with the larger s2 (beta
/// 3.3798, above 000's sextic 3.36). Each exact proof takes 10 s to 5 minutes in a release
/// build (the gtm-long sextic, block 209: 27 s) and up to 3.5 GB, so they are not part of the
/// CI run: `cargo test --release -p roaguard-certifier --test verify_exact -- --ignored`.
#[test]
#[ignore]
fn large_certificates_verify() {
    for (f, beta_at_least) in [
        ("gtm-long-deg6.cert", 3.36),
        ("gtm-design-deg4-s2extra.cert", 1.86),
        ("f18-baseline-deg4.cert", 2.006),
        ("f18-revised-deg4.cert", 4.299),
        ("gtm-long-deg4-s2extra.cert", 3.36),
    ] {
        let c = fixture(f);
        assert!(c.beta > beta_at_least, "{f}: beta {}", c.beta);
        let model = roaguard_models::builtin(&c.model_name).unwrap();
        let r = verify(&c, &model).unwrap();
        assert!(r.verified, "{f}: {r:?}");
    }
}

#[test]
fn raised_levels_fail() {
    for f in ["gtm-sp-cubic-N1-deg4.cert", "gtm-long-deg2.cert"] {
        let c = fixture(f);
        let mut g = c.clone();
        g.gamma *= 1.01;
        assert!(!verified(&g), "{f}: gamma raised by 1% still verified");
        // Beyond the Monte Carlo bound (1.766 for the short period with N1, 3.749 for
        // gtm-long): there is a divergent initial condition inside the ellipsoid.
        let mut b = c.clone();
        b.beta = if f.starts_with("gtm-sp") { 1.77 } else { 3.76 };
        assert!(
            !verified(&b),
            "{f}: beta above the true bound still verified"
        );
    }
}

#[test]
fn changed_v_coefficient_fails() {
    // The short-period quartic: each quadratic coefficient of V raised by 1e-3 relative
    // (the certified gamma and beta are maximal for V, so either containment breaks).
    let c = fixture("gtm-sp-cubic-N1-deg4.cert");
    assert!(verified(&c));
    let mut failures = 0;
    for k in 0..3 {
        let mut t = c.clone();
        t.v_coeffs[k] *= 1.0 + 1e-3;
        let ok = verified(&t);
        eprintln!("coefficient {k} raised by 1e-3: verified = {ok}");
        if !ok {
            failures += 1;
        }
    }
    assert_eq!(
        failures, 3,
        "a quadratic coefficient change of 1e-3 was not caught"
    );
}

#[test]
fn wrong_model_is_reported() {
    let c = fixture("gtm-sp-cubic-N1-deg4.cert");
    let other = roaguard_models::builtin("gtm-sp-linear").unwrap();
    let r = verify(&c, &other).unwrap();
    assert!(!r.fingerprint_matches && !r.verified);
}

/// A globally stable linear field: every level certifies, so the search runs up to its
/// largest level (`MAX_BETA`) instead of growing without bound, and what the post-solve
/// check accepts the exact verifier proves (before, beta 1.2e24 passed the float check,
/// with a "margin" that was rounding noise, and the exact check refused it).
#[test]
fn a_globally_stable_field_stops_at_the_largest_level_and_verifies() {
    use roaguard_certifier::certificate::build_certificate;
    use roaguard_certifier::roa::{certify, steps::MAX_BETA, Problem, RoaOptions};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/models/linear-global.toml");
    let model = roaguard_models::modelfile::read_model_file(&path).unwrap();
    let prob = Problem::new(&model, &model.default_shape().matrix).unwrap();
    let opt = RoaOptions {
        degrees: vec![2],
        ..RoaOptions::default()
    };
    let best = certify(&prob, &opt, |_, _| {}).best.expect("certified");
    assert!(best.passes_checks());
    let beta = best.beta_model();
    assert!(
        (0.99 * MAX_BETA..=MAX_BETA).contains(&beta),
        "beta = {beta}"
    );
    let cert = build_certificate(&model, &best).unwrap();
    let r = verify(&cert, &model).unwrap();
    assert!(r.verified, "{r:?}");
}
