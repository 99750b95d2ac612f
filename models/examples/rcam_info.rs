//! Prints the RCAM pitch-axis models' trim, controller, fit errors and the trim's movement
//! with the centre of gravity: `cargo run --release -p roaguard-models --example rcam_info`.
use roaguard_models::rcam::*;

fn main() {
    for v in [90.0, 150.0] {
        let c = DiController::design(v);
        println!(
            "V_tr {v}: trim alpha {:.5} rad, delta_t {:.4} rad ({:.2} deg), delta_th {:.4} rad, rho {:.4}; M_q {:.4} M_alpha {:.4} M_delta {:.4}; k_q {:.3} k_theta {:.3} k_i {:.3}",
            c.trim.alpha, c.trim.delta_t, c.trim.delta_t.to_degrees(), c.trim.delta_th, c.trim.rho,
            c.m_q, c.m_alpha, c.m_delta, c.k_q, c.k_theta, c.k_i
        );
    }
    let sp = short_period();
    println!("rcam-sp eigenvalues {:?}", sp.eigenvalues());
    for (n, e, m) in fit_error(&sp, Variant::ShortPeriod, 90.0, 5000) {
        println!("  fit {n}: max error {e:.3e} of max |f| {m:.3e}");
    }
    let lo = longitudinal_at(90.0);
    println!("rcam-long eigenvalues {:?}", lo.eigenvalues());
    for (n, e, m) in fit_error(&lo, Variant::Longitudinal, 90.0, 5000) {
        println!("  fit {n}: max error {e:.3e} of max |f| {m:.3e}");
    }
    let p = short_period_xcg();
    let c = DiController::design(90.0);
    for x in [0.15, 0.23, 0.31] {
        let eq = c.short_period_equilibrium(x);
        println!(
            "xcg {x}: equilibrium alpha {:.5} eta1 {:.3e} eta2 {:.3e}; fitted trim {:?}",
            eq[2],
            eq[4],
            eq[5],
            p.trim_at(&[x])
        );
    }
    let t = level_trim(90.0, XCG_NOMINAL);
    for x in [0.15, 0.23, 0.31] {
        let h = 1e-6;
        let s = (cm_cg(t.alpha + h, 90.0, t.delta_t, x) - cm_cg(t.alpha - h, 90.0, t.delta_t, x))
            / (2.0 * h);
        println!("dCm/dalpha at xcg {x}: {s:.3} per rad");
    }
    for (i, f) in p.f.iter().enumerate() {
        println!("f{i}: {} terms, degree {}", f.len(), f.degree());
    }
}
