//! `roaguard check`: the flight monitor's verdicts for states read from a CSV file, as a
//! host-side harness sees them (hardware-in-the-loop replays, cross-checks of the Rust, C
//! and Python interfaces).

use clap::Args;
use roaguard_monitor::Monitor;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct CheckArgs {
    /// Certificate file.
    file: PathBuf,
    /// States to check, one per line, in physical units, comma-separated (a first line
    /// that does not parse as numbers is taken as a header and skipped).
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

pub fn cmd_check(a: CheckArgs) -> Result<ExitCode, String> {
    let bytes =
        std::fs::read(&a.file).map_err(|e| format!("{}: cannot read: {e}", a.file.display()))?;
    let loaded = match a.fingerprint {
        Some(fp) => Monitor::load_for_model(&bytes, fp),
        None => Monitor::load(&bytes),
    };
    let monitor = loaded.map_err(|e| format!("{}: {}", a.file.display(), e.message()))?;
    let text = std::fs::read_to_string(&a.states)
        .map_err(|e| format!("{}: cannot read: {e}", a.states.display()))?;
    let n = monitor.dim();
    let mut out = String::from("verdict,v_ratio,p_ratio\n");
    for (k, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let row: Result<Vec<f64>, _> = line.split(',').map(|t| t.trim().parse::<f64>()).collect();
        let x = match row {
            Ok(x) => x,
            Err(_) if k == 0 => continue,
            Err(_) => {
                return Err(format!(
                    "{} line {}: expected {n} comma-separated numbers, got '{line}'",
                    a.states.display(),
                    k + 1
                ))
            }
        };
        let c = if a.f32 {
            let x32: Vec<f32> = x.iter().map(|v| *v as f32).collect();
            monitor.check_f32(&x32)
        } else {
            monitor.check(&x)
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
        None => std::io::stdout()
            .write_all(out.as_bytes())
            .map_err(|e| e.to_string())?,
    }
    Ok(ExitCode::SUCCESS)
}
