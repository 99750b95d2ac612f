//! `roaguard sweep`.

use super::common::resolve_shape;
use super::flags::ShapeFlag;
use super::flags::SolveFlags;
use clap::Args;
use roaguard_certifier::certificate::write_atomic;
use roaguard_certifier::job::{write_set, write_set_cells, Job, Start};
use roaguard_certifier::plot::{plot_envelope, plot_sweep};
use roaguard_certifier::sweep::bands;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct SweepArgs {
    /// A built-in model that takes a trim speed as NAME@SPEED (gtm-sp-cubic, gtm-sp-linear,
    /// gtm-long, gtm-long-cubic, gtm-design, rcam-long), or with `--second` a trim point in
    /// two variables (the GTM short-period and longitudinal models with fpa; rcam-sp-xcg,
    /// rcam-long-xcg with xcg).
    model: String,
    /// Trim speeds in the model's speed unit: `a:b:step` or `v1,v2,...`.
    #[arg(long)]
    speeds: String,
    /// A second scheduling variable and its values, for a two-variable envelope:
    /// `fpa=VALUES` (flight-path angle in degrees, climbing positive; gtm-sp-cubic,
    /// gtm-sp-linear, gtm-long, gtm-long-cubic) or `xcg=VALUES` (centre of gravity in cbar, 0.15 to 0.31; rcam-sp-xcg,
    /// rcam-long-xcg). The set file then has one cell per grid point and the plot is a
    /// heat map.
    #[arg(long)]
    second: Option<String>,
    #[command(flatten)]
    shape: ShapeFlag,
    #[command(flatten)]
    solve: SolveFlags,
    /// Run only shard K of N (1-based), e.g. for Slurm or Kubernetes array jobs.
    #[arg(long)]
    shard: Option<String>,
    /// Only assemble the set file and plot from certificates already in --out-dir.
    #[arg(long)]
    assemble: bool,
    /// Output folder (certificates, reports, the set file and the plot).
    #[arg(long)]
    out_dir: PathBuf,
}

