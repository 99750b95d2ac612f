//! roaguard-shared: the certificate contract between the certifier (workstation) and the
//! monitor (flight software). `no_std`, no allocation.
//!
//! A certificate file is `magic | version | length | postcard(Certificate) | CRC-32`; the
//! byte-by-byte layout is in `shared/FORMAT.md`. [`encode`] writes one into a caller's
//! buffer, [`decode`] reads one into fixed-capacity structures and [`Certificate::validate`]
//! checks every number and dimension.
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

pub mod binding;
pub mod monomials;
pub mod set;

pub use monomials::{graded_lex_count, next_graded_lex};

use heapless::{String, Vec};
use serde::{Deserialize, Serialize};

/// Largest state dimension a certificate may have (a power of two: the monitor masks
/// state indices with it).
pub const MAX_STATES: usize = 16;
/// Largest number of terms of V.
pub const MAX_TERMS: usize = 512;
/// Largest number of entries of an `n x n` matrix.
pub const MAX_MATRIX: usize = MAX_STATES * MAX_STATES;
/// File magic, the first four bytes of every certificate file.
pub const MAGIC: [u8; 4] = *b"ROAG";
/// Format version written by this build; readers reject any other. Versions 1 (whose
/// fingerprint did not cover the certificate's own trim and box) and 2 (which did not say
/// whether it is about a polynomial model or the exact equations, and held 8 states) are
/// no longer read: `roaguard upgrade` converts such a file after checking it against its
/// model.
pub const FORMAT_VERSION: u16 = 3;
/// Bytes before the payload: magic (4), version (2), payload length (4).
pub const HEADER_LEN: usize = 10;
/// Bytes after the payload: CRC-32.
pub const TRAILER_LEN: usize = 4;

/// What the post-solve check measured for one SOS constraint of the certificate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConstraintMargin {
    /// Smallest eigenvalue of the Gram matrix.
    pub min_eig: f64,
    /// Largest absolute coefficient residual `|p - z'Qz|`.
    pub max_residual: f64,
    /// Size of the Gram basis.
    pub basis_size: u32,
}

impl ConstraintMargin {
    /// Löfberg's rule: the constraint is certified when `min_eig > basis_size * max_residual`.
    pub fn passes(&self) -> bool {
        self.min_eig.is_finite()
            && self.max_residual.is_finite()
            && self.min_eig > 0.0
            && self.min_eig > self.basis_size as f64 * self.max_residual
    }
}

/// What a certificate's claims are about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum ModelKind {
    /// A polynomial model (a fit, or equations that are polynomial): the claims hold for
    /// that polynomial field.
    #[default]
    Polynomial = 0,
    /// The model's own non-polynomial equations: the claims hold for them, through a
    /// rigorous bound on the remainder of their Taylor expansion, and only inside the
    /// validity box the file records.
    ExactEquations = 1,
}

impl ModelKind {
    /// `polynomial model` or `exact equations`.
    pub const fn describe(self) -> &'static str {
        match self {
            ModelKind::Polynomial => "polynomial model",
            ModelKind::ExactEquations => "exact equations (inside the validity box)",
        }
    }
}

