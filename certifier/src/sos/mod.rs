//! The SOS programming layer: decision polynomials, "this expression is SOS" constraints and
//! a linear objective, compiled to a semidefinite program for Clarabel.
//!
//! An SOS constraint `p(x; y) in SOS` becomes `p = z' Q z` with a fresh Gram matrix `Q >= margin*I`
//! over a monomial basis `z` chosen from `p`'s support (see [`gram_basis`]), and one
//! equality row per monomial (coefficient matching). Multipliers `s in SOS` are `z' Q z` with
//! their own Gram block. The solver's answer is checked after the solve by
//! [`check::check_gram`].

pub mod affine;
pub mod check;
pub mod csdp;
pub mod sdpa;
pub mod solve;
pub mod svec;

pub use affine::{AffExpr, AffPoly, VarId};
pub use solve::{Backend, SdpSize, SolveOutcome, SolverSettings};

use roaguard_models::Mono;
use std::collections::BTreeMap;

/// A Gram matrix block: a PSD matrix of decision variables over a monomial basis.
#[derive(Clone, Debug)]
pub struct GramBlock {
    /// The monomial basis `z`.
    pub basis: Vec<Mono>,
    /// Decision variable of entry `(0,0)`; entries follow in [`svec`] order.
    pub first_var: VarId,
    /// Required margin: `Q - margin * I` must be PSD.
    pub margin: Margin,
}

/// The margin of a Gram block: `Q - margin * I` must be PSD.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Margin {
    /// A fixed number (0 for plain PSD).
    Fixed(f64),
    /// A decision variable (to maximise the margin).
    Var(VarId),
}

impl GramBlock {
    /// Size of the basis.
    pub fn size(&self) -> usize {
        self.basis.len()
    }

    /// Decision variable of entry `(i, j)`.
    pub fn var(&self, i: usize, j: usize) -> VarId {
        self.first_var + svec::index(i, j)
    }

    /// `z' Q z` as an affine polynomial in the block's variables.
    pub fn quadratic_form(&self, nvars: usize) -> AffPoly {
        let mut p = AffPoly::zero(nvars);
        let k = self.size();
        for j in 0..k {
            for i in 0..=j {
                let w = if i == j { 1.0 } else { 2.0 };
                p.add_term(
                    self.basis[i].mul(self.basis[j]),
                    &AffExpr::var(self.var(i, j), w),
                    1.0,
                );
            }
        }
        p
    }

    /// The block's values at decision vector `y`, dense row-major.
    pub fn value(&self, y: &[f64]) -> Vec<f64> {
        let k = self.size();
        let tri = &y[self.first_var..self.first_var + svec::triangle_len(k)];
        svec::to_dense(tri, k)
    }
}

/// A named SOS constraint `poly in SOS`, represented through Gram block `gram`.
#[derive(Clone, Debug)]
pub struct SosConstraint {
    /// Name used in reports (`gamma containment`).
    pub name: String,
    /// The polynomial required to be SOS.
    pub poly: AffPoly,
    /// Index of its Gram block.
    pub gram: usize,
}

/// An SOS program: minimise a linear objective subject to SOS, equality and `>= 0`
/// constraints over scalar decision variables.
#[derive(Clone, Debug)]
pub struct SosProgram {
    nvars: usize,
    state_vars: usize,
    n_decision: usize,
    grams: Vec<GramBlock>,
    constraints: Vec<SosConstraint>,
    equalities: Vec<AffExpr>,
    nonnegatives: Vec<AffExpr>,
    objective: AffExpr,
}

impl SosProgram {
    /// An empty program over polynomials in `nvars` state variables.
    pub fn new(nvars: usize) -> SosProgram {
        SosProgram {
            nvars,
            state_vars: nvars,
            n_decision: 0,
            grams: Vec::new(),
            constraints: Vec::new(),
            equalities: Vec::new(),
            nonnegatives: Vec::new(),
            objective: AffExpr::default(),
        }
    }

