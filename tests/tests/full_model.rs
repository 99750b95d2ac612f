//! Scenario 5: certificates of polynomial models against the same aircraft without the
//! polynomial approximations, in closed loop at 100 Hz:
//! - the GTM design model (004, degree-5 Taylor and least-squares approximations) against
//!   exact trigonometry and 1/U (`ExactDesignModel`);
//! - the F/A-18 baseline (003 Appendix B, 7-state cubic fit) against the 9-state
//!   six-degree-of-freedom model of 003 Sec III with its aero model and control law
//!   (`F18FullModel`; V and theta free, thrust at trim).
//!
//! The certificate is a proof about the polynomial model only. These tests measure how far
//! its verdicts carry over to the full model: of the upsets the monitor calls inside, how
//! many stay bounded in the full model, and of the upsets beyond the Monte Carlo bound of
//! the polynomial model, how many also diverge in the full model. The rates are printed
//! (`--nocapture`) and recorded in the README.

use roaguard_models::design::ExactDesignModel;
use roaguard_models::f18::ControlLaw;
use roaguard_models::f18_full::F18FullModel;
use roaguard_models::sim::{rk4_step, Dynamics, PolyField};
use roaguard_monitor::{Monitor, Verdict};

const CERT: &[u8] = include_bytes!("../fixtures/gtm-design-deg2.cert");
const F18_CERT: &[u8] = include_bytes!("../fixtures/f18-baseline-deg2.cert");
/// `roaguard certify gtm-design-exact --degree 2 --out ...`: a certificate for the exact
/// equations themselves (beta 0.0360, proved by `roaguard verify`).
const EXACT_CERT: &[u8] = include_bytes!("../fixtures/gtm-design-exact-deg2.cert");
/// `roaguard certify gtm-design-exact --degree 4 --out ...`: the degree-2 robust V lifted to
/// a quartic by robust V steps (beta 0.0535).
const EXACT_CERT_DEG4: &[u8] = include_bytes!("../fixtures/gtm-design-exact-deg4.cert");
/// `roaguard certify f18-baseline-exact --degree 2 --out ...`: the nine-state F/A-18's own
/// equations (beta 0.00107 in the nine-state N, proved by `roaguard verify`).
const F18_EXACT_CERT: &[u8] = include_bytes!("../fixtures/f18-baseline-exact-deg2.cert");

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// One closed-loop run: whether it stayed bounded, the monitor's verdict at every frame,
/// and the last state (deviation).
struct Run {
    bounded: bool,
    verdicts: Vec<Verdict>,
    end: Vec<f64>,
}

/// Runs `f` from the deviation `dx` (padded with zeros to `f`'s dimension) for `seconds` at
/// 100 Hz, the monitor reading the first `trim.len()` states, until it leaves `bounded`.
/// `count` deviations from trim that the monitor calls inside, drawn uniformly in the box
/// `spread * radii / 2` (half-widths), drawing from the generator state `seed`.
fn inside_upsets(
    m: &Monitor,
    trim: &[f64],
    radii: &[f64],
    spread: f64,
    seed: &mut u64,
    count: usize,
) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    while out.len() < count {
        let dx: Vec<f64> = radii
            .iter()
            .map(|r| (lcg(seed) - 0.5) * spread * r)
            .collect();
        let phys: Vec<f64> = dx.iter().zip(trim).map(|(d, t)| d + t).collect();
        if m.check(&phys).verdict == Verdict::Inside {
            out.push(dx);
        }
    }
    out
}

/// The polynomial model from a certified upset stays bounded and inside the certified set
/// for 30 s (scenario 1).
fn assert_invariant(
    poly: &dyn Dynamics,
    m: &Monitor,
    trim: &[f64],
    dx: &[f64],
    bounded: fn(&[f64]) -> bool,
) {
    let r = run(poly, m, trim, dx, 30.0, bounded);
    assert!(
        r.bounded,
        "polynomial model left the bounds from certified {dx:?}"
    );
    assert!(
        !r.verdicts.contains(&Verdict::Outside),
        "polynomial model left the certified set from {dx:?}"
    );
}

fn run(
    f: &dyn Dynamics,
    m: &Monitor,
    trim: &[f64],
    dx: &[f64],
    seconds: f64,
    bounded: fn(&[f64]) -> bool,
) -> Run {
    let mut s = dx.to_vec();
    s.resize(f.dim(), 0.0);
    let mut verdicts = Vec::new();
    for _ in 0..(seconds * 100.0) as usize {
        let phys: Vec<f64> = s.iter().zip(trim).map(|(d, t)| d + t).collect();
        verdicts.push(m.check(&phys).verdict);
        rk4_step(f, &mut s, 0.01);
        if !(s.iter().all(|v| v.is_finite()) && bounded(&s)) {
            return Run {
                bounded: false,
                verdicts,
                end: s,
            };
        }
    }
    Run {
        bounded: true,
        verdicts,
        end: s,
    }
}

