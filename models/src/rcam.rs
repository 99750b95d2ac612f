//! The RCAM pitch axis of seed 001: the GARTEUR Robust Civil Aircraft Model's longitudinal
//! rigid body (constants and aerodynamics from `../shared/rcam/README.md`), closed by a
//! linear dynamic-inversion (DI) pitch controller of our own design (001 does not publish
//! its controller), and turned into polynomial models by least-squares fits over a box, as
//! 003 Sec V.A does for the F/A-18.
//!
//! **Physical model.** States `q` (rad/s), `V` (m/s), `alpha` (rad), `theta` (rad); inputs
//! the tail angle `delta_t` (rad) and the throttle `delta_th` (rad, thrust per engine
//! `delta_th m g`). Wind-axis equations, linear lift region (alpha <= 14.5 deg), air density
//! held constant at `rho = 2 qbar / V_tr^2` (001's `qbar = 4470.29 Pa`; at `V_tr = 90 m/s`
//! this is 1.104 kg/m^3, not RCAM's 1.225). Moments are transferred to the centre of gravity
//! with the arm in body axes (the `Fm` frame has x aft and z up: both signs flip).
//!
//! **Controller** (designed at the trim of each model, nominal `X_cg = 0.23 cbar`). Pitch
//! angle error `e = theta - theta_trim`, integral `eta2' = e`, commanded rate
//! `q_c = -k_theta e - k_i eta2`, desired pitch acceleration filtered by `eta1' = (k_q (q_c -
//! q) - eta1) / tau`, and the linear inversion `delta_t = delta_t,trim + (eta1 - M_q q -
//! M_alpha (alpha - alpha_trim)) / M_delta` with the short-period derivatives at trim. The
//! throttle stays at trim. The gains place the linear pitch loop at `-6, -2, -1 +- 0.7i`.
//!
//! **Polynomial models** (shifted coordinates, the trim at the origin): cubic least-squares
//! fits of `qdot`, `alphadot` (and `Vdot`) over the validity box; `thetadot = q` and the
//! controller are linear and exact. With an uncertain `X_cg` the trim moves (001 Eq 4); the
//! fit is made in coordinates shifted to the trim *at each `X_cg`* with a basis that has no
//! term free of the states, so that the origin is an exact equilibrium for every `X_cg`.

use crate::linear::least_squares;
use crate::model::{newton, Interval, PolyModel, Published, Shape, StateInfo};
use crate::mono::Mono;
use crate::parametric::{fix_params, state_degree, ParametricModel, UncertainParam};
use crate::poly::Poly;

/// Mass (kg).
pub const MASS: f64 = 120_000.0;
/// Mean aerodynamic chord (m).
pub const CBAR: f64 = 6.6;
/// Wing-body to tail aerodynamic centre (m).
pub const L_T: f64 = 24.8;
/// Wing area (m^2).
pub const S: f64 = 260.0;
/// Tail area (m^2).
pub const S_T: f64 = 64.0;
/// Aerodynamic centre, x in `Fm` (fraction of cbar).
pub const X_AC: f64 = 0.12;
/// Centre of gravity, z in `Fm` (fraction of cbar).
pub const Z_CG: f64 = 0.10;
/// Engine application point, z in `Fm` (m; x aft, z up).
pub const Z_ENGINE: f64 = -1.9;
/// Pitch inertia (kg m^2).
pub const I_YY: f64 = 64.0 * MASS;
/// Gravity (m/s^2).
pub const G: f64 = 9.81;
/// Zero-lift angle of attack of the wing-body (rad).
pub const ALPHA_L0: f64 = -11.5 * std::f64::consts::PI / 180.0;
/// 001's dynamic pressure (Pa).
pub const QBAR: f64 = 4470.29;
/// Nominal centre of gravity, x in `Fm` (fraction of cbar), and 001's interval.
pub const XCG_NOMINAL: f64 = 0.23;
/// Lower end of 001's `X_cg` interval (cbar).
pub const XCG_LO: f64 = 0.15;
/// Upper end of 001's `X_cg` interval (cbar).
pub const XCG_HI: f64 = 0.31;

