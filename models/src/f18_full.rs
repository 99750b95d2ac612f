//! The F/A-18 of seed 003 without the polynomial fit: the six-degree-of-freedom equations
//! of motion (003 Eqs 12-14), the aerodynamic model of Appendix A with the coefficients of
//! Tables 2-3 and the parameters of Table 1, closed by the baseline or revised control law
//! (Eqs 15-18, actuators ignored as in 003). It is the "original model" that 003 Sec V.B
//! compares its cubic fits with, and HIL scenario 5 runs the polynomial certificates on it.
//!
//! **State** (deviations from trim, rad, rad/s and ft/s): `[beta, alpha, p, q, r, phi, x_c,
//! V, theta]`. The first seven are the states of the 7-state polynomial models
//! ([`crate::f18`]), in the same order; V and theta (the phugoid, held at trim in 003's
//! 7-state models) are free here, and the heading psi, which no other state depends on, is
//! dropped. Thrust is fixed at its trim value (003 Sec III).
//!
//! **Trim** (003 Eq 19): a coordinated turn, beta = 0, phi = 35 deg, V = 350 ft/s, alpha =
//! 20.17 deg, T = 14,500 lbf. 003 does not give the air density; [`F18FullModel::new`]
//! solves for it together with theta, the turn rate and the three surfaces, so that the
//! model is exactly in equilibrium there (it comes out within 0.3% of the 25,000 ft standard
//! density; theta within 0.07 deg, the rates within 0.013 deg/s and the surfaces within
//! 0.004 deg of Eq 19).
//!
//! **Measurements** `y = [a_y, p, r, alpha, beta, q, beta_dot_lin]` as deviations from
//! trim: `a_y = qbar S C_Y / (m g)` in g, and `beta_dot_lin` the linearisation of Eq 13c at
//! trim (in the six states and three surfaces, V and theta held). The law is negative
//! feedback, `u = u_t - (C_c x_c + D_c y)`; since `y` depends on `u` (through C_Y and
//! beta_dot_lin), the surfaces solve `(I + D_c J) du = -(C_c x_c + D_c y_0)` each
//! evaluation (003's `M(x_6)` of Eq 23).
//!
//! Readings of the printed text: Eq 14's inverse-inertia matrix is garbled and is taken as
//! the inverse of the inertia tensor; Eq 13c is used as printed. **The aileron gain.** With
//! the roll-rate-to-aileron gain of Eq 17 as printed (0.8), the linearisation of this model
//! differs from that of 003's Appendix B baseline polynomial in exactly the two entries the
//! aileron drives (p' and r' with respect to p: -4.02 against -0.954, and 0.050 against
//! 0.0054). With 0.08 all 49 entries agree within 0.4% or 0.007
//! (`linearization_matches_the_cubic_fit`), so 003's fit was made with 0.08, and the
//! baseline law here uses it: that is the aircraft the polynomial certificates are about.
//! The revised polynomial (Appendix B.II) is not the linearisation of Eq 18 for any single
//! scaling of the aileron row (its p' row would need three different ones), so the revised
//! law is built as printed and scenario 5 uses the baseline only.

use crate::f18::ControlLaw;
use crate::sim::Dynamics;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use std::f64::consts::PI;

const DEG: f64 = PI / 180.0;
const G: f64 = 32.174;
/// Table 1: wing area (ft^2), chord (ft), span (ft), mass (slug), inertias (slug ft^2).
const S: f64 = 400.0;
const CBAR: f64 = 11.52;
const B: f64 = 37.42;
const MASS: f64 = 1034.5;
const IXX: f64 = 23_000.0;
const IYY: f64 = 151_293.0;
const IZZ: f64 = 169_945.0;
const IXZ: f64 = -2971.0;
/// Trim thrust, lbf (003 Eq 19), held fixed.
const THRUST: f64 = 14_500.0;

/// Aircraft state in physical units: V (ft/s), beta, alpha (rad), p, q, r (rad/s), phi,
/// theta (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aircraft {
    /// Airspeed, ft/s.
    pub v: f64,
    /// Sideslip, rad.
    pub beta: f64,
    /// Angle of attack, rad.
    pub alpha: f64,
    /// Roll rate, rad/s.
    pub p: f64,
    /// Pitch rate, rad/s.
    pub q: f64,
    /// Yaw rate, rad/s.
    pub r: f64,
    /// Bank angle, rad.
    pub phi: f64,
    /// Pitch angle, rad.
    pub theta: f64,
}

