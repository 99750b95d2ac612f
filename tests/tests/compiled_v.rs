//! Generated code for V (`roaguard codegen`) against the monitor's own loop: for states
//! over and beyond the validity box, both precisions, the verdicts, V and p must be
//! identical bit for bit, and the monitor must refuse generated code of another
//! certificate.

use roaguard_monitor::{LoadError, Monitor};
use roaguard_shared::Certificate;

roaguard_monitor::include_compiled!(
    sp_quartic,
    sp_sextic,
    long_quadratic,
    long_quartic,
    design_quartic,
    f18_quadratic,
    long_sextic,
    f18_quartic
);

const CASES: &[(&str, &[u8], roaguard_monitor::CompiledV)] = &[
    ("sp_quartic", sp_quartic::CERT, sp_quartic::COMPILED),
    ("sp_sextic", sp_sextic::CERT, sp_sextic::COMPILED),
    (
        "long_quadratic",
        long_quadratic::CERT,
        long_quadratic::COMPILED,
    ),
    ("long_quartic", long_quartic::CERT, long_quartic::COMPILED),
    (
        "design_quartic",
        design_quartic::CERT,
        design_quartic::COMPILED,
    ),
    (
        "f18_quadratic",
        f18_quadratic::CERT,
        f18_quadratic::COMPILED,
    ),
    ("long_sextic", long_sextic::CERT, long_sextic::COMPILED),
    ("f18_quartic", f18_quartic::CERT, f18_quartic::COMPILED),
];

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn compiled_v_is_bit_identical_to_the_monitor() {
    for (name, bytes, compiled) in CASES {
        let plain = Monitor::load_unverified(bytes).unwrap();
        let fast = plain.clone().with_compiled(*compiled).unwrap();
        assert!(fast.is_compiled() && !plain.is_compiled());
        let c: Certificate = roaguard_shared::decode(bytes).unwrap();
        let n = c.dim();
        let mut seed = 3u64;
        for _ in 0..5000 {
            // 20% beyond the box on each side, so every verdict occurs.
            let x: Vec<f64> = (0..n)
                .map(|j| {
                    let (lo, hi) = (c.validity_lo[j], c.validity_hi[j]);
                    lo + (1.4 * lcg(&mut seed) - 0.2) * (hi - lo)
                })
                .collect();
            let (a, b) = (plain.check(&x), fast.check(&x));
            assert_eq!(a.verdict, b.verdict, "{name} f64 at {x:?}");
            assert_eq!(
                a.v_ratio.to_bits(),
                b.v_ratio.to_bits(),
                "{name} f64 V at {x:?}"
            );
            assert_eq!(
                a.p_ratio.to_bits(),
                b.p_ratio.to_bits(),
                "{name} f64 p at {x:?}"
            );
            let x32: Vec<f32> = x.iter().map(|v| *v as f32).collect();
            let (a, b) = (plain.check_f32(&x32), fast.check_f32(&x32));
            assert_eq!(a.verdict, b.verdict, "{name} f32 at {x:?}");
            assert_eq!(
                a.v_ratio.to_bits(),
                b.v_ratio.to_bits(),
                "{name} f32 V at {x:?}"
            );
            assert_eq!(
                a.p_ratio.to_bits(),
                b.p_ratio.to_bits(),
                "{name} f32 p at {x:?}"
            );
        }
    }
}

#[test]
fn compiled_v_of_another_certificate_is_refused() {
    let (_, sp, _) = CASES[0];
    let (_, _, sextic) = CASES[1];
    let m = Monitor::load_unverified(sp).unwrap();
    assert_eq!(
        m.with_compiled(sextic).err(),
        Some(LoadError::CompiledMismatch)
    );
}

/// The identity the generated module carries (what the Cortex-M4 firmware pins its loads
/// to) is the committed file's: its model fingerprint is the built-in model's, and
/// `load_pinned` accepts the file with it and refuses it with a wrong digest.
#[test]
fn generated_pins_are_the_models_fingerprint_and_the_files_digest() {
    let pins = [
        (
            "gtm-sp-cubic",
            sp_quartic::CERT,
            sp_quartic::MODEL_FINGERPRINT,
            sp_quartic::CERT_DIGEST,
        ),
        (
            "gtm-long",
            long_quadratic::CERT,
            long_quadratic::MODEL_FINGERPRINT,
            long_quadratic::CERT_DIGEST,
        ),
        (
            "f18-baseline",
            f18_quadratic::CERT,
            f18_quadratic::MODEL_FINGERPRINT,
            f18_quadratic::CERT_DIGEST,
        ),
    ];
    for (model, cert, fp, digest) in pins {
        assert_eq!(
            fp,
            roaguard_models::builtin(model).unwrap().fingerprint(),
            "{model}"
        );
        assert!(Monitor::load_pinned(cert, fp, digest).is_ok(), "{model}");
        assert_eq!(
            Monitor::load_pinned(cert, fp, digest ^ 1).err(),
            Some(LoadError::Certificate(
                roaguard_shared::CertError::DigestMismatch
            ))
        );
    }
}
