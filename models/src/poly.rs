//! Sparse multivariate polynomials with `f64` coefficients.
//!
//! A [`Poly`] lives in a fixed number of variables `x_0 .. x_{n-1}`; names are carried by the
//! caller (a model's state list, a parser's variable list) and passed in for printing. Terms
//! are kept in the crate's monomial order (see [`crate::mono`]), so listings, files and
//! comparisons are deterministic. Zero coefficients are never stored.

use crate::mono::{Mono, MAX_VARS};
use std::collections::BTreeMap;
use std::ops::{Add, Mul, Neg, Sub};

/// A polynomial in `nvars` variables.
#[derive(Clone, Debug, PartialEq)]
pub struct Poly {
    nvars: usize,
    terms: BTreeMap<Mono, f64>,
}

impl Poly {
    /// The zero polynomial in `nvars` variables.
    pub fn zero(nvars: usize) -> Poly {
        assert!(nvars <= MAX_VARS, "at most {MAX_VARS} variables");
        Poly {
            nvars,
            terms: BTreeMap::new(),
        }
    }

    /// The constant polynomial `c`.
    pub fn constant(nvars: usize, c: f64) -> Poly {
        let mut p = Poly::zero(nvars);
        p.add_term(Mono::ONE, c);
        p
    }

    /// The polynomial `x_var`.
    pub fn var(nvars: usize, var: usize) -> Poly {
        assert!(
            var < nvars,
            "variable {var} out of range for {nvars} variables"
        );
        let mut p = Poly::zero(nvars);
        p.add_term(Mono::var(var), 1.0);
        p
    }

    /// Builds a polynomial from `(exponents, coefficient)` pairs; repeated monomials add up.
    pub fn from_terms(nvars: usize, terms: &[(Vec<u32>, f64)]) -> Poly {
        let mut p = Poly::zero(nvars);
        for (e, c) in terms {
            assert_eq!(e.len(), nvars, "exponent vector length");
            p.add_term(Mono::from_exponents(e), *c);
        }
        p
    }

    /// Number of variables.
    pub fn nvars(&self) -> usize {
        self.nvars
    }

    /// Adds `c * m` in place.
    pub fn add_term(&mut self, m: Mono, c: f64) {
        debug_assert!(m.fits(self.nvars));
        if c == 0.0 {
            return;
        }
        let e = self.terms.entry(m).or_insert(0.0);
        *e += c;
        if *e == 0.0 {
            self.terms.remove(&m);
        }
    }

