//! Robust (common-V) certification over an uncertain-parameter box (seed 001 Prog 2 with a
//! parameter-independent V), on a model whose robust region is known exactly.

use roaguard_certifier::roa::{certify, Problem, RoaOptions};
use roaguard_models::parametric::toy_cubic;

#[test]
fn common_v_reaches_the_exact_robust_region_and_no_further() {
    // x' = -x + theta x^3, theta in [0.5, 1.5]: the region certified for every theta is
    // x^2 < 1/1.5 (the worst case theta = 1.5); at the nominal theta = 1 it is x^2 < 1.
    let model = toy_cubic();
    let opt = RoaOptions {
        degrees: vec![2],
        max_iterations: 5,
        ..RoaOptions::default()
    };
    let robust = Problem::parametric(&model, &[1.0]).unwrap();
    assert_eq!((robust.n, robust.n_params), (1, 1));
    let r = certify(&robust, &opt, |_, _| {});
    let best = r.best.expect("robust certificate");
    assert!(best.passes_checks());
    let beta = best.beta_model();
    assert!(
        (0.64..=2.0 / 3.0).contains(&beta),
        "robust beta {beta}, exact 2/3"
    );
    // The nominal model alone certifies more: the box constraint is doing the work.
    let nominal = Problem::new(&model.at(&[1.0]), &[1.0]).unwrap();
    let rn = certify(&nominal, &opt, |_, _| {});
    let bn = rn.best.expect("nominal certificate").beta_model();
    assert!((0.96..=1.0).contains(&bn), "nominal beta {bn}, exact 1");
}

#[test]
fn parameter_dependent_v_is_sound_on_the_exact_model() {
    // With V(x, theta) the region may move with theta, but the ball certified for every
    // theta still cannot exceed the worst case x^2 < 2/3.
    let model = toy_cubic();
    let opt = RoaOptions {
        degrees: vec![2],
        max_iterations: 5,
        v_param_degree: 1,
        ..RoaOptions::default()
    };
    let prob = Problem::parametric(&model, &[1.0]).unwrap();
    let r = certify(&prob, &opt, |_, _| {});
    let best = r.best.expect("parameter-dependent certificate");
    assert!(best.passes_checks());
    let beta = best.beta_model();
    assert!((0.64..=2.0 / 3.0).contains(&beta), "beta {beta}, exact 2/3");
    // V really depends on the parameter (variable 1).
    assert!(best.v.terms().any(|(m, _)| m.exp(1) > 0), "{:?}", best.v);
}