/// Upsets beyond the polynomial model's Monte Carlo bound: on the ellipsoid p = 4 (twice
/// the radii) along random directions, kept when the polynomial model diverges (the
/// monitor must then never have said Inside), at most 20 of them in `max_tries`
/// directions. Returns (divergent upsets found, of them also divergent in the full model,
/// directions tried).
#[allow(clippy::too_many_arguments)]
fn divergent_upsets(
    poly: &dyn Dynamics,
    full: &dyn Dynamics,
    m: &Monitor,
    trim: &[f64],
    radii: &[f64],
    bounded: fn(&[f64]) -> bool,
    seed: &mut u64,
    max_tries: usize,
) -> (usize, usize, usize) {
    let n = radii.len();
    let (mut divergent_runs, mut full_divergent, mut tries) = (0, 0, 0);
    while divergent_runs < 20 && tries < max_tries {
        tries += 1;
        let u: Vec<f64> = (0..n).map(|_| lcg(seed) - 0.5).collect();
        let norm = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        let dx: Vec<f64> = (0..n).map(|i| 2.0 * radii[i] * u[i] / norm).collect();
        let r = run(poly, m, trim, &dx, 30.0, bounded);
        if r.bounded {
            continue;
        }
        divergent_runs += 1;
        // Exit detection on the polynomial model: never Inside along a divergent run.
        assert!(
            !r.verdicts.contains(&Verdict::Inside),
            "divergent {dx:?} reported inside"
        );
        if !run(full, m, trim, &dx, 30.0, bounded).bounded {
            full_divergent += 1;
        }
    }
    (divergent_runs, full_divergent, tries)
}

/// GTM bounds: |U - U_trim| < 500 ft/s, angles and rate below 10 rad(/s).
fn gtm_bounded(s: &[f64]) -> bool {
    s[0].abs() < 500.0 && s[1..].iter().all(|v| v.abs() < 10.0)
}

/// F/A-18 bounds (deviations `[beta, alpha, p, q, r, phi, x_c, V, theta]`): angles below
/// 90 deg, rates below 10 rad/s, the controller state below 10 rad, |dV| < 300 ft/s.
fn f18_bounded(s: &[f64]) -> bool {
    let angles =
        [s[0], s[1], s[5]].iter().all(|v| v.abs() < 1.5) && (s.len() < 9 || s[8].abs() < 1.5);
    let rates = s[2..5].iter().all(|v| v.abs() < 10.0) && s[6].abs() < 10.0;
    angles && rates && (s.len() < 8 || s[7].abs() < 300.0)
}

#[test]
fn polynomial_certificate_against_the_full_model() {
    let model = roaguard_models::builtin("gtm-design").unwrap();
    let m = Monitor::load_for_model_unverified(CERT, model.fingerprint()).unwrap();
    let cert = roaguard_shared::decode(CERT).unwrap();
    let trim = cert.trim.to_vec();
    let poly = PolyField::new(&model.f);
    let exact = ExactDesignModel::at_design_trim();
    let radii = [
        50.0,
        20f64.to_radians(),
        50f64.to_radians(),
        20f64.to_radians(),
    ];

    // Upsets the monitor calls inside: random deviations in the D-scaled ball, kept when
    // the verdict at t = 0 is Inside.
    let mut exact_bounded = 0;
    let mut seed = 5u64;
    let upsets = inside_upsets(&m, &trim, &radii, 1.2, &mut seed, 40);
    let inside_runs = upsets.len();
    for dx in upsets {
        // The polynomial model: the certified set is invariant (scenario 1 on this model).
        assert_invariant(&poly, &m, &trim, &dx, gtm_bounded);
        // The full model: measured, not required.
        if run(&exact, &m, &trim, &dx, 30.0, gtm_bounded).bounded {
            exact_bounded += 1;
        }
    }

    // Upsets beyond the polynomial model's Monte Carlo bound (beta_MC = 3.10 in p = x'Nx,
    // README).
    let (divergent_runs, exact_divergent, _) = divergent_upsets(
        &poly,
        &exact,
        &m,
        &trim,
        &radii,
        gtm_bounded,
        &mut seed,
        2000,
    );
    println!(
        "scenario 5 (gtm-design): {exact_bounded}/{inside_runs} certified upsets stay bounded in the full model; \
         {exact_divergent}/{divergent_runs} polynomial-divergent upsets also diverge in the full model"
    );
    assert!(
        divergent_runs >= 5,
        "only {divergent_runs} divergent upsets found"
    );
}

