//! Scenario 5: the certificate of the polynomial GTM design model (004, degree-5 Taylor and
//! least-squares approximations) against the same aircraft without the approximations
//! (exact trigonometry and 1/U, `ExactDesignModel`), in closed loop at 100 Hz.
//!
//! The certificate is a proof about the polynomial model only. This test measures how far
//! its verdicts carry over to the full model: of the upsets the monitor calls inside, how
//! many stay bounded in the full model, and of the upsets beyond the Monte Carlo bound of
//! the polynomial model, how many also diverge in the full model. The rates are printed
//! (`--nocapture`) and recorded in the README.

use roaguard_models::design::ExactDesignModel;
use roaguard_models::sim::{rk4_step, Dynamics, PolyField};
use roaguard_monitor::{Monitor, Verdict};

const CERT: &[u8] = include_bytes!("../fixtures/gtm-design-deg2.cert");

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// Runs `f` from the deviation `dx` for `seconds` at 100 Hz; returns whether it stayed
/// bounded (|U - U_trim| < 500 ft/s, angles and rate below 10 rad(/s)) and the monitor's
/// verdicts.
fn run(
    f: &dyn Dynamics,
    m: &Monitor,
    trim: &[f64],
    dx: &[f64],
    seconds: f64,
) -> (bool, Vec<Verdict>) {
    let mut s = dx.to_vec();
    let mut verdicts = Vec::new();
    for _ in 0..(seconds * 100.0) as usize {
        let phys: Vec<f64> = s.iter().zip(trim).map(|(d, t)| d + t).collect();
        verdicts.push(m.check(&phys).verdict);
        rk4_step(f, &mut s, 0.01);
        let bounded = s.iter().all(|v| v.is_finite())
            && s[0].abs() < 500.0
            && s[1..].iter().all(|v| v.abs() < 10.0);
        if !bounded {
            return (false, verdicts);
        }
    }
    (true, verdicts)
}

#[test]
fn polynomial_certificate_against_the_full_model() {
    let model = roaguard_models::builtin("gtm-design").unwrap();
    let m = Monitor::load_for_model(CERT, model.fingerprint()).unwrap();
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
    let mut seed = 5u64;
    let (mut inside_runs, mut exact_bounded) = (0, 0);
    while inside_runs < 40 {
        let dx: Vec<f64> = (0..4)
            .map(|i| (lcg(&mut seed) - 0.5) * 1.2 * radii[i])
            .collect();
        let phys: Vec<f64> = dx.iter().zip(&trim).map(|(d, t)| d + t).collect();
        if m.check(&phys).verdict != Verdict::Inside {
            continue;
        }
        inside_runs += 1;
        // The polynomial model: the certified set is invariant (scenario 1 on this model).
        let (ok, verdicts) = run(&poly, &m, &trim, &dx, 30.0);
        assert!(ok, "polynomial model left the bounds from certified {dx:?}");
        assert!(
            !verdicts.contains(&Verdict::Outside),
            "polynomial model left the certified set from {dx:?}"
        );
        // The full model: measured, not required.
        if run(&exact, &m, &trim, &dx, 30.0).0 {
            exact_bounded += 1;
        }
    }

    // Upsets beyond the polynomial model's Monte Carlo bound (beta_MC = 3.10 in p = x'Nx,
    // README): on the ellipsoid p = 4 along random directions, kept when the polynomial
    // model diverges.
    let (mut divergent_runs, mut exact_divergent) = (0, 0);
    let mut tries = 0;
    while divergent_runs < 20 && tries < 2000 {
        tries += 1;
        let u: Vec<f64> = (0..4).map(|_| lcg(&mut seed) - 0.5).collect();
        let norm = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        let dx: Vec<f64> = (0..4).map(|i| 2.0 * radii[i] * u[i] / norm).collect();
        let (ok, verdicts) = run(&poly, &m, &trim, &dx, 30.0);
        if ok {
            continue;
        }
        divergent_runs += 1;
        // Exit detection on the polynomial model: never Inside along a divergent run.
        assert!(
            !verdicts.contains(&Verdict::Inside),
            "divergent {dx:?} reported inside"
        );
        if !run(&exact, &m, &trim, &dx, 30.0).0 {
            exact_divergent += 1;
        }
    }
    println!(
        "scenario 5 (gtm-design): {exact_bounded}/{inside_runs} certified upsets stay bounded in the full model; \
         {exact_divergent}/{divergent_runs} polynomial-divergent upsets also diverge in the full model"
    );
    assert!(
        divergent_runs >= 5,
        "only {divergent_runs} divergent upsets found"
    );
}
