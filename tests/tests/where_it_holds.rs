//! Where a certificate holds: the monitor's `leaves_box` (computed at load, `no_std`, from
//! the file) agrees with the certifier's refutation on every committed certificate, and a
//! certificate proved inside its box is never said to leave it.

use roaguard_certifier::containment::{ellipsoid_beyond_box, prove_inside_box};
use roaguard_monitor::Monitor;
use roaguard_shared::{decode, ModelKind};

#[test]
fn the_monitor_and_the_certifier_agree_on_where_each_fixture_holds() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let mut seen = (0, 0, 0);
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("cert") {
            continue;
        }
        let bytes = std::fs::read(&path).unwrap();
        let (Ok(cert), Ok(m)) = (decode(&bytes), Monitor::load_unverified(&bytes)) else {
            continue;
        };
        let (beyond, _) = ellipsoid_beyond_box(&cert);
        assert_eq!(
            m.leaves_box(),
            !beyond.is_empty(),
            "{}: {beyond:?}",
            path.display()
        );
        if m.leaves_box() {
            seen.0 += 1;
        } else {
            seen.1 += 1;
        }
        // A set proved inside its box (exact arithmetic) is never said to leave it.
        if cert.model_kind == ModelKind::Polynomial && cert.dim() <= 4 {
            if let Some(model) = roaguard_models::builtin(cert.model_name.as_str()) {
                if let Some(b) = prove_inside_box(&cert, &model).unwrap() {
                    assert!(!(b.inside && m.leaves_box()), "{}", path.display());
                    seen.2 += usize::from(b.inside);
                }
            }
        }
    }
    // The fixtures have both kinds, and some are proved inside.
    assert!(seen.0 > 0 && seen.1 > 0 && seen.2 > 0, "{seen:?}");
}
