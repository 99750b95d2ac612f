//! Host tests of the monitor with a real certificate of the GTM short period (certified in
//! the test): agreement with the certifier's own evaluation, invariance in closed loop at
//! 100 Hz, faults, and corrupted certificates.

use roaguard_certifier::certificate::{build_certificate, certificate_v, to_bytes};
use roaguard_certifier::roa::{certify, Problem, RoaOptions};
use roaguard_models::sim::{rk4_step, PolyField};
use roaguard_monitor::{LoadError, Monitor, Verdict};
use roaguard_shared::Certificate;
use std::sync::OnceLock;

struct Fixture {
    model: roaguard_models::PolyModel,
    cert: Certificate,
    bytes: Vec<u8>,
}

/// A certificate of the short period with shape N1, certified in the test.
fn certified(degrees: Vec<u32>, max_iterations: usize) -> Fixture {
    let model = roaguard_models::builtin("gtm-sp-cubic").unwrap();
    let prob = Problem::new(&model, &model.shape("N1").unwrap().matrix).unwrap();
    let opt = RoaOptions {
        degrees,
        max_iterations,
        ..RoaOptions::default()
    };
    let r = certify(&prob, &opt, |_, _| {});
    let cert = build_certificate(&model, r.best.as_ref().unwrap()).unwrap();
    let bytes = to_bytes(&cert);
    Fixture { model, cert, bytes }
}

/// The quartic certificate the tests share.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| certified(vec![2, 4], 10))
}

/// A deliberately early quadratic certificate (6 iterations, beta about 1.4 against the
/// true 1.766): its boundary leaves room to cross it and come back inside the validity box.
fn early_quadratic() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| certified(vec![2], 6))
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

fn v_exact(c: &Certificate, x: &[f64]) -> f64 {
    let n = c.dim();
    let z: Vec<f64> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| c.transform[i * n + j] * (x[j] - c.trim[j]))
                .sum()
        })
        .collect();
    certificate_v(c).eval(&z)
}

#[test]
fn verdicts_agree_with_the_certifier() {
    let f = fixture();
    let m = Monitor::load_for_model_unverified(&f.bytes, f.model.fingerprint()).unwrap();
    assert!(
        m.error_bound_f64() > 0.0 && m.error_bound_f64() < 1e-9 * m.gamma(),
        "E64 = {}",
        m.error_bound_f64()
    );
    assert!(
        m.error_bound_f32() < 1e-3 * m.gamma(),
        "E32 = {}",
        m.error_bound_f32()
    );
    let mut seed = 1u64;
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..20000 {
        let x = [
            f.cert.trim[0] + (lcg(&mut seed) - 0.5) * 1.6,
            f.cert.trim[1] + (lcg(&mut seed) - 0.5) * 3.0,
        ];
        let v = v_exact(&f.cert, &x);
        let in_box = (0..2).all(|i| x[i] >= f.cert.validity_lo[i] && x[i] <= f.cert.validity_hi[i]);
        let c = m.check(&x);
        match c.verdict {
            Verdict::Inside => {
                inside += 1;
                assert!(in_box && v <= f.cert.gamma, "Inside at {x:?} with V = {v}");
            }
            Verdict::Outside => {
                outside += 1;
                assert!(v > f.cert.gamma - 2.0 * m.error_bound_f64());
            }
            Verdict::OutOfValidity => assert!(!in_box),
            Verdict::Invalid => panic!("finite input reported invalid"),
        }
        // The f32 path is never more permissive than the f64 one.
        let c32 = m.check_f32(&[x[0] as f32, x[1] as f32]);
        if c32.verdict == Verdict::Inside {
            assert!(v_exact(&f.cert, &[x[0] as f32 as f64, x[1] as f32 as f64]) <= f.cert.gamma);
        }
    }
    assert!(
        inside > 1000 && outside > 1000,
        "inside {inside}, outside {outside}"
    );
}

