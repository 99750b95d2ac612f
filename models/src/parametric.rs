//! Models with uncertain parameters (seed 001): `xdot = f(x, theta)` for every `theta` in a
//! box, polynomial in both.
//!
//! **Coordinates.** `f` is a polynomial in `n + m` variables: the `n` shifted states `x`
//! (deviation from the trim *at that parameter value*, in the model's units), then the `m`
//! *normalised* parameters `u_k = (theta_k - c_k) / r_k` in `[-1, 1]`, where `c_k` and `r_k`
//! are the centre and half-width of the parameter's interval. The origin `x = 0` is an
//! equilibrium for every `u` exactly (`f(0, u) = 0`), so an equilibrium that moves with the
//! parameter (001 Eq 4) is absorbed into the shift: [`ParametricModel::trim_at`] gives the
//! physical trim for a parameter value.

use crate::model::{Interval, PolyModel};
use crate::mono::Mono;
use crate::poly::Poly;
use serde::{Deserialize, Serialize};

/// One uncertain parameter: a name, a unit, its nominal value and its interval (physical
/// units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UncertainParam {
    /// Name (`xcg`).
    pub name: String,
    /// Unit (`cbar`).
    pub unit: String,
    /// Nominal value.
    pub nominal: f64,
    /// The interval the certificate must hold for.
    pub range: Interval,
}

impl UncertainParam {
    /// Centre of the interval.
    pub fn centre(&self) -> f64 {
        0.5 * (self.range.lo + self.range.hi)
    }

    /// Half-width of the interval.
    pub fn half_width(&self) -> f64 {
        0.5 * (self.range.hi - self.range.lo)
    }

    /// Normalised value `u = (theta - c) / r`, in `[-1, 1]` on the interval.
    pub fn normalise(&self, theta: f64) -> f64 {
        (theta - self.centre()) / self.half_width()
    }
}

/// A polynomial model with uncertain parameters; see the module documentation for the
/// coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct ParametricModel {
    /// The model at the nominal parameters (name, states, shapes, validity box, and `f` at
    /// the nominal `u`); its states' trims are the nominal trim.
    pub nominal: PolyModel,
    /// The uncertain parameters, in the order of the `u` variables.
    pub params: Vec<UncertainParam>,
    /// Right-hand sides over `(x, u)`, one per state.
    pub f: Vec<Poly>,
    /// Physical trim of each state as a polynomial in `u` (a least-squares fit of the
    /// numerically solved trims, for reports and simulation only; the analysis never uses
    /// it).
    pub trim: Vec<Poly>,
}

impl ParametricModel {
    /// Number of states.
    pub fn dim(&self) -> usize {
        self.nominal.dim()
    }

    /// Number of uncertain parameters.
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// Normalised parameters of a physical parameter vector.
    pub fn normalise(&self, theta: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(theta)
            .map(|(p, t)| p.normalise(*t))
            .collect()
    }

    /// Physical trim at the physical parameter vector `theta`.
    pub fn trim_at(&self, theta: &[f64]) -> Vec<f64> {
        let u = self.normalise(theta);
        self.trim.iter().map(|p| p.eval(&u)).collect()
    }

    /// The model with the parameters fixed at `theta` (physical units): `f(x, u(theta))` in
    /// the states only, the trims (and the validity box) at `theta`, the name suffixed with
    /// the values (`rcam-sp-xcg[xcg=0.15]`, which [`crate::builtin`] also reads).
    pub fn at(&self, theta: &[f64]) -> PolyModel {
        let n = self.dim();
        let u = self.normalise(theta);
        let mut m = self.nominal.clone();
        m.f = self.f.iter().map(|p| fix_params(p, n, &u)).collect();
        // The trim moves with theta, and the validity box (fitted in shifted coordinates)
        // moves with it.
        let trim = self.trim_at(theta);
        if let Some(b) = m.validity.as_mut() {
            for ((iv, s), t) in b.iter_mut().zip(&self.nominal.states).zip(&trim) {
                iv.lo += t - s.trim;
                iv.hi += t - s.trim;
            }
        }
        for (s, t) in m.states.iter_mut().zip(trim) {
            s.trim = t;
        }
        let vals: Vec<String> = self
            .params
            .iter()
            .zip(theta)
            .map(|(p, t)| format!("{}={t}", p.name))
            .collect();
        m.name = format!("{}[{}]", self.nominal.name, vals.join(","));
        m
    }

