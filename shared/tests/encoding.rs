//! Certificate encoding: round trip, corruption, truncation, versions, invalid content.

use roaguard_shared::*;

fn sample() -> Certificate {
    let n = 2;
    let coeffs: Vec<f64> = (0..graded_lex_count(n, 2, 4).unwrap())
        .map(|k| 0.1 + k as f64 * 0.01)
        .collect();
    let margin = ConstraintMargin {
        min_eig: 1e-6,
        max_residual: 1e-16,
        basis_size: 5,
    };
    Certificate {
        model_name: heapless::String::try_from("test-model").unwrap(),
        field_digest: 0x1234_5678_9abc_def0,
        state_names: heapless::Vec::from_slice(&[
            heapless::String::try_from("alpha").unwrap(),
            heapless::String::try_from("q").unwrap(),
        ])
        .unwrap(),
        state_units: heapless::Vec::from_slice(&[
            heapless::String::try_from("rad").unwrap(),
            heapless::String::try_from("rad/s").unwrap(),
        ])
        .unwrap(),
        trim: heapless::Vec::from_slice(&[0.05, 0.0]).unwrap(),
        transform: heapless::Vec::from_slice(&[2.0, 0.0, 0.0, 1.5]).unwrap(),
        v_degree_lo: 2,
        v_degree_hi: 4,
        v_coeffs: heapless::Vec::from_slice(&coeffs).unwrap(),
        gamma: 1.0,
        shape: heapless::Vec::from_slice(&[4.0, 0.0, 0.0, 2.25]).unwrap(),
        beta: 1.5,
        validity_lo: heapless::Vec::from_slice(&[-0.1, -1.0]).unwrap(),
        validity_hi: heapless::Vec::from_slice(&[0.9, 1.0]).unwrap(),
        margin_positivity: margin,
        margin_gamma: margin,
        margin_beta: margin,
        certifier_version: heapless::String::try_from("test").unwrap(),
        model_kind: ModelKind::Polynomial,
    }
}

