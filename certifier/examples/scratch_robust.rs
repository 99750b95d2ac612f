use roaguard_certifier::roa::{steps, Problem, RoaOptions};
fn main() {
    let pm = roaguard_models::builtin_parametric("rcam-sp-xcg").unwrap();
    let shape = pm.nominal.shape("sphere").unwrap().matrix.clone();
    let prob = Problem::parametric(&pm, &shape).unwrap();
    let opt = RoaOptions::default();
    let mut st = steps::StepStats::default();
    let v = steps::robust_quadratic(&prob, &opt, &mut st);
    println!("robust quadratic: {:?}", v.as_ref().map(|v| v.len()));
    let v = v.unwrap();
    let v = v.scale(1.0 / v.max_abs_coeff());
    for g in [1e-2, 1e-4, 1e-6] {
        let c = steps::gamma_feasible(&prob, 2, &v, g, &opt, &mut st);
        println!("gamma {g}: {:?}", c.map(|c| c.margin));
    }
    for (i, f) in prob.f.iter().enumerate() {
        let lin = f.filter(|m, _| roaguard_models::parametric::state_degree(m, prob.n) == 1);
        println!(
            "f{i} linear part: {}",
            lin.to_string_with(&["q", "a", "t", "e1", "e2", "u"], 4)
        );
    }
}
