//! The Monte Carlo upper bound on the short period: deterministic, above the certified
//! lower bound, close to the seeds' 1.77, and its divergent point really diverges.

use roaguard_certifier::bound::{monte_carlo_bound, BoundOptions};
use roaguard_models::sim::{simulate, Outcome, PolyField, SimOptions};

#[test]
fn short_period_bound() {
    let model = roaguard_models::builtin("gtm-sp-cubic").unwrap();
    let n1 = model.shape("N1").unwrap().matrix.clone();
    let opt = BoundOptions {
        sims: 3000,
        ..BoundOptions::default()
    };
    let a = monte_carlo_bound(&model, &n1, &opt, |_, _| {}).unwrap();
    let b = monte_carlo_bound(&model, &n1, &opt, |_, _| {}).unwrap();
    let beta = a.beta_mc.expect("a divergent run is found");
    assert_eq!(a.beta_mc, b.beta_mc, "same seed, same bound");
    assert_eq!(a.x_div_deviation, b.x_div_deviation);
    // The committed quartic certificate proves 1.7617; the seeds' Monte Carlo gives 1.77.
    assert!(beta > 1.7617 && beta < 1.77 * 1.01, "beta_MC = {beta}");
    let x = a.x_div_deviation.unwrap();
    let mut sim = SimOptions::new(2);
    sim.t_end = 30.0;
    let r = simulate(&PolyField::new(&model.f), &x, &sim);
    assert!(matches!(r.outcome, Outcome::Diverged | Outcome::Blowup));
    // Another seed finds a bound too, within 1% of this one.
    let c = monte_carlo_bound(&model, &n1, &BoundOptions { seed: 2, ..opt }, |_, _| {}).unwrap();
    assert!((c.beta_mc.unwrap() / beta - 1.0).abs() < 0.01);
}
