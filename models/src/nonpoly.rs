//! Models whose field is not a polynomial (trigonometry, `1/V`, ...), and their rigorous
//! polynomial expansion (issue: certificates for the aircraft's own equations).
//!
//! **What the expansion proves.** Let `x*` be the field's equilibrium (enclosed in a tiny box
//! `X*` by a Krawczyk test) and `z = x - x*`. On the validity box `B` (physical units,
//! containing `X*`), for every component `i`,
//!
//! `f_i(x* + z) = T_i(z) + r_i(z)`, `|r_i(z)| <= rho_i(z)`,
//!
//! where `T_i` is a polynomial of degree `k` without constant term (float midpoints of the
//! enclosed Taylor coefficients at `x*`, degrees `1..=k`) and `r_i` is the sum of
//! - the Lagrange remainder of order `m = k + 1`: `sum_|a|=m z^a h_a(z)` with
//!   `|h_a| <= M_a = sup_B |d^a f| / a!` (interval Taylor arithmetic over sub-boxes of `B`:
//!   the segment from `x*` to `x* + z` lies in `B`, which is convex), bounded by the
//!   polynomial `rho_i(z)` (zero to order `m` at `z = 0`) through
//!   `|z^a| <= sum_j (a_j / |a|) s^a s_j^-|a| |z_j|^|a|` (weighted AM-GM in the
//!   box-normalised offsets, `s` the box's half-widths) and `|t|^d <= t^d` for even `d`,
//!   `<= (s t^(d-1) + t^(d+1) / s) / 2` for odd `d`;
//! - the enclosure widths of the Taylor coefficients themselves (about `1e-13` relative,
//!   from the width of `X*` and rounding), bounded on the box by `sum_j E_ij |z_j|` and
//!   returned as [`Expansion::linear_error`]: `|z_j|` has no polynomial bound vanishing at
//!   0, so the decay margin of the certificate absorbs it.
//!
//! So on `B` the exact field is one of the family `zdot = T(z) + r(z)`, `|r_i| <= rho_i + sum_j
//! E_ij |z_j|`: a Lyapunov function that decreases along every member of the family, inside
//! `B`, decreases along the exact field (`roaguard_certifier::roa::remainder`).

use crate::interval::{Iv, IvError};
use crate::model::{HeldInput, Interval, PolyModel, Published, Shape, StateInfo};
use crate::mono::Mono;
use crate::poly::Poly;
use crate::series::{Series, SeriesBasis};
use std::fmt;
use std::sync::Arc;

/// A vector field given as code: evaluated in floats (simulation) and in interval Taylor
/// series (expansion). Coordinates: physical states, the model's units.
pub trait ExactField: Send + Sync + fmt::Debug {
    /// Number of states.
    fn dim(&self) -> usize;
    /// `f(x)` in floats.
    fn eval(&self, x: &[f64], dx: &mut [f64]);
    /// `f` over series variables `x_i = X_i + h_i`.
    fn eval_series(&self, x: &[Series]) -> Result<Vec<Series>, FieldError>;
}

/// A failure to evaluate a field over a box: which term and why.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldError {
    /// The term of the equations (`1/U`, `sqrt(...)`).
    pub term: String,
    /// The interval failure.
    pub reason: IvError,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "the term {}: {}", self.term, self.reason)
    }
}

/// Why a non-polynomial model could not be expanded.
#[derive(Clone, Debug, PartialEq)]
pub enum ExpandError {
    /// Newton's method found no equilibrium from the model's trim guess.
    NoEquilibrium {
        /// The state whose equation had the largest residual at the end.
        state: String,
        /// That residual.
        residual: f64,
    },
    /// The equilibrium found lies outside the validity box.
    EquilibriumOutsideBox {
        /// The state out of its interval.
        state: String,
        /// Its value.
        value: f64,
    },
    /// The Krawczyk test could not prove a unique equilibrium near the Newton point (a
    /// singular or ill-conditioned Jacobian).
    EquilibriumNotProved {
        /// The smallest box radius tried (relative).
        radius: f64,
    },
    /// The field has no finite enclosure over the box (for example `1/V` across `V = 0`).
    Unbounded {
        /// The sub-box where it failed (`U in [100, 112.5] x alpha in [...]`, physical units).
        sub_box: String,
        /// The term and why.
        error: FieldError,
    },
    /// Options out of range.
    Options(String),
}