    /// An empty program over polynomials in `state_vars` states followed by parameters
    /// (`nvars` in all): Gram bases also bound the degree in the states and in the
    /// parameters separately (see [`gram_basis`]).
    pub fn with_parameters(nvars: usize, state_vars: usize) -> SosProgram {
        SosProgram {
            state_vars: state_vars.min(nvars),
            ..SosProgram::new(nvars)
        }
    }

    /// Number of polynomial variables.
    pub fn nvars(&self) -> usize {
        self.nvars
    }

    /// A new free scalar decision variable.
    pub fn new_scalar(&mut self) -> VarId {
        self.n_decision += 1;
        self.n_decision - 1
    }

    /// A free polynomial with one decision coefficient per monomial of `basis`.
    pub fn new_free_poly(&mut self, basis: &[Mono]) -> AffPoly {
        let mut p = AffPoly::zero(self.nvars);
        for m in basis {
            let v = self.new_scalar();
            p.add_term(*m, &AffExpr::var(v, 1.0), 1.0);
        }
        p
    }

    fn new_gram(&mut self, basis: Vec<Mono>, margin: Margin) -> usize {
        let first = self.n_decision;
        self.n_decision += svec::triangle_len(basis.len());
        self.grams.push(GramBlock {
            basis,
            first_var: first,
            margin,
        });
        self.grams.len() - 1
    }

    /// A new SOS decision polynomial `z' Q z` over `basis` with `Q >= margin * I`; returns
    /// the polynomial and its Gram block index.
    pub fn new_sos_poly(&mut self, basis: Vec<Mono>, margin: Margin) -> (AffPoly, usize) {
        let g = self.new_gram(basis, margin);
        (self.grams[g].quadratic_form(self.nvars), g)
    }

    /// Requires `poly` to be SOS with Gram margin `margin`; returns the constraint index.
    /// The Gram basis comes from [`gram_basis`].
    pub fn require_sos(&mut self, name: &str, poly: AffPoly, margin: Margin) -> usize {
        let basis = gram_basis(&poly.support(), self.nvars, self.state_vars);
        let g = self.new_gram(basis, margin);
        self.constraints.push(SosConstraint {
            name: name.into(),
            poly,
            gram: g,
        });
        self.constraints.len() - 1
    }

    /// Requires `e == 0`.
    pub fn require_zero(&mut self, e: AffExpr) {
        self.equalities.push(e);
    }

    /// Requires `e >= 0`.
    pub fn require_nonnegative(&mut self, e: AffExpr) {
        self.nonnegatives.push(e);
    }

    /// Sets the objective to minimise.
    pub fn minimize(&mut self, e: AffExpr) {
        self.objective = e;
    }

    /// A common Gram margin `t` with `t <= 1`, maximised (the objective): `Q >= t I` for
    /// every Gram matrix given `Margin::Var(t)`, so that the solution is strictly inside.
    pub fn maximize_margin(&mut self) -> VarId {
        let t = self.new_scalar();
        let mut cap = AffExpr::var(t, -1.0);
        cap.constant = 1.0;
        self.require_nonnegative(cap);
        self.minimize(AffExpr::var(t, -1.0));
        t
    }

    /// The Gram blocks.
    pub fn grams(&self) -> &[GramBlock] {
        &self.grams
    }

    /// The SOS constraints.
    pub fn constraints(&self) -> &[SosConstraint] {
        &self.constraints
    }

    /// Number of scalar decision variables.
    pub fn n_decision(&self) -> usize {
        self.n_decision
    }

    /// Coefficient-matching rows of every SOS constraint: `poly_m - (z'Qz)_m == 0` for each
    /// monomial `m`.
    fn matching_rows(&self) -> Vec<AffExpr> {
        let mut rows = Vec::new();
        for c in &self.constraints {
            let gram = self.grams[c.gram].quadratic_form(self.nvars);
            let diff = c.poly.sub(&gram);
            let mut all: BTreeMap<Mono, AffExpr> = BTreeMap::new();
            for (m, e) in diff.terms() {
                all.insert(*m, e.clone());
            }
            rows.extend(all.into_values());
        }
        rows
    }
}