/// A region-of-attraction certificate.
///
/// **Coordinates.** `x` is the physical state (model order and units), `z = T (x - trim)`
/// the certificate's scaled coordinates. `V` is a polynomial in `z`; the shape function is
/// `p = (x - trim)' N (x - trim)`; `T' T = N / s` for a scale `s > 0` the certifier chose for
/// conditioning, so `p = s z'z`. Certified claims:
/// `{V <= gamma}` lies in the region of attraction, and `{p <= beta}` lies in `{V <= gamma}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Certificate {
    /// Model name.
    pub model_name: String<32>,
    /// Digest of the model's vector field (see [`binding`]); with the name, states, units,
    /// trim and box below it makes the model fingerprint
    /// ([`Certificate::model_fingerprint`]).
    pub field_digest: u64,
    /// State names in order.
    pub state_names: Vec<String<16>, MAX_STATES>,
    /// State units in order.
    pub state_units: Vec<String<8>, MAX_STATES>,
    /// Trim point, physical units.
    pub trim: Vec<f64, MAX_STATES>,
    /// `T`, row-major `n x n`: `z = T (x - trim)`.
    pub transform: Vec<f64, MAX_MATRIX>,
    /// Smallest total degree of the monomials of V.
    pub v_degree_lo: u8,
    /// Largest total degree of the monomials of V.
    pub v_degree_hi: u8,
    /// Coefficients of V for *every* monomial in `n` variables with degree in
    /// `v_degree_lo..=v_degree_hi`, in graded-lex order (see [`monomials`]).
    pub v_coeffs: Vec<f64, MAX_TERMS>,
    /// Certified level of V.
    pub gamma: f64,
    /// Shape matrix `N`, row-major `n x n`, shifted model coordinates.
    pub shape: Vec<f64, MAX_MATRIX>,
    /// Certified level of `p`.
    pub beta: f64,
    /// Validity box lower ends, physical units (empty: the model gives none).
    pub validity_lo: Vec<f64, MAX_STATES>,
    /// Validity box upper ends, physical units.
    pub validity_hi: Vec<f64, MAX_STATES>,
    /// Post-solve check of `V - l1` SOS.
    pub margin_positivity: ConstraintMargin,
    /// Post-solve check of the gamma containment `{V <= gamma} in {Vdot < 0}`.
    pub margin_gamma: ConstraintMargin,
    /// Post-solve check of the beta containment `{p <= beta} in {V <= gamma}`.
    pub margin_beta: ConstraintMargin,
    /// Version of the certifier that wrote the file.
    pub certifier_version: String<16>,
    /// Whether the claims are about a polynomial model or the model's exact equations
    /// (bound to the model by the fingerprint).
    pub model_kind: ModelKind,
}

/// Why a certificate could not be encoded, decoded or accepted. Every failure is distinct.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CertError {
    /// Fewer bytes than a header and trailer.
    Truncated,
    /// The first four bytes are not `ROAG`.
    BadMagic,
    /// A format version this build does not read.
    UnsupportedVersion,
    /// The length field disagrees with the number of bytes.
    LengthMismatch,
    /// The CRC-32 does not match: the file is corrupted.
    CrcMismatch,
    /// The payload is not a valid postcard encoding of a certificate (or exceeds a capacity).
    Malformed,
    /// The output buffer is too small.
    BufferTooSmall,
    /// Dimensions disagree (names, trim, transform, shape, box, V's term count), or a
    /// certificate about exact equations has no box.
    DimensionMismatch,
    /// A number is NaN or infinite.
    NonFinite,
    /// gamma or beta is not a positive normal number, or the box is inverted.
    InvalidLevel,
    /// The recorded post-solve margins do not pass (a file that was never certified).
    NotCertified,
    /// The model fingerprint recomputed from the certificate differs from the one the
    /// caller expected: the file is for another model, or a field copied from the model
    /// (trim, validity box, names, units) was changed.
    ModelMismatch,
    /// The file's certificate digest differs from the pinned one: it is not the file that
    /// `roaguard verify` proved.
    DigestMismatch,
    /// The payload decodes but is not in its one canonical form (bytes after the
    /// certificate, or a varint longer than it needs to be), so the same claims could have
    /// several digests.
    NonCanonical,
}

