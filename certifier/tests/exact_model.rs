//! Certificates for non-polynomial fields (`roaguard_models::nonpoly`): a closed-form case,
//! and a remainder that is too small being caught.

use roaguard_certifier::job::{Job, Start};
use roaguard_certifier::nonpoly::{
    exact_certificate_file, exact_levels, verify_exact, ExactCertificate,
};
use roaguard_certifier::roa::remainder::{remainder_gamma_feasible, remainder_in};
use roaguard_certifier::roa::steps::StepStats;
use roaguard_certifier::roa::{Certified, RoaOptions};
use roaguard_models::model::Interval;
use roaguard_models::nonpoly::{sin_decay, NonPolyModel};
use roaguard_models::sim::{simulate, SimOptions};
use std::f64::consts::PI;

/// The Taylor certificate of `model` (degree-2 V, inside the box) and the exact one.
fn certify(model: &NonPolyModel) -> (Certified, Option<ExactCertificate>) {
    let exp = model.expand().unwrap();
    let mut taylor = exp.taylor.clone();
    taylor.side = taylor.box_side_constraints();
    let opt = RoaOptions {
        degrees: vec![2],
        ..RoaOptions::default()
    };
    let shape = taylor.default_shape().matrix.clone();
    let run = Job {
        model: taylor,
        shape_name: "unit".into(),
        shape,
        options: opt.clone(),
        start: Start::Fresh,
        checkpoint: None,
    }
    .run(|_| {})
    .unwrap();
    let best = run.result.best.unwrap();
    let exact = exact_levels(
        model,
        &exp.equilibrium,
        &best,
        &opt,
        &mut StepStats::default(),
        |_| {},
    )
    .unwrap();
    (best, exact)
}

/// `xdot = -sin x` has the region of attraction `(-pi, pi)`, so `x^2 <= beta` is sound only
/// for `beta <= pi^2`. The certificate lies below it and within 70% of it (measured: 7.54,
/// 76%; the box `|x| <= 3` caps it at 9).
#[test]
fn the_sine_decay_is_certified_inside_its_known_region_and_close_to_it() {
    let (taylor, exact) = certify(&sin_decay());
    let exact = exact.expect("certified");
    assert!(exact.beta_model <= PI * PI, "beta {}", exact.beta_model);
    assert!(
        exact.beta_model >= 0.7 * PI * PI,
        "beta {}",
        exact.beta_model
    );
    assert!(exact.beta_model <= taylor.beta_model() + 1e-9);
    assert!(exact.budget.holds && exact.budget.product < 1e-10);
    // The certified interval lies in the box the remainder was bounded on.
    let r = exact.beta_model.sqrt();
    assert!(exact.region_box[0].lo <= -r && r <= exact.region_box[0].hi);
    // The written certificate is proved from the file and the model alone.
    let file = exact_certificate_file(&exact, &RoaOptions::default()).unwrap();
    let report = verify_exact(&file, &sin_decay()).unwrap();
    assert!(report.verified, "{:#?}", report.conditions);
    assert!(report
        .conditions
        .iter()
        .any(|c| c.name == "remainder gamma containment" && c.verified));
    // A moved trim is not bound to the model.
    let mut moved = file.clone();
    moved.trim[0] += 1e-3;
    assert!(!verify_exact(&moved, &sin_decay()).unwrap().verified);
}

/// With the Taylor polynomial of degree 1 (`xdot = -x`) on `|x| <= 4`, ignoring the
/// remainder claims the whole box, `x^2 <= 16`, which is false (`x0 = 3.5` goes to `2 pi`).
/// The check with the true remainder refuses that level, and the certificate with it stays
/// below `pi^2`.
#[test]
fn a_remainder_scaled_down_gives_a_false_claim_that_the_true_remainder_refuses() {
    let mut m = sin_decay();
    m.validity = vec![Interval { lo: -4.0, hi: 4.0 }];
    m.expansion.order = 1;
    m.expansion.remainder_scale = 0.0;
    let (_, wrong) = certify(&m);
    let wrong = wrong.expect("certified without a remainder");
    assert!(wrong.beta_model > 12.25, "beta {}", wrong.beta_model);
    // The claim is false: x0 = 3.5 (x0^2 = 12.25 < beta) does not return to 0.
    let field = roaguard_models::nonpoly::ShiftedField {
        field: m.field.clone(),
        trim: vec![0.0],
    };
    let mut so = SimOptions::new(1);
    so.t_end = 30.0;
    let end = simulate(&field, &[3.5], &so).x[0];
    assert!((end - 2.0 * PI).abs() < 1e-3, "ends at {end}");
    // The true remainder refuses the wrong certificate's level for its V.
    m.expansion.remainder_scale = 1.0;
    let true_exp = m.expand_on(&wrong.region_box).unwrap();
    let rho_z: Vec<_> = true_exp.remainder.iter().map(|r| r.rho.clone()).collect();
    let rho = remainder_in(&wrong.problem, &rho_z);
    let opt = RoaOptions::default();
    let refused = remainder_gamma_feasible(
        &wrong.problem,
        &wrong.v,
        &rho,
        wrong.gamma.gamma,
        &opt,
        &mut StepStats::default(),
    );
    assert!(refused.is_none());
    // verify, which recomputes the remainder from the model, refuses the file too.
    let file = exact_certificate_file(&wrong, &RoaOptions::default()).unwrap();
    let report = verify_exact(&file, &m).unwrap();
    assert!(report.fingerprint_matches, "{:?}", report.binding);
    assert!(!report.verified);
    let gamma = report
        .conditions
        .iter()
        .find(|c| c.name == "remainder gamma containment")
        .unwrap();
    assert!(!gamma.verified);
    // And the certificate with the true remainder is sound.
    let (_, right) = certify(&m);
    let right = right.expect("certified with the remainder");
    assert!(right.beta_model <= PI * PI, "beta {}", right.beta_model);
}
