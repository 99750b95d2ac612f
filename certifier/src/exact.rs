//! Exact rational arithmetic for the independent verifier: polynomials with `BigRational`
//! coefficients (every f64 is an exact dyadic rational), exact matrix inversion, and a
//! positive-definiteness proof by the fraction-free (Bareiss) elimination, which yields the
//! leading principal minors exactly (Sylvester's criterion).

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use roaguard_models::{Mono, Poly};
use std::collections::BTreeMap;

/// An exact rational number.
pub type Rational = BigRational;

/// The exact value of a finite `f64`.
pub fn rational(x: f64) -> Rational {
    BigRational::from_float(x).unwrap_or_else(Rational::zero)
}

/// The nearest `f64` (for reports; never used in a proof).
pub fn to_f64(q: &Rational) -> f64 {
    num_traits::ToPrimitive::to_f64(q).unwrap_or(f64::NAN)
}

/// A polynomial with exact rational coefficients in `n` variables (no zero terms stored).
#[derive(Clone, Debug, PartialEq)]
pub struct QPoly {
    n: usize,
    terms: BTreeMap<Mono, Rational>,
}

impl QPoly {
    /// The zero polynomial.
    pub fn zero(n: usize) -> QPoly {
        QPoly {
            n,
            terms: BTreeMap::new(),
        }
    }

    /// The exact value of a floating-point polynomial.
    pub fn from_poly(p: &Poly) -> QPoly {
        let mut q = QPoly::zero(p.nvars());
        for (m, c) in p.terms() {
            q.add_term(m, &rational(c));
        }
        q
    }

    /// The nearest floating-point polynomial.
    pub fn to_poly(&self) -> Poly {
        let mut p = Poly::zero(self.n);
        for (m, c) in &self.terms {
            p.add_term(*m, to_f64(c));
        }
        p
    }

    /// Number of variables.
    pub fn nvars(&self) -> usize {
        self.n
    }

    /// Adds `c * m`.
    pub fn add_term(&mut self, m: Mono, c: &Rational) {
        if c.is_zero() {
            return;
        }
        let e = self.terms.entry(m).or_insert_with(Rational::zero);
        *e += c;
        if e.is_zero() {
            self.terms.remove(&m);
        }
    }

    /// The terms in monomial order.
    pub fn terms(&self) -> impl Iterator<Item = (&Mono, &Rational)> {
        self.terms.iter()
    }

    /// `self + c * other`.
    pub fn add_scaled(&self, other: &QPoly, c: &Rational) -> QPoly {
        let mut out = self.clone();
        for (m, v) in &other.terms {
            out.add_term(*m, &(v * c));
        }
        out
    }

    /// `self - other`.
    pub fn sub(&self, other: &QPoly) -> QPoly {
        self.add_scaled(other, &-Rational::one())
    }

    /// `self + other`.
    pub fn add(&self, other: &QPoly) -> QPoly {
        self.add_scaled(other, &Rational::one())
    }

    /// `self + c`.
    pub fn add_const(&self, c: &Rational) -> QPoly {
        let mut out = self.clone();
        out.add_term(Mono::ONE, c);
        out
    }

    /// `self * other`.
    pub fn mul(&self, other: &QPoly) -> QPoly {
        let mut out = QPoly::zero(self.n);
        for (a, x) in &self.terms {
            for (b, y) in &other.terms {
                out.add_term(a.mul(*b), &(x * y));
            }
        }
        out
    }

    /// `d self / d z_var`.
    pub fn deriv(&self, var: usize) -> QPoly {
        let mut out = QPoly::zero(self.n);
        for (m, c) in &self.terms {
            let e = m.exp(var);
            if e > 0 {
                out.add_term(
                    m.with_exp(var, e - 1),
                    &(c * Rational::from_integer(e.into())),
                );
            }
        }
        out
    }

    /// `grad(self) . f`.
    pub fn lie_derivative(&self, f: &[QPoly]) -> QPoly {
        let mut out = QPoly::zero(self.n);
        for (i, fi) in f.iter().enumerate() {
            out = out.add(&self.deriv(i).mul(fi));
        }
        out
    }

    /// `self(M z)` for the row-major `n x n` matrix `M` (each `x_j = sum_k M_jk z_k`).
    pub fn linear_change(&self, m: &[Rational]) -> QPoly {
        let n = self.n;
        let lin: Vec<QPoly> = (0..n)
            .map(|j| {
                let mut p = QPoly::zero(n);
                for k in 0..n {
                    p.add_term(Mono::var(k), &m[j * n + k]);
                }
                p
            })
            .collect();
        let mut powers: BTreeMap<(usize, u32), QPoly> = BTreeMap::new();
        let mut out = QPoly::zero(n);
        for (mono, c) in &self.terms {
            let mut term = QPoly::zero(n);
            term.add_term(Mono::ONE, c);
            for (j, lj) in lin.iter().enumerate() {
                let e = mono.exp(j);
                if e == 0 {
                    continue;
                }
                let pw = powers
                    .entry((j, e))
                    .or_insert_with(|| {
                        let mut acc = QPoly::zero(n);
                        acc.add_term(Mono::ONE, &Rational::one());
                        for _ in 0..e {
                            acc = acc.mul(lj);
                        }
                        acc
                    })
                    .clone();
                term = term.mul(&pw);
            }
            out = out.add(&term);
        }
        out
    }
}

