//! `roaguard bound`.

use super::common::{load, resolve_shape};
use super::flags::ShapeFlag;
use super::output::Bar;
use clap::Args;
use roaguard_certifier::bound::{monte_carlo_bound, BoundOptions};
use roaguard_certifier::certificate::write_atomic;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct BoundArgs {
    /// Built-in model name or model file.
    model: String,
    #[command(flatten)]
    shape: ShapeFlag,
    /// Simulation budget.
    #[arg(long, default_value_t = 10_000)]
    sims: usize,
    /// Seed (the search is deterministic for a given seed).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// First level to try (default: 1, doubled until a divergent run is found).
    #[arg(long)]
    beta_start: Option<f64>,
    /// Final time of each simulation (s).
    #[arg(long, default_value_t = 30.0)]
    t_end: f64,
    /// JSON report to write.
    #[arg(long)]
    report: Option<PathBuf>,
}

pub fn cmd_bound(a: BoundArgs) -> Result<ExitCode, String> {
    let model = load(&a.model)?;
    let (shape_name, shape) = resolve_shape(&model, a.shape.shape.as_ref())?;
    if let Some(b) = a.beta_start {
        if !(b.is_finite() && b > 0.0) {
            return Err(format!("--beta-start must be positive and finite, got {b}"));
        }
    }
    let opt = BoundOptions {
        sims: a.sims,
        seed: a.seed,
        beta_start: a.beta_start,
        t_end: a.t_end,
        ..BoundOptions::default()
    };
    let bar = Bar::start(a.sims as u64, "sims");
    let r = monte_carlo_bound(&model, &shape, &opt, |sims, beta| {
        bar.update(
            sims as u64,
            beta.map_or(String::new(), |b| format!("beta_MC = {b:.5}")),
        );
    })?;
    drop(bar);
    let paper = model
        .published(&format!("beta_mc_{shape_name}"))
        .or_else(|| model.published("beta_mc"));
    match (r.beta_mc, &r.x_div_physical) {
        (Some(b), Some(x)) => {
            outln!(
                "{}: beta_MC = {b:.5} (paper {}) with shape {shape_name}",
                model.name,
                paper.map_or("-".to_string(), |p| format!("{p}"))
            );
            let names = model.state_names();
            let parts: Vec<String> = names
                .iter()
                .zip(x)
                .zip(&model.states)
                .map(|((n, v), s)| format!("{n} = {v:.6} {}", s.unit))
                .collect();
            outln!(
                "  an initial condition that does not return to trim ({}): {}",
                r.x_div_fate.as_deref().unwrap_or("leaves"),
                parts.join(", ")
            );
        }
        _ => outln!(
            "{}: every state tried returned to trim in {} simulations (no upper bound)",
            model.name,
            r.sims
        ),
    }
    outln!(
        "  {} sims ({} not returning, {} undecided) in {:.2} s: {:.0} sims/s on {} threads",
        r.sims,
        r.divergent_runs,
        r.undecided_runs,
        r.wall_s,
        r.sims_per_s,
        r.threads
    );
    if let Some(path) = &a.report {
        let mut v = serde_json::to_value(&r).map_err(|e| e.to_string())?;
        v["model"] = model.name.clone().into();
        v["shape_name"] = shape_name.into();
        v["beta_mc_paper"] = paper.into();
        let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
        write_atomic(path, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        log::info!("report written: {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
