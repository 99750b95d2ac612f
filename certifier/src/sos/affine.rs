//! Polynomials whose coefficients are affine in the SDP's decision variables.

use roaguard_models::{Mono, Poly};
use std::collections::BTreeMap;

/// Index of a scalar decision variable of an [`super::SosProgram`].
pub type VarId = usize;

/// `c + sum_k a_k y_k`: an affine expression in the decision variables `y`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AffExpr {
    /// Constant part.
    pub constant: f64,
    /// Linear part, variable -> coefficient (no zeros stored).
    pub linear: BTreeMap<VarId, f64>,
}

impl AffExpr {
    /// The constant `c`.
    pub fn constant(c: f64) -> AffExpr {
        AffExpr {
            constant: c,
            linear: BTreeMap::new(),
        }
    }

    /// The variable `y_k` with coefficient `a`.
    pub fn var(k: VarId, a: f64) -> AffExpr {
        let mut e = AffExpr::default();
        e.add_var(k, a);
        e
    }

    /// Adds `a * y_k`.
    pub fn add_var(&mut self, k: VarId, a: f64) {
        if a == 0.0 {
            return;
        }
        let v = self.linear.entry(k).or_insert(0.0);
        *v += a;
        if *v == 0.0 {
            self.linear.remove(&k);
        }
    }

    /// Adds `s * other`.
    pub fn add_scaled(&mut self, other: &AffExpr, s: f64) {
        self.constant += s * other.constant;
        for (k, a) in &other.linear {
            self.add_var(*k, s * a);
        }
    }

    /// True when the expression is identically zero.
    pub fn is_zero(&self) -> bool {
        self.constant == 0.0 && self.linear.is_empty()
    }

    /// Value at the decision vector `y`.
    pub fn eval(&self, y: &[f64]) -> f64 {
        self.constant + self.linear.iter().map(|(k, a)| a * y[*k]).sum::<f64>()
    }
}

/// A polynomial in the state variables whose coefficients are [`AffExpr`]s.
#[derive(Clone, Debug, PartialEq)]
pub struct AffPoly {
    nvars: usize,
    terms: BTreeMap<Mono, AffExpr>,
}

impl AffPoly {
    /// The zero polynomial.
    pub fn zero(nvars: usize) -> AffPoly {
        AffPoly {
            nvars,
            terms: BTreeMap::new(),
        }
    }

    /// A fixed polynomial (no decision variables).
    pub fn from_poly(p: &Poly) -> AffPoly {
        let mut a = AffPoly::zero(p.nvars());
        for (m, c) in p.terms() {
            a.terms.insert(m, AffExpr::constant(c));
        }
        a
    }

    /// Number of state variables.
    pub fn nvars(&self) -> usize {
        self.nvars
    }

    /// Adds `s * e * m`.
    pub fn add_term(&mut self, m: Mono, e: &AffExpr, s: f64) {
        let entry = self.terms.entry(m).or_default();
        entry.add_scaled(e, s);
        if entry.is_zero() {
            self.terms.remove(&m);
        }
    }

    /// Adds `s * y[k] * p`: a known polynomial times one decision variable.
    pub fn add_var_times(&mut self, k: VarId, p: &Poly, s: f64) {
        for (m, c) in p.terms() {
            self.add_term(m, &AffExpr::var(k, c), s);
        }
    }

    /// Terms in monomial order.
    pub fn terms(&self) -> impl Iterator<Item = (&Mono, &AffExpr)> {
        self.terms.iter()
    }

    /// `self + s * other`.
    pub fn add_scaled(&self, other: &AffPoly, s: f64) -> AffPoly {
        assert_eq!(self.nvars, other.nvars);
        let mut out = self.clone();
        for (m, e) in &other.terms {
            out.add_term(*m, e, s);
        }
        out
    }

    /// `self + other`.
    pub fn add(&self, other: &AffPoly) -> AffPoly {
        self.add_scaled(other, 1.0)
    }

    /// `self - other`.
    pub fn sub(&self, other: &AffPoly) -> AffPoly {
        self.add_scaled(other, -1.0)
    }

    /// `self * p` for a fixed polynomial `p`.
    pub fn mul_poly(&self, p: &Poly) -> AffPoly {
        assert_eq!(self.nvars, p.nvars());
        let mut out = AffPoly::zero(self.nvars);
        for (m, e) in &self.terms {
            for (pm, pc) in p.terms() {
                out.add_term(m.mul(pm), e, pc);
            }
        }
        out
    }

    /// `self * c`.
    pub fn scale(&self, c: f64) -> AffPoly {
        AffPoly::zero(self.nvars).add_scaled(self, c)
    }

    /// Partial derivative in state variable `var`.
    pub fn deriv(&self, var: usize) -> AffPoly {
        let mut out = AffPoly::zero(self.nvars);
        for (m, e) in &self.terms {
            let k = m.exp(var);
            if k > 0 {
                out.add_term(m.with_exp(var, k - 1), e, k as f64);
            }
        }
        out
    }

    /// Lie derivative `grad(self) . f` along a fixed polynomial field.
    pub fn lie_derivative(&self, f: &[Poly]) -> AffPoly {
        assert_eq!(f.len(), self.nvars);
        let mut out = AffPoly::zero(self.nvars);
        for (i, fi) in f.iter().enumerate() {
            out = out.add(&self.deriv(i).mul_poly(fi));
        }
        out
    }

    /// The fixed polynomial obtained by setting the decision variables to `y`.
    pub fn eval_decision(&self, y: &[f64]) -> Poly {
        let mut p = Poly::zero(self.nvars);
        for (m, e) in &self.terms {
            p.add_term(*m, e.eval(y));
        }
        p
    }

    /// Monomials whose coefficient is not identically zero.
    pub fn support(&self) -> Vec<Mono> {
        self.terms.keys().copied().collect()
    }
}