impl CertError {
    /// A short human-readable message.
    pub const fn message(self) -> &'static str {
        match self {
            CertError::Truncated => "certificate truncated",
            CertError::BadMagic => "not a roaguard certificate (bad magic)",
            CertError::UnsupportedVersion => "unsupported certificate format version",
            CertError::LengthMismatch => "certificate length field mismatch",
            CertError::CrcMismatch => "certificate CRC mismatch (corrupted)",
            CertError::Malformed => "certificate payload malformed",
            CertError::BufferTooSmall => "output buffer too small",
            CertError::DimensionMismatch => "certificate dimensions inconsistent",
            CertError::NonFinite => "certificate contains a non-finite number",
            CertError::InvalidLevel => "certificate level or validity box invalid",
            CertError::NotCertified => "certificate margins do not pass the post-solve check",
            CertError::ModelMismatch => {
                "certificate is not bound to this model (fingerprint mismatch)"
            }
            CertError::DigestMismatch => "certificate is not the verified file (digest mismatch)",
            CertError::NonCanonical => {
                "certificate payload is not canonical (trailing bytes or an overlong varint)"
            }
        }
    }
}

impl core::fmt::Display for CertError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.message())
    }
}

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32 (IEEE 802.3 / ISO-HDLC polynomial, as zlib) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// The *certificate digest* of a file: the first 8 bytes (little-endian) of the SHA-256 of
/// all its bytes. `roaguard verify` prints it for a file it proved; flight software that
/// pins it ([`check_digest`]) loads only that file.
pub fn certificate_digest(bytes: &[u8]) -> u64 {
    binding::sha256_u64(bytes)
}

/// Checks the file's [`certificate_digest`] against the pinned one.
pub fn check_digest(bytes: &[u8], pinned: u64) -> Result<(), CertError> {
    if certificate_digest(bytes) == pinned {
        Ok(())
    } else {
        Err(CertError::DigestMismatch)
    }
}

/// Encodes `cert` into `out`; returns the number of bytes written.
pub fn encode(cert: &Certificate, out: &mut [u8]) -> Result<usize, CertError> {
    if out.len() < HEADER_LEN + TRAILER_LEN {
        return Err(CertError::BufferTooSmall);
    }
    let (header, rest) = out.split_at_mut(HEADER_LEN);
    let payload_cap = rest.len().saturating_sub(TRAILER_LEN);
    let payload_len = {
        let (payload_area, _) = rest.split_at_mut(payload_cap);
        postcard::to_slice(cert, payload_area)
            .map_err(|_| CertError::BufferTooSmall)?
            .len()
    };
    let version = FORMAT_VERSION.to_le_bytes();
    let length = (payload_len as u32).to_le_bytes();
    let fields = MAGIC.iter().chain(version.iter()).chain(length.iter());
    for (dst, src) in header.iter_mut().zip(fields) {
        *dst = *src;
    }
    let total = HEADER_LEN + payload_len;
    let crc = crc32(out.get(..total).ok_or(CertError::BufferTooSmall)?);
    out.get_mut(total..total + TRAILER_LEN)
        .ok_or(CertError::BufferTooSmall)?
        .copy_from_slice(&crc.to_le_bytes());
    Ok(total + TRAILER_LEN)
}

fn read_u16(b: &[u8], at: usize) -> Option<u16> {
    let s = b.get(at..at + 2)?;
    Some(u16::from_le_bytes([*s.first()?, *s.get(1)?]))
}

fn read_u32(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at + 4)?;
    let mut a = [0u8; 4];
    a.copy_from_slice(s);
    Some(u32::from_le_bytes(a))
}

/// Decodes and validates a certificate from `bytes` (magic, version, length, CRC, payload,
/// then [`Certificate::validate`]).
pub fn decode(bytes: &[u8]) -> Result<Certificate, CertError> {
    let mut c = Certificate::empty();
    decode_into(bytes, &mut c)?;
    Ok(c)
}

/// As [`decode`], writing into `out` (no certificate-sized temporaries on the stack: the
/// fields are deserialised in place). On error `out` holds an unspecified, possibly partly
/// written certificate that must not be used.
pub fn decode_into(bytes: &[u8], out: &mut Certificate) -> Result<(), CertError> {
    let payload = framed_payload(bytes)?;
    let mut de = postcard::Deserializer::from_bytes(payload);
    Certificate::deserialize_in_place(&mut de, out).map_err(|_| CertError::Malformed)?;
    // Canonical payloads only: no bytes after the certificate, and every varint in its
    // shortest form (the payload is what this certificate encodes to), so that one claim
    // has one file and one digest.
    let rest = de.finalize().map_err(|_| CertError::Malformed)?;
    if !rest.is_empty() {
        return Err(CertError::NonCanonical);
    }
    postcard::serialize_with_flavor(&*out, SameBytes { expected: payload })
        .map_err(|_| CertError::NonCanonical)?;
    out.validate()
}