impl fmt::Display for ExpandError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExpandError::NoEquilibrium { state, residual } => write!(
                f,
                "no equilibrium found from the model's trim guess: Newton's method ends with the residual {residual:.3e} in the equation of '{state}'; give a better trim guess"
            ),
            ExpandError::EquilibriumOutsideBox { state, value } => write!(
                f,
                "the equilibrium found has {state} = {value}, outside the validity box"
            ),
            ExpandError::EquilibriumNotProved { radius } => write!(
                f,
                "the Krawczyk test could not prove a unique equilibrium within a relative radius {radius:e} of the Newton point (singular Jacobian?)"
            ),
            ExpandError::Unbounded { sub_box, error } => write!(
                f,
                "the field has no finite bound on the validity box: {error} on the sub-box {sub_box}; shrink the validity box"
            ),
            ExpandError::Options(s) => write!(f, "{s}"),
        }
    }
}

impl std::error::Error for ExpandError {}

/// How a model is expanded; part of the model's definition (a certificate is about the
/// expansion its model defines, and `roaguard verify` recomputes it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExpansionOptions {
    /// Degree `k` of the Taylor polynomial (1 to 6).
    pub order: u32,
    /// Sub-boxes per axis for the remainder's derivative bounds (1 to 64).
    pub subdivisions: usize,
    /// Multiplies the remainder bound: 1 for every real use. Below 1 only in tests, which
    /// check that a too-small remainder is caught.
    pub remainder_scale: f64,
    /// Largest degree of the remainder bound `rho` (even), when given: a power `|z_j|^d`
    /// above it is bounded by `s_j^(d - c) z_j^c` on the box (`|z_j| <= s_j`). Keeps the
    /// robust programs small in many states (a quadratic bound whose coefficient shrinks
    /// with the box); `None` bounds `|z_j|^d` by polynomials of degree `d` or `d + 1`.
    pub remainder_degree: Option<u32>,
}

impl ExpansionOptions {
    /// Order 3 and a sub-box budget of about 1,000 boxes.
    pub fn for_states(n: usize) -> ExpansionOptions {
        let per_axis = (1000f64.powf(1.0 / n.max(1) as f64).floor() as usize).clamp(1, 64);
        ExpansionOptions {
            order: 3,
            subdivisions: per_axis,
            remainder_scale: 1.0,
            remainder_degree: None,
        }
    }
}

/// A model with a non-polynomial field.
#[derive(Clone, Debug)]
pub struct NonPolyModel {
    /// Model name (`gtm-design-exact`).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Where the equations come from.
    pub source: String,
    /// States; `trim` is the guess the equilibrium search starts from.
    pub states: Vec<StateInfo>,
    /// Inputs held constant in the field.
    pub held_inputs: Vec<HeldInput>,
    /// The field.
    pub field: Arc<dyn ExactField>,
    /// The box (physical units) the certificate is limited to; the remainder is bounded on it.
    pub validity: Vec<Interval>,
    /// Shape matrices; the first is the default.
    pub shapes: Vec<Shape>,
    /// Published numbers (for comparison).
    pub published: Vec<Published>,
    /// How the field is expanded.
    pub expansion: ExpansionOptions,
}

/// The field's equilibrium.
#[derive(Clone, Debug)]
pub struct Equilibrium {
    /// The Newton point (physical units).
    pub point: Vec<f64>,
    /// A box proved to contain exactly one equilibrium (Krawczyk).
    pub enclosure: Vec<Iv>,
    /// `max |f(point)|`.
    pub residual: f64,
}

impl Equilibrium {
    /// `max_i` of the enclosure's radius: how far the exact equilibrium can be from
    /// [`Equilibrium::point`] in each state.
    pub fn radius(&self) -> Vec<f64> {
        self.enclosure
            .iter()
            .zip(&self.point)
            .map(|(e, p)| (e.hi - p).max(p - e.lo).next_up())
            .collect()
    }
}

/// The bound `rho_i(z) = sum_j sum_d c[j][d] phi_d(z_j)` of one component's remainder.
#[derive(Clone, Debug)]
pub struct RemainderBound {
    /// `(j, d, c)`: state `j`, power `d` of `|z_j|`, coefficient `c >= 0`.
    pub terms: Vec<(usize, u32, f64)>,
    /// `rho_i` as a polynomial in `z` (shifted coordinates).
    pub rho: Poly,
}

