//! Property-based fuzzing of the certificate decoder and the monitor's loader: random
//! bytes, and mutations of real certificates with the CRC recomputed (so the mutation
//! reaches the postcard decoder and the validation instead of stopping at the CRC). Nothing
//! may panic, and whatever loads must check states without panicking and never call a NaN
//! state inside.
//!
//! `PROPTEST_CASES=N cargo test --release -p roaguard-tests --test fuzz_decoder` runs longer.

use proptest::prelude::*;
use roaguard_monitor::{Monitor, Verdict};
use roaguard_shared::{crc32, decode, HEADER_LEN, TRAILER_LEN};

const FIXTURES: [&[u8]; 4] = [
    include_bytes!("../fixtures/gtm-sp-cubic-N1-deg4.cert"),
    include_bytes!("../fixtures/gtm-sp-cubic-N1-deg6.cert"),
    include_bytes!("../fixtures/gtm-long-deg2.cert"),
    include_bytes!("../fixtures/f18-baseline-deg2.cert"),
];

/// Rewrites the length field and the CRC trailer so the bytes pass the framing checks.
fn reframe(mut b: Vec<u8>) -> Vec<u8> {
    if b.len() < HEADER_LEN + TRAILER_LEN {
        return b;
    }
    let body = b.len() - HEADER_LEN - TRAILER_LEN;
    b[6..10].copy_from_slice(&(body as u32).to_le_bytes());
    let end = b.len() - TRAILER_LEN;
    let crc = crc32(&b[..end]);
    b[end..].copy_from_slice(&crc.to_le_bytes());
    b
}

fn exercise(bytes: &[u8]) {
    let _ = decode(bytes);
    if let Ok(m) = Monitor::load_unverified(bytes) {
        let n = m.dim();
        let zeros = vec![0.0; n];
        let _ = m.check(&zeros);
        let _ = m.check_f32(&vec![0.0f32; n]);
        let mut nan = zeros.clone();
        nan[0] = f64::NAN;
        assert_eq!(m.check(&nan).verdict, Verdict::Invalid);
        assert_eq!(m.check(&vec![0.0; n + 1]).verdict, Verdict::Invalid);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        exercise(&bytes);
        exercise(&reframe(bytes));
    }

    #[test]
    fn mutated_certificates_never_panic(
        which in 0usize..4,
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
        cut in any::<usize>(),
        grow in proptest::collection::vec(any::<u8>(), 0..16),
    ) {
        let mut b = FIXTURES[which].to_vec();
        for (pos, val) in &edits {
            // Leave the magic and version alone so the payload gets decoded.
            let i = HEADER_LEN + pos % (b.len() - HEADER_LEN - TRAILER_LEN);
            b[i] = *val;
        }
        exercise(&reframe(b.clone()));
        // Truncated or extended payloads, reframed.
        let keep = HEADER_LEN + cut % (b.len() - HEADER_LEN);
        let mut t = b[..keep].to_vec();
        t.extend_from_slice(&grow);
        t.extend_from_slice(&[0; TRAILER_LEN]);
        exercise(&reframe(t));
    }
}

/// The mutations above reach past the framing: single-bit changes of a real payload with
/// the CRC recomputed are decoded, and some even load (a changed low mantissa bit of a
/// coefficient is a well-formed certificate; only `roaguard verify` can tell that its claim
/// no longer holds, which is why the monitor relies on the CRC against accidental damage).
#[test]
fn reframed_bit_flips_reach_the_decoder() {
    let b = FIXTURES[0].to_vec();
    let (mut loaded, mut malformed, mut rejected) = (0, 0, 0);
    for i in HEADER_LEN..b.len() - TRAILER_LEN {
        for bit in 0..8 {
            let mut t = b.clone();
            t[i] ^= 1 << bit;
            let t = reframe(t);
            exercise(&t);
            match decode(&t) {
                Ok(_) => loaded += 1,
                Err(roaguard_shared::CertError::Malformed) => malformed += 1,
                Err(_) => rejected += 1,
            }
        }
    }
    assert!(
        loaded > 100 && malformed > 10 && rejected > 10,
        "{loaded} {malformed} {rejected}"
    );
}
