//! C ABI of the roaguard envelope monitor.
//!
//! Builds `libroaguard_monitor_capi.a` (and an rlib for Rust users of the same symbols). The
//! header is `include/roaguard_monitor.h`, kept by hand and checked by the C test program
//! in `tests/` (which compiles against it, links the static library and compares every
//! verdict with the Rust API), and by [`STORAGE_BYTES`] agreeing with the header's
//! `ROAGUARD_MONITOR_STORAGE_BYTES` (checked at run time by the C test).
//!
//! Conventions, for flight software reading this from C:
//! - No allocation: the caller provides the storage ([`RoaguardMonitor`], a plain byte
//!   array of [`STORAGE_BYTES`] with 8-byte alignment). Zero it before the first load: a
//!   zeroed storage is "not loaded" and every check on it returns `ROAGUARD_INVALID`.
//! - A failed load leaves the storage exactly as it was (a previously loaded certificate
//!   stays in effect, a zeroed storage stays unloaded); the return code says why.
//! - Zero is never good news: verdict 0 is `ROAGUARD_INVALID`, guard state 0 is
//!   `ROAGUARD_GUARD_LATCHED`, so a zero-initialised result reads as "cannot vouch".
//! - Every function accepts NULL pointers and returns an error or `ROAGUARD_INVALID`.
//! - Functions never panic (the monitor crate denies panicking constructs).
#![no_std]
#![deny(missing_docs)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

#[cfg(feature = "std")]
extern crate std;

/// Without `std` (a C library for a bare-metal target, built with `panic = "abort"`), the
/// library brings its own panic handler. No path of the monitor panics (its clippy lints
/// deny every panicking construct); should one ever be reached, it stops here.
#[cfg(all(not(feature = "std"), not(test)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}

use core::mem::{align_of, size_of, MaybeUninit};
use roaguard_monitor::{CertError, Guard, GuardState, LoadError, Monitor, Verdict};

/// Bytes of caller storage for one monitor (`ROAGUARD_MONITOR_STORAGE_BYTES` in the header).
pub const STORAGE_BYTES: usize = 16384;

/// Bytes of caller storage for one guard (`ROAGUARD_GUARD_STORAGE_BYTES`).
pub const GUARD_STORAGE_BYTES: usize = 16;

/// Marks a storage that holds a loaded monitor ("ROAGMON1").
const LOADED_MAGIC: u64 = u64::from_le_bytes(*b"ROAGMON1");

/// Caller-provided storage for one monitor (opaque to C: `roaguard_monitor_t`).
#[repr(C, align(8))]
pub struct RoaguardMonitor {
    opaque: [u8; STORAGE_BYTES],
}

/// Caller-provided storage for one guard (`roaguard_guard_t`).
#[repr(C, align(8))]
pub struct RoaguardGuard {
    opaque: [u8; GUARD_STORAGE_BYTES],
}

/// One check's result (`roaguard_check_t`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoaguardCheck {
    /// `ROAGUARD_INVALID` (0), `ROAGUARD_INSIDE` (1), `ROAGUARD_OUTSIDE` (2) or
    /// `ROAGUARD_OUT_OF_VALIDITY` (3).
    pub verdict: i32,
    /// `V(z) / gamma` as computed; NaN for invalid input.
    pub v_ratio: f64,
    /// `x'Nx / beta` as computed (x the shifted physical state); NaN for invalid input.
    pub p_ratio: f64,
}

/// What the storage holds once loaded.
#[repr(C)]
struct Slot {
    magic: u64,
    monitor: Monitor,
}

#[repr(C)]
struct GuardSlot {
    magic: u32,
    guard: Guard,
}

const GUARD_MAGIC: u32 = u32::from_le_bytes(*b"RGRD");

const _: () = assert!(size_of::<Slot>() <= STORAGE_BYTES);
const _: () = assert!(align_of::<Slot>() <= 8);
const _: () = assert!(size_of::<GuardSlot>() <= GUARD_STORAGE_BYTES);
const _: () = assert!(align_of::<GuardSlot>() <= 8);

