//! Monitor speed and size table: ns per check (f64 and f32) for committed certificates and
//! for timing-only certificates of the sizes the issue names.
//!
//!   cargo run --release -p roaguard-monitor --example bench_table
//!   cargo run --release -p roaguard-monitor --example bench_table -- --count NAME PREC N
//!
//! The second form only runs N checks of one certificate (for instruction counts under
//! `valgrind --tool=callgrind`; `scripts/bench-monitor.sh` does both and prints the table).
//!
//! Timing-only certificates ("synthetic"): the committed degree-2 certificate of the same
//! model with V extended by small higher-degree terms (gtm-long to degree 6, the F/A-18 to
//! degree 4). They have the shape and cost of the real ones, which issue 3 has not yet
//! certified; their margins are copied, so they are never written to disk or used as
//! certificates. The cost of a check does not depend on the coefficient values.

use roaguard_monitor::Monitor;
use roaguard_shared::{encode, graded_lex_count, Certificate};
use std::hint::black_box;
use std::time::Instant;

const SP4: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg4.cert");
const SP6: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg6.cert");
const LONG2: &[u8] = include_bytes!("../../tests/fixtures/gtm-long-deg2.cert");
const LONG4: &[u8] = include_bytes!("../../tests/fixtures/gtm-long-deg4.cert");
const F18_2: &[u8] = include_bytes!("../../tests/fixtures/f18-baseline-deg2.cert");

/// `base` with V extended to `degree` by terms of size 1e-6 (timing only).
fn extended(base: &[u8], degree: u8) -> Vec<u8> {
    let mut c: Certificate = roaguard_shared::decode(base).expect("fixture decodes");
    let n = c.dim();
    let total = graded_lex_count(n, c.v_degree_lo as u32, degree as u32).unwrap();
    let mut seed = 12345u64;
    while c.v_coeffs.len() < total {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let r = (seed >> 11) as f64 / (1u64 << 53) as f64;
        c.v_coeffs.push(1e-6 * (r - 0.5)).expect("capacity");
    }
    c.v_degree_hi = degree;
    let mut buf = vec![0u8; 65536];
    let len = encode(&c, &mut buf).expect("encodes");
    buf.truncate(len);
    buf
}

struct Case {
    name: &'static str,
    bytes: Vec<u8>,
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "gtm-sp-cubic quartic",
            bytes: SP4.to_vec(),
        },
        Case {
            name: "gtm-sp-cubic sextic",
            bytes: SP6.to_vec(),
        },
        Case {
            name: "gtm-long quadratic",
            bytes: LONG2.to_vec(),
        },
        Case {
            name: "gtm-long quartic",
            bytes: LONG4.to_vec(),
        },
        Case {
            name: "gtm-long degree 6 (synthetic)",
            bytes: extended(LONG2, 6),
        },
        Case {
            name: "f18 quadratic",
            bytes: F18_2.to_vec(),
        },
        Case {
            name: "f18 quartic (synthetic)",
            bytes: extended(F18_2, 4),
        },
    ]
}

/// States spread over the validity box (all inside it), so every check does the full work.
fn states(m: &Monitor, c: &Certificate, k: usize) -> Vec<Vec<f64>> {
    let n = m.dim();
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

/// The monitor of a case, its certificate, and 64 test states in f64 and f32.
fn prepare(case: &Case) -> (Monitor, Certificate, Vec<Vec<f64>>, Vec<Vec<f32>>) {
    let m = Monitor::load(&case.bytes).expect("loads");
    let c = roaguard_shared::decode(&case.bytes).unwrap();
    let xs = states(&m, &c, 64);
    let xs32 = xs
        .iter()
        .map(|x| x.iter().map(|v| *v as f32).collect())
        .collect();
    (m, c, xs, xs32)
}

fn count(name: &str, prec: &str, n: usize) {
    let case = cases()
        .into_iter()
        .find(|c| c.name.starts_with(name))
        .expect("case name");
    let (m, _, xs, xs32) = prepare(&case);
    let mut acc = 0.0;
    for i in 0..n {
        acc += if prec == "f32" {
            m.check_f32(black_box(&xs32[i % 64])).v_ratio
        } else {
            m.check(black_box(&xs[i % 64])).v_ratio
        };
    }
    println!("{acc}");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 5 && args[1] == "--count" {
        count(&args[2], &args[3], args[4].parse().expect("N"));
        return;
    }
    println!(
        "size_of::<Monitor>() = {} bytes; size_of::<ScheduledSet<4>>() = {} bytes",
        std::mem::size_of::<Monitor>(),
        std::mem::size_of::<roaguard_monitor::ScheduledSet<4>>()
    );
    println!("| certificate | V terms | monomials evaluated | file bytes | bytes/term | ns/check f64 | ns/check f32 |");
    println!("|---|---|---|---|---|---|---|");
    for case in cases() {
        let (m, c, xs, xs32) = prepare(&case);
        let reps = 200_000;
        let mut best64 = f64::INFINITY;
        let mut best32 = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            for i in 0..reps {
                black_box(m.check(black_box(&xs[i % 64])));
            }
            best64 = best64.min(t.elapsed().as_nanos() as f64 / reps as f64);
            let t = Instant::now();
            for i in 0..reps {
                black_box(m.check_f32(black_box(&xs32[i % 64])));
            }
            best32 = best32.min(t.elapsed().as_nanos() as f64 / reps as f64);
        }
        let terms = c.v_coeffs.len();
        let monos = graded_lex_count(c.dim(), 0, c.v_degree_hi as u32).unwrap();
        println!(
            "| {} | {terms} | {monos} | {} | {:.1} | {best64:.0} | {best32:.0} |",
            case.name,
            case.bytes.len(),
            case.bytes.len() as f64 / terms as f64
        );
    }
}