/// A certificate of the exact equations (`gtm-design-exact`): it must hold for every upset,
/// not most. Every upset the monitor calls inside stays bounded in the exact model and
/// never leaves the certified set (it is invariant for the exact field), and the file is
/// proved again from the model alone.
#[test]
fn exact_equation_certificate_holds_for_every_inside_upset() {
    for bytes in [EXACT_CERT, EXACT_CERT_DEG4] {
        gtm_exact_certificate_holds(bytes);
    }
}

/// One certificate of `gtm-design-exact`: proved again, then 40 uniform and 20 boundary-layer
/// upsets stay bounded and inside in the exact model, and return towards trim.
fn gtm_exact_certificate_holds(bytes: &[u8]) {
    let model = roaguard_models::builtin_nonpoly("gtm-design-exact").unwrap();
    let cert = roaguard_shared::decode(bytes).unwrap();
    let report = roaguard_certifier::nonpoly::verify_exact(&cert, &model).unwrap();
    assert!(report.verified, "{:#?}", report.conditions);
    let m = Monitor::load_for_model_unverified(bytes, cert.model_fingerprint()).unwrap();
    let trim = cert.trim.to_vec();
    let exact = roaguard_models::nonpoly::ShiftedField {
        field: model.field.clone(),
        trim: trim.clone(),
    };
    // The certified region is small (beta 0.03 in the D-scaled p): draw in a box of 0.4 D.
    let radii = [
        50.0,
        20f64.to_radians(),
        50f64.to_radians(),
        20f64.to_radians(),
    ];
    let mut seed = 7u64;
    let mut upsets = inside_upsets(&m, &trim, &radii, 0.4, &mut seed, 40);
    upsets.extend(boundary_upsets(&m, &trim, &radii, &mut seed, 20));
    for dx in &upsets {
        let r = exact_run_stays_inside(&exact, &m, &trim, dx, gtm_bounded);
        // It returns towards trim (30 s is about one phugoid period: the deviation shrinks).
        let start: f64 = dx.iter().zip(&radii).map(|(d, r)| (d / r).powi(2)).sum();
        let end: f64 = r.end.iter().zip(&radii).map(|(d, r)| (d / r).powi(2)).sum();
        assert!(end < start, "{dx:?}: p from {start} to {end}");
    }
    println!(
        "scenario 5 (gtm-design-exact, V of degree {}): {}/{} certified upsets (20 on the boundary layer) stay bounded and inside in the exact model",
        cert.v_degree_hi,
        upsets.len(),
        upsets.len()
    );
}

/// A certificate of the exact equations holds for every upset: from `dx` the exact model
/// stays bounded and the monitor says Inside at every frame for 30 s.
fn exact_run_stays_inside(
    exact: &dyn Dynamics,
    m: &Monitor,
    trim: &[f64],
    dx: &[f64],
    bounded: fn(&[f64]) -> bool,
) -> Run {
    let r = run(exact, m, trim, dx, 30.0, bounded);
    assert!(
        r.bounded,
        "exact model left the bounds from certified {dx:?}"
    );
    assert!(
        r.verdicts.iter().all(|v| *v == Verdict::Inside),
        "exact model left the certified set from {dx:?}"
    );
    r
}

/// Deviations on the boundary layer `0.9 <= V / gamma < 1` of the certified set, along
/// `count` random directions (scaled by `radii`): the hardest upsets the monitor calls
/// inside.
fn boundary_upsets(
    m: &Monitor,
    trim: &[f64],
    radii: &[f64],
    seed: &mut u64,
    count: usize,
) -> Vec<Vec<f64>> {
    let inside = |dx: &[f64]| {
        let phys: Vec<f64> = dx.iter().zip(trim).map(|(d, t)| d + t).collect();
        let c = m.check(&phys);
        (c.verdict == Verdict::Inside, c.v_ratio)
    };
    (0..count)
        .map(|_| {
            let u: Vec<f64> = radii.iter().map(|r| (lcg(seed) - 0.5) * r).collect();
            let at = |t: f64| -> Vec<f64> { u.iter().map(|x| t * x).collect() };
            // Bisect t between inside (lo) and not inside (hi), then step back into the layer.
            let (mut lo, mut hi) = (0.0, 1.0);
            while inside(&at(hi)).0 {
                hi *= 2.0;
            }
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if inside(&at(mid)).0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let dx = at(lo);
            let (ok, ratio) = inside(&dx);
            assert!(ok && ratio >= 0.9, "{dx:?}: {ratio}");
            dx
        })
        .collect()
}

