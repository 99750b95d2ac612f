use roaguard_certifier::roa::{steps, Problem, RoaOptions};
use roaguard_certifier::sos::{AffPoly, Margin, SosProgram};
use roaguard_models::{linear, Mono, Poly};
fn main() {
    let m = roaguard_models::builtin("gtm-design").unwrap();
    let prob = Problem::new(&m, &m.default_shape().matrix).unwrap();
    let n = 4;
    let a = prob.linearization();
    let eye: Vec<f64> = (0..16)
        .map(|k| if k % 5 == 0 { 1.0 } else { 0.0 })
        .collect();
    let p = linear::lyapunov(&a, &eye, n).unwrap();
    let mut v = Poly::zero(n);
    for i in 0..n {
        for j in 0..n {
            v.add_term(Mono::var(i).mul(Mono::var(j)), p[i * n + j]);
        }
    }
    println!("V {}", v.to_string_with(&["u", "a", "q", "t"], 3));
    for (i, f) in prob.f.iter().enumerate() {
        println!("f{i}: {} terms, max coeff {:e}", f.len(), f.max_abs_coeff());
    }
    let mut opt = RoaOptions::default();
    opt.solver.verbose = std::env::var("V").is_ok();
    for &g in &[1e-4] {
        for extra in [0u32] {
            let vdot = &v.lie_derivative(&prob.f) + &steps::eps_norm(n, 1e-6);
            let mut prog = SosProgram::new(n);
            let d = 4 + extra;
            let (s2, _) = prog.new_sos_poly(Mono::all_up_to(n, 1, d / 2), Margin::Fixed(0.0));
            let h = s2
                .mul_poly(&v.add_const(-g))
                .sub(&AffPoly::from_poly(&vdot));
            prog.require_sos("g", h, Margin::Fixed(0.0));
            let (out, size, t) = prog.solve(&opt.solver);
            println!(
                "gamma {g} s2deg {d}: {:?} {:?} {t:.2}s",
                out.solution().is_some(),
                size.gram_sizes
            );
        }
    }
    // Pure local check: is -Vdot - l2 SOS near the origin using only the quadratic part?
    let vdot = v.lie_derivative(&prob.f);
    println!(
        "vdot degree {} min degree {}",
        vdot.degree(),
        vdot.min_degree()
    );
    let q2 = vdot.filter(|m, _| m.degree() == 2);
    println!(
        "-vdot2 = {}",
        (-&q2).to_string_with(&["u", "a", "q", "t"], 3)
    );
}