/// The rigorous expansion of a model (see the module documentation).
#[derive(Clone, Debug)]
pub struct Expansion {
    /// The equilibrium.
    pub equilibrium: Equilibrium,
    /// The Taylor polynomial `T` as a model: named as the model, trim at the equilibrium's
    /// point, the validity box shrunk by the equilibrium's radius (so that it lies in the
    /// box for every point of the enclosure).
    pub taylor: PolyModel,
    /// Per component.
    pub remainder: Vec<RemainderBound>,
    /// `E` (row-major, `n x n`): the Taylor coefficients of degrees `1..=k` are enclosed,
    /// not known, and the polynomial `T` (their midpoints) differs from the exact Taylor
    /// polynomial by at most `sum_j E_ij |z_j|` in component `i` on the box (each error
    /// `w |z^a|` bounded by `w s^(a - e_j) |z_j|`). About `1e-13` relative; the decay margin of
    /// the certificate absorbs it ([`Expansion`] users check the budget).
    pub linear_error: Vec<f64>,
    /// Sub-boxes evaluated.
    pub boxes: usize,
}

fn field_at_point(model: &NonPolyModel, x: &[f64], order: u32) -> Result<Vec<Series>, FieldError> {
    let basis = SeriesBasis::new(model.dim(), order);
    let vars: Vec<Series> = x
        .iter()
        .enumerate()
        .map(|(i, v)| Series::var(&basis, i, Iv::point(*v)))
        .collect();
    model.field.eval_series(&vars)
}

fn field_over(model: &NonPolyModel, b: &[Iv], order: u32) -> Result<Vec<Series>, FieldError> {
    let basis = SeriesBasis::new(model.dim(), order);
    let vars: Vec<Series> = b
        .iter()
        .enumerate()
        .map(|(i, v)| Series::var(&basis, i, *v))
        .collect();
    model.field.eval_series(&vars)
}

/// Row-major `J_ij`: the coefficient of `h_j` in component `i` (interval).
fn jacobian(series: &[Series]) -> Vec<Iv> {
    let n = series.len();
    (0..n * n)
        .map(|k| series[k / n].coeff(Mono::var(k % n)))
        .collect()
}

impl NonPolyModel {
    /// Number of states.
    pub fn dim(&self) -> usize {
        self.states.len()
    }

    fn unbounded(&self, b: &[Iv], error: FieldError) -> ExpandError {
        let parts: Vec<String> = self
            .states
            .iter()
            .zip(b)
            .map(|(s, v)| format!("{} in [{:.6}, {:.6}] {}", s.name, v.lo, v.hi, s.unit))
            .collect();
        ExpandError::Unbounded {
            sub_box: if parts.is_empty() {
                "(the trim guess)".into()
            } else {
                parts.join(" x ")
            },
            error,
        }
    }

