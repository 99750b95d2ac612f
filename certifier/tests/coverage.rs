//! Coverage of the committed short-period certificates over the validity box: every
//! certified grid point is stable, and the sextic covers nearly all stable points.

use roaguard_certifier::certificate::read_certificate;
use roaguard_certifier::coverage::coverage;
use std::path::Path;

#[test]
fn sextic_covers_the_stable_part_of_the_box() {
    let model = roaguard_models::builtin("gtm-sp-cubic").unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures");
    let c6 = coverage(
        &model,
        &read_certificate(&dir.join("gtm-sp-cubic-N1-deg6.cert")).unwrap(),
        (0, 1),
        80,
    )
    .unwrap();
    assert_eq!(c6.certified_not_stable, 0, "{c6:?}");
    assert!(c6.stable > 1000 && c6.unstable > 1000, "{c6:?}");
    assert!(c6.coverage > 0.99, "{c6:?}");
    let c4 = coverage(
        &model,
        &read_certificate(&dir.join("gtm-sp-cubic-N1-deg4.cert")).unwrap(),
        (0, 1),
        80,
    )
    .unwrap();
    assert_eq!(c4.certified_not_stable, 0);
    assert!(
        c4.coverage <= c6.coverage + 1e-3,
        "quartic {c4:?} vs sextic {c6:?}"
    );
}