/// Longitudinal rigid-body state (physical units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Longitudinal {
    /// Pitch rate (rad/s).
    pub q: f64,
    /// Airspeed (m/s).
    pub v: f64,
    /// Angle of attack (rad).
    pub alpha: f64,
    /// Pitch angle (rad).
    pub theta: f64,
}

/// Aerodynamic coefficients `(CL, CD, Cm about the aerodynamic centre)` at `alpha` (rad),
/// `q` (rad/s), `v` (m/s) and tail angle `delta_t` (rad); linear lift region.
pub fn aero_coefficients(alpha: f64, q: f64, v: f64, delta_t: f64) -> (f64, f64, f64) {
    let eps = 0.25 * (alpha - ALPHA_L0);
    let alpha_t = alpha - eps + delta_t + 1.3 * q * L_T / v;
    let cl = 5.5 * (alpha - ALPHA_L0) + 3.1 * (S_T / S) * alpha_t;
    let cd = 0.13 + 0.07 * (5.5 * alpha + 0.654).powi(2);
    let k = 3.1 * S_T * L_T / (S * CBAR);
    let cm = -0.59
        - k * (alpha - eps)
        - 4.03 * (S_T * L_T * L_T / (S * CBAR * CBAR)) * (CBAR / v) * q
        - k * delta_t;
    (cl, cd, cm)
}

/// Pitching-moment coefficient about the centre of gravity at `x_cg` (cbar) for the
/// aerodynamic forces alone (no thrust), at `q = 0`.
pub fn cm_cg(alpha: f64, v: f64, delta_t: f64, x_cg: f64) -> f64 {
    let (cl, cd, cm) = aero_coefficients(alpha, 0.0, v, delta_t);
    let (fx, fz) = body_force_coefficients(alpha, cl, cd);
    cm + (Z_CG * fx - (x_cg - X_AC) * fz)
}

/// Aerodynamic force coefficients in body axes `(CX, CZ)` (x forward, z down).
fn body_force_coefficients(alpha: f64, cl: f64, cd: f64) -> (f64, f64) {
    let (sa, ca) = alpha.sin_cos();
    (-cd * ca + cl * sa, -cd * sa - cl * ca)
}

/// Rigid-body derivatives `[qdot, Vdot, alphadot, thetadot]` for tail angle `delta_t`,
/// throttle `delta_th` (rad), centre of gravity `x_cg` (cbar) and density `rho` (kg/m^3).
pub fn rigid_body(s: &Longitudinal, delta_t: f64, delta_th: f64, x_cg: f64, rho: f64) -> [f64; 4] {
    let qbar = 0.5 * rho * s.v * s.v;
    let (cl, cd, cm) = aero_coefficients(s.alpha, s.q, s.v, delta_t);
    let (cx, cz) = body_force_coefficients(s.alpha, cl, cd);
    let thrust = 2.0 * delta_th * MASS * G;
    // Arms from the centre of gravity in body axes (Fm x aft, z up: both flip).
    let (dx_ac, dz_ac) = ((x_cg - X_AC) * CBAR, Z_CG * CBAR);
    let dz_engine = -Z_ENGINE + Z_CG * CBAR;
    let m_aero = qbar * S * (CBAR * cm + dz_ac * cx - dx_ac * cz);
    let qdot = (m_aero + dz_engine * thrust) / I_YY;
    let (sa, ca) = s.alpha.sin_cos();
    let gamma = s.theta - s.alpha;
    let lift = qbar * S * cl;
    let drag = qbar * S * cd;
    let vdot = (thrust * ca - drag - MASS * G * gamma.sin()) / MASS;
    let alphadot = s.q + (-thrust * sa - lift + MASS * G * gamma.cos()) / (MASS * s.v);
    [qdot, vdot, alphadot, s.q]
}