    /// The equilibrium near the states' trims: Newton's method with the series Jacobian,
    /// then a Krawczyk test on a tiny box around the Newton point.
    pub fn equilibrium(&self) -> Result<Equilibrium, ExpandError> {
        let n = self.dim();
        let point_err = |e: FieldError| self.unbounded(&[], e);
        let mut x: Vec<f64> = self.states.iter().map(|s| s.trim).collect();
        let eval = |x: &[f64]| -> Vec<f64> {
            let mut dx = vec![0.0; n];
            self.field.eval(x, &mut dx);
            dx
        };
        let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        for _ in 0..60 {
            let r = eval(&x);
            let s = field_at_point(self, &x, 1).map_err(point_err)?;
            let j: Vec<f64> = jacobian(&s).iter().map(|v| v.mid()).collect();
            let Some(inv) = crate::linear::inverse(&j, n) else {
                break;
            };
            let step: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|k| inv[i * n + k] * r[k]).sum())
                .collect();
            for i in 0..n {
                x[i] -= step[i];
            }
            let scale = x.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            if max_abs(&step) <= 1e-15 * scale {
                break;
            }
        }
        let r = eval(&x);
        let residual = max_abs(&r);
        if !residual.is_finite() || residual > 1e-8 {
            let (i, v) = r.iter().enumerate().fold((0, 0.0f64), |(bi, bv), (i, v)| {
                if v.abs() > bv || v.is_nan() {
                    (i, v.abs())
                } else {
                    (bi, bv)
                }
            });
            return Err(ExpandError::NoEquilibrium {
                state: self.states[i].name.clone(),
                residual: v,
            });
        }
        for (s, (v, iv)) in self.states.iter().zip(x.iter().zip(&self.validity)) {
            if !(iv.lo < *v && *v < iv.hi) {
                return Err(ExpandError::EquilibriumOutsideBox {
                    state: s.name.clone(),
                    value: *v,
                });
            }
        }
        let enclosure = self.krawczyk(&x)?;
        Ok(Equilibrium {
            point: x,
            enclosure,
            residual,
        })
    }

    /// A box around `x` proved to hold exactly one zero of the field: with `Y ~ J(x)^-1`,
    /// `K = x - Y f(x) + (I - Y J(X)) (X - x)` inside the interior of `X`.
    fn krawczyk(&self, x: &[f64]) -> Result<Vec<Iv>, ExpandError> {
        let n = self.dim();
        let point_err = |e: FieldError| self.unbounded(&[], e);
        let at = field_at_point(self, x, 1).map_err(point_err)?;
        let fx: Vec<Iv> = at.iter().map(|s| s.value()).collect();
        let jmid: Vec<f64> = jacobian(&at).iter().map(|v| v.mid()).collect();
        let y = crate::linear::inverse(&jmid, n)
            .ok_or(ExpandError::EquilibriumNotProved { radius: 0.0 })?;
        let mut last = 0.0;
        for rel in [1e-13, 1e-11, 1e-9, 1e-7] {
            last = rel;
            let xb: Vec<Iv> = x
                .iter()
                .map(|v| {
                    let r = rel * v.abs().max(1.0);
                    Iv::new(v - r, v + r)
                })
                .collect();
            let over = field_over(self, &xb, 1).map_err(|e| self.unbounded(&xb, e))?;
            let jb = jacobian(&over);
            let k: Vec<Iv> = (0..n)
                .map(|i| {
                    let mut acc = Iv::point(x[i]);
                    for (kk, f) in fx.iter().enumerate() {
                        acc = acc.sub(&Iv::point(y[i * n + kk]).mul(f));
                    }
                    for j in 0..n {
                        // (I - Y J(X))_ij
                        let mut m = Iv::point(if i == j { 1.0 } else { 0.0 });
                        for kk in 0..n {
                            m = m.sub(&Iv::point(y[i * n + kk]).mul(&jb[kk * n + j]));
                        }
                        acc = acc.add(&m.mul(&xb[j].sub(&Iv::point(x[j]))));
                    }
                    acc
                })
                .collect();
            if k.iter().zip(&xb).all(|(ki, xi)| xi.contains_interior(ki)) {
                return Ok(k);
            }
        }
        Err(ExpandError::EquilibriumNotProved { radius: last })
    }

    /// The rigorous expansion on the whole validity box (see the module documentation).
    pub fn expand(&self) -> Result<Expansion, ExpandError> {
        self.expand_on(&self.validity)
    }

    /// The rigorous expansion with the remainder bounded on `bx`, a box inside the validity
    /// box that contains the equilibrium: a smaller box gives a smaller remainder, for a
    /// certificate limited to that box.
    pub fn expand_on(&self, bx: &[Interval]) -> Result<Expansion, ExpandError> {
        if bx.len() != self.dim() {
            return Err(ExpandError::Options(format!(
                "the box has {} intervals, the model {} states",
                bx.len(),
                self.dim()
            )));
        }
        for ((s, b), v) in self.states.iter().zip(bx).zip(&self.validity) {
            if !(v.lo <= b.lo && b.lo < b.hi && b.hi <= v.hi) {
                return Err(ExpandError::Options(format!(
                    "the box's interval [{}, {}] of {} is not inside the validity box [{}, {}]",
                    b.lo, b.hi, s.name, v.lo, v.hi
                )));
            }
        }
        let n = self.dim();
        let opt = self.expansion;
        if !(1..=6).contains(&opt.order) || !(1..=64).contains(&opt.subdivisions) {
            return Err(ExpandError::Options(format!(
                "the expansion needs an order in 1..=6 and 1..=64 sub-boxes per axis, it has {} and {}",
                opt.order, opt.subdivisions
            )));
        }
        if opt
            .remainder_degree
            .is_some_and(|c| c < 2 || c % 2 == 1 || c > opt.order + 1)
        {
            return Err(ExpandError::Options(format!(
                "the remainder's degree must be even, at least 2 and at most the order + 1, it is {:?}",
                opt.remainder_degree
            )));
        }
        if !(opt.remainder_scale.is_finite() && opt.remainder_scale >= 0.0) {
            return Err(ExpandError::Options(
                "the remainder scale must be a finite number >= 0".into(),
            ));
        }
        let eq = self.equilibrium()?;
        // Half-widths of the box in z = x - x*: |z_j| <= s_j on the box.
        for (s, (b, e)) in self.states.iter().zip(bx.iter().zip(&eq.enclosure)) {
            if !(b.lo < e.lo && e.hi < b.hi) {
                return Err(ExpandError::EquilibriumOutsideBox {
                    state: s.name.clone(),
                    value: e.mid(),
                });
            }
        }
        let scale: Vec<f64> = bx
            .iter()
            .zip(&eq.enclosure)
            .map(|(iv, e)| (e.hi - iv.lo).max(iv.hi - e.lo).next_up())
            .collect();
        let k = opt.order;
        let m = k + 1;
        // Taylor coefficients at x* in X*.
        let at =
            field_over(self, &eq.enclosure, k).map_err(|e| self.unbounded(&eq.enclosure, e))?;
        let mut taylor = Vec::with_capacity(n);
        // (i, j, d) -> coefficient of phi_d(z_j) in rho_i (the Lagrange remainder).
        let mut rho_coef = vec![vec![vec![0.0f64; m as usize + 1]; n]; n];
        let mut linear_error = vec![0.0; n * n];
        for (i, s) in at.iter().enumerate() {
            let mut t = Poly::zero(n);
            for (mono, c) in s.terms() {
                let d = mono.degree();
                if d == 0 {
                    continue; // f(x*) = 0 exactly
                }
                let mid = c.mid();
                t.add_term(mono, mid);
                // |err z^a| <= err s^(a - e_j) |z_j| on the box, j the first state in a.
                let err = c.sub(&Iv::point(mid)).mag();
                if err > 0.0 {
                    let j = (0..n).find(|&j| mono.exp(j) > 0).unwrap_or(0);
                    let rest = mono.with_exp(j, mono.exp(j) - 1);
                    let w = (0..n).fold(err, |acc, k| {
                        (acc * scale[k].powi(rest.exp(k) as i32) * (1.0 + 64.0 * f64::EPSILON))
                            .next_up()
                    });
                    linear_error[i * n + j] = (linear_error[i * n + j] + w).next_up();
                }
            }
            taylor.push(t);
        }
        // The order-m derivatives over sub-boxes of the validity box.
        let boxes = sub_boxes(bx, opt.subdivisions);
        let mut top = vec![std::collections::HashMap::<Mono, f64>::new(); n];
        for b in &boxes {
            let s = field_over(self, b, m).map_err(|e| self.unbounded(b, e))?;
            for (i, si) in s.iter().enumerate() {
                for (mono, c) in si.terms().filter(|(mono, _)| mono.degree() == m) {
                    if !c.is_finite() {
                        return Err(self.unbounded(
                            b,
                            FieldError {
                                term: format!(
                                    "derivative of order {m} of the equation of '{}'",
                                    self.states[i].name
                                ),
                                reason: IvError::Domain("enclosure", c.lo, c.hi),
                            },
                        ));
                    }
                    let e = top[i].entry(mono).or_insert(0.0);
                    *e = e.max(c.mag());
                }
            }
        }
        for (i, t) in top.iter().enumerate() {
            for (mono, mag) in t {
                add_am_gm(&mut rho_coef[i], *mono, &scale, *mag);
            }
        }
        let remainder: Vec<RemainderBound> = rho_coef
            .iter()
            .map(|per_j| remainder_bound(per_j, &scale, opt.remainder_scale, opt.remainder_degree))
            .collect();
        let radius = eq.radius();
        let validity: Vec<Interval> = bx
            .iter()
            .zip(&radius)
            .map(|(iv, r)| Interval {
                lo: (iv.lo + r).next_up(),
                hi: (iv.hi - r).next_down(),
            })
            .collect();
        let states: Vec<StateInfo> = self
            .states
            .iter()
            .zip(&eq.point)
            .map(|(s, x)| StateInfo {
                trim: *x,
                ..s.clone()
            })
            .collect();
        let nominal = PolyModel {
            name: self.name.clone(),
            description: self.description.clone(),
            source: format!(
                "{}; expanded at its equilibrium to degree {k} with a rigorous remainder of order {m} on the validity box",
                self.source
            ),
            states,
            held_inputs: self.held_inputs.clone(),
            f: taylor.clone(),
            shapes: self.shapes.clone(),
            validity: Some(validity),
            published: self.published.clone(),
            side: Vec::new(),
            kind: crate::model::ModelKind::ExactEquations,
        };
        Ok(Expansion {
            equilibrium: eq,
            taylor: nominal,
            remainder,
            linear_error,
            boxes: boxes.len(),
        })
    }
}

