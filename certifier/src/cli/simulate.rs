//! `roaguard simulate`.

use super::common::load;
use clap::Args;
use roaguard_certifier::certificate::write_atomic;
use roaguard_models::sim::trajectory;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct SimulateArgs {
    /// Built-in model name or model file.
    model: String,
    /// Initial state in physical units, comma-separated in the model's state order.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "dx0"
    )]
    x0: Option<Vec<f64>>,
    /// Initial deviation from trim in model units, comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    dx0: Option<Vec<f64>>,
    /// Final time (s).
    #[arg(long, default_value_t = 20.0)]
    t_end: f64,
    /// Output CSV (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn cmd_simulate(a: SimulateArgs) -> Result<ExitCode, String> {
    let m = load(&a.model)?;
    let n = m.dim();
    let trim = m.trim();
    let dx0: Vec<f64> =
        match (a.x0, a.dx0) {
            (Some(x), None) => {
                if x.len() != n {
                    return Err(format!(
                        "--x0 has {} values, the model has {n} states ({})",
                        x.len(),
                        m.state_names().join(", ")
                    ));
                }
                x.iter().zip(&trim).map(|(x, t)| x - t).collect()
            }
            (None, Some(d)) => {
                if d.len() != n {
                    return Err(format!(
                        "--dx0 has {} values, the model has {n} states ({})",
                        d.len(),
                        m.state_names().join(", ")
                    ));
                }
                d
            }
            _ => return Err(
                "give the initial state with --x0 (physical units) or --dx0 (deviation from trim)"
                    .into(),
            ),
        };
    if let Some(v) = dx0.iter().find(|v| !v.is_finite()) {
        return Err(format!(
            "--x0/--dx0: every value must be a finite number, got {v}"
        ));
    }
    roaguard_certifier::error::check_range(
        "--t-end",
        a.t_end,
        1e-6,
        1e7,
        "in [1e-6, 1e7] seconds",
    )?;
    let r = trajectory(&m.f, &dx0, a.t_end);
    let mut csv = format!(
        "t,{}\n",
        m.states
            .iter()
            .map(|s| format!("{} [{}]", s.name, s.unit))
            .collect::<Vec<_>>()
            .join(",")
    );
    for (t, x) in &r.trajectory {
        let row: Vec<String> = x
            .iter()
            .zip(&trim)
            .map(|(d, tr)| format!("{}", d + tr))
            .collect();
        csv.push_str(&format!("{t},{}\n", row.join(",")));
    }
    match a.out {
        Some(p) => write_atomic(&p, csv.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?,
        None => out!("{csv}"),
    }
    log::info!(
        "outcome: {:?} at t = {:.3} s after {} steps",
        r.outcome,
        r.t,
        r.trajectory.len()
    );
    Ok(ExitCode::SUCCESS)
}