#[test]
fn certified_set_is_invariant_in_closed_loop_at_100_hz() {
    let f = fixture();
    let m = Monitor::load_unverified(&f.bytes).unwrap();
    let field = PolyField::new(&f.model.f);
    let mut seed = 9u64;
    let mut runs = 0;
    while runs < 40 {
        // Rejection-sample an upset inside {V <= 0.98 gamma}.
        let dx = [(lcg(&mut seed) - 0.5) * 1.2, (lcg(&mut seed) - 0.5) * 3.0];
        let x = [f.cert.trim[0] + dx[0], f.cert.trim[1] + dx[1]];
        if m.check(&x).verdict != Verdict::Inside || v_exact(&f.cert, &x) > 0.98 * f.cert.gamma {
            continue;
        }
        runs += 1;
        let mut s = dx;
        for frame in 0..1500 {
            let phys = [s[0] + f.cert.trim[0], s[1] + f.cert.trim[1]];
            let c = m.check(&phys);
            assert_ne!(
                c.verdict,
                Verdict::Outside,
                "left the certified set at frame {frame} from {dx:?}"
            );
            rk4_step(&field, &mut s, 0.01);
        }
        assert!(
            s[0].abs() < 1e-3 && s[1].abs() < 1e-3,
            "did not converge from {dx:?}: {s:?}"
        );
    }
}

#[test]
fn faults_are_never_inside() {
    let f = fixture();
    let m = Monitor::load_unverified(&f.bytes).unwrap();
    let t = [f.cert.trim[0], f.cert.trim[1]];
    assert_eq!(m.check(&t).verdict, Verdict::Inside);
    assert_eq!(m.check(&[f64::NAN, t[1]]).verdict, Verdict::Invalid);
    assert_eq!(m.check(&[t[0], f64::INFINITY]).verdict, Verdict::Invalid);
    assert_eq!(m.check(&[t[0]]).verdict, Verdict::Invalid);
    assert_eq!(m.check(&[t[0], t[1], 0.0]).verdict, Verdict::Invalid);
    assert_eq!(m.check_f32(&[f32::NAN, 0.0]).verdict, Verdict::Invalid);
    assert_eq!(
        m.check(&[f.cert.validity_hi[0] + 1e-3, t[1]]).verdict,
        Verdict::OutOfValidity
    );
    // Finite states far outside the box, where x - trim or V overflow, are out of validity
    // (a state), not invalid (a fault that latches the guard).
    for x in [
        [1e308, -1e308],
        [f64::MAX, f64::MIN],
        [-f64::MAX, 0.0],
        [t[0], 1e200],
    ] {
        assert_eq!(m.check(&x).verdict, Verdict::OutOfValidity, "{x:?}");
    }
    for x in [[f32::MAX, f32::MIN], [3e38, 0.0]] {
        assert_eq!(m.check_f32(&x).verdict, Verdict::OutOfValidity, "{x:?}");
    }
    assert!(m.check(&[f64::NAN, t[1]]).v_ratio.is_nan());
}

#[test]
fn corrupted_or_foreign_certificates_are_rejected() {
    let f = fixture();
    for i in 0..f.bytes.len() {
        for bit in 0..8 {
            let mut b = f.bytes.clone();
            b[i] ^= 1 << bit;
            assert!(
                Monitor::load_unverified(&b).is_err(),
                "bit {bit} of byte {i} flipped and still loaded"
            );
        }
    }
    for len in 0..f.bytes.len() {
        assert!(Monitor::load_unverified(&f.bytes[..len]).is_err());
    }
    let other = roaguard_models::builtin("gtm-sp-linear").unwrap();
    assert!(matches!(
        Monitor::load_for_model_unverified(&f.bytes, other.fingerprint()),
        Err(LoadError::Certificate(
            roaguard_shared::CertError::ModelMismatch
        ))
    ));
}

