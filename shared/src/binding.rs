//! What binds a certificate to the model it was computed for.
//!
//! The *model fingerprint* is the first 8 bytes (read little-endian) of the SHA-256 of the
//! byte string below. It covers every field of a certificate that is a copy of the model
//! (name, kind, state names, units, trim, validity box) and the model's vector field through its
//! *field digest*. The certifier computes it from the model (`PolyModel::fingerprint`), the
//! monitor from the certificate's own fields ([`crate::Certificate::model_fingerprint`]),
//! so a certificate whose trim, box, names or units differ from the model's does not load
//! for that model's fingerprint, whatever its CRC.
//!
//! Preimage (integers little-endian, strings as a `u32` byte length and their UTF-8 bytes):
//!
//! | bytes | field |
//! |---|---|
//! | 16 | ASCII `roaguard-model-3` |
//! | 1 | model kind (0 polynomial, 1 exact equations) |
//! | 8 | field digest, `u64` |
//! | 4 + len | model name |
//! | 4 | state count `n`, `u32` |
//! | per state | name, unit, trim (`f64` IEEE 754 bits) |
//! | 4 | box entry count, `u32` (0: no box, else `n`) |
//! | per box entry | `lo`, `hi` (`f64`) |

use sha2::{Digest, Sha256};

/// The first 16 bytes of the fingerprint's preimage.
pub const FINGERPRINT_TAG: &[u8; 16] = b"roaguard-model-3";

/// One state as the fingerprint sees it.
#[derive(Clone, Copy, Debug)]
pub struct BoundState<'a> {
    /// State name.
    pub name: &'a str,
    /// Unit.
    pub unit: &'a str,
    /// Trim, physical units.
    pub trim: f64,
}

/// Streams the fingerprint's preimage into SHA-256.
struct Preimage(Sha256);

impl Preimage {
    fn bytes(&mut self, b: &[u8]) {
        self.0.update(b);
    }
    fn len(&mut self, len: usize) {
        // Lengths above u32::MAX cannot occur in a certificate; saturate rather than wrap.
        self.bytes(&u32::try_from(len).unwrap_or(u32::MAX).to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.bytes(s.as_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_bits().to_le_bytes());
    }
}

/// The model fingerprint of the module docs. `validity` yields nothing when there is no box.
pub fn model_fingerprint<'a>(
    model_name: &str,
    kind: crate::ModelKind,
    field_digest: u64,
    states: impl ExactSizeIterator<Item = BoundState<'a>>,
    validity: impl ExactSizeIterator<Item = (f64, f64)>,
) -> u64 {
    let mut p = Preimage(Sha256::new());
    p.bytes(FINGERPRINT_TAG);
    p.bytes(&[kind as u8]);
    p.bytes(&field_digest.to_le_bytes());
    p.str(model_name);
    p.len(states.len());
    for s in states {
        p.str(s.name);
        p.str(s.unit);
        p.f64(s.trim);
    }
    p.len(validity.len());
    for (lo, hi) in validity {
        p.f64(lo);
        p.f64(hi);
    }
    digest_u64(p.0)
}

/// The first 8 bytes of a finished SHA-256, little-endian.
pub fn digest_u64(sha: Sha256) -> u64 {
    let out = sha.finalize();
    let mut first = [0u8; 8];
    for (d, s) in first.iter_mut().zip(out.iter()) {
        *d = *s;
    }
    u64::from_le_bytes(first)
}

/// The first 8 bytes (little-endian) of the SHA-256 of `bytes`.
pub fn sha256_u64(bytes: &[u8]) -> u64 {
    let mut sha = Sha256::new();
    sha.update(bytes);
    digest_u64(sha)
}

/// The first 16 bytes of the field digest's preimage.
pub const FIELD_TAG: &[u8; 16] = b"roaguard-field-2";

/// Builds a *field digest*: the first 8 bytes (little-endian) of the SHA-256 of
/// `roaguard-field-2`, the state count `n` (`u32`), then per component of the field its
/// term count (`u32`) and per term the `n` exponents (one byte each) and the coefficient
/// (`f64` bits), in the order the terms are fed (the certifier feeds graded-lex order).
/// Readers of a certificate treat the digest as opaque; only a holder of the model can
/// recompute it.
pub struct FieldDigest {
    sha: Sha256,
    n: usize,
}

impl FieldDigest {
    /// A digest of a field in `n` states.
    pub fn new(n: usize) -> FieldDigest {
        let mut p = Preimage(Sha256::new());
        p.bytes(FIELD_TAG);
        p.len(n);
        FieldDigest { sha: p.0, n }
    }

    /// Starts the next component, with `terms` terms.
    pub fn component(&mut self, terms: usize) {
        self.sha
            .update(u32::try_from(terms).unwrap_or(u32::MAX).to_le_bytes());
    }

    /// One term: its exponents (`n` of them, each at most 255) and coefficient.
    pub fn term(&mut self, exponents: impl Iterator<Item = u8>, coeff: f64) {
        let mut buf = [0u8; crate::MAX_STATES];
        for (d, e) in buf.iter_mut().zip(exponents) {
            *d = e;
        }
        self.sha.update(buf.get(..self.n).unwrap_or(&buf));
        self.sha.update(coeff.to_bits().to_le_bytes());
    }

    /// After the field's components: the model's side constraints (the polynomials `g`
    /// with `g >= 0` required on the certified set), `count` of them, each then fed as a
    /// component (`component` and `term`). Nothing is fed for a model without any, so its
    /// digest is the field's alone.
    pub fn side_constraints(&mut self, count: usize) {
        if count > 0 {
            self.sha.update(SIDE_TAG);
            self.sha
                .update(u32::try_from(count).unwrap_or(u32::MAX).to_le_bytes());
        }
    }

    /// The digest.
    pub fn finish(self) -> u64 {
        digest_u64(self.sha)
    }
}

/// The bytes that start the side constraints in a field digest's preimage.
pub const SIDE_TAG: &[u8; 4] = b"side";
