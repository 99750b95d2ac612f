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
use crate::nonpoly::FieldError;
use crate::ring::{Elementary, Ring};
use crate::sim::Dynamics;
use nalgebra::{Matrix3, SMatrix, SVector};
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

/// The aircraft state in any arithmetic ([`Ring`]): the equations below are written once
/// and evaluated in numbers (simulation) and in interval Taylor series (the rigorous
/// expansion of `f18-baseline-exact`).
#[derive(Clone)]
struct Air<R> {
    v: R,
    beta: R,
    alpha: R,
    p: R,
    q: R,
    r: R,
    phi: R,
    theta: R,
}

impl Air<f64> {
    fn of(s: &Aircraft) -> Air<f64> {
        Air {
            v: s.v,
            beta: s.beta,
            alpha: s.alpha,
            p: s.p,
            q: s.q,
            r: s.r,
            phi: s.phi,
            theta: s.theta,
        }
    }
}

/// The functions of the state the equations use: sines and cosines of alpha, beta, phi and
/// theta, and the quotients `1/V`, `1/cos beta`, `1/cos theta`.
struct Trig<R> {
    sa: R,
    ca: R,
    sb: R,
    cb: R,
    sp: R,
    cp: R,
    st: R,
    ct: R,
    inv_v: R,
    inv_cb: R,
    inv_ct: R,
}

impl<R: Elementary> Trig<R> {
    fn of(s: &Air<R>) -> Result<Trig<R>, FieldError> {
        let (cb, ct) = (s.beta.cos(), s.theta.cos());
        Ok(Trig {
            sa: s.alpha.sin(),
            ca: s.alpha.cos(),
            sb: s.beta.sin(),
            inv_cb: cb.recip("1/cos(beta)")?,
            cb,
            sp: s.phi.sin(),
            cp: s.phi.cos(),
            st: s.theta.sin(),
            inv_ct: ct.recip("1/cos(theta)")?,
            ct,
            inv_v: s.v.recip("1/V")?,
        })
    }
}

/// `C_Y = cy_beta(alpha) beta + cy_da(alpha) da + cy_dr(alpha) dr` (003 Appendix A), as its
/// three parts: the surface terms are what makes the measurements depend on the surfaces.
fn side_force_parts<R: Ring>(s: &Air<R>) -> [R; 3] {
    let a = &s.alpha;
    [
        a.horner(&[-0.1926, 0.2654, -0.7344]).mul(&s.beta),
        a.horner(&[-0.8500, 1.5317, -0.2403, -0.1656]),
        a.horner(&[0.9351, -1.6921, 0.4082, 0.2054]),
    ]
}

/// Aerodynamic coefficients `(C_m, C_l, C_n, C_Y, C_L, C_D)` of 003 Appendix A.
fn coefficients<R: Elementary>(s: &Air<R>, u: &[R; 3], t: &Trig<R>) -> [R; 6] {
    let a = &s.alpha;
    let [da, dr, ds] = u;
    let c2v = t.inv_v.scale(CBAR / 2.0);
    let b2v = t.inv_v.scale(B / 2.0);
    let cm = a
        .horner(&[-1.2897, 0.5110, -0.0866])
        .add(&a.horner(&[0.9338, -0.3245, -0.9051]).mul(ds))
        .add(
            &c2v.mul(&a.horner(&[64.7190, -68.5641, 10.9921, -4.1186]))
                .mul(&s.q),
        );
    let cl = a
        .horner(&[-1.6196, 2.3843, -0.3620, -0.4153, -0.0556])
        .mul(&s.beta)
        .add(&a.horner(&[0.1989, -0.2646, -0.0516, 0.1424]).mul(da))
        .add(&a.horner(&[-0.0274, 0.0083, 0.0014, 0.0129]).mul(dr))
        .add(&b2v.mul(&a.horner(&[0.2377, -0.3540])).mul(&s.p))
        .add(&b2v.mul(&a.horner(&[-1.0871, 0.7804, 0.1983])).mul(&s.r));
    let cn = a
        .horner(&[-0.3816, 0.0329, 0.0885])
        .mul(&s.beta)
        .add(
            &a.horner(&[0.3899, -0.8980, 0.5564, -0.0176, -0.0780])
                .mul(dr),
        )
        .add(&a.horner(&[0.2694, -0.3413, 0.0584, 0.0104]).mul(da))
        .add(&b2v.mul(&a.horner(&[-0.0881, 0.0792])).mul(&s.p))
        .add(&b2v.mul(&a.horner(&[-0.1307, -0.4326])).mul(&s.r));
    let [cy_beta, cy_da, cy_dr] = side_force_parts(s);
    let cy = cy_beta.add(&cy_da.mul(da)).add(&cy_dr.mul(dr));
    let c_lift = a
        .horner(&[1.1645, -5.4246, 5.6770, -0.0204])
        .mul(&s.beta.scale(2.0 / 3.0).cos())
        .add(&a.horner(&[2.1852, -2.6975, 0.4055, 0.5725]).mul(ds));
    let cd = a
        .horner(&[1.4610, -5.7341, 6.3971, -0.1995, -1.4994])
        .mul(&t.cb)
        .add(&a.constant_like(1.5036))
        .add(&a.horner(&[-3.8578, 4.2360, -0.2739, 0.0366]).mul(ds));
    [cm, cl, cn, cy, c_lift, cd]
}