pub fn cmd_sweep(a: SweepArgs) -> Result<ExitCode, String> {
    use rayon::prelude::*;
    use roaguard_certifier::sweep::{parse_shard, point_status, shard_indices, Grid, PointStatus};
    use std::sync::atomic::{AtomicUsize, Ordering};
    let grid = Grid::parse(&a.speeds, a.second.as_deref())?;
    let points = grid.points();
    let opt = a.solve.options()?;
    let degrees = opt.degrees.clone();
    // Every point's model, before any work: a grid point the catalog cannot trim is an
    // error that names it.
    let models: Vec<roaguard_models::PolyModel> = points
        .iter()
        .map(|p| {
            let name = grid.point_model(&a.model, *p);
            roaguard_models::builtin(&name).ok_or_else(|| {
                format!(
                    "'{name}': not a built-in model that takes this trim point (NAME@SPEED for the GTM models and rcam-long; NAME@SPEED[fpa=DEG] for gtm-sp-cubic, gtm-sp-linear, gtm-long and gtm-long-cubic; NAME@SPEED[xcg=C] for rcam-sp-xcg and rcam-long-xcg, C in [0.15, 0.31]), or no trim there"
                )
            })
        })
        .collect::<Result<_, _>>()?;
    let shapes: Vec<(String, Vec<f64>)> = models
        .iter()
        .map(|m| resolve_shape(m, a.shape.shape.as_ref()))
        .collect::<Result<_, _>>()?;
    std::fs::create_dir_all(&a.out_dir)
        .map_err(|e| format!("{}: cannot create: {e}", a.out_dir.display()))?;
    let files = |p, ext| grid.point_file(&a.out_dir, &a.model, p, ext);
    if !a.assemble {
        let shard = a
            .shard
            .as_deref()
            .map(parse_shard)
            .transpose()?
            .unwrap_or((0, 1));
        let mine = shard_indices(points.len(), shard);
        log::info!(
            "sweep {}: {} of {} grid points in this shard, degrees {:?}",
            a.model,
            mine.len(),
            points.len(),
            degrees
        );
        let kept = AtomicUsize::new(0);
        let results: Vec<Result<String, String>> = mine
            .par_iter()
            .map(|&i| {
                let (p, model) = (points[i], &models[i]);
                let (cert_path, json_path) = (files(p, "cert"), files(p, "json"));
                // A point finished by an earlier run (this shard killed, or run again) is
                // kept; a missing, corrupt or stale one is computed (again).
                match point_status(&cert_path, &json_path, model, &opt) {
                    PointStatus::Done(_) => {
                        kept.fetch_add(1, Ordering::Relaxed);
                        return Ok(format!("  {}: already done", model.name));
                    }
                    PointStatus::Missing(_) => {}
                    PointStatus::Invalid(why) => {
                        log::warn!("  {}: {why}; computing it again", model.name)
                    }
                }
                let job = Job {
                    model: model.clone(),
                    shape_name: shapes[i].0.clone(),
                    shape: shapes[i].1.clone(),
                    options: opt.clone(),
                    start: Start::Fresh,
                    checkpoint: None,
                };
                let mut run = job.run(|_| {})?;
                let line = match run.write_certificate(&cert_path)? {
                    Some(_) => format!(
                        "  {}: beta = {:.5}, gamma = {:.5} -> {}",
                        model.name,
                        run.report.beta,
                        run.report.gamma,
                        cert_path.display()
                    ),
                    None => format!(
                        "  {}: NOT CERTIFIED (no result passed the post-solve check)",
                        model.name
                    ),
                };
                let json = serde_json::to_string_pretty(&run.report).map_err(|e| e.to_string())?;
                write_atomic(&json_path, json.as_bytes())
                    .map_err(|e| format!("{}: {e}", json_path.display()))?;
                log::info!("{line}");
                Ok(line)
            })
            .collect();
        for r in &results {
            if let Err(e) = r {
                return Err(e.clone());
            }
        }
        log::info!(
            "{} of {} points already done, {} computed",
            kept.load(Ordering::Relaxed),
            mine.len(),
            mine.len() - kept.load(Ordering::Relaxed)
        );
    }
    // Every point must be there and valid: a missing or invalid one is named, and no set
    // is written.
    let status: Vec<PointStatus> = points
        .iter()
        .zip(&models)
        .map(|(p, m)| point_status(&files(*p, "cert"), &files(*p, "json"), m, &opt))
        .collect();
    let beta = |k: usize| match &status[k] {
        PointStatus::Done(c) => Some(c.beta),
        _ => None,
    };
    let not_done: Vec<String> = status
        .iter()
        .zip(&models)
        .filter_map(|(s, m)| s.reason().map(|why| format!("{}: {why}", m.name)))
        .collect();
    let plot_path = a.out_dir.join(format!("{}-sweep.svg", a.model));
    let unit = speed_unit(&models[0]);
    if let Some((name, values)) = &grid.second {
        // The heat map shows failed points too, so it is drawn whatever is missing.
        let betas: Vec<Vec<Option<f64>>> = grid
            .speeds
            .iter()
            .enumerate()
            .map(|(i, _)| {
                (0..values.len())
                    .map(|j| beta(i * values.len() + j))
                    .collect()
            })
            .collect();
        let label = match name.as_str() {
            "fpa" => "flight-path angle (deg)".to_string(),
            "xcg" => "centre of gravity (cbar)".to_string(),
            other => other.to_string(),
        };
        plot_envelope(
            &plot_path,
            &format!("{}: certified beta over the envelope", a.model),
            (&format!("trim speed ({unit})"), &label),
            &grid.speeds,
            values,
            &betas,
        )?;
    }
    if !not_done.is_empty() {
        log::info!(
            "{} of {} points not done (other shards, or points that did not certify); rerun with --assemble when they are there:\n  {}",
            not_done.len(),
            points.len(),
            not_done.join("\n  ")
        );
        return Ok(ExitCode::from(if a.shard.is_some() { 0 } else { 1 }));
    }
    // The set holds the certificates just proved (payloads are canonical, so this is each
    // file's bytes), not the files read again.
    let certs: Vec<Vec<u8>> = status
        .iter()
        .filter_map(|st| match st {
            PointStatus::Done(c) => Some(roaguard_certifier::certificate::to_bytes(c)),
            _ => None,
        })
        .collect();
    let set_path = a.out_dir.join(format!("{}.set", a.model));
    let len = if grid.dims() == 1 {
        write_set(&set_path, &bands(&grid.speeds), &certs)?
    } else {
        write_set_cells(&set_path, &grid.cells(), &certs)?
    };
    if grid.second.is_none() {
        let line: Vec<(f64, f64)> = points
            .iter()
            .enumerate()
            .filter_map(|(k, p)| Some((p.speed, beta(k)?)))
            .collect();
        plot_sweep(
            &plot_path,
            &format!("{}: certified beta against trim speed", a.model),
            &format!("trim speed ({unit})"),
            &line,
        )?;
    }
    outln!(
        "set written: {} ({} certificates, {len} bytes); plot: {}",
        set_path.display(),
        certs.len(),
        plot_path.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The unit of the model's speed (a state or a held input named V or U).
fn speed_unit(m: &roaguard_models::PolyModel) -> String {
    let speed = |n: &str| n == "V" || n == "U";
    m.states
        .iter()
        .find(|s| speed(&s.name))
        .map(|s| s.unit.clone())
        .or_else(|| {
            m.held_inputs
                .iter()
                .find(|h| speed(&h.name))
                .map(|h| h.unit.clone())
        })
        .unwrap_or_default()
}