/// Adds `mag |z^a|` to `rho` by the weighted AM-GM inequality in the box-normalised
/// offsets `y_j = z_j / s_j`: `|z^a| = s^a |y^a| <= s^a sum_j (a_j / |a|) |y_j|^|a|`, that is
/// `sum_j s^a (a_j / |a|) s_j^-|a| |z_j|^|a|` (exact for a pure power, and tight at the
/// corners of the box when `s` is its half-width).
fn add_am_gm(rho: &mut [Vec<f64>], mono: Mono, scale: &[f64], mag: f64) {
    let d = mono.degree();
    if mag == 0.0 || d == 0 {
        return;
    }
    // s^a, rounded up.
    let s_a = scale.iter().enumerate().fold(1.0f64, |acc, (k, sk)| {
        (acc * sk.powi(mono.exp(k) as i32)).next_up() * (1.0 + 64.0 * f64::EPSILON)
    });
    for (j, per_d) in rho.iter_mut().enumerate() {
        let aj = mono.exp(j);
        if aj > 0 {
            let w = mag * s_a * (aj as f64 / d as f64) / scale[j].powi(d as i32);
            let w = (w * (1.0 + 64.0 * f64::EPSILON)).next_up();
            per_d[d as usize] = (per_d[d as usize] + w).next_up();
        }
    }
}

