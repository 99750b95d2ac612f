//! The 7-state cubic closed-loop F/A-18 models of seed 003 (Chakraborty, Seiler, Balas,
//! JGCD 2011), Appendix B, for the baseline and the revised control laws.
//!
//! States `[beta, alpha, p, q, r, phi, x_c]` in rad and rad/s, already deviations from the
//! trim of 003 Table 4 (beta 0, alpha 20.17 deg, p -1.083 deg/s, q 1.85 deg/s, r 2.63 deg/s,
//! phi 35 deg, x_c 0). 003 prints these least-squares fits directly (it gives no derivation
//! beyond Sec V.A), so they are transcribed as printed. Shape N of 003 Eq 25.

use crate::model::{Interval, PolyModel, Published, Shape, StateInfo};
use crate::parse::{parse_poly, Scope};
use std::f64::consts::PI;

const DEG: f64 = PI / 180.0;
const VARS: [&str; 7] = ["beta", "alpha", "p", "q", "r", "phi", "xc"];

const BASELINE: [&str; 7] = [
    // beta dot
    "-3.978e-3*alpha^3 - 2.191e-1*alpha^2*beta + 2.9427e-5*alpha^2*phi
     - 2.458e-3*alpha*beta^2 + 5.509e-2*alpha*beta*phi - 4.330e-5*alpha*phi^2
     + 6.2222e-2*beta^3 - 1.672e-2*beta^2*phi + 2.785e-3*beta*phi^2
     - 6.786e-3*phi^3 + 2.708e-2*alpha^2 + 2.017e-1*alpha*beta
     - 5.323e-5*alpha*phi - 2.698e-2*beta^2 + 2.729e-2*beta*phi
     - 2.747e-2*phi^2 + (-3.181e-1*alpha^2 + 3.466e-2*beta^2 + 9.638e-1*alpha)*p
     + (-3.634e-1*alpha*beta + 2.708e-1*beta)*q
     + (4.009e-1*alpha^2 - 5.344e-3*beta^2 + 3.141e-1*alpha)*r
     + (2.496e-2*alpha^2 - 2.630e-2*beta^2 - 5.127e-2*alpha)*xc
     + (-1.411e-3*alpha + 2.314e-2*beta + 3.474e-1*p + 7.134e-2*phi - 9.225e-1*r + 1.406e-2*xc)",
    // alpha dot
    "-2.139e-1*alpha^3 + 7.550e-3*alpha^2*beta + 3.540e-2*alpha^2*phi
     - 1.846e-2*alpha*beta^2 - 4.181e-5*alpha*beta*phi + 1.029e-2*alpha*phi^2
     - 4.365e-3*beta^3 - 4.154e-3*beta^2*phi - 6.8825e-5*beta*phi^2
     + 1.252e-2*phi^3 + 3.637e-1*alpha^2 - 5.181e-2*alpha*beta
     + 1.364e-2*alpha*phi - 2.243e-2*beta^2 + 1.093e-4*beta*phi
     - 3.648e-2*phi^2 + (6.357e-1*alpha*beta - 9.576e-1*beta)*p
     + (-1.132*alpha^2 + 1.988e-1*beta^2 + 6.941e-1*alpha)*q
     + (-7.499e-1*alpha*beta - 3.619e-1*beta)*r - 2.299e-1*alpha
     + 1.870e-3*beta - 4.688e-2*phi + 7.259e-1*q",
    // p dot
    "-3.314e-2*alpha^3 - 19.69*alpha^2*beta - 1.646e-3*alpha*beta^2
     + 18.79*beta^3 - 8.022e-2*alpha^2 + 15.86*alpha*beta + 1.219e-3*beta^2
     + (-5.204e-1*alpha^2 + 1.252*alpha)*p + (-4.737*alpha^2 + 6.823e-2*alpha)*r
     - 8.150e-1*q*r - 3.173e-2*p*q
     + (-2.056*alpha^2 + 3.553e-2*alpha)*xc + 4.916e-2*alpha
     - 7.366*beta - 9.538e-1*p - 3.688e-2*q + 1.479*r + 6.513e-1*xc",
    // q dot
    "1.553*alpha^3 - 2.174*alpha^2 + (17.13*alpha^2 + 4.40*alpha)*q - 1.964e-2*r^2
     + 9.712e-1*p*r + 1.964e-2*p^2 + (-2.303*alpha + 4.393e-2*p - 14.56*q - 2.026e-2*r)",
    // r dot
    "-3.196e-2*alpha^3 - 1.678*alpha^2*beta + 1.274e-2*alpha*beta^2 - 3.236e-1*beta^3
     + 3.869e-2*alpha^2 - 1.795*alpha*beta - 9.442e-3*beta^2
     + (-9.543e-2*alpha^2 + 2.081e-2*alpha)*p + (-5.179e-1*alpha^2 + 4.541e-1*alpha)*r
     + 3.173e-2*q*r - 7.543e-1*p*q + (-5.102e-1*alpha^2 + 4.497e-1*alpha)*xc
     - 1.329e-2*alpha + 5.164e-1*beta + 5.438e-3*p + 1.579e-2*q - 5.042e-1*r - 3.129e-1*xc",
    // phi dot
    "(-1.481e-1*phi^2 + 2.921e-1*phi)*q + (-7.226e-2*phi^2 - 2.181e-1*phi)*r
     + p + 1.941e-1*q + 2.772e-1*r",
    // x_c dot
    "4.900*r - xc",
];

