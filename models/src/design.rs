//! The GTM design model in English units, built exactly as seed 004 Appendix B
//! (`gtmpolymod.m`) builds it: Taylor trigonometry, a least-squares quadratic fit of `1/U`
//! over 100-200 ft/s, the engine and aero polynomials, degree-5 truncation; then trimmed by a
//! Newton solve at U = 150 ft/s level flight and shifted to trim (open loop, inputs held).
//!
//! States `[U (ft/s), alpha (rad), q (rad/s), theta (rad)]`, inputs `[dthr (0..1), de (rad)]`.
//! Print error handled (seeds README): `sinh`/`cosih` in Fx/Fz are `sinth`/`costh`.

use crate::linear::least_squares;
use crate::model::{
    drop_trim_residual, level_flight_trim, HeldInput, Interval, PolyModel, Published, Shape,
    StateInfo,
};
use crate::poly::Poly;
use crate::ring::Ring;
use std::f64::consts::PI;

const R2D: f64 = 180.0 / PI;
const D2R: f64 = PI / 180.0;

// Variable order of the construction: x = [eas, alp, q, theta], u = [dthr, de].
const N: usize = 6;
const EAS: usize = 0;
const ALP: usize = 1;
const Q: usize = 2;
const THETA: usize = 3;
const DTHR: usize = 4;
const DE: usize = 5;

/// Trim equivalent airspeed (ft/s), 004 Sec 4.
pub const U_TRIM: f64 = 150.0;

fn cosd(x: f64) -> f64 {
    (x * D2R).cos()
}
fn sind(x: f64) -> f64 {
    (x * D2R).sin()
}

/// The non-polynomial functions of the equations: `sin theta, cos theta, sin alpha,
/// cos alpha, 1/U`, approximated (design model) or exact.
struct Elementary<T> {
    sinth: T,
    costh: T,
    sinalp: T,
    cosalp: T,
    eas_inv: T,
}

/// 004 Appendix B's equations: `[Udot, alphadot, qdot, thetadot]` at
/// `x = [eas, alp, q, theta, dthr, de]`.
fn derivatives<T: Ring>(x: &[T; N], el: &Elementary<T>) -> [T; 4] {
    let [eas, alp, q, _theta, dthr, de] = x;
    let c = |v: f64| eas.constant_like(v);

    // ----- Constants
    let g = 32.17405; // ft/s^2
    let rho0 = 0.002375; // slugs/ft^3
    let sref = 5.9018; // ft^2
    let mass = 1.5416; // slugs
    let cbar = 0.9153; // ft
    let iyy = 4.2540; // slug ft^2

    // ----- Engine model: direction cosines from engine to body axes (left engine).
    let engl_ang = [0.0, 2.1460, 1.6830];
    let delta_l_eng = [0.4498, -1.1833, 0.2976];
    let dcv_leng = [
        cosd(engl_ang[1]) * cosd(engl_ang[2]),
        -sind(engl_ang[2]),
        sind(engl_ang[1]) * cosd(engl_ang[2]),
    ];
    let (b2, b1, b0) = (8.871, 9.151, 1.04);
    let tdthr = c(b0).add(&dthr.scale(b1)).add(&dthr.mul(dthr).scale(b2));
    let tx = tdthr.scale(dcv_leng[0]);
    let tz = tdthr.scale(dcv_leng[2]);

    // ----- Aero coefficient models (constant eas in the denominators of Czq, Cmq).
    let qbar = eas.mul(eas).scale(0.5 * rho0);
    let eas_nom = 152.0;
    let alp2 = alp.mul(alp);
    let alp3 = alp2.mul(alp);
    let cubic = |a3: f64, a2: f64, a1: f64, a0: f64| {
        alp3.scale(a3)
            .add(&alp2.scale(a2))
            .add(&alp.scale(a1))
            .add(&c(a0))
    };
    let cxa = cubic(
        -1.0667e-005 * R2D.powi(3),
        -3.9326e-004 * R2D.powi(2),
        0.0129 * R2D,
        -0.0414,
    );
    let cx = cxa; // Cxde = Cxq = 0
    let cza = cubic(
        -4.6405e-006 * R2D.powi(3),
        0.0029 * R2D.powi(2),
        -0.1101 * R2D,
        -0.0045,
    );
    let czde = -0.0083 * R2D;
    let czq = -24.0 * (0.5 * cbar / eas_nom);
    let cz = cza.add(&de.scale(czde)).add(&q.scale(czq));
    let cma = cubic(
        -1.0904e-004 * R2D.powi(3),
        0.0022 * R2D.powi(2),
        -0.0348 * R2D,
        0.1553,
    );
    let cmde = -0.032 * R2D;
    let cmq = -45.0 * (0.5 * cbar / eas_nom);
    let cm = cma.add(&de.scale(cmde)).add(&q.scale(cmq));

    // ----- Forces / moments
    let neng = 2.0;
    let fx = qbar
        .mul(&cx)
        .scale(sref)
        .add(&tx.scale(neng))
        .sub(&el.sinth.scale(mass * g));
    let fz = qbar
        .mul(&cz)
        .scale(sref)
        .add(&tz.scale(neng))
        .add(&el.costh.scale(mass * g));
    let my = qbar
        .mul(&cm)
        .scale(sref * cbar)
        .add(&tx.scale(neng * delta_l_eng[2]));

    // ----- State derivatives
    [
        fx.mul(&el.cosalp)
            .add(&fz.mul(&el.sinalp))
            .scale(1.0 / mass),
        el.eas_inv
            .mul(&fz.mul(&el.cosalp).sub(&fx.mul(&el.sinalp)))
            .scale(1.0 / mass)
            .add(q),
        my.scale(1.0 / iyy),
        q.clone(),
    ]
}

