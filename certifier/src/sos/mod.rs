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
pub mod symmetry;

pub use affine::{AffExpr, AffPoly, VarId};
pub use csdp::{CsdpPoint, WarmStart};
pub use solve::{Backend, SdpSize, SideBySide, SolveOutcome, SolverSettings, AUTO_CSDP_GRAM};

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

/// The Gram matrix of one SOS polynomial: one block, or several when a sign symmetry makes
/// it block-diagonal ([`symmetry`]). Indexes [`SosProgram::gram_sets`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GramSetId(pub usize);

/// A named SOS constraint `poly in SOS`, represented through the Gram blocks of `gram`.
#[derive(Clone, Debug)]
pub struct SosConstraint {
    /// Name used in reports (`gamma containment`).
    pub name: String,
    /// The polynomial required to be SOS.
    pub poly: AffPoly,
    /// Its Gram blocks.
    pub gram: GramSetId,
}

/// A Gram matrix at a solution, over the whole basis of its blocks (the blocks' bases one
/// after the other; zero between blocks).
#[derive(Clone, Debug)]
pub struct GramMatrix {
    /// The monomial basis.
    pub basis: Vec<Mono>,
    /// The matrix, dense row-major.
    pub q: Vec<f64>,
}

impl GramMatrix {
    /// Size of the basis.
    pub fn size(&self) -> usize {
        self.basis.len()
    }
}

/// An SOS program: minimise a linear objective subject to SOS, equality and `>= 0`
/// constraints over scalar decision variables.
#[derive(Clone, Debug)]
pub struct SosProgram {
    nvars: usize,
    state_vars: usize,
    n_decision: usize,
    grams: Vec<GramBlock>,
    /// The blocks of each SOS polynomial's Gram matrix, indexes into `grams`.
    gram_sets: Vec<Vec<usize>>,
    /// Sign symmetries the program's multipliers keep ([`SosProgram::with_sign_symmetries`]).
    flips: Vec<symmetry::Flip>,
    /// Whether the program uses sign symmetries at all (default true; see
    /// [`SosProgram::without_sign_symmetry`]).
    sign_symmetry: bool,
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
            gram_sets: Vec::new(),
            flips: Vec::new(),
            sign_symmetry: true,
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

    /// The program with multipliers that keep the sign symmetries generated by `flips`
    /// (see [`symmetry`]): every [`SosProgram::new_sos_poly`] is then invariant under them,
    /// its Gram matrix block-diagonal by parity class. For a problem whose data keep them
    /// this loses nothing (the average over the group of any solution is a solution).
    /// On a program [`SosProgram::without_sign_symmetry`] the flips are ignored.
    pub fn with_sign_symmetries(mut self, flips: Vec<symmetry::Flip>) -> SosProgram {
        if self.sign_symmetry {
            self.flips = flips;
        }
        self
    }

    /// The program without sign symmetries of any kind: no declared flips, and
    /// [`SosProgram::require_sos`] keeps each Gram matrix whole (for comparisons: the split
    /// loses nothing in one SDP, but an iteration of SDPs may take another path).
    pub fn without_sign_symmetry(mut self) -> SosProgram {
        self.flips.clear();
        self.sign_symmetry = false;
        self
    }

    /// The monomials of `basis` that the program's sign symmetries keep (all of them without
    /// symmetries): the basis of a decision polynomial that must be invariant.
    pub fn invariant_monomials(&self, basis: &[Mono]) -> Vec<Mono> {
        basis
            .iter()
            .copied()
            .filter(|m| symmetry::parity_class(*m, self.nvars, &self.flips) == 0)
            .collect()
    }

    /// A new PSD matrix block over `basis` with `Q >= margin * I`, outside any SOS
    /// polynomial; returns its index in [`SosProgram::grams`] (for matrix conditions such as
    /// `[[lambda, 1], [1, mu]] >= 0`).
    pub fn new_psd_block(&mut self, basis: Vec<Mono>, margin: Margin) -> usize {
        let first = self.n_decision;
        self.n_decision += svec::triangle_len(basis.len());
        self.grams.push(GramBlock {
            basis,
            first_var: first,
            margin,
        });
        self.grams.len() - 1
    }

    /// A Gram matrix over `blocks` (one PSD block each, empty ones dropped).
    fn new_gram_set(&mut self, blocks: Vec<Vec<Mono>>, margin: Margin) -> GramSetId {
        let set = blocks
            .into_iter()
            .filter(|b| !b.is_empty())
            .map(|b| self.new_psd_block(b, margin))
            .collect();
        self.gram_sets.push(set);
        GramSetId(self.gram_sets.len() - 1)
    }

    /// `z' Q z` of a Gram set, as an affine polynomial in its blocks' variables.
    fn set_quadratic_form(&self, set: GramSetId) -> AffPoly {
        if let [g] = self.gram_sets[set.0][..] {
            return self.grams[g].quadratic_form(self.nvars);
        }
        let mut p = AffPoly::zero(self.nvars);
        for &g in &self.gram_sets[set.0] {
            p = p.add(&self.grams[g].quadratic_form(self.nvars));
        }
        p
    }

    /// A new SOS decision polynomial `z' Q z` over `basis` with `Q >= margin * I`; returns
    /// the polynomial and its Gram matrix. With sign symmetries
    /// ([`SosProgram::with_sign_symmetries`]) `Q` is block-diagonal by parity class.
    pub fn new_sos_poly(&mut self, basis: Vec<Mono>, margin: Margin) -> (AffPoly, GramSetId) {
        let blocks = symmetry::split_by_class(basis, self.nvars, &self.flips);
        let g = self.new_gram_set(blocks, margin);
        (self.set_quadratic_form(g), g)
    }