/// `rho = sum_j sum_d c phi_d(z_j)` with `phi_d(t) = t^d` (even `d`) or
/// `(s_j t^(d-1) + t^(d+1) / s_j) / 2` (odd `d`, AM-GM, tight at `|t| = s_j`), which bound
/// `|t|^d`; above `cap` (even) `phi_d(t) = s_j^(d - cap) t^cap` (`|t| <= s_j`). `factor`
/// multiplies every coefficient (the remainder scale).
fn remainder_bound(
    per_j: &[Vec<f64>],
    scale: &[f64],
    factor: f64,
    cap: Option<u32>,
) -> RemainderBound {
    let n = scale.len();
    let up = |x: f64| (x * (1.0 + 64.0 * f64::EPSILON)).next_up();
    let mut terms = Vec::new();
    let mut rho = Poly::zero(n);
    for (j, per_d) in per_j.iter().enumerate() {
        for (d, c) in per_d.iter().enumerate() {
            let c = c * factor;
            if c == 0.0 {
                continue;
            }
            let d = d as u32;
            terms.push((j, d, c));
            let zj = Mono::var(j);
            let sj = scale[j];
            match cap {
                Some(e) if d > e => {
                    let w = (0..d - e).fold(c, |acc, _| up(acc * sj));
                    rho.add_term(zj.with_exp(j, e), w);
                }
                _ if d.is_multiple_of(2) => rho.add_term(zj.with_exp(j, d), c),
                _ => {
                    rho.add_term(zj.with_exp(j, d - 1), up(0.5 * c * sj));
                    rho.add_term(zj.with_exp(j, d + 1), up(0.5 * c / sj));
                }
            }
        }
    }
    RemainderBound { terms, rho }
}

/// The validity box cut into `k` equal pieces per axis (outward-rounded ends).
fn sub_boxes(b: &[Interval], k: usize) -> Vec<Vec<Iv>> {
    let mut out = vec![Vec::new()];
    for iv in b {
        let w = (iv.hi - iv.lo) / k as f64;
        let pieces: Vec<Iv> = (0..k)
            .map(|p| {
                let lo = if p == 0 {
                    iv.lo
                } else {
                    (iv.lo + w * p as f64).next_down()
                };
                let hi = if p + 1 == k {
                    iv.hi
                } else {
                    (iv.lo + w * (p + 1) as f64).next_up()
                };
                Iv::new(lo, hi)
            })
            .collect();
        out = out
            .into_iter()
            .flat_map(|prefix| {
                pieces.iter().map(move |piece| {
                    let mut v = prefix.clone();
                    v.push(*piece);
                    v
                })
            })
            .collect();
    }
    out
}

