//! roaguard-monitor: the runtime envelope checker that flies.
//!
//! It loads a roaguard certificate once (CRC, version, dimensions and margins checked by
//! `roaguard_shared::decode`) and then, every control frame, tells whether the physical
//! state is inside the certified invariant set `{V <= gamma}`, with margins. `no_std`, no
//! allocation, no recursion, no panicking constructs (denied by clippy below), and the same
//! work for every input: all loops run over the certificate's fixed block table ([`Block`],
//! [`Plan`]). V can also be evaluated by generated straight-line code ([`CompiledV`],
//! `roaguard codegen`), which returns the same values bit for bit. Two `unsafe` casts
//! remain, both of the written prefix of the per-check monomial buffer (not zeroed, because
//! zeroing it cost a third of the evaluation); the loop itself tracks what it has written,
//! and the invariant is documented where it is used.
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

/// Capacity of V's monomials: every monomial of degree 0 to deg V (V's terms plus the
/// lower-degree monomials they are built from). 512 holds a quartic in 8 states (495) or a
/// sextic in 5 (462); a power of two, so masked indices need no bounds checks.
pub const MAX_MONOMIALS: usize = 512;
const _: () =
    assert!(MAX_MONOMIALS.is_power_of_two() && MAX_MONOMIALS <= MAX_TERMS + 1 + MAX_STATES);

/// Capacity of the block table of the layered evaluation (see [`Block`]): one block per
/// degree 2..=deg V and state, so 64 holds every V that fits [`MAX_MONOMIALS`] in two or
/// more states (a quartic in 8 states needs 24, a degree-30 V in 2 states 58).
const MAX_BLOCKS: usize = 64;

/// Size of the monomial value buffer of one evaluation: the monomials of degree 1 to
/// deg V - 1 (the top degree is never stored).
const MONO_BUF: usize = MAX_MONOMIALS;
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
    /// Outside the box in which the polynomial model is valid (any finite state there,
    /// however large).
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

impl Check {
    /// The answer for input the monitor cannot vouch for.
    const INVALID: Check = Check {
        verdict: Verdict::Invalid,
        v_ratio: f64::NAN,
        p_ratio: f64::NAN,
    };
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
    /// The block table could not be built (an internal inconsistency; never expected).
    MonomialTable,
    /// Generated code offered to [`Monitor::with_compiled`] was made for another V.
    CompiledMismatch,
    /// The coordinate transform `T` is singular (not a change of coordinates).
    SingularTransform,
}

impl LoadError {
    /// A short message.
    pub const fn message(self) -> &'static str {
        match self {
            LoadError::Certificate(e) => e.message(),
            LoadError::NoValidityBox => "certificate has no validity box",
            LoadError::TooManyMonomials => "certificate V exceeds the monitor's monomial capacity",
            LoadError::ErrorBoundOverflow => "rounding-error bound overflows",
            LoadError::MonomialTable => "internal error: block table inconsistent",
            LoadError::CompiledMismatch => "generated code is for a different certificate",
            LoadError::SingularTransform => "certificate transform is singular",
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
    /// The layered evaluation of V, degree by degree (see [`Block`]).
    blocks: [Block; MAX_BLOCKS],
    block_count: usize,
    /// `blocks[..stored_count]` are the stored ones (degrees below deg V), in order.
    stored_count: usize,
    /// Row `i` of `T` is zero outside the `t_band[i].1` columns from `t_band[i].0` on.
    t_band: [(u8, u8); MAX_STATES],
    /// The same for `Q` (the shape in certificate coordinates, see [`Tables`]).
    q_band: [(u8, u8); MAX_STATES],
    /// The certificate's numbers in double precision.
    p64: Tables<f64>,
    /// The same rounded to single precision.
    p32: Tables<f32>,
    gamma: f64,
    beta: f64,
    bound64: f64,
    bound32: f64,
    fingerprint: u64,
    /// `Certificate::v_digest` of the loaded certificate.
    v_digest: u64,
    /// Number of monomials of degree 0 to deg V.
    monomials: usize,
    /// Generated code for V, if attached ([`Monitor::with_compiled`]).
    compiled: Option<CompiledV>,
}

/// One step of the layered evaluation of V.
///
/// In graded-lex order the monomials of degree `k` whose first variable is `z_j` are
/// exactly `z_j` times the monomials of degree `k - 1` whose variables are all `z_j` or
/// later, in the same order, and the latter are a contiguous run (the tail of degree
/// `k - 1`). So degree `k` is `n` blocks, each a run of degree `k - 1` values scaled by one
/// `z_j`. Positions are in the value buffer, which holds the monomial of graded-lex rank
/// `r` at `r - 1` (degree 1, that is `z`, first); V's coefficient of that monomial is
/// `coeff[r]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Block {
    /// Buffer position of the first degree `k - 1` monomial of the run.
    pub src: u16,
    /// Buffer position of the first degree `k` monomial the block produces.
    pub dst: u16,
    /// Length of the run.
    pub len: u16,
    /// The state `j` that scales the run.
    pub var: u8,
}