/// Verdict codes.
pub const ROAGUARD_INVALID: i32 = 0;
/// Inside the certified envelope (rounding errors accounted for).
pub const ROAGUARD_INSIDE: i32 = 1;
/// Outside `{V <= gamma}`.
pub const ROAGUARD_OUTSIDE: i32 = 2;
/// Outside the model's validity box.
pub const ROAGUARD_OUT_OF_VALIDITY: i32 = 3;

/// Error codes of the load functions (0 is success; each failure has its own code).
pub const ROAGUARD_OK: i32 = 0;
/// A NULL pointer was passed.
pub const ROAGUARD_E_NULL: i32 = -1;
/// See [`CertError::Truncated`].
pub const ROAGUARD_E_TRUNCATED: i32 = -2;
/// See [`CertError::BadMagic`].
pub const ROAGUARD_E_BAD_MAGIC: i32 = -3;
/// See [`CertError::UnsupportedVersion`].
pub const ROAGUARD_E_UNSUPPORTED_VERSION: i32 = -4;
/// See [`CertError::LengthMismatch`].
pub const ROAGUARD_E_LENGTH_MISMATCH: i32 = -5;
/// See [`CertError::CrcMismatch`].
pub const ROAGUARD_E_CRC_MISMATCH: i32 = -6;
/// See [`CertError::Malformed`].
pub const ROAGUARD_E_MALFORMED: i32 = -7;
/// See [`CertError::DimensionMismatch`].
pub const ROAGUARD_E_DIMENSION_MISMATCH: i32 = -8;
/// See [`CertError::NonFinite`].
pub const ROAGUARD_E_NON_FINITE: i32 = -9;
/// See [`CertError::InvalidLevel`].
pub const ROAGUARD_E_INVALID_LEVEL: i32 = -10;
/// See [`CertError::NotCertified`].
pub const ROAGUARD_E_NOT_CERTIFIED: i32 = -11;
/// See [`CertError::ModelMismatch`].
pub const ROAGUARD_E_MODEL_MISMATCH: i32 = -12;
/// See [`LoadError::NoValidityBox`].
pub const ROAGUARD_E_NO_VALIDITY_BOX: i32 = -13;
/// See [`LoadError::TooManyMonomials`].
pub const ROAGUARD_E_TOO_MANY_MONOMIALS: i32 = -14;
/// See [`LoadError::ErrorBoundOverflow`].
pub const ROAGUARD_E_ERROR_BOUND_OVERFLOW: i32 = -15;
/// The storage pointer is not 8-byte aligned.
pub const ROAGUARD_E_MISALIGNED: i32 = -16;
/// See [`LoadError::SingularTransform`].
pub const ROAGUARD_E_SINGULAR_TRANSFORM: i32 = -17;
/// See [`CertError::DigestMismatch`].
pub const ROAGUARD_E_DIGEST_MISMATCH: i32 = -18;
/// See [`CertError::NonCanonical`].
pub const ROAGUARD_E_NON_CANONICAL: i32 = -19;
/// An error this version of the ABI has no code for.
pub const ROAGUARD_E_OTHER: i32 = -99;

