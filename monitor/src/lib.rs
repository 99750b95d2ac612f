//! roaguard-monitor: the runtime envelope checker that flies.
//!
//! It loads a roaguard certificate once (CRC, version, dimensions and margins checked by
//! `roaguard_shared::decode`) and then, every control frame, tells whether the physical
//! state is inside the certified invariant set `{V <= gamma}`, with margins. `no_std`, no
//! allocation, no recursion, no panicking constructs (denied by clippy below), and the same
//! work for every input: all loops run over the certificate's fixed monomial table. One
//! `unsafe` read remains (of the per-check monomial buffer, which is not zeroed because
//! zeroing 4 KiB cost more than the evaluation); its invariant is established at load and
//! documented where it is used.
//!
//! **Soundness.** [`Verdict::Inside`] is returned only when the state is finite, has the
//! certificate's dimension, lies in the model's validity box, and the *computed* V is at
//! most `gamma - E`, where `E` bounds every floating-point error of the evaluation for any
//! state in the box. `E` is computed once at load from the box, the transform and V's
//! coefficients (see [`Monitor::error_bound_f64`]); the f32 path has its own, larger bound.
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    clippy::unreachable,
    clippy::todo,
    clippy::unimplemented,
    clippy::undocumented_unsafe_blocks,
    unsafe_op_in_unsafe_fn
)]

mod guard;
mod schedule;

pub use guard::{Guard, GuardState};
pub use roaguard_shared::CertError;
pub use schedule::{ScheduleError, ScheduledSet, SetLoadError};

use core::mem::MaybeUninit;
use roaguard_shared::{decode_into, monomials, Certificate, MAX_MATRIX, MAX_STATES, MAX_TERMS};

/// Capacity of the monomial table: every monomial of degree 0 to deg V (V's terms plus the
/// lower-degree monomials they are built from). 512 holds a quartic in 8 states (495) or a
/// sextic in 5 (462); a power of two, so masked indices need no bounds checks.
pub const MAX_MONOMIALS: usize = 512;
const _: () =
    assert!(MAX_MONOMIALS.is_power_of_two() && MAX_MONOMIALS <= MAX_TERMS + 1 + MAX_STATES);

/// Bits of a parent index in the packed monomial table (`MAX_MONOMIALS = 2^9`).
const PARENT_BITS: usize = 9;
const PARENT_MASK: usize = (1 << PARENT_BITS) - 1;
const _: () = assert!(MAX_MONOMIALS == 1 << PARENT_BITS && PARENT_BITS + 3 <= 16);

/// Size of the monomial value buffer of one evaluation ([`MAX_MONOMIALS`], a power of two, so
/// that masked indices are always in range).
const MONO_BUF: usize = MAX_MONOMIALS;
const _: () = assert!(PARENT_MASK < MONO_BUF);
/// `z` has [`MAX_STATES`] entries, a power of two.
const STATE_MASK: usize = MAX_STATES - 1;
const _: () = assert!(MAX_STATES.is_power_of_two());

/// What the monitor says about one state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Inside the certified invariant set (rounding errors accounted for) and inside the
    /// validity box: the aircraft provably returns to trim (for the polynomial model).
    Inside,
    /// V exceeds gamma (minus the error bound): outside the certified envelope.
    Outside,
    /// Outside the box in which the polynomial model is valid.
    OutOfValidity,
    /// NaN or infinite input, or a state of the wrong length.
    Invalid,
}

/// A verdict with margins.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Check {
    /// The verdict.
    pub verdict: Verdict,
    /// `V(z) / gamma` as computed (1 at the boundary); NaN for invalid input.
    pub v_ratio: f64,
    /// `p(x) / beta = x'Nx / beta` as computed; NaN for invalid input.
    pub p_ratio: f64,
}

/// Why a certificate could not be loaded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LoadError {
    /// The file was rejected by the shared decoder (corrupt, wrong version, bad content,
    /// not certified, other model).
    Certificate(CertError),
    /// The certificate gives no validity box, so no error bound can be computed.
    NoValidityBox,
    /// V needs more monomials than [`MAX_MONOMIALS`].
    TooManyMonomials,
    /// The rounding-error bound is not finite.
    ErrorBoundOverflow,
    /// The monomial table could not be built (an internal inconsistency; never expected).
    MonomialTable,
}

impl LoadError {
    /// A short message.
    pub const fn message(self) -> &'static str {
        match self {
            LoadError::Certificate(e) => e.message(),
            LoadError::NoValidityBox => "certificate has no validity box",
            LoadError::TooManyMonomials => "certificate V exceeds the monitor's monomial capacity",
            LoadError::ErrorBoundOverflow => "rounding-error bound overflows",
            LoadError::MonomialTable => "internal error: monomial table inconsistent",
        }
    }
}