/// A certificate of the nine-state F/A-18's own equations (`f18-baseline-exact`): proved
/// again from the model alone, marked as about the exact equations, and every upset the
/// monitor calls inside (drawn in the box and on the certified set's boundary layer) stays
/// bounded and inside in the exact model for 30 s.
#[test]
fn f18_exact_equation_certificate_holds_for_every_inside_upset() {
    let model = roaguard_models::builtin_nonpoly("f18-baseline-exact").unwrap();
    let cert = roaguard_shared::decode(F18_EXACT_CERT).unwrap();
    assert_eq!(cert.model_kind, roaguard_shared::ModelKind::ExactEquations);
    let report = roaguard_certifier::nonpoly::verify_exact(&cert, &model).unwrap();
    assert!(report.verified, "{:#?}", report.conditions);
    let m = Monitor::load_for_model_unverified(F18_EXACT_CERT, cert.model_fingerprint()).unwrap();
    assert_eq!(m.model_kind(), roaguard_monitor::ModelKind::ExactEquations);
    let trim = cert.trim.to_vec();
    let exact = roaguard_models::nonpoly::ShiftedField {
        field: model.field.clone(),
        trim: trim.clone(),
    };
    // The nine-state N: Eq 25's radii, 50 ft/s for V and 25 deg for theta.
    let mut radii: Vec<f64> = [10.0f64, 25.0, 35.0, 30.0, 15.0, 25.0, 20.0]
        .iter()
        .map(|r| r.to_radians())
        .collect();
    radii.extend([50.0, 25f64.to_radians()]);
    let mut seed = 13u64;
    let mut upsets = inside_upsets(&m, &trim, &radii, 0.04, &mut seed, 20);
    upsets.extend(boundary_upsets(&m, &trim, &radii, &mut seed, 20));
    for dx in &upsets {
        exact_run_stays_inside(&exact, &m, &trim, dx, f18_bounded);
    }
    println!(
        "scenario 5 (f18-baseline-exact): {}/{} certified upsets (half on the boundary layer) stay bounded and inside in the exact model",
        upsets.len(),
        upsets.len()
    );
}

#[test]
fn f18_polynomial_certificate_against_the_full_model() {
    let model = roaguard_models::builtin("f18-baseline").unwrap();
    let m = Monitor::load_for_model_unverified(F18_CERT, model.fingerprint()).unwrap();
    let cert = roaguard_shared::decode(F18_CERT).unwrap();
    let trim = cert.trim.to_vec();
    let poly = PolyField::new(&model.f);
    let full = F18FullModel::new(ControlLaw::Baseline);
    // The shape N of 003 Eq 25 is diag(radii)^-2.
    let radii: Vec<f64> = [10.0f64, 25.0, 35.0, 30.0, 15.0, 25.0, 20.0]
        .iter()
        .map(|r| r.to_radians())
        .collect();
    let p_of = |dx: &[f64]| {
        dx.iter()
            .zip(&radii)
            .map(|(d, r)| (d / r).powi(2))
            .sum::<f64>()
    };

    // Upsets the monitor calls inside, from random deviations in the N-ball.
    let (mut full_bounded, mut full_converged, mut full_flagged) = (0, 0, 0);
    let mut seed = 11u64;
    let upsets = inside_upsets(&m, &trim, &radii, 2.0, &mut seed, 30);
    let inside_runs = upsets.len();
    for dx in upsets {
        assert_invariant(&poly, &m, &trim, &dx, f18_bounded);
        // The full model: measured, not required. A bounded run goes on for another 30 s
        // (60 s from the upset) before its distance to trim is measured.
        let r = run(&full, &m, &trim, &dx, 30.0, f18_bounded);
        if r.bounded {
            full_bounded += 1;
            let mut s = r.end.clone();
            for _ in 0..3000 {
                rk4_step(&full, &mut s, 0.01);
            }
            if p_of(&s[..7]) < 1e-2 * p_of(&dx) {
                full_converged += 1;
            }
        }
        if r.verdicts.iter().any(|v| *v != Verdict::Inside) {
            full_flagged += 1;
        }
    }

    // Upsets beyond the polynomial model's Monte Carlo bound (2.23 in p = x'Nx, README).
    let (divergent_runs, full_divergent, tries) = divergent_upsets(
        &poly,
        &full,
        &m,
        &trim,
        &radii,
        f18_bounded,
        &mut seed,
        3000,
    );
    println!(
        "scenario 5 (f18-baseline): {full_bounded}/{inside_runs} certified upsets stay bounded in the full model \
         ({full_converged} back within 10% of their distance to trim in N after 60 s; the monitor left Inside on \
         {full_flagged}); {full_divergent}/{divergent_runs} polynomial-divergent upsets also diverge in the full model \
         ({tries} directions tried)"
    );
    assert!(
        divergent_runs >= 5,
        "only {divergent_runs} divergent upsets found"
    );
}