/// The inverse of the inertia tensor of Table 1 (003 Eq 14), row-major.
fn inverse_inertia() -> [[f64; 3]; 3] {
    let inertia = Matrix3::new(IXX, 0.0, -IXZ, 0.0, IYY, 0.0, -IXZ, 0.0, IZZ);
    let inv = inertia
        .try_inverse()
        .unwrap_or_else(|| unreachable!("the inertia tensor of Table 1 is invertible"));
    std::array::from_fn(|i| std::array::from_fn(|j| inv[(i, j)]))
}

/// `[V', beta', alpha', p', q', r', phi', theta']` of 003 Eqs 12-14 at air density `rho`
/// (slug/ft^3), thrust at trim.
fn rates<R: Elementary>(s: &Air<R>, u: &[R; 3], rho: f64, t: &Trig<R>) -> [R; 8] {
    let [cm, cl, cn, cy, c_lift, cd] = coefficients(s, u, t);
    let qbar_s = s.v.mul(&s.v).scale(0.5 * rho * S);
    let (drag, lift, side) = (qbar_s.mul(&cd), qbar_s.mul(&c_lift), qbar_s.mul(&cy));
    let (m, tm) = (MASS, THRUST / MASS);
    let Trig {
        sa,
        ca,
        sb,
        cb,
        sp,
        cp,
        st,
        ct,
        inv_v,
        inv_cb,
        inv_ct,
    } = t;
    let inv_vcb = inv_v.mul(inv_cb);
    let v_dot = drag
        .mul(cb)
        .sub(&side.mul(sb))
        .scale(-1.0 / m)
        .add(
            &cp.mul(ct)
                .mul(sa)
                .mul(cb)
                .add(&sp.mul(ct).mul(sb))
                .sub(&st.mul(ca).mul(cb))
                .scale(G),
        )
        .add(&ca.mul(cb).scale(tm));
    let alpha_dot = lift
        .mul(&inv_vcb)
        .scale(-1.0 / m)
        .add(&s.q)
        .sub(&sb.mul(inv_cb).mul(&s.p.mul(ca).add(&s.r.mul(sa))))
        .add(&inv_vcb.mul(&cp.mul(ct).mul(ca).add(&sa.mul(st))).scale(G))
        .sub(&sa.mul(&inv_vcb).scale(tm));
    let beta_dot = side
        .mul(cb)
        .add(&drag.mul(sb))
        .mul(inv_v)
        .scale(1.0 / m)
        .add(&s.p.mul(sa))
        .sub(&s.r.mul(ca))
        .add(&inv_v.mul(cb).mul(sp).mul(ct).scale(G))
        .add(
            &sb.mul(inv_v).mul(
                &ca.mul(st)
                    .scale(G)
                    .sub(&sa.mul(cp).mul(ct).scale(G))
                    .add(&ca.scale(tm)),
            ),
        );
    let qs = qbar_s;
    let moments = [
        qs.mul(&cl).scale(B),
        qs.mul(&cm).scale(CBAR),
        qs.mul(&cn).scale(B),
    ];
    // w x (I w), with I w = [IXX p - IXZ r, IYY q, -IXZ p + IZZ r] (Table 1's IXZ sign).
    let (p, q, r) = (&s.p, &s.q, &s.r);
    let iw = [
        p.scale(IXX).sub(&r.scale(IXZ)),
        q.scale(IYY),
        r.scale(IZZ).sub(&p.scale(IXZ)),
    ];
    let cross = [
        q.mul(&iw[2]).sub(&r.mul(&iw[1])),
        r.mul(&iw[0]).sub(&p.mul(&iw[2])),
        p.mul(&iw[1]).sub(&q.mul(&iw[0])),
    ];
    let net: Vec<R> = (0..3).map(|i| moments[i].sub(&cross[i])).collect();
    let inv = inverse_inertia();
    let w_dot: Vec<R> = (0..3)
        .map(|i| {
            net[0]
                .scale(inv[i][0])
                .add(&net[1].scale(inv[i][1]))
                .add(&net[2].scale(inv[i][2]))
        })
        .collect();
    let phi_dot = p.add(&st.mul(inv_ct).mul(&q.mul(sp).add(&r.mul(cp))));
    let theta_dot = q.mul(cp).sub(&r.mul(sp));
    [
        v_dot,
        beta_dot,
        alpha_dot,
        w_dot[0].clone(),
        w_dot[1].clone(),
        w_dot[2].clone(),
        phi_dot,
        theta_dot,
    ]
}