/// Scenario 2: upsets outside the Monte Carlo divergence bound. Every divergent state is
/// outside the certified (invariant, convergent) set, so the monitor must say so from the
/// first frame, and at every frame where V > gamma.
#[test]
fn divergent_upsets_are_flagged_from_the_first_frame() {
    use roaguard_certifier::bound::{monte_carlo_bound, BoundOptions};
    use roaguard_models::sim::{simulate, Outcome, SimOptions};
    let f = fixture();
    let m = Monitor::load_unverified(&f.bytes).unwrap();
    let n1 = f.model.shape("N1").unwrap().matrix.clone();
    let mc = monte_carlo_bound(
        &f.model,
        &n1,
        &BoundOptions {
            sims: 2000,
            ..BoundOptions::default()
        },
        |_, _| {},
    )
    .unwrap();
    let beta_mc = mc.beta_mc.unwrap();
    // Divergent upsets: the Monte Carlo point and others on the ellipse 1.3 beta_MC.
    let field = PolyField::new(&f.model.f);
    let mut upsets = vec![mc.x_div_deviation.clone().unwrap()];
    let mut opt = SimOptions::new(2);
    opt.t_end = 20.0;
    for k in 0..72 {
        let th = k as f64 * std::f64::consts::TAU / 72.0;
        let (a, b) = (th.cos(), th.sin());
        let p1 = a * a * n1[0] + 2.0 * a * b * n1[1] + b * b * n1[3];
        let r = (1.3 * beta_mc / p1).sqrt();
        let x0 = vec![r * a, r * b];
        if matches!(
            simulate(&field, &x0, &opt).outcome,
            Outcome::Diverged | Outcome::Blowup
        ) {
            upsets.push(x0);
        }
    }
    assert!(upsets.len() > 5, "only {} divergent upsets", upsets.len());
    for dx in &upsets {
        let mut s = [dx[0], dx[1]];
        for frame in 0..300 {
            let phys = [s[0] + f.cert.trim[0], s[1] + f.cert.trim[1]];
            if s.iter().any(|v| !v.is_finite() || v.abs() > 50.0) {
                break;
            }
            let c = m.check(&phys);
            assert_ne!(
                c.verdict,
                Verdict::Inside,
                "divergent upset {dx:?} reported inside at frame {frame}"
            );
            if v_exact(&f.cert, &phys) > f.cert.gamma + m.error_bound_f64() {
                assert!(matches!(
                    c.verdict,
                    Verdict::Outside | Verdict::OutOfValidity
                ));
            }
            rk4_step(&field, &mut s, 0.01);
        }
    }
}

/// Scenario 3: a vertical gust (an angle-of-attack disturbance) pushes the state across the
/// boundary and back; the debounce guard is checked frame by frame against the rule
/// "alarm after 3 consecutive frames not inside, clear after 10 consecutive inside".
#[test]
fn gusts_across_the_boundary_and_the_debounce() {
    use roaguard_monitor::{Guard, GuardState};
    let f = early_quadratic();
    let m = Monitor::load_unverified(&f.bytes).unwrap();
    let field = PolyField::new(&f.model.f);
    let (raise, clear) = (3u16, 10u16);
    let mut guard = Guard::new(raise, clear);
    let mut s = [0.0f64, 0.0];
    let (mut bad_run, mut good_run, mut alarm) = (0u16, 0u16, false);
    let (mut outside_frames, mut alarms, mut clears) = (0, 0, 0);
    let mut v_above_gamma = 0;
    for frame in 0..800 {
        // Gust pulses on alpha: 0.25 s of +1.6 rad/s at t = 1 s; at 4 s a one-frame gust of
        // +0.46 rad in alpha and +0.6 rad/s in q (across V = gamma inside the validity
        // box); 0.15 s of -2.5 rad/s at 6 s.
        let t = frame as f64 * 0.01;
        let gust = match t {
            t if (1.0..1.25).contains(&t) => 1.6,
            t if (4.0..4.01).contains(&t) => 46.0,
            t if (6.0..6.15).contains(&t) => -2.5,
            _ => 0.0,
        };
        rk4_step(&field, &mut s, 0.01);
        s[0] += gust * 0.01;
        if (4.0..4.01).contains(&t) {
            s[1] += 0.6;
        }
        let phys = [s[0] + f.cert.trim[0], s[1] + f.cert.trim[1]];
        let c = m.check(&phys);
        let state = guard.update(c.verdict);
        // The reference rule.
        if c.verdict == Verdict::Inside {
            bad_run = 0;
            good_run += 1;
            if alarm && good_run >= clear {
                alarm = false;
                clears += 1;
            }
        } else {
            outside_frames += 1;
            if c.verdict == Verdict::Outside {
                v_above_gamma += 1;
            }
            good_run = 0;
            bad_run += 1;
            if bad_run >= raise && !alarm {
                alarm = true;
                alarms += 1;
            }
        }
        let expect = if alarm {
            GuardState::Alarm
        } else if bad_run > 0 {
            GuardState::Pending
        } else {
            GuardState::Nominal
        };
        assert_eq!(state, expect, "frame {frame}: {c:?}");
        assert_ne!(c.verdict, Verdict::Invalid);
    }
    // The gusts did cross the boundary, raised the alarm, and the state came back.
    assert!(outside_frames > 3, "outside for {outside_frames} frames");
    assert!(
        v_above_gamma >= 3,
        "V > gamma inside the box for {v_above_gamma} frames"
    );
    assert!(
        alarms >= 1 && clears >= 1,
        "alarms {alarms}, clears {clears}"
    );
    assert!(
        s[0].abs() < 1e-3 && s[1].abs() < 1e-3,
        "did not recover: {s:?}"
    );
}