/// A postcard output that writes nothing and fails at the first byte that differs from
/// `expected`, or at the end if `expected` is longer: re-encoding a decoded value through it
/// checks that its encoding was canonical, without a buffer.
struct SameBytes<'a> {
    expected: &'a [u8],
}

impl postcard::ser_flavors::Flavor for SameBytes<'_> {
    type Output = ();

    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        match self.expected.split_first() {
            Some((first, rest)) if *first == data => {
                self.expected = rest;
                Ok(())
            }
            _ => Err(postcard::Error::SerializeBufferFull),
        }
    }

    fn finalize(self) -> postcard::Result<()> {
        if self.expected.is_empty() {
            Ok(())
        } else {
            Err(postcard::Error::SerializeBufferFull)
        }
    }
}

/// Checks magic, version, length and CRC; returns the payload.
fn framed_payload(bytes: &[u8]) -> Result<&[u8], CertError> {
    if bytes.len() < HEADER_LEN + TRAILER_LEN {
        return Err(CertError::Truncated);
    }
    if bytes.get(0..4) != Some(&MAGIC[..]) {
        return Err(CertError::BadMagic);
    }
    if read_u16(bytes, 4) != Some(FORMAT_VERSION) {
        return Err(CertError::UnsupportedVersion);
    }
    let len = read_u32(bytes, 6).ok_or(CertError::Truncated)? as usize;
    if len.checked_add(HEADER_LEN + TRAILER_LEN) != Some(bytes.len()) {
        return Err(
            if bytes.len() < len.saturating_add(HEADER_LEN + TRAILER_LEN) {
                CertError::Truncated
            } else {
                CertError::LengthMismatch
            },
        );
    }
    let body_end = HEADER_LEN + len;
    let stored = read_u32(bytes, body_end).ok_or(CertError::Truncated)?;
    if crc32(bytes.get(..body_end).ok_or(CertError::Truncated)?) != stored {
        return Err(CertError::CrcMismatch);
    }
    bytes.get(HEADER_LEN..body_end).ok_or(CertError::Truncated)
}

impl Certificate {
    /// An empty certificate (no states; does not validate), to decode into.
    pub const fn empty() -> Certificate {
        const NO_MARGIN: ConstraintMargin = ConstraintMargin {
            min_eig: 0.0,
            max_residual: 0.0,
            basis_size: 0,
        };
        Certificate {
            model_name: String::new(),
            field_digest: 0,
            state_names: Vec::new(),
            state_units: Vec::new(),
            trim: Vec::new(),
            transform: Vec::new(),
            v_degree_lo: 0,
            v_degree_hi: 0,
            v_coeffs: Vec::new(),
            gamma: 0.0,
            shape: Vec::new(),
            beta: 0.0,
            validity_lo: Vec::new(),
            validity_hi: Vec::new(),
            margin_positivity: NO_MARGIN,
            margin_gamma: NO_MARGIN,
            margin_beta: NO_MARGIN,
            certifier_version: String::new(),
            model_kind: ModelKind::Polynomial,
        }
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.trim.len()
    }