/// `[V', beta', alpha', p', q', r', phi', theta']` of 003 Eqs 12-14 at air density `rho`
/// (slug/ft^3), thrust at trim.
pub fn aircraft_rates(s: &Aircraft, u: &Surfaces, rho: f64) -> [f64; 8] {
    let s = Air::of(s);
    let t = Trig::of(&s).unwrap_or_else(|_| unreachable!("f64 quotients do not fail"));
    rates(&s, u, rho, &t)
}

/// The controller `[A_c B_c; C_c D_c]` of 003 Eq 17 (baseline) or Eq 18 (revised): one
/// state, seven measurements, three surfaces.
#[derive(Clone, Debug)]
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
#[derive(Clone, Debug)]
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
        model.y_trim = model.measurements(&Air::of(&trim.aircraft)).0;
        model
    }

    /// The solved trim point.
    pub fn trim(&self) -> Trim {
        self.trim
    }

    /// `y` (physical) at state `s` and surfaces `u = u_t + du`, as `y0 + J du`: the
    /// measurements are affine in the surfaces (through C_Y and `beta_dot_lin`). Returns
    /// `y0` (surfaces at trim) and the three columns of `J`, each as its nonzero rows
    /// (`a_y` and `beta_dot_lin`).
    fn measurements<R: Elementary>(&self, s: &Air<R>) -> ([R; 7], [[R; 2]; 3]) {
        let t = &self.trim;
        let a = &t.aircraft;
        let [cy_beta, cy_da, cy_dr] = side_force_parts(s);
        let at_trim = |x: &R, trim: f64| x.sub(&x.constant_like(trim));
        let u_t = t.surfaces;
        let k = s.v.mul(&s.v).scale(0.5 * t.rho * S / (MASS * G));
        let cy0 = cy_beta.add(&cy_da.scale(u_t[0])).add(&cy_dr.scale(u_t[1]));
        let dx = [
            at_trim(&s.beta, a.beta),
            at_trim(&s.alpha, a.alpha),
            at_trim(&s.p, a.p),
            at_trim(&s.q, a.q),
            at_trim(&s.r, a.r),
            at_trim(&s.phi, a.phi),
        ];
        let mut bdl = s.v.constant_like(0.0);
        for (c, d) in self.beta_dot_lin.iter().zip(&dx) {
            bdl = bdl.add(&d.scale(*c));
        }
        let y0 = [
            k.mul(&cy0),
            s.p.clone(),
            s.r.clone(),
            s.alpha.clone(),
            s.beta.clone(),
            s.q.clone(),
            bdl,
        ];
        let zero = s.v.constant_like(0.0);
        let j = [
            [k.mul(&cy_da), zero.constant_like(self.beta_dot_lin[6])],
            [k.mul(&cy_dr), zero.constant_like(self.beta_dot_lin[7])],
            [zero.clone(), zero.constant_like(self.beta_dot_lin[8])],
        ];
        (y0, j)
    }

    /// The closed loop's rates in the state order `[beta, alpha, p, q, r, phi, x_c, V,
    /// theta]` at the physical state `s` and controller state `xc`: the surfaces solve 003's
    /// algebraic loop (Eq 23) `(I + D_c J) du = -(C_c x_c + D_c (y0 - y_t))` by Cramer's rule.
    fn closed_loop_rates<R: Elementary>(&self, s: &Air<R>, xc: &R) -> Result<Vec<R>, FieldError> {
        let (y0, j) = self.measurements(s);
        let dev: Vec<R> = y0
            .iter()
            .zip(&self.y_trim)
            .map(|(y, t)| y.sub(&y.constant_like(*t)))
            .collect();
        let law = &self.law;
        // Column c of J has a_y (row 0) and beta_dot_lin (row 6) only.
        let m: Vec<Vec<R>> = (0..3)
            .map(|i| {
                (0..3)
                    .map(|c| {
                        let e = j[c][0]
                            .scale(law.dc[i][0])
                            .add(&j[c][1].scale(law.dc[i][6]));
                        if i == c {
                            e.add(&e.constant_like(1.0))
                        } else {
                            e
                        }
                    })
                    .collect()
            })
            .collect();
        let rhs: Vec<R> = (0..3)
            .map(|i| {
                let mut acc = xc.scale(-law.cc[i]);
                for (k, d) in dev.iter().enumerate() {
                    if law.dc[i][k] != 0.0 {
                        acc = acc.sub(&d.scale(law.dc[i][k]));
                    }
                }
                acc
            })
            .collect();
        let det3 = |c0: &[R], c1: &[R], c2: &[R]| {
            let minor = |a: &R, b: &R, c: &R, d: &R| a.mul(d).sub(&b.mul(c));
            c0[0]
                .mul(&minor(&c1[1], &c2[1], &c1[2], &c2[2]))
                .sub(&c1[0].mul(&minor(&c0[1], &c2[1], &c0[2], &c2[2])))
                .add(&c2[0].mul(&minor(&c0[1], &c1[1], &c0[2], &c1[2])))
        };
        let col = |c: usize| -> Vec<R> { (0..3).map(|i| m[i][c].clone()).collect() };
        let cols = [col(0), col(1), col(2)];
        let inv_det = det3(&cols[0], &cols[1], &cols[2]).recip("1/det(I + D_c J) (003 Eq 23)")?;
        let du: Vec<R> = (0..3)
            .map(|k| {
                let mut c = cols.clone();
                c[k] = rhs.clone();
                det3(&c[0], &c[1], &c[2]).mul(&inv_det)
            })
            .collect();
        let u_t = self.trim.surfaces;
        let u: [R; 3] = std::array::from_fn(|k| du[k].add(&du[k].constant_like(u_t[k])));
        // y (deviation) at the solved surfaces: dev + J du.
        let mut y = dev;
        for (c, d) in du.iter().enumerate() {
            y[0] = y[0].add(&j[c][0].mul(d));
            y[6] = y[6].add(&j[c][1].mul(d));
        }
        let t = Trig::of(s)?;
        let f = rates(s, &u, self.trim.rho, &t);
        let mut xc_dot = xc.scale(law.ac);
        for (b, yk) in law.bc.iter().zip(&y) {
            if *b != 0.0 {
                xc_dot = xc_dot.add(&yk.scale(*b));
            }
        }
        let [v_dot, beta_dot, alpha_dot, p_dot, q_dot, r_dot, phi_dot, theta_dot] = f;
        Ok(vec![
            beta_dot, alpha_dot, p_dot, q_dot, r_dot, phi_dot, xc_dot, v_dot, theta_dot,
        ])
    }

    /// The aircraft at deviation `x` from trim.
    fn aircraft_at(&self, x: &[f64]) -> Air<f64> {
        let a = &self.trim.aircraft;
        Air {
            beta: a.beta + x[0],
            alpha: a.alpha + x[1],
            p: a.p + x[2],
            q: a.q + x[3],
            r: a.r + x[4],
            phi: a.phi + x[5],
            v: a.v + x[7],
            theta: a.theta + x[8],
        }
    }
}