const REVISED: [&str; 7] = [
    // beta dot
    "3.153e-6*alpha^3 - 2.065e-1*alpha^2*beta + 1.958e-3*alpha^2*phi
     - 1.360e-3*alpha*beta^2 + 5.556e-2*alpha*beta*phi - 4.814e-4*alpha*phi^2
     + 5.772e-2*beta^3 - 1.964e-2*beta^2*phi + 3.563e-3*beta*phi^2
     - 6.644e-3*phi^3 + 2.404e-2*alpha^2 + 1.717e-1*alpha*beta
     - 6.328e-3*alpha*phi - 2.454e-2*beta^2 + 2.606e-2*beta*phi
     - 2.771e-2*phi^2 + (-3.010e-1*alpha^2 + 2.034e-2*beta^2 + 9.247e-1*alpha)*p
     + (-3.634e-1*alpha*beta + 2.708e-1*beta)*q
     + (3.558e-1*alpha^2 + 3.255e-2*beta^2 + 4.181e-1*alpha)*r
     + (2.576e-2*alpha^2 - 2.700e-2*beta^2 - 5.287e-2*alpha)*xc
     - 1.434e-3*alpha + 2.750e-2*beta + 3.529e-1*p + 7.253e-2*phi - 9.372e-1*r + 1.429e-2*xc",
    // alpha dot
    "-2.139e-1*alpha^3 + 7.550e-3*alpha^2*beta + 3.540e-2*alpha^2*phi
     - 1.845e-2*alpha*beta^2 - 4.182e-5*alpha*beta*phi + 1.029e-2*alpha*phi^2
     - 4.365e-3*beta^3 - 4.154e-3*beta^2*phi - 6.883e-5*beta*phi^2
     + 1.252e-2*phi^3 + 3.637e-1*alpha^2 - 5.181e-2*alpha*beta
     + 1.364e-2*alpha*phi - 2.243e-2*beta^2 + 1.093e-4*beta*phi
     - 3.649e-2*phi^2 + (6.357e-1*alpha*beta - 9.576e-1*beta)*p
     + (-1.132*alpha^2 + 1.988e-1*beta^2 + 6.941e-1*alpha)*q
     + (-7.499e-1*alpha*beta - 3.619e-1*beta)*r - 2.299e-1*alpha
     + 1.871e-3*beta - 4.688e-2*phi + 7.259e-1*q",
    // p dot
    "-4.415e-1*alpha^3 - 23.22*alpha^2*beta - 7.476e-1*alpha^2*phi - 2.556e-1*alpha*beta^2
     + 20.20*beta^3 + 2.031e-1*alpha^2 + 20.65*alpha*beta + 1.149*alpha*phi + 6.667e-2*beta^2
     + (-5.104*alpha^2 + 7.496*alpha)*p + (7.453*alpha^2 - 16.52*alpha)*r
     - 3.173e-2*p*q - 8.151e-1*q*r + (-2.227*alpha^2 + 2.823e-1*alpha)*xc
     + 6.123e-2*alpha - 9.701*beta - 3.923*p - 6.103e-1*phi - 3.688e-2*q + 9.365*r + 5.311e-1*xc",
    // q dot
    "1.554*alpha^3 - 2.175*alpha^2 + (17.13*alpha^2 + 4.404*alpha)*q + 1.964e-2*p^2
     - 1.964e-2*r^2 + 9.713e-1*p*r - 2.303*alpha + 4.393e-2*p - 14.55*q - 2.026e-2*r",
    // r dot
    "-2.469e-1*alpha^3 - 2.324*alpha^2*beta + 9.538e-2*alpha*beta^2 - 4.018e-2*beta^3
     + 1.781e-1*alpha^2 - 1.419*alpha*beta - 2.519e-2*beta^2
     + (-9.357e-1*alpha^2 + 5.264e-1*alpha)*p + (1.7156*alpha^2 - 8.8988e-1*alpha)*r
     + 3.173e-2*q*r - 7.544e-1*p*q + (-5.427e-1*alpha^2 + 4.694e-1*alpha)*xc
     + (-1.344e-2*alpha + 5.455e-1*beta + 4.254e-2*p + 7.624e-3*phi + 1.579e-2*q
        - 6.027e-1*r - 3.114e-1*xc)",
    // phi dot
    "(-1.481e-1*phi^2 + 2.921e-1*phi)*q + (-7.226e-2*phi^2 - 2.182e-1*phi)*r
     + p + 1.941e-1*q + 2.772e-1*r",
    // x_c dot
    "4.900*r - xc",
];