    /// Requires `poly` to be SOS with Gram margin `margin`; returns the constraint index.
    /// The Gram basis comes from [`gram_basis`]; the Gram matrix is block-diagonal by the
    /// parity classes of the sign flips that leave `poly`'s support unchanged
    /// ([`symmetry::invariant_flips`]), which loses nothing.
    pub fn require_sos(&mut self, name: &str, poly: AffPoly, margin: Margin) -> usize {
        let support = poly.support();
        let basis = gram_basis(&support, self.nvars, self.state_vars);
        let flips = if self.sign_symmetry {
            symmetry::invariant_flips(&support, self.nvars)
        } else {
            Vec::new()
        };
        let blocks = symmetry::split_by_class(basis, self.nvars, &flips);
        let g = self.new_gram_set(blocks, margin);
        self.constraints.push(SosConstraint {
            name: name.into(),
            poly,
            gram: g,
        });
        self.constraints.len() - 1
    }

    /// The Gram matrix `set` at the decision vector `y`, over the whole basis of its blocks.
    pub fn gram_matrix(&self, set: GramSetId, y: &[f64]) -> GramMatrix {
        let blocks = &self.gram_sets[set.0];
        let basis: Vec<Mono> = blocks
            .iter()
            .flat_map(|&g| self.grams[g].basis.iter().copied())
            .collect();
        let k = basis.len();
        let mut q = vec![0.0; k * k];
        let mut at = 0;
        for &g in blocks {
            let b = &self.grams[g];
            let (kb, v) = (b.size(), b.value(y));
            for i in 0..kb {
                q[(at + i) * k + at..(at + i) * k + at + kb]
                    .copy_from_slice(&v[i * kb..(i + 1) * kb]);
            }
            at += kb;
        }
        GramMatrix { basis, q }
    }

    /// The size of the largest Gram matrix: an SOS polynomial's blocks together, or a lone
    /// PSD block ([`SosProgram::new_psd_block`]).
    pub fn largest_gram_matrix(&self) -> usize {
        let sets = self
            .gram_sets
            .iter()
            .map(|set| set.iter().map(|&g| self.grams[g].size()).sum());
        let blocks = self.grams.iter().map(|g| g.size());
        sets.chain(blocks).max().unwrap_or(0)
    }

    /// The Gram matrix of constraint `c` at the decision vector `y` ([`SosProgram::gram_matrix`]).
    pub fn constraint_gram(&self, c: usize, y: &[f64]) -> GramMatrix {
        self.gram_matrix(self.constraints[c].gram, y)
    }

    /// The PSD blocks of the Gram matrix `set`.
    pub fn gram_blocks(&self, set: GramSetId) -> impl Iterator<Item = &GramBlock> + '_ {
        self.gram_sets[set.0].iter().map(|&g| &self.grams[g])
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

    /// The PSD blocks, in the order the solvers see them.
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
            let gram = self.set_quadratic_form(c.gram);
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

    /// `max t  s.t.  p - t - s (1 - |x|^2) in SOS, s in SOS` for a `p` even in each of
    /// its two variables, with the multiplier's sign symmetries `flips`: the lower bound and
    /// the PSD block sizes.
    fn ball_lower_bound(flips: Vec<symmetry::Flip>) -> (f64, Vec<usize>) {
        let p = Poly::from_terms(
            2,
            &[
                (vec![6, 0], 1.0),
                (vec![4, 0], 1.0),
                (vec![0, 4], 1.0),
                (vec![2, 2], 3.0),
                (vec![2, 0], -2.0),
                (vec![0, 2], -1.0),
            ],
        );
        let ball = Poly::from_terms(
            2,
            &[(vec![0, 0], 1.0), (vec![2, 0], -1.0), (vec![0, 2], -1.0)],
        );
        let mut prog = SosProgram::new(2).with_sign_symmetries(flips);
        let t = prog.new_scalar();
        let (s, _) = prog.new_sos_poly(Mono::all_up_to(2, 0, 2), Margin::Fixed(0.0));
        let mut e = AffPoly::from_poly(&p);
        e.add_term(Mono::ONE, &AffExpr::var(t, -1.0), 1.0);
        prog.require_sos(
            "p - t - s (1 - |x|^2)",
            e.sub(&s.mul_poly(&ball)),
            Margin::Fixed(0.0),
        );
        prog.minimize(AffExpr::var(t, -1.0));
        let (out, _, _) = prog.solve(&SolverSettings::default());
        let y = out.solution().expect("solved");
        (y[t], prog.grams().iter().map(|g| g.size()).collect())
    }

    #[test]
    fn a_sign_symmetric_program_splits_its_gram_matrices_and_loses_nothing() {
        let (plain, plain_blocks) = ball_lower_bound(Vec::new());
        let (split, split_blocks) = ball_lower_bound(vec![0b01, 0b10]);
        // Without symmetric multipliers the constraint is not invariant: one block each.
        assert_eq!(plain_blocks, vec![6, 10]);
        // With them: the four parity classes of 1, x, y, x^2, xy, y^2 for s ({1, x^2, y^2},
        // {x}, {y}, {xy}), then those of the cubic basis for the constraint (3, 3, 3, 1).
        assert_eq!(split_blocks, vec![3, 1, 1, 1, 3, 3, 3, 1]);
        assert!(
            (plain - split).abs() <= 1e-6 * (1.0 + plain.abs()),
            "{plain} against {split}"
        );
    }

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
