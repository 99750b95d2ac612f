//! NASA GTM models in SI units from seed 000 (Chakraborty, Seiler, Balas 2011).
//!
//! Source: the 4-state polynomial longitudinal model of 000 Appendix A.2, states
//! `[V (m/s), alpha (rad), q (rad/s), theta (rad)]`, inputs `[delta_elev (rad), delta_th (%)]`.
//! Print errors handled as listed in the seeds README: the f2 coefficient `2.410e-74` is
//! `2.410e-4`; the printed f3 already contains the four cubic pitch-damping terms `V^k q^3`
//! (it is f3~ of Eq 35), so the linear-damping f3 is the printed one without them.
//!
//! From this model the short-period models (000 Eqs 17-20: V, theta and both inputs held at
//! trim) and the closed-loop longitudinal models (000 Sec 4.2: `delta_elev = 0.0698 q + trim`)
//! are built by substitution, trimmed by a Newton solve for level flight at V = 45 m/s.

use crate::model::{
    climb_trim, drop_trim_residual, level_flight_trim, HeldInput, Interval, PolyModel, Published,
    Shape, StateInfo,
};
use crate::parse::{parse_poly, Scope};
use crate::poly::Poly;
use std::f64::consts::PI;

const DEG: f64 = PI / 180.0;

/// Variables of the open-loop 4-state model, in order.
const VARS: [&str; 6] = ["V", "alpha", "q", "theta", "delta_elev", "delta_th"];
/// Units of [`VARS`], in order.
const UNITS: [&str; 6] = ["m/s", "rad", "rad/s", "rad", "rad", "%"];
const IV: usize = 0;
const IALPHA: usize = 1;
const IQ: usize = 2;
const ITHETA: usize = 3;
const IDE: usize = 4;
const IDTH: usize = 5;

/// 000 Appendix A.2, f1 (V dot), as printed.
const F1: &str = "1.233e-8*V^4*q^2 + 4.853e-9*alpha^3*delta_th^3 + 3.705e-5*V^3*alpha*q
 - 2.184e-6*V^3*q^2 + 2.203e-2*V^2*alpha^3 - 2.836e-6*alpha^3*delta_th^2
 + 3.885e-7*alpha^2*delta_th^3 - 1.069e-6*V^3*q - 4.517e-2*V^2*alpha^2
 - 2.140e-3*V^2*alpha*delta_elev - 3.282e-3*V^2*alpha*q - 8.901e-4*V^2*delta_elev^2
 + 9.677e-5*V^2*q^2 - 2.037e-4*alpha^3*delta_th - 2.270e-4*alpha^2*delta_th^2
 - 2.912e-8*alpha*delta_th^3 + 1.591e-3*V^2*alpha - 4.077e-4*V^2*delta_elev
 + 9.475e-5*V^2*q - 1.637*alpha^3 - 1.631e-2*alpha^2*delta_th + 4.903*alpha^2*theta
 - 4.903*alpha*theta^2 + 1.702e-5*alpha*delta_th^2 - 7.771e-7*delta_th^3 + 1.634*theta^3
 - 4.319e-4*V^2 - 2.142e-1*alpha^2 + 1.222e-3*alpha*delta_th
 + 4.541e-4*delta_th^2 + 9.823*alpha + 3.261e-2*delta_th - 9.807*theta + 4.284e-1";