/// Which F/A-18 control law closes the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlLaw {
    /// The baseline law (003 Eq 17).
    Baseline,
    /// The revised law that suppresses the falling leaf (003 Eq 18).
    Revised,
}

/// The validity box of 003 Table 4, deg and deg/s, for `[beta, alpha, p, q, r, phi, x_c]`.
pub const TABLE4_RANGE_DEG: [(f64, f64); 7] = [
    (-10.0, 10.0),
    (-4.83, 45.17),
    (-36.083, 33.91),
    (-28.85, 31.85),
    (-12.37, 17.63),
    (10.0, 60.0),
    (-20.0, 20.0),
];

/// The radii of the shape `N` of 003 Eq 25 (`N = diag(radii)^-2`), deg and deg/s.
pub const EQ25_RADII_DEG: [f64; 7] = [10.0, 25.0, 35.0, 30.0, 15.0, 25.0, 20.0];

/// `f18-baseline` / `f18-revised`.
pub fn f18_model(law: ControlLaw) -> PolyModel {
    let scope = Scope::with_vars(&VARS);
    let text = match law {
        ControlLaw::Baseline => &BASELINE,
        ControlLaw::Revised => &REVISED,
    };
    let f = text
        .iter()
        .map(|s| parse_poly(s, &scope).expect("built-in F/A-18 polynomial parses"))
        .collect();
    // Trim and validity box of 003 Table 4 (degrees converted to radians).
    let trim_deg = [0.0, 20.17, -1.083, 1.85, 2.63, 35.0, 0.0];
    let range_deg = TABLE4_RANGE_DEG;
    let units = ["rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad"];
    let states = VARS
        .iter()
        .zip(units)
        .zip(trim_deg)
        .map(|((n, u), t)| StateInfo::new(n, u, t * DEG))
        .collect();
    let radii_deg = EQ25_RADII_DEG;
    let (name, desc, pubs) = match law {
        ControlLaw::Baseline => (
            "f18-baseline",
            "F/A-18 7-state cubic closed loop, baseline control law (003 Appendix B.I)",
            [
                ("beta_lin", 5.1e-3),
                ("beta_lower_deg2", 0.8921),
                ("beta_lower_deg4", 2.006),
                ("beta_mc", 2.298),
            ],
        ),
        ControlLaw::Revised => (
            "f18-revised",
            "F/A-18 7-state cubic closed loop, revised control law (003 Appendix B.II)",
            [
                ("beta_lin", 8.2e-3),
                ("beta_lower_deg2", 3.719),
                ("beta_lower_deg4", 4.299),
                ("beta_mc", 5.836),
            ],
        ),
    };
    PolyModel {
        side: Vec::new(),
        name: name.into(),
        description: desc.into(),
        source: "003 Appendix B, N of Eq 25, trim and ranges of Table 4".into(),
        states,
        held_inputs: vec![],
        f,
        shapes: vec![Shape::from_radii("N", &radii_deg.map(|r| r * DEG))],
        validity: Some(
            range_deg
                .iter()
                .map(|(lo, hi)| Interval {
                    lo: lo * DEG,
                    hi: hi * DEG,
                })
                .collect(),
        ),
        published: pubs
            .iter()
            .map(|(k, v)| Published {
                key: k.to_string(),
                value: *v,
                source: "003 Sec VI".into(),
            })
            .collect(),
        kind: crate::model::ModelKind::Polynomial,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_laws_are_cubic_and_stable() {
        for law in [ControlLaw::Baseline, ControlLaw::Revised] {
            let m = f18_model(law);
            assert_eq!(m.degree(), 3);
            assert_eq!(m.equilibrium_residual(), 0.0);
            assert!(
                m.eigenvalues().iter().all(|e| e.0 < 0.0),
                "{:?}",
                m.eigenvalues()
            );
            m.validate().unwrap();
        }
    }
}
