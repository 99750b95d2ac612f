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
        kind: crate::model::ModelKind::Polynomial,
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
        kind: crate::model::ModelKind::Polynomial,
    }
}

/// Largest number of oscillators of [`van_der_pol_chain`] (12 states).
pub const MAX_CHAIN: usize = 6;

/// Coupling of neighbouring positions in [`van_der_pol_chain`]: below 1/4, so that every
/// mode of the linearisation stays stable (the path graph's Laplacian has eigenvalues < 4).
pub const CHAIN_COUPLING: f64 = 0.1;

/// `vdp-chain-K`: K time-reversed Van der Pol oscillators ([`van_der_pol`]) in a line, each
/// velocity coupled to its neighbours' positions, `2K` states:
/// `x_i' = -y_i`, `y_i' = x_i + (x_i^2 - 1) y_i + c (x_{i-1} - 2 x_i + x_{i+1})` (missing
/// neighbours are 0, `c` = [`CHAIN_COUPLING`]). A cubic closed-loop field of any even
/// dimension with a stable origin and a bounded region of attraction: the scaling family
/// of `roaguard bench --scaling`. `None` unless `1 <= k <=` [`MAX_CHAIN`].
pub fn van_der_pol_chain(k: usize) -> Option<PolyModel> {
    if !(1..=MAX_CHAIN).contains(&k) {
        return None;
    }
    let names: Vec<String> = (1..=k)
        .flat_map(|i| [format!("x{i}"), format!("y{i}")])
        .collect();
    let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    let s = Scope::with_vars(&refs);
    let mut f = Vec::with_capacity(2 * k);
    for i in 1..=k {
        f.push(parse_poly(&format!("-y{i}"), &s).ok()?);
        let mut coupling = format!("-2*x{i}");
        if i > 1 {
            coupling.push_str(&format!(" + x{}", i - 1));
        }
        if i < k {
            coupling.push_str(&format!(" + x{}", i + 1));
        }
        let y = format!("x{i} + (x{i}^2 - 1)*y{i} + {CHAIN_COUPLING}*({coupling})");
        f.push(parse_poly(&y, &s).ok()?);
    }
    Some(PolyModel {
        side: Vec::new(),
        name: format!("vdp-chain-{k}"),
        description: format!(
            "{k} coupled time-reversed Van der Pol oscillators ({} states; scaling benchmark)",
            2 * k
        ),
        source: "textbook oscillator (toy-2d), coupled in a line".into(),
        states: names.iter().map(|n| StateInfo::new(n, "1", 0.0)).collect(),
        held_inputs: vec![],
        f,
        shapes: vec![Shape::from_radii("I", &vec![1.0; 2 * k])],
        validity: None,
        published: vec![],
        kind: crate::model::ModelKind::Polynomial,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mono::Mono;

    #[test]
    fn every_chain_is_a_valid_model_with_a_stable_origin() {
        assert!(van_der_pol_chain(0).is_none());
        assert!(van_der_pol_chain(MAX_CHAIN + 1).is_none());
        for k in 1..=MAX_CHAIN {
            let m = crate::builtin(&format!("vdp-chain-{k}")).expect("built in");
            assert_eq!(m.dim(), 2 * k);
            m.validate().unwrap();
            m.check_exponentially_stable().unwrap();
            // One oscillator alone is toy-2d with its position pulled back by 2c.
            let x1 = Mono::from_exponents(&[1]);
            let y1_dot = &m.f[1];
            assert!((y1_dot.coeff(x1) - (1.0 - 2.0 * CHAIN_COUPLING)).abs() < 1e-15);
        }
    }
}