    /// Checks dimensions, finiteness, levels and the recorded margins.
    pub fn validate(&self) -> Result<(), CertError> {
        let n = self.dim();
        if n == 0
            || self.state_names.len() != n
            || self.state_units.len() != n
            || self.transform.len() != n * n
            || self.shape.len() != n * n
            || self.v_degree_lo > self.v_degree_hi
            || self.v_degree_hi > 16
        {
            return Err(CertError::DimensionMismatch);
        }
        let expected = graded_lex_count(n, self.v_degree_lo as u32, self.v_degree_hi as u32);
        if expected != Some(self.v_coeffs.len()) {
            return Err(CertError::DimensionMismatch);
        }
        if !(self.validity_lo.is_empty() && self.validity_hi.is_empty())
            && (self.validity_lo.len() != n || self.validity_hi.len() != n)
        {
            return Err(CertError::DimensionMismatch);
        }
        // Claims about exact equations hold only inside the box.
        if self.model_kind == ModelKind::ExactEquations && self.validity_lo.len() != n {
            return Err(CertError::DimensionMismatch);
        }
        let all_finite = self
            .trim
            .iter()
            .chain(self.transform.iter())
            .chain(self.v_coeffs.iter())
            .chain(self.shape.iter())
            .chain(self.validity_lo.iter())
            .chain(self.validity_hi.iter())
            .all(|v| v.is_finite())
            && self.gamma.is_finite()
            && self.beta.is_finite();
        if !all_finite {
            return Err(CertError::NonFinite);
        }
        // Normal numbers only: a subnormal level has no finite reciprocal worth using (the
        // monitor's ratios divide by it).
        if !(self.gamma >= f64::MIN_POSITIVE && self.beta >= f64::MIN_POSITIVE) {
            return Err(CertError::InvalidLevel);
        }
        if self
            .validity_lo
            .iter()
            .zip(self.validity_hi.iter())
            .any(|(lo, hi)| lo.partial_cmp(hi) != Some(core::cmp::Ordering::Less))
        {
            return Err(CertError::InvalidLevel);
        }
        if !(self.margin_positivity.passes()
            && self.margin_gamma.passes()
            && self.margin_beta.passes())
        {
            return Err(CertError::NotCertified);
        }
        Ok(())
    }

    /// FNV-1a digest of what V is: the dimension, the degree range and the bits of every
    /// coefficient. Code generated for a certificate's V carries it, so the monitor can
    /// refuse generated code for another V.
    pub fn v_digest(&self) -> u64 {
        let mut h = Fnv1a::new();
        h.write(&(self.dim() as u64).to_le_bytes());
        h.write(&[self.v_degree_lo, self.v_degree_hi]);
        for c in self.v_coeffs.iter() {
            h.write(&c.to_bits().to_le_bytes());
        }
        h.finish()
    }

    /// The model fingerprint computed from this certificate's own fields (model name, kind,
    /// state names, units, trim, validity box and field digest; see [`binding`]). It equals the
    /// model's (`roaguard models` prints it) exactly when every one of those fields is the
    /// model's.
    pub fn model_fingerprint(&self) -> u64 {
        let states = self
            .state_names
            .iter()
            .zip(self.state_units.iter())
            .zip(self.trim.iter())
            .map(|((name, unit), trim)| binding::BoundState {
                name: name.as_str(),
                unit: unit.as_str(),
                trim: *trim,
            });
        let validity = self
            .validity_lo
            .iter()
            .zip(self.validity_hi.iter())
            .map(|(lo, hi)| (*lo, *hi));
        binding::model_fingerprint(
            &self.model_name,
            self.model_kind,
            self.field_digest,
            states,
            validity,
        )
    }

    /// Checks the certificate against the fingerprint of the model the caller flies: the
    /// fingerprint is recomputed from the certificate's own fields, so it fails when any
    /// field copied from the model (trim, box, names, units, vector field) is not the
    /// model's.
    pub fn check_model(&self, fingerprint: u64) -> Result<(), CertError> {
        if self.model_fingerprint() == fingerprint {
            Ok(())
        } else {
            Err(CertError::ModelMismatch)
        }
    }
}

/// 64-bit FNV-1a hash, for model fingerprints.
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv1a {
    /// A hasher at the FNV offset basis.
    pub const fn new() -> Fnv1a {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
    /// Feeds bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= *b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The hash.
    pub fn finish(&self) -> u64 {
        self.0
    }
}
