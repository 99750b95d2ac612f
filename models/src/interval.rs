//! Closed intervals of reals with outward rounding, for rigorous enclosures.
//!
//! Every operation returns an interval that contains the exact real result for every pair
//! of reals in its operands. Rounding (directed, by hand): each endpoint is computed in
//! round-to-nearest, its exact rounding error is found with an error-free transformation
//! (TwoSum for `+`/`-`, a fused multiply-add for `*`, `/` and `sqrt`), and the endpoint is
//! moved one unit in the last place outward only when the error points outward. Exact
//! results stay exact (no spurious `[-5e-324, 5e-324]` around a zero). The elementary functions (`sin`,
//! `cos`, `exp`, `ln`, `atan`) of the platform's libm are accurate to about one ulp but not
//! guaranteed correctly rounded, so their endpoints move outward by [`LIBM_ULPS`] ulps.

use std::fmt;

/// Ulps an endpoint computed by a libm function is widened by.
pub const LIBM_ULPS: u32 = 4;

/// A closed interval `[lo, hi]` of reals (`lo <= hi`, both finite or infinite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iv {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// Why an interval operation has no finite enclosure.
#[derive(Clone, Debug, PartialEq)]
pub enum IvError {
    /// Division by an interval containing zero (`[lo, hi]` of the divisor).
    DivisionByZero(f64, f64),
    /// `sqrt` or `ln` of an interval reaching below their domain.
    Domain(&'static str, f64, f64),
}

impl fmt::Display for IvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IvError::DivisionByZero(lo, hi) => write!(
                f,
                "division by a quantity that ranges over [{lo:.6e}, {hi:.6e}], which contains 0"
            ),
            IvError::Domain(func, lo, hi) => write!(
                f,
                "{func} of a quantity that ranges over [{lo:.6e}, {hi:.6e}], outside its domain"
            ),
        }
    }
}

impl std::error::Error for IvError {}

fn down(v: f64) -> f64 {
    v.next_down()
}

fn up(v: f64) -> f64 {
    v.next_up()
}

/// `a + b` and the sign of `(a + b) - fl(a + b)` (TwoSum; 0 when exact).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    if !s.is_finite() {
        return (s, 0.0);
    }
    let bb = s - a;
    let err = (a - (s - bb)) + (b - bb);
    (s, err)
}

/// `a + b` rounded down.
fn add_dn(a: f64, b: f64) -> f64 {
    let (s, e) = two_sum(a, b);
    if e < 0.0 {
        down(s)
    } else {
        s
    }
}

/// `a + b` rounded up.
fn add_up(a: f64, b: f64) -> f64 {
    let (s, e) = two_sum(a, b);
    if e > 0.0 {
        up(s)
    } else {
        s
    }
}

/// `a * b` and the sign of the exact error `a b - fl(a b)` (by a fused multiply-add).
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    if !p.is_finite() || p == 0.0 && a != 0.0 && b != 0.0 {
        // Overflow, or underflow to zero: the sign of the error is the product's sign.
        return (
            p,
            if p == 0.0 {
                a.signum() * b.signum()
            } else {
                0.0
            },
        );
    }
    (p, a.mul_add(b, -p))
}

/// `a * b` rounded down.
fn mul_dn(a: f64, b: f64) -> f64 {
    let (p, e) = two_prod(a, b);
    if e < 0.0 || (e == 0.0 && p != 0.0 && p.abs() < f64::MIN_POSITIVE) {
        down(p)
    } else {
        p
    }
}

/// `a * b` rounded up.
fn mul_up(a: f64, b: f64) -> f64 {
    let (p, e) = two_prod(a, b);
    if e > 0.0 || (e == 0.0 && p != 0.0 && p.abs() < f64::MIN_POSITIVE) {
        up(p)
    } else {
        p
    }
}

