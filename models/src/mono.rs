//! Monomials and the one monomial order used everywhere in roaguard.
//!
//! A [`Mono`] packs the exponents of up to [`MAX_VARS`] variables into a `u128`, one byte per
//! variable (variable 0 in the most significant byte). Exponents are at most 255.
//!
//! **Monomial order (graded lexicographic, as in seed 004 Eq 14):** `a` precedes `b` when
//! `deg a < deg b`, or the degrees are equal and the first non-zero entry of `a - b` is
//! positive. So with variables `(x, y)` the order is `1, x, y, x^2, xy, y^2, x^3, ...`.
//! Every listing, basis and file in roaguard uses this order.

use std::cmp::Ordering;
use std::fmt;

/// Largest number of variables a polynomial may have.
pub const MAX_VARS: usize = 16;

/// A monomial `x_0^e_0 * ... * x_{n-1}^e_{n-1}`, exponents packed one byte per variable.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Mono(u128);

impl Mono {
    /// The constant monomial `1`.
    pub const ONE: Mono = Mono(0);

    /// Builds a monomial from its exponents (length at most [`MAX_VARS`], each at most 255).
    ///
    /// # Panics
    /// If there are more than [`MAX_VARS`] exponents or one exceeds 255.
    pub fn from_exponents(exps: &[u32]) -> Mono {
        assert!(exps.len() <= MAX_VARS, "at most {MAX_VARS} variables");
        let mut packed = 0u128;
        for (i, &e) in exps.iter().enumerate() {
            assert!(e <= 255, "exponent {e} exceeds 255");
            packed |= (e as u128) << Self::shift(i);
        }
        Mono(packed)
    }

    /// The monomial `x_var` (exponent one in variable `var`).
    pub fn var(var: usize) -> Mono {
        assert!(var < MAX_VARS);
        Mono(1u128 << Self::shift(var))
    }

    fn shift(var: usize) -> u32 {
        (8 * (MAX_VARS - 1 - var)) as u32
    }

    /// Exponent of variable `var`.
    pub fn exp(self, var: usize) -> u32 {
        ((self.0 >> Self::shift(var)) & 0xff) as u32
    }

    /// The first `nvars` exponents.
    pub fn exponents(self, nvars: usize) -> Vec<u32> {
        (0..nvars).map(|i| self.exp(i)).collect()
    }

    /// Total degree (the sum of the 16 exponent bytes, added in 16-bit lanes so that no
    /// sum overflows).
    pub fn degree(self) -> u32 {
        const BYTES: u128 = 0x00ff_00ff_00ff_00ff_00ff_00ff_00ff_00ff;
        let lanes = (self.0 & BYTES) + ((self.0 >> 8) & BYTES);
        let halves = lanes as u64 as u128 + (lanes >> 64);
        let folded = (halves & 0xffff_ffff) + (halves >> 32);
        ((folded & 0xffff) + (folded >> 16)) as u32
    }

    /// Product of two monomials (exponents added).
    ///
    /// # Panics
    /// If an exponent would exceed 255.
    #[allow(clippy::should_implement_trait)]
    pub fn mul(self, other: Mono) -> Mono {
        for i in 0..MAX_VARS {
            assert!(self.exp(i) + other.exp(i) <= 255, "exponent overflow");
        }
        Mono(self.0 + other.0)
    }

    /// `self` with the exponent of `var` replaced by `e`.
    pub fn with_exp(self, var: usize, e: u32) -> Mono {
        assert!(e <= 255);
        let s = Self::shift(var);
        Mono((self.0 & !(0xffu128 << s)) | ((e as u128) << s))
    }

    /// True when only variables `0..nvars` appear.
    pub fn fits(self, nvars: usize) -> bool {
        (nvars..MAX_VARS).all(|i| self.exp(i) == 0)
    }

    /// The exponents packed in a `u64` as they were when monomials had at most 8
    /// variables (variable 0 in the most significant byte), for the version 1 fingerprint;
    /// `None` when a variable beyond the eighth appears.
    pub fn packed_u64(self) -> Option<u64> {
        self.fits(8).then_some((self.0 >> 64) as u64)
    }

    /// Evaluates the monomial at `x` (length at least the number of variables used).
    pub fn eval(self, x: &[f64]) -> f64 {
        let mut v = 1.0;
        for (i, &xi) in x.iter().enumerate().take(MAX_VARS) {
            let e = self.exp(i);
            if e > 0 {
                v *= xi.powi(e as i32);
            }
        }
        v
    }

    /// All monomials in `nvars` variables with total degree in `lo..=hi`, in monomial order
    /// (enumerated by [`roaguard_shared::next_graded_lex`], the one definition of the order).
    pub fn all_up_to(nvars: usize, lo: u32, hi: u32) -> Vec<Mono> {
        let mut out = Vec::new();
        if lo > hi {
            return out;
        }
        if nvars == 0 {
            if lo == 0 {
                out.push(Mono::ONE);
            }
            return out;
        }
        let mut e = vec![0u8; nvars];
        roaguard_shared::monomials::first_of_degree(&mut e, lo as u8);
        loop {
            let exps: Vec<u32> = e.iter().map(|v| *v as u32).collect();
            out.push(Mono::from_exponents(&exps));
            if !roaguard_shared::next_graded_lex(&mut e, hi) {
                break;
            }
        }
        out
    }
}

impl Ord for Mono {
    fn cmp(&self, other: &Self) -> Ordering {
        self.degree()
            .cmp(&other.degree())
            .then_with(|| other.0.cmp(&self.0))
    }
}

impl PartialOrd for Mono {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl fmt::Debug for Mono {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = (0..MAX_VARS)
            .rposition(|i| self.exp(i) > 0)
            .map_or(0, |i| i + 1);
        write!(f, "Mono{:?}", self.exponents(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_graded_lex() {
        let all = Mono::all_up_to(2, 0, 2);
        let exps: Vec<_> = all.iter().map(|m| m.exponents(2)).collect();
        assert_eq!(
            exps,
            vec![
                vec![0, 0],
                vec![1, 0],
                vec![0, 1],
                vec![2, 0],
                vec![1, 1],
                vec![0, 2]
            ]
        );
        let mut sorted = all.clone();
        sorted.sort();
        assert_eq!(sorted, all);
    }

    #[test]
    fn count_matches_binomial() {
        // C(n+d, d) monomials of degree <= d in n variables.
        assert_eq!(Mono::all_up_to(7, 0, 3).len(), 120);
        assert_eq!(Mono::all_up_to(4, 1, 2).len(), 14);
    }

    #[test]
    fn mul_and_eval() {
        let a = Mono::from_exponents(&[1, 2]);
        let b = Mono::from_exponents(&[3, 0]);
        assert_eq!(a.mul(b).exponents(2), vec![4, 2]);
        assert_eq!(a.eval(&[2.0, 3.0]), 18.0);
        assert_eq!(a.degree(), 3);
        // Exponents in every byte, summing past 255 and past one 16-bit lane.
        let e: Vec<u32> = (0..MAX_VARS as u32).map(|i| 200 + i).collect();
        let big = Mono::from_exponents(&e);
        assert_eq!(big.degree(), e.iter().sum::<u32>());
        assert_eq!(Mono::var(MAX_VARS - 1).degree(), 1);
        assert_eq!(Mono::var(0).packed_u64(), Some(1 << 56));
        assert_eq!(Mono::var(8).packed_u64(), None);
    }
}