fn error_code(e: LoadError) -> i32 {
    match e {
        LoadError::Certificate(c) => match c {
            CertError::Truncated => ROAGUARD_E_TRUNCATED,
            CertError::BadMagic => ROAGUARD_E_BAD_MAGIC,
            CertError::UnsupportedVersion => ROAGUARD_E_UNSUPPORTED_VERSION,
            CertError::LengthMismatch => ROAGUARD_E_LENGTH_MISMATCH,
            CertError::CrcMismatch => ROAGUARD_E_CRC_MISMATCH,
            CertError::Malformed => ROAGUARD_E_MALFORMED,
            CertError::DimensionMismatch => ROAGUARD_E_DIMENSION_MISMATCH,
            CertError::NonFinite => ROAGUARD_E_NON_FINITE,
            CertError::InvalidLevel => ROAGUARD_E_INVALID_LEVEL,
            CertError::NotCertified => ROAGUARD_E_NOT_CERTIFIED,
            CertError::ModelMismatch => ROAGUARD_E_MODEL_MISMATCH,
            CertError::DigestMismatch => ROAGUARD_E_DIGEST_MISMATCH,
            CertError::NonCanonical => ROAGUARD_E_NON_CANONICAL,
            _ => ROAGUARD_E_OTHER,
        },
        LoadError::NoValidityBox => ROAGUARD_E_NO_VALIDITY_BOX,
        LoadError::TooManyMonomials => ROAGUARD_E_TOO_MANY_MONOMIALS,
        LoadError::ErrorBoundOverflow => ROAGUARD_E_ERROR_BOUND_OVERFLOW,
        LoadError::SingularTransform => ROAGUARD_E_SINGULAR_TRANSFORM,
        _ => ROAGUARD_E_OTHER,
    }
}

/// The verdict as its C code.
pub fn verdict_code(v: Verdict) -> i32 {
    match v {
        Verdict::Inside => ROAGUARD_INSIDE,
        Verdict::Outside => ROAGUARD_OUTSIDE,
        Verdict::OutOfValidity => ROAGUARD_OUT_OF_VALIDITY,
        Verdict::Invalid => ROAGUARD_INVALID,
    }
}

fn verdict_from_code(code: i32) -> Verdict {
    match code {
        ROAGUARD_INSIDE => Verdict::Inside,
        ROAGUARD_OUTSIDE => Verdict::Outside,
        ROAGUARD_OUT_OF_VALIDITY => Verdict::OutOfValidity,
        _ => Verdict::Invalid,
    }
}

/// Guard state codes.
pub const ROAGUARD_GUARD_LATCHED: i32 = 0;
/// Inside (or not yet outside for `raise_after` frames).
pub const ROAGUARD_GUARD_NOMINAL: i32 = 1;
/// Outside for fewer than `raise_after` frames.
pub const ROAGUARD_GUARD_PENDING: i32 = 2;
/// Outside for at least `raise_after` frames and not yet cleared.
pub const ROAGUARD_GUARD_ALARM: i32 = 3;

fn guard_code(s: GuardState) -> i32 {
    match s {
        GuardState::Nominal => ROAGUARD_GUARD_NOMINAL,
        GuardState::Pending => ROAGUARD_GUARD_PENDING,
        GuardState::Alarm => ROAGUARD_GUARD_ALARM,
        GuardState::Latched => ROAGUARD_GUARD_LATCHED,
    }
}

/// Whether `p` is 8-byte aligned (the storage types' alignment).
fn aligned<T>(p: *const T) -> bool {
    p.cast::<u64>().is_aligned()
}

/// The loaded monitor in `m`, if any.
///
/// # Safety
/// `m` is NULL or points to a valid, 8-byte aligned [`RoaguardMonitor`].
unsafe fn loaded<'a>(m: *const RoaguardMonitor) -> Option<&'a Monitor> {
    if m.is_null() || !aligned(m) {
        return None;
    }
    let slot = m as *const Slot;
    // The magic is read before anything else: a zeroed storage never matches.
    let magic = core::ptr::read_volatile(core::ptr::addr_of!((*slot).magic));
    if magic != LOADED_MAGIC {
        return None;
    }
    Some(&(*slot).monitor)
}