/// `a / b` rounded down (`b != 0`).
fn div_dn(a: f64, b: f64) -> f64 {
    let q = a / b;
    if !q.is_finite() || q.abs() < f64::MIN_POSITIVE {
        return down(q);
    }
    // r = a - q b exactly; the true quotient is q + r / b.
    let r = (-q).mul_add(b, a);
    if r != 0.0 && (r < 0.0) != (b < 0.0) {
        down(q)
    } else {
        q
    }
}

/// `a / b` rounded up (`b != 0`).
fn div_up(a: f64, b: f64) -> f64 {
    -div_dn(-a, b)
}

fn down_by(mut v: f64, ulps: u32) -> f64 {
    for _ in 0..ulps {
        v = v.next_down();
    }
    v
}

fn up_by(mut v: f64, ulps: u32) -> f64 {
    for _ in 0..ulps {
        v = v.next_up();
    }
    v
}

impl Iv {
    /// The degenerate interval `[v, v]` (exact: `v` is a real number as it is).
    pub const fn point(v: f64) -> Iv {
        Iv { lo: v, hi: v }
    }

    /// `[lo, hi]`; the ends are swapped when given the wrong way round.
    pub fn new(lo: f64, hi: f64) -> Iv {
        if lo <= hi {
            Iv { lo, hi }
        } else {
            Iv { lo: hi, hi: lo }
        }
    }

    /// `[0, 0]`.
    pub const ZERO: Iv = Iv::point(0.0);

    /// `[1, 1]`.
    pub const ONE: Iv = Iv::point(1.0);

    /// Midpoint (rounded).
    pub fn mid(&self) -> f64 {
        0.5 * self.lo + 0.5 * self.hi
    }

    /// An upper bound on the half-width.
    pub fn rad(&self) -> f64 {
        0.5 * add_up(self.hi, -self.lo)
    }

