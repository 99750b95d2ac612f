//! Truncated multivariate Taylor series with interval coefficients: the expander of
//! non-polynomial fields.
//!
//! A [`Series`] over a base box `X` (one interval per variable) in the offsets `h` stands for
//! `sum_|a| <= order c_a h^a`. Built from [`Series::var`] (`X_i + h_i`) and the operations
//! below, the coefficient `c_a` of a field's series encloses `d^a f(xi) / a!` for every
//! point `xi` of `X`: each operation applies the exact Taylor-coefficient rule of its
//! function to interval enclosures (inclusion isotonicity). With a degenerate box (a point)
//! the coefficients enclose the Taylor coefficients at that point; over a box they bound
//! the derivatives there, which is what a Lagrange remainder needs.

use crate::interval::{Iv, IvError};
use crate::mono::Mono;
use std::collections::HashMap;
use std::sync::Arc;

/// The monomials of a series space and their product table.
#[derive(Debug)]
pub struct SeriesBasis {
    nvars: usize,
    order: u32,
    /// All monomials of degree `0..=order`, graded.
    monos: Vec<Mono>,
    index: HashMap<Mono, usize>,
    /// For each monomial `i`: every `(j, k)` with `monos[i] * monos[j] = monos[k]` within
    /// the order.
    products: Vec<Vec<(usize, usize)>>,
}

impl SeriesBasis {
    /// The space of series in `nvars` offsets truncated at total degree `order`.
    pub fn new(nvars: usize, order: u32) -> Arc<SeriesBasis> {
        let monos = Mono::all_up_to(nvars, 0, order);
        let index: HashMap<Mono, usize> = monos.iter().enumerate().map(|(i, m)| (*m, i)).collect();
        let products = monos
            .iter()
            .map(|a| {
                monos
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| a.degree() + b.degree() <= order)
                    .map(|(j, b)| (j, index[&a.mul(*b)]))
                    .collect()
            })
            .collect();
        Arc::new(SeriesBasis {
            nvars,
            order,
            monos,
            index,
            products,
        })
    }

    /// Number of offset variables.
    pub fn nvars(&self) -> usize {
        self.nvars
    }

    /// Truncation order.
    pub fn order(&self) -> u32 {
        self.order
    }

    /// The monomials, graded.
    pub fn monos(&self) -> &[Mono] {
        &self.monos
    }
}

/// A truncated Taylor series with interval coefficients (see the module documentation).
#[derive(Clone, Debug)]
pub struct Series {
    basis: Arc<SeriesBasis>,
    coeffs: Vec<Iv>,
}

impl Series {
    /// The constant `c`.
    pub fn constant(basis: &Arc<SeriesBasis>, c: Iv) -> Series {
        let mut coeffs = vec![Iv::ZERO; basis.monos.len()];
        coeffs[0] = c;
        Series {
            basis: basis.clone(),
            coeffs,
        }
    }

    /// The variable `x_i = base + h_i` over the interval `base`.
    pub fn var(basis: &Arc<SeriesBasis>, i: usize, base: Iv) -> Series {
        let mut s = Series::constant(basis, base);
        if basis.order >= 1 {
            s.coeffs[basis.index[&Mono::var(i)]] = Iv::ONE;
        }
        s
    }

    /// The coefficient of `h^m` (zero above the order).
    pub fn coeff(&self, m: Mono) -> Iv {
        self.basis
            .index
            .get(&m)
            .map_or(Iv::ZERO, |&i| self.coeffs[i])
    }