/// A level-flight trim: `alpha = theta`, `q = 0`, and the inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trim {
    /// Airspeed (m/s).
    pub v: f64,
    /// Air density (kg/m^3).
    pub rho: f64,
    /// Angle of attack = pitch angle (rad).
    pub alpha: f64,
    /// Tail angle (rad).
    pub delta_t: f64,
    /// Throttle (rad).
    pub delta_th: f64,
}

/// Level-flight trim at airspeed `v` with the density that gives 001's dynamic pressure, for
/// the centre of gravity `x_cg` (cbar).
pub fn level_trim(v: f64, x_cg: f64) -> Trim {
    let rho = 2.0 * QBAR / (v * v);
    let g = |u: &[f64]| {
        let s = Longitudinal {
            q: 0.0,
            v,
            alpha: u[0],
            theta: u[0],
        };
        let d = rigid_body(&s, u[1], u[2], x_cg, rho);
        vec![d[0], d[1], d[2]]
    };
    let (u, _) = newton(g, &[0.01, -0.1, 0.08], 1e-13, 80);
    Trim {
        v,
        rho,
        alpha: u[0],
        delta_t: u[1],
        delta_th: u[2],
    }
}

/// The dynamic-inversion pitch controller (see the module documentation), designed at a
/// trim.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiController {
    /// The design trim (nominal centre of gravity).
    pub trim: Trim,
    /// `d qdot / d q` at trim (1/s).
    pub m_q: f64,
    /// `d qdot / d alpha` at trim (1/s^2).
    pub m_alpha: f64,
    /// `d qdot / d delta_t` at trim (1/s^2).
    pub m_delta: f64,
    /// Filter time constant of the desired pitch acceleration (s).
    pub tau: f64,
    /// Rate gain (1/s).
    pub k_q: f64,
    /// Pitch-angle gain (1/s).
    pub k_theta: f64,
    /// Integral gain (1/s^2).
    pub k_i: f64,
}

impl DiController {
    /// Designs the controller at the level trim for airspeed `v`, nominal centre of gravity.
    pub fn design(v: f64) -> DiController {
        let trim = level_trim(v, XCG_NOMINAL);
        let qdot = |q: f64, alpha: f64, dt: f64| {
            let s = Longitudinal {
                q,
                v,
                alpha,
                theta: trim.alpha,
            };
            rigid_body(&s, dt, trim.delta_th, XCG_NOMINAL, trim.rho)[0]
        };
        let h = 1e-6;
        let (a, d) = (trim.alpha, trim.delta_t);
        let m_q = (qdot(h, a, d) - qdot(-h, a, d)) / (2.0 * h);
        let m_alpha = (qdot(0.0, a + h, d) - qdot(0.0, a - h, d)) / (2.0 * h);
        let m_delta = (qdot(0.0, a, d + h) - qdot(0.0, a, d - h)) / (2.0 * h);
        // tau s^4 + s^3 + k_q s^2 + k_q k_theta s + k_q k_i = (s+6)(s+2)(s^2 + 2s + 1.49) tau.
        let tau = 0.1;
        let (c2, c1, c0) = (29.49, 35.92, 17.88);
        let k_q = c2 * tau;
        DiController {
            trim,
            m_q,
            m_alpha,
            m_delta,
            tau,
            k_q,
            k_theta: c1 * tau / k_q,
            k_i: c0 * tau / k_q,
        }
    }

