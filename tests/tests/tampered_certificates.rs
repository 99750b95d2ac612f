//! A certificate is bound to everything the monitor uses. A file re-encoded with any one
//! field changed (and a correct CRC) is either refused, by `verify` and by the monitor's
//! load with the model's fingerprint, or it makes a claim that `verify` proves again and
//! that simulation confirms.
//!
//! Fields fall in three kinds (see `shared/FORMAT.md`):
//! - copied from the model (name, state names, units, trim, validity box, field digest):
//!   `verify` names the field and refuses, and `Monitor::load_for_model_unverified` refuses;
//! - proved (T, V, gamma, N, beta): `verify` either refuses or proves the changed claim;
//!   a proved one is checked again here by simulating states the monitor calls inside;
//! - records (the post-solve margins, the writer's version): no verdict depends on them.
//!
//! `Monitor::load_pinned` (the file's digest, as `verify` prints it) refuses every change.

use proptest::prelude::*;
use roaguard_certifier::certificate::to_bytes;
use roaguard_certifier::verify::verify;
use roaguard_models::sim::{rk4_step, PolyField};
use roaguard_models::PolyModel;
use roaguard_monitor::{LoadError, Monitor, Verdict};
use roaguard_shared::{certificate_digest, decode, CertError, Certificate};
use std::path::Path;
use std::sync::OnceLock;

struct Fixture {
    model: PolyModel,
    cert: Certificate,
    bytes: Vec<u8>,
}

/// The committed short-period quartic and its model.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/gtm-sp-cubic-N1-deg4.cert");
        let bytes = std::fs::read(path).unwrap();
        Fixture {
            model: roaguard_models::builtin("gtm-sp-cubic").unwrap(),
            cert: decode(&bytes).unwrap(),
            bytes,
        }
    })
}

/// One field of a certificate, changed.
#[derive(Clone, Debug)]
enum Change {
    ModelName,
    FieldDigest(u64),
    StateName(usize),
    Unit(usize),
    Trim(usize, f64),
    BoxLo(usize, f64),
    BoxHi(usize, f64),
    BoxDropped,
    Transform(usize, f64),
    DegreeLo(u8),
    DegreeHi(u8),
    VCoeff(usize, f64),
    Gamma(f64),
    Shape(usize, f64),
    Beta(f64),
    Margin(usize, usize, f64),
    Version,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Copied,
    Proved,
    Record,
}

impl Change {
    fn kind(&self) -> Kind {
        match self {
            Change::ModelName
            | Change::FieldDigest(_)
            | Change::StateName(_)
            | Change::Unit(_)
            | Change::Trim(..)
            | Change::BoxLo(..)
            | Change::BoxHi(..)
            | Change::BoxDropped => Kind::Copied,
            Change::Margin(..) | Change::Version => Kind::Record,
            _ => Kind::Proved,
        }
    }

    /// `c` with this change; scale factors multiply, `Trim` adds.
    fn apply(&self, c: &Certificate) -> Certificate {
        let mut c = c.clone();
        fn s<const N: usize>(text: &str) -> heapless::String<N> {
            heapless::String::try_from(text).unwrap()
        }
        match *self {
            Change::ModelName => c.model_name = s("gtm-sp-linear"),
            Change::FieldDigest(x) => c.field_digest ^= x.max(1),
            Change::StateName(i) => c.state_names[i] = s("beta"),
            Change::Unit(i) => c.state_units[i] = s("deg"),
            Change::Trim(i, d) => c.trim[i] += d,
            Change::BoxLo(i, f) => c.validity_lo[i] *= f,
            Change::BoxHi(i, f) => c.validity_hi[i] *= f,
            Change::BoxDropped => {
                c.validity_lo.clear();
                c.validity_hi.clear();
            }
            Change::Transform(k, f) => c.transform[k] *= f,
            Change::DegreeLo(d) => c.v_degree_lo = d,
            Change::DegreeHi(d) => c.v_degree_hi = d,
            Change::VCoeff(k, f) => c.v_coeffs[k] *= f,
            Change::Gamma(f) => c.gamma *= f,
            Change::Shape(k, f) => c.shape[k] *= f,
            Change::Beta(f) => c.beta *= f,
            Change::Margin(which, part, f) => {
                let m = [
                    &mut c.margin_positivity,
                    &mut c.margin_gamma,
                    &mut c.margin_beta,
                ]
                .into_iter()
                .nth(which)
                .unwrap();
                match part {
                    0 => m.min_eig *= f,
                    1 => m.max_residual *= f,
                    _ => m.basis_size = (m.basis_size as f64 * f).round() as u32,
                }
            }
            Change::Version => c.certifier_version = s("roaguard 9.9.9"),
        }
        c
    }
}

