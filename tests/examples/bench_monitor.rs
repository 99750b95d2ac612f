//! Monitor speed and size table: ns per check (f64 and f32), with the monitor's own loop
//! and with V as generated code (`roaguard codegen`, made by build.rs), for the committed
//! certificates (the F/A-18 quartic and the gtm-long sextic are the sizes the issues name).
//!
//!   cargo run --release -p roaguard-tests --example bench_monitor
//!   cargo run --release -p roaguard-tests --example bench_monitor -- --count NAME FORM N
//!
//! The second form only runs N checks of one certificate, FORM one of `loop-f64`,
//! `loop-f32`, `gen-f64`, `gen-f32` (for instruction counts under
//! `valgrind --tool=callgrind`; `scripts/bench-monitor.sh` does both and prints the tables).

use roaguard_monitor::{CompiledV, Monitor};
use roaguard_shared::{graded_lex_count, Certificate};
use std::hint::black_box;
use std::time::Instant;

roaguard_monitor::include_compiled!(
    sp_quartic,
    sp_sextic,
    long_quadratic,
    long_quartic,
    f18_quadratic,
    long_sextic,
    f18_quartic
);

const CASES: &[(&str, &[u8], CompiledV)] = &[
    (
        "gtm-sp-cubic quartic",
        sp_quartic::CERT,
        sp_quartic::COMPILED,
    ),
    ("gtm-sp-cubic sextic", sp_sextic::CERT, sp_sextic::COMPILED),
    (
        "gtm-long quadratic",
        long_quadratic::CERT,
        long_quadratic::COMPILED,
    ),
    (
        "gtm-long quartic",
        long_quartic::CERT,
        long_quartic::COMPILED,
    ),
    ("gtm-long sextic", long_sextic::CERT, long_sextic::COMPILED),
    (
        "f18 quadratic",
        f18_quadratic::CERT,
        f18_quadratic::COMPILED,
    ),
    ("f18 quartic", f18_quartic::CERT, f18_quartic::COMPILED),
];

/// States spread over the validity box (all inside it), so every check does the full work.
fn states(c: &Certificate, k: usize) -> Vec<Vec<f64>> {
    let n = c.dim();
    (0..k)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let t = ((i * 7 + j * 3) % 11) as f64 / 10.0;
                    let (lo, hi) = (c.validity_lo[j], c.validity_hi[j]);
                    let mid = c.trim[j];
                    mid + 0.2 * t * (if i % 2 == 0 { hi - mid } else { lo - mid })
                })
                .collect()
        })
        .collect()
}

/// The monitor (own loop and generated V), its certificate, and 64 states in f64 and f32.
struct Prepared {
    plain: Monitor,
    fast: Monitor,
    cert: Certificate,
    xs: Vec<Vec<f64>>,
    xs32: Vec<Vec<f32>>,
}

fn prepare(bytes: &[u8], compiled: CompiledV) -> Prepared {
    let plain = Monitor::load_unverified(bytes).expect("loads");
    let fast = plain
        .clone()
        .with_compiled(compiled)
        .expect("generated from it");
    let cert = roaguard_shared::decode(bytes).unwrap();
    let xs = states(&cert, 64);
    let xs32 = xs
        .iter()
        .map(|x| x.iter().map(|v| *v as f32).collect())
        .collect();
    Prepared {
        plain,
        fast,
        cert,
        xs,
        xs32,
    }
}

/// Runs `n` checks of one form; returns a sum so nothing is optimised away.
fn run(p: &Prepared, form: &str, n: usize) -> f64 {
    let m = if form.starts_with("gen") {
        &p.fast
    } else {
        &p.plain
    };
    let mut acc = 0.0;
    for i in 0..n {
        acc += if form.ends_with("f32") {
            m.check_f32(black_box(&p.xs32[i % 64])).v_ratio
        } else {
            m.check(black_box(&p.xs[i % 64])).v_ratio
        };
    }
    acc
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 5 && args[1] == "--count" {
        let (_, bytes, compiled) = CASES
            .iter()
            .find(|c| c.0.starts_with(args[2].as_str()))
            .expect("case name");
        let p = prepare(bytes, *compiled);
        println!("{}", run(&p, &args[3], args[4].parse().expect("N")));
        return;
    }
    println!(
        "size_of::<Monitor>() = {} bytes; size_of::<ScheduledSet<4>>() = {} bytes",
        std::mem::size_of::<Monitor>(),
        std::mem::size_of::<roaguard_monitor::ScheduledSet<4>>()
    );
    println!("| certificate | V terms | monomials | file bytes | bytes/term | ns f64 loop | ns f64 generated | ns f32 loop | ns f32 generated |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, bytes, compiled) in CASES {
        let p = prepare(bytes, *compiled);
        let reps = 200_000;
        let mut best = [f64::INFINITY; 4];
        for _ in 0..5 {
            for (k, form) in ["loop-f64", "gen-f64", "loop-f32", "gen-f32"]
                .iter()
                .enumerate()
            {
                let t = Instant::now();
                black_box(run(&p, form, reps));
                best[k] = best[k].min(t.elapsed().as_nanos() as f64 / reps as f64);
            }
        }
        let terms = p.cert.v_coeffs.len();
        let monos = graded_lex_count(p.cert.dim(), 0, p.cert.v_degree_hi as u32).unwrap();
        println!(
            "| {name} | {terms} | {monos} | {} | {:.1} | {:.0} | {:.0} | {:.0} | {:.0} |",
            bytes.len(),
            bytes.len() as f64 / terms as f64,
            best[0],
            best[1],
            best[2],
            best[3]
        );
    }
}