    /// Every `(monomial, coefficient)`, graded.
    pub fn terms(&self) -> impl Iterator<Item = (Mono, Iv)> + '_ {
        self.basis
            .monos
            .iter()
            .cloned()
            .zip(self.coeffs.iter().cloned())
    }

    /// The constant term: an enclosure of the function's values over the base box.
    pub fn value(&self) -> Iv {
        self.coeffs[0]
    }

    /// The series space.
    pub fn basis(&self) -> &Arc<SeriesBasis> {
        &self.basis
    }

    fn zip(&self, o: &Series, op: impl Fn(&Iv, &Iv) -> Iv) -> Series {
        Series {
            basis: self.basis.clone(),
            coeffs: self
                .coeffs
                .iter()
                .zip(&o.coeffs)
                .map(|(a, b)| op(a, b))
                .collect(),
        }
    }

    /// `self + o`.
    pub fn add(&self, o: &Series) -> Series {
        self.zip(o, Iv::add)
    }

    /// `self - o`.
    pub fn sub(&self, o: &Series) -> Series {
        self.zip(o, Iv::sub)
    }

    /// `-self`.
    pub fn neg(&self) -> Series {
        self.map(|c| c.neg())
    }

    fn map(&self, op: impl Fn(&Iv) -> Iv) -> Series {
        Series {
            basis: self.basis.clone(),
            coeffs: self.coeffs.iter().map(op).collect(),
        }
    }

    /// `c * self` for the real number `c`.
    pub fn scale(&self, c: f64) -> Series {
        self.map(|v| v.scale(c))
    }

    /// `self + c`.
    pub fn add_const(&self, c: Iv) -> Series {
        let mut s = self.clone();
        s.coeffs[0] = s.coeffs[0].add(&c);
        s
    }

    /// `self * o`, truncated at the order.
    pub fn mul(&self, o: &Series) -> Series {
        let mut out = vec![Iv::ZERO; self.coeffs.len()];
        for (i, a) in self.coeffs.iter().enumerate() {
            if *a == Iv::ZERO {
                continue;
            }
            for &(j, k) in &self.basis.products[i] {
                let b = &o.coeffs[j];
                if *b != Iv::ZERO {
                    out[k] = out[k].add(&a.mul(b));
                }
            }
        }
        Series {
            basis: self.basis.clone(),
            coeffs: out,
        }
    }

    /// `self^k`.
    pub fn powi(&self, k: u32) -> Series {
        let mut acc = Series::constant(&self.basis, Iv::ONE);
        for _ in 0..k {
            acc = acc.mul(self);
        }
        acc
    }

    /// `g(self)` for a function with the Taylor coefficients `g[n]` (enclosures of
    /// `g^(n)(c) / n!` over the constant term `c`): `sum_n g[n] (self - c)^n` by Horner.
    fn compose(&self, g: &[Iv]) -> Series {
        let mut tail = self.clone();
        tail.coeffs[0] = Iv::ZERO;
        let top = self.basis.order as usize;
        let mut acc = Series::constant(&self.basis, g[top]);
        for n in (0..top).rev() {
            acc = acc.mul(&tail).add_const(g[n]);
        }
        acc
    }

    fn factorials(&self) -> Vec<f64> {
        let mut f = vec![1.0; self.basis.order as usize + 1];
        for n in 1..f.len() {
            f[n] = f[n - 1] * n as f64;
        }
        f
    }

    /// `sin(self)`.
    pub fn sin(&self) -> Series {
        self.trig(false)
    }

    /// `cos(self)`.
    pub fn cos(&self) -> Series {
        self.trig(true)
    }

    fn trig(&self, cosine: bool) -> Series {
        let c = self.value();
        let (s, co) = (c.sin(), c.cos());
        // d^n sin = sin, cos, -sin, -cos, ...; cos starts one step later.
        let cycle = [s, co, s.neg(), co.neg()];
        let start = usize::from(cosine);
        let g: Vec<Iv> = self
            .factorials()
            .iter()
            .enumerate()
            .map(|(n, f)| inv_factorial(cycle[(n + start) % 4], *f))
            .collect();
        self.compose(&g)
    }

    /// `exp(self)`.
    pub fn exp(&self) -> Series {
        let e = self.value().exp();
        let g: Vec<Iv> = self
            .factorials()
            .iter()
            .map(|f| inv_factorial(e, *f))
            .collect();
        self.compose(&g)
    }

    /// `1 / self`; the value must stay away from 0 over the base box.
    pub fn recip(&self) -> Result<Series, IvError> {
        let r = self.value().recip()?;
        // 1/(c + t) = sum (-1)^n t^n / c^(n+1).
        let mut g = vec![r];
        for n in 1..=self.basis.order as usize {
            g.push(g[n - 1].mul(&r).neg());
        }
        Ok(self.compose(&g))
    }

    /// `self / o`.
    pub fn div(&self, o: &Series) -> Result<Series, IvError> {
        Ok(self.mul(&o.recip()?))
    }

    /// `sqrt(self)`; the value must stay positive over the base box.
    pub fn sqrt(&self) -> Result<Series, IvError> {
        let c = self.value();
        if c.lo <= 0.0 {
            return Err(IvError::Domain("sqrt", c.lo, c.hi));
        }
        let (root, inv) = (c.sqrt()?, c.recip()?);
        // sqrt(c + t) = sqrt(c) sum binom(1/2, n) (t / c)^n.
        let mut g = vec![root];
        // binom(1/2, n) as an interval: the recurrence divides by n, which is not exact.
        let mut binom = Iv::ONE;
        let mut pow = Iv::ONE;
        for n in 1..=self.basis.order as usize {
            binom = binom
                .mul(&Iv::point(0.5 - (n - 1) as f64))
                .mul(&recip_of(n as f64));
            pow = pow.mul(&inv);
            g.push(root.mul(&pow).mul(&binom));
        }
        Ok(self.compose(&g))
    }

    /// `ln(self)`; the value must stay positive over the base box.
    pub fn ln(&self) -> Result<Series, IvError> {
        let c = self.value();
        let inv = c.recip()?;
        let mut g = vec![c.ln()?];
        let mut pow = Iv::ONE;
        for n in 1..=self.basis.order as usize {
            pow = pow.mul(&inv);
            let term = pow.mul(&recip_of(n as f64));
            g.push(if n % 2 == 1 { term } else { term.neg() });
        }
        Ok(self.compose(&g))
    }

    /// `atan(self)`.
    pub fn atan(&self) -> Series {
        let c = self.value();
        let order = self.basis.order as usize;
        // atan' = 1 / w with w(t) = 1 + (c + t)^2 = w0 + w1 t + t^2: the reciprocal's
        // coefficients by the series-division recurrence, then integrated once.
        let w = [Iv::ONE.add(&c.sqr()), c.scale(2.0), Iv::ONE];
        let w0_inv = w[0].recip().unwrap_or(Iv::new(0.0, 1.0)); // 1 + c^2 >= 1
        let mut r: Vec<Iv> = vec![w0_inv];
        for k in 1..order {
            let mut acc = Iv::ZERO;
            for j in 1..=k.min(2) {
                acc = acc.add(&w[j].mul(&r[k - j]));
            }
            r.push(acc.mul(&w0_inv).neg());
        }
        let mut g = vec![c.atan()];
        for n in 1..=order {
            g.push(r[n - 1].mul(&recip_of(n as f64)));
        }
        self.compose(&g)
    }
}