/// Loads into `m` a certificate from `bytes[0..len]` **trusting its claims** (V, gamma, T,
/// N and beta are not checked: flight software uses [`roaguard_monitor_load_pinned`]); on
/// success returns `ROAGUARD_OK`. When `check_fingerprint` is non-zero, the certificate must be bound to the model with
/// `fingerprint` (as `roaguard models` prints it): the fingerprint is recomputed from the
/// file's name, states, units, trim and validity box. On failure `m` is unchanged.
///
/// # Safety
/// `m` is NULL or points to writable [`RoaguardMonitor`] storage not in use by another
/// thread; `bytes` is NULL or points to `len` readable bytes.
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_load_unverified(
    m: *mut RoaguardMonitor,
    bytes: *const u8,
    len: usize,
    check_fingerprint: i32,
    fingerprint: u64,
) -> i32 {
    load_with(m, bytes, len, |input| {
        if check_fingerprint != 0 {
            Monitor::load_for_model_unverified(input, fingerprint)
        } else {
            Monitor::load_unverified(input)
        }
    })
}

/// As [`roaguard_monitor_load_unverified`] with the fingerprint checked, and the file must be the one
/// `roaguard verify` proved: its certificate digest must be `digest` (as `verify` prints
/// it), else `ROAGUARD_E_DIGEST_MISMATCH`.
///
/// # Safety
/// As [`roaguard_monitor_load_unverified`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_load_pinned(
    m: *mut RoaguardMonitor,
    bytes: *const u8,
    len: usize,
    fingerprint: u64,
    digest: u64,
) -> i32 {
    load_with(m, bytes, len, |input| {
        Monitor::load_pinned(input, fingerprint, digest)
    })
}

/// The checks and the storage write both load functions share.
///
/// # Safety
/// As [`roaguard_monitor_load_unverified`].
unsafe fn load_with(
    m: *mut RoaguardMonitor,
    bytes: *const u8,
    len: usize,
    load: impl FnOnce(&[u8]) -> Result<Monitor, LoadError>,
) -> i32 {
    if m.is_null() || bytes.is_null() {
        return ROAGUARD_E_NULL;
    }
    if !aligned(m) {
        return ROAGUARD_E_MISALIGNED;
    }
    let input = core::slice::from_raw_parts(bytes, len);
    match load(input) {
        Ok(monitor) => {
            let slot = m as *mut MaybeUninit<Slot>;
            // Mark unloaded while writing, then set the magic last.
            core::ptr::write_volatile(m as *mut u64, 0);
            (*slot).write(Slot { magic: 0, monitor });
            core::ptr::write_volatile(m as *mut u64, LOADED_MAGIC);
            ROAGUARD_OK
        }
        Err(e) => error_code(e),
    }
}

/// Marks `m` as not loaded (later checks return `ROAGUARD_INVALID`).
///
/// # Safety
/// As [`roaguard_monitor_load_unverified`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_unload(m: *mut RoaguardMonitor) {
    if !m.is_null() && aligned(m) {
        core::ptr::write_volatile(m as *mut u64, 0);
    }
}

fn to_c(c: roaguard_monitor::Check) -> RoaguardCheck {
    RoaguardCheck {
        verdict: verdict_code(c.verdict),
        v_ratio: c.v_ratio,
        p_ratio: c.p_ratio,
    }
}

const INVALID_CHECK: RoaguardCheck = RoaguardCheck {
    verdict: ROAGUARD_INVALID,
    v_ratio: f64::NAN,
    p_ratio: f64::NAN,
};

/// Checks the physical state `x[0..n]` (model order and units) in double precision and
/// returns the verdict code; when `out` is not NULL the margins are written there too.
///
/// # Safety
/// `m` as [`roaguard_monitor_load_unverified`]; `x` is NULL or points to `n` readable doubles; `out`
/// is NULL or points to a writable [`RoaguardCheck`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_check(
    m: *const RoaguardMonitor,
    x: *const f64,
    n: usize,
    out: *mut RoaguardCheck,
) -> i32 {
    let c = match (loaded(m), x.is_null()) {
        (Some(mon), false) => to_c(mon.check(core::slice::from_raw_parts(x, n))),
        _ => INVALID_CHECK,
    };
    if !out.is_null() {
        out.write(c);
    }
    c.verdict
}