impl Dynamics for F18FullModel {
    fn dim(&self) -> usize {
        9
    }

    fn rhs(&self, x: &[f64], dx: &mut [f64]) {
        let s = self.aircraft_at(x);
        match self.closed_loop_rates(&s, &x[6]) {
            Ok(f) => dx.copy_from_slice(&f),
            Err(_) => dx.fill(f64::NAN),
        }
    }
}

/// The closed loop of [`F18FullModel`] as an exact field in physical states `[beta, alpha,
/// p, q, r, phi, x_c, V, theta]` (rad, rad/s, the controller state, ft/s).
#[derive(Clone, Debug)]
pub struct F18ExactField(pub F18FullModel);

impl F18ExactField {
    fn air<R: Clone>(x: &[R]) -> Air<R> {
        Air {
            beta: x[0].clone(),
            alpha: x[1].clone(),
            p: x[2].clone(),
            q: x[3].clone(),
            r: x[4].clone(),
            phi: x[5].clone(),
            v: x[7].clone(),
            theta: x[8].clone(),
        }
    }
}

impl crate::nonpoly::ExactField for F18ExactField {
    fn dim(&self) -> usize {
        9
    }
    fn eval(&self, x: &[f64], dx: &mut [f64]) {
        match self.0.closed_loop_rates(&Self::air(x), &x[6]) {
            Ok(f) => dx.copy_from_slice(&f),
            Err(_) => dx.fill(f64::NAN),
        }
    }
    fn eval_series(
        &self,
        x: &[crate::series::Series],
    ) -> Result<Vec<crate::series::Series>, FieldError> {
        self.0.closed_loop_rates(&Self::air(x), &x[6])
    }
}