/// 000 Appendix A.2, f2 (alpha dot), with `2.410e-74` read as `2.410e-4`.
const F2: &str = "-3.709e-11*V^5*q^2 + 6.869e-11*V*alpha^3*delta_th^3 + 7.957e-10*V^4*alpha*q
 + 9.860e-9*V^4*q^2 + 1.694e-5*V^3*alpha^3 - 4.015e-8*V*alpha^3*delta_th^2
 - 7.722e-12*V*alpha^2*delta_th^3 - 6.086e-9*alpha^3*delta_th^3 - 2.013e-8*V^4*q
 - 5.180e-5*V^3*alpha^2 - 2.720e-6*V^3*alpha*delta_elev - 1.410e-7*V^3*alpha*q
 + 7.352e-7*V^3*delta_elev^2 - 8.736e-7*V^3*q^2 - 1.501e-3*V^2*alpha^3
 - 2.883e-6*V*alpha^3*delta_th + 4.513e-9*V*alpha^2*delta_th^2 - 4.121e-10*V*alpha*delta_th^3
 + 3.557e-6*alpha^3*delta_th^2 + 6.841e-10*alpha^2*delta_th^3 + 4.151e-5*V^3*alpha
 + 3.648e-6*V^3*delta_elev + 3.566e-6*V^3*q + 6.246e-6*V^2*alpha*q
 + 4.589e-3*V^2*alpha^2 + 2.410e-4*V^2*alpha*delta_elev - 6.514e-5*V^2*delta_elev^2
 + 2.580e-5*V^2*q^2 - 3.787e-5*V*alpha^3 + 3.241e-7*V*alpha^2*delta_th
 + 2.409e-7*V*alpha*delta_th^2 + 1.544e-11*V*delta_th^3 + 2.554e-4*alpha^3*delta_th
 - 3.998e-7*alpha^2*delta_th^2 + 3.651e-8*alpha*delta_th^3 + 4.716e-7*V^3
 - 3.677e-3*V^2*alpha - 3.231e-4*V^2*delta_elev - 1.579e-4*V^2*q
 + 2.605e-3*V*alpha^2 + 1.730e-5*V*alpha*delta_th - 5.201e-3*V*alpha*theta
 - 9.026e-9*V*delta_th^2 + 2.601e-3*V*theta^2 + 3.355e-3*alpha^3
 - 2.872e-5*alpha^2*delta_th - 2.134e-5*alpha*delta_th^2 - 1.368e-9*delta_th^3
 - 4.178e-5*V^2 + 2.272e-4*V*alpha - 6.483e-7*V*delta_th
 - 2.308e-1*alpha^2 - 1.532e-3*alpha*delta_th + 4.608e-1*alpha*theta
 - 2.304e-1*theta^2 + 7.997e-7*delta_th^2 - 5.210e-3*V
 - 2.013e-2*alpha + 5.744e-5*delta_th + q + 4.616e-1";

/// 000 Appendix A.2, f3 (q dot) with linear pitch damping: the printed f3 less its four
/// cubic pitch-damping terms.
const F3_LINEAR: &str = "-3.569e-3*V^2*alpha^3 + 4.9530e-5*V^3*q
 + 9.596e-3*V^2*alpha^2 + 2.049e-2*V^2*alpha*delta_elev - 2.431e-2*V^2*alpha
 - 3.063e-2*V^2*delta_elev - 4.388e-3*V^2*q - 2.594e-7*delta_th^3
 + 2.461e-3*V^2 + 1.516e-4*delta_th^2 + 1.089e-2*delta_th + 1.430e-1";

/// The four cubic pitch-damping terms of 000 Eq 35 (from `5.318 q_hat^3`).
const F3_CUBIC_TERMS: &str =
    "-6.573e-9*V^5*q^3 + 1.747e-6*V^4*q^3 - 1.548e-4*V^3*q^3 + 4.571e-3*V^2*q^3";

/// Pitch-rate feedback gain of 000 Eq 37 (rad per rad/s).
pub const KQ: f64 = 0.0698;
/// Trim airspeed of 000 Eq 16 (m/s).
pub const V_TRIM: f64 = 45.0;

/// Pitch damping model of the GTM.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Damping {
    /// `C_m,q = -41.24 q_hat` (000 Appendix A.1).
    Linear,
    /// `C_m,q = -41.25 q_hat + 5.318 q_hat^3` (000 Eq 34-35).
    Cubic,
}

/// The open-loop 4-state model `f(x, u)` of 000 Appendix A.2 over the six variables
/// `[V, alpha, q, theta, delta_elev, delta_th]` (physical, unshifted).
pub fn open_loop(damping: Damping) -> Vec<Poly> {
    let scope = Scope::with_vars(&VARS);
    let p = |s: &str| parse_poly(s, &scope).expect("built-in GTM polynomial parses");
    let mut f3 = p(F3_LINEAR);
    if damping == Damping::Cubic {
        f3 = &f3 + &p(F3_CUBIC_TERMS);
    }
    vec![p(F1), p(F2), f3, Poly::var(6, IQ)]
}

