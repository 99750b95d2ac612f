//! Evaluating V and p for one state, in either precision, over the fixed tables.

use crate::{Check, CompiledV, Monitor, Tables, Verdict, MAX_STATES, MONO_BUF, STATE_MASK};
use core::mem::MaybeUninit;

impl Monitor {
    /// The one evaluation, in the precision `S`: `dx = x - trim`, the box and finiteness,
    /// then `(V, p)` (the monitor's loops or generated code), then the verdict. Every loop
    /// runs over the fixed tables.
    pub(crate) fn evaluate<S: Scalar>(&self, x: &[S], tb: &Tables<S>) -> Check {
        if x.len() != self.n {
            return Check::INVALID;
        }
        let mut dx = [S::ZERO; MAX_STATES];
        // `probe` stays zero unless some x is NaN or infinite (0 * inf and 0 * NaN are NaN);
        // a NaN also fails both box comparisons. The same work for every input.
        let mut probe = S::ZERO;
        let mut in_box = true;
        for (((d, xj), tj), (lo, hi)) in dx
            .iter_mut()
            .zip(x.iter())
            .zip(tb.trim.iter())
            .zip(tb.lo.iter().zip(tb.hi.iter()))
        {
            *d = *xj - *tj;
            probe = probe + *xj * S::ZERO;
            in_box &= (*xj >= *lo) & (*xj <= *hi);
        }
        // Only the input decides "invalid": a finite state far outside the box may overflow
        // `dx` or V, and is still out of validity, not a fault.
        let finite = probe == S::ZERO;
        let (v, p) = match &self.compiled {
            Some(c) => S::compiled(c)(&dx),
            None => match self.v_and_p(&dx, tb) {
                Some(vp) => vp,
                None => return Check::INVALID,
            },
        };
        let verdict = if !finite {
            Verdict::Invalid
        } else if !in_box {
            Verdict::OutOfValidity
        } else if !v.is_finite() {
            // Not expected inside the box (the error bound over the box is finite), but a
            // V that cannot be vouched for is never inside.
            Verdict::Outside
        } else if v <= tb.threshold {
            Verdict::Inside
        } else {
            Verdict::Outside
        };
        if verdict == Verdict::Invalid {
            return Check::INVALID;
        }
        Check {
            verdict,
            v_ratio: (v * tb.inv_gamma).to_f64(),
            p_ratio: (p * tb.inv_beta).to_f64(),
        }
    }
    /// `(V, p)` at `dx = x - trim` by the monitor's own loops (the steps of [`Plan`]);
    /// `None` only on an internal inconsistency of the tables (never expected).
    fn v_and_p<S: Scalar>(&self, dx: &[S; MAX_STATES], tb: &Tables<S>) -> Option<(S, S)> {
        let n = self.n;
        // z = T dx, row by row over each row's band of columns, and p = x'Nx = z' Q z with
        // Q upper triangular (off-diagonals doubled). Rows go in reverse, so row i of Q only
        // needs the z_j, j >= i, already computed; `Tables` packs the bands in that order.
        let mut z = [S::ZERO; MAX_STATES];
        let mut p = S::ZERO;
        let (mut t_vals, mut q_vals) = (tb.t.iter(), tb.q.iter());
        let t_bands = self.t_band.get(..n).unwrap_or(&[]);
        let q_bands = self.q_band.get(..n).unwrap_or(&[]);
        for (i, (t_band, q_band)) in t_bands.iter().zip(q_bands).enumerate().rev() {
            let (d, zi) = (band_of(dx, *t_band)?, z.get_mut(i)?);
            *zi = dot(t_vals.by_ref().take(d.len()), d);
            let zi = *zi;
            let zs = band_of(&z, *q_band)?;
            p = p + zi * dot(q_vals.by_ref().take(zs.len()), zs);
        }
        // V degree by degree (see `Block`): `buf` holds the monomial values of degree 1 to
        // deg V - 1, `written` counts its entries written so far, in order from the start.
        // The buffer is not zeroed (that would cost a third of the evaluation); only the
        // written prefix is read.
        let mut buf = [const { MaybeUninit::<S>::uninit() }; MONO_BUF];
        let mut written = 0;
        let mut v = tb.coeff.first().copied().unwrap_or(S::ZERO);
        let linear = tb.coeff.get(1..).unwrap_or(&[]);
        for ((slot, zi), c) in buf.iter_mut().zip(z.iter()).zip(linear).take(n) {
            slot.write(*zi);
            v = v + *c * *zi;
            written += 1;
        }
        if written != n {
            return None;
        }
        let stored = self.blocks.get(..self.stored_count).unwrap_or(&[]);
        let top = self
            .blocks
            .get(self.stored_count..self.block_count)
            .unwrap_or(&[]);
        // The table was checked at load, so the `get`s below never fail; if one did, no
        // verdict is given.
        for blk in stored {
            let (src, len) = (blk.src as usize, blk.len as usize);
            let zj = z
                .get(blk.var as usize & STATE_MASK)
                .copied()
                .unwrap_or(S::ZERO);
            let (head, tail) = buf.split_at_mut(written.min(MONO_BUF));
            // SAFETY: `head` is `buf[..written]`, all written (z above, then each stored
            // block into the entries right after it). MaybeUninit<S> has the layout of S,
            // so the cast only asserts initialisation.
            let head: &[S] = unsafe { &*(head as *const [MaybeUninit<S>] as *const [S]) };
            // A stored block produces the monomials right after those written so far.
            let (Some(run), Some(coeffs), Some(out)) = (
                head.get(src..src + len),
                tb.coeff.get(written + 1..written + 1 + len),
                tail.get_mut(..len),
            ) else {
                return None;
            };
            let mut dot = S::ZERO;
            for ((o, r), c) in out.iter_mut().zip(run).zip(coeffs) {
                let mono = zj * *r;
                o.write(mono);
                dot = dot + *c * mono;
            }
            v = v + dot;
            written += len;
        }
        let values = buf.get(..written).unwrap_or(&[]);
        // SAFETY: as above, `buf[..written]` is all written.
        let values: &[S] = unsafe { &*(values as *const [MaybeUninit<S>] as *const [S]) };
        for blk in top {
            let (src, dst, len) = (blk.src as usize, blk.dst as usize, blk.len as usize);
            let zj = z
                .get(blk.var as usize & STATE_MASK)
                .copied()
                .unwrap_or(S::ZERO);
            let (Some(run), Some(coeffs)) = (
                values.get(src..src + len),
                tb.coeff.get(dst + 1..dst + 1 + len),
            ) else {
                return None;
            };
            v = v + zj * dot(coeffs.iter(), run);
        }
        Some((v, p))
    }
}