    /// Closed-loop derivatives of `[q, V, alpha, theta, eta1, eta2]` (physical units) at
    /// centre of gravity `x_cg` (cbar). With `hold_speed` the airspeed derivative is 0 (the
    /// short-period model).
    pub fn closed_loop(&self, x: &[f64; 6], x_cg: f64, hold_speed: bool) -> [f64; 6] {
        let [q, v, alpha, theta, eta1, eta2] = *x;
        let t = &self.trim;
        let delta_t =
            t.delta_t + (eta1 - self.m_q * q - self.m_alpha * (alpha - t.alpha)) / self.m_delta;
        let s = Longitudinal { q, v, alpha, theta };
        let d = rigid_body(&s, delta_t, t.delta_th, x_cg, t.rho);
        let e = theta - t.alpha;
        let q_c = -self.k_theta * e - self.k_i * eta2;
        [
            d[0],
            if hold_speed { 0.0 } else { d[1] },
            d[2],
            d[3],
            (self.k_q * (q_c - q) - eta1) / self.tau,
            e,
        ]
    }

    /// Equilibrium `[q, V, alpha, theta, eta1, eta2]` of the closed loop at `x_cg` (cbar)
    /// with the airspeed held at the design speed (the short-period model): `q = 0`, `theta`
    /// at its trim (integral action), `alpha` and `eta2` by Newton.
    pub fn short_period_equilibrium(&self, x_cg: f64) -> [f64; 6] {
        let t = &self.trim;
        let point = |u: &[f64]| [0.0, t.v, u[0], t.alpha, -self.k_q * self.k_i * u[1], u[1]];
        let g = |u: &[f64]| {
            let d = self.closed_loop(&point(u), x_cg, true);
            vec![d[0], d[2]]
        };
        let (u, _) = newton(g, &[t.alpha, 0.0], 1e-14, 80);
        point(&u)
    }

    /// Equilibrium of the 6-state closed loop at `x_cg` (cbar): `q = 0`, `theta` at its trim,
    /// and `V`, `alpha`, `eta2` by Newton (the airspeed settles where the held throttle
    /// balances the drag).
    pub fn longitudinal_equilibrium(&self, x_cg: f64) -> [f64; 6] {
        let t = &self.trim;
        let point = |u: &[f64]| [0.0, u[0], u[1], t.alpha, -self.k_q * self.k_i * u[2], u[2]];
        let g = |u: &[f64]| {
            let d = self.closed_loop(&point(u), x_cg, false);
            vec![d[0], d[1], d[2]]
        };
        let (u, _) = newton(g, &[t.v, t.alpha, 0.0], 1e-12, 80);
        point(&u)
    }

    /// The closed-loop equilibrium of `variant` at `x_cg` (cbar).
    pub fn equilibrium(&self, variant: Variant, x_cg: f64) -> [f64; 6] {
        match variant {
            Variant::ShortPeriod => self.short_period_equilibrium(x_cg),
            Variant::Longitudinal => self.longitudinal_equilibrium(x_cg),
        }
    }
}

/// Half-widths of the validity box in shifted coordinates: `q` (rad/s), `V` (fraction of
/// the trim speed), `alpha` (rad), `theta` (rad), `eta1` (rad/s^2), `eta2` (rad s).
pub const BOX_HALF_WIDTHS: [f64; 6] = [0.5, 0.3, 0.2, 0.5, 2.0, 2.0];

/// Degree of the least-squares fits.
pub const FIT_DEGREE: u32 = 3;

/// Deterministic pseudo-random numbers in [0, 1) for the fit samples.
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// Least-squares fit of `target` over `samples` (points in `nvars` variables) with the
/// monomials of degree 1..=`FIT_DEGREE` whose degree in the first `n` variables is at least
/// 1 (no term free of the states, so the fit vanishes at the origin for every parameter).
fn fit(samples: &[Vec<f64>], target: &[f64], nvars: usize, n: usize) -> Poly {
    let basis: Vec<Mono> = Mono::all_up_to(nvars, 1, FIT_DEGREE)
        .into_iter()
        .filter(|m| state_degree(*m, n) >= 1)
        .collect();
    let cols = basis.len();
    let mut a = Vec::with_capacity(samples.len() * cols);
    for x in samples {
        a.extend(basis.iter().map(|m| m.eval(x)));
    }
    let c = least_squares(&a, samples.len(), cols, target);
    let mut p = Poly::zero(nvars);
    for (m, ci) in basis.iter().zip(c) {
        // Coefficients at round-off level (the exactly linear parts fitted by a cubic basis)
        // are dropped.
        if ci.abs() > 1e-12 {
            p.add_term(*m, ci);
        }
    }
    p
}