/// Level-flight trim of the open-loop model at `V = v`: `q = 0`, `theta = alpha`, and
/// `(alpha, delta_elev, delta_th)` solving `f1 = f2 = f3 = 0`. Returns the full 6-vector
/// and the residual.
pub fn level_trim(f: &[Poly], v: f64) -> (Vec<f64>, f64) {
    // Start from the printed trim of 000 Eq 16 (inputs unswapped, see the seeds README).
    level_flight_trim(f, v, [0.04924, 0.04892, 14.33])
}

/// The state `VARS[i]` with its unit and trim.
fn state(i: usize, trim: &[f64]) -> StateInfo {
    StateInfo::new(VARS[i], UNITS[i], trim[i])
}

/// The variable `VARS[i]`, held at its trim.
fn held(i: usize, trim: &[f64]) -> HeldInput {
    HeldInput::new(VARS[i], UNITS[i], trim[i])
}

/// `name` at the default trim speed, else `name@<speed>`.
pub(crate) fn trimmed_name(name: &str, speed: f64, default: f64) -> String {
    if speed == default {
        name.to_string()
    } else {
        format!("{name}@{speed}")
    }
}

/// The box of alpha (-5 to 50 deg) and q (+-70 deg/s) in which 000's polynomial fit holds,
/// shared by the short-period and longitudinal models.
const ALPHA_Q_VALIDITY: [Interval; 2] = [
    Interval {
        lo: -5.0 * DEG,
        hi: 50.0 * DEG,
    },
    Interval {
        lo: -70.0 * DEG,
        hi: 70.0 * DEG,
    },
];

fn radii_to_deg(r: &[(f64, &str)]) -> Vec<f64> {
    r.iter()
        .map(|(v, unit)| if unit.contains("deg") { v * DEG } else { *v })
        .collect()
}

fn published(key: &str, value: f64, source: &str) -> Published {
    Published {
        key: key.into(),
        value,
        source: source.into(),
    }
}

/// `gtm-sp-cubic` / `gtm-sp-linear`: the 2-state short-period model `[alpha, q]` of 000
/// Eqs 17-20, with V, theta, delta_elev and delta_th held at the level trim at 45 m/s,
/// shifted to trim. Shapes N1 = diag(20 deg, 50 deg/s)^-2 and N2 = diag(10 deg, 50 deg/s)^-2.
pub fn short_period(damping: Damping) -> PolyModel {
    short_period_at(damping, V_TRIM)
}

/// The short-period model trimmed at airspeed `v` (m/s) instead of 45 m/s (for envelope
/// sweeps). Named `gtm-sp-cubic@<v>` (or `-linear`) unless `v` is 45 m/s; the papers'
/// figures are attached only at 45 m/s.
pub fn short_period_at(damping: Damping, v: f64) -> PolyModel {
    short_period_trim(damping, v, 0.0)
}