/// The entries of `v` a band `(first, len)` covers.
#[inline(always)]
fn band_of<S>(v: &[S], band: (u8, u8)) -> Option<&[S]> {
    let (lo, len) = (band.0 as usize, band.1 as usize);
    v.get(lo..lo + len)
}

/// `sum_i a_i b_i` over the common length, in order.
#[inline(always)]
fn dot<'a, S: Scalar + 'a>(a: impl Iterator<Item = &'a S>, b: &[S]) -> S {
    let mut acc = S::ZERO;
    for (x, y) in a.zip(b) {
        acc = acc + *x * *y;
    }
    acc
}

/// The two precisions the monitor evaluates in.
pub(crate) trait Scalar:
    Copy
    + PartialOrd
    + core::ops::Add<Output = Self>
    + core::ops::Sub<Output = Self>
    + core::ops::Mul<Output = Self>
{
    const ZERO: Self;
    /// The generated V of this precision.
    fn compiled(c: &CompiledV) -> fn(&[Self; MAX_STATES]) -> (Self, Self);
    fn is_finite(self) -> bool;
    fn to_f64(self) -> f64;
}

impl Scalar for f64 {
    const ZERO: f64 = 0.0;
    fn compiled(c: &CompiledV) -> fn(&[f64; MAX_STATES]) -> (f64, f64) {
        c.v_f64
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    fn to_f64(self) -> f64 {
        self
    }
}

impl Scalar for f32 {
    const ZERO: f32 = 0.0;
    fn compiled(c: &CompiledV) -> fn(&[f32; MAX_STATES]) -> (f32, f32) {
        c.v_f32
    }
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}