    /// Terms in monomial order.
    pub fn terms(&self) -> impl Iterator<Item = (Mono, f64)> + '_ {
        self.terms.iter().map(|(m, c)| (*m, *c))
    }

    /// Number of non-zero terms (see [`Poly::is_zero`] for emptiness).
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    /// True for the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    /// Coefficient of `m` (zero when absent).
    pub fn coeff(&self, m: Mono) -> f64 {
        self.terms.get(&m).copied().unwrap_or(0.0)
    }

    /// Total degree (0 for the zero polynomial).
    pub fn degree(&self) -> u32 {
        self.terms.keys().map(|m| m.degree()).max().unwrap_or(0)
    }

    /// Smallest total degree of a term (0 for the zero polynomial).
    pub fn min_degree(&self) -> u32 {
        self.terms.keys().map(|m| m.degree()).min().unwrap_or(0)
    }

    /// Largest absolute coefficient.
    pub fn max_abs_coeff(&self) -> f64 {
        self.terms.values().fold(0.0, |a, c| a.max(c.abs()))
    }

    /// `c * self`.
    pub fn scale(&self, c: f64) -> Poly {
        let mut p = Poly::zero(self.nvars);
        for (m, v) in self.terms() {
            p.add_term(m, c * v);
        }
        p
    }

    /// `self + c`.
    pub fn add_const(&self, c: f64) -> Poly {
        let mut p = self.clone();
        p.add_term(Mono::ONE, c);
        p
    }

    /// `self ^ k` by repeated squaring.
    pub fn pow(&self, k: u32) -> Poly {
        let mut result = Poly::constant(self.nvars, 1.0);
        let mut base = self.clone();
        let mut k = k;
        while k > 0 {
            if k & 1 == 1 {
                result = &result * &base;
            }
            k >>= 1;
            if k > 0 {
                base = &base * &base;
            }
        }
        result
    }

    /// Partial derivative with respect to variable `var`.
    pub fn deriv(&self, var: usize) -> Poly {
        let mut p = Poly::zero(self.nvars);
        for (m, c) in self.terms() {
            let e = m.exp(var);
            if e > 0 {
                p.add_term(m.with_exp(var, e - 1), c * e as f64);
            }
        }
        p
    }

    /// Gradient `[d/dx_0, ..., d/dx_{n-1}]`.
    pub fn gradient(&self) -> Vec<Poly> {
        (0..self.nvars).map(|i| self.deriv(i)).collect()
    }

    /// Lie derivative `grad(self) . f` along the vector field `f` (one polynomial per variable).
    pub fn lie_derivative(&self, f: &[Poly]) -> Poly {
        assert_eq!(f.len(), self.nvars, "vector field dimension");
        let mut out = Poly::zero(self.nvars);
        for (i, fi) in f.iter().enumerate() {
            let d = self.deriv(i);
            if !d.is_zero() {
                out = &out + &(&d * fi);
            }
        }
        out
    }

    /// Evaluates at `x` (length `nvars`).
    pub fn eval(&self, x: &[f64]) -> f64 {
        assert_eq!(x.len(), self.nvars, "evaluation point dimension");
        self.terms().map(|(m, c)| c * m.eval(x)).sum()
    }

    /// Simultaneous substitution `self(g_0(y), ..., g_{n-1}(y))`; all `g_i` share one variable
    /// count, which becomes the result's.
    pub fn compose(&self, g: &[Poly]) -> Poly {
        assert_eq!(g.len(), self.nvars, "one polynomial per variable");
        let m = g.first().map_or(0, |p| p.nvars);
        assert!(
            g.iter().all(|p| p.nvars == m),
            "substitutes must share variables"
        );
        // Cache powers of each substitute.
        let mut powers: Vec<Vec<Poly>> = g
            .iter()
            .map(|gi| vec![Poly::constant(m, 1.0), gi.clone()])
            .collect();
        let mut out = Poly::zero(m);
        for (mono, c) in self.terms() {
            let mut term = Poly::constant(m, c);
            for (i, gi) in g.iter().enumerate() {
                let e = mono.exp(i) as usize;
                if e == 0 {
                    continue;
                }
                while powers[i].len() <= e {
                    let next = &powers[i][powers[i].len() - 1] * gi;
                    powers[i].push(next);
                }
                term = &term * &powers[i][e];
            }
            out = &out + &term;
        }
        out
    }

    /// Replaces variable `var` by the polynomial `g` (same variable count); for closing a
    /// feedback loop (`delta_elev = K q + trim`) or holding a state at a value.
    pub fn substitute(&self, var: usize, g: &Poly) -> Poly {
        assert_eq!(g.nvars, self.nvars);
        let subs: Vec<Poly> = (0..self.nvars)
            .map(|i| {
                if i == var {
                    g.clone()
                } else {
                    Poly::var(self.nvars, i)
                }
            })
            .collect();
        self.compose(&subs)
    }

    /// Shift of origin: returns `q(z) = self(z + c)`, so that `q(0) = self(c)`.
    pub fn shift(&self, c: &[f64]) -> Poly {
        assert_eq!(c.len(), self.nvars);
        let subs: Vec<Poly> = (0..self.nvars)
            .map(|i| Poly::var(self.nvars, i).add_const(c[i]))
            .collect();
        self.compose(&subs)
    }

    /// The quadratic form `x'Mx` for an `nvars x nvars` row-major matrix `M`.
    pub fn quadratic_form(m: &[f64], nvars: usize) -> Poly {
        let mut v = Poly::zero(nvars);
        for i in 0..nvars {
            for j in 0..nvars {
                v.add_term(Mono::var(i).mul(Mono::var(j)), m[i * nvars + j]);
            }
        }
        v
    }

    /// Linear change of variables: returns `q(z) = self(M z)` for an `nvars x nvars` row-major
    /// matrix `M` (diagonal scaling is the special case `M = diag(d)`).
    pub fn linear_change(&self, m: &[f64]) -> Poly {
        let n = self.nvars;
        assert_eq!(m.len(), n * n, "matrix size");
        let subs: Vec<Poly> = (0..n)
            .map(|i| {
                let mut p = Poly::zero(n);
                for j in 0..n {
                    p.add_term(Mono::var(j), m[i * n + j]);
                }
                p
            })
            .collect();
        self.compose(&subs)
    }

    /// Maps this polynomial into `new_nvars` variables: old variable `i` becomes new variable
    /// `map[i]`. Old variables with `map[i] == None` must not appear.
    ///
    /// # Panics
    /// If a dropped variable appears in a term.
    pub fn remap_vars(&self, new_nvars: usize, map: &[Option<usize>]) -> Poly {
        assert_eq!(map.len(), self.nvars);
        let mut p = Poly::zero(new_nvars);
        for (m, c) in self.terms() {
            let mut e = vec![0u32; new_nvars];
            for (i, target) in map.iter().enumerate() {
                let ei = m.exp(i);
                match target {
                    Some(j) => e[*j] += ei,
                    None => assert!(ei == 0, "variable {i} still appears; substitute it first"),
                }
            }
            p.add_term(Mono::from_exponents(&e), c);
        }
        p
    }

    /// Drops every term of total degree above `max_degree`.
    pub fn truncate_degree(&self, max_degree: u32) -> Poly {
        self.filter(|m, _| m.degree() <= max_degree)
    }

    /// Drops every term with `|coefficient| < tol` (the seeds' `cleanpoly`).
    pub fn clean(&self, tol: f64) -> Poly {
        self.filter(|_, c| c.abs() >= tol)
    }

    /// Keeps only the terms for which `keep(monomial, coefficient)` is true.
    pub fn filter(&self, keep: impl Fn(Mono, f64) -> bool) -> Poly {
        Poly {
            nvars: self.nvars,
            terms: self
                .terms
                .iter()
                .filter(|(m, c)| keep(**m, **c))
                .map(|(m, c)| (*m, *c))
                .collect(),
        }
    }

    /// Prints in the papers' style with the given variable names: terms in *descending*
    /// monomial order, coefficients with `sig` significant digits, e.g.
    /// `-1.492*alpha^3 + 4.238*alpha^2 + 0.9228*q`.
    pub fn to_string_with(&self, names: &[&str], sig: usize) -> String {
        self.format(names, |c| format_sig(c, sig))
    }

    /// Prints with round-trip exact coefficients (shortest representation that parses back
    /// to the same `f64`), for model files.
    pub fn to_string_exact(&self, names: &[&str]) -> String {
        self.format(names, |c| format!("{c:?}"))
    }

    fn format(&self, names: &[&str], fmt_coeff: impl Fn(f64) -> String) -> String {
        assert_eq!(names.len(), self.nvars, "one name per variable");
        if self.is_zero() {
            return "0".to_string();
        }
        let mut s = String::new();
        // Highest degree first; within a degree, in monomial order (a^2, a q, q^2).
        let mut sorted: Vec<(&Mono, &f64)> = self.terms.iter().collect();
        sorted.sort_by_key(|(m, _)| (std::cmp::Reverse(m.degree()), **m));
        for (k, (m, c)) in sorted.into_iter().enumerate() {
            let (sign, mag) = if *c < 0.0 { ("-", -c) } else { ("+", *c) };
            if k == 0 {
                if sign == "-" {
                    s.push('-');
                }
            } else {
                s.push_str(&format!(" {sign} "));
            }
            let mut factors = Vec::new();
            for (i, name) in names.iter().enumerate() {
                match m.exp(i) {
                    0 => {}
                    1 => factors.push(name.to_string()),
                    e => factors.push(format!("{name}^{e}")),
                }
            }
            let coeff = fmt_coeff(mag);
            if factors.is_empty() {
                s.push_str(&coeff);
            } else if mag == 1.0 {
                s.push_str(&factors.join("*"));
            } else {
                s.push_str(&coeff);
                s.push('*');
                s.push_str(&factors.join("*"));
            }
        }
        s
    }
}

