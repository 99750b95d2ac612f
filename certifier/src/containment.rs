//! Where a certificate holds: whether its set `{V <= gamma}` lies inside the model's
//! validity box, refuted by a point of `{p <= beta}` outside the box or proved per state in
//! exact arithmetic, as [`crate::verify`] proves a side constraint.

use crate::error::Error;
use crate::roa::{Problem, RoaOptions};
use crate::verify::{exact_problem, side_condition};
use roaguard_models::PolyModel;
use roaguard_shared::Certificate;
use serde::Serialize;

/// Where `{p <= beta}` (which the certificate claims lies in `{V <= gamma}`) leaves the
/// file's validity box: one line per state it provably crosses (its extreme
/// `trim_i +- sqrt(beta (N^-1)_ii)`, physical units), and the indices of the other states.
/// A point of the ellipsoid outside the box is a point of the certified set outside it.
pub fn ellipsoid_beyond_box(cert: &Certificate) -> (Vec<String>, Vec<usize>) {
    let n = cert.dim();
    let n_inv = roaguard_models::linear::inverse(&cert.shape, n);
    let mut beyond = Vec::new();
    let mut within = Vec::new();
    let bx = cert.validity_lo.iter().zip(&cert.validity_hi);
    for (i, ((name, trim), (lo, hi))) in cert.state_names.iter().zip(&cert.trim).zip(bx).enumerate()
    {
        let half = n_inv
            .as_ref()
            .map(|m| (cert.beta * m[i * n + i]).max(0.0).sqrt())
            .unwrap_or(0.0);
        let margin = 1e-9 * (1.0 + trim.abs());
        if trim - half < lo - margin {
            beyond.push(format!("{name} down to {:.6} < {lo}", trim - half));
        } else if trim + half > hi + margin {
            beyond.push(format!("{name} up to {:.6} > {hi}", trim + half));
        } else {
            within.push(i);
        }
    }
    (beyond, within)
}

/// Whether the certified set `{V <= gamma}` lies inside the model's validity box, decided
/// per state: refuted by a point of `{p <= beta}` outside the box
/// ([`ellipsoid_beyond_box`]), else proved in exact arithmetic (`(x_i - lo_i)(hi_i - x_i) >= 0` on the set, as a side
/// constraint is proved); `None` for a model without a box. A polynomial model's claim
/// holds for its polynomial everywhere; where the set leaves the box it says nothing about
/// the aircraft, whose model holds only in the box.
pub fn prove_inside_box(
    cert: &Certificate,
    model: &PolyModel,
) -> Result<Option<BoxContainment>, Error> {
    let sides = model.box_side_constraints();
    if sides.is_empty() || cert.validity_lo.len() != cert.dim() {
        return Ok(None);
    };
    let (reaches_outside, undecided) = ellipsoid_beyond_box(cert);
    let mut not_proved = Vec::new();
    if !undecided.is_empty() {
        let ex = exact_problem(cert, model)?;
        let opt = RoaOptions::default();
        let v = ex.v.to_poly();
        let prob = Problem::with_transform(model, &cert.transform, &cert.shape, 1.0)?;
        for i in undecided {
            let side = &sides[i];
            if !side_condition(&ex, &prob, &v, cert.gamma, &side.name, &side.g, &opt).verified {
                not_proved.push(model.states[i].name.clone());
            }
        }
    }
    Ok(Some(BoxContainment {
        inside: reaches_outside.is_empty() && not_proved.is_empty(),
        reaches_outside,
        not_proved,
    }))
}

/// Whether `{V <= gamma}` lies inside the validity box ([`prove_inside_box`]).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct BoxContainment {
    /// Proved for every state.
    pub inside: bool,
    /// States along which the set provably reaches outside the box, each with the point
    /// of `{p <= beta}` (physical units) that does.
    pub reaches_outside: Vec<String>,
    /// States whose interval the set was neither proved to stay in nor shown to leave.
    pub not_proved: Vec<String>,
}

impl BoxContainment {
    /// One line for a summary.
    pub fn describe(&self) -> String {
        if self.inside {
            return "{V <= gamma} lies inside the validity box (proved)".into();
        }
        let mut why = Vec::new();
        if !self.reaches_outside.is_empty() {
            why.push(format!(
                "it reaches outside: {}",
                self.reaches_outside.join(", ")
            ));
        }
        if !self.not_proved.is_empty() {
            why.push(format!(
                "not proved inside in {}",
                self.not_proved.join(", ")
            ));
        }
        format!(
            "{{V <= gamma}} is NOT inside the validity box ({}): the claim is about the polynomial model beyond the box where it holds; --inside-box keeps the set inside",
            why.join("; ")
        )
    }
}