/// Surfaces in rad: `[aileron, rudder, stabilator]` (003's `u_3` order).
pub type Surfaces = [f64; 3];

/// Aerodynamic coefficients `(C_m, C_l, C_n, C_Y, C_L, C_D)` of 003 Appendix A.
fn coefficients(s: &Aircraft, u: &Surfaces) -> [f64; 6] {
    let a = s.alpha;
    let (a2, a3, a4) = (a * a, a * a * a, a * a * a * a);
    let [da, dr, ds] = *u;
    let (c2v, b2v) = (CBAR / (2.0 * s.v), B / (2.0 * s.v));
    let cm = (-1.2897 * a2 + 0.5110 * a - 0.0866)
        + (0.9338 * a2 - 0.3245 * a - 0.9051) * ds
        + c2v * (64.7190 * a3 - 68.5641 * a2 + 10.9921 * a - 4.1186) * s.q;
    let cl = (-1.6196 * a4 + 2.3843 * a3 - 0.3620 * a2 - 0.4153 * a - 0.0556) * s.beta
        + (0.1989 * a3 - 0.2646 * a2 - 0.0516 * a + 0.1424) * da
        + (-0.0274 * a3 + 0.0083 * a2 + 0.0014 * a + 0.0129) * dr
        + b2v * (0.2377 * a - 0.3540) * s.p
        + b2v * (-1.0871 * a2 + 0.7804 * a + 0.1983) * s.r;
    let cn = (-0.3816 * a2 + 0.0329 * a + 0.0885) * s.beta
        + (0.3899 * a4 - 0.8980 * a3 + 0.5564 * a2 - 0.0176 * a - 0.0780) * dr
        + (0.2694 * a3 - 0.3413 * a2 + 0.0584 * a + 0.0104) * da
        + b2v * (-0.0881 * a + 0.0792) * s.p
        + b2v * (-0.1307 * a - 0.4326) * s.r;
    let cy = (-0.1926 * a2 + 0.2654 * a - 0.7344) * s.beta
        + (-0.8500 * a3 + 1.5317 * a2 - 0.2403 * a - 0.1656) * da
        + (0.9351 * a3 - 1.6921 * a2 + 0.4082 * a + 0.2054) * dr;
    let c_lift = (1.1645 * a3 - 5.4246 * a2 + 5.6770 * a - 0.0204) * (2.0 * s.beta / 3.0).cos()
        + (2.1852 * a3 - 2.6975 * a2 + 0.4055 * a + 0.5725) * ds;
    let cd = (1.4610 * a4 - 5.7341 * a3 + 6.3971 * a2 - 0.1995 * a - 1.4994) * s.beta.cos()
        + 1.5036
        + (-3.8578 * a3 + 4.2360 * a2 - 0.2739 * a + 0.0366) * ds;
    [cm, cl, cn, cy, c_lift, cd]
}

/// `[V', beta', alpha', p', q', r', phi', theta']` of 003 Eqs 12-14 at air density `rho`
/// (slug/ft^3), thrust at trim.
pub fn aircraft_rates(s: &Aircraft, u: &Surfaces, rho: f64) -> [f64; 8] {
    let [cm, cl, cn, cy, c_lift, cd] = coefficients(s, u);
    let qbar = 0.5 * rho * s.v * s.v;
    let (drag, lift, side) = (qbar * S * cd, qbar * S * c_lift, qbar * S * cy);
    let (sa, ca) = s.alpha.sin_cos();
    let (sb, cb) = s.beta.sin_cos();
    let (sp, cp) = s.phi.sin_cos();
    let (st, ct) = s.theta.sin_cos();
    let (m, v, t) = (MASS, s.v, THRUST);
    let v_dot = -(drag * cb - side * sb) / m
        + G * (cp * ct * sa * cb + sp * ct * sb - st * ca * cb)
        + t / m * ca * cb;
    let alpha_dot = -lift / (m * v * cb) + s.q - sb / cb * (s.p * ca + s.r * sa)
        + G / (v * cb) * (cp * ct * ca + sa * st)
        - t * sa / (m * v * cb);
    let beta_dot = (side * cb + drag * sb) / (m * v) + s.p * sa - s.r * ca
        + G / v * cb * sp * ct
        + sb / v * (G * ca * st - G * sa * cp * ct + t / m * ca);
    let inertia = Matrix3::new(IXX, 0.0, -IXZ, 0.0, IYY, 0.0, -IXZ, 0.0, IZZ);
    let w = Vector3::new(s.p, s.q, s.r);
    let moments = Vector3::new(qbar * S * B * cl, qbar * S * CBAR * cm, qbar * S * B * cn);
    let inv = inertia
        .try_inverse()
        .expect("the inertia tensor is invertible");
    let w_dot = inv * (moments - w.cross(&(inertia * w)));
    let phi_dot = s.p + st / ct * (s.q * sp + s.r * cp);
    let theta_dot = s.q * cp - s.r * sp;
    [
        v_dot, beta_dot, alpha_dot, w_dot[0], w_dot[1], w_dot[2], phi_dot, theta_dot,
    ]
}