/// As [`roaguard_monitor_check`], evaluated in single precision from a `float` state.
///
/// # Safety
/// As [`roaguard_monitor_check`], with `x` pointing to `n` floats.
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_check_f32(
    m: *const RoaguardMonitor,
    x: *const f32,
    n: usize,
    out: *mut RoaguardCheck,
) -> i32 {
    let c = match (loaded(m), x.is_null()) {
        (Some(mon), false) => to_c(mon.check_f32(core::slice::from_raw_parts(x, n))),
        _ => INVALID_CHECK,
    };
    if !out.is_null() {
        out.write(c);
    }
    c.verdict
}

/// State dimension of the loaded certificate; 0 when `m` is not loaded.
///
/// # Safety
/// As [`roaguard_monitor_check`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_dim(m: *const RoaguardMonitor) -> usize {
    loaded(m).map_or(0, |mon| mon.dim())
}

/// Certified level gamma of V; NaN when `m` is not loaded.
///
/// # Safety
/// As [`roaguard_monitor_check`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_gamma(m: *const RoaguardMonitor) -> f64 {
    loaded(m).map_or(f64::NAN, |mon| mon.gamma())
}

/// Certified level beta of `x'Nx`; NaN when `m` is not loaded.
///
/// # Safety
/// As [`roaguard_monitor_check`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_beta(m: *const RoaguardMonitor) -> f64 {
    loaded(m).map_or(f64::NAN, |mon| mon.beta())
}

/// Model fingerprint of the loaded certificate; 0 when `m` is not loaded.
///
/// # Safety
/// As [`roaguard_monitor_check`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_fingerprint(m: *const RoaguardMonitor) -> u64 {
    loaded(m).map_or(0, |mon| mon.fingerprint())
}

/// What the loaded certificate is about: 0 a polynomial model, 1 the model's exact
/// equations (inside the validity box); -1 when `m` is not loaded.
///
/// # Safety
/// As [`roaguard_monitor_check`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_model_kind(m: *const RoaguardMonitor) -> i32 {
    loaded(m).map_or(-1, |mon| mon.model_kind() as i32)
}

/// 1 when the loaded certificate's set provably reaches outside its validity box
/// ([`Monitor::leaves_box`]: the claim there is about the polynomial model only), 0 when it
/// is not shown to; -1 when `m` is not loaded.
///
/// # Safety
/// As [`roaguard_monitor_check`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_monitor_leaves_box(m: *const RoaguardMonitor) -> i32 {
    loaded(m).map_or(-1, |mon| i32::from(mon.leaves_box()))
}

/// [`STORAGE_BYTES`], so C code can check its header against the library.
#[no_mangle]
pub extern "C" fn roaguard_monitor_storage_bytes() -> usize {
    STORAGE_BYTES
}

/// [`GUARD_STORAGE_BYTES`].
#[no_mangle]
pub extern "C" fn roaguard_guard_storage_bytes() -> usize {
    GUARD_STORAGE_BYTES
}

