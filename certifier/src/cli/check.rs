//! `roaguard check`: the flight monitor's verdicts for states read from a CSV file, as a
//! host-side harness sees them (hardware-in-the-loop replays, cross-checks of the Rust, C
//! and Python interfaces), for one certificate or for a certificate set (a sweep's, whose
//! rows then start with the scheduling variables).

use super::EXIT_REFUSED;
use clap::Args;
use roaguard_monitor::{Check, Monitor, ScheduledSet, SetLoadError, Verdict};
use roaguard_shared::CertError;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct CheckArgs {
    /// Certificate file, or certificate set file (`roaguard sweep` writes them).
    file: PathBuf,
    /// States to check, one per line, in physical units, comma-separated, one value per
    /// state. A first line that names the states (`alpha,q`) is a header; any other line
    /// that is not exactly one number per state is an error naming its line. For a set,
    /// each row starts with the scheduling variables (trim speed, then the second variable).
    #[arg(long)]
    states: PathBuf,
    /// The model fingerprint the certificate must be bound to (hex, as `roaguard models`
    /// prints it), as flight software checks it.
    #[arg(long, value_parser = parse_hex)]
    fingerprint: Option<u64>,
    /// The certificate (or set) digest `roaguard verify` printed for the file: the file is
    /// then loaded only if it is that one, as flight software loads it. Without it the file
    /// is proved first (as `verify` does) and refused unless it verifies.
    #[arg(long, value_parser = parse_hex)]
    digest: Option<u64>,
    /// Without `--digest`: the model file to prove the certificate against (default: the
    /// built-in model it names).
    #[arg(long)]
    model: Option<String>,
    /// Single-precision evaluation (`check_f32`).
    #[arg(long)]
    f32: bool,
    /// Print each verdict as a word (INSIDE, OUTSIDE, OUT_OF_VALIDITY, INVALID) instead of
    /// its code.
    #[arg(long)]
    names: bool,
    /// Output CSV (default: standard output): `verdict,v_ratio,p_ratio` per state, the
    /// verdict as the C ABI's code (0 invalid, 1 inside, 2 outside, 3 out of validity), the
    /// ratios in shortest round-trip form.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn parse_hex(s: &str) -> Result<u64, String> {
    u64::from_str_radix(s.trim_start_matches("0x"), 16)
        .map_err(|_| format!("'{s}' is not a hexadecimal fingerprint"))
}

/// What checks the rows: one monitor, or a set (with its number of scheduling variables).
enum Checker {
    One(Box<Monitor>),
    Set(Box<ScheduledSet<64>>),
}