    /// `max |v|` over the interval (exact).
    pub fn mag(&self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// Whether `v` lies in the interval.
    pub fn contains(&self, v: f64) -> bool {
        self.lo <= v && v <= self.hi
    }

    /// Whether `o` lies strictly inside this interval.
    pub fn contains_interior(&self, o: &Iv) -> bool {
        self.lo < o.lo && o.hi < self.hi
    }

    /// The smallest interval containing both.
    pub fn hull(&self, o: &Iv) -> Iv {
        Iv {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// Both ends finite.
    pub fn is_finite(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }

    /// `self + o`.
    pub fn add(&self, o: &Iv) -> Iv {
        Iv {
            lo: add_dn(self.lo, o.lo),
            hi: add_up(self.hi, o.hi),
        }
    }

    /// `self - o`.
    pub fn sub(&self, o: &Iv) -> Iv {
        Iv {
            lo: add_dn(self.lo, -o.hi),
            hi: add_up(self.hi, -o.lo),
        }
    }

    /// `-self` (exact).
    pub fn neg(&self) -> Iv {
        Iv {
            lo: -self.hi,
            hi: -self.lo,
        }
    }

    /// `self * o`.
    pub fn mul(&self, o: &Iv) -> Iv {
        if *self == Iv::ZERO || *o == Iv::ZERO {
            return Iv::ZERO;
        }
        let pairs = [
            (self.lo, o.lo),
            (self.lo, o.hi),
            (self.hi, o.lo),
            (self.hi, o.hi),
        ];
        // 0 * inf = NaN: such a product is 0 for every finite pair.
        let fix = |v: f64| if v.is_nan() { 0.0 } else { v };
        let lo = pairs
            .iter()
            .map(|(a, b)| fix(mul_dn(*a, *b)))
            .fold(f64::INFINITY, f64::min);
        let hi = pairs
            .iter()
            .map(|(a, b)| fix(mul_up(*a, *b)))
            .fold(f64::NEG_INFINITY, f64::max);
        Iv { lo, hi }
    }

    /// `c * self` for the real number `c`.
    pub fn scale(&self, c: f64) -> Iv {
        self.mul(&Iv::point(c))
    }

    /// `self^2` (tighter than `self * self` when the interval contains 0).
    pub fn sqr(&self) -> Iv {
        let (a, b) = (self.lo.abs(), self.hi.abs());
        let (small, big) = if self.contains(0.0) {
            (0.0, a.max(b))
        } else {
            (a.min(b), a.max(b))
        };
        Iv {
            lo: if small == 0.0 {
                0.0
            } else {
                mul_dn(small, small).max(0.0)
            },
            hi: mul_up(big, big),
        }
    }

    /// `1 / self`.
    pub fn recip(&self) -> Result<Iv, IvError> {
        if self.contains(0.0) {
            return Err(IvError::DivisionByZero(self.lo, self.hi));
        }
        Ok(Iv {
            lo: div_dn(1.0, self.hi),
            hi: div_up(1.0, self.lo),
        })
    }

    /// `self / o`.
    pub fn div(&self, o: &Iv) -> Result<Iv, IvError> {
        Ok(self.mul(&o.recip()?))
    }

    /// `self^k` for an integer `k >= 0`.
    pub fn powi(&self, k: u32) -> Iv {
        if k == 0 {
            return Iv::ONE;
        }
        if k.is_multiple_of(2) {
            self.sqr().powi(k / 2)
        } else {
            self.mul(&self.powi(k - 1))
        }
    }

    /// `sqrt(self)`; the interval must lie in `[0, inf)`.
    pub fn sqrt(&self) -> Result<Iv, IvError> {
        if self.lo < 0.0 {
            return Err(IvError::Domain("sqrt", self.lo, self.hi));
        }
        Ok(Iv {
            lo: down(self.lo.sqrt()).max(0.0),
            hi: up(self.hi.sqrt()),
        })
    }

    /// `exp(self)`.
    pub fn exp(&self) -> Iv {
        Iv {
            lo: down_by(self.lo.exp(), LIBM_ULPS).max(0.0),
            hi: up_by(self.hi.exp(), LIBM_ULPS),
        }
    }

    /// `ln(self)`; the interval must lie in `(0, inf)`.
    pub fn ln(&self) -> Result<Iv, IvError> {
        if self.lo <= 0.0 {
            return Err(IvError::Domain("ln", self.lo, self.hi));
        }
        Ok(Iv {
            lo: down_by(self.lo.ln(), LIBM_ULPS),
            hi: up_by(self.hi.ln(), LIBM_ULPS),
        })
    }

    /// `atan(self)` (increasing).
    pub fn atan(&self) -> Iv {
        Iv {
            lo: down_by(self.lo.atan(), LIBM_ULPS).max(-std::f64::consts::FRAC_PI_2 - 1e-15),
            hi: up_by(self.hi.atan(), LIBM_ULPS).min(std::f64::consts::FRAC_PI_2 + 1e-15),
        }
    }

    /// `sin(self)`.
    pub fn sin(&self) -> Iv {
        // sin(x) = cos(x - pi/2); the shift is enclosed with the rounding of pi/2.
        let shifted = self.sub(&half_pi());
        shifted.cos()
    }

    /// `cos(self)`.
    pub fn cos(&self) -> Iv {
        if !self.is_finite() || self.hi - self.lo >= 6.0 {
            return Iv::new(-1.0, 1.0);
        }
        let ends = [self.lo.cos(), self.hi.cos()];
        let mut lo = down_by(ends[0].min(ends[1]), LIBM_ULPS).max(-1.0);
        let mut hi = up_by(ends[0].max(ends[1]), LIBM_ULPS).min(1.0);
        // The extrema of cos are at k pi: 1 at even k, -1 at odd k. A multiple of pi within
        // the interval (decided with a safety margin for the rounding of pi) takes the bound.
        let pi = std::f64::consts::PI;
        let k_lo = (self.lo / pi - 1e-9).ceil() as i64;
        let k_hi = (self.hi / pi + 1e-9).floor() as i64;
        for k in k_lo..=k_hi {
            if k.rem_euclid(2) == 0 {
                hi = 1.0;
            } else {
                lo = -1.0;
            }
        }
        Iv { lo, hi }
    }
}

/// An enclosure of `pi / 2`.
fn half_pi() -> Iv {
    let h = std::f64::consts::FRAC_PI_2;
    Iv {
        lo: down(h),
        hi: up(h),
    }
}

impl fmt::Display for Iv {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{:.6e}, {:.6e}]", self.lo, self.hi)
    }
}

/// An enclosure of `p(x)` for every `x` in the box `b` (one interval per variable).
pub fn eval_poly(p: &crate::poly::Poly, b: &[Iv]) -> Iv {
    let mut acc = Iv::ZERO;
    for (m, c) in p.terms() {
        let mut t = Iv::point(c);
        for (i, bi) in b.iter().enumerate().take(p.nvars()) {
            let e = m.exp(i);
            if e > 0 {
                t = t.mul(&bi.powi(e));
            }
        }
        acc = acc.add(&t);
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dense samples of `[lo, hi]`.
    fn samples(iv: &Iv) -> Vec<f64> {
        (0..=200)
            .map(|k| iv.lo + (iv.hi - iv.lo) * k as f64 / 200.0)
            .collect()
    }

    #[test]
    fn elementary_functions_enclose_their_values() {
        for iv in [
            Iv::new(-0.3, 0.2),
            Iv::new(1.0, 2.5),
            Iv::new(-4.0, -1.4),
            Iv::new(3.0, 3.3),
            Iv::new(-7.0, 0.1),
        ] {
            let (s, c, e, a) = (iv.sin(), iv.cos(), iv.exp(), iv.atan());
            for x in samples(&iv) {
                assert!(s.contains(x.sin()), "sin {x} in {s}");
                assert!(c.contains(x.cos()), "cos {x} in {c}");
                assert!(e.contains(x.exp()), "exp {x} in {e}");
                assert!(a.contains(x.atan()), "atan {x} in {a}");
                assert!(iv.sqr().contains(x * x));
                assert!(iv.powi(3).contains(x * x * x));
            }
        }
        // The maximum of sin inside the interval is reached.
        assert_eq!(Iv::new(1.0, 2.0).sin().hi, 1.0);
        assert_eq!(Iv::new(3.0, 3.3).cos().lo, -1.0);
    }

    #[test]
    fn arithmetic_encloses_and_division_by_zero_is_an_error() {
        let a = Iv::new(-1.0, 2.0);
        let b = Iv::new(0.5, 3.0);
        let q = a.div(&b).unwrap();
        for x in samples(&a) {
            for y in samples(&b) {
                assert!(a.mul(&b).contains(x * y));
                assert!(q.contains(x / y));
                assert!(a.sub(&b).contains(x - y));
            }
        }
        assert!(matches!(b.div(&a), Err(IvError::DivisionByZero(..))));
        assert!(matches!(a.sqrt(), Err(IvError::Domain("sqrt", ..))));
        // Rounding is outward where the result is inexact, and exact results stay exact.
        let s = Iv::point(0.1).add(&Iv::point(0.2));
        assert!(s.lo < s.hi && s.lo <= 0.30000000000000004 && s.hi >= 0.30000000000000004);
        assert_eq!(Iv::point(1.0).sub(&Iv::point(1.0)), Iv::ZERO);
        assert_eq!(Iv::point(3.0).mul(&Iv::point(0.5)), Iv::point(1.5));
        let third = Iv::point(3.0).recip().unwrap();
        assert!(
            third.lo < third.hi && third.lo < 1.0 / 3.0 + 1e-16 && third.hi > 1.0 / 3.0 - 1e-16
        );
        assert_eq!(third.hi.next_down(), third.lo);
        let p = Iv::point(0.1).mul(&Iv::point(0.3));
        assert_eq!(p.hi.next_down(), p.lo);
    }
}