/// The open-loop state derivatives over `[eas, alp, q, theta, dthr, de]` with 004's
/// approximations (Taylor trigonometry, the quadratic least-squares fit of `1/U` over
/// 100-200 ft/s), truncated to degree 5 as `cleanpoly(xdot, [], 0:5)` does.
pub fn open_loop() -> Vec<Poly> {
    let v = |i| Poly::var(N, i);
    let c = |x| Poly::constant(N, x);
    let x = [v(EAS), v(ALP), v(Q), v(THETA), v(DTHR), v(DE)];
    let (eas, alp, theta) = (&x[EAS], &x[ALP], &x[THETA]);
    // Second-order least-squares fit of 1/eas over [100, 200] ft/s, 100 points.
    let (umin, umax, npts) = (100.0, 200.0, 100usize);
    let urange: Vec<f64> = (0..npts)
        .map(|k| umin + (umax - umin) * k as f64 / (npts - 1) as f64)
        .collect();
    let aa: Vec<f64> = urange.iter().flat_map(|u| [1.0, *u, u * u]).collect();
    let bb: Vec<f64> = urange.iter().map(|u| 1.0 / u).collect();
    let cc = least_squares(&aa, npts, 3, &bb);
    let el = Elementary {
        sinth: theta - &theta.pow(3).scale(1.0 / 6.0),
        costh: c(1.0) - theta.pow(2).scale(0.5),
        sinalp: alp - &alp.pow(3).scale(1.0 / 6.0),
        cosalp: c(1.0) - alp.pow(2).scale(0.5),
        eas_inv: c(cc[0]) + eas.scale(cc[1]) + eas.pow(2).scale(cc[2]),
    };
    derivatives(&x, &el)
        .iter()
        .map(|p| p.truncate_degree(5))
        .collect()
}

/// The same aircraft without 004's approximations: exact trigonometry and `1/U`, no
/// truncation, with the inputs held at the design model's trim. States are deviations from
/// the design model's trim point (as in [`design_model`]); this model's own equilibrium is
/// near, not at, the origin.
#[derive(Clone, Debug)]
pub struct ExactDesignModel {
    /// Trim state `[U, alpha, q, theta]` of the polynomial model (the origin of `x`).
    pub trim: [f64; 4],
    /// Held inputs `[dthr, de]`.
    pub inputs: [f64; 2],
}

impl ExactDesignModel {
    /// The exact model at the design model's 150 ft/s trim.
    pub fn at_design_trim() -> ExactDesignModel {
        let (t, _) = level_trim(&open_loop(), U_TRIM);
        ExactDesignModel {
            trim: [t[EAS], t[ALP], t[Q], t[THETA]],
            inputs: [t[DTHR], t[DE]],
        }
    }
}