/// A non-polynomial field in simulation: `xdot = f(trim + x)` in deviations from `trim`.
#[derive(Clone, Debug)]
pub struct ShiftedField {
    /// The field.
    pub field: Arc<dyn ExactField>,
    /// The point deviations are measured from.
    pub trim: Vec<f64>,
}

impl crate::sim::Dynamics for ShiftedField {
    fn dim(&self) -> usize {
        self.trim.len()
    }
    fn rhs(&self, x: &[f64], dx: &mut [f64]) {
        let s: Vec<f64> = self.trim.iter().zip(x).map(|(t, v)| t + v).collect();
        self.field.eval(&s, dx);
    }
}

/// `xdot = -sin(x)`: one state, equilibrium 0, region of attraction exactly `(-pi, pi)`
/// (the next equilibria are the unstable `+-pi`). The closed-form check of the expansion.
#[derive(Clone, Copy, Debug)]
pub struct NegSin;

impl ExactField for NegSin {
    fn dim(&self) -> usize {
        1
    }
    fn eval(&self, x: &[f64], dx: &mut [f64]) {
        dx[0] = -x[0].sin();
    }
    fn eval_series(&self, x: &[Series]) -> Result<Vec<Series>, FieldError> {
        Ok(vec![x[0].sin().neg()])
    }
}