/// Chooses a Gram basis for a polynomial with the given support: monomials whose total
/// degree lies in `[ceil(dmin/2), floor(dmax/2)]` and whose exponent of each variable lies in
/// `[ceil(emin_i/2), floor(emax_i/2)]`, and likewise for the degree in the first
/// `state_vars` variables and in the rest (degree bounds of the half Newton polytope: each is
/// a linear function of the exponents, so its range over the polytope is set by the
/// support). Sound: no monomial outside these bounds can appear in any SOS decomposition.
pub fn gram_basis(support: &[Mono], nvars: usize, state_vars: usize) -> Vec<Mono> {
    if support.is_empty() {
        return Vec::new();
    }
    let dmin = support.iter().map(|m| m.degree()).min().unwrap_or(0);
    let dmax = support.iter().map(|m| m.degree()).max().unwrap_or(0);
    let emin: Vec<u32> = (0..nvars)
        .map(|i| support.iter().map(|m| m.exp(i)).min().unwrap_or(0))
        .collect();
    let emax: Vec<u32> = (0..nvars)
        .map(|i| support.iter().map(|m| m.exp(i)).max().unwrap_or(0))
        .collect();
    let part = |m: Mono, r: std::ops::Range<usize>| -> u32 { r.map(|i| m.exp(i)).sum() };
    let range = |r: std::ops::Range<usize>| {
        let lo = support
            .iter()
            .map(|m| part(*m, r.clone()))
            .min()
            .unwrap_or(0);
        let hi = support
            .iter()
            .map(|m| part(*m, r.clone()))
            .max()
            .unwrap_or(0);
        (lo.div_ceil(2), hi / 2)
    };
    let (xs, us) = (range(0..state_vars), range(state_vars..nvars));
    Mono::all_up_to(nvars, dmin.div_ceil(2), dmax / 2)
        .into_iter()
        .filter(|m| (0..nvars).all(|i| m.exp(i) >= emin[i].div_ceil(2) && m.exp(i) <= emax[i] / 2))
        .filter(|m| {
            let (x, u) = (part(*m, 0..state_vars), part(*m, state_vars..nvars));
            (xs.0..=xs.1).contains(&x) && (us.0..=us.1).contains(&u)
        })
        .collect()
}

/// `max t  s.t.  p - t in SOS` with a plain PSD Gram block: the program and `t` (for the
/// solver tests).
#[cfg(test)]
pub(crate) fn lower_bound_program(p: &roaguard_models::Poly) -> (SosProgram, VarId) {
    let mut prog = SosProgram::new(p.nvars());
    let t = prog.new_scalar();
    let mut e = AffPoly::from_poly(p);
    e.add_term(Mono::ONE, &AffExpr::var(t, -1.0), 1.0);
    prog.require_sos("p - t", e, Margin::Fixed(0.0));
    prog.minimize(AffExpr::var(t, -1.0));
    (prog, t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use roaguard_models::Poly;

    #[test]
    fn basis_drops_constant_for_positive_definite_forms() {
        // x^2 + x^4 y^2: degrees 2..6 -> basis degrees 1..3; y exponent <= 1.
        let p = Poly::from_terms(2, &[(vec![2, 0], 1.0), (vec![4, 2], 1.0)]);
        let supp: Vec<Mono> = p.terms().map(|(m, _)| m).collect();
        let b = gram_basis(&supp, 2, 2);
        assert!(b
            .iter()
            .all(|m| m.degree() >= 1 && m.degree() <= 3 && m.exp(1) <= 1));
        assert!(b.contains(&Mono::from_exponents(&[2, 1])));
        assert!(!b.contains(&Mono::ONE));
    }
}