impl From<CertError> for LoadError {
    fn from(e: CertError) -> Self {
        LoadError::Certificate(e)
    }
}

/// A loaded certificate, ready to check states.
#[derive(Clone, Debug)]
pub struct Monitor {
    n: usize,
    monomials: usize,
    /// The monomial table, packed: `step[k] = parent[k] | var[k] << 9` with
    /// `mono[k] = mono[parent[k]] * z[var[k]]` for `k >= 1` and `mono[0] = 1`.
    step: [u16; MAX_MONOMIALS],
    /// The certificate's numbers in double precision.
    p64: Tables<f64>,
    /// The same rounded to single precision.
    p32: Tables<f32>,
    gamma: f64,
    beta: f64,
    bound64: f64,
    bound32: f64,
    fingerprint: u64,
}

/// `gamma_k = k u / (1 - k u)` (Higham's constant) for unit roundoff `u`.
fn gamma_k(k: usize, u: f64) -> f64 {
    let ku = k as f64 * u;
    ku / (1.0 - ku)
}

impl Monitor {
    /// Loads a certificate from its file bytes.
    pub fn load(bytes: &[u8]) -> Result<Monitor, LoadError> {
        let mut cert = Certificate::empty();
        decode_into(bytes, &mut cert)?;
        Monitor::from_certificate(&cert)
    }

    /// Loads a certificate and checks that it was computed for the model with this
    /// fingerprint.
    pub fn load_for_model(bytes: &[u8], fingerprint: u64) -> Result<Monitor, LoadError> {
        let mut cert = Certificate::empty();
        decode_into(bytes, &mut cert)?;
        cert.check_model(fingerprint)?;
        Monitor::from_certificate(&cert)
    }