/// Formats `x` with `sig` significant digits, in plain or exponent notation as is shorter.
pub fn format_sig(x: f64, sig: usize) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let e = x.abs().log10().floor() as i32;
    if (-3..6).contains(&e) {
        let decimals = (sig as i32 - 1 - e).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.prec$e}", prec = sig.saturating_sub(1))
    }
}

impl Add for &Poly {
    type Output = Poly;
    fn add(self, rhs: &Poly) -> Poly {
        assert_eq!(self.nvars, rhs.nvars, "variable count mismatch");
        let mut p = self.clone();
        for (m, c) in rhs.terms() {
            p.add_term(m, c);
        }
        p
    }
}

impl Sub for &Poly {
    type Output = Poly;
    fn sub(self, rhs: &Poly) -> Poly {
        assert_eq!(self.nvars, rhs.nvars, "variable count mismatch");
        let mut p = self.clone();
        for (m, c) in rhs.terms() {
            p.add_term(m, -c);
        }
        p
    }
}

impl Mul for &Poly {
    type Output = Poly;
    fn mul(self, rhs: &Poly) -> Poly {
        assert_eq!(self.nvars, rhs.nvars, "variable count mismatch");
        let mut acc: BTreeMap<Mono, f64> = BTreeMap::new();
        for (ma, ca) in self.terms() {
            for (mb, cb) in rhs.terms() {
                *acc.entry(ma.mul(mb)).or_insert(0.0) += ca * cb;
            }
        }
        acc.retain(|_, c| *c != 0.0);
        Poly {
            nvars: self.nvars,
            terms: acc,
        }
    }
}