/// The controller `[A_c B_c; C_c D_c]` of 003 Eq 17 (baseline) or Eq 18 (revised): one
/// state, seven measurements, three surfaces.
struct Law {
    ac: f64,
    bc: [f64; 7],
    cc: [f64; 3],
    dc: [[f64; 7]; 3],
}

impl Law {
    fn of(law: ControlLaw) -> Law {
        let mut dc = [
            [0.0, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0],
            [-0.5, 0.0, -1.1, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, -0.8, 0.0, -8.0, 0.0],
        ];
        if law == ControlLaw::Baseline {
            // The gain 003's Appendix B fit was made with (module docs); Eq 17 prints 0.8.
            dc[0][1] = 0.08;
        }
        if law == ControlLaw::Revised {
            // Sideslip and sideslip-rate feedback to the aileron (Eq 18).
            dc[0][4] = 2.0;
            dc[0][6] = 0.5;
        }
        Law {
            ac: -1.0,
            bc: [0.0, 0.0, 4.9, 0.0, 0.0, 0.0, 0.0],
            cc: [0.0, -1.0, 0.0],
            dc,
        }
    }
}

/// The trim point of 003 Eq 19, as solved by [`F18FullModel::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trim {
    /// The aircraft at trim.
    pub aircraft: Aircraft,
    /// Surfaces at trim, rad.
    pub surfaces: Surfaces,
    /// Air density, slug/ft^3.
    pub rho: f64,
}

/// The closed loop of the full F/A-18 (see the module docs), as [`Dynamics`] in deviation
/// coordinates `[beta, alpha, p, q, r, phi, x_c, V, theta]`.
pub struct F18FullModel {
    law: Law,
    trim: Trim,
    /// `beta_dot_lin = lin . [dbeta, dalpha, dp, dq, dr, dphi, du_ail, du_rud, du_stab]`.
    beta_dot_lin: [f64; 9],
    /// Measurements at trim, subtracted to make deviations.
    y_trim: [f64; 7],
}

impl F18FullModel {
    /// The closed loop with `law` at the trim of 003 Eq 19 (solved, see the module docs).
    pub fn new(law: ControlLaw) -> F18FullModel {
        let trim = solve_trim();
        let mut model = F18FullModel {
            law: Law::of(law),
            trim,
            beta_dot_lin: [0.0; 9],
            y_trim: [0.0; 7],
        };
        // Linearise Eq 13c at trim by central differences (V and theta held).
        let h = 1e-6;
        for k in 0..9 {
            let eval = |sign: f64| {
                let (mut s, mut u) = (trim.aircraft, trim.surfaces);
                let e = sign * h;
                match k {
                    0 => s.beta += e,
                    1 => s.alpha += e,
                    2 => s.p += e,
                    3 => s.q += e,
                    4 => s.r += e,
                    5 => s.phi += e,
                    _ => u[k - 6] += e,
                }
                aircraft_rates(&s, &u, trim.rho)[1]
            };
            model.beta_dot_lin[k] = (eval(1.0) - eval(-1.0)) / (2.0 * h);
        }
        model.y_trim = model.measurements(&trim.aircraft, &trim.surfaces);
        model
    }

    /// The solved trim point.
    pub fn trim(&self) -> Trim {
        self.trim
    }

    /// `y` (physical, before subtracting the trim values) at state `s` and surfaces `u`.
    fn measurements(&self, s: &Aircraft, u: &Surfaces) -> [f64; 7] {
        let cy = coefficients(s, u)[3];
        let qbar = 0.5 * self.trim.rho * s.v * s.v;
        let t = &self.trim;
        let dx = [
            s.beta - t.aircraft.beta,
            s.alpha - t.aircraft.alpha,
            s.p - t.aircraft.p,
            s.q - t.aircraft.q,
            s.r - t.aircraft.r,
            s.phi - t.aircraft.phi,
            u[0] - t.surfaces[0],
            u[1] - t.surfaces[1],
            u[2] - t.surfaces[2],
        ];
        let bdl: f64 = self.beta_dot_lin.iter().zip(dx).map(|(a, b)| a * b).sum();
        [
            qbar * S * cy / (MASS * G),
            s.p,
            s.r,
            s.alpha,
            s.beta,
            s.q,
            bdl,
        ]
    }