/// Which RCAM pitch-axis model to build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Variant {
    /// 5 states `[q, alpha, theta, eta1, eta2]`, airspeed held (001 Sec III).
    ShortPeriod,
    /// 6 states `[q, V, alpha, theta, eta1, eta2]` (001 Sec IV).
    Longitudinal,
}

/// The states of a variant, as indices into `[q, V, alpha, theta, eta1, eta2]`.
fn state_indices(variant: Variant) -> Vec<usize> {
    match variant {
        Variant::ShortPeriod => vec![0, 2, 3, 4, 5],
        Variant::Longitudinal => vec![0, 1, 2, 3, 4, 5],
    }
}

/// Builds the polynomial model (and, with `uncertain_xcg`, the parametric one) of `variant`
/// at trim speed `v_trim` (m/s). Returns the nominal model and the parametric model.
fn build(
    variant: Variant,
    v_trim: f64,
    uncertain_xcg: bool,
) -> (PolyModel, Option<ParametricModel>) {
    let ctl = DiController::design(v_trim);
    let idx = state_indices(variant);
    let n = idx.len();
    let m = usize::from(uncertain_xcg);
    let nv = n + m;
    let hold = variant == Variant::ShortPeriod;
    let half: Vec<f64> = idx
        .iter()
        .map(|&i| {
            if i == 1 {
                BOX_HALF_WIDTHS[1] * v_trim
            } else {
                BOX_HALF_WIDTHS[i]
            }
        })
        .collect();
    let xcg_c = 0.5 * (XCG_LO + XCG_HI);
    let xcg_r = 0.5 * (XCG_HI - XCG_LO);
    // Equilibria on a grid of the normalised parameter (one per sample group).
    let groups: Vec<f64> = if uncertain_xcg {
        (0..=20).map(|k| -1.0 + 0.1 * k as f64).collect()
    } else {
        vec![(XCG_NOMINAL - xcg_c) / xcg_r]
    };
    let nominal_eq = ctl.short_period_equilibrium(XCG_NOMINAL);
    let mut rng = 0x05ee_d001_u64;
    let per_group = if uncertain_xcg { 400 } else { 4000 };
    let mut samples = Vec::new();
    let mut targets: Vec<Vec<f64>> = vec![Vec::new(); 3];
    let mut trims = Vec::new();
    for &u in &groups {
        let x_cg = xcg_c + xcg_r * u;
        let eq = if uncertain_xcg {
            ctl.equilibrium(variant, x_cg)
        } else {
            nominal_eq
        };
        trims.push((u, eq));
        for _ in 0..per_group {
            let dx: Vec<f64> = half
                .iter()
                .map(|h| h * (2.0 * lcg(&mut rng) - 1.0))
                .collect();
            let mut full = eq;
            for (k, &i) in idx.iter().enumerate() {
                full[i] += dx[k];
            }
            let d = ctl.closed_loop(&full, x_cg, hold);
            targets[0].push(d[0]);
            targets[1].push(d[1]);
            targets[2].push(d[2]);
            let mut point = dx;
            if uncertain_xcg {
                point.push(u);
            }
            samples.push(point);
        }
    }
    let qdot = fit(&samples, &targets[0], nv, n);
    // The short-period model holds the airspeed: its Vdot is not fitted (not a state).
    let vdot = if hold {
        Poly::zero(nv)
    } else {
        fit(&samples, &targets[1], nv, n)
    };
    let alphadot = fit(&samples, &targets[2], nv, n);
    // Exact linear parts, in the order of idx.
    let var = |i: usize| {
        let k = idx.iter().position(|&j| j == i).expect("state present");
        Poly::var(nv, k)
    };
    let theta_dot = var(0);
    let eta2_dot = var(3);
    let eta1_dot = (&(&var(3).scale(-ctl.k_q * ctl.k_theta) - &var(5).scale(ctl.k_q * ctl.k_i))
        - &(&var(0).scale(ctl.k_q) + &var(4)))
        .scale(1.0 / ctl.tau);
    let f: Vec<Poly> = idx
        .iter()
        .map(|&i| match i {
            0 => qdot.clone(),
            1 => vdot.clone(),
            2 => alphadot.clone(),
            3 => theta_dot.clone(),
            4 => eta1_dot.clone(),
            _ => eta2_dot.clone(),
        })
        .collect();
    let names = ["q", "V", "alpha", "theta", "eta1", "eta2"];
    let units = ["rad/s", "m/s", "rad", "rad", "rad/s^2", "rad s"];
    let states: Vec<StateInfo> = idx
        .iter()
        .map(|&i| StateInfo::new(names[i], units[i], nominal_eq[i]))
        .collect();
    let validity: Vec<Interval> = idx
        .iter()
        .zip(&half)
        .map(|(&i, h)| Interval {
            lo: nominal_eq[i] - h,
            hi: nominal_eq[i] + h,
        })
        .collect();
    // 001's spherical domain: x'x in the states' units, with the airspeed in units of
    // 100 m/s (001 Sec IV normalises it so).
    let sphere: Vec<f64> = idx
        .iter()
        .map(|&i| if i == 1 { 100.0 } else { 1.0 })
        .collect();
    let (name, description, published) = match variant {
        Variant::ShortPeriod => (
            if uncertain_xcg { "rcam-sp-xcg" } else { "rcam-sp" },
            "RCAM pitch axis, short period with DI controller: q, alpha, theta, eta1, eta2 (airspeed held)",
            vec![
                Published {
                    key: "gamma_sphere_nominal".into(),
                    value: 5.18,
                    source: "001 Sec III.A (different controller)".into(),
                },
                Published {
                    key: "gamma_sphere_xcg".into(),
                    value: 3.92,
                    source: "001 Sec III.B (different controller)".into(),
                },
            ],
        ),
        Variant::Longitudinal => (
            if uncertain_xcg { "rcam-long-xcg" } else { "rcam-long" },
            "RCAM pitch axis, short period + phugoid with DI controller: q, V, alpha, theta, eta1, eta2",
            vec![Published {
                key: "gamma_sphere".into(),
                value: 0.85,
                source: "001 Sec IV.A at V_tr = 90 m/s (different controller)".into(),
            }],
        ),
    };
    let name = if (v_trim - 90.0).abs() > 1e-9 {
        format!("{name}@{v_trim}")
    } else {
        name.to_string()
    };
    let f_nominal: Vec<Poly> = if uncertain_xcg {
        let u0 = (XCG_NOMINAL - xcg_c) / xcg_r;
        f.iter().map(|p| fix_params(p, n, &[u0])).collect()
    } else {
        f.clone()
    };
    let nominal = PolyModel {
        side: Vec::new(),
        name: name.clone(),
        description: description.into(),
        source: format!(
            "001 Sec II-IV; RCAM data of ../shared/rcam/README.md; our DI controller; cubic least-squares fit over the validity box at V_tr = {v_trim} m/s, qbar = {QBAR} Pa"
        ),
        states,
        held_inputs: vec![crate::model::HeldInput::new(
            "delta_th",
            "rad",
            ctl.trim.delta_th,
        )],
        f: f_nominal,
        // `sphere` (the default): 001's spherical domain. `box`: the ellipsoid inscribed in
        // the validity box (beta >= 1 certifies all of it).
        shapes: vec![
            Shape::from_radii("sphere", &sphere),
            Shape::from_radii("box", &half),
        ],
        validity: Some(validity),
        published,
        kind: crate::model::ModelKind::Polynomial,
    };
    let parametric = uncertain_xcg.then(|| {
        // Physical trim as a quadratic in u (for reports and simulation).
        let trim = idx
            .iter()
            .map(|&i| {
                let rows: Vec<f64> = trims.iter().flat_map(|(u, _)| [1.0, *u, u * u]).collect();
                let b: Vec<f64> = trims.iter().map(|(_, eq)| eq[i]).collect();
                let c = least_squares(&rows, trims.len(), 3, &b);
                Poly::from_terms(1, &[(vec![0], c[0]), (vec![1], c[1]), (vec![2], c[2])])
            })
            .collect();
        ParametricModel {
            nominal: nominal.clone(),
            params: vec![UncertainParam {
                name: "xcg".into(),
                unit: "cbar".into(),
                nominal: XCG_NOMINAL,
                range: Interval {
                    lo: XCG_LO,
                    hi: XCG_HI,
                },
            }],
            f,
            trim,
        }
    });
    (nominal, parametric)
}

