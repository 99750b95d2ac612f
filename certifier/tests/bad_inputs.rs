//! Inputs that once panicked, hung, read a device, dropped rows or replaced a device node:
//! each is now a clear error with exit code 2 (bad input) or 1 (refused), quickly, and
//! nothing is written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn roaguard() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roaguard"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("roaguard-bad-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

/// Runs `cmd`, which must end within `limit` (else it is killed and the test fails), and
/// returns its output.
fn run_within(cmd: &mut Command, limit: Duration) -> Output {
    let start = Instant::now();
    let mut child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().ok();
            panic!("{cmd:?} ran past {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// `cmd` exits with `code` within 60 s, printing nothing on standard output, and its
/// standard error contains `says`.
fn expect(cmd: &mut Command, code: i32, says: &str) -> String {
    let out = run_within(cmd, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(code), "{cmd:?}: {stderr}");
    assert!(
        stderr.contains(says),
        "{cmd:?}: expected '{says}' in: {stderr}"
    );
    assert!(
        out.stdout.is_empty(),
        "{cmd:?} printed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    stderr
}

/// Runs `cmd`, which must succeed (else the test fails with its standard error and output).
fn succeeds(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    out
}

/// The certificate file of `c`.
fn file_bytes(c: &roaguard_shared::Certificate) -> Vec<u8> {
    let mut buf = vec![0u8; 1 << 16];
    let len = roaguard_shared::encode(c, &mut buf).unwrap();
    buf.truncate(len);
    buf
}

/// `roaguard sweep gtm-sp-cubic` at degree 2 into `dir`, with the grid flags `grid`.
fn sweep_sp(dir: &Path, grid: &[&str]) {
    succeeds(
        roaguard()
            .args(["sweep", "gtm-sp-cubic", "--degree", "2", "-q"])
            .args(grid)
            .arg("--out-dir")
            .arg(dir),
    );
}

#[test]
fn trim_speeds_without_an_equilibrium_are_errors_not_panics() {
    for spec in [
        "gtm-sp-cubic@1e6",
        "gtm-sp-cubic@0.0001",
        "gtm-sp-cubic@1e308",
        "gtm-long@1e308",
        "gtm-design@1e308",
    ] {
        expect(roaguard().args(["models", spec]), 2, "has no trim at speed");
    }
    expect(
        roaguard().args(["simulate", "gtm-sp-cubic@1e308", "--x0", "0.1,0"]),
        2,
        "has no trim at speed",
    );
    let dir = scratch("speeds");
    expect(
        roaguard()
            .args(["sweep", "gtm-sp-cubic", "--speeds", "40,1e308", "--out-dir"])
            .arg(&dir),
        2,
        "or no trim there",
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A one-state model file whose dynamics are `expr`.
fn model_file(dir: &Path, name: &str, field: &str, expr: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let exact = if field == "exact" {
        "field = \"exact\"\n"
    } else {
        ""
    };
    let text = format!(
        "format = 1\nname = \"{name}\"\n{exact}[[states]]\nname = \"x\"\ntrim = 0.0\nvalid = [-1.0, 1.0]\n[dynamics]\nx = \"{expr}\"\n[[shapes]]\nname = \"I\"\nmatrix = [[1.0]]\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn deeply_nested_expressions_are_refused_not_a_stack_overflow() {
    let dir = scratch("nesting");
    let parens = format!("{}-x{}", "(".repeat(10_000), ")".repeat(10_000));
    let minus = format!("{}x", "-".repeat(100_000));
    let sines = format!("-{}x{}", "sin(".repeat(3_000), ")".repeat(3_000));
    // Short enough for the length cap of exact expressions, too deep for the parser.
    let parens_100 = format!("{}-x{}", "(".repeat(100), ")".repeat(100));
    let sines_100 = format!("-{}x{}", "sin(".repeat(100), ")".repeat(100));
    for (name, field, expr) in [
        ("parens", "polynomial", parens.as_str()),
        ("minus", "polynomial", minus.as_str()),
        ("parens-exact", "exact", parens_100.as_str()),
        ("sines", "exact", sines_100.as_str()),
    ] {
        let file = model_file(&dir, name, field, expr);
        expect(
            roaguard().arg("certify").arg(&file).arg("-q"),
            2,
            "nested more than 64 levels",
        );
    }
    // Long expressions are refused by their length, not parsed into a deep tree.
    for (name, expr) in [("parens-long", &parens), ("sines-long", &sines)] {
        let file = model_file(&dir, name, "exact", expr);
        expect(
            roaguard().arg("certify").arg(&file).arg("-q"),
            2,
            "characters; at most",
        );
    }
    let long = vec!["x"; 3_000].join(" - ");
    let file = model_file(&dir, "long", "exact", &long);
    expect(
        roaguard().arg("certify").arg(&file).arg("-q"),
        2,
        "characters; at most",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn model_names_are_names_and_devices_are_not_read() {
    let dir = scratch("names");
    // A model file may not call its model by a path ...
    let file = model_file(&dir, "ok", "polynomial", "-x");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("name = \"ok\"", "name = \"/dev/zero\"");
    std::fs::write(&file, text).unwrap();
    expect(
        roaguard().arg("certify").arg(&file).arg("-q"),
        2,
        "it is a name, not a path",
    );
    // ... and a certificate that names one is not opened as a file by `verify`.
    let bytes = std::fs::read(fixture("gtm-sp-cubic-N1-deg4.cert")).unwrap();
    let mut c = roaguard_shared::decode(&bytes).unwrap();
    c.model_name = heapless::String::try_from("/dev/zero").unwrap();
    let named = dir.join("named.cert");
    std::fs::write(&named, file_bytes(&c)).unwrap();
    expect(roaguard().arg("verify").arg(&named), 2, "pass --model FILE");
    // Devices and folders are refused as inputs.
    for input in ["/dev/zero", "/tmp"] {
        expect(roaguard().args(["verify", input]), 2, "not a regular file");
        expect(roaguard().args(["models", input]), 2, "not a regular file");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn outputs_that_are_not_regular_files_are_never_replaced() {
    let dir = scratch("outputs");
    let fifo = dir.join("pipe");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let sub = dir.join("folder");
    std::fs::create_dir_all(&sub).unwrap();
    for target in [&fifo, &sub] {
        for flag in ["--out", "--report", "--plot"] {
            expect(
                roaguard()
                    .args(["certify", "gtm-sp-cubic", "--degree", "2", "-q", flag])
                    .arg(target),
                2,
                "is not a regular file",
            );
        }
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(std::fs::metadata(&sub).unwrap().is_dir());
    std::fs::remove_dir_all(&dir).ok();
}

/// `check` of the quartic fixture on the rows `text`.
fn check_rows(dir: &Path, name: &str, text: &[u8]) -> Command {
    let states = dir.join(name);
    std::fs::write(&states, text).unwrap();
    let mut cmd = roaguard();
    cmd.arg("check")
        .arg(fixture("gtm-sp-cubic-N1-deg4.cert"))
        .arg("--digest")
        .arg(fixture_digest())
        .arg("--states")
        .arg(&states);
    cmd
}

/// The fixture's certificate digest, as `verify` prints it.
fn fixture_digest() -> String {
    let bytes = std::fs::read(fixture("gtm-sp-cubic-N1-deg4.cert")).unwrap();
    format!("{:016x}", roaguard_shared::certificate_digest(&bytes))
}

#[test]
fn check_refuses_rows_it_would_drop_or_shift() {
    let dir = scratch("rows");
    for (name, text, says) in [
        (
            "bom.csv",
            &b"\xef\xbb\xbf0.7,0.5\n0.05,0\n"[..],
            "byte-order mark",
        ),
        (
            "header.csv",
            b"speed,rate\n0.7,0.5\n",
            "nor a header naming the states",
        ),
        ("garbage.csv", b"0.7,x\n0.05,0\n", "line 1, field 2"),
        ("short.csv", b"0.05,0\n0.7\n", "line 2: 1 fields"),
        ("trailing.csv", b"0.05,0,\n", "line 1: 3 fields"),
        ("semicolon.csv", b"0.05;0\n", "line 1: 1 fields"),
        ("empty-field.csv", b"0.05,\n", "line 1, field 2: empty"),
        ("long.csv", b"0.05,0,1\n", "line 1: 3 fields"),
    ] {
        expect(&mut check_rows(&dir, name, text), 2, says);
    }
    // A header that names the states is read as one; `--names` prints words.
    let out = check_rows(&dir, "named.csv", b"alpha,q\n0.05,0\n0.7,0.5\n")
        .arg("--names")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let verdicts: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(verdicts, ["INSIDE", "OUTSIDE"], "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Every field of a set's entry edited (both CRCs recomputed): `verify`, `check` (proving
/// first, or pinned to the set's digest) and the pinned set loader refuse the set.
#[test]
fn an_edited_entry_of_a_set_is_refused_everywhere() {
    use roaguard_monitor::ScheduledSet;
    let dir = scratch("sets");
    sweep_sp(&dir, &["--speeds", "40,50"]);
    let set_path = dir.join("gtm-sp-cubic.set");
    let bytes = std::fs::read(&set_path).unwrap();
    let digest = roaguard_shared::certificate_digest(&bytes);
    let states = dir.join("states.csv");
    std::fs::write(&states, "40,0.05,0\n").unwrap();
    let proved = succeeds(roaguard().arg("verify").arg(&set_path));
    assert!(String::from_utf8_lossy(&proved.stdout).contains(&format!("{digest:016x}")));
    assert!(ScheduledSet::<4>::load_pinned(&bytes, digest).is_ok());
    type Entry = (Vec<(f64, f64)>, Vec<u8>);
    let entries: Vec<Entry> = roaguard_shared::set::decode_set(&bytes)
        .unwrap()
        .map(|e| (e.cell[..e.dims].to_vec(), e.cert.to_vec()))
        .collect();
    type Edit = fn(&mut roaguard_shared::Certificate);
    let edits: [(&str, Edit); 8] = [
        ("gamma x10", |c| c.gamma *= 10.0),
        ("beta x10", |c| c.beta *= 10.0),
        ("T x1e-300", |c| {
            c.transform.iter_mut().for_each(|t| *t *= 1e-300)
        }),
        ("trim moved", |c| c.trim[0] += 0.01),
        ("V coefficient", |c| c.v_coeffs[0] *= 0.5),
        ("shape", |c| c.shape.iter_mut().for_each(|t| *t *= 0.1)),
        ("box widened", |c| c.validity_hi[0] += 1.0),
        ("model renamed", |c| {
            c.model_name = heapless::String::try_from("gtm-sp-cubic@60").unwrap()
        }),
    ];
    for (what, edit) in edits {
        let mut c = roaguard_shared::decode(&entries[0].1).unwrap();
        edit(&mut c);
        let edited_entry = file_bytes(&c);
        let cells: Vec<roaguard_shared::set::CellEntry> = entries
            .iter()
            .enumerate()
            .map(|(k, (cell, cert))| {
                let cert: &[u8] = if k == 0 { &edited_entry } else { cert };
                (cell.as_slice(), cert)
            })
            .collect();
        let mut set = vec![0u8; 1 << 17];
        let n = roaguard_shared::set::encode_set_cells(1, &cells, &mut set).unwrap();
        let edited = dir.join("edited.set");
        std::fs::write(&edited, &set[..n]).unwrap();
        let v = roaguard().arg("verify").arg(&edited).output().unwrap();
        assert_eq!(v.status.code(), Some(1), "verify, {what}");
        for pinned in [None, Some(format!("{digest:016x}"))] {
            let mut cmd = roaguard();
            cmd.arg("check").arg(&edited).arg("--states").arg(&states);
            if let Some(d) = &pinned {
                cmd.arg("--digest").arg(d);
            }
            let out = cmd.output().unwrap();
            assert_eq!(out.status.code(), Some(1), "check {pinned:?}, {what}");
            assert!(
                out.stdout.is_empty(),
                "check {pinned:?} printed verdicts, {what}"
            );
        }
        assert!(
            ScheduledSet::<4>::load_pinned(&set[..n], digest).is_err(),
            "load_pinned, {what}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The fingerprint covers the model's side constraints: a certificate of the same field
/// without them (whose set reaches where the constraint fails) is not bound to the model
/// that has them, and `verify` refuses it.
#[test]
fn side_constraints_are_in_the_fingerprint() {
    let dir = scratch("sides");
    let free = model_file(&dir, "cubic", "polynomial", "-x - x^3");
    let constrained = dir.join("cubic-side.toml");
    let text = std::fs::read_to_string(&free).unwrap()
        + "[[side]]\nname = \"x above -1.95\"\nexpr = \"x + 1.95\"\n";
    std::fs::write(&constrained, text).unwrap();
    let fingerprint = |file: &Path| {
        let out = succeeds(roaguard().args(["models", "--json"]).arg(file));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v[0]["fingerprint"].as_str().unwrap().to_string()
    };
    assert_ne!(fingerprint(&free), fingerprint(&constrained));
    let cert = dir.join("free.cert");
    succeeds(
        roaguard()
            .args(["certify", "--degree", "2", "-q"])
            .arg(&free)
            .arg("--out")
            .arg(&cert),
    );
    succeeds(
        roaguard()
            .arg("verify")
            .arg(&cert)
            .arg("--model")
            .arg(&free),
    );
    let refused = roaguard()
        .arg("verify")
        .arg(&cert)
        .arg("--model")
        .arg(&constrained)
        .output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(1));
    let said = String::from_utf8_lossy(&refused.stdout);
    assert!(said.contains("DOES NOT MATCH"), "{said}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A user model whose certified set, left alone, reaches outside its validity box: the
/// summary, the report and `inspect` say so; with `--inside-box` the set is proved to stay
/// inside, and the summary and report say that.
#[test]
fn a_certificate_says_where_it_holds() {
    let dir = scratch("where");
    let file = model_file(&dir, "narrow", "polynomial", "-x + x^3");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("valid = [-1.0, 1.0]", "valid = [-0.5, 0.5]");
    std::fs::write(&file, text).unwrap();
    for (inside_box, says) in [
        (
            false,
            "is NOT inside the validity box (it reaches outside: x",
        ),
        (true, "lies inside the validity box (proved)"),
    ] {
        let (cert, report) = (dir.join("n.cert"), dir.join("n.json"));
        let mut cmd = roaguard();
        cmd.args(["certify", "--degree", "2", "-q"])
            .arg(&file)
            .arg("--out")
            .arg(&cert)
            .arg("--report")
            .arg(&report);
        if inside_box {
            cmd.arg("--inside-box");
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary = String::from_utf8_lossy(&out.stdout);
        assert!(summary.contains(says), "{summary}");
        let rep: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        assert_eq!(
            rep["inside_box"]["inside"],
            serde_json::Value::Bool(inside_box)
        );
        let shown = roaguard().arg("inspect").arg(&cert).output().unwrap();
        let shown = String::from_utf8_lossy(&shown.stdout);
        let beyond = shown.contains("reaches outside the box (x");
        assert_eq!(beyond, !inside_box, "{shown}");
        let verified = roaguard()
            .arg("verify")
            .arg(&cert)
            .arg("--model")
            .arg(&file)
            .output()
            .unwrap();
        assert!(String::from_utf8_lossy(&verified.stdout).contains(says));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A refusal is exit code 1 however it is found: an exact-equation certificate whose box was
/// widened, as a polynomial certificate whose trim was moved.
#[test]
fn refusals_exit_1_for_every_kind_of_certificate() {
    let dir = scratch("refusals");
    for (fixture_name, edit) in [
        (
            "gtm-design-exact-deg2.cert",
            (|c: &mut roaguard_shared::Certificate| {
                c.validity_hi
                    .iter_mut()
                    .zip(c.validity_lo.iter_mut())
                    .for_each(|(hi, lo)| {
                        let w = *hi - *lo;
                        *hi += w;
                        *lo -= w;
                    })
            }) as fn(&mut roaguard_shared::Certificate),
        ),
        ("gtm-sp-cubic-N1-deg4.cert", |c| c.trim[0] += 0.01),
    ] {
        let mut c =
            roaguard_shared::decode(&std::fs::read(fixture(fixture_name)).unwrap()).unwrap();
        edit(&mut c);
        let edited = dir.join(fixture_name);
        std::fs::write(&edited, file_bytes(&c)).unwrap();
        let out = run_within(
            roaguard().arg("verify").arg(&edited),
            Duration::from_secs(120),
        );
        assert_eq!(
            out.status.code(),
            Some(1),
            "{fixture_name}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The lesser findings: each message names what the user typed or the file said.
#[test]
fn messages_name_the_flag_the_model_and_the_value() {
    let dir = scratch("messages");
    // Built-in models of every kind are described, not called unknown.
    for (name, says) in [
        ("gtm-design-exact", "non-polynomial field"),
        ("rcam-sp-xcg", "uncertain: xcg"),
    ] {
        let out = roaguard().args(["models", name]).output().unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            String::from_utf8_lossy(&out.stdout).contains(says),
            "{name}"
        );
    }
    expect(
        roaguard().args(["certify", "gtm-sp-cubic", "--stall-tol", "2"]),
        2,
        "--stall-tol (stall_rel_tol) must be in [0, 0.5], got 2",
    );
    // A bench option out of range is refused before the first row runs.
    expect(
        roaguard()
            .args([
                "bench",
                "--only",
                "gtm-design:2",
                "--compare-solvers",
                "0",
                "--out",
            ])
            .arg(dir.join("bench.md")),
        2,
        "--compare-solvers must be at least 1",
    );
    assert!(!dir.join("bench.md").exists());
    // Two shapes of one name in a model file; a model's own unusable shape is the model's.
    let file = model_file(&dir, "shapes", "polynomial", "-x");
    let twice =
        std::fs::read_to_string(&file).unwrap() + "[[shapes]]\nname = \"I\"\nmatrix = [[2.0]]\n";
    let twice_file = dir.join("twice.toml");
    std::fs::write(&twice_file, twice).unwrap();
    expect(
        roaguard().arg("certify").arg(&twice_file),
        2,
        "shape 'I' is listed twice",
    );
    let bad = std::fs::read_to_string(&file)
        .unwrap()
        .replace("matrix = [[1.0]]", "matrix = [[-1.0]]");
    let bad_file = dir.join("bad-shape.toml");
    std::fs::write(&bad_file, bad).unwrap();
    let said = expect(
        roaguard().arg("certify").arg(&bad_file),
        2,
        "model 'shapes': shape 'I'",
    );
    assert!(!said.contains("--shape"), "{said}");
    expect(
        roaguard()
            .args(["sweep", "gtm-sp-cubic", "--speeds", "40,45,40", "--out-dir"])
            .arg(dir.join("sweep")),
        2,
        "the value 40 is given twice",
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `codegen` pins the file's digest in the module it writes, so it proves the file first: an
/// edited certificate gets no code.
#[test]
fn codegen_writes_code_only_for_a_proved_file() {
    let dir = scratch("codegen");
    let good = fixture("gtm-sp-cubic-N1-deg4.cert");
    let out = succeeds(roaguard().arg("codegen").arg(&good).arg("-q"));
    let code = String::from_utf8_lossy(&out.stdout);
    assert!(
        code.contains(&format!("CERT_DIGEST: u64 = 0x{}", fixture_digest())),
        "{code}"
    );
    let mut c = roaguard_shared::decode(&std::fs::read(&good).unwrap()).unwrap();
    c.gamma *= 10.0;
    let edited = dir.join("edited.cert");
    std::fs::write(&edited, file_bytes(&c)).unwrap();
    let rs = dir.join("v.rs");
    expect(
        roaguard().arg("codegen").arg(&edited).arg("--out").arg(&rs),
        1,
        "NOT VERIFIED",
    );
    assert!(!rs.exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// A two-variable set proves, including the entries at the nominal trim speed, whose model
/// names carry only the second variable (`gtm-sp-cubic[fpa=2]`).
#[test]
fn a_two_variable_set_verifies_at_every_point() {
    let dir = scratch("envelope");
    sweep_sp(&dir, &["--speeds", "40,45", "--second", "fpa=0,2"]);
    let out = succeeds(roaguard().arg("verify").arg(dir.join("gtm-sp-cubic.set")));
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("model gtm-sp-cubic[fpa=2], VERIFIED"),
        "{said}"
    );
    assert!(
        said.contains("certificate set of 4 entries, VERIFIED"),
        "{said}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
