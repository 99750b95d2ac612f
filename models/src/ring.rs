//! The arithmetic a model's equations are written in once and evaluated in several ways:
//! numbers (simulation), polynomials (a fit's construction) and interval Taylor series (the
//! rigorous expansion of [`crate::nonpoly`]).

use crate::interval::Iv;
use crate::nonpoly::FieldError;
use crate::poly::Poly;
use crate::series::Series;

/// A commutative ring with real constants.
pub(crate) trait Ring: Clone {
    fn add(&self, o: &Self) -> Self;
    fn sub(&self, o: &Self) -> Self;
    fn mul(&self, o: &Self) -> Self;
    fn scale(&self, c: f64) -> Self;
    /// The constant `c` in the same space as `self`.
    fn constant_like(&self, c: f64) -> Self;
    /// `sum_k c[k] self^(d - k)` (`c` from the highest power down), by Horner's rule.
    fn horner(&self, c: &[f64]) -> Self {
        let mut acc = self.constant_like(c.first().copied().unwrap_or(0.0));
        for ck in c.iter().skip(1) {
            acc = acc.mul(self).add(&self.constant_like(*ck));
        }
        acc
    }
}

/// A [`Ring`] with the functions of flight-mechanics equations.
pub(crate) trait Elementary: Ring {
    fn sin(&self) -> Self;
    fn cos(&self) -> Self;
    /// `1 / self`; `term` names the quotient in the error when the divisor may be zero.
    fn recip(&self, term: &str) -> Result<Self, FieldError>;
}

impl Ring for Poly {
    fn add(&self, o: &Self) -> Self {
        self + o
    }
    fn sub(&self, o: &Self) -> Self {
        self - o
    }
    fn mul(&self, o: &Self) -> Self {
        self * o
    }
    fn scale(&self, c: f64) -> Self {
        Poly::scale(self, c)
    }
    fn constant_like(&self, c: f64) -> Self {
        Poly::constant(self.nvars(), c)
    }
}

impl Ring for f64 {
    fn add(&self, o: &Self) -> Self {
        self + o
    }
    fn sub(&self, o: &Self) -> Self {
        self - o
    }
    fn mul(&self, o: &Self) -> Self {
        self * o
    }
    fn scale(&self, c: f64) -> Self {
        self * c
    }
    fn constant_like(&self, c: f64) -> Self {
        c
    }
}

impl Elementary for f64 {
    fn sin(&self) -> Self {
        f64::sin(*self)
    }
    fn cos(&self) -> Self {
        f64::cos(*self)
    }
    fn recip(&self, _term: &str) -> Result<Self, FieldError> {
        Ok(1.0 / self)
    }
}

impl Ring for Series {
    fn add(&self, o: &Self) -> Self {
        Series::add(self, o)
    }
    fn sub(&self, o: &Self) -> Self {
        Series::sub(self, o)
    }
    fn mul(&self, o: &Self) -> Self {
        Series::mul(self, o)
    }
    fn scale(&self, c: f64) -> Self {
        Series::scale(self, c)
    }
    fn constant_like(&self, c: f64) -> Self {
        Series::constant(self.basis(), Iv::point(c))
    }
}

impl Elementary for Series {
    fn sin(&self) -> Self {
        Series::sin(self)
    }
    fn cos(&self) -> Self {
        Series::cos(self)
    }
    fn recip(&self, term: &str) -> Result<Self, FieldError> {
        Series::recip(self).map_err(|reason| FieldError {
            term: term.into(),
            reason,
        })
    }
}