/// States over twice the validity box, on a grid (physical units).
fn grid(c: &Certificate) -> Vec<Vec<f64>> {
    let (lo, hi) = (&c.validity_lo, &c.validity_hi);
    let k = 41;
    let mut out = Vec::new();
    for i in 0..k {
        for j in 0..k {
            let u = [i as f64 / (k - 1) as f64, j as f64 / (k - 1) as f64];
            out.push(
                (0..2)
                    .map(|d| {
                        let w = hi[d] - lo[d];
                        lo[d] - 0.5 * w + 2.0 * w * u[d]
                    })
                    .collect(),
            );
        }
    }
    out
}

/// Whether the polynomial model returns to trim from the physical state `x` (30 s, RK4).
fn returns_to_trim(model: &PolyModel, x: &[f64]) -> bool {
    let field = PolyField::new(&model.f);
    let mut dx: Vec<f64> = x.iter().zip(model.trim()).map(|(x, t)| x - t).collect();
    for _ in 0..3000 {
        rk4_step(&field, &mut dx, 0.01);
        if !dx.iter().all(|v| v.is_finite() && v.abs() < 1e3) {
            return false;
        }
    }
    dx.iter().all(|v| v.abs() < 1e-3)
}

/// Checks the one-field change `change` as the module docs say, and returns whether
/// `verify` accepted the changed file.
fn check_change(change: &Change) -> bool {
    let f = fixture();
    let fp = f.model.fingerprint();
    let pinned = certificate_digest(&f.bytes);
    let changed = change.apply(&f.cert);
    let bytes = to_bytes(&changed);
    if bytes == f.bytes {
        // Scaling a zero entry changes nothing.
        return true;
    }
    // The digest pins the proved file: any change is refused, as a digest mismatch once
    // the file decodes (a file that does not decode is reported as what is wrong with it).
    let pinned_load = Monitor::load_pinned(&bytes, fp, pinned);
    assert!(
        pinned_load.is_err(),
        "{change:?}: load_pinned accepted a changed file"
    );
    if decode(&bytes).is_ok() {
        assert!(
            matches!(
                pinned_load,
                Err(LoadError::Certificate(CertError::DigestMismatch))
            ),
            "{change:?}: {pinned_load:?}"
        );
    }
    // A change the decoder refuses (dimensions, levels, margins) is refused everywhere.
    let Ok(decoded) = decode(&bytes) else {
        assert!(
            Monitor::load_for_model_unverified(&bytes, fp).is_err(),
            "{change:?}"
        );
        return false;
    };
    let report = verify(&decoded, &f.model);
    let verified = report.as_ref().is_ok_and(|r| r.verified);
    match change.kind() {
        Kind::Copied => {
            assert!(
                !verified,
                "{change:?}: verify accepted a field not the model's"
            );
            let r = report.unwrap();
            assert!(
                !r.binding.is_empty() && r.conditions.is_empty(),
                "{change:?}: verify did not name the field ({:?})",
                r.binding
            );
            assert!(
                matches!(
                    Monitor::load_for_model_unverified(&bytes, fp),
                    Err(LoadError::Certificate(CertError::ModelMismatch))
                ),
                "{change:?}: the monitor loaded a file not bound to the model"
            );
        }
        Kind::Proved => {
            if verified {
                // Proved again: the monitor's inside verdicts must hold up in simulation.
                let m = Monitor::load_for_model_unverified(&bytes, fp).unwrap();
                for x in grid(&changed) {
                    if m.check(&x).verdict == Verdict::Inside {
                        assert!(
                            returns_to_trim(&f.model, &x),
                            "{change:?}: verified, but {x:?} is inside and does not return"
                        );
                    }
                }
            }
        }
        Kind::Record => {
            assert!(verified, "{change:?}: a record changed the proof");
            let (a, b) = (
                Monitor::load_for_model_unverified(&f.bytes, fp).unwrap(),
                Monitor::load_for_model_unverified(&bytes, fp).unwrap(),
            );
            for x in grid(&f.cert) {
                let (ca, cb) = (a.check(&x), b.check(&x));
                assert_eq!(ca.verdict, cb.verdict, "{change:?} at {x:?}");
                assert_eq!(ca.v_ratio.to_bits(), cb.v_ratio.to_bits(), "{change:?}");
            }
        }
    }
    verified
}