impl Neg for &Poly {
    type Output = Poly;
    fn neg(self) -> Poly {
        self.scale(-1.0)
    }
}

impl Neg for Poly {
    type Output = Poly;
    fn neg(self) -> Poly {
        self.scale(-1.0)
    }
}

macro_rules! owned_ops {
    ($tr:ident, $f:ident) => {
        impl $tr for Poly {
            type Output = Poly;
            fn $f(self, rhs: Poly) -> Poly {
                (&self).$f(&rhs)
            }
        }
        impl $tr<&Poly> for Poly {
            type Output = Poly;
            fn $f(self, rhs: &Poly) -> Poly {
                (&self).$f(rhs)
            }
        }
    };
}
owned_ops!(Add, add);
owned_ops!(Sub, sub);
owned_ops!(Mul, mul);

/// Jacobian `d f_i / d x_j` of a polynomial vector field at `x`, row-major `n x n`.
pub fn jacobian_at(f: &[Poly], x: &[f64]) -> Vec<f64> {
    let n = f.len();
    let mut j = vec![0.0; n * n];
    for (i, fi) in f.iter().enumerate() {
        for k in 0..n {
            j[i * n + k] = fi.deriv(k).eval(x);
        }
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xy() -> (Poly, Poly) {
        (Poly::var(2, 0), Poly::var(2, 1))
    }

    #[test]
    fn arithmetic_and_pow() {
        let (x, y) = xy();
        let p = (&x + &y).pow(3);
        assert_eq!(p.coeff(Mono::from_exponents(&[2, 1])), 3.0);
        assert_eq!(p.len(), 4);
        let z = &p - &p;
        assert!(z.is_zero());
        assert_eq!((&x * &y).eval(&[2.0, 5.0]), 10.0);
    }

    #[test]
    fn derivative_and_lie() {
        let (x, y) = xy();
        let v = &(&x * &x) + &(&y * &y).scale(2.0);
        let f = vec![-x.clone(), -y.pow(3)];
        let vdot = v.lie_derivative(&f);
        // d/dt (x^2 + 2 y^2) = -2x^2 - 4 y^4
        assert_eq!(vdot.coeff(Mono::from_exponents(&[2, 0])), -2.0);
        assert_eq!(vdot.coeff(Mono::from_exponents(&[0, 4])), -4.0);
        assert_eq!(vdot.len(), 2);
    }

    #[test]
    fn shift_and_linear_change() {
        let (x, y) = xy();
        let p = &(&x * &x) + &y;
        let q = p.shift(&[1.0, 2.0]);
        assert!((q.eval(&[0.5, -1.0]) - p.eval(&[1.5, 1.0])).abs() < 1e-15);
        let r = p.linear_change(&[2.0, 0.0, 1.0, 3.0]);
        assert!((r.eval(&[1.0, 1.0]) - p.eval(&[2.0, 4.0])).abs() < 1e-15);
    }

    #[test]
    fn substitute_and_remap() {
        // f(x, u) = x + u^2 with u = 3x  -> x + 9x^2, then drop u.
        let x = Poly::var(2, 0);
        let u = Poly::var(2, 1);
        let f = &x + &(&u * &u);
        let closed = f.substitute(1, &x.scale(3.0));
        let g = closed.remap_vars(1, &[Some(0), None]);
        assert_eq!(g.coeff(Mono::from_exponents(&[2])), 9.0);
        assert_eq!(g.coeff(Mono::from_exponents(&[1])), 1.0);
    }

    #[test]
    fn truncate_and_clean() {
        let (x, y) = xy();
        let p = &(&x.pow(6) + &y.scale(1e-9)) + &x;
        assert_eq!(p.truncate_degree(5).len(), 2);
        assert_eq!(p.clean(1e-6).len(), 2);
    }

    #[test]
    fn printing() {
        let (x, y) = xy();
        let p = &(&x.pow(3).scale(-1.492063) + &y.scale(0.92266)) + &Poly::constant(2, 0.5);
        assert_eq!(
            p.to_string_with(&["a", "q"], 4),
            "-1.492*a^3 + 0.9227*q + 0.5"
        );
        let exact = p.to_string_exact(&["a", "q"]);
        assert!(exact.contains("1.492063"));
    }

    #[test]
    fn jacobian() {
        let (x, y) = xy();
        let f = vec![&x * &y, &x + &y.pow(2)];
        assert_eq!(jacobian_at(&f, &[2.0, 3.0]), vec![3.0, 2.0, 1.0, 6.0]);
    }
}