    /// The aircraft, the controller state and the surfaces at deviation `x`.
    fn close_loop(&self, x: &[f64]) -> (Aircraft, f64, Surfaces, [f64; 7]) {
        let t = &self.trim;
        let a = &t.aircraft;
        let s = Aircraft {
            beta: a.beta + x[0],
            alpha: a.alpha + x[1],
            p: a.p + x[2],
            q: a.q + x[3],
            r: a.r + x[4],
            phi: a.phi + x[5],
            v: a.v + x[7],
            theta: a.theta + x[8],
        };
        let xc = x[6];
        // y is affine in the surfaces: y = y0 + J du.
        let dev = |u: &Surfaces| {
            let y = self.measurements(&s, u);
            std::array::from_fn::<f64, 7, _>(|i| y[i] - self.y_trim[i])
        };
        let y0 = dev(&t.surfaces);
        let mut lhs = SMatrix::<f64, 3, 3>::identity();
        let mut rhs = SVector::<f64, 3>::zeros();
        for i in 0..3 {
            rhs[i] =
                -(self.law.cc[i] * xc) - (0..7).map(|k| self.law.dc[i][k] * y0[k]).sum::<f64>();
        }
        for j in 0..3 {
            let mut u = t.surfaces;
            u[j] += 1.0;
            let yj = dev(&u);
            for i in 0..3 {
                lhs[(i, j)] += (0..7)
                    .map(|k| self.law.dc[i][k] * (yj[k] - y0[k]))
                    .sum::<f64>();
            }
        }
        let du = lhs.lu().solve(&rhs).unwrap_or_else(SVector::zeros);
        let u = [
            t.surfaces[0] + du[0],
            t.surfaces[1] + du[1],
            t.surfaces[2] + du[2],
        ];
        (s, xc, u, dev(&u))
    }
}

impl Dynamics for F18FullModel {
    fn dim(&self) -> usize {
        9
    }

    fn rhs(&self, x: &[f64], dx: &mut [f64]) {
        let (s, xc, u, y) = self.close_loop(x);
        let f = aircraft_rates(&s, &u, self.trim.rho);
        let xc_dot = self.law.ac * xc + (0..7).map(|k| self.law.bc[k] * y[k]).sum::<f64>();
        // [V', beta', alpha', p', q', r', phi', theta'] into the state order.
        dx.copy_from_slice(&[f[1], f[2], f[3], f[4], f[5], f[6], xc_dot, f[0], f[7]]);
    }
}

/// Solves the trim of 003 Eq 19: beta = 0, phi = 35 deg, V = 350 ft/s, alpha = 20.17 deg
/// and thrust 14,500 lbf given; unknowns the density, theta, the turn rate w (p = -w sin
/// theta, q = w sin phi cos theta, r = w cos phi cos theta) and the three surfaces, so that
/// V', beta', alpha', p', q', r' vanish (phi' and theta' vanish by the turn kinematics).
/// Newton's method from Eq 19's printed values, with a finite-difference Jacobian.
fn solve_trim() -> Trim {
    let (v, alpha, phi) = (350.0, 20.17 * DEG, 35.0 * DEG);
    let state = |z: &SVector<f64, 6>| {
        let (theta, w) = (z[1], z[2]);
        let s = Aircraft {
            v,
            beta: 0.0,
            alpha,
            p: -w * theta.sin(),
            q: w * phi.sin() * theta.cos(),
            r: w * phi.cos() * theta.cos(),
            phi,
            theta,
        };
        (s, [z[3], z[4], z[5]], z[0])
    };
    let residual = |z: &SVector<f64, 6>| {
        let (s, u, rho) = state(z);
        let f = aircraft_rates(&s, &u, rho);
        SVector::<f64, 6>::from_fn(|i, _| f[i])
    };
    let mut z = SVector::<f64, 6>::from_column_slice(&[
        0.00107,
        18.69 * DEG,
        3.378 * DEG,
        -0.4383 * DEG,
        -1.352 * DEG,
        -4.449 * DEG,
    ]);
    for _ in 0..50 {
        let r0 = residual(&z);
        if r0.amax() < 1e-13 {
            break;
        }
        let mut jac = SMatrix::<f64, 6, 6>::zeros();
        for j in 0..6 {
            let h = 1e-7 * z[j].abs().max(1e-4);
            let mut zp = z;
            zp[j] += h;
            let col = (residual(&zp) - r0) / h;
            jac.set_column(j, &col);
        }
        match jac.lu().solve(&r0) {
            Some(step) => z -= step,
            None => break,
        }
    }
    let (aircraft, surfaces, rho) = state(&z);
    Trim {
        aircraft,
        surfaces,
        rho,
    }
}