/// `f18-baseline-exact`: the 9-state closed loop of [`F18FullModel`] with the baseline law,
/// as its exact equations (trigonometry, `1/V`, `1/cos`, and the algebraic loop of 003
/// Eq 23 solved exactly). Box: 003 Table 4's ranges for the seven states of the polynomial
/// models, V 250-450 ft/s and theta within 25 deg of trim; shape: Eq 25's radii, with 50
/// ft/s for V and 25 deg for theta. Expanded to degree 2 with a remainder of order 3 bounded
/// quadratically (`|z_j|^3 <= s_j z_j^2` on a box of half-width `s_j`, so its coefficient
/// shrinks with the box): with a quartic bound the robust program would be sextic, 5,005
/// coefficient rows in nine states, out of reach of the solvers here. One box (no
/// subdivision): the certificate's boxes are small.
pub fn f18_exact_model(law: ControlLaw) -> crate::nonpoly::NonPolyModel {
    use crate::model::{Interval, Shape, StateInfo};
    let full = F18FullModel::new(law);
    let a = full.trim().aircraft;
    let names = ["beta", "alpha", "p", "q", "r", "phi", "xc", "V", "theta"];
    let units = [
        "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad", "ft/s", "rad",
    ];
    let trim = [a.beta, a.alpha, a.p, a.q, a.r, a.phi, 0.0, a.v, a.theta];
    let mut range: Vec<(f64, f64)> = crate::f18::TABLE4_RANGE_DEG
        .iter()
        .map(|(lo, hi)| (lo * DEG, hi * DEG))
        .collect();
    range.push((250.0, 450.0));
    range.push((a.theta - 25.0 * DEG, a.theta + 25.0 * DEG));
    let mut radii: Vec<f64> = crate::f18::EQ25_RADII_DEG.iter().map(|r| r * DEG).collect();
    radii.extend([50.0, 25.0 * DEG]);
    let (name, what) = match law {
        ControlLaw::Baseline => ("f18-baseline-exact", "baseline"),
        ControlLaw::Revised => ("f18-revised-exact", "revised (as printed)"),
    };
    crate::nonpoly::NonPolyModel {
        name: name.into(),
        description: format!(
            "F/A-18 9-state six-degree-of-freedom closed loop ({what} law), its exact equations: V and theta free, thrust at trim"
        ),
        source: "003 Eqs 12-19 and Appendix A, exact (models/src/f18_full.rs)".into(),
        states: names
            .iter()
            .zip(units)
            .zip(trim)
            .map(|((n, u), t)| StateInfo::new(n, u, t))
            .collect(),
        held_inputs: Vec::new(),
        field: std::sync::Arc::new(F18ExactField(full)),
        validity: range
            .into_iter()
            .map(|(lo, hi)| Interval { lo, hi })
            .collect(),
        shapes: vec![Shape::from_radii("N", &radii)],
        published: Vec::new(),
        expansion: crate::nonpoly::ExpansionOptions {
            order: 2,
            subdivisions: 1,
            remainder_scale: 1.0,
            remainder_degree: Some(2),
        },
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