/// `rcam-sp`: the 5-state short-period model at `V_tr = 90 m/s`, nominal centre of gravity.
pub fn short_period() -> PolyModel {
    build(Variant::ShortPeriod, 90.0, false).0
}

/// `rcam-sp-xcg`: the 5-state short-period model with `X_cg` in `[0.15, 0.31] cbar`.
pub fn short_period_xcg() -> ParametricModel {
    build(Variant::ShortPeriod, 90.0, true)
        .1
        .expect("parametric model")
}

/// `rcam-long-xcg`: the 6-state model with `X_cg` in `[0.15, 0.31] cbar` (the analysis 001
/// could not run: its solver ran out of memory).
pub fn longitudinal_xcg() -> ParametricModel {
    build(Variant::Longitudinal, 90.0, true)
        .1
        .expect("parametric model")
}

/// `rcam-sp-xcg` (`short_period`) or `rcam-long-xcg` with the controller designed and the
/// model fitted at trim speed `v_trim` (m/s): named `NAME@V`; fixed at a centre of gravity
/// with [`ParametricModel::at`] (`NAME@V[xcg=C]`), for speed x centre-of-gravity envelopes.
pub fn xcg_model_at(short_period: bool, v_trim: f64) -> ParametricModel {
    let variant = if short_period {
        Variant::ShortPeriod
    } else {
        Variant::Longitudinal
    };
    build(variant, v_trim, true).1.expect("parametric model")
}