pub fn cmd_check(a: CheckArgs) -> Result<ExitCode, String> {
    let bytes = roaguard_certifier::certificate::read_certificate_bytes(&a.file)?;
    let is_set = bytes.starts_with(&roaguard_shared::set::SET_MAGIC);
    if is_set && a.fingerprint.is_some() {
        return Err("--fingerprint applies to one certificate, not a set".into());
    }
    let file = a.file.display();
    // Without a pinned digest, the file is proved first, so that no edited claim is used.
    if a.digest.is_none() && !prove_first(&a.file, &bytes, is_set, a.model.as_deref())? {
        return Ok(ExitCode::from(EXIT_REFUSED));
    }
    let checker = if is_set {
        let set = match a.digest {
            Some(d) => ScheduledSet::<64>::load_pinned(&bytes, d),
            None => ScheduledSet::<64>::load_unverified(&bytes),
        }
        .map_err(|e| match e {
            SetLoadError::File(CertError::DigestMismatch) => None,
            e => Some(format!(
                "{file}: not a loadable certificate set (at most 64 certificates): {e}"
            )),
        });
        let set = match set {
            Ok(set) => set,
            Err(Some(e)) => return Err(e),
            Err(None) => {
                log::error!("{file}: {}; no verdicts", CertError::DigestMismatch);
                return Ok(ExitCode::from(EXIT_REFUSED));
            }
        };
        Checker::Set(Box::new(set))
    } else {
        let loaded = match (a.fingerprint, a.digest) {
            (Some(fp), Some(d)) => Monitor::load_pinned(&bytes, fp, d),
            (None, Some(d)) => roaguard_shared::check_digest(&bytes, d)
                .map_err(roaguard_monitor::LoadError::from)
                .and_then(|()| Monitor::load_unverified(&bytes)),
            (Some(fp), None) => Monitor::load_for_model_unverified(&bytes, fp),
            (None, None) => Monitor::load_unverified(&bytes),
        };
        let m = match loaded {
            Ok(m) => m,
            Err(roaguard_monitor::LoadError::Certificate(
                e @ (CertError::DigestMismatch | CertError::ModelMismatch),
            )) => {
                log::error!("{file}: {e}; no verdicts");
                return Ok(ExitCode::from(EXIT_REFUSED));
            }
            Err(e) => return Err(format!("{file}: {}", e.message())),
        };
        log::info!(
            "{file}: {} states, about the {}",
            m.dim(),
            m.model_kind().describe()
        );
        Checker::One(Box::new(m))
    };
    let state_names = state_names(&bytes);
    let text = roaguard_models::files::read_text(
        &a.states,
        roaguard_models::files::MAX_TABLE_BYTES,
        "a table of states",
    )
    .map_err(|e| e.to_string())?;
    let lead = match &checker {
        Checker::One(_) => 0,
        Checker::Set(s) => s.dims(),
    };
    // Every row is read and checked before any verdict is printed.
    let rows =
        read_rows(&text, lead, &state_names).map_err(|e| format!("{}: {e}", a.states.display()))?;
    let mut out = String::from("verdict,v_ratio,p_ratio\n");
    for row in &rows {
        let (s, x) = row.split_at(lead);
        let c: Check = match (&checker, a.f32) {
            (Checker::One(m), false) => m.check(x),
            (Checker::One(m), true) => {
                m.check_f32(&x.iter().map(|v| *v as f32).collect::<Vec<_>>())
            }
            (Checker::Set(set), false) => set.check_at(s, x),
            (Checker::Set(set), true) => {
                set.check_at_f32(s, &x.iter().map(|v| *v as f32).collect::<Vec<_>>())
            }
        };
        if a.names {
            out.push_str(verdict_name(c.verdict));
        } else {
            out.push_str(&c.verdict.code().to_string());
        }
        out.push_str(&format!(",{:?},{:?}\n", c.v_ratio, c.p_ratio));
    }
    match &a.out {
        Some(path) => roaguard_certifier::certificate::write_atomic(path, out.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?,
        None => out!("{out}"),
    }
    Ok(ExitCode::SUCCESS)
}

/// Proves the certificate or set `bytes` (read from `path`) as `roaguard verify` does;
/// `false`, with the reasons logged, when it does not verify.
fn prove_first(
    path: &std::path::Path,
    bytes: &[u8],
    is_set: bool,
    model: Option<&str>,
) -> Result<bool, String> {
    let file = path.display();
    log::info!("{file}: proving the claims before use (pass --digest to load a verified file)");
    if is_set {
        if model.is_some() {
            return Err("--model applies to one certificate, not a set".into());
        }
        let proof = roaguard_certifier::set_proof::prove_set(bytes, |_| {})
            .map_err(|e| format!("{file}: {e}"))?;
        for e in proof.entries.iter().filter(|e| !e.verified()) {
            let why = e
                .refused
                .clone()
                .unwrap_or_else(|| "its claims are not proved".into());
            log::warn!("{file}: entry {} (model {}): {why}", e.index, e.model);
        }
        if !proof.verified() {
            log::warn!("{file}: NOT VERIFIED; no verdicts (roaguard verify {file} says why)");
        }
        return Ok(proof.verified());
    }
    // The bytes that are loaded are the bytes that are proved (the file is read once).
    let cert = roaguard_shared::decode(bytes).map_err(|e| format!("{file}: {e}"))?;
    let (r, _) = roaguard_certifier::set_proof::prove_certificate(&cert, model)?;
    if !r.verified {
        log::warn!("{file}: NOT VERIFIED; no verdicts (roaguard verify {file} says why)");
    }
    Ok(r.verified)
}

/// The state names of a certificate file, or of a set's first certificate (every entry of a
/// loaded set has as many states); empty if the file does not decode.
fn state_names(bytes: &[u8]) -> Vec<String> {
    let cert = match roaguard_shared::set::decode_set(bytes) {
        Ok(mut entries) => entries
            .next()
            .and_then(|e| roaguard_shared::decode(e.cert).ok()),
        Err(_) => roaguard_shared::decode(bytes).ok(),
    };
    cert.map(|c| c.state_names.iter().map(|s| s.to_string()).collect())
        .unwrap_or_default()
}

/// The verdict as a word, for `--names`.
fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Inside => "INSIDE",
        Verdict::Outside => "OUTSIDE",
        Verdict::OutOfValidity => "OUT_OF_VALIDITY",
        Verdict::Invalid => "INVALID",
    }
}