/// Jacobian at trim of the 7-state closed loop `[beta, alpha, p, q, r, phi, x_c]` with V and
/// theta held at trim (003's reduction before its polynomial fit), row-major, by central
/// differences.
pub fn reduced_linearization(m: &F18FullModel) -> Vec<f64> {
    let h = 1e-6;
    let mut jac = vec![0.0; 49];
    for j in 0..7 {
        let eval = |sign: f64| {
            let mut x = [0.0; 9];
            x[j] = sign * h;
            let mut dx = [0.0; 9];
            m.rhs(&x, &mut dx);
            dx
        };
        let (plus, minus) = (eval(1.0), eval(-1.0));
        for i in 0..7 {
            jac[i * 7 + j] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
    jac
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trim_is_an_equilibrium_and_matches_eq_19() {
        let m = F18FullModel::new(ControlLaw::Baseline);
        let t = m.trim();
        let mut dx = [0.0; 9];
        m.rhs(&[0.0; 9], &mut dx);
        assert!(dx.iter().all(|d| d.abs() < 1e-9), "{dx:?}");
        let a = &t.aircraft;
        // Eq 19 (theta 18.69 deg, p -1.083, q 1.855, r 2.634 deg/s, surfaces -0.4383,
        // -1.352, -4.449 deg) and 25,000 ft standard density. Solved here: theta 18.754,
        // p -1.091, q 1.843, r 2.631, surfaces -0.4391, -1.3518, -4.446, rho 0.0010691.
        // Eq 19's printed rates are not exactly those of a steady turn (p/q would put
        // theta at 18.51 deg), so theta and the rates agree to 0.1 deg and 0.02 deg/s.
        let close = |x: f64, printed: f64, tol: f64| (x / DEG - printed).abs() < tol;
        assert!(close(a.theta, 18.69, 0.1), "theta {}", a.theta / DEG);
        assert!(close(a.p, -1.083, 0.02), "p {}", a.p / DEG);
        assert!(close(a.q, 1.855, 0.02), "q {}", a.q / DEG);
        assert!(close(a.r, 2.634, 0.02), "r {}", a.r / DEG);
        assert!(
            close(t.surfaces[0], -0.4383, 0.01),
            "ail {}",
            t.surfaces[0] / DEG
        );
        assert!(
            close(t.surfaces[1], -1.352, 0.01),
            "rud {}",
            t.surfaces[1] / DEG
        );
        assert!(
            close(t.surfaces[2], -4.449, 0.01),
            "stab {}",
            t.surfaces[2] / DEG
        );
        assert!((t.rho / 0.0010663 - 1.0).abs() < 0.01, "rho {}", t.rho);
    }

    #[test]
    fn linearization_matches_the_cubic_fit() {
        // Baseline: every entry of the Jacobian at trim agrees with 003's cubic fit (whose
        // linear part is the linearisation of its model, 003 Sec V.A) within 1% or 0.01.
        let full = reduced_linearization(&F18FullModel::new(ControlLaw::Baseline));
        let lin = crate::f18::f18_model(ControlLaw::Baseline).linearization();
        for (k, (a, b)) in full.iter().zip(&lin).enumerate() {
            assert!(
                (a - b).abs() <= 0.01 + 0.01 * b.abs(),
                "A[{}][{}]: full {a}, cubic fit {b}",
                k / 7,
                k % 7
            );
        }
        // Revised, as printed: the aileron row disagrees (module docs), the rest agrees.
        let full = reduced_linearization(&F18FullModel::new(ControlLaw::Revised));
        let lin = crate::f18::f18_model(ControlLaw::Revised).linearization();
        assert!((full[2 * 7 + 4] - lin[2 * 7 + 4]).abs() > 1.0);
        for row in [1, 3, 5, 6] {
            for j in 0..7 {
                let (a, b) = (full[row * 7 + j], lin[row * 7 + j]);
                assert!(
                    (a - b).abs() <= 0.01 + 0.01 * b.abs(),
                    "A[{row}][{j}]: {a} vs {b}"
                );
            }
        }
    }
}