/// `rcam-long@V`: the 6-state model trimmed at `v_trim` m/s (001 Fig 13 sweeps it).
pub fn longitudinal_at(v_trim: f64) -> PolyModel {
    build(Variant::Longitudinal, v_trim, false).0
}

/// Largest absolute error of a model's fitted right-hand sides against the closed-loop
/// RCAM on `samples` random points of its validity box, relative to the largest |f| there,
/// per state: `(state, max error, max |f|)`.
pub fn fit_error(
    model: &PolyModel,
    variant: Variant,
    v_trim: f64,
    samples: usize,
) -> Vec<(String, f64, f64)> {
    let ctl = DiController::design(v_trim);
    let idx = state_indices(variant);
    let eq = ctl.short_period_equilibrium(XCG_NOMINAL);
    let hold = variant == Variant::ShortPeriod;
    let mut rng = 0x0f17_e440_u64;
    let mut err = vec![0.0f64; idx.len()];
    let mut mag = vec![0.0f64; idx.len()];
    let validity = model.validity.as_ref().expect("RCAM models have a box");
    for _ in 0..samples {
        let dx: Vec<f64> = validity
            .iter()
            .map(|iv| 0.5 * (iv.hi - iv.lo) * (2.0 * lcg(&mut rng) - 1.0))
            .collect();
        let mut full = eq;
        for (k, &i) in idx.iter().enumerate() {
            full[i] += dx[k];
        }
        let exact = ctl.closed_loop(&full, XCG_NOMINAL, hold);
        for (k, &i) in idx.iter().enumerate() {
            let approx = model.f[k].eval(&dx);
            err[k] = err[k].max((approx - exact[i]).abs());
            mag[k] = mag[k].max(exact[i].abs());
        }
    }
    idx.iter()
        .enumerate()
        .map(|(k, _)| (model.states[k].name.clone(), err[k], mag[k]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn static_margin_moves_toward_zero_as_the_cg_moves_aft() {
        // ../shared/rcam/README.md: about -1.9, -1.4, -0.9 per rad at 0.15, 0.23, 0.31 cbar.
        let t = level_trim(90.0, XCG_NOMINAL);
        let slope = |xcg: f64| {
            let h = 1e-6;
            (cm_cg(t.alpha + h, 90.0, t.delta_t, xcg) - cm_cg(t.alpha - h, 90.0, t.delta_t, xcg))
                / (2.0 * h)
        };
        for (xcg, expected) in [(0.15, -1.9), (0.23, -1.4), (0.31, -0.9)] {
            let s = slope(xcg);
            assert!((s - expected).abs() < 0.15, "dCm/dalpha {s} at {xcg}");
        }
    }

    #[test]
    fn trim_and_controller_are_sane() {
        let t = level_trim(90.0, XCG_NOMINAL);
        // Level flight in the linear lift region, tail and throttle within RCAM's limits.
        assert!(t.alpha.abs() < 0.1, "alpha {}", t.alpha);
        assert!((-25f64.to_radians()..=10f64.to_radians()).contains(&t.delta_t));
        assert!((0.5f64.to_radians()..=10f64.to_radians()).contains(&t.delta_th));
        let m = short_period();
        m.validate().unwrap();
        // The linearisation is stable and has the designed pitch-loop poles among its
        // eigenvalues (the DI cancels the short-period dynamics).
        let eig = m.eigenvalues();
        assert!(eig.iter().all(|(re, _)| *re < 0.0), "{eig:?}");
        assert!(
            eig.iter()
                .any(|(re, im)| (re + 6.0).abs() < 0.1 && im.abs() < 1e-6),
            "{eig:?}"
        );
    }

    #[test]
    fn fits_are_accurate_on_fresh_points() {
        let m = short_period();
        for (name, err, mag) in fit_error(&m, Variant::ShortPeriod, 90.0, 2000) {
            assert!(err <= 0.02 * mag.max(1e-9), "{name}: error {err} of {mag}");
        }
    }

    #[test]
    fn uncertain_cg_model_is_exact_at_every_trim() {
        let p = short_period_xcg();
        p.validate().unwrap();
        // Trim moves aft-cg: alpha falls (001 Eq 4 shows the same trend, about -0.0074 rad
        // per metre of cg travel).
        let a_fwd = p.trim_at(&[XCG_LO])[1];
        let a_aft = p.trim_at(&[XCG_HI])[1];
        let slope = (a_aft - a_fwd) / ((XCG_HI - XCG_LO) * CBAR);
        assert!(
            (-0.009..=-0.006).contains(&slope),
            "alpha trim slope {slope} rad/m"
        );
        // The 6-state model's equilibria are exact too.
        let l = longitudinal_xcg();
        l.validate().unwrap();
        let c = DiController::design(90.0);
        for x in [XCG_LO, XCG_HI] {
            let eq = c.longitudinal_equilibrium(x);
            let d = c.closed_loop(&eq, x, false);
            assert!(d.iter().all(|v| v.abs() < 1e-9), "{d:?}");
        }
    }
}
