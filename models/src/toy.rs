//! A small textbook system for fast tests: the time-reversed Van der Pol oscillator, whose
//! region of attraction is bounded by the (unstable) limit cycle.

use crate::model::{PolyModel, Shape, StateInfo};
use crate::parse::{parse_poly, Scope};

/// `toy-2d`: `x1' = -x2`, `x2' = x1 + (x1^2 - 1) x2`. Its ROA is the inside of the limit
/// cycle (it reaches |x1| ~ 2.0); a classic benchmark of SOS ROA tools.
pub fn van_der_pol() -> PolyModel {
    let s = Scope::with_vars(&["x1", "x2"]);
    let f = vec![
        parse_poly("-x2", &s).unwrap(),
        parse_poly("x1 + (x1^2 - 1)*x2", &s).unwrap(),
    ];
    PolyModel {
        side: Vec::new(),
        name: "toy-2d".into(),
        description: "Time-reversed Van der Pol oscillator (textbook ROA benchmark)".into(),
        source: "textbook (Khalil, Example 8.8 style)".into(),
        states: vec![
            StateInfo::new("x1", "1", 0.0),
            StateInfo::new("x2", "1", 0.0),
        ],
        held_inputs: vec![],
        f,
        shapes: vec![Shape::from_radii("I", &[1.0, 1.0])],
        validity: None,
        published: vec![],
    }
}

/// `toy-1d-rational`: `x' = -x / (x + 2)` multiplied through by its denominator, `x' = -x`,
/// with the side constraint `x + 2 - 0.05 >= 0` (001 Prog 3's device): the multiplied field
/// has the original's trajectories only where the denominator is positive. The exact answer
/// for a ball `x^2 <= beta` inside the side constraint is `beta = 1.95^2 = 3.8025`.
pub fn rational() -> PolyModel {
    use crate::model::SideConstraint;
    let s = Scope::with_vars(&["x"]);
    PolyModel {
        side: vec![SideConstraint {
            name: "denominator x + 2 at least 0.05".into(),
            g: parse_poly("x + 1.95", &s).unwrap(),
        }],
        name: "toy-1d-rational".into(),
        description: "x' = -x/(x + 2), multiplied through by x + 2 > 0.05 (side constraint)".into(),
        source: "textbook; 001 Prog 3's positivity side constraint".into(),
        states: vec![StateInfo::new("x", "1", 0.0)],
        held_inputs: vec![],
        f: vec![parse_poly("-x", &s).unwrap()],
        shapes: vec![Shape::from_radii("I", &[1.0])],
        validity: None,
        published: vec![],
    }
}