fn encoded(c: &Certificate) -> Vec<u8> {
    let mut buf = vec![0u8; 8192];
    let n = encode(c, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

#[test]
fn round_trips() {
    let c = sample();
    let bytes = encoded(&c);
    assert_eq!(&bytes[0..4], b"ROAG");
    assert_eq!(decode(&bytes).unwrap(), c);
    // 12 coefficients, 8 bytes each, plus a fixed part.
    assert!(bytes.len() < 12 * 8 + 260, "{} bytes", bytes.len());
}

#[test]
fn every_single_bit_flip_is_rejected() {
    let bytes = encoded(&sample());
    for i in 0..bytes.len() {
        for bit in 0..8 {
            let mut b = bytes.clone();
            b[i] ^= 1 << bit;
            assert!(
                decode(&b).is_err(),
                "flip of bit {bit} of byte {i} was accepted"
            );
        }
    }
}

#[test]
fn truncation_and_extension_are_rejected() {
    let bytes = encoded(&sample());
    for len in 0..bytes.len() {
        assert!(
            decode(&bytes[..len]).is_err(),
            "truncated to {len} accepted"
        );
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(decode(&longer), Err(CertError::LengthMismatch));
}

#[test]
fn distinct_errors_for_header_problems() {
    let mut bytes = encoded(&sample());
    let mut bad_magic = bytes.clone();
    bad_magic[0] = b'X';
    assert_eq!(decode(&bad_magic), Err(CertError::BadMagic));
    for version in [0u16, 1, 2, 4, 0xffff] {
        bytes[4..6].copy_from_slice(&version.to_le_bytes());
        assert_eq!(decode(&bytes), Err(CertError::UnsupportedVersion));
    }
    let mut small = [0u8; 16];
    assert_eq!(
        encode(&sample(), &mut small),
        Err(CertError::BufferTooSmall)
    );
}

#[test]
fn content_validation_catches_what_a_crc_cannot() {
    let mut c = sample();
    c.v_coeffs[3] = f64::NAN;
    assert_eq!(decode(&encoded(&c)), Err(CertError::NonFinite));
    let mut c = sample();
    c.v_coeffs.pop();
    assert_eq!(decode(&encoded(&c)), Err(CertError::DimensionMismatch));
    let mut c = sample();
    c.gamma = -1.0;
    assert_eq!(decode(&encoded(&c)), Err(CertError::InvalidLevel));
    let mut c = sample();
    c.margin_gamma.min_eig = 1e-20;
    assert_eq!(decode(&encoded(&c)), Err(CertError::NotCertified));
    let c = sample();
    assert_eq!(c.check_model(1), Err(CertError::ModelMismatch));
    assert_eq!(c.check_model(c.model_fingerprint()), Ok(()));
}

/// The fingerprint's preimage as FORMAT.md writes it, hashed by an independent SHA-256
/// (Python's hashlib: the value below was computed from the documented bytes, not by this
/// crate).
#[test]
fn fingerprint_matches_the_documented_preimage() {
    assert_eq!(sample().model_fingerprint(), 0x8042_1ab4_caf6_7c1e);
    let mut exact = sample();
    exact.model_kind = ModelKind::ExactEquations;
    assert_eq!(exact.model_fingerprint(), 0xe283_e2f7_863d_74eb);
}

/// Every field copied from the model changes the fingerprint, so a certificate with any of
/// them changed no longer loads for the model's fingerprint.
#[test]
fn fingerprint_covers_every_copied_field() {
    let base = sample();
    let fp = base.model_fingerprint();
    let mut changed: Vec<(&str, Certificate)> = Vec::new();
    let mut c = base.clone();
    c.trim[0] = 0.433;
    changed.push(("trim", c));
    let mut c = base.clone();
    c.trim[1] = -0.0;
    changed.push(("trim sign of zero", c));
    let mut c = base.clone();
    c.validity_lo[0] *= 10.0;
    changed.push(("box lo", c));
    let mut c = base.clone();
    c.validity_hi[1] *= 10.0;
    changed.push(("box hi", c));
    let mut c = base.clone();
    c.validity_lo.clear();
    c.validity_hi.clear();
    changed.push(("box dropped", c));
    let mut c = base.clone();
    c.state_names[0] = heapless::String::try_from("beta").unwrap();
    changed.push(("name", c));
    let mut c = base.clone();
    c.state_units[1] = heapless::String::try_from("deg/s").unwrap();
    changed.push(("unit", c));
    let mut c = base.clone();
    c.model_name = heapless::String::try_from("test-modeL").unwrap();
    changed.push(("model name", c));
    let mut c = base.clone();
    c.field_digest ^= 1;
    changed.push(("field digest", c));
    let mut c = base.clone();
    c.model_kind = ModelKind::ExactEquations;
    changed.push(("model kind", c));
    // Moving bytes between adjacent strings keeps the concatenation but not the preimage.
    let mut c = base.clone();
    c.state_names[0] = heapless::String::try_from("alpharad").unwrap();
    c.state_units[0] = heapless::String::try_from("").unwrap();
    changed.push(("string boundary", c));
    for (what, c) in changed {
        assert_ne!(c.model_fingerprint(), fp, "{what}");
        assert_eq!(c.check_model(fp), Err(CertError::ModelMismatch), "{what}");
    }
}

#[test]
fn crc_matches_the_standard_check_value() {
    // The CRC-32 (ISO-HDLC) check value of "123456789".
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

/// A frame around `payload` with a correct length field and CRC.
fn framed(payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

#[test]
fn only_canonical_payloads_decode() {
    let c = sample();
    let bytes = encoded(&c);
    let payload = &bytes[HEADER_LEN..bytes.len() - TRAILER_LEN];
    assert_eq!(decode(&framed(payload)).unwrap(), c);
    // Bytes after the certificate, inside the payload: the same claims, another digest.
    let mut trailing = payload.to_vec();
    trailing.extend_from_slice(&[0u8; 120]);
    assert_eq!(decode(&framed(&trailing)), Err(CertError::NonCanonical));
    // Field 2 (the field digest, a u64 varint) in an overlong form: the last group of
    // 7 bits followed by a redundant zero group.
    let name_len = payload[0] as usize;
    let at = 1 + name_len;
    let end = at + payload[at..].iter().position(|b| b & 0x80 == 0).unwrap();
    let mut overlong = payload[..end].to_vec();
    overlong.push(payload[end] | 0x80);
    overlong.push(0x00);
    overlong.extend_from_slice(&payload[end + 1..]);
    // postcard reads the overlong form as the same value ...
    let mut de = postcard::Deserializer::from_bytes(&overlong[at..]);
    let v: u64 = serde::Deserialize::deserialize(&mut de).unwrap();
    assert_eq!(v, c.field_digest);
    // ... and the decoder refuses it.
    assert_eq!(decode(&framed(&overlong)), Err(CertError::NonCanonical));
}

#[test]
fn subnormal_levels_are_refused() {
    for (gamma, beta) in [(1e-310, 1.0), (1.0, 5e-324), (f64::MIN_POSITIVE / 2.0, 1.0)] {
        let mut c = sample();
        c.gamma = gamma;
        c.beta = beta;
        assert_eq!(c.validate(), Err(CertError::InvalidLevel), "{gamma} {beta}");
    }
    let mut c = sample();
    c.gamma = f64::MIN_POSITIVE;
    assert_eq!(c.validate(), Ok(()));
}
