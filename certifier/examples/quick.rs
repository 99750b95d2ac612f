use roaguard_certifier::roa::{certify, Problem, RoaOptions};
fn main() {
    let name = std::env::args().nth(1).unwrap_or("gtm-sp-cubic".into());
    let shape = std::env::args().nth(2).unwrap_or("".into());
    let degs: Vec<u32> = std::env::args()
        .nth(3)
        .unwrap_or("2,4".into())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let m = roaguard_models::builtin(&name).unwrap();
    let s = if shape.is_empty() {
        m.default_shape().clone()
    } else {
        m.shape(&shape).unwrap().clone()
    };
    let prob = Problem::new(&m, &s.matrix).unwrap();
    let mut opt = RoaOptions::default();
    opt.degrees = degs;
    let r = certify(&prob, &opt, |rec| eprintln!("{:?}", rec));
    eprintln!(
        "beta_lin {:?} gamma_lin {:?} solves {} panics {} wall {:.2}",
        r.beta_lin, r.gamma_lin, r.solves, r.panics, r.wall_s
    );
    if let Some(b) = &r.best {
        eprintln!(
            "best deg {} beta {} margins {:?} {:?} {:?}",
            b.degree, b.beta.beta, b.positivity, b.gamma.margin, b.beta.margin
        );
    }
}