/// `z' Q z` over `basis` for a row-major `k x k` rational matrix.
pub fn gram_qpoly(basis: &[Mono], q: &[Rational], n: usize) -> QPoly {
    let k = basis.len();
    let mut p = QPoly::zero(n);
    for i in 0..k {
        for j in 0..k {
            p.add_term(basis[i].mul(basis[j]), &q[i * k + j]);
        }
    }
    p
}

/// The exact inverse of a row-major `n x n` rational matrix (Gauss-Jordan), or `None` when
/// it is singular.
pub fn inverse(a: &[Rational], n: usize) -> Option<Vec<Rational>> {
    let mut m: Vec<Vec<Rational>> = (0..n)
        .map(|i| {
            let mut row: Vec<Rational> = a[i * n..(i + 1) * n].to_vec();
            row.extend((0..n).map(|j| {
                if i == j {
                    Rational::one()
                } else {
                    Rational::zero()
                }
            }));
            row
        })
        .collect();
    for col in 0..n {
        let piv = (col..n).find(|&r| !m[r][col].is_zero())?;
        m.swap(col, piv);
        let p = m[col][col].clone();
        for v in m[col].iter_mut() {
            *v /= &p;
        }
        for r in 0..n {
            if r != col && !m[r][col].is_zero() {
                let f = m[r][col].clone();
                let (src, dst) = if r < col {
                    let (a, b) = m.split_at_mut(col);
                    (&b[0], &mut a[r])
                } else {
                    let (a, b) = m.split_at_mut(r);
                    (&a[col], &mut b[0])
                };
                for (d, s) in dst.iter_mut().zip(src.iter()) {
                    *d -= &f * s;
                }
            }
        }
    }
    Some(
        m.into_iter()
            .flat_map(|row| row.into_iter().skip(n))
            .collect(),
    )
}

/// Whether the symmetric row-major `k x k` rational matrix is positive definite, decided
/// exactly: the entries are scaled to integers and fraction-free Gaussian elimination
/// computes every leading principal minor, which must all be positive. Returns the index
/// of the first non-positive minor on failure.
pub fn positive_definite(a: &[Rational], k: usize) -> Result<(), usize> {
    if k == 0 {
        return Ok(());
    }
    // Common denominator: integers with the same signs of minors (scaling by a positive
    // number multiplies the j-th minor by a positive power of it).
    let mut den = BigInt::one();
    for v in a {
        let d = v.denom();
        let g = num_integer::Integer::gcd(&den, d);
        den = &den / &g * d;
    }
    let mut m: Vec<BigInt> = a.iter().map(|v| v.numer() * (&den / v.denom())).collect();
    let mut prev = BigInt::one();
    for p in 0..k {
        let pivot = m[p * k + p].clone();
        if !pivot.is_positive() {
            return Err(p);
        }
        for i in p + 1..k {
            for j in p + 1..k {
                let v = (&pivot * &m[i * k + j] - &m[i * k + p] * &m[p * k + j]) / &prev;
                m[i * k + j] = v;
            }
        }
        prev = pivot;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(x: i64) -> Rational {
        Rational::from_integer(x.into())
    }

    #[test]
    fn positive_definiteness_is_exact() {
        assert!(positive_definite(&[r(2), r(1), r(1), r(2)], 2).is_ok());
        // Singular (PSD but not PD) and indefinite matrices fail.
        assert_eq!(positive_definite(&[r(1), r(1), r(1), r(1)], 2), Err(1));
        assert_eq!(positive_definite(&[r(1), r(2), r(2), r(1)], 2), Err(1));
        // A tiny positive eigenvalue is still seen: [[1, 1], [1, 1 + 2^-60]].
        let tiny = rational(1.0 + f64::EPSILON) + rational(2f64.powi(-60));
        assert!(positive_definite(&[r(1), r(1), r(1), tiny], 2).is_ok());
        let h3 = [r(2), r(-1), r(0), r(-1), r(2), r(-1), r(0), r(-1), r(2)];
        assert!(positive_definite(&h3, 3).is_ok());
    }

    #[test]
    fn inverse_is_exact() {
        let a = [rational(0.1), rational(2.0), rational(3.0), rational(-0.7)];
        let b = inverse(&a, 2).unwrap();
        for i in 0..2 {
            for j in 0..2 {
                let s: Rational = (0..2).map(|k| &a[i * 2 + k] * &b[k * 2 + j]).sum();
                assert_eq!(s, if i == j { r(1) } else { r(0) });
            }
        }
        assert!(inverse(&[r(1), r(2), r(2), r(4)], 2).is_none());
    }

    #[test]
    fn linear_change_composes() {
        // p = x0^2 x1 at x = M z with M = [[1, 1], [0, 2]]: (z0 + z1)^2 (2 z1).
        let p = QPoly::from_poly(&Poly::from_terms(2, &[(vec![2, 1], 1.0)]));
        let q = p.linear_change(&[r(1), r(1), r(0), r(2)]);
        let expect = Poly::from_terms(
            2,
            &[(vec![2, 1], 2.0), (vec![1, 2], 4.0), (vec![0, 3], 2.0)],
        );
        assert_eq!(q, QPoly::from_poly(&expect));
    }
}