    /// Checks dimensions, that every right-hand side lives in `n + m` variables, and that
    /// the origin is an exact equilibrium for every parameter value (no term free of `x`).
    pub fn validate(&self) -> Result<(), String> {
        self.nominal.validate()?;
        let (n, m) = (self.dim(), self.n_params());
        if m == 0 || n + m > crate::mono::MAX_VARS {
            return Err(format!(
                "a parametric model needs 1 to {} parameters for its {n} states, found {m}",
                crate::mono::MAX_VARS - n
            ));
        }
        for p in &self.params {
            if !(p.range.lo < p.range.hi && (p.range.lo..=p.range.hi).contains(&p.nominal)) {
                return Err(format!(
                    "parameter '{}': the interval [{}, {}] must be ordered and contain the nominal {}",
                    p.name, p.range.lo, p.range.hi, p.nominal
                ));
            }
        }
        if self.f.len() != n || self.trim.len() != n {
            return Err(format!(
                "{} right-hand sides and {} trims for {n} states",
                self.f.len(),
                self.trim.len()
            ));
        }
        for (i, p) in self.f.iter().enumerate() {
            let name = &self.nominal.states[i].name;
            if p.nvars() != n + m {
                return Err(format!(
                    "right-hand side of '{name}' has {} variables, expected {}",
                    p.nvars(),
                    n + m
                ));
            }
            if let Some((mono, c)) = p.terms().find(|(mono, _)| state_degree(*mono, n) == 0) {
                return Err(format!(
                    "right-hand side of '{name}' has the term {c:e} * u^{:?} free of the states: the origin must be an equilibrium for every parameter value (u are the normalised parameters)",
                    &mono.exponents(n + m)[n..]
                ));
            }
        }
        Ok(())
    }
}

/// Degree of a monomial in the first `n` variables (the states).
pub fn state_degree(m: Mono, n: usize) -> u32 {
    (0..n).map(|i| m.exp(i)).sum()
}

/// `p(x, u)` with the last variables fixed at `u`: a polynomial in the first `n` variables.
pub fn fix_params(p: &Poly, n: usize, u: &[f64]) -> Poly {
    let mut out = Poly::zero(n);
    for (m, c) in p.terms() {
        let mut e = m.exponents(p.nvars());
        let scale: f64 = e[n..]
            .iter()
            .zip(u)
            .map(|(k, uk)| uk.powi(*k as i32))
            .product();
        e.truncate(n);
        out.add_term(Mono::from_exponents(&e), c * scale);
    }
    out
}

/// The toy parametric model `toy-1d-param`: `x' = -x + theta x^3`, `theta` in
/// `[0.5, 1.5]` (nominal 1). Its region of attraction at `theta` is `|x| < 1/sqrt(theta)`,
/// so the largest interval certified for every `theta` is `x^2 < 1/1.5 = 2/3`: an exact
/// answer for tests of robust analyses.
pub fn toy_cubic() -> ParametricModel {
    use crate::model::{Shape, StateInfo};
    let param = UncertainParam {
        name: "theta".into(),
        unit: "1".into(),
        nominal: 1.0,
        range: Interval { lo: 0.5, hi: 1.5 },
    };
    // theta = 1 + 0.5 u.
    let f = Poly::from_terms(
        2,
        &[(vec![1, 0], -1.0), (vec![3, 0], 1.0), (vec![3, 1], 0.5)],
    );
    let nominal = PolyModel {
        side: Vec::new(),
        name: "toy-1d-param".into(),
        description: "x' = -x + theta x^3, theta in [0.5, 1.5] (exact robust ROA x^2 < 2/3)".into(),
        source: "textbook".into(),
        states: vec![StateInfo::new("x", "1", 0.0)],
        held_inputs: vec![],
        f: vec![fix_params(&f, 1, &[0.0])],
        shapes: vec![Shape::from_radii("I", &[1.0])],
        validity: None,
        published: vec![],
        kind: crate::model::ModelKind::Polynomial,
    };
    ParametricModel {
        nominal,
        params: vec![param],
        f: vec![f],
        trim: vec![Poly::zero(1)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixing_parameters_and_validation() {
        let m = toy_cubic();
        m.validate().unwrap();
        let at = m.at(&[1.5]);
        assert_eq!(at.f[0].coeff(Mono::from_exponents(&[3])), 1.5);
        assert_eq!(at.f[0].coeff(Mono::from_exponents(&[1])), -1.0);
        let mut bad = m.clone();
        bad.f[0].add_term(Mono::from_exponents(&[0, 1]), 1e-3);
        assert!(bad.validate().unwrap_err().contains("equilibrium"));
    }
}