/// `sin-decay`: `xdot = -sin(x)` on `|x| <= 3` (region of attraction `(-pi, pi)`).
pub fn sin_decay() -> NonPolyModel {
    NonPolyModel {
        name: "sin-decay".into(),
        description: "xdot = -sin(x): one state, region of attraction (-pi, pi) exactly".into(),
        source: "closed-form test system".into(),
        states: vec![StateInfo::new("x", "rad", 0.1)],
        held_inputs: Vec::new(),
        field: Arc::new(NegSin),
        validity: vec![Interval { lo: -3.0, hi: 3.0 }],
        shapes: vec![Shape::from_radii("unit", &[1.0])],
        published: Vec::new(),
        expansion: ExpansionOptions {
            order: 5,
            subdivisions: 64,
            remainder_scale: 1.0,
            remainder_degree: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `|-sin x - T(x)| <= rho(x) + E |x|` at 601 points of the box `[-3, 3]`.
    fn assert_bounds_the_sine_remainder(e: &Expansion) {
        let (t, rho) = (&e.taylor.f[0], &e.remainder[0].rho);
        for k in 0..=600 {
            let x = -3.0 + 6.0 * k as f64 / 600.0;
            let r = (-x.sin() - t.eval(&[x])).abs();
            let b = rho.eval(&[x]) + e.linear_error[0] * x.abs();
            assert!(
                r <= b * (1.0 + 1e-12) + 1e-300,
                "x = {x}: |r| = {r}, rho = {b}"
            );
        }
    }

    #[test]
    fn sin_decay_expands_to_its_taylor_polynomial_with_a_bounded_remainder() {
        let e = sin_decay().expand().unwrap();
        assert!(e.equilibrium.point[0].abs() < 1e-15);
        assert!(e.equilibrium.enclosure[0].contains(0.0));
        let t = &e.taylor.f[0];
        // -sin x = -x + x^3/6 - x^5/120.
        assert!((t.coeff(Mono::var(0)) + 1.0).abs() < 1e-14);
        assert!((t.coeff(Mono::var(0).with_exp(0, 3)) - 1.0 / 6.0).abs() < 1e-14);
        assert!((t.coeff(Mono::var(0).with_exp(0, 5)) + 1.0 / 120.0).abs() < 1e-14);
        // The remainder bound holds at sampled points of the box and is not wildly loose.
        let rho = &e.remainder[0].rho;
        assert_bounds_the_sine_remainder(&e);
        assert!(rho.eval(&[3.0]) < 2.0, "rho(3) = {}", rho.eval(&[3.0]));
    }

    /// A remainder of order 3 bounded quadratically (`|x|^3 <= s x^2` on the box) still
    /// bounds the remainder everywhere on the box, and its bound is a pure square.
    #[test]
    fn a_capped_remainder_degree_still_bounds_the_remainder() {
        let mut m = sin_decay();
        m.expansion = ExpansionOptions {
            order: 2,
            subdivisions: 8,
            remainder_scale: 1.0,
            remainder_degree: Some(2),
        };
        let e = m.expand().unwrap();
        let rho = &e.remainder[0].rho;
        assert!(rho.terms().all(|(mono, _)| mono.degree() == 2), "{rho:?}");
        assert_bounds_the_sine_remainder(&e);
        // An odd or too large degree is refused.
        m.expansion.remainder_degree = Some(3);
        assert!(matches!(m.expand(), Err(ExpandError::Options(_))));
        m.expansion.remainder_degree = Some(4);
        assert!(matches!(m.expand(), Err(ExpandError::Options(_))));
    }

    #[test]
    fn a_field_unbounded_on_its_box_is_an_error_that_names_the_term() {
        #[derive(Debug)]
        struct Recip;
        impl ExactField for Recip {
            fn dim(&self) -> usize {
                1
            }
            fn eval(&self, x: &[f64], dx: &mut [f64]) {
                dx[0] = 1.0 / (x[0] + 1.0) - 1.0;
            }
            fn eval_series(&self, x: &[Series]) -> Result<Vec<Series>, FieldError> {
                let d = x[0].add_const(Iv::ONE);
                let r = d.recip().map_err(|reason| FieldError {
                    term: "1/(x + 1)".into(),
                    reason,
                })?;
                Ok(vec![r.add_const(Iv::point(-1.0))])
            }
        }
        let mut m = sin_decay();
        m.field = Arc::new(Recip);
        m.validity = vec![Interval { lo: -2.0, hi: 2.0 }];
        let err = m.expand().unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, ExpandError::Unbounded { .. }), "{text}");
        assert!(
            text.contains("1/(x + 1)") && text.contains("x in ["),
            "{text}"
        );
        // And a model with no equilibrium near its guess.
        m.field = Arc::new(NoZero);
        assert!(matches!(m.expand(), Err(ExpandError::NoEquilibrium { .. })));
    }

    #[test]
    fn gtm_design_exact_has_a_proved_equilibrium_near_the_design_trim() {
        let m = crate::design::design_exact_model();
        let e = m.expand().unwrap();
        let guess: Vec<f64> = m.states.iter().map(|s| s.trim).collect();
        let eq = &e.equilibrium;
        assert!(eq.residual < 1e-10);
        // Near (not at) the polynomial model's trim (measured: 155.44 ft/s, alpha 2.60 deg).
        assert!(
            (eq.point[0] - guess[0]).abs() < 10.0,
            "{:?} vs {guess:?}",
            eq.point
        );
        assert!((eq.point[1] - guess[1]).abs() < 0.02);
        for (iv, r) in eq.enclosure.iter().zip(eq.radius()) {
            assert!(iv.contains(iv.mid()) && r < 1e-8);
        }
        // The remainder bound holds on samples of the box.
        let t = &e.taylor.f;
        let mut dx = [0.0; 4];
        for k in 0..200 {
            let frac = |j: usize| ((k * (7 + 3 * j) + j) % 101) as f64 / 100.0;
            let x: Vec<f64> = m
                .validity
                .iter()
                .enumerate()
                .map(|(j, iv)| iv.lo + (iv.hi - iv.lo) * frac(j))
                .collect();
            m.field.eval(&x, &mut dx);
            let z: Vec<f64> = x.iter().zip(&eq.point).map(|(a, b)| a - b).collect();
            for i in 0..4 {
                let r = (dx[i] - t[i].eval(&z)).abs();
                let low: f64 = (0..4).map(|j| e.linear_error[i * 4 + j] * z[j].abs()).sum();
                let b = e.remainder[i].rho.eval(&z) + low;
                assert!(
                    r <= b * (1.0 + 1e-9) + 1e-9,
                    "component {i} at {x:?}: {r} > {b}"
                );
            }
        }
    }

    #[derive(Debug)]
    struct NoZero;
    impl ExactField for NoZero {
        fn dim(&self) -> usize {
            1
        }
        fn eval(&self, x: &[f64], dx: &mut [f64]) {
            dx[0] = x[0] * x[0] + 1.0;
        }
        fn eval_series(&self, x: &[Series]) -> Result<Vec<Series>, FieldError> {
            Ok(vec![x[0].mul(&x[0]).add_const(Iv::ONE)])
        }
    }
}