/// The short-period model trimmed at airspeed `v` (m/s) on a straight flight path at
/// `fpa_deg` degrees (positive climbing; `theta = alpha + fpa`), for two-variable envelope
/// sweeps. Named `gtm-sp-cubic@<v>[fpa=<deg>]` unless `fpa_deg` is 0.
pub fn short_period_trim(damping: Damping, v: f64, fpa_deg: f64) -> PolyModel {
    let f = open_loop(damping);
    let (trim, _) = climb_trim(&f, v, fpa_deg.to_radians(), [0.04924, 0.04892, 14.33]);
    // Hold V, theta and both inputs: substitute constants, keep (alpha, q).
    let n6 = 6;
    let subs: Vec<Poly> = (0..n6)
        .map(|i| match i {
            IALPHA | IQ => Poly::var(n6, i),
            _ => Poly::constant(n6, trim[i]),
        })
        .collect();
    let map = [None, Some(0), Some(1), None, None, None];
    let sp: Vec<Poly> = [IALPHA, IQ]
        .iter()
        .map(|&i| f[i].compose(&subs).remap_vars(2, &map))
        .collect();
    // Shift to trim: x = [alpha - alpha_t, q - q_t].
    let shift = [trim[IALPHA], trim[IQ]];
    let fshift = drop_trim_residual(sp.iter().map(|p| p.shift(&shift)).collect());
    let (name, desc, pubs) = match damping {
        Damping::Cubic => (
            "gtm-sp-cubic",
            "GTM short period, cubic pitch damping (000 Eqs 17-20, 35; 002 Eq 3)",
            vec![
                published("beta_lower_N1", 1.76, "000 Sec 4.1 (shape N1)"),
                published("beta_lower_N2", 5.69, "000 Sec 4.1 (shape N2)"),
                published("beta_mc_N1", 1.77, "issue 3 (Monte Carlo ceiling, N1)"),
                published("beta_mc_N2", 5.74, "issue 3 (Monte Carlo ceiling, N2)"),
            ],
        ),
        Damping::Linear => (
            "gtm-sp-linear",
            "GTM short period, linear pitch damping (000 Eqs 17-20)",
            vec![],
        ),
    };
    PolyModel {
        side: Vec::new(),
        name: if fpa_deg == 0.0 {
            trimmed_name(name, v, V_TRIM)
        } else {
            format!("{}[fpa={fpa_deg}]", trimmed_name(name, v, V_TRIM))
        },
        description: desc.into(),
        source: "000 Appendix A.2 at the trim of Eq 16".into(),
        states: vec![state(IALPHA, &trim), state(IQ, &trim)],
        held_inputs: vec![
            held(IV, &trim),
            held(ITHETA, &trim),
            held(IDE, &trim),
            held(IDTH, &trim),
        ],
        f: fshift,
        shapes: vec![
            Shape::from_radii("N1", &radii_to_deg(&[(20.0, "deg"), (50.0, "deg/s")])),
            Shape::from_radii("N2", &radii_to_deg(&[(10.0, "deg"), (50.0, "deg/s")])),
        ],
        validity: Some(ALPHA_Q_VALIDITY.to_vec()),
        published: if v == V_TRIM && fpa_deg == 0.0 {
            pubs
        } else {
            Vec::new()
        },
        kind: crate::model::ModelKind::Polynomial,
    }
}

/// `gtm-long` / `gtm-long-cubic`: the 4-state closed loop of 000 Sec 4.2, `delta_elev =
/// 0.0698 q + delta_elev_t`, thrust at trim, shifted to trim, terms of degree > 5 or
/// |coefficient| < 1e-6 removed. Shape N of 000 Eq 38.
pub fn longitudinal(damping: Damping) -> PolyModel {
    longitudinal_at(damping, V_TRIM)
}

/// The 4-state closed loop trimmed at airspeed `v` (m/s); named as [`short_period_at`].
pub fn longitudinal_at(damping: Damping, v: f64) -> PolyModel {
    longitudinal_trim(damping, v, 0.0)
}

