//! The C ABI from C: builds the static library, compiles `tests/c/monitor_check.c` against
//! the committed header with the system `cc`, runs it on a recorded trajectory of a
//! committed certificate, and requires verdicts and margins identical (bit for bit) to the
//! Rust API's.

use roaguard_models::sim::{rk4_step, PolyField};
use roaguard_monitor::{Monitor, Verdict};
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Builds `libroaguard_monitor_capi.a` in release mode in its own target directory (so the
/// outer cargo's lock is not needed) and returns its path.
fn build_static_library() -> PathBuf {
    let ws = workspace();
    let target = ws.join("target").join("capi-c-test");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(&ws)
        .args([
            "build",
            "-q",
            "--release",
            "-p",
            "roaguard-monitor-capi",
            "--target-dir",
        ])
        .arg(&target)
        .status()
        .expect("run cargo");
    assert!(
        status.success(),
        "cargo build of roaguard-monitor-capi failed"
    );
    let lib = target.join("release").join("libroaguard_monitor_capi.a");
    assert!(lib.exists(), "{} missing", lib.display());
    lib
}

fn compile_c_program(lib: &Path) -> PathBuf {
    let ws = workspace();
    let exe = ws.join("target").join("capi-c-test").join("monitor_check");
    let out = Command::new("cc")
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(ws.join("monitor/capi/include"))
        .arg(ws.join("tests/c/monitor_check.c"))
        .arg(lib)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .output()
        .expect("run cc (the system C compiler)");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

fn verdict_code(v: Verdict) -> i32 {
    roaguard_monitor_capi::verdict_code(v)
}

fn parse_ratio(s: &str) -> f64 {
    match s {
        "nan" | "-nan" => f64::NAN,
        _ => s.parse().unwrap_or_else(|_| panic!("bad number {s:?}")),
    }
}

fn same(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a.to_bits() == b.to_bits()
}

#[test]
fn c_program_gives_the_rust_verdicts() {
    let ws = workspace();
    let cert_path = ws.join("tests/fixtures/gtm-sp-cubic-N1-deg4.cert");
    let bytes = std::fs::read(&cert_path).unwrap();
    let model = roaguard_models::builtin("gtm-sp-cubic").unwrap();
    let fp = model.fingerprint();
    let mon = Monitor::load_for_model_unverified(&bytes, fp).expect("fixture loads");

    // A recorded trajectory: closed-loop responses from upsets of several sizes (some
    // inside, some crossing, some leaving the validity box), plus fault frames.
    let trim = model.trim();
    let field = PolyField::new(&model.f);
    let mut states: Vec<Vec<f64>> = Vec::new();
    for (da, dq) in [(0.3, 0.0), (0.0, 1.0), (0.5, -0.8), (-0.4, 1.5), (0.7, 1.2)] {
        let mut dx = vec![da, dq];
        for _ in 0..150 {
            states.push(trim.iter().zip(&dx).map(|(t, d)| t + d).collect());
            rk4_step(&field, &mut dx, 0.01);
        }
    }
    states.push(vec![f64::NAN, 0.0]);
    states.push(vec![f64::INFINITY, 0.0]);
    states.push(vec![1e300, -1e300]);
    let text: String = states
        .iter()
        .map(|x| {
            x.iter()
                .map(|v| format!("{v:e}"))
                .collect::<Vec<_>>()
                .join(" ")
                + "\n"
        })
        .collect();
    let traj = ws.join("target/capi-c-test/trajectory.txt");
    std::fs::create_dir_all(traj.parent().unwrap()).unwrap();
    std::fs::write(&traj, text).unwrap();

    // The trim moved (issue case: alpha 0.433, q 0.977) with a valid CRC.
    let mut moved = roaguard_shared::decode(&bytes).unwrap();
    moved.trim[0] = 0.433;
    moved.trim[1] = 0.977;
    let tampered = ws.join("target/capi-c-test/trim-moved.cert");
    std::fs::write(&tampered, roaguard_certifier::certificate::to_bytes(&moved)).unwrap();
    let digest = roaguard_shared::certificate_digest(&bytes);

    let exe = compile_c_program(&build_static_library());
    let out = Command::new(&exe)
        .arg(&cert_path)
        .arg(format!("{fp:x}"))
        .arg(format!("{digest:x}"))
        .arg(&tampered)
        .arg(&traj)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "C program failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        stdout
    );
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines.last(),
        Some(&format!("done {}", states.len()).as_str())
    );
    let mut kinds = std::collections::BTreeSet::new();
    for (x, line) in states.iter().zip(&lines) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let c64 = mon.check(x);
        let x32: Vec<f32> = x.iter().map(|v| *v as f32).collect();
        let c32 = mon.check_f32(&x32);
        assert_eq!(
            f[0].parse::<i32>().unwrap(),
            verdict_code(c64.verdict),
            "{x:?}"
        );
        assert_eq!(
            f[1].parse::<i32>().unwrap(),
            verdict_code(c32.verdict),
            "{x:?}"
        );
        assert!(same(parse_ratio(f[2]), c64.v_ratio), "{x:?}: {line}");
        assert!(same(parse_ratio(f[3]), c64.p_ratio), "{x:?}: {line}");
        assert!(same(parse_ratio(f[4]), c32.v_ratio), "{x:?}: {line}");
        kinds.insert(f[0].to_string());
    }
    // The trajectory exercised every verdict.
    assert_eq!(kinds.len(), 4, "verdicts seen: {kinds:?}");
}
