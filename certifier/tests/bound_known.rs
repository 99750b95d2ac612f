//! The Monte Carlo upper bound on systems whose regions of attraction are known exactly
//! (`tests/models/`), with the default number of simulations: it must land at or above
//! the true level (a refuting state is never inside the region) and within 2% of it,
//! whatever the starting level, including where trajectories outside the region settle at
//! another equilibrium or on a limit cycle instead of escaping.
//!
//! | file | system | region of attraction | shape | true level |
//! |---|---|---|---|---|
//! | cubic1 | `x' = -x + x^3` | `|x| < 1` | 1 | 1 |
//! | eq2 | `x' = -x (x-1)(x-2)`, `y' = -y` | `x < 1` (beyond: the stable equilibrium x = 2) | I | 1 |
//! | lc | `r' = -r (1-r^2)(4-r^2)`, `theta' = 1` | `r < 1` (beyond: the stable limit cycle r = 2) | diag(1, 4) | 1 |
//! | ring | `r' = -r (1-r^2)(4-r^2)`, no rotation | `r < 1` (a circle of equilibria; beyond: the ring r = 2) | diag(1, 3) | 1 |
//! | ball5 | `x_i' = -k_i x_i (1 - 20 |x|^2)`, 5 states | `|x|^2 < 0.05` | diag(1..5) | 0.05 |

use roaguard_certifier::bound::{monte_carlo_bound, BoundOptions};
use roaguard_models::modelfile::read_model_file;
use std::path::Path;

fn model(file: &str) -> roaguard_models::PolyModel {
    read_model_file(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/models")
            .join(file),
    )
    .unwrap()
}

fn bound(file: &str, beta_start: Option<f64>) -> f64 {
    let m = model(file);
    let shape = m.default_shape().matrix.clone();
    let opt = BoundOptions {
        beta_start,
        ..BoundOptions::default()
    };
    monte_carlo_bound(&m, &shape, &opt, |_, _| {})
        .unwrap()
        .beta_mc
        .unwrap_or_else(|| panic!("{file}: no refuting state found"))
}

#[test]
fn bounds_on_known_regions_are_within_two_percent_above() {
    for (file, exact) in [
        ("cubic1.toml", 1.0),
        ("eq2.toml", 1.0),
        ("lc.toml", 1.0),
        ("ring.toml", 1.0),
        ("ball5.toml", 0.05),
    ] {
        for start in [None, Some(1e-3), Some(1e3)] {
            let b = bound(file, start);
            assert!(
                b >= exact && b <= 1.02 * exact,
                "{file} from {start:?}: {b} against the exact {exact}"
            );
        }
    }
}

#[test]
fn bad_options_are_refused_before_any_simulation() {
    let m = model("cubic1.toml");
    for opt in [
        BoundOptions {
            t_end: 0.0,
            ..BoundOptions::default()
        },
        BoundOptions {
            t_end: f64::NAN,
            ..BoundOptions::default()
        },
        BoundOptions {
            sims: 0,
            ..BoundOptions::default()
        },
        BoundOptions {
            beta_start: Some(-1.0),
            ..BoundOptions::default()
        },
    ] {
        let mut calls = 0;
        let e = monte_carlo_bound(&m, &[1.0], &opt, |_, _| calls += 1).unwrap_err();
        assert!(e.to_string().contains("must be"), "{e}");
        assert_eq!(calls, 0);
    }
}

/// The rule the slice plot colours trajectories by: a slow return (gtm-long's phugoid,
/// time constant 52 s, far beyond an 8 s plot) is a return, and settling at the other
/// equilibrium is not.
#[test]
fn returns_to_trim_tells_slow_returns_from_other_equilibria() {
    use roaguard_certifier::bound::returns_to_trim;
    let long = roaguard_models::builtin("gtm-long").unwrap();
    let shape = long.default_shape().matrix.clone();
    assert_eq!(
        returns_to_trim(&long, &shape, &[2.0, 0.0, 0.0, 0.02], 8.0).unwrap(),
        Some(true)
    );
    let eq2 = model("eq2.toml");
    let i = eq2.default_shape().matrix.clone();
    assert_eq!(
        returns_to_trim(&eq2, &i, &[0.99, 0.5], 8.0).unwrap(),
        Some(true)
    );
    assert_eq!(
        returns_to_trim(&eq2, &i, &[1.01, 0.5], 8.0).unwrap(),
        Some(false)
    );
}