impl crate::sim::Dynamics for ExactDesignModel {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&self, x: &[f64], dx: &mut [f64]) {
        let phys: Vec<f64> = self.trim.iter().zip(x).map(|(t, d)| t + d).collect();
        crate::nonpoly::ExactField::eval(
            &DesignExactField {
                inputs: self.inputs,
            },
            &phys,
            dx,
        );
    }
}

/// 004 Appendix B's equations without its approximations (exact trigonometry and `1/U`),
/// inputs held; physical states `[U, alpha, q, theta]`.
#[derive(Clone, Copy, Debug)]
pub struct DesignExactField {
    /// Held inputs `[dthr, de]`.
    pub inputs: [f64; 2],
}

impl crate::nonpoly::ExactField for DesignExactField {
    fn dim(&self) -> usize {
        4
    }
    fn eval(&self, x: &[f64], dx: &mut [f64]) {
        let s = [x[0], x[1], x[2], x[3], self.inputs[0], self.inputs[1]];
        let el = Elementary {
            sinth: s[THETA].sin(),
            costh: s[THETA].cos(),
            sinalp: s[ALP].sin(),
            cosalp: s[ALP].cos(),
            eas_inv: 1.0 / s[EAS],
        };
        dx.copy_from_slice(&derivatives(&s, &el));
    }
    fn eval_series(
        &self,
        x: &[crate::series::Series],
    ) -> Result<Vec<crate::series::Series>, crate::nonpoly::FieldError> {
        let c = |v: f64| x[0].constant_like(v);
        let s = [
            x[0].clone(),
            x[1].clone(),
            x[2].clone(),
            x[3].clone(),
            c(self.inputs[0]),
            c(self.inputs[1]),
        ];
        let eas_inv = s[EAS]
            .recip()
            .map_err(|reason| crate::nonpoly::FieldError {
                term: "1/U".into(),
                reason,
            })?;
        let el = Elementary {
            sinth: s[THETA].sin(),
            costh: s[THETA].cos(),
            sinalp: s[ALP].sin(),
            cosalp: s[ALP].cos(),
            eas_inv,
        };
        Ok(derivatives(&s, &el).to_vec())
    }
}

/// `gtm-design-exact`: the aircraft of `gtm-design` with exact trigonometry and `1/U`
/// (the equations of [`ExactDesignModel`]), inputs held at the design model's 150 ft/s
/// trim; its own equilibrium is found by the expansion. Same shape and validity box as
/// `gtm-design`.
pub fn design_exact_model() -> crate::nonpoly::NonPolyModel {
    let poly = design_model();
    let e = ExactDesignModel::at_design_trim();
    crate::nonpoly::NonPolyModel {
        name: "gtm-design-exact".into(),
        description: "GTM design model with exact trigonometry and 1/U (004 Appendix B without its approximations), open loop, inputs held at the 150 ft/s trim".into(),
        source: "004 Appendix B equations, exact".into(),
        states: poly.states.clone(),
        held_inputs: poly.held_inputs.clone(),
        field: std::sync::Arc::new(DesignExactField { inputs: e.inputs }),
        validity: poly.validity.clone().unwrap_or_default(),
        shapes: poly.shapes.clone(),
        published: Vec::new(),
        expansion: crate::nonpoly::ExpansionOptions::for_states(4),
    }
}

/// Level-flight trim at `U = u`: `q = 0`, `theta = alpha`, solving for `(alpha, dthr, de)`.
pub fn level_trim(f: &[Poly], u: f64) -> (Vec<f64>, f64) {
    level_flight_trim(f, u, [0.05, 0.1, 0.05])
}

/// `gtm-design`: the 004 design model, open loop at its 150 ft/s trim, shifted to trim.
/// Default shape `N = D^-2`, `D = diag(50 ft/s, 20 deg, 50 deg/s, 20 deg)`, so that the
/// paper's `p(z) = z'z` with `z = D^-1 (x - x_trim)` is `x' N x`.
pub fn design_model() -> PolyModel {
    design_model_at(U_TRIM)
}

