//! End-to-end certification of small problems: the GTM short period at degrees 2 and 4,
//! certificate file round trip, margins, and the certified claims checked by sampling and
//! simulation.

use roaguard_certifier::certificate::{
    build_certificate, certificate_v, read_certificate, write_certificate,
};
use roaguard_certifier::roa::{certify, steps, vstep, Problem, RoaOptions};
use roaguard_models::sim::{simulate, Outcome, PolyField, SimOptions};

/// The GTM short-period model with shape N1, and its problem.
fn short_period_n1() -> (roaguard_models::PolyModel, Problem) {
    let model = roaguard_models::builtin("gtm-sp-cubic").unwrap();
    let prob = Problem::new(&model, &model.shape("N1").unwrap().matrix).unwrap();
    (model, prob)
}

fn run(
    degrees: Vec<u32>,
    max_iterations: usize,
) -> (
    roaguard_models::PolyModel,
    Problem,
    roaguard_certifier::roa::RoaResult,
) {
    let (model, prob) = short_period_n1();
    let opt = RoaOptions {
        degrees,
        max_iterations,
        ..RoaOptions::default()
    };
    let r = certify(&prob, &opt, |_, _| {});
    (model, prob, r)
}

/// Deterministic pseudo-random numbers in [0, 1).
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn quadratic_and_quartic_certificates() {
    let (model, _, r2) = run(vec![2], 15);
    let b2 = r2.best.as_ref().expect("degree 2 certified");
    assert!(b2.positivity.passes() && b2.gamma.margin.passes() && b2.beta.margin.passes());
    // Sound: below the Monte Carlo ceiling 1.77; and useful: far above beta_LIN.
    assert!(b2.beta_model() < 1.77, "beta_2 = {}", b2.beta_model());
    assert!(b2.beta_model() > 1.3, "beta_2 = {}", b2.beta_model());
    assert!(r2.beta_lin.unwrap() < 0.1);

    let (_, _, r4) = run(vec![2, 4], 15);
    let b4 = r4.best.as_ref().expect("degree 4 certified");
    assert_eq!(b4.degree, 4);
    assert!(
        b4.beta_model() > b2.beta_model(),
        "quartic {} should beat quadratic {}",
        b4.beta_model(),
        b2.beta_model()
    );
    assert!(
        b4.beta_model() < 1.77,
        "beta_4 = {} above the Monte Carlo ceiling",
        b4.beta_model()
    );

    // The certificate file round-trips and carries the checked margins.
    let cert = build_certificate(&model, b4).unwrap();
    let dir = std::env::temp_dir().join(format!("roaguard-test-{}", std::process::id()));
    let path = dir.join("sp.cert");
    write_certificate(&path, &cert).unwrap();
    let back = read_certificate(&path).unwrap();
    assert_eq!(back, cert);
    assert!(back.margin_gamma.passes());
    let v = certificate_v(&back);
    assert_eq!(v, b4.v);
    // Every certificate the certifier writes passes the exact verifier.
    for b in [b2, b4] {
        let c = build_certificate(&model, b).unwrap();
        let rep = roaguard_certifier::verify::verify(&c, &model).unwrap();
        assert!(rep.verified, "degree {} not verified: {rep:?}", b.degree);
    }

    // Claim 1: {x'Nx <= beta} inside {V <= gamma}, checked at random points.
    let n = 2;
    let mut seed = 7u64;
    let z_of = |x: &[f64]| -> Vec<f64> {
        (0..n)
            .map(|i| (0..n).map(|j| back.transform[i * n + j] * x[j]).sum())
            .collect()
    };
    let radii = [20f64.to_radians(), 50f64.to_radians()];
    for _ in 0..2000 {
        let th = lcg(&mut seed) * std::f64::consts::TAU;
        let s = lcg(&mut seed).sqrt() * back.beta.sqrt();
        let x = [s * radii[0] * th.cos(), s * radii[1] * th.sin()];
        assert!(
            v.eval(&z_of(&x)) <= back.gamma * (1.0 + 1e-9),
            "x = {x:?} in the ellipsoid but V > gamma"
        );
    }
    // Claim 2: trajectories from the boundary of the certified ellipsoid converge.
    let field = PolyField::new(&model.f);
    let mut opt = SimOptions::new(2);
    opt.t_end = 20.0;
    opt.converge_radius = vec![1e-4; 2];
    for k in 0..36 {
        let th = k as f64 * std::f64::consts::TAU / 36.0;
        let s = back.beta.sqrt() * 0.999;
        let x = [s * radii[0] * th.cos(), s * radii[1] * th.sin()];
        assert_eq!(
            simulate(&field, &x, &opt).outcome,
            Outcome::Converged,
            "from {x:?}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn infeasible_levels_are_not_certified() {
    let (_, prob, r) = run(vec![2], 5);
    let b = r.best.unwrap();
    let opt = RoaOptions::default();
    let mut st = steps::StepStats::default();
    // Far above the certified gamma the containment cannot hold.
    assert!(steps::gamma_feasible(&prob, 2, &b.v, 5.0 * b.gamma.gamma, &opt, &mut st).is_none());
    // A beta above the Monte Carlo ceiling cannot be certified for any V.
    assert!(steps::beta_feasible(
        &prob,
        2,
        &b.v,
        &prob.shape_poly(),
        b.gamma.gamma,
        1.9,
        &opt,
        &mut st
    )
    .is_none());
    // The certified levels themselves do pass when re-solved.
    assert!(steps::gamma_feasible(&prob, 2, &b.v, b.gamma.gamma, &opt, &mut st).is_some());
}

#[test]
fn non_equilibrium_origin_is_rejected() {
    let mut model = roaguard_models::builtin("toy-2d").unwrap();
    model.f[0] = model.f[0].add_const(1e-3);
    let e = Problem::new(&model, &model.shapes[0].matrix).unwrap_err();
    assert!(e.to_string().contains("not an exact equilibrium"), "{e}");
}

/// The union method (002) on the short period: two rounds of 002 Table 1 from a quartic
/// first round. Every shape's certified sublevel set of the last round lies in the final,
/// re-certified `{V <= gamma}` (sampled), and the final V passes every post-solve check.
#[test]
fn union_rounds_keep_every_shape_inside_the_certified_set() {
    use roaguard_certifier::roa::union::{rounds_002, union_rounds};
    let (model, _, r) = run(vec![2, 4], 10);
    let first = r.best.unwrap();
    let opt = RoaOptions {
        max_iterations: 6,
        ..RoaOptions::default()
    };
    let rounds = rounds_002(&model).unwrap();
    let (best, records) = union_rounds(&first, &rounds, &opt, |_| {}).unwrap();
    assert!(best.positivity.passes() && best.gamma.margin.passes() && best.beta.margin.passes());
    assert_eq!(records.len(), 2);
    let prob = &best.problem;
    let last = records.last().unwrap();
    assert!(last.shapes.len() >= 2 && last.iterations >= 1);
    let mut seed = 9u64;
    let mut tested = 0;
    for (sf, beta) in last.shapes.iter().zip(&last.betas) {
        if *beta <= 0.0 {
            continue;
        }
        // Points of {p <= beta}: centre + random direction scaled into the ellipse.
        let p = sf.in_z(prob);
        for _ in 0..200 {
            let x = [
                sf.center[0] + (lcg(&mut seed) - 0.5) * 0.6,
                sf.center[1] + (lcg(&mut seed) - 0.5) * 1.6,
            ];
            let z: Vec<f64> = (0..2)
                .map(|i| (0..2).map(|j| prob.t[i * 2 + j] * x[j]).sum())
                .collect();
            if p.eval(&z) <= *beta {
                tested += 1;
                assert!(
                    best.v.eval(&z) <= best.gamma.gamma * (1.0 + 1e-9),
                    "point {x:?} of a shape lies outside the certified set"
                );
            }
        }
    }
    assert!(
        tested > 50,
        "only {tested} points sampled inside the shapes"
    );
}

/// At degree 2 the beta multiplier s1 is a constant c and the beta constraint's constant term
/// is `gamma - c beta`, so a V step that held gamma could not move beta past `gamma / c`
/// (the old beta). The V step frees gamma: one V step from the linear start must raise the
/// beta its held multipliers prove, by far more than the bisection tolerance, and every
/// condition of the new V must pass its check.
#[test]
fn degree_two_v_step_raises_beta() {
    let (_, _, r) = run(vec![2], 0);
    let start = r.best.as_ref().expect("linear start certified");
    let prob = &start.problem;
    let shape = prob.shape_poly();
    let contain = [vstep::Containment {
        p: &shape,
        s1: &start.beta.s1,
        scale: 1.0,
    }];
    let mut st = steps::StepStats::default();
    let opt = RoaOptions::default();
    // The V step from the start with a margin hint and a predicted reach.
    let step = |margin: Option<f64>, reach: Option<f64>, st: &mut steps::StepStats| {
        vstep::v_step(
            prob,
            2,
            &contain,
            &start.gamma,
            start.beta.beta,
            margin,
            reach,
            &opt,
            st,
        )
    };
    let vs = step(None, None, &mut st).expect("V step solved and checked");
    assert!(
        vs.beta > 1.05 * start.beta.beta,
        "V step beta {} from {}",
        vs.beta,
        start.beta.beta
    );
    assert!(vs.positivity.passes() && vs.gamma_margin.passes());
    assert!(vs.beta_margins.iter().all(|m| m.passes()));
    assert!(vs.margin > 0.0, "margin {}", vs.margin);
    let reach = vs
        .reach
        .expect("the two solves measure the frontier's reach");
    assert!(
        reach > 0.0 && vs.beta < start.beta.beta * (1.0 + reach),
        "reach {reach}, beta {} from {}",
        vs.beta,
        start.beta.beta
    );

    // With that reach predicted, one SDP at the target it places (the two solves' own,
    // since the reach is exact), the same step; a reach far beyond the frontier fails and
    // falls back to the two solves, with the same result.
    let solves = st.solves;
    let predicted = step(None, Some(reach), &mut st).expect("V step at the predicted target");
    assert_eq!(st.solves, solves + 1, "one SDP");
    assert_eq!(predicted.reach, None, "nothing measured");
    assert!(
        (predicted.beta - vs.beta).abs() <= 1e-9 * vs.beta,
        "{} {}",
        predicted.beta,
        vs.beta
    );
    assert!(predicted.positivity.passes() && predicted.gamma_margin.passes());
    let solves = st.solves;
    let beyond = step(None, Some(10.0 * reach), &mut st)
        .expect("two-solve V step after a predicted target beyond the frontier");
    assert!(st.solves >= solves + 3, "{} solves", st.solves - solves);
    assert!(
        (beyond.beta - vs.beta).abs() <= 1e-9 * vs.beta && beyond.reach == vs.reach,
        "{} {}",
        beyond.beta,
        vs.beta
    );

    // With a margin to keep, one SDP: the largest beta at half the margin the two-solve step
    // kept lies on the same frontier, beyond that step's beta (the frontier falls from the
    // previous beta to beta*).
    let solves = st.solves;
    let hint = 0.5 * vs.margin;
    let at = step(Some(hint), None, &mut st).expect("one-solve V step");
    assert_eq!(st.solves, solves + 1, "one SDP");
    assert_eq!(at.margin, hint);
    assert!(
        at.beta > vs.beta,
        "beta {} at margin {hint}, {} at {}",
        at.beta,
        vs.beta,
        vs.margin
    );
    assert!(at.positivity.passes() && at.gamma_margin.passes());
    assert!(at.beta_margins.iter().all(|m| m.passes()));

    // A margin no V can keep (every Gram matrix >= 1e6 I, with gamma capped at 100 times
    // the old one): that solve fails and the step falls back to the two solves, with the
    // same result as without a hint.
    let solves = st.solves;
    let back = step(Some(1e6), None, &mut st).expect("two-solve V step after a failed one");
    assert!(st.solves >= solves + 3, "{} solves", st.solves - solves);
    assert!(
        (back.beta - vs.beta).abs() <= 1e-9 * vs.beta,
        "{} {}",
        back.beta,
        vs.beta
    );
}

/// `--degree-seed fit`: on the Van der Pol field (top-degree part `(0, x1^2 x2)`) with the
/// multiplier top `z'z`, the fitted quartic form is compatible (kappa <= 0; `(z'z)^2` already
/// is, with equality at `x1 = x2`), and its conditions hold at sampled points. With a
/// multiplier whose degree is not `deg f - 1` there is no tie, and no form.
#[test]
fn fitted_top_degree_seed_meets_its_conditions() {
    let model = roaguard_models::builtin("toy-2d").unwrap();
    let prob = Problem::new(&model, &model.shapes[0].matrix).unwrap();
    let opt = RoaOptions::default();
    let mut st = steps::StepStats::default();
    let s2 = prob.norm_squared(1.0);
    let (q, kappa) = steps::top_degree_seed(&prob, 4, &s2, &opt, &mut st).unwrap();
    assert!(kappa <= 1e-7, "kappa {kappa}");
    assert!(q.terms().all(|(m, _)| m.degree() == 4), "{q:?}");
    let f_top: Vec<_> = prob
        .f
        .iter()
        .map(|fi| fi.filter(|m, _| m.degree() == 3))
        .collect();
    let top = &(&q * &s2) - &q.lie_derivative(&f_top);
    let mut seed = 7u64;
    for _ in 0..200 {
        let z = [2.0 * lcg(&mut seed) - 1.0, 2.0 * lcg(&mut seed) - 1.0];
        let r2 = z[0] * z[0] + z[1] * z[1];
        assert!(
            q.eval(&z) >= r2 * r2 * (1.0 - 1e-6),
            "q below |z|^4 at {z:?}"
        );
        assert!(
            q.eval(&z) <= 100.0 * r2 * r2 * (1.0 + 1e-6),
            "q above 100 |z|^4 at {z:?}"
        );
        let lhs = top.eval(&z) + kappa * r2 * r2 * r2;
        assert!(
            lhs >= -1e-7 * r2 * r2 * r2,
            "top-degree condition fails at {z:?}: {lhs}"
        );
    }
    let s2_quartic = s2.pow(2);
    assert!(steps::top_degree_seed(&prob, 4, &s2_quartic, &opt, &mut st).is_none());
}

#[test]
fn csdp_and_clarabel_certify_the_same_quartic() {
    // The same iteration with each solver: both results pass the exact verifier and land
    // within 2% of each other (they differ only in where each solver's interior point
    // leaves the multipliers).
    use roaguard_certifier::sos::{Backend, SolverSettings};
    assert!(
        roaguard_certifier::sos::csdp::available(),
        "the csdp program is not installed (Debian package coinor-csdp; see the README)"
    );
    let (model, prob) = short_period_n1();
    let beta = |backend: Backend| {
        let opt = RoaOptions {
            degrees: vec![2, 4],
            max_iterations: 15,
            solver: SolverSettings {
                backend,
                ..SolverSettings::default()
            },
            ..RoaOptions::default()
        };
        let r = certify(&prob, &opt, |_, _| {});
        let b = r.best.expect("certified");
        assert_eq!(b.degree, 4, "{backend:?}");
        let c = build_certificate(&model, &b).unwrap();
        let rep = roaguard_certifier::verify::verify(&c, &model).unwrap();
        assert!(rep.verified, "{backend:?} not verified: {rep:?}");
        b.beta_model()
    };
    let (bc, bk) = (beta(Backend::Csdp), beta(Backend::Clarabel));
    assert!(
        bc < 1.77 && bk < 1.77,
        "above the Monte Carlo ceiling: {bc} {bk}"
    );
    assert!(
        (bc - bk).abs() < 0.02 * bk,
        "csdp {bc} against clarabel {bk}"
    );
}

#[test]
fn joint_steps_certify_and_start_from_a_feasible_point() {
    use roaguard_certifier::roa::JointStep;
    let (model, prob) = short_period_n1();
    let run = |joint_step: JointStep| {
        let opt = RoaOptions {
            degrees: vec![2, 4],
            max_iterations: 15,
            joint_step,
            ..RoaOptions::default()
        };
        (
            certify(&prob, &opt, |_, _| {}).best.expect("certified"),
            opt,
        )
    };
    let (alternation, _) = run(JointStep::Off);
    let (joint, opt) = run(JointStep::Always);
    assert_eq!(joint.degree, 4);
    let c = build_certificate(&model, &joint).unwrap();
    let rep = roaguard_certifier::verify::verify(&c, &model).unwrap();
    assert!(rep.verified, "joint-step result not verified: {rep:?}");
    assert!(joint.beta_model() < 1.77, "above the Monte Carlo ceiling");
    assert!(
        joint.beta_model() > 0.97 * alternation.beta_model(),
        "joint {} against alternation {}",
        joint.beta_model(),
        alternation.beta_model()
    );
    // The current point (V, s2 unchanged) is feasible for the linearised program, so its
    // beta is at least the current one.
    let shape = joint.problem.shape_poly();
    let contain = [vstep::Containment {
        p: &shape,
        s1: &joint.beta.s1,
        scale: 1.0,
    }];
    let mut st = steps::StepStats::default();
    let (_, b_lin) = vstep::joint_candidate(
        &joint.problem,
        4,
        &joint.v,
        &contain,
        &joint.gamma,
        0.25,
        &opt,
        &mut st,
    )
    .expect("the linearised program solves");
    assert!(
        b_lin >= joint.beta.beta * (1.0 - 1e-4),
        "linearised beta {b_lin} below the current {}",
        joint.beta.beta
    );
}

/// A degree stops when beta has converged, and says so; an iteration limit that cuts a
/// degree short while beta still grows is reported as such (the command line then prints
/// the command that goes on).
#[test]
fn each_degree_says_why_it_stopped() {
    use roaguard_certifier::roa::StopReason;
    let tol = RoaOptions::default().stall_rel_tol;
    let (_, _, r) = run(vec![2], 3);
    let s = r.stops[0];
    assert_eq!((s.degree, s.reason), (2, StopReason::IterationLimit));
    assert!(s.growth.unwrap() > 0.1 && s.cut_short(tol), "{s:?}");
    let (_, _, r) = run(vec![2], RoaOptions::default().max_iterations);
    let s = r.stops[0];
    assert_eq!(s.reason, StopReason::Converged, "{s:?}");
    assert!(s.growth.unwrap() < tol && !s.cut_short(tol), "{s:?}");
    assert!((s.beta - r.best.unwrap().beta_model()).abs() < 1e-12);
}

/// A progress callback that returns `Break` stops the run after that iteration: the best
/// certificate so far is the result, later degrees are not run, and the stop says why.
#[test]
fn a_break_from_progress_stops_the_run_with_the_best_so_far() {
    use roaguard_certifier::roa::StopReason;
    use std::ops::ControlFlow;
    let (_, prob) = short_period_n1();
    let opt = RoaOptions {
        degrees: vec![2, 4],
        ..RoaOptions::default()
    };
    let mut seen = 0;
    let r = certify(&prob, &opt, |rec, _| {
        seen += 1;
        if rec.degree == 2 && rec.iteration == 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    let last = r.history.last().unwrap();
    assert_eq!((last.degree, last.iteration), (2, 2));
    assert_eq!(r.history.len(), seen);
    assert_eq!(r.stops.len(), 1);
    assert_eq!(r.stops[0].reason, StopReason::Interrupted);
    let best = r.best.expect("a certificate after two iterations");
    assert_eq!(best.degree, 2);
    assert!(best.passes_checks());
}

/// Options given by name (the Python interface, JSON): the defaults with the overrides,
/// `degree` as `--degree`, enum values as on the command line; an unknown or ill-typed
/// option is an error that names it.
#[test]
fn options_by_name_are_the_one_options_type() {
    use roaguard_certifier::roa::{DegreeSeed, LevelSearch};
    let map = |v: serde_json::Value| v.as_object().unwrap().clone();
    let o = RoaOptions::from_overrides(&map(serde_json::json!({
        "degree": 6, "level_search": "bisection", "degree_seed": "power:0.5",
        "solver": {"max_iter": 60}
    })))
    .unwrap();
    assert_eq!(o.degrees, vec![2, 4, 6]);
    assert_eq!(o.level_search, LevelSearch::Bisection);
    assert_eq!(o.degree_seed, DegreeSeed::Power(0.5));
    assert_eq!(o.solver.max_iter, 60);
    assert_eq!(
        RoaOptions::from_overrides(&map(serde_json::json!({}))).unwrap(),
        RoaOptions::default()
    );
    let err = |v| RoaOptions::from_overrides(&map(v)).unwrap_err().to_string();
    assert!(err(serde_json::json!({"max_iter": 3})).contains("unknown option 'max_iter'"));
    assert!(err(serde_json::json!({"max_iter": 3})).contains("max_iterations"));
    assert!(
        err(serde_json::json!({"solver": {"tol": 1.0}})).contains("unknown solver option 'tol'")
    );
    assert!(err(serde_json::json!({"level_search": "up"})).contains("option 'level_search'"));
    assert!(err(serde_json::json!({"degree": 5})).contains("--degree"));
    assert!(err(serde_json::json!({"bisect_rel_tol": 2.0})).contains("bisect"));
}

/// In model coordinates that are already the scaled ones (vdp-chain-1: T = I), the two
/// linearisation candidates are the same V: its first certificate is searched once.
#[test]
fn the_same_first_candidate_is_searched_once() {
    let model = roaguard_models::builtin("vdp-chain-1").unwrap();
    let prob = Problem::new(&model, &model.default_shape().matrix).unwrap();
    let opt = RoaOptions {
        degrees: vec![2],
        max_iterations: 1,
        ..RoaOptions::default()
    };
    let r = certify(&prob, &opt, |_, _| {});
    let firsts = r.history.iter().filter(|h| h.iteration == 0).count();
    assert_eq!(firsts, 1, "{:?}", r.history);
    assert!(r.best.is_some());
}

/// With the minimal s2 first (here at every block size), the quartic runs twice: with the
/// minimal s2, then with the extra degree from the V that stretch reached, even where it
/// stayed below the quadratic's beta (on the short period it does); the stretch with the
/// extra degree starts at least as high, and the result passes its checks.
#[test]
fn the_minimal_s2_stretch_hands_its_v_to_the_extra_degree() {
    let (_, prob) = short_period_n1();
    let opt = RoaOptions {
        degrees: vec![2, 4],
        max_iterations: 8,
        minimal_s2_first: Some(0),
        ..RoaOptions::default()
    };
    let r = certify(&prob, &opt, |_, _| {});
    let stretches: Vec<(u32, bool)> = r.stops.iter().map(|s| (s.degree, s.minimal_s2)).collect();
    assert_eq!(stretches, vec![(2, false), (4, true), (4, false)]);
    let quartic = |minimal: bool| -> Vec<f64> {
        r.history
            .iter()
            .filter(|h| h.degree == 4 && h.minimal_s2 == minimal)
            .map(|h| h.beta)
            .collect()
    };
    let (first, second) = (quartic(true), quartic(false));
    let reached = first.iter().copied().fold(0.0, f64::max);
    assert!(!first.is_empty() && !second.is_empty(), "{:?}", r.history);
    assert!(
        second[0] >= 0.99 * reached,
        "the extra degree's first iteration {} against the minimal s2's {reached}",
        second[0]
    );
    assert!(r.best.expect("certified").passes_checks());
    // Off: one stretch per degree, the quartic seeded from the quadratic's V. Had the
    // stretch with the extra degree been seeded from the quadratic too (the best V so far),
    // it would have repeated this run's quartic exactly.
    let off = certify(
        &prob,
        &RoaOptions {
            minimal_s2_first: None,
            ..opt.clone()
        },
        |_, _| {},
    );
    assert!(off.stops.iter().all(|s| !s.minimal_s2));
    assert_eq!(off.stops.len(), 2);
    let off_quartic: Vec<f64> = off
        .history
        .iter()
        .filter(|h| h.degree == 4)
        .map(|h| h.beta)
        .collect();
    assert!(
        (second[0] - off_quartic[0]).abs() > 1e-6 * off_quartic[0],
        "the extra degree's stretch started from the quadratic's V: {second:?}"
    );
}

/// `DegreeSeed::Lift`'s V: from a converged quartic certificate of the short period, a sextic
/// V for the quartic's s2 held and a fresh s1, which certifies (with fresh multipliers of
/// the sextic's degree) the quartic's gamma and beta backed off by 1%.
#[test]
fn a_lifted_v_certifies_the_lower_degrees_levels() {
    let (_, prob) = short_period_n1();
    let opt = RoaOptions {
        degrees: vec![2, 4],
        max_iterations: 6,
        ..RoaOptions::default()
    };
    let lower = certify(&prob, &opt, |_, _| {})
        .best
        .expect("a quartic certificate");
    assert_eq!(lower.degree, 4);
    let prob = &lower.problem;
    let mut st = steps::StepStats::default();
    let v = vstep::lifted_v(prob, 6, &lower.gamma, lower.beta.beta, &opt, &mut st)
        .expect("the lifted program has a positive margin");
    assert_eq!(v.degree(), 6, "{v:?}");
    let (gamma, beta) = (0.99 * lower.gamma.gamma, 0.99 * lower.beta.beta);
    let gc = steps::gamma_feasible(prob, 6, &v, gamma, &opt, &mut st);
    assert!(gc.is_some_and(|g| g.margin.passes()), "gamma {gamma}");
    let bc = steps::beta_feasible(prob, 6, &v, &prob.shape_poly(), gamma, beta, &opt, &mut st);
    assert!(bc.is_some_and(|b| b.margin.passes()), "beta {beta}");
    assert!(steps::positivity(prob, &v, &opt, &mut st).is_some());
}