/// The rows of a table of states: `lead` scheduling values then one value per state, comma
/// separated. Blank lines are skipped; a first line is a header only when its last fields
/// are the state names (`alpha,q`), after `lead` names of the scheduling variables. Any
/// other row must be exactly `lead + n` numbers: a byte-order mark, a short or long row, an
/// empty field or one that is not a number is an error naming its line and field.
fn read_rows(text: &str, lead: usize, names: &[String]) -> Result<Vec<Vec<f64>>, String> {
    if text.starts_with('\u{feff}') {
        return Err(
            "line 1 starts with a UTF-8 byte-order mark (U+FEFF); save the file as plain UTF-8 without it"
                .into(),
        );
    }
    let width = lead + names.len();
    let expected = if lead > 0 {
        format!(
            "{lead} scheduling values and then {} state values",
            names.len()
        )
    } else {
        format!("{} state values ({})", names.len(), names.join(","))
    };
    let mut rows = Vec::new();
    let mut first = true;
    for (k, line) in text.lines().enumerate() {
        let line_no = k + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let is_first = std::mem::replace(&mut first, false);
        if is_first && fields.len() == width && fields.iter().all(|f| f.parse::<f64>().is_err()) {
            let named = fields[lead..].iter().zip(names).all(|(f, n)| f == n);
            if named {
                continue;
            }
            return Err(format!(
                "line {line_no}: '{line}' is not a row of numbers, nor a header naming the states ({}{})",
                if lead > 0 { format!("{lead} scheduling names, then ") } else { String::new() },
                names.join(",")
            ));
        }
        if fields.len() != width {
            return Err(format!(
                "line {line_no}: {} fields, expected {expected}: '{line}'",
                fields.len()
            ));
        }
        let mut row = Vec::with_capacity(width);
        for (j, f) in fields.iter().enumerate() {
            if f.is_empty() {
                return Err(format!(
                    "line {line_no}, field {}: empty, expected a number",
                    j + 1
                ));
            }
            let v = f
                .parse::<f64>()
                .map_err(|_| format!("line {line_no}, field {}: '{f}' is not a number", j + 1))?;
            row.push(v);
        }
        rows.push(row);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::read_rows;

    fn names() -> Vec<String> {
        vec!["alpha".into(), "q".into()]
    }

    #[test]
    fn rows_header_and_errors() {
        let r = read_rows("alpha,q\n0.1,0.2\n\n-1e-3, 4\n", 0, &names()).unwrap();
        assert_eq!(r, vec![vec![0.1, 0.2], vec![-1e-3, 4.0]]);
        let r = read_rows("V,alpha,q\n45,0.1,0.2\n", 1, &names()).unwrap();
        assert_eq!(r, vec![vec![45.0, 0.1, 0.2]]);
        for (text, says) in [
            ("x,y\n0.1,0.2\n", "nor a header"),
            ("0.1,zz\n0.05,0\n", "line 1, field 2: 'zz' is not a number"),
            ("\u{feff}0.7,0.5\n0.05,0\n", "byte-order mark"),
            ("0.1,0.2\n0.3\n", "line 2: 1 fields"),
            ("0.1,0.2,\n", "line 1: 3 fields"),
            ("0.1,0.2;\n", "line 1, field 2: '0.2;' is not a number"),
            ("0.1,\n", "line 1, field 2: empty"),
            ("0.1,0.2,0.3\n", "line 1: 3 fields"),
        ] {
            let e = read_rows(text, 0, &names()).unwrap_err();
            assert!(e.contains(says), "{text:?}: {e}");
        }
    }
}
