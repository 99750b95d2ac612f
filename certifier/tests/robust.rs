//! Robust (common-V) certification over an uncertain-parameter box (seed 001 Prog 2 with a
//! parameter-independent V), on a model whose robust region is known exactly.

use roaguard_certifier::roa::{certify, Problem, RoaOptions};
use roaguard_models::parametric::toy_cubic;

/// Options for a quadratic V and at most `iterations` V-s iterations.
fn quadratic(iterations: usize) -> RoaOptions {
    RoaOptions {
        degrees: vec![2],
        max_iterations: iterations,
        ..RoaOptions::default()
    }
}

#[test]
fn common_v_reaches_the_exact_robust_region_and_no_further() {
    // x' = -x + theta x^3, theta in [0.5, 1.5]: the region certified for every theta is
    // x^2 < 1/1.5 (the worst case theta = 1.5); at the nominal theta = 1 it is x^2 < 1.
    let model = toy_cubic();
    let opt = quadratic(5);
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
        v_param_degree: 1,
        ..quadratic(5)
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

#[test]
fn rcam_cg_robust_region_converges_at_both_ends_of_the_cg_interval() {
    use roaguard_models::rcam::{XCG_HI, XCG_LO};
    use roaguard_models::sim::{simulate, Outcome, PolyField, SimOptions};
    // 001 Sec III.B on our RCAM model: one V for X_cg in [0.15, 0.31] cbar, spherical shape.
    let model = roaguard_models::rcam::short_period_xcg();
    let shape = model.nominal.shape("sphere").unwrap().matrix.clone();
    let opt = quadratic(3);
    let prob = Problem::parametric(&model, &shape).unwrap();
    let best = certify(&prob, &opt, |_, _| {})
        .best
        .expect("robust RCAM certificate");
    assert!(best.passes_checks());
    let radius = best.beta_model().sqrt();
    assert!(radius > 0.1, "radius {radius}");
    // Claim: from the certified sphere (deviation from the trim at that X_cg), the
    // polynomial closed loop converges, at both ends of the interval.
    let n = model.dim();
    for xcg in [XCG_LO, XCG_HI] {
        let fixed = model.at(&[xcg]);
        let field = PolyField::new(&fixed.f);
        let mut so = SimOptions::new(n);
        so.t_end = 60.0;
        so.converge_radius = vec![1e-3; n];
        for k in 0..2 * n {
            let mut x = vec![0.0; n];
            x[k / 2] = if k % 2 == 0 {
                0.999 * radius
            } else {
                -0.999 * radius
            };
            // and a diagonal direction
            let d: Vec<f64> = (0..n)
                .map(|i| if (i + k) % 2 == 0 { 1.0 } else { -1.0 } * 0.999 * radius / (n as f64).sqrt())
                .collect();
            for x0 in [x, d] {
                assert_eq!(
                    simulate(&field, &x0, &so).outcome,
                    Outcome::Converged,
                    "xcg {xcg}, from {x0:?}"
                );
            }
        }
    }
}

#[test]
fn side_constraint_keeps_the_region_where_the_denominator_is_positive() {
    // 001 Prog 3's device: x' = -x/(x + 2) is multiplied through by x + 2, and the region
    // must stay where x + 2 >= 0.05. The multiplied field x' = -x alone is globally stable;
    // the side constraint is what limits the ball, exactly to x^2 <= 1.95^2.
    let model = roaguard_models::builtin("toy-1d-rational").unwrap();
    let opt = quadratic(5);
    let best = certify(&Problem::new(&model, &[1.0]).unwrap(), &opt, |_, _| {})
        .best
        .expect("certificate");
    assert!(best.passes_checks());
    assert_eq!(best.gamma.side.len(), 1);
    let beta = best.beta_model();
    assert!(
        (3.7..=1.95 * 1.95).contains(&beta),
        "beta {beta}, exact 3.8025"
    );
    let mut free = model.clone();
    free.side.clear();
    let unconstrained = certify(&Problem::new(&free, &[1.0]).unwrap(), &opt, |_, _| {})
        .best
        .expect("certificate")
        .beta_model();
    assert!(unconstrained > 10.0, "{unconstrained}");
}

#[test]
fn inside_box_keeps_the_invariant_set_in_the_validity_box() {
    // `certify --inside-box`: the validity box as side constraints. Then every point of
    // {V <= gamma} lies in the box. V is quadratic, so the set's boundary along a direction d
    // is at r = sqrt(gamma / V(T d)); we check boundary points in 20,000 directions.
    let mut model = roaguard_models::builtin("rcam-sp").unwrap();
    let n = model.dim();
    model.side = model.box_side_constraints();
    assert_eq!(model.side.len(), n);
    let shape = model.shape("sphere").unwrap().matrix.clone();
    let opt = quadratic(3);
    let best = certify(&Problem::new(&model, &shape).unwrap(), &opt, |_, _| {})
        .best
        .expect("certificate");
    assert!(best.passes_checks());
    assert_eq!(best.gamma.side.len(), n);
    assert_eq!(best.v.degree(), 2);
    let b = model.validity.clone().unwrap();
    let t = &best.problem.t;
    let to_z = |x: &[f64]| -> Vec<f64> {
        (0..n)
            .map(|i| (0..n).map(|j| t[i * n + j] * x[j]).sum())
            .collect()
    };
    let mut state = 7u64;
    let mut widest = vec![0.0f64; n];
    for _ in 0..20_000 {
        let d: Vec<f64> = (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                2.0 * ((state >> 11) as f64 / (1u64 << 53) as f64) - 1.0
            })
            .collect();
        let r = (best.gamma.gamma / best.v.eval(&to_z(&d))).sqrt();
        for i in 0..n {
            let xi = model.states[i].trim + r * d[i];
            widest[i] = widest[i].max((r * d[i]).abs());
            assert!(
                (b[i].lo..=b[i].hi).contains(&xi),
                "{} = {xi} on the certified set's boundary, outside the box",
                model.states[i].name
            );
        }
    }
    assert!(widest.iter().all(|w| *w > 0.0));
    // Without the box the same iteration certifies a far larger ball (beyond the box).
    let free = roaguard_models::builtin("rcam-sp").unwrap();
    let big = certify(&Problem::new(&free, &shape).unwrap(), &opt, |_, _| {})
        .best
        .unwrap()
        .beta_model();
    assert!(
        big > 10.0 * best.beta_model(),
        "{big} vs {}",
        best.beta_model()
    );
}