    /// Builds a monitor from an already decoded and validated certificate.
    pub fn from_certificate(c: &Certificate) -> Result<Monitor, LoadError> {
        c.validate()?;
        let n = c.dim();
        if c.validity_lo.len() != n {
            return Err(LoadError::NoValidityBox);
        }
        let hi_deg = c.v_degree_hi as u32;
        let lo_deg = c.v_degree_lo as u32;
        let total = monomials::graded_lex_count(n, 0, hi_deg).ok_or(LoadError::TooManyMonomials)?;
        if total > MAX_MONOMIALS || total > u16::MAX as usize {
            return Err(LoadError::TooManyMonomials);
        }
        let skip = monomials::graded_lex_count(n, 0, lo_deg.saturating_sub(1)).unwrap_or(0);
        let skip = if lo_deg == 0 { 0 } else { skip };
        let mut m = Monitor {
            n,
            monomials: total,
            step: [0; MAX_MONOMIALS],
            p64: Tables::ZERO,
            p32: Tables::ZERO,
            gamma: c.gamma,
            beta: c.beta,
            bound64: 0.0,
            bound32: 0.0,
            fingerprint: c.model_fingerprint,
        };
        copy_into(m.p64.coeff.iter_mut().skip(skip), &c.v_coeffs);
        copy_into(m.p64.trim.iter_mut(), &c.trim);
        copy_into(m.p64.t.iter_mut(), &c.transform);
        copy_into(m.p64.shape.iter_mut(), &c.shape);
        copy_into(m.p64.lo.iter_mut(), &c.validity_lo);
        copy_into(m.p64.hi.iter_mut(), &c.validity_hi);
        m.p64.inv_gamma = 1.0 / c.gamma;
        m.p64.inv_beta = 1.0 / c.beta;
        // Monomial table, in graded-lex order: each monomial's parent is the one with the
        // exponent of its last non-zero variable lowered by one (found by its rank).
        let mut degree = [0u8; MAX_MONOMIALS];
        let mut cur = [0u8; MAX_STATES];
        for k in 0..total {
            let active = cur.get_mut(..n).unwrap_or(&mut []);
            if k > 0 && !monomials::next_graded_lex(active, hi_deg) {
                return Err(LoadError::MonomialTable);
            }
            if let Some(d) = degree.get_mut(k) {
                *d = cur.iter().fold(0u8, |a, b| a.saturating_add(*b));
            }
            if k == 0 {
                continue;
            }
            // Every monomial of degree >= 1 has a parent earlier in the order; the
            // evaluation relies on `parent[k] < k` (see `evaluate`).
            let v = (0..n)
                .rev()
                .find(|&i| cur.get(i).copied().unwrap_or(0) > 0)
                .ok_or(LoadError::MonomialTable)?;
            let mut p = cur;
            if let Some(pv) = p.get_mut(v) {
                *pv -= 1;
            }
            let pk = monomials::graded_lex_rank(p.get(..n).unwrap_or(&[]))
                .ok_or(LoadError::MonomialTable)?;
            match m.step.get_mut(k) {
                Some(st) if pk < k && pk <= PARENT_MASK && v <= STATE_MASK => {
                    *st = (pk | v << PARENT_BITS) as u16;
                }
                _ => return Err(LoadError::MonomialTable),
            }
        }
        // Error bounds over the validity box (see the crate docs).
        let mut zmax = [0.0f64; MAX_STATES];
        let mut zmax32 = [0.0f64; MAX_STATES];
        for (i, (z, z32)) in zmax.iter_mut().zip(zmax32.iter_mut()).enumerate().take(n) {
            for j in 0..n {
                let tij = m.p64.t.get(i * n + j).copied().unwrap_or(0.0).abs();
                let w = (m.p64.lo.get(j).copied().unwrap_or(0.0)
                    - m.p64.trim.get(j).copied().unwrap_or(0.0))
                .abs()
                .max(
                    (m.p64.hi.get(j).copied().unwrap_or(0.0)
                        - m.p64.trim.get(j).copied().unwrap_or(0.0))
                    .abs(),
                );
                *z += tij * w;
                *z32 += tij * (w + m.p64.trim.get(j).copied().unwrap_or(0.0).abs());
            }
        }
        let u64_ = f64::EPSILON / 2.0;
        let u32_ = f32::EPSILON as f64 / 2.0;
        let k_terms = total;
        let dmax = hi_deg as usize;
        // z-transform relative error (f64), and for f32 an absolute error relative to zmax
        // that also covers the rounding of T and the trim to single precision.
        let rho64 = gamma_k(n + 1, u64_);
        let mut rho32: f64 = 0.0;
        for i in 0..n {
            let z = zmax.get(i).copied().unwrap_or(0.0);
            let z32 = zmax32.get(i).copied().unwrap_or(0.0);
            if z > 0.0 {
                rho32 = rho32.max(2.0 * gamma_k(n + 2, u32_) * z32 / z);
            }
        }
        let mut s64 = 0.0f64;
        let mut s32 = 0.0f64;
        let mut mono_bound = [0.0f64; MAX_MONOMIALS];
        if let Some(b) = mono_bound.get_mut(0) {
            *b = 1.0;
        }
        for k in 0..total {
            if k > 0 {
                let st = m.step.get(k).copied().unwrap_or(0) as usize;
                let (p, v) = (st & PARENT_MASK, st >> PARENT_BITS & STATE_MASK);
                let val =
                    mono_bound.get(p).copied().unwrap_or(0.0) * zmax.get(v).copied().unwrap_or(0.0);
                if let Some(b) = mono_bound.get_mut(k) {
                    *b = val;
                }
            }
            let c = m.p64.coeff.get(k).copied().unwrap_or(0.0).abs();
            let mb = mono_bound.get(k).copied().unwrap_or(0.0);
            let d = degree.get(k).copied().unwrap_or(0) as i32;
            let term = c * mb;
            // ((1+rho)^d - 1) <= d rho (1+rho)^(d-1)
            s64 += term
                * (d as f64 * rho64 * powi(1.0 + rho64, (d - 1).max(0))
                    + gamma_k(k_terms + dmax + 1, u64_) * powi(1.0 + rho64, d));
            s32 += term
                * (d as f64 * rho32 * powi(1.0 + rho32, (d - 1).max(0))
                    + (gamma_k(k_terms + dmax + 1, u32_) + u32_) * powi(1.0 + rho32, d));
        }
        m.bound64 = 1.01 * s64 + f64::MIN_POSITIVE;
        m.bound32 = 1.01 * s32 + f64::MIN_POSITIVE;
        if !(m.bound64.is_finite() && m.bound32.is_finite()) {
            return Err(LoadError::ErrorBoundOverflow);
        }
        m.p64.threshold = c.gamma - m.bound64;
        // Round the f32 threshold down so the comparison in f32 is never looser.
        let t32 = (c.gamma - m.bound32) as f32;
        m.p32 = m.p64.to_f32();
        m.p32.threshold = if (t32 as f64) > c.gamma - m.bound32 {
            next_down(t32)
        } else {
            t32
        };
        Ok(m)
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Certified level of V.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Certified level of `x'Nx`.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// The model fingerprint the certificate was computed for.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// Bound `E` on |computed V - exact V| of the f64 path, for any state in the validity
    /// box: `1.01 * sum_k |c_k| M_k(Z) (d_k rho (1+rho)^(d_k-1) + gamma_{K+D+1} (1+rho)^d_k)`,
    /// with `M_k(Z)` the monomial at the largest `|z|` the box allows, `rho = gamma_{n+1}`
    /// the relative error of `z = T (x - trim)`, `K` the number of monomials and `D` the
    /// degree (Higham's `gamma_k = k u / (1 - k u)`). No FMA contraction is assumed or
    /// needed: the bound covers separate multiply and add roundings.
    pub fn error_bound_f64(&self) -> f64 {
        self.bound64
    }

    /// Bound of the f32 path (unit roundoff 2^-24; covers rounding T, the trim and V's
    /// coefficients to f32).
    pub fn error_bound_f32(&self) -> f64 {
        self.bound32
    }

    /// Checks a physical state (model order and units), in double precision.
    pub fn check(&self, x: &[f64]) -> Check {
        self.evaluate(x, &self.p64)
    }

    /// Checks a physical state in single precision (for flight computers with an f32 FPU).
    pub fn check_f32(&self, x: &[f32]) -> Check {
        self.evaluate(x, &self.p32)
    }

    /// The one evaluation, in the precision `S`: `z = T (x - trim)`, `p = dx' N dx`, V by the
    /// monomial table, then the verdict. Every loop runs over the fixed tables.
    fn evaluate<S: Scalar>(&self, x: &[S], tb: &Tables<S>) -> Check {
        if x.len() != self.n {
            return Check {
                verdict: Verdict::Invalid,
                v_ratio: f64::NAN,
                p_ratio: f64::NAN,
            };
        }
        let n = self.n;
        let mut dx = [S::ZERO; MAX_STATES];
        let mut finite = true;
        let mut in_box = true;
        for (((d, xj), tj), (lo, hi)) in dx
            .iter_mut()
            .zip(x.iter())
            .zip(tb.trim.iter())
            .zip(tb.lo.iter().zip(tb.hi.iter()))
        {
            *d = *xj - *tj;
            finite &= xj.is_finite();
            in_box &= *xj >= *lo && *xj <= *hi;
        }
        // z = T dx and p = dx' N dx (row by row; T and N are row-major n x n).
        let mut z = [S::ZERO; MAX_STATES];
        let mut p = S::ZERO;
        let dxn = dx.get(..n).unwrap_or(&[]);
        let rows =
            tb.t.chunks_exact(n.max(1))
                .zip(tb.shape.chunks_exact(n.max(1)))
                .take(n);
        for ((zi, di), (t_row, n_row)) in z.iter_mut().zip(dxn).zip(rows) {
            let mut acc = S::ZERO;
            let mut nd = S::ZERO;
            for ((t, nij), d) in t_row.iter().zip(n_row).zip(dxn) {
                acc = acc + *t * *d;
                nd = nd + *nij * *d;
            }
            *zi = acc;
            p = p + *di * nd;
        }
        // mono[k] = mono[parent[k]] * z[var[k]], V = sum_k coeff[k] mono[k]. The buffer is
        // not zeroed (that would cost more than the evaluation): entry 0 is written first
        // and entry k at step k, and parent[k] < k (checked when the table was built), so
        // every read is of a written entry. Indices are masked into the power-of-two
        // buffer, so no bounds check (and no panic path) remains.
        let mut mono = [const { MaybeUninit::<S>::uninit() }; MONO_BUF];
        mono[0].write(S::ONE);
        let m = self.monomials.min(MAX_MONOMIALS);
        let mut v = tb.coeff.first().copied().unwrap_or(S::ZERO);
        let terms = tb
            .coeff
            .get(1..m)
            .unwrap_or(&[])
            .iter()
            .zip(self.step.get(1..m).unwrap_or(&[]));
        for ((c, st), k) in terms.zip(1..m) {
            let st = *st as usize;
            let parent = mono.get(st & PARENT_MASK).map_or(S::ZERO, |e| {
                // SAFETY: the parent index of entry k is below k (Monitor::from_certificate
                // refuses to build a table without it, and the fields are private), and
                // entries 0..k were written before this step.
                unsafe { e.assume_init_read() }
            });
            let zi = z
                .get(st >> PARENT_BITS & STATE_MASK)
                .copied()
                .unwrap_or(S::ZERO);
            let val = parent * zi;
            if let Some(slot) = mono.get_mut(k & PARENT_MASK) {
                slot.write(val);
            }
            v = v + *c * val;
        }
        let verdict = if !finite || !v.is_finite() {
            Verdict::Invalid
        } else if !in_box {
            Verdict::OutOfValidity
        } else if v <= tb.threshold {
            Verdict::Inside
        } else {
            Verdict::Outside
        };
        if verdict == Verdict::Invalid {
            return Check {
                verdict,
                v_ratio: f64::NAN,
                p_ratio: f64::NAN,
            };
        }
        Check {
            verdict,
            v_ratio: (v * tb.inv_gamma).to_f64(),
            p_ratio: (p * tb.inv_beta).to_f64(),
        }
    }
}

/// The certificate's numbers in one precision, with the Inside threshold `gamma - E`.
#[derive(Clone, Debug)]
struct Tables<S> {
    /// The validity box; in f32 rounded inwards, so a state inside the rounded box is
    /// inside the true box.
    lo: [S; MAX_STATES],
    hi: [S; MAX_STATES],
    /// `1 / gamma` and `1 / beta`, for the reported margins only.
    inv_gamma: S,
    inv_beta: S,
    trim: [S; MAX_STATES],
    t: [S; MAX_MATRIX],
    shape: [S; MAX_MATRIX],
    coeff: [S; MAX_MONOMIALS],
    threshold: S,
}

impl<S: Scalar> Tables<S> {
    const ZERO: Tables<S> = Tables {
        lo: [S::ZERO; MAX_STATES],
        hi: [S::ZERO; MAX_STATES],
        inv_gamma: S::ZERO,
        inv_beta: S::ZERO,
        trim: [S::ZERO; MAX_STATES],
        t: [S::ZERO; MAX_MATRIX],
        shape: [S::ZERO; MAX_MATRIX],
        coeff: [S::ZERO; MAX_MONOMIALS],
        threshold: S::ZERO,
    };
}

impl Tables<f64> {
    /// Every number rounded to f32 (the threshold is set by the caller, rounded down).
    fn to_f32(&self) -> Tables<f32> {
        let mut out = Tables::<f32>::ZERO;
        for (d, s) in out.lo.iter_mut().zip(self.lo.iter()) {
            let r = *s as f32;
            *d = if (r as f64) < *s { next_up(r) } else { r };
        }
        for (d, s) in out.hi.iter_mut().zip(self.hi.iter()) {
            let r = *s as f32;
            *d = if (r as f64) > *s { next_down(r) } else { r };
        }
        out.inv_gamma = self.inv_gamma as f32;
        out.inv_beta = self.inv_beta as f32;
        for (d, s) in out.trim.iter_mut().zip(self.trim.iter()) {
            *d = *s as f32;
        }
        for (d, s) in out.t.iter_mut().zip(self.t.iter()) {
            *d = *s as f32;
        }
        for (d, s) in out.shape.iter_mut().zip(self.shape.iter()) {
            *d = *s as f32;
        }
        for (d, s) in out.coeff.iter_mut().zip(self.coeff.iter()) {
            *d = *s as f32;
        }
        out
    }
}

/// Copies `src` into the slots `dst` yields (as many as both have).
fn copy_into<'a>(dst: impl Iterator<Item = &'a mut f64>, src: &[f64]) {
    for (d, s) in dst.zip(src.iter()) {
        *d = *s;
    }
}