/// A static, NUL-terminated message for a load error code (or "ok" for 0).
#[no_mangle]
pub extern "C" fn roaguard_error_message(code: i32) -> *const u8 {
    let msg: &'static [u8] = match code {
        ROAGUARD_OK => b"ok\0",
        ROAGUARD_E_NULL => b"NULL pointer argument\0",
        ROAGUARD_E_TRUNCATED => b"certificate truncated\0",
        ROAGUARD_E_BAD_MAGIC => b"not a roaguard certificate (bad magic)\0",
        ROAGUARD_E_UNSUPPORTED_VERSION => b"unsupported certificate format version\0",
        ROAGUARD_E_LENGTH_MISMATCH => b"certificate length field mismatch\0",
        ROAGUARD_E_CRC_MISMATCH => b"certificate CRC mismatch (corrupted)\0",
        ROAGUARD_E_MALFORMED => b"certificate payload malformed\0",
        ROAGUARD_E_DIMENSION_MISMATCH => b"certificate dimensions inconsistent\0",
        ROAGUARD_E_NON_FINITE => b"certificate contains a non-finite number\0",
        ROAGUARD_E_INVALID_LEVEL => b"certificate level or validity box invalid\0",
        ROAGUARD_E_NOT_CERTIFIED => b"certificate margins do not pass the post-solve check\0",
        ROAGUARD_E_MODEL_MISMATCH => {
            b"certificate is not bound to this model (fingerprint mismatch)\0"
        }
        ROAGUARD_E_DIGEST_MISMATCH => b"certificate is not the verified file (digest mismatch)\0",
        ROAGUARD_E_NON_CANONICAL => {
            b"certificate payload is not canonical (trailing bytes or an overlong varint)\0"
        }
        ROAGUARD_E_NO_VALIDITY_BOX => b"certificate has no validity box\0",
        ROAGUARD_E_TOO_MANY_MONOMIALS => b"certificate V exceeds the monitor's monomial capacity\0",
        ROAGUARD_E_ERROR_BOUND_OVERFLOW => b"rounding-error bound overflows\0",
        ROAGUARD_E_MISALIGNED => b"storage is not 8-byte aligned\0",
        ROAGUARD_E_SINGULAR_TRANSFORM => b"certificate transform is singular\0",
        _ => b"unknown error code\0",
    };
    msg.as_ptr()
}

/// A static, NUL-terminated name for a verdict code.
#[no_mangle]
pub extern "C" fn roaguard_verdict_name(verdict: i32) -> *const u8 {
    let name: &'static [u8] = match verdict {
        ROAGUARD_INSIDE => b"inside\0",
        ROAGUARD_OUTSIDE => b"outside\0",
        ROAGUARD_OUT_OF_VALIDITY => b"out-of-validity\0",
        _ => b"invalid\0",
    };
    name.as_ptr()
}

/// Initialises a guard in `g`: alarm after `raise_after` consecutive frames not inside,
/// cleared after `clear_after` consecutive inside frames (0 acts as 1); any invalid frame
/// latches until [`roaguard_guard_reset`].
///
/// # Safety
/// `g` is NULL or points to writable, 8-byte aligned [`RoaguardGuard`] storage.
#[no_mangle]
pub unsafe extern "C" fn roaguard_guard_init(
    g: *mut RoaguardGuard,
    raise_after: u16,
    clear_after: u16,
) -> i32 {
    if g.is_null() {
        return ROAGUARD_E_NULL;
    }
    if !aligned(g) {
        return ROAGUARD_E_MISALIGNED;
    }
    (g as *mut MaybeUninit<GuardSlot>).as_mut().map(|s| {
        s.write(GuardSlot {
            magic: GUARD_MAGIC,
            guard: Guard::new(raise_after, clear_after),
        })
    });
    ROAGUARD_OK
}

/// Feeds one frame's verdict code to the guard and returns its state code. An unknown
/// verdict code counts as invalid; an uninitialised (zeroed) guard returns
/// `ROAGUARD_GUARD_LATCHED`.
///
/// # Safety
/// As [`roaguard_guard_init`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_guard_update(g: *mut RoaguardGuard, verdict: i32) -> i32 {
    match guard_slot(g) {
        Some(s) => guard_code(s.guard.update(verdict_from_code(verdict))),
        None => ROAGUARD_GUARD_LATCHED,
    }
}

/// Clears the guard's latch and counters.
///
/// # Safety
/// As [`roaguard_guard_init`].
#[no_mangle]
pub unsafe extern "C" fn roaguard_guard_reset(g: *mut RoaguardGuard) {
    if let Some(s) = guard_slot(g) {
        s.guard.reset();
    }
}

/// # Safety
/// As [`roaguard_guard_init`].
unsafe fn guard_slot<'a>(g: *mut RoaguardGuard) -> Option<&'a mut GuardSlot> {
    if g.is_null() || !aligned(g) {
        return None;
    }
    let slot = g as *mut GuardSlot;
    if core::ptr::read_volatile(core::ptr::addr_of!((*slot).magic)) != GUARD_MAGIC {
        return None;
    }
    slot.as_mut()
}
