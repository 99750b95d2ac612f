//! `roaguard plot` and `coverage`.

use super::common::{certificate_and_model, parse_plane, read_json};
use clap::Args;
use roaguard_certifier::certificate::{certificate_v, write_atomic};
use roaguard_certifier::coverage::coverage;
use roaguard_certifier::plot::{plot_history, plot_slice, HistoryPoint, SliceInput};
use roaguard_certifier::roa::Problem;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct PlotArgs {
    /// Certificate file.
    file: PathBuf,
    /// Built-in model name or model file (default: the built-in model the certificate names).
    #[arg(long)]
    model: Option<String>,
    /// JSON report of `roaguard bound` (Monte Carlo ellipse and divergent point).
    #[arg(long)]
    bound: Option<PathBuf>,
    /// JSON report of `roaguard certify` (the convergence history, and the Monte Carlo bound
    /// when certify ran with --bound-sims and no --bound is given).
    #[arg(long)]
    report: Option<PathBuf>,
    /// States on the axes, e.g. `alpha,q` (default: alpha-q, or beta-alpha for the F/A-18).
    #[arg(long, value_delimiter = ',')]
    plane: Option<Vec<String>>,
    /// Slice figure (SVG) to write.
    #[arg(long)]
    out: PathBuf,
    /// Convergence-history figure (SVG) to write (needs --report).
    #[arg(long)]
    history: Option<PathBuf>,
}

pub fn cmd_plot(a: PlotArgs) -> Result<ExitCode, String> {
    let (cert, model) = certificate_and_model(&a.file, a.model.as_deref())?;
    let problem = Problem::with_transform(&model, &cert.transform, &cert.shape, 1.0)?;
    let plane = parse_plane(&model, a.plane.as_deref())?;
    // The Monte Carlo bound comes from --bound, or else from a certify report made with
    // --bound-sims (its `monte_carlo` object has the same fields).
    let (mut beta_upper, mut divergent) = (None, None);
    let mc = match (&a.bound, &a.report) {
        (Some(b), _) => {
            let j = read_json(b)?;
            if j["model"].as_str() != Some(model.name.as_str()) {
                return Err(format!(
                    "{}: a bound for model {}, the certificate is for {}",
                    b.display(),
                    j["model"],
                    model.name
                ));
            }
            Some(j)
        }
        (None, Some(r)) => Some(read_json(r)?["monte_carlo"].take()),
        (None, None) => None,
    };
    if let Some(j) = mc {
        beta_upper = j["beta_mc"].as_f64();
        divergent = j["x_div_deviation"]
            .as_array()
            .map(|v| v.iter().filter_map(|x| x.as_f64()).collect::<Vec<f64>>())
            .filter(|v| v.len() == model.dim());
    }
    let v = certificate_v(&cert);
    let input = SliceInput {
        model: &model,
        problem: &problem,
        v: Some((&v, cert.gamma)),
        beta: cert.beta,
        beta_upper,
        divergent,
        plane,
        title: format!(
            "{}: certified region (degree {}), slice through trim",
            model.name, cert.v_degree_hi
        ),
        union_shapes: Vec::new(),
    };
    plot_slice(&a.out, &input)?;
    log::info!("plot written: {}", a.out.display());
    if let Some(h) = &a.history {
        let r = a
            .report
            .as_ref()
            .ok_or("--history needs --report (the JSON report of roaguard certify)")?;
        let j = read_json(r)?;
        let points: Vec<HistoryPoint> = j["history"]
            .as_array()
            .ok_or_else(|| format!("{}: no 'history' array", r.display()))?
            .iter()
            .enumerate()
            .filter_map(|(k, e)| {
                Some(HistoryPoint {
                    step: k + 1,
                    degree: e["degree"].as_u64()? as u32,
                    beta: e["best_beta"].as_f64()?,
                })
            })
            .collect();
        let paper = j["paper"]["beta_lower"].as_f64();
        plot_history(
            h,
            &format!("{}: certified beta over the V-s iterations", model.name),
            &points,
            beta_upper,
            paper,
        )?;
        log::info!("plot written: {}", h.display());
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Args)]
pub struct CoverageArgs {
    /// Certificate file.
    file: PathBuf,
    /// Built-in model name or model file (default: the built-in model the certificate names).
    #[arg(long)]
    model: Option<String>,
    /// States on the grid axes, e.g. `alpha,q` (default as for `plot`).
    #[arg(long, value_delimiter = ',')]
    plane: Option<Vec<String>>,
    /// Points per axis.
    #[arg(long, default_value_t = 200)]
    grid: usize,
    /// JSON report to write.
    #[arg(long)]
    report: Option<PathBuf>,
}

pub fn cmd_coverage(a: CoverageArgs) -> Result<ExitCode, String> {
    let (cert, model) = certificate_and_model(&a.file, a.model.as_deref())?;
    let plane = parse_plane(&model, a.plane.as_deref())?;
    let c = coverage(&model, &cert, plane, a.grid)?;
    outln!(
        "{}: coverage {:.1}% in the {}-{} plane of the validity box ({}x{} grid): {} stable points, {} of them certified; {} unstable, {} undecided; {} certified points not stable; {:.1} s",
        model.name,
        100.0 * c.coverage,
        model.states[plane.0].name,
        model.states[plane.1].name,
        c.grid,
        c.grid,
        c.stable,
        c.certified_stable,
        c.unstable,
        c.undecided,
        c.certified_not_stable,
        c.wall_s
    );
    if let Some(path) = &a.report {
        let text = serde_json::to_string_pretty(&c).map_err(|e| e.to_string())?;
        write_atomic(path, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