/// The monitor's evaluation of V and p from `dx = x - trim`, step by step, for code
/// generators (see [`CompiledV`]). Every sum starts from `0` and adds its terms in order.
///
/// 0. For `i` from `n - 1` down to 0, with `(lo, len) = t_band[i]`:
///    `z[i] = sum_e t[k + e] * dx[lo + e]` (`k` counts the entries of `t` used so far),
///    then with `(lo, len) = q_band[i]`: `p = p + z[i] * sum_e q[k' + e] * z[lo + e]`.
/// 1. `buf[i] = z[i]` for `i < n`; `v = coeff[0]`, then `v = v + coeff[1 + i] * z[i]` in
///    order.
/// 2. For each stored block in order, with `w` the number of entries written so far:
///    `d = 0`, then for `e` in `0..len`: `buf[w + e] = z[var] * buf[src + e]` and
///    `d = d + coeff[w + 1 + e] * buf[w + e]`; then `v = v + d`.
/// 3. For each top block: `d = 0`, then `d = d + coeff[dst + 1 + e] * buf[src + e]`; then
///    `v = v + z[var] * d`.
///
/// Separate roundings throughout (no fused multiply-add).
#[derive(Clone, Copy, Debug)]
pub struct Plan<'a> {
    /// State dimension.
    pub n: usize,
    /// `T`'s row bands `(first column, length)` and their packed entries (last row first).
    pub t_band: &'a [(u8, u8)],
    /// See `t_band`.
    pub t: &'a [f64],
    /// The same for `Q`, the shape in certificate coordinates (upper triangle, doubled
    /// off-diagonals).
    pub q_band: &'a [(u8, u8)],
    /// See `q_band`.
    pub q: &'a [f64],
    /// V's coefficients by graded-lex rank (zero below V's lowest degree), f64.
    pub coeff: &'a [f64],
    /// Blocks whose products are stored (degrees below deg V), in order.
    pub stored: &'a [Block],
    /// Top-degree blocks, in order.
    pub top: &'a [Block],
}

/// V of one certificate as generated code (`roaguard codegen`), used instead of the
/// monitor's own loop once attached with [`Monitor::with_compiled`]. The generated
/// functions perform the operations of [`Plan`] in the same order, so they return the
/// same values bit for bit, and the monitor's error bounds hold for them unchanged.
#[derive(Clone, Copy, Debug)]
pub struct CompiledV {
    /// `Certificate::v_digest` of the certificate the code was generated from.
    pub v_digest: u64,
    /// `(V, p)` at `dx = x - trim` (model units; entries past the dimension are not
    /// read), f64.
    pub v_f64: fn(&[f64; MAX_STATES]) -> (f64, f64),
    /// The same in f32.
    pub v_f32: fn(&[f32; MAX_STATES]) -> (f32, f32),
}

/// Includes generated code written by a build script into `OUT_DIR`: for each `name`, a
/// module `name` with the contents of `name.rs` (from `roaguard codegen`, so it holds
/// `COMPILED`, `v_f64` and `v_f32`) and `CERT`, the bytes of `name.cert`.
#[macro_export]
macro_rules! include_compiled {
    ($($name:ident),* $(,)?) => {
        $(pub mod $name {
            include!(concat!(env!("OUT_DIR"), "/", stringify!($name), ".rs"));
            /// The certificate the code was generated from.
            pub const CERT: &[u8] =
                include_bytes!(concat!(env!("OUT_DIR"), "/", stringify!($name), ".cert"));
        })*
    };
}

/// `gamma_k = k u / (1 - k u)` (Higham's constant) for unit roundoff `u`.
fn gamma_k(k: usize, u: f64) -> f64 {
    let ku = k as f64 * u;
    ku / (1.0 - ku)
}

impl Monitor {
    /// Loads a certificate from its file bytes, checking its frame, content and recorded
    /// margins but **not** which model it is for: flight software should use
    /// [`Monitor::load_for_model`] or [`Monitor::load_pinned`], which also bind the trim
    /// and validity box the verdicts depend on.
    pub fn load(bytes: &[u8]) -> Result<Monitor, LoadError> {
        let mut cert = Certificate::empty();
        decode_into(bytes, &mut cert)?;
        Monitor::from_certificate(&cert)
    }

