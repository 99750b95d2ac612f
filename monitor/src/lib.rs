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
//!
//! ```
//! use roaguard_monitor::{Monitor, Verdict};
//! let bytes = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg4.cert");
//! // The model's fingerprint (`roaguard models`) and the file's certificate digest
//! // (`roaguard verify`): the monitor loads only this file, for this model.
//! let monitor = Monitor::load_pinned(bytes, 0x07e7_d035_8b7b_500a, 0x8194_5cf6_e8d1_53ed)
//!     .expect("the verified short-period certificate");
//! // States are physical (alpha in rad, q in rad/s), in the model's order.
//! let trim = [0.049266215290909, 0.0];
//! assert_eq!(monitor.check(&trim).verdict, Verdict::Inside);
//! let upset = [0.6, 0.977384]; // diverges in 0.3 s
//! assert_eq!(monitor.check(&upset).verdict, Verdict::Outside);
//! assert_eq!(monitor.check(&[f64::NAN, 0.0]).verdict, Verdict::Invalid);
//! ```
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

mod eval;
mod guard;
mod load;
mod rounding;
mod schedule;

pub use guard::{Guard, GuardState};
pub use roaguard_shared::{CertError, ModelKind};
pub use schedule::{ScheduleError, ScheduledSet, SetLoadError};

use eval::Scalar;
use roaguard_shared::{MAX_MATRIX, MAX_STATES, MAX_TERMS};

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

impl Verdict {
    /// The verdict's code in the C ABI (`ROAGUARD_INVALID` 0, `ROAGUARD_INSIDE` 1,
    /// `ROAGUARD_OUTSIDE` 2, `ROAGUARD_OUT_OF_VALIDITY` 3), also used by the Python
    /// interface and the host tools.
    pub const fn code(self) -> u8 {
        match self {
            Verdict::Invalid => 0,
            Verdict::Inside => 1,
            Verdict::Outside => 2,
            Verdict::OutOfValidity => 3,
        }
    }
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
    /// What the claims are about (bound to the model by the fingerprint).
    model_kind: ModelKind,
    /// `Certificate::v_digest` of the loaded certificate.
    v_digest: u64,
    /// Number of monomials of degree 0 to deg V.
    monomials: usize,
    /// Generated code for V, if attached ([`Monitor::with_compiled`]).
    compiled: Option<CompiledV>,
    /// See [`Monitor::leaves_box`].
    leaves_box: bool,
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

/// The certificate's numbers in one precision, with the Inside threshold `gamma - E`.
#[derive(Clone, Debug)]
pub(crate) struct Tables<S> {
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

impl Monitor {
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

    /// Whether the certificate is about a polynomial model or the model's exact equations
    /// (then "inside" holds for those equations, inside the validity box). Covered by the
    /// fingerprint: a file whose kind was changed does not load for the model's fingerprint.
    pub fn model_kind(&self) -> ModelKind {
        self.model_kind
    }

    /// Whether the certified set provably reaches outside the validity box: a point of
    /// `{x'Nx <= beta}`, which lies in `{V <= gamma}`, is outside it. The claim is then about
    /// the polynomial model beyond the box where the model holds, and a trajectory from a
    /// state called inside may leave the box. `false` does not prove the set inside the box:
    /// `roaguard verify` decides that (and `certify --inside-box` makes it so).
    pub fn leaves_box(&self) -> bool {
        self.leaves_box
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
}