/// The two precisions the monitor evaluates in.
trait Scalar:
    Copy
    + PartialOrd
    + core::ops::Add<Output = Self>
    + core::ops::Sub<Output = Self>
    + core::ops::Mul<Output = Self>
{
    const ZERO: Self;
    const ONE: Self;
    fn is_finite(self) -> bool;
    fn to_f64(self) -> f64;
}

impl Scalar for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    fn to_f64(self) -> f64 {
        self
    }
}

impl Scalar for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

/// `base^e` for a small non-negative `e` (the degree of V, at most 16), by repeated
/// multiplication.
fn powi(base: f64, e: i32) -> f64 {
    let mut r = 1.0;
    for _ in 0..e.clamp(0, 64) {
        r *= base;
    }
    r
}

/// The smallest f32 above `x` (for finite `x`).
fn next_up(x: f32) -> f32 {
    -next_down(-x)
}

/// The largest f32 below `x` (for finite positive or negative `x`).
fn next_down(x: f32) -> f32 {
    if x.is_nan() || x == f32::NEG_INFINITY {
        return x;
    }
    if x == 0.0 {
        return -f32::from_bits(1);
    }
    let bits = x.to_bits();
    if x > 0.0 {
        f32::from_bits(bits - 1)
    } else {
        f32::from_bits(bits + 1)
    }
}