/// The design model trimmed at `u` ft/s instead of 150 (for envelope sweeps), named
/// `gtm-design@<u>` unless `u` is 150; 004's figures are attached only at 150 ft/s.
pub fn design_model_at(u: f64) -> PolyModel {
    let f = open_loop();
    let (trim, _) = level_trim(&f, u);
    let subs: Vec<Poly> = (0..N)
        .map(|i| match i {
            DTHR | DE => Poly::constant(N, trim[i]),
            _ => Poly::var(N, i),
        })
        .collect();
    let map = [Some(0), Some(1), Some(2), Some(3), None, None];
    let shift = [trim[EAS], trim[ALP], trim[Q], trim[THETA]];
    let fs = drop_trim_residual(
        f.iter()
            .map(|p| p.compose(&subs).remap_vars(4, &map).shift(&shift))
            .collect(),
    );
    let pubs = [
        ("beta_lin", 1.89e-5, "004 Sec 4"),
        ("beta_lower_deg2", 0.21, "004 Sec 4 (362.9 s)"),
        ("beta_lower_deg4", 1.86, "004 Sec 4 (7074.8 s)"),
        ("beta_mc", 3.13, "004 Sec 4"),
    ];
    PolyModel {
        side: Vec::new(),
        name: crate::gtm::trimmed_name("gtm-design", u, U_TRIM),
        description:
            "GTM design model, English units, open loop at 150 ft/s level flight (004 Appendix B)"
                .into(),
        source: "004 Appendix B (gtmpolymod.m), trimmed at U = 150 ft/s".into(),
        states: vec![
            StateInfo::new("U", "ft/s", trim[EAS]),
            StateInfo::new("alpha", "rad", trim[ALP]),
            StateInfo::new("q", "rad/s", trim[Q]),
            StateInfo::new("theta", "rad", trim[THETA]),
        ],
        held_inputs: vec![
            HeldInput::new("dthr", "1", trim[DTHR]),
            HeldInput::new("de", "rad", trim[DE]),
        ],
        f: fs,
        shapes: vec![Shape::from_radii(
            "D",
            &[50.0, 20.0 * D2R, 50.0 * D2R, 20.0 * D2R],
        )],
        // 1/U is fitted over 100-200 ft/s; the Taylor trigonometry is accurate to a few
        // percent within +-45 deg; 004 gives no pitch-rate range (100 deg/s assumed here).
        validity: Some(vec![
            Interval {
                lo: 100.0,
                hi: 200.0,
            },
            Interval {
                lo: -45.0 * D2R,
                hi: 45.0 * D2R,
            },
            Interval {
                lo: -100.0 * D2R,
                hi: 100.0 * D2R,
            },
            Interval {
                lo: -45.0 * D2R,
                hi: 45.0 * D2R,
            },
        ]),
        published: pubs
            .iter()
            .filter(|_| u == U_TRIM)
            .map(|(k, v, s)| Published {
                key: k.to_string(),
                value: *v,
                source: s.to_string(),
            })
            .collect(),
        kind: crate::model::ModelKind::Polynomial,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Dynamics;

    #[test]
    fn exact_model_is_near_equilibrium_at_the_design_trim() {
        // The degree-5 truncation of 004 (in unshifted U, where U ~ 150 ft/s is not small)
        // changes the field by a few hundredths of a rad/s away from trim, so the two
        // models differ; at the trim point both are nearly at rest.
        let e = ExactDesignModel::at_design_trim();
        let mut b = [0.0; 4];
        e.rhs(&[0.0; 4], &mut b);
        eprintln!("exact field at the design trim: {b:?}");
        assert!(b.iter().all(|v| v.abs() < 0.05), "{b:?}");
        assert_eq!(b[3], 0.0);
    }

    #[test]
    fn trim_matches_004() {
        let f = open_loop();
        let (t, res) = level_trim(&f, U_TRIM);
        assert!(res < 1e-10, "residual {res}");
        assert!((t[ALP] - 0.0458).abs() < 5e-5, "alpha {}", t[ALP]);
        assert!((t[DTHR] - 0.0859).abs() < 5e-5, "dthr {}", t[DTHR]);
        assert!((t[DE] - 0.0463).abs() < 5e-5, "de {}", t[DE]);
    }

    #[test]
    fn model_is_degree_five_and_stable() {
        let m = design_model();
        assert!(m.degree() <= 5);
        assert!(m.equilibrium_residual() < 1e-9);
        assert!(
            m.eigenvalues().iter().all(|e| e.0 < 0.0),
            "{:?}",
            m.eigenvalues()
        );
    }
}