/// The longitudinal closed loop trimmed at airspeed `v` (m/s) on a straight flight path at
/// `fpa_deg` degrees (climbing positive; `theta = alpha + fpa`, thrust held at that trim),
/// for two-variable envelope sweeps. Named `gtm-long@<v>[fpa=<deg>]` unless `fpa_deg` is 0.
pub fn longitudinal_trim(damping: Damping, v: f64, fpa_deg: f64) -> PolyModel {
    let f = open_loop(damping);
    let (trim, _) = climb_trim(&f, v, fpa_deg.to_radians(), [0.04924, 0.04892, 14.33]);
    let n6 = 6;
    let subs: Vec<Poly> = (0..n6)
        .map(|i| match i {
            IDE => Poly::var(n6, IQ).scale(KQ).add_const(trim[IDE]),
            IDTH => Poly::constant(n6, trim[IDTH]),
            _ => Poly::var(n6, i),
        })
        .collect();
    let map = [Some(0), Some(1), Some(2), Some(3), None, None];
    let shift = [trim[IV], trim[IALPHA], trim[IQ], trim[ITHETA]];
    let fcl = drop_trim_residual(
        f[..4]
            .iter()
            .map(|p| {
                p.compose(&subs)
                    .remap_vars(4, &map)
                    .shift(&shift)
                    .truncate_degree(5)
                    .clean(1e-6)
            })
            .collect(),
    );
    let (name, desc, pubs) = match damping {
        Damping::Linear => (
            "gtm-long",
            "GTM 4-state longitudinal closed loop (Kq = 0.0698), linear pitch damping (000 Sec 4.2)",
            vec![
                published("beta_lower_deg6", 3.36, "000 Sec 4.2"),
                published("beta_mc", 3.76, "000 Sec 4.2"),
            ],
        ),
        Damping::Cubic => (
            "gtm-long-cubic",
            "GTM 4-state longitudinal closed loop (Kq = 0.0698), cubic pitch damping as printed in 000 A.2",
            vec![],
        ),
    };
    PolyModel {
        side: Vec::new(),
        name: if fpa_deg == 0.0 {
            trimmed_name(name, v, V_TRIM)
        } else {
            format!("{}[fpa={fpa_deg}]", trimmed_name(name, v, V_TRIM))
        },
        description: desc.into(),
        source: "000 Appendix A.2, Eq 37, Sec 4.2".into(),
        states: (IV..=ITHETA).map(|i| state(i, &trim)).collect(),
        held_inputs: vec![held(IDE, &trim), held(IDTH, &trim)],
        f: fcl,
        shapes: vec![Shape::from_radii(
            "N",
            &radii_to_deg(&[(20.0, "m/s"), (20.0, "deg"), (50.0, "deg/s"), (20.0, "deg")]),
        )],
        // V from 30 to 60 m/s, alpha and q as for the short period, theta within +-50 deg.
        validity: Some(
            std::iter::once(Interval { lo: 30.0, hi: 60.0 })
                .chain(ALPHA_Q_VALIDITY)
                .chain(std::iter::once(Interval {
                    lo: -50.0 * DEG,
                    hi: 50.0 * DEG,
                }))
                .collect(),
        ),
        published: if v == V_TRIM && fpa_deg == 0.0 {
            pubs
        } else {
            Vec::new()
        },
        kind: crate::model::ModelKind::Polynomial,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trim_matches_eq16() {
        let f = open_loop(Damping::Cubic);
        let (t, res) = level_trim(&f, V_TRIM);
        assert!(res < 1e-10, "trim residual {res}");
        assert!(
            (t[IALPHA] - 0.04924).abs() < 5e-5,
            "alpha_t = {}",
            t[IALPHA]
        );
        assert!((t[IDE] - 0.04892).abs() < 5e-5, "delta_elev_t = {}", t[IDE]);
        assert!((t[IDTH] - 14.33).abs() < 1e-2, "delta_th_t = {}", t[IDTH]);
        // 002 Eq 1 prints the throttle to more digits: 14.33901 %.
        assert!(
            (t[IDTH] - 14.33901).abs() < 1e-4,
            "delta_th_t = {}",
            t[IDTH]
        );
    }

    #[test]
    fn short_period_linearisation_matches_eq31() {
        let m = short_period(Damping::Cubic);
        let a = m.linearization();
        let paper = [-3.236, 0.9227, -45.34, -4.372];
        for (ours, theirs) in a.iter().zip(paper) {
            assert!(((ours - theirs) / theirs).abs() < 0.005, "A = {a:?}");
        }
        let ev = m.eigenvalues();
        assert!(
            (ev[0].0 + 3.80).abs() < 0.01 && (ev[0].1.abs() - 6.44).abs() < 0.01,
            "{ev:?}"
        );
        let (re, im) = ev[0];
        let zeta = -re / (re * re + im * im).sqrt();
        assert!((zeta - 0.509).abs() < 0.001, "damping ratio {zeta}");
    }

    #[test]
    fn input_matrix_matches_eq32() {
        // B = d(f2, f3)/d delta_elev at trim.
        let f = open_loop(Damping::Cubic);
        let (t, _) = level_trim(&f, V_TRIM);
        let b = [f[1].deriv(IDE).eval(&t), f[2].deriv(IDE).eval(&t)];
        assert!(((b[0] + 0.3166) / 0.3166).abs() < 0.005, "{b:?}");
        assert!(((b[1] + 59.98) / 59.98).abs() < 0.005, "{b:?}");
        // Pitch-rate feedback: damping ratio 0.713 (000 Sec 4.2).
        let a = [
            f[1].deriv(IALPHA).eval(&t),
            f[1].deriv(IQ).eval(&t) + KQ * b[0],
            f[2].deriv(IALPHA).eval(&t),
            f[2].deriv(IQ).eval(&t) + KQ * b[1],
        ];
        let ev = crate::linear::eigenvalues(&a, 2);
        let (re, im) = ev[0];
        let zeta = -re / (re * re + im * im).sqrt();
        assert!(
            (zeta - 0.713).abs() < 0.002,
            "closed-loop damping ratio {zeta}"
        );
    }

    #[test]
    fn short_period_agrees_with_002_eq3() {
        // 002 Eq 3, shifted short period with cubic damping, printed to 16 digits.
        let m = short_period(Damping::Cubic);
        let s = Scope::with_vars(&["a", "q"]);
        let eq3a = parse_poly(
            "-1.492063704793301*a^3 + 4.238107862260349*a^2 + 0.003062392312500003*a*q
             + 0.006226214343749994*q^2 - 3.234767491359781*a + 0.9228095412289729*q",
            &s,
        )
        .unwrap();
        let eq3b = parse_poly(
            "-7.227225000000001*a^3 + 1.101013509374996*q^3 + 18.36372593158282*a^2
             - 45.33602748254988*a - 4.372278750000001*q",
            &s,
        )
        .unwrap();
        // Our Newton trim (alpha_t = 0.0492662) is 002's 0.04927; 000 Eq 16 prints 0.04924.
        assert!((m.states[0].trim - 0.04927).abs() < 1e-5);
        let d_alpha_dot = &m.f[0] - &eq3a;
        let d_q_dot = &m.f[1] - &eq3b;
        assert!(
            d_alpha_dot.max_abs_coeff() < 1e-9,
            "alpha dot differs: {d_alpha_dot:?}"
        );
        assert!(d_q_dot.max_abs_coeff() < 1e-9, "q dot differs: {d_q_dot:?}");
        assert_eq!(m.equilibrium_residual(), 0.0);
    }

    #[test]
    fn closed_loop_is_degree_five_and_stable() {
        for d in [Damping::Linear, Damping::Cubic] {
            let m = longitudinal(d);
            assert!(m.degree() <= 5);
            assert!(m.equilibrium_residual() < 1e-9);
            assert!(m.eigenvalues().iter().all(|e| e.0 < 0.0));
        }
    }

    /// A climbing or descending trim is an equilibrium with `theta = alpha + fpa`, needs
    /// more throttle climbing than descending, and at 0 degrees is the level model itself
    /// (the same fingerprint); the catalog spells it `NAME@V[fpa=DEG]`.
    #[test]
    fn flight_path_angle_trims() {
        for (build, base) in [
            (
                short_period_trim as fn(Damping, f64, f64) -> PolyModel,
                "gtm-sp-cubic",
            ),
            (longitudinal_trim, "gtm-long-cubic"),
        ] {
            let level = build(Damping::Cubic, 45.0, 0.0);
            assert_eq!(
                level.fingerprint(),
                crate::builtin(base).unwrap().fingerprint()
            );
            let throttle = |m: &PolyModel| {
                m.held_inputs
                    .iter()
                    .find(|h| h.name == "delta_th")
                    .map(|h| h.trim)
                    .unwrap()
            };
            let up = build(Damping::Cubic, 45.0, 3.0);
            let down = build(Damping::Cubic, 45.0, -3.0);
            assert!(up.equilibrium_residual() < 1e-9 && down.equilibrium_residual() < 1e-9);
            assert!(throttle(&up) > throttle(&level) && throttle(&level) > throttle(&down));
            let named = crate::builtin(&format!("{base}@45[fpa=3]")).unwrap();
            assert_eq!(named.fingerprint(), up.fingerprint());
            assert_eq!(named.name, format!("{base}[fpa=3]"));
        }
        let sp = crate::builtin("gtm-sp-cubic@45[fpa=3]").unwrap();
        let theta = sp
            .held_inputs
            .iter()
            .find(|h| h.name == "theta")
            .unwrap()
            .trim;
        assert!((theta - sp.states[0].trim - 3f64.to_radians()).abs() < 1e-12);
        assert!(crate::builtin("gtm-sp-cubic@45[fpa=30]").is_none());
        assert!(crate::builtin("gtm-design@150[fpa=2]").is_none());
    }
}
