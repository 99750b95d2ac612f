//! `roaguard sweep`.

use super::common::resolve_shape;
use super::flags::ShapeFlag;
use super::flags::SolveFlags;
use clap::Args;
use roaguard_certifier::certificate::{read_certificate, write_atomic};
use roaguard_certifier::job::{write_set, Job, Start};
use roaguard_certifier::plot::plot_sweep;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct SweepArgs {
    /// A built-in model that takes a trim speed as NAME@SPEED (gtm-sp-cubic, gtm-sp-linear,
    /// gtm-long, gtm-long-cubic, gtm-design, rcam-long).
    model: String,
    /// Trim speeds in the model's speed unit: `a:b:step` or `v1,v2,...`.
    #[arg(long)]
    speeds: String,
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
    use roaguard_certifier::sweep::{
        bands, parse_shard, parse_speeds, point_file, point_model, point_not_done, shard_indices,
    };
    use std::sync::atomic::{AtomicUsize, Ordering};
    let speeds = parse_speeds(&a.speeds)?;
    let opt = a.solve.options()?;
    let degrees = opt.degrees.clone();
    for v in &speeds {
        if roaguard_models::builtin(&point_model(&a.model, *v)).is_none() {
            return Err(format!(
                "'{}' at trim speed {v}: not a built-in model that takes a trim speed (NAME@SPEED), or no level trim there",
                a.model
            ));
        }
    }
    std::fs::create_dir_all(&a.out_dir)
        .map_err(|e| format!("{}: cannot create: {e}", a.out_dir.display()))?;
    if !a.assemble {
        let shard = a
            .shard
            .as_deref()
            .map(parse_shard)
            .transpose()?
            .unwrap_or((0, 1));
        let mine = shard_indices(speeds.len(), shard);
        log::info!(
            "sweep {}: {} of {} trim speeds in this shard, degrees {:?}",
            a.model,
            mine.len(),
            speeds.len(),
            degrees
        );
        let kept = AtomicUsize::new(0);
        let results: Vec<Result<String, String>> = mine
            .par_iter()
            .map(|&i| {
                let v = speeds[i];
                let model = roaguard_models::builtin(&point_model(&a.model, v))
                    .ok_or_else(|| format!("no model at {v}"))?;
                // A point finished by an earlier run (this shard killed, or run again) is
                // kept; a missing, corrupt or stale one is computed (again).
                match point_not_done(&a.out_dir, &a.model, v, &model, &opt) {
                    None => {
                        kept.fetch_add(1, Ordering::Relaxed);
                        return Ok(format!("  {v}: already done"));
                    }
                    Some(why) if why.ends_with(": missing") => {}
                    Some(why) => log::warn!("  {v}: {why}; computing it again"),
                }
                let (shape_name, shape) = resolve_shape(&model, a.shape.shape.as_ref())?;
                let job = Job {
                    model,
                    shape_name,
                    shape,
                    options: opt.clone(),
                    start: Start::Fresh,
                    checkpoint: None,
                };
                let mut run = job.run(|_| {})?;
                let path = point_file(&a.out_dir, &a.model, v, "cert");
                let line = match run.write_certificate(&path)? {
                    Some(_) => format!(
                        "  {v}: beta = {:.5}, gamma = {:.5} -> {}",
                        run.report.beta,
                        run.report.gamma,
                        path.display()
                    ),
                    None => format!("  {v}: NOT CERTIFIED (no result passed the post-solve check)"),
                };
                let rep = &run.report;
                let json = serde_json::to_string_pretty(rep).map_err(|e| e.to_string())?;
                let jp = point_file(&a.out_dir, &a.model, v, "json");
                write_atomic(&jp, json.as_bytes()).map_err(|e| format!("{}: {e}", jp.display()))?;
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
    // Assemble when every point's certificate is there (from this run or other shards).
    let files: Vec<PathBuf> = speeds
        .iter()
        .map(|v| point_file(&a.out_dir, &a.model, *v, "cert"))
        .collect();
    // Every point must be there and valid: a missing or invalid one is named, and no set
    // is written.
    let not_done: Vec<String> = speeds
        .iter()
        .filter_map(|v| {
            let model = roaguard_models::builtin(&point_model(&a.model, *v))?;
            point_not_done(&a.out_dir, &a.model, *v, &model, &opt).map(|why| format!("{v}: {why}"))
        })
        .collect();
    if !not_done.is_empty() {
        log::info!(
            "{} of {} points not done (other shards, or points that did not certify); rerun with --assemble when they are there:\n  {}",
            not_done.len(),
            files.len(),
            not_done.join("\n  ")
        );
        return Ok(ExitCode::from(if a.shard.is_some() { 0 } else { 1 }));
    }
    let certs: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(f).map_err(|e| format!("{}: {e}", f.display())))
        .collect::<Result<_, _>>()?;
    let set_path = a.out_dir.join(format!("{}.set", a.model));
    let len = write_set(&set_path, &bands(&speeds), &certs)?;
    let mut points = Vec::new();
    for (v, f) in speeds.iter().zip(&files) {
        let c = read_certificate(f)?;
        points.push((*v, c.beta));
    }
    let unit = roaguard_models::builtin(&point_model(&a.model, speeds[0]))
        .and_then(|m| {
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
        })
        .unwrap_or_default();
    let plot_path = a.out_dir.join(format!("{}-sweep.svg", a.model));
    plot_sweep(
        &plot_path,
        &format!("{}: certified beta against trim speed", a.model),
        &format!("trim speed ({unit})"),
        &points,
    )?;
    println!(
        "set written: {} ({} certificates, {len} bytes); plot: {}",
        set_path.display(),
        certs.len(),
        plot_path.display()
    );
    Ok(ExitCode::SUCCESS)
}