/// The two cases of the defect report: the trim moved to (0.433, 0.977) and the box
/// widened tenfold were verified and loaded for the model's fingerprint; the monitor then
/// called states inside that diverge or lie outside the box.
#[test]
fn a_moved_trim_and_a_widened_box_are_refused() {
    let f = fixture();
    let fp = f.model.fingerprint();
    let original = Monitor::load_for_model_unverified(&f.bytes, fp).unwrap();

    let mut moved = f.cert.clone();
    moved.trim[0] = 0.433;
    moved.trim[1] = 0.977;
    let x = [0.6, 0.977384];
    assert!(
        !returns_to_trim(&f.model, &x),
        "the report's state diverges"
    );
    assert_ne!(original.check(&x).verdict, Verdict::Inside);
    let moved_bytes = to_bytes(&moved);
    // Unbound, the moved file calls the divergent state inside: what the binding prevents.
    assert_eq!(
        Monitor::load_unverified(&moved_bytes)
            .unwrap()
            .check(&x)
            .verdict,
        Verdict::Inside
    );
    assert_eq!(
        Monitor::load_for_model_unverified(&moved_bytes, fp).err(),
        Some(LoadError::Certificate(CertError::ModelMismatch))
    );
    let r = verify(&moved, &f.model).unwrap();
    assert!(!r.verified && !r.fingerprint_matches);
    assert!(
        r.binding.iter().any(|b| b.starts_with("trim of 'alpha'"))
            && r.binding.iter().any(|b| b.starts_with("trim of 'q'")),
        "{:?}",
        r.binding
    );

    let mut wide = f.cert.clone();
    for i in 0..2 {
        let (lo, hi) = (wide.validity_lo[i], wide.validity_hi[i]);
        let (mid, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
        wide.validity_lo[i] = mid - 10.0 * half;
        wide.validity_hi[i] = mid + 10.0 * half;
    }
    for x in [[-0.25, 0.0], [-0.2, 0.3]] {
        assert_eq!(original.check(&x).verdict, Verdict::OutOfValidity, "{x:?}");
    }
    let wide_bytes = to_bytes(&wide);
    assert_eq!(
        Monitor::load_for_model_unverified(&wide_bytes, fp).err(),
        Some(LoadError::Certificate(CertError::ModelMismatch))
    );
    let r = verify(&wide, &f.model).unwrap();
    assert!(!r.verified);
    assert!(
        r.binding
            .iter()
            .any(|b| b.starts_with("validity box of 'alpha'")),
        "{:?}",
        r.binding
    );
}

/// Every field, changed one at a time.
#[test]
fn every_field_changed_alone_is_refused_or_proved() {
    let f = fixture();
    let c = &f.cert;
    let mut changes = vec![
        Change::ModelName,
        Change::FieldDigest(1),
        Change::BoxDropped,
        Change::DegreeLo(0),
        Change::DegreeLo(3),
        Change::DegreeHi(6),
        Change::Gamma(1.01),
        Change::Gamma(0.5),
        Change::Gamma(2.0),
        Change::Beta(1.01),
        Change::Beta(0.5),
        Change::Beta(2.0),
        Change::Version,
    ];
    for i in 0..c.dim() {
        changes.extend([
            Change::StateName(i),
            Change::Unit(i),
            Change::Trim(i, 1e-9),
            Change::Trim(i, 0.1),
            Change::BoxLo(i, 1.0 + 1e-12),
            Change::BoxLo(i, 10.0),
            Change::BoxHi(i, 0.5),
            Change::BoxHi(i, 10.0),
        ]);
    }
    for k in 0..c.transform.len() {
        changes.extend([Change::Transform(k, 1.001), Change::Transform(k, 3.0)]);
    }
    for k in 0..c.shape.len() {
        changes.extend([Change::Shape(k, 0.999), Change::Shape(k, 0.2)]);
    }
    for k in 0..c.v_coeffs.len() {
        changes.extend([Change::VCoeff(k, 1.0 + 1e-6), Change::VCoeff(k, -1.0)]);
    }
    for which in 0..3 {
        for part in 0..3 {
            changes.extend([
                Change::Margin(which, part, 0.5),
                Change::Margin(which, part, 2.0),
            ]);
        }
    }
    let mut accepted = Vec::new();
    for change in &changes {
        if check_change(change) && change.kind() == Kind::Proved {
            accepted.push(format!("{change:?}"));
        }
    }
    // A smaller beta is a weaker claim, so it must be proved again.
    assert!(accepted.contains(&"Beta(0.5)".to_string()), "{accepted:?}");
    // A larger beta or gamma claims more than was proved.
    for refused in ["Beta(2.0)", "Gamma(2.0)"] {
        assert!(!accepted.contains(&refused.to_string()), "{accepted:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Random fields, random sizes of change.
    #[test]
    fn any_one_field_changed_is_refused_or_proved(
        which in 0usize..9,
        index in 0usize..64,
        log_scale in -12.0f64..1.0,
        sign in prop::bool::ANY,
    ) {
        let c = &fixture().cert;
        let n = c.dim();
        let factor = 1.0 + if sign { 1.0 } else { -0.5 } * 10f64.powf(log_scale).min(0.9);
        let change = match which {
            0 => Change::Trim(index % n, factor - 1.0),
            1 => Change::BoxLo(index % n, factor),
            2 => Change::BoxHi(index % n, factor),
            3 => Change::Transform(index % c.transform.len(), factor),
            4 => Change::VCoeff(index % c.v_coeffs.len(), factor),
            5 => Change::Gamma(factor),
            6 => Change::Shape(index % c.shape.len(), factor),
            7 => Change::Beta(factor),
            _ => Change::Margin(index % 3, index / 3 % 3, factor),
        };
        check_change(&change);
    }
}