/// `v / n!` with `n!` exact in f64 (`n <= 18`).
fn inv_factorial(v: Iv, factorial: f64) -> Iv {
    v.mul(&recip_of(factorial))
}

/// An enclosure of `1 / v` for `v > 0`.
fn recip_of(v: f64) -> Iv {
    Iv::new((1.0 / v).next_down(), (1.0 / v).next_up())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Taylor coefficients of a point series match the known expansions.
    #[test]
    fn point_series_have_the_known_taylor_coefficients() {
        let b = SeriesBasis::new(2, 5);
        let x = Series::var(&b, 0, Iv::point(0.0));
        let y = Series::var(&b, 1, Iv::point(2.0));
        let s = x.sin();
        // sin x = x - x^3/6 + x^5/120.
        for (e, want) in [(1, 1.0), (3, -1.0 / 6.0), (5, 1.0 / 120.0), (2, 0.0)] {
            let c = s.coeff(Mono::from_exponents(&[e, 0]));
            assert!(
                c.contains(want) && c.rad() < 1e-14,
                "x^{e}: {c:?} rad {}",
                c.rad()
            );
        }
        // 1/y at 2: sum (-1)^n h^n / 2^(n+1); sqrt(y), atan(y), exp(x) y.
        let r = y.recip().unwrap();
        assert!(r.coeff(Mono::from_exponents(&[0, 3])).contains(-1.0 / 16.0));
        let q = y.sqrt().unwrap();
        // d^2 sqrt / 2 = -1/8 c^-3/2.
        assert!(q
            .coeff(Mono::from_exponents(&[0, 2]))
            .contains(-0.125 * 2f64.powf(-1.5)));
        let a = y.atan();
        // atan'(2) = 1/5, atan''(2)/2 = -c/(1+c^2)^2 = -2/25.
        let a1 = a.coeff(Mono::from_exponents(&[0, 1]));
        let a2 = a.coeff(Mono::from_exponents(&[0, 2]));
        assert!(a1.contains(0.2) && a2.contains(-2.0 / 25.0), "{a1} {a2}");
        let p = x.exp().mul(&y);
        // e^x y: coefficient of x^2 y^1 is 1/2.
        assert!(p.coeff(Mono::from_exponents(&[2, 1])).contains(0.5));
    }

    /// Over a box, the top coefficients bound the derivatives at every point of the box.
    #[test]
    fn box_series_bound_the_derivatives_over_the_box() {
        let b = SeriesBasis::new(1, 4);
        let x = Series::var(&b, 0, Iv::new(0.2, 1.3));
        let c4 = x.sin().coeff(Mono::var(0).with_exp(0, 4));
        let c3 = x.cos().recip().unwrap().coeff(Mono::var(0).with_exp(0, 3));
        for k in 0..=100 {
            let t = 0.2 + 1.1 * k as f64 / 100.0;
            assert!(c4.contains(t.sin() / 24.0));
            // d^3 sec t / 3! = sec t (6 tan^2 t + 1) tan t / 6... written as
            // (sec t tan t)(5 + 6 tan^2) / 6 minus ... checked numerically below.
            let h = 1e-3;
            let sec = |v: f64| 1.0 / v.cos();
            let d3 = (sec(t + 2.0 * h) - 2.0 * sec(t + h) + 2.0 * sec(t - h) - sec(t - 2.0 * h))
                / (2.0 * h * h * h);
            assert!(c3.lo <= d3 / 6.0 + 1e-3 && d3 / 6.0 - 1e-3 <= c3.hi);
        }
        let zero = Series::var(&b, 0, Iv::new(-0.1, 0.1));
        assert!(zero.recip().is_err());
    }
}
