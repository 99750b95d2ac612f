//! `roaguard check`: the flight monitor's verdicts for states read from a CSV file, as a
//! host-side harness sees them (hardware-in-the-loop replays, cross-checks of the Rust, C
//! and Python interfaces), for one certificate or for a certificate set (a sweep's, whose
//! rows then start with the scheduling variables).

use clap::Args;
use roaguard_monitor::{Check, Monitor, ScheduledSet};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct CheckArgs {
    /// Certificate file, or certificate set file (`roaguard sweep` writes them).
    file: PathBuf,
    /// States to check, one per line, in physical units, comma-separated (a first line
    /// that does not parse as numbers is taken as a header and skipped). For a set, each
    /// row starts with the scheduling variables (trim speed, then the second variable).
    #[arg(long)]
    states: PathBuf,
    /// The model fingerprint the certificate must be bound to (hex, as `roaguard models`
    /// prints it); without it the file is loaded unbound, as a tool (not flight software)
    /// does.
    #[arg(long, value_parser = parse_hex)]
    fingerprint: Option<u64>,
    /// Single-precision evaluation (`check_f32`).
    #[arg(long)]
    f32: bool,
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
    let bytes =
        std::fs::read(&a.file).map_err(|e| format!("{}: cannot read: {e}", a.file.display()))?;
    let checker = if bytes.starts_with(&roaguard_shared::set::SET_MAGIC) {
        if a.fingerprint.is_some() {
            return Err("--fingerprint applies to one certificate, not a set".into());
        }
        let set = ScheduledSet::<64>::load(&bytes).map_err(|e| {
            format!(
                "{}: not a loadable certificate set (at most 64 certificates): {e:?}",
                a.file.display()
            )
        })?;
        Checker::Set(Box::new(set))
    } else {
        let loaded = match a.fingerprint {
            Some(fp) => Monitor::load_for_model(&bytes, fp),
            None => Monitor::load(&bytes),
        };
        let m = loaded.map_err(|e| format!("{}: {}", a.file.display(), e.message()))?;
        log::info!(
            "{}: {} states, about the {}",
            a.file.display(),
            m.dim(),
            m.model_kind().describe()
        );
        Checker::One(Box::new(m))
    };
    let text = std::fs::read_to_string(&a.states)
        .map_err(|e| format!("{}: cannot read: {e}", a.states.display()))?;
    let (lead, n) = match &checker {
        Checker::One(m) => (0, m.dim()),
        Checker::Set(s) => (s.dims(), 0),
    };
    let mut out = String::from("verdict,v_ratio,p_ratio\n");
    for (k, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let row: Result<Vec<f64>, _> = line.split(',').map(|t| t.trim().parse::<f64>()).collect();
        let row = match row {
            Ok(x) if x.len() > lead => x,
            Err(_) if k == 0 => continue,
            _ => {
                let what = if lead > 0 {
                    format!("{lead} scheduling values and then the state")
                } else {
                    format!("{n} comma-separated numbers")
                };
                return Err(format!(
                    "{} line {}: expected {what}, got '{line}'",
                    a.states.display(),
                    k + 1
                ));
            }
        };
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
        out.push_str(&format!(
            "{},{:?},{:?}\n",
            c.verdict.code(),
            c.v_ratio,
            c.p_ratio
        ));
    }
    match &a.out {
        Some(path) => roaguard_certifier::certificate::write_atomic(path, out.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?,
        None => out!("{out}"),
    }
    Ok(ExitCode::SUCCESS)
}