    /// Loads a certificate and checks that it is bound to the model with this fingerprint
    /// (`roaguard models` prints it): the fingerprint is recomputed from the file's own
    /// name, states, units, trim, validity box and field digest, so a file for another
    /// model, or with any of those fields changed, is refused with
    /// [`CertError::ModelMismatch`]. V, gamma, T, N and beta are not bound to the model:
    /// `roaguard verify` proves them; pin the proved file with [`Monitor::load_pinned`].
    pub fn load_for_model(bytes: &[u8], fingerprint: u64) -> Result<Monitor, LoadError> {
        let mut cert = Certificate::empty();
        decode_into(bytes, &mut cert)?;
        cert.check_model(fingerprint)?;
        Monitor::from_certificate(&cert)
    }

    /// As [`Monitor::load_for_model`], and the file must be the one `roaguard verify`
    /// proved: its certificate digest (SHA-256 of the whole file, first 8 bytes, as
    /// `verify` prints it) must be `digest`, else [`CertError::DigestMismatch`]. Every
    /// field the monitor reads is then either proved or bound to the model.
    pub fn load_pinned(bytes: &[u8], fingerprint: u64, digest: u64) -> Result<Monitor, LoadError> {
        roaguard_shared::check_digest(bytes, digest)?;
        Monitor::load_for_model(bytes, fingerprint)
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
            blocks: [Block::default(); MAX_BLOCKS],
            block_count: 0,
            stored_count: 0,
            t_band: [(0, 0); MAX_STATES],
            q_band: [(0, 0); MAX_STATES],
            p64: Tables::ZERO,
            p32: Tables::ZERO,
            gamma: c.gamma,
            beta: c.beta,
            bound64: 0.0,
            bound32: 0.0,
            fingerprint: c.model_fingerprint(),
            v_digest: c.v_digest(),
            monomials: total,
            compiled: None,
        };
        copy_into(m.p64.coeff.iter_mut().skip(skip), &c.v_coeffs);
        copy_into(m.p64.trim.iter_mut(), &c.trim);
        let mut q = [0.0f64; MAX_MATRIX];
        shape_in_certificate_coordinates(&c.transform, &c.shape, n, &mut q)?;
        band_structure(&c.transform, n, false, &mut m.t_band);
        band_structure(&q, n, true, &mut m.q_band);
        pack_bands(&c.transform, n, &m.t_band, &mut m.p64.t);
        pack_bands(&q, n, &m.q_band, &mut m.p64.q);
        copy_into(m.p64.lo.iter_mut(), &c.validity_lo);
        copy_into(m.p64.hi.iter_mut(), &c.validity_hi);
        m.p64.inv_gamma = 1.0 / c.gamma;
        m.p64.inv_beta = 1.0 / c.beta;
        m.build_blocks(hi_deg, total)?;
        // Error bounds over the validity box (see the crate docs).
        let mut zmax = [0.0f64; MAX_STATES];
        let mut zmax32 = [0.0f64; MAX_STATES];
        for (i, (z, z32)) in zmax.iter_mut().zip(zmax32.iter_mut()).enumerate().take(n) {
            for j in 0..n {
                let tij = c.transform.get(i * n + j).copied().unwrap_or(0.0).abs();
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
        let mut exps = [0u8; MAX_STATES];
        for k in 0..total {
            let active = exps.get_mut(..n).unwrap_or(&mut []);
            if k > 0 && !monomials::next_graded_lex(active, hi_deg) {
                return Err(LoadError::MonomialTable);
            }
            // The monomial at the largest |z| the box allows, and its degree.
            let mut mb = 1.0f64;
            let mut d = 0i32;
            for (e, zm) in exps.iter().zip(zmax.iter()) {
                mb *= powi(*zm, *e as i32);
                d += *e as i32;
            }
            let c = m.p64.coeff.get(k).copied().unwrap_or(0.0).abs();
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

    /// Builds the block table of the layered evaluation for V of degree `hi_deg` in `n`
    /// states with `total` monomials of degree 0..=hi_deg (see [`Block`]), and checks the
    /// invariants `evaluate` relies on: every run lies in the values already written, and
    /// the stored blocks tile the buffer in order.
    fn build_blocks(&mut self, hi_deg: u32, total: usize) -> Result<(), LoadError> {
        let n = self.n;
        let count = |vars: usize, k: u32| monomials::graded_lex_count(vars, k, k);
        // Buffer position of the first monomial of degree k (its rank minus 1).
        let first = |k: u32| monomials::graded_lex_count(n, 0, k.saturating_sub(1));
        let bad = LoadError::MonomialTable;
        let mut written = n;
        let mut b = 0;
        for k in 2..=hi_deg {
            let (src0, dst0) = (first(k - 1).ok_or(bad)?, first(k).ok_or(bad)?);
            let (all_src, all_dst) = (count(n, k - 1).ok_or(bad)?, count(n, k).ok_or(bad)?);
            for j in 0..n {
                let len = count(n - j, k - 1).ok_or(bad)?;
                let src = (src0 + all_src).checked_sub(len + 1).ok_or(bad)?;
                let dst = (dst0 + all_dst)
                    .checked_sub(count(n - j, k).ok_or(bad)? + 1)
                    .ok_or(bad)?;
                let stored = k < hi_deg;
                let fits = src + len <= written
                    && dst + 1 + len <= total
                    && dst + len <= MONO_BUF
                    && (!stored || dst == written);
                let slot = self.blocks.get_mut(b).ok_or(LoadError::TooManyMonomials)?;
                if !fits {
                    return Err(bad);
                }
                *slot = Block {
                    src: u16::try_from(src).map_err(|_| bad)?,
                    dst: u16::try_from(dst).map_err(|_| bad)?,
                    len: u16::try_from(len).map_err(|_| bad)?,
                    var: j as u8,
                };
                if stored {
                    written += len;
                    self.stored_count = b + 1;
                }
                b += 1;
            }
        }
        self.block_count = b;
        Ok(())
    }

    /// Uses generated code for V from now on (see [`CompiledV`]); refused unless it was
    /// generated from this certificate.
    pub fn with_compiled(mut self, compiled: CompiledV) -> Result<Monitor, LoadError> {
        if compiled.v_digest != self.v_digest {
            return Err(LoadError::CompiledMismatch);
        }
        self.compiled = Some(compiled);
        Ok(self)
    }

    /// Whether generated code evaluates V.
    pub fn is_compiled(&self) -> bool {
        self.compiled.is_some()
    }

    /// The evaluation plan of V (for code generators).
    pub fn plan(&self) -> Plan<'_> {
        let used = |bands: &[(u8, u8)]| bands.iter().map(|b| b.1 as usize).sum::<usize>();
        let t_band = self.t_band.get(..self.n).unwrap_or(&[]);
        let q_band = self.q_band.get(..self.n).unwrap_or(&[]);
        Plan {
            n: self.n,
            t_band,
            t: self.p64.t.get(..used(t_band)).unwrap_or(&[]),
            q_band,
            q: self.p64.q.get(..used(q_band)).unwrap_or(&[]),
            coeff: self.p64.coeff.get(..self.monomials).unwrap_or(&[]),
            stored: self.blocks.get(..self.stored_count).unwrap_or(&[]),
            top: self
                .blocks
                .get(self.stored_count..self.block_count)
                .unwrap_or(&[]),
        }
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

    /// The one evaluation, in the precision `S`: `dx = x - trim`, the box and finiteness,
    /// then `(V, p)` (the monitor's loops or generated code), then the verdict. Every loop
    /// runs over the fixed tables.
    fn evaluate<S: Scalar>(&self, x: &[S], tb: &Tables<S>) -> Check {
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
    /// The transform `T` (`z = T (x - trim)`), each row's band (`Monitor::t_band`) packed,
    /// last row first.
    t: [S; MAX_MATRIX],
    /// The shape `N` in certificate coordinates, `Q = T^-T N T^-1`, as the upper triangle
    /// with doubled off-diagonals (`p = sum_{i<=j} Q_ij z_i z_j`), packed as `t`. Entries
    /// below `1e-12 max|Q_ii|` are dropped: `p` is a reported margin, never part of the
    /// verdict.
    q: [S; MAX_MATRIX],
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
        q: [S::ZERO; MAX_MATRIX],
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
        for (d, s) in out.q.iter_mut().zip(self.q.iter()) {
            *d = *s as f32;
        }
        for (d, s) in out.coeff.iter_mut().zip(self.coeff.iter()) {
            *d = *s as f32;
        }
        out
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

/// Packs the bands of the row-major `n x n` matrix `m` into `out`, last row first (the
/// order `evaluate` reads them in).
fn pack_bands(m: &[f64], n: usize, bands: &[(u8, u8); MAX_STATES], out: &mut [f64; MAX_MATRIX]) {
    let mut slots = out.iter_mut();
    for (i, band) in bands.iter().enumerate().take(n).rev() {
        let (lo, len) = (band.0 as usize, band.1 as usize);
        let row = m.get(i * n + lo..i * n + lo + len).unwrap_or(&[]);
        // `row` first: zip stops on it without taking a slot too many.
        for (v, slot) in row.iter().zip(slots.by_ref()) {
            *slot = *v;
        }
    }
}

/// The band `(first, len)` of each row of the row-major `n x n` matrix `m`: from the first
/// to the last non-zero column (for `upper`, from the diagonal on). An all-zero row gets an
/// empty band.
fn band_structure(m: &[f64], n: usize, upper: bool, bands: &mut [(u8, u8); MAX_STATES]) {
    for (i, band) in bands.iter_mut().enumerate().take(n) {
        let start = if upper { i } else { 0 };
        let nonzero = |j: &usize| m.get(i * n + j).is_some_and(|v| *v != 0.0);
        let lo = (start..n).find(nonzero);
        let hi = (start..n).rev().find(nonzero);
        *band = match (lo, hi) {
            (Some(lo), Some(hi)) => (lo as u8, (hi + 1 - lo) as u8),
            _ => (i as u8, 0),
        };
    }
}

/// `Q = T^-T N T^-1` for the row-major `t` and `shape`, stored as [`Tables::q`] says.
/// `T^-1` by Gauss-Jordan elimination with partial pivoting.
fn shape_in_certificate_coordinates(
    t: &[f64],
    shape: &[f64],
    n: usize,
    q: &mut [f64; MAX_MATRIX],
) -> Result<(), LoadError> {
    let at = |m: &[f64], i: usize, j: usize| m.get(i * n + j).copied().unwrap_or(0.0);
    let mut a = [0.0f64; MAX_MATRIX];
    let mut inv = [0.0f64; MAX_MATRIX];
    copy_into(a.iter_mut(), t.get(..n * n).unwrap_or(&[]));
    for i in 0..n {
        if let Some(e) = inv.get_mut(i * n + i) {
            *e = 1.0;
        }
    }
    let scale = t.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&r, &s| at(&a, r, col).abs().total_cmp(&at(&a, s, col).abs()))
            .unwrap_or(col);
        let pv = at(&a, pivot, col);
        if pv.is_nan() || pv.abs() <= 1e-12 * scale {
            return Err(LoadError::SingularTransform);
        }
        swap_rows(&mut a, n, col, pivot);
        swap_rows(&mut inv, n, col, pivot);
        for j in 0..n {
            if let (Some(x), Some(y)) = (a.get_mut(col * n + j), inv.get_mut(col * n + j)) {
                *x /= pv;
                *y /= pv;
            }
        }
        for r in (0..n).filter(|&r| r != col) {
            let f = at(&a, r, col);
            for j in 0..n {
                let (ac, ic) = (at(&a, col, j), at(&inv, col, j));
                if let (Some(x), Some(y)) = (a.get_mut(r * n + j), inv.get_mut(r * n + j)) {
                    *x -= f * ac;
                    *y -= f * ic;
                }
            }
        }
    }
    // Q_full = inv' N inv, then the upper triangle with doubled off-diagonals.
    let mut ni = [0.0f64; MAX_MATRIX];
    for i in 0..n {
        for j in 0..n {
            if let Some(e) = ni.get_mut(i * n + j) {
                *e = (0..n).map(|k| at(shape, i, k) * at(&inv, k, j)).sum();
            }
        }
    }
    let mut diag_max = 0.0f64;
    for i in 0..n {
        for j in i..n {
            let v: f64 = (0..n).map(|k| at(&inv, k, i) * at(&ni, k, j)).sum();
            let w: f64 = (0..n).map(|k| at(&inv, k, j) * at(&ni, k, i)).sum();
            let sym = 0.5 * (v + w);
            if i == j {
                diag_max = diag_max.max(sym.abs());
            }
            if let Some(e) = q.get_mut(i * n + j) {
                *e = if i == j { sym } else { 2.0 * sym };
            }
        }
    }
    for e in q.iter_mut() {
        if e.abs() <= 1e-12 * diag_max {
            *e = 0.0;
        }
    }
    Ok(())
}

/// Swaps rows `r` and `s` of the row-major `n x n` matrix `m` (nothing if either is out of
/// range).
fn swap_rows(m: &mut [f64; MAX_MATRIX], n: usize, r: usize, s: usize) {
    for j in 0..n {
        let (a, b) = (m.get(r * n + j).copied(), m.get(s * n + j).copied());
        if let (Some(a), Some(b)) = (a, b) {
            if let Some(e) = m.get_mut(r * n + j) {
                *e = b;
            }
            if let Some(e) = m.get_mut(s * n + j) {
                *e = a;
            }
        }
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
