//! The `roaguard` command line: the certify job end to end, and clear errors on bad input.

use std::process::Command;

fn roaguard() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roaguard"))
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("roaguard-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Fails the test with the command's standard error unless it succeeded.
fn assert_success(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A JSON file written by a command.
fn read_json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The committed quartic short-period certificate.
fn sp_quartic_fixture() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures/gtm-sp-cubic-N1-deg4.cert")
}

#[test]
fn certify_writes_certificate_report_and_plot() {
    let dir = std::env::temp_dir().join(format!("roaguard-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (cert, rep, plot) = (dir.join("sp.cert"), dir.join("sp.json"), dir.join("sp.svg"));
    let out = roaguard()
        .args([
            "certify",
            "gtm-sp-cubic",
            "--degree",
            "2",
            "--max-iter",
            "8",
            "--out",
        ])
        .arg(&cert)
        .arg("--report")
        .arg(&rep)
        .arg("--plot")
        .arg(&plot)
        .args(["--bound-sims", "1000", "--verify"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
    // Both bounds and the exact proof are in the report, and the plot shows our bound.
    let mc = json["monte_carlo"]["beta_mc"].as_f64().unwrap();
    assert!(mc > json["beta"].as_f64().unwrap());
    assert_eq!(json["exact_verification"]["verified"], true);
    assert!(std::fs::read_to_string(&plot)
        .unwrap()
        .contains("divergent initial condition"));
    for key in [
        "model",
        "degree",
        "shape",
        "beta",
        "gamma",
        "beta_lin",
        "iterations",
        "wall_s",
        "verified",
        "margins",
        "history",
    ] {
        assert!(json.get(key).is_some(), "report lacks '{key}'");
    }
    assert_eq!(json["verified"], true);
    assert_eq!(json["shape"].as_array().unwrap().len(), 2);
    let beta = json["beta"].as_f64().unwrap();
    assert!(beta > 1.0 && beta < 1.77, "beta {beta}");
    assert!(std::fs::metadata(&cert).unwrap().len() > 50);
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
    let md = std::fs::read_to_string(dir.join("sp.md")).unwrap();
    assert!(md.contains("certified beta") && md.contains("our Monte Carlo upper bound"));
    assert!(md.contains("exact verification (rational arithmetic): **proved**"));
    let inspect = roaguard().arg("inspect").arg(&cert).output().unwrap();
    assert!(inspect.status.success());
    assert!(String::from_utf8_lossy(&inspect.stdout).contains("gtm-sp-cubic"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn models_json_lists_every_builtin() {
    let out = roaguard().args(["models", "--json"]).output().unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let arr = v.as_array().unwrap();
    assert!(arr.len() >= 7);
    let sp = arr.iter().find(|m| m["name"] == "gtm-sp-cubic").unwrap();
    assert_eq!(sp["states"], serde_json::json!(["alpha", "q"]));
    assert!(
        sp["trim"]["delta_elev"].as_f64().is_some(),
        "inputs held at trim are listed"
    );
    assert_eq!(sp["eigenvalues"].as_array().unwrap().len(), 2);
}

#[test]
fn bad_input_gets_clear_errors() {
    let out = roaguard()
        .args(["certify", "no-such-model"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no-such-model") && err.contains("gtm-sp-cubic"),
        "{err}"
    );
    let out = roaguard()
        .args(["certify", "gtm-sp-cubic", "--shape", "diag:1,2,3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("3 values"));
    let out = roaguard()
        .args(["simulate", "gtm-sp-cubic", "--dx0", "0.1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = roaguard()
        .args(["certify", "gtm-sp-cubic", "--degree-seed", "cube:1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("norm:C, power:C or fit:C"));
    let out = roaguard()
        .args(["certify", "toy-2d", "--inside-box"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no validity box"));
}

#[test]
fn bench_only_selects_rows_of_the_scaling_family_too() {
    let dir = scratch("bench-only");
    let out_file = dir.join("scaling.md");
    let out = roaguard()
        .args([
            "bench",
            "--scaling",
            "-q",
            "--only",
            "vdp-chain-1:2",
            "--out",
        ])
        .arg(&out_file)
        .output()
        .unwrap();
    assert_success(&out);
    let text = std::fs::read_to_string(&out_file).unwrap();
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("| vdp-chain"))
        .collect();
    assert_eq!(rows.len(), 1, "{text}");
    assert!(rows[0].starts_with("| vdp-chain-1 | 2 | 2 |"), "{text}");
    // A selection that matches nothing is refused before anything runs or is written.
    for args in [&["bench", "--scaling"][..], &["bench"][..]] {
        let none = dir.join("none.md");
        let out = roaguard()
            .args(args)
            .args(["--only", "vdp-chain-9", "--out"])
            .arg(&none)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--only 'vdp-chain-9' selects no row"), "{err}");
        assert!(!none.exists());
    }
    // So is one that `--max-degree` empties (the short period's only row is of degree 6).
    let none = dir.join("none.md");
    let out = roaguard()
        .args(["bench", "--only", "gtm-sp", "--max-degree", "2", "--out"])
        .arg(&none)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--only 'gtm-sp' with --max-degree 2 selects no row")
            && err.contains("gtm-sp-cubic:6"),
        "{err}"
    );
    assert!(!none.exists());
}

#[test]
fn power_seed_starts_the_quartic_from_the_quadratic_level_sets() {
    // `--degree-seed power:1` starts degree 4 from V + V^2, whose level set is the
    // quadratic's: the quartic's first certificate is then at least about as large.
    let dir = scratch("power-seed");
    let rep = dir.join("r.json");
    let out = roaguard()
        .args([
            "certify",
            "gtm-sp-cubic",
            "--degree",
            "4",
            "--max-iter",
            "4",
        ])
        .args(["--degree-seed", "power:1", "--report"])
        .arg(&rep)
        .output()
        .unwrap();
    assert_success(&out);
    let json = read_json(&rep);
    let hist = json["history"].as_array().unwrap();
    let best_quadratic = hist
        .iter()
        .filter(|h| h["degree"] == 2)
        .map(|h| h["beta"].as_f64().unwrap())
        .fold(0.0, f64::max);
    let first_quartic = hist
        .iter()
        .find(|h| h["degree"] == 4)
        .map(|h| h["beta"].as_f64().unwrap())
        .unwrap();
    assert!(
        first_quartic >= 0.95 * best_quadratic,
        "quartic starts at {first_quartic}, the quadratic reached {best_quadratic}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn export_then_certify_from_file_and_simulate() {
    let dir = std::env::temp_dir().join(format!("roaguard-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sp.toml");
    let out = roaguard()
        .args(["models", "export", "gtm-sp-cubic", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(out.status.success());
    let csv = dir.join("traj.csv");
    let out = roaguard()
        .arg("simulate")
        .arg(&file)
        .args(["--dx0", "0.2,0.5", "--t-end", "5", "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    assert_success(&out);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("t,alpha [rad],q [rad/s]"));
    assert!(text.lines().count() > 10);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bound_verify_and_plot_a_committed_certificate() {
    let dir = scratch("cli-bvp");
    let fixture = sp_quartic_fixture();
    let bound = dir.join("bound.json");
    let out = roaguard()
        .args([
            "bound",
            "gtm-sp-cubic",
            "--shape",
            "N1",
            "--sims",
            "2000",
            "--report",
        ])
        .arg(&bound)
        .output()
        .unwrap();
    assert_success(&out);
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&bound).unwrap()).unwrap();
    assert!(j["beta_mc"].as_f64().unwrap() > 1.7617);
    assert_eq!(j["x_div_physical"].as_array().unwrap().len(), 2);

    let out = roaguard().arg("verify").arg(&fixture).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("VERIFIED"), "{text}");

    // A certificate whose gamma was raised (re-encoded, valid CRC) exits non-zero.
    let mut c = roaguard_certifier::certificate::read_certificate(&fixture).unwrap();
    c.gamma *= 1.02;
    let bad = dir.join("raised.cert");
    roaguard_certifier::certificate::write_certificate(&bad, &c).unwrap();
    let out = roaguard().arg("verify").arg(&bad).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("NOT VERIFIED"));

    let svg = dir.join("slice.svg");
    let out = roaguard()
        .arg("plot")
        .arg(&fixture)
        .arg("--bound")
        .arg(&bound)
        .arg("--out")
        .arg(&svg)
        .output()
        .unwrap();
    assert_success(&out);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("divergent initial condition") && text.contains("upper bound"));
    // A bound for another model is refused with the file named.
    let out = roaguard()
        .args(["plot"])
        .arg(&fixture)
        .args(["--model", "gtm-sp-linear", "--bound"])
        .arg(&bound)
        .arg("--out")
        .arg(dir.join("x.svg"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sweep_in_two_shards_assembles_a_certificate_set() {
    let dir = scratch("cli-sweep");
    let run = |extra: &[&str]| {
        let out = roaguard()
            .args([
                "sweep",
                "gtm-sp-cubic",
                "--speeds",
                "40,50",
                "--degree",
                "2",
                "--max-iter",
                "4",
                "--out-dir",
            ])
            .arg(&dir)
            .args(extra)
            .output()
            .unwrap();
        assert_success(&out);
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout)
    };
    let first = run(&["--shard", "1/2"]);
    assert!(first.contains("1 of 2 points not done"), "{first}");
    assert!(!dir.join("gtm-sp-cubic.set").exists());
    let second = run(&["--shard", "2/2"]);
    assert!(second.contains("set written"), "{second}");
    let set = std::fs::read(dir.join("gtm-sp-cubic.set")).unwrap();
    let entries: Vec<_> = roaguard_shared::set::decode_set(&set).unwrap().collect();
    assert_eq!(entries.len(), 2);
    assert_eq!(entries[0].band(), (35.0, 45.0));
    assert_eq!(entries[1].band(), (45.0, 55.0));
    let c40 = roaguard_shared::decode(entries[0].cert).unwrap();
    assert_eq!(c40.model_name.as_str(), "gtm-sp-cubic@40");
    assert!(dir.join("gtm-sp-cubic-sweep.svg").exists());
    // Bad shard and speed specifications are clear errors.
    let out = roaguard()
        .args(["sweep", "gtm-sp-cubic", "--speeds", "40:30:5", "--out-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--speeds"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn certify_resumes_from_a_certificate() {
    let dir = scratch("cli-start");
    let fixture = sp_quartic_fixture();
    let out_cert = dir.join("resumed.cert");
    let out = roaguard()
        .args([
            "certify",
            "gtm-sp-cubic",
            "--degree",
            "4",
            "--max-iter",
            "3",
            "--start",
        ])
        .arg(&fixture)
        .arg("--out")
        .arg(&out_cert)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("resuming from") && err.contains("degrees [4]"),
        "{err}"
    );
    // Starting from a certified V can only keep or improve beta.
    let before = roaguard_certifier::certificate::read_certificate(&fixture).unwrap();
    let after = roaguard_certifier::certificate::read_certificate(&out_cert).unwrap();
    assert!(
        after.beta >= 0.99 * before.beta,
        "{} -> {}",
        before.beta,
        after.beta
    );
    // A higher --degree goes straight on to the next degree up.
    let out = roaguard()
        .args([
            "certify",
            "gtm-sp-cubic",
            "--degree",
            "6",
            "--max-iter",
            "1",
            "--start",
        ])
        .arg(&fixture)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && err.contains("degrees [6]"), "{err}");
    // A certificate of another model, or a degree below the start's, is refused.
    for (model, degree) in [("gtm-sp-linear", "4"), ("gtm-sp-cubic", "2")] {
        let out = roaguard()
            .args(["certify", model, "--degree", degree, "--start"])
            .arg(&fixture)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{model} {degree}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("--start"));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn robust_certify_from_a_model_file_with_uncertain_parameters() {
    let dir = scratch("robust");
    // Export the built-in parametric toy, certify the file robustly, and check the report.
    let file = dir.join("toy.toml");
    let out = roaguard()
        .args(["models", "export", "toy-1d-param", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    assert_success(&out);
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains("[[uncertain]]"), "{text}");
    let rep = dir.join("toy.json");
    let out = roaguard()
        .args(["certify"])
        .arg(&file)
        .args([
            "--degree",
            "2",
            "--max-iter",
            "5",
            "--bound-sims",
            "500",
            "--report",
        ])
        .arg(&rep)
        .output()
        .unwrap();
    assert_success(&out);
    let json = read_json(&rep);
    let beta = json["beta"].as_f64().unwrap();
    assert!((0.64..=2.0 / 3.0).contains(&beta), "{beta}");
    assert_eq!(json["verified"], true);
    let points = json["robust"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 3);
    for p in points {
        // The robust beta holds at every grid point, so it cannot exceed their bounds.
        let mc = p["beta_mc"].as_f64().unwrap();
        assert!(beta <= mc, "robust {beta} above a Monte Carlo bound {mc}");
    }
    // --out-set: one certificate per grid value, each proved exactly at its value, and a
    // set scheduled on theta whose bands cover exactly [0.5, 1.5].
    let set_dir = dir.join("set");
    let out = roaguard()
        .args(["certify"])
        .arg(&file)
        .args(["--degree", "2", "--max-iter", "5", "--out-set"])
        .arg(&set_dir)
        .output()
        .unwrap();
    assert_success(&out);
    for theta in ["0.5", "1", "1.5"] {
        let cert = set_dir.join(format!("toy-1d-param[theta={theta}].cert"));
        let out = roaguard().arg("verify").arg(&cert).output().unwrap();
        assert!(
            out.status.success(),
            "{theta}: {}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    let bytes = std::fs::read(set_dir.join("toy-1d-param.set")).unwrap();
    let bands: Vec<(f64, f64)> = roaguard_shared::set::decode_set(&bytes)
        .unwrap()
        .map(|e| e.band())
        .collect();
    assert_eq!(bands.len(), 3);
    assert_eq!(bands[0], (0.5, 0.75));
    assert_eq!(bands[1], (0.75, 1.25));
    assert!(bands[2].0 == 1.25 && bands[2].1 > 1.5 && bands[2].1 < 1.5 + 1e-12);
    // A robust model's region is not one monitor certificate: --out is refused clearly.
    let out = roaguard()
        .args(["certify"])
        .arg(&file)
        .args(["--out", "x.cert"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--out"));
    // And a fixed-model command refuses it, naming the field.
    let out = roaguard()
        .args(["simulate"])
        .arg(&file)
        .args(["--dx0", "0.1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("uncertain"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A re-encoded certificate with the trim moved (valid CRC) is not verified: `verify`
/// names the field and exits 1 before proving anything; a version 1 file is refused with
/// the command that converts it.
#[test]
fn verify_names_a_field_that_is_not_the_models() {
    let dir = scratch("unbound");
    let bytes = std::fs::read(sp_quartic_fixture()).unwrap();
    let mut c = roaguard_shared::decode(&bytes).unwrap();
    c.trim[0] = 0.433;
    let moved = dir.join("moved.cert");
    std::fs::write(&moved, roaguard_certifier::certificate::to_bytes(&c)).unwrap();
    let out = roaguard().arg("verify").arg(&moved).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("DOES NOT MATCH"), "{stdout}");
    assert!(
        stdout
            .contains("not bound to the model: trim of 'alpha': the certificate says 4.33e-1 rad"),
        "{stdout}"
    );
    assert!(!stdout.contains("proved"), "{stdout}");

    // The same bytes labelled version 1 (CRC recomputed).
    let mut v1 = bytes.clone();
    v1[4] = 1;
    let end = v1.len() - 4;
    let crc = roaguard_shared::crc32(&v1[..end]).to_le_bytes();
    v1[end..].copy_from_slice(&crc);
    let old = dir.join("old.cert");
    std::fs::write(&old, &v1).unwrap();
    let out = roaguard().arg("verify").arg(&old).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("roaguard upgrade"), "{stderr}");
}

/// `roaguard upgrade` converts the committed version 1 file of the short-period quartic
/// into exactly the committed version 2 file, and refuses a version 1 file whose trim was
/// moved.
#[test]
fn upgrade_converts_a_version_1_certificate() {
    let dir = scratch("upgrade");
    let v1 = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures/v1/gtm-sp-cubic-N1-deg4.cert");
    let out_path = dir.join("v2.cert");
    let out = roaguard()
        .arg("upgrade")
        .arg(&v1)
        .arg("--out")
        .arg(&out_path)
        .output()
        .unwrap();
    assert_success(&out);
    assert_eq!(
        std::fs::read(&out_path).unwrap(),
        std::fs::read(sp_quartic_fixture()).unwrap()
    );

    // Moving the trim of the version 1 file (the defect version 2 closes).
    let mut bytes = std::fs::read(&v1).unwrap();
    let c = roaguard_shared::decode(&std::fs::read(sp_quartic_fixture()).unwrap()).unwrap();
    let trim = c.trim[0].to_le_bytes();
    let at = bytes.windows(8).position(|w| w == trim).unwrap();
    bytes[at..at + 8].copy_from_slice(&0.433f64.to_le_bytes());
    let end = bytes.len() - 4;
    let crc = roaguard_shared::crc32(&bytes[..end]).to_le_bytes();
    bytes[end..].copy_from_slice(&crc);
    let moved = dir.join("moved-v1.cert");
    std::fs::write(&moved, &bytes).unwrap();
    let out = roaguard()
        .arg("upgrade")
        .arg(&moved)
        .arg("--out")
        .arg(dir.join("never.cert"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Refused (exit code 1), as a version 2 file or `verify` refuses a file not bound to
    // its model; not bad input.
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("trim of 'alpha'"), "{stderr}");
    assert!(!dir.join("never.cert").exists());
}

/// A version 2 file (version 3 without the model kind): `verify` refuses it with a clear
/// message, and `upgrade` restores the version 3 file byte for byte, with the kind of the
/// model it checks against (a polynomial model, and the exact equations of a
/// non-polynomial built-in).
#[test]
fn upgrade_converts_a_version_2_certificate_with_its_model_kind() {
    let dir = scratch("upgrade-v2");
    let fixtures = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures");
    for name in ["gtm-sp-cubic-N1-deg4.cert", "gtm-design-exact-deg2.cert"] {
        let v3 = std::fs::read(fixtures.join(name)).unwrap();
        let hl = roaguard_shared::HEADER_LEN;
        let payload = &v3[hl..v3.len() - 4];
        let mut v2 = Vec::new();
        v2.extend_from_slice(&v3[..4]);
        v2.extend_from_slice(&2u16.to_le_bytes());
        v2.extend_from_slice(&((payload.len() - 1) as u32).to_le_bytes());
        v2.extend_from_slice(&payload[..payload.len() - 1]);
        let crc = roaguard_shared::crc32(&v2).to_le_bytes();
        v2.extend_from_slice(&crc);
        let old = dir.join(format!("v2-{name}"));
        std::fs::write(&old, &v2).unwrap();
        let out = roaguard().arg("verify").arg(&old).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("format version 2") && stderr.contains("roaguard upgrade"),
            "{stderr}"
        );
        let new = dir.join(format!("v3-{name}"));
        let out = roaguard()
            .arg("upgrade")
            .arg(&old)
            .arg("--out")
            .arg(&new)
            .output()
            .unwrap();
        assert_success(&out);
        assert_eq!(std::fs::read(&new).unwrap(), v3, "{name}");
    }
}

/// Resuming to a higher degree that does worse than the starting certificate keeps the
/// starting certificate (the file it came from is not overwritten by a lower beta).
#[test]
fn a_resumed_run_never_writes_a_lower_beta() {
    let dir = scratch("resume-lower");
    let file = dir.join("sp.cert");
    std::fs::copy(sp_quartic_fixture(), &file).unwrap();
    let before = std::fs::read(&file).unwrap();
    let out = roaguard()
        .args([
            "certify",
            "gtm-sp-cubic",
            "--degree",
            "6",
            "--max-iter",
            "1",
            "--start",
        ])
        .arg(&file)
        .arg("--out")
        .arg(&file)
        .output()
        .unwrap();
    assert_success(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    // One sextic iteration from the quartic lands below it (measured: 1.7546 < 1.7617).
    assert!(
        stdout.contains("result: the starting certificate"),
        "{stdout}"
    );
    assert_eq!(std::fs::read(&file).unwrap(), before);
}

/// A two-state model file with the given right-hand sides (dimensionless, shape I).
fn two_state_model(dir: &std::path::Path, name: &str, x1: &str, x2: &str) -> std::path::PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "format = 1\nname = \"{name}\"\n[[states]]\nname = \"x1\"\ntrim = 0.0\n[[states]]\nname = \"x2\"\ntrim = 0.0\n[dynamics]\nx1 = \"{x1}\"\nx2 = \"{x2}\"\n[[shapes]]\nname = \"I\"\ndiag = [1.0, 1.0]\n"
        ),
    )
    .unwrap();
    path
}

/// Every bad input of the defect report exits with code 2 and a message that names the
/// value, before any SDP is solved (these ran for minutes, panicked or exited 1 before).
#[test]
fn bad_input_exits_2_before_any_work() {
    let dir = scratch("bad-input");
    let file =
        |name: &str, x1: &str, x2: &str| two_state_model(&dir, name, x1, x2).display().to_string();
    let vdp = file("vdp", "x2", "-x1 - x2 + x1^2*x2");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--degree".into(),
                "2".into(),
                "--bisect-tol".into(),
                "2".into(),
            ],
            "--bisect-tol",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--bisect-tol".into(),
                "0.6".into(),
            ],
            "--bisect-tol",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--bisect-tol".into(),
                "nan".into(),
            ],
            "got NaN",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--bisect-tol".into(),
                "0".into(),
            ],
            "--bisect-tol",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--bisect-tol".into(),
                "1e-20".into(),
            ],
            "got 1e-20",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--degree".into(),
                "4".into(),
                "--s2-extra".into(),
                "100".into(),
                "--max-iter".into(),
                "1".into(),
            ],
            "--s2-extra",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--v-step-backoff".into(),
                "2".into(),
            ],
            "--v-step-backoff",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--solver-tol".into(),
                "nan".into(),
            ],
            "--solver-tol",
        ),
        (
            vec!["certify".into(), vdp.clone(), "--grid".into(), "4".into()],
            "--grid applies",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--union".into(),
                "002".into(),
            ],
            "GTM short period",
        ),
        (
            vec![
                "certify".into(),
                vdp.clone(),
                "--shape".into(),
                "matrix:1,2;2,1".into(),
            ],
            "not positive definite",
        ),
        (
            vec![
                "certify".into(),
                file("deg40", "-x1 + x2^40", "-x2"),
                "--degree".into(),
                "2".into(),
            ],
            "degree 40",
        ),
        (
            vec!["certify".into(), file("unstable", "x1", "-x2")],
            "not exponentially stable",
        ),
        (
            vec!["certify".into(), file("saddle", "x1", "-x2 - x1")],
            "not exponentially stable",
        ),
        (
            vec!["certify".into(), file("centre", "x2", "-x1")],
            "not exponentially stable",
        ),
        (
            vec!["certify".into(), file("zero", "0", "0")],
            "not exponentially stable",
        ),
        (
            vec!["bound".into(), file("unstable-b", "x1", "-x2")],
            "not exponentially stable",
        ),
        (
            vec!["bound".into(), file("offset", "-x1 + 0.1", "-x2")],
            "not an equilibrium",
        ),
        (
            vec!["bound".into(), vdp.clone(), "--t-end".into(), "0".into()],
            "--t-end",
        ),
        (
            vec!["bound".into(), vdp.clone(), "--t-end".into(), "nan".into()],
            "--t-end",
        ),
        (
            vec![
                "simulate".into(),
                vdp.clone(),
                "--dx0".into(),
                "nan,0".into(),
            ],
            "finite",
        ),
    ];
    for (args, says) in cases {
        let out = roaguard().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: expected '{says}' in: {err}");
        assert!(
            !err.contains("iteration"),
            "{args:?} started solving: {err}"
        );
    }
    // A duplicate state name, a typo'd field, a NaN trim and an over-long name fail when
    // the file is read.
    let text = std::fs::read_to_string(&vdp).unwrap();
    for (from, to, says) in [
        ("name = \"x2\"", "name = \"x1\"", "used twice"),
        (
            "trim = 0.0\n[[states]]",
            "trim = 0.0\nvaild = [-1.0, 1.0]\n[[states]]",
            "unknown field `vaild`",
        ),
        ("trim = 0.0", "trim = nan", "finite number"),
        (
            "name = \"vdp\"",
            "name = \"a-model-name-longer-than-32-bytes\"",
            "1 to 32 bytes",
        ),
    ] {
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, text.replacen(from, to, 1)).unwrap();
        let out = roaguard().arg("certify").arg(&bad).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains(says), "{to}: {err}");
    }
    // plot with a model the certificate is not for names both.
    let out = roaguard()
        .arg("plot")
        .arg(sp_quartic_fixture())
        .args(["--model", "gtm-long", "--out"])
        .arg(dir.join("x.svg"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("not bound to model 'gtm-long'"), "{err}");
}

/// A two-variable envelope (trim speed x flight-path angle of the GTM short period): one
/// certificate per grid point, a version-2 set of nearest-grid-point cells, a heat map; the
/// monitor's set gives each cell its own certificate's verdicts bit for bit, at states inside
/// and outside that certificate, and refuses scheduling points off the grid.
#[test]
fn two_variable_envelope_sweep_and_its_set() {
    use roaguard_monitor::{Monitor, ScheduledSet, Verdict};
    let dir = scratch("cli-envelope");
    let out = roaguard()
        .args(["-q", "sweep", "gtm-sp-cubic", "--speeds", "40,50"])
        .args([
            "--second",
            "fpa=-2,2",
            "--degree",
            "2",
            "--max-iter",
            "4",
            "--out-dir",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert_success(&out);
    let svg = std::fs::read_to_string(dir.join("gtm-sp-cubic-sweep.svg")).unwrap();
    assert!(svg.contains("flight-path angle"));
    let bytes = std::fs::read(dir.join("gtm-sp-cubic.set")).unwrap();
    let entries: Vec<_> = roaguard_shared::set::decode_set(&bytes).unwrap().collect();
    assert_eq!(entries.len(), 4);
    let set: ScheduledSet<8> = ScheduledSet::load_unverified(&bytes).unwrap();
    assert_eq!(set.dims(), 2);
    // Speed-major: (40, -2), (40, 2), (50, -2), (50, 2); cells split halfway (45 m/s, 0 deg).
    let grid = [(40.0, -2.0), (40.0, 2.0), (50.0, -2.0), (50.0, 2.0)];
    for (e, (v, g)) in entries.iter().zip(grid) {
        let c = roaguard_shared::decode(e.cert).unwrap();
        assert_eq!(c.model_name.as_str(), format!("gtm-sp-cubic@{v}[fpa={g}]"));
        assert!(e.cell[0].0 < v && v < e.cell[0].1 && e.cell[1].0 < g && g < e.cell[1].1);
        let own = Monitor::load_unverified(e.cert).unwrap();
        let trim = [c.trim[0], c.trim[1]];
        // A state inside this certificate's set, and one outside it (along alpha).
        let inside = [trim[0] + 0.02, trim[1]];
        let outside = (1..200)
            .map(|k| [trim[0] + 0.01 * k as f64, trim[1]])
            .find(|x| own.check(x).verdict == Verdict::Outside)
            .unwrap();
        for s in [[v, g], [v + 4.0, g + 1.5], [v - 4.0, g - 1.5]] {
            assert_eq!(set.check_at(&s, &inside), own.check(&inside), "{s:?}");
            assert_eq!(set.check_at(&s, &outside), own.check(&outside), "{s:?}");
        }
        assert_eq!(own.check(&inside).verdict, Verdict::Inside);
    }
    for off in [[34.0, 0.0], [56.0, 0.0], [45.0, -4.5], [45.0, 4.5]] {
        assert_eq!(
            set.check_at(&off, &[0.05, 0.0]).verdict,
            Verdict::OutOfValidity,
            "{off:?}"
        );
    }
    // An unknown second variable, and a model that cannot be trimmed in it, are clear
    // errors before any work.
    for (model, second, says) in [
        ("gtm-sp-cubic", "mass=1,2", "no scheduling variable 'mass'"),
        ("gtm-design", "fpa=0,2", "gtm-design@"),
    ] {
        let out = roaguard()
            .args([
                "sweep",
                model,
                "--speeds",
                "150,160",
                "--second",
                second,
                "--out-dir",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains(says));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A model file with `field = "exact"` is certified for its own equations; a function the
/// expander does not support, a division by a quantity that crosses zero on the box, or a
/// field without an equilibrium near its guess are clear errors with exit code 2.
#[test]
fn exact_model_files_certify_and_bad_ones_are_refused_by_name() {
    let good = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/models/damped-pendulum-exact.toml");
    let dir = scratch("exact");
    let rep = dir.join("pend.json");
    let out = roaguard()
        .args([
            "certify",
            good.to_str().unwrap(),
            "--degree",
            "2",
            "--report",
        ])
        .arg(&rep)
        .output()
        .unwrap();
    assert_success(&out);
    let j = read_json(&rep);
    let beta = j["beta"].as_f64().unwrap();
    let taylor = j["exact"]["beta_taylor"].as_f64().unwrap();
    assert!(beta > 0.0 && beta <= taylor, "beta {beta}, Taylor {taylor}");
    assert!(j["exact"]["region_box"].is_array());
    let text = std::fs::read_to_string(&good).unwrap();
    for (from, to, says) in [
        (
            "-sin(theta)",
            "-sinh(theta)",
            "the function 'sinh' is not supported",
        ),
        (
            "-sin(theta) - 0.5*omega",
            "-sin(theta) - 0.5*omega + theta^2/(theta - 2)",
            "the term theta^2/(theta - 2): division by a quantity",
        ),
        (
            "-sin(theta) - 0.5*omega",
            "1 + omega^2",
            "no equilibrium found",
        ),
    ] {
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, text.replace(from, to)).unwrap();
        let out = roaguard()
            .args(["certify", bad.to_str().unwrap(), "--degree", "2"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains(says), "{to}: {err}");
    }
}

/// Runs `roaguard ARGS` with standard output a pipe whose reader has already gone (as
/// under `roaguard ... | head`), standard error captured.
fn run_into_closed_pipe(args: &[&str]) -> std::process::Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    roaguard()
        .args(args)
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap()
}

#[test]
fn a_reader_that_goes_away_ends_no_command_in_a_panic_and_loses_no_file() {
    let out = run_into_closed_pipe(&["models"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "models: {stderr}");
    assert!(!stderr.contains("panicked"), "models: {stderr}");

    let dir = scratch("closed-stdout");
    let cert = dir.join("sp.cert");
    let cert_arg = cert.to_str().unwrap();
    let out = run_into_closed_pipe(&[
        "certify",
        "gtm-sp-cubic",
        "--degree",
        "2",
        "--max-iter",
        "4",
        "--bound-sims",
        "0",
        "--out",
        cert_arg,
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "certify: {stderr}");
    assert!(!stderr.contains("panicked"), "certify: {stderr}");
    let out = roaguard().args(["inspect", cert_arg]).output().unwrap();
    assert_success(&out);

    let out = run_into_closed_pipe(&["inspect", cert_arg]);
    assert!(out.status.success() && !String::from_utf8_lossy(&out.stderr).contains("panicked"));
    std::fs::remove_dir_all(&dir).ok();
}
