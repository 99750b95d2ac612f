//! `roaguard certify`, for ordinary models and (robustly) for models with uncertain
//! parameters.

use super::common::{check_outputs, load, print_summary, resolve_shape};
use super::flags::ShapeFlag;
use super::flags::{SolveFlags, UnionArg};
use super::output::Spinner;
use super::{EXIT_REFUSED, EXIT_UNSOUND};
use clap::Args;
use roaguard_certifier::bound::{monte_carlo_bound, BoundOptions};
use roaguard_certifier::certificate::{binding_mismatches, read_certificate, write_certificate};
use roaguard_certifier::job::{
    add_box_constraints, robust_grid, write_report, write_robust_set, Event, Job, Run, Start,
    UnionRounds,
};
use roaguard_certifier::plot::{default_plane, plot_slice, SliceInput};
use roaguard_certifier::roa::union::rounds_002;
use roaguard_certifier::roa::{stretch_name, Problem, RoaOptions};
use roaguard_certifier::verify::verify;
use roaguard_models::ParametricModel;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct CertifyArgs {
    /// Built-in model name or model file.
    pub(super) model: String,
    #[command(flatten)]
    pub(super) shape: ShapeFlag,
    #[command(flatten)]
    pub(super) solve: SolveFlags,
    /// Certificate file to write. During the run it holds the best result so far (replaced
    /// atomically after each improving iteration), so an interrupted run can go on with
    /// `--start`.
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// JSON report to write (a Markdown summary is written beside it).
    #[arg(long)]
    pub(super) report: Option<PathBuf>,
    /// SVG slice figure to write.
    #[arg(long)]
    pub(super) plot: Option<PathBuf>,
    /// Also run the Monte Carlo upper bound with this many simulations (0: none); the
    /// report and the plot then show our bound instead of the paper's.
    #[arg(long, default_value_t = 0)]
    pub(super) bound_sims: usize,
    /// Also prove the written certificate in exact arithmetic (`roaguard verify`); the exit
    /// code is then 0 only if that proof succeeds too.
    #[arg(long)]
    pub(super) verify: bool,
    /// Resume from a certificate of this model (its V, coordinates and shape), for example
    /// one written by an earlier, interrupted run: with `--degree` equal to its degree the
    /// iteration continues at that degree, with a higher `--degree` it goes on from the
    /// next degree up.
    #[arg(long)]
    pub(super) start: Option<PathBuf>,
    /// After the iteration (002's first round), run the union method's further rounds.
    #[arg(long, value_enum)]
    pub(super) union: Option<UnionArg>,
    /// Models with uncertain parameters: also certify each of this many parameter values
    /// alone (evenly spaced over the interval), beside the robust result; with
    /// `--bound-sims` each also gets a Monte Carlo upper bound (default 3).
    #[arg(long)]
    pub(super) grid: Option<usize>,
    /// Models with uncertain parameters: degree of V in the parameters (0: one common V;
    /// 1 or 2: a parameter-dependent V, 001 Prog 2; default 0).
    #[arg(long)]
    pub(super) param_degree: Option<u32>,
    /// Models with uncertain parameters: write into this folder one monitor certificate per
    /// `--grid` value (the robust V, re-checked at that value with its trim) and a set file
    /// scheduled on the parameter, its bands clipped to the parameter's interval.
    #[arg(long)]
    pub(super) out_set: Option<PathBuf>,
    /// Also require the certified set {V <= gamma} to lie inside the model's validity box
    /// (side constraints), so that the whole claim is where the polynomial model holds.
    #[arg(long)]
    pub(super) inside_box: bool,
}

pub fn cmd_certify(a: CertifyArgs) -> Result<ExitCode, String> {
    check_outputs(&[
        ("--out", a.out.as_deref()),
        ("--report", a.report.as_deref()),
        ("--plot", a.plot.as_deref()),
    ])?;
    if let Some(m) = roaguard_models::load_nonpoly(&a.model).map_err(|e| e.to_string())? {
        return super::certify_exact::cmd_certify_exact(a, m);
    }
    if let Some(pm) = roaguard_models::load_parametric(&a.model).map_err(|e| e.to_string())? {
        return cmd_certify_robust(a, pm);
    }
    let mut model = load(&a.model)?;
    for (flag, given) in [
        ("--grid", a.grid.is_some()),
        ("--param-degree", a.param_degree.is_some()),
        ("--out-set", a.out_set.is_some()),
    ] {
        if given {
            return Err(format!(
                "{flag} applies to models with uncertain parameters ([[uncertain]] in a model file); '{}' has none",
                model.name
            ));
        }
    }
    if a.union == Some(UnionArg::Paper002) {
        rounds_002(&model)?;
    }
    let mut opt = a.solve.options()?;
    if a.inside_box {
        add_box_constraints(&mut model)?;
    }
    let (mut shape_name, mut shape) = resolve_shape(&model, a.shape.shape.as_ref())?;
    let start = match &a.start {
        None => None,
        Some(path) => {
            let c = read_certificate(path)?;
            let why = binding_mismatches(&c, &model);
            if !why.is_empty() {
                return Err(format!(
                    "--start {}: the certificate is not for model '{}' (fingerprint {:016x}): {}",
                    path.display(),
                    model.name,
                    model.fingerprint(),
                    why.join("; ")
                ));
            }
            if a.shape.shape.is_some() && shape != c.shape.as_slice() {
                return Err(format!(
                    "--start {}: the certificate's shape differs from --shape {}",
                    path.display(),
                    shape_name
                ));
            }
            shape = c.shape.to_vec();
            if let Some(s) = model.shapes.iter().find(|s| s.matrix == shape) {
                shape_name = s.name.clone();
            }
            let d0 = c.v_degree_hi as u32;
            // Continue the certificate's degree when --degree is that degree; otherwise go
            // straight on to the next degree up, warm-started from its V.
            let asked = a.solve.degree;
            opt.degrees.retain(|d| *d > d0 || (*d == d0 && asked == d0));
            if opt.degrees.is_empty() {
                return Err(format!(
                    "--start {}: its V has degree {d0}; --degree must be at least that",
                    path.display()
                ));
            }
            log::info!(
                "resuming from {} (degree {d0}, beta {:.5})",
                path.display(),
                c.beta
            );
            Some(c)
        }
    };
    log::info!(
        "certifying {} with shape {} at degrees {:?}",
        model.name,
        shape_name,
        opt.degrees
    );
    let job = Job {
        model,
        shape_name,
        shape,
        options: opt.clone(),
        start: start.as_ref().map_or(Start::Fresh, Start::Resume),
        checkpoint: a.out.as_deref(),
    };
    let mut run = run_with_progress(job)?;
    if let Some(which) = a.union {
        let which = match which {
            UnionArg::Paper002 => UnionRounds::Paper002,
            UnionArg::Auto => UnionRounds::Auto,
        };
        run.union(which, &opt)?;
    }
    let mut written: Option<roaguard_shared::Certificate> = None;
    let below_start = start.as_ref().filter(|c| {
        run.result
            .best
            .as_ref()
            .is_none_or(|b| !run.report.verified || b.beta_model() <= c.beta)
    });
    if let Some(c) = below_start {
        // The new degrees did worse than the certificate the run started from: that one
        // stays the result (it is still a certificate of this model).
        if let Some(path) = &a.out {
            write_certificate(path, c).map_err(|e| format!("{}: {e}", path.display()))?;
            log::info!(
                "certificate written: {} (the starting certificate)",
                path.display()
            );
            written = Some(c.clone());
        }
    } else if let Some(path) = &a.out {
        written = run.write_certificate(path)?;
        if let Some(cert) = &written {
            log::info!(
                "certificate written: {} ({} bytes, {} terms of V)",
                path.display(),
                run.report.certificate_bytes.unwrap_or(0),
                cert.v_coeffs.len()
            );
        }
    }
    let mut rep = run.report.clone();
    rep.command_line = std::env::args().collect();
    if a.bound_sims > 0 {
        let opt = BoundOptions {
            sims: a.bound_sims,
            ..BoundOptions::default()
        };
        let mc = monte_carlo_bound(&run.model, &run.problem.shape, &opt, |_, _| {})?;
        log::info!(
            "Monte Carlo: beta_MC = {} after {} simulations ({:.0}/s)",
            mc.beta_mc
                .map_or("none found".into(), |b| format!("{b:.5}")),
            mc.sims,
            mc.sims_per_s
        );
        rep.monte_carlo = Some(mc);
    }
    let result = match &written {
        Some(c) => Some(c.clone()),
        None => run.certificate()?,
    };
    if let Some(cert) = &result {
        rep.inside_box = roaguard_certifier::containment::prove_inside_box(cert, &run.model)?;
    }
    if a.verify {
        match &written {
            Some(cert) => {
                let v = verify(cert, &run.model)?;
                log::info!(
                    "exact verification: {}",
                    if v.verified { "proved" } else { "NOT PROVED" }
                );
                rep.exact_verification = Some(v);
            }
            None => log::info!("--verify: no certificate was written (needs --out and a result)"),
        }
    }
    if let Some(path) = &a.report {
        write_report(path, &rep)?;
    }
    if let Some(path) = &a.plot {
        let best = run.result.best.as_ref();
        let input = SliceInput {
            model: &run.model,
            problem: best.map_or(&run.problem, |b| &b.problem),
            v: best.map(|b| (&b.v, b.gamma.gamma)),
            beta: rep.beta,
            beta_upper: rep
                .monte_carlo
                .as_ref()
                .and_then(|m| m.beta_mc)
                .or(rep.paper.beta_mc),
            divergent: rep
                .monte_carlo
                .as_ref()
                .and_then(|m| m.x_div_deviation.clone()),
            plane: default_plane(&run.model),
            title: format!(
                "{}: certified region (degree {}), slice through trim",
                run.model.name, rep.degree
            ),
            union_shapes: rep
                .union_rounds
                .as_ref()
                .and_then(|r| r.last())
                .map(|r| {
                    r.shapes
                        .iter()
                        .cloned()
                        .zip(r.betas.iter().copied())
                        .collect()
                })
                .unwrap_or_default(),
        };
        plot_slice(path, &input)?;
        log::info!("plot written: {}", path.display());
    }
    print_summary(&rep);
    if let Some(b) = &rep.inside_box {
        outln!("  {}", b.describe());
    }
    print_stops(&rep, &opt, &a);
    if let Some(c) = below_start {
        outln!(
            "  result: the starting certificate (degree {}, beta {:.5}), which the run did not improve on",
            c.v_degree_hi, c.beta
        );
        return Ok(ExitCode::SUCCESS);
    }
    let beta_mc = rep.monte_carlo.as_ref().and_then(|m| m.beta_mc);
    if let Some(mc) = beta_mc.filter(|mc| rep.verified && rep.beta > *mc) {
        log::error!(
            "UNSOUND: the certified beta {:.5} exceeds a Monte Carlo upper bound {mc:.5} (an upset inside the certified set does not return to trim)",
            rep.beta
        );
        return Ok(ExitCode::from(EXIT_UNSOUND));
    }
    let proved = match (&rep.exact_verification, a.verify) {
        (Some(v), _) => v.verified,
        (None, asked) => !asked,
    };
    if !rep.verified {
        log::warn!("NOT VERIFIED: no result passed the post-solve check; no certificate written");
        Ok(ExitCode::from(EXIT_REFUSED))
    } else if !proved {
        log::warn!("NOT PROVED: the exact verification of the certificate failed (see the report)");
        Ok(ExitCode::from(EXIT_REFUSED))
    } else {
        Ok(ExitCode::SUCCESS)
    }
}

/// `certify` for a model with uncertain parameters (seed 001): one common V certified for
/// every parameter value of the box, then fixed-parameter runs (and, with `--bound-sims`,
/// Monte Carlo bounds) on a grid of the box beside it.
pub fn cmd_certify_robust(a: CertifyArgs, mut pm: ParametricModel) -> Result<ExitCode, String> {
    use roaguard_certifier::report::{ParameterPoint, RobustSection};
    for (flag, given) in [
        ("--start", a.start.is_some()),
        ("--union", a.union.is_some()),
        ("--verify", a.verify),
    ] {
        if given {
            return Err(format!(
                "{flag} is not available for the parametric model '{}'",
                a.model
            ));
        }
    }
    if a.out.is_some() {
        return Err(format!(
            "--out: '{}' has uncertain parameters and its trim moves with them, so its region is not one monitor certificate; --out-set DIR writes one per grid value, scheduled on the parameter",
            a.model
        ));
    }
    if a.out_set.is_some() && pm.n_params() != 1 {
        return Err("--out-set: needs a model with exactly one uncertain parameter (the scheduling variable)".into());
    }
    if a.inside_box {
        add_box_constraints(&mut pm.nominal)?;
    }
    let nominal = pm.nominal.clone();
    let (shape_name, shape) = resolve_shape(&nominal, a.shape.shape.as_ref())?;
    let opt = RoaOptions {
        v_param_degree: a.param_degree.unwrap_or(0),
        ..a.solve.options()?
    };
    opt.validate()?;
    let params: Vec<String> = pm
        .params
        .iter()
        .map(|p| format!("{} in [{}, {}] {}", p.name, p.range.lo, p.range.hi, p.unit))
        .collect();
    log::info!(
        "certifying {} with shape {} at degrees {:?} for every {}",
        nominal.name,
        shape_name,
        opt.degrees,
        params.join(", ")
    );
    let run = run_with_progress(Job {
        model: nominal.clone(),
        shape_name: shape_name.clone(),
        shape: shape.clone(),
        options: opt.clone(),
        start: Start::Robust(&pm),
        checkpoint: None,
    })?;
    let mut rep = run.report.clone();
    rep.command_line = std::env::args().collect();
    // Fixed-parameter runs on a grid of the box (one parameter: `--grid` values from lo to
    // hi; several: the nominal and the corners).
    let grid = robust_grid(&pm, a.grid.unwrap_or(3));
    if let (Some(dir), Some(best)) = (&a.out_set, run.result.best.as_ref()) {
        write_robust_set(dir, &pm, best, &shape, &grid, &opt)?;
    }
    let mut points = Vec::new();
    for theta in grid {
        let fixed = pm.at(&theta);
        let r = Job {
            model: fixed.clone(),
            shape_name: shape_name.clone(),
            shape: shape.clone(),
            options: opt.clone(),
            start: Start::Fresh,
            checkpoint: None,
        }
        .run(|_| {})?;
        let beta_mc = if a.bound_sims > 0 {
            let bo = BoundOptions {
                sims: a.bound_sims,
                ..BoundOptions::default()
            };
            monte_carlo_bound(&fixed, &shape, &bo, |_, _| {})?.beta_mc
        } else {
            None
        };
        let point = ParameterPoint {
            trim: fixed.trim(),
            theta,
            beta_fixed: r.report.verified.then_some(r.report.beta),
            beta_mc,
        };
        log::info!(
            "  fixed {:?}: beta = {}, Monte Carlo upper bound {}",
            point.theta,
            point
                .beta_fixed
                .map_or("not certified".into(), |b| format!("{b:.5}")),
            point.beta_mc.map_or("-".into(), |b| format!("{b:.5}"))
        );
        points.push(point);
    }
    let sphere = nominal.shape("sphere").is_some_and(|s| s.matrix == shape);
    let min_mc = points
        .iter()
        .filter_map(|p| p.beta_mc)
        .fold(f64::INFINITY, f64::min);
    rep.robust = Some(RobustSection {
        parameters: pm.params.clone(),
        meaning: if a.param_degree.unwrap_or(0) == 0 {
            "beta is certified with one V for every parameter value in the box: {x'Nx <= beta} lies in {V <= gamma}, on which Vdot < 0 for every parameter value; x is the deviation from the trim at that parameter value".into()
        } else {
            format!("beta is certified with a V(x, theta) of degree {} in the parameters: for every parameter value theta in the box, {{x'Nx <= beta}} lies in {{V(., theta) <= gamma}}, on which Vdot < 0; x is the deviation from the trim at theta", a.param_degree.unwrap_or(0))
        },
        sphere_radius: (sphere && rep.verified).then(|| rep.beta.sqrt()),
        points,
    });
    if let Some(path) = &a.report {
        write_report(path, &rep)?;
    }
    if let (Some(path), Some(best)) = (&a.plot, run.result.best.as_ref()) {
        // Draw V at the nominal parameters (a common V does not depend on them).
        let v = roaguard_models::parametric::fix_params(
            &best.v,
            nominal.dim(),
            &pm.normalise(&pm.params.iter().map(|p| p.nominal).collect::<Vec<_>>()),
        );
        let prob = Problem::with_transform(&nominal, &best.problem.t, &shape, best.problem.scale)?;
        let input = SliceInput {
            model: &nominal,
            problem: &prob,
            v: Some((&v, best.gamma.gamma)),
            beta: rep.beta,
            beta_upper: min_mc.is_finite().then_some(min_mc),
            divergent: None,
            plane: default_plane(&nominal),
            title: format!(
                "{}: region certified for every {} (degree {}), slice through trim",
                nominal.name,
                params.join(", "),
                rep.degree
            ),
            union_shapes: Vec::new(),
        };
        plot_slice(path, &input)?;
        log::info!("plot written: {}", path.display());
    }
    print_summary(&rep);
    if let Some(r) = rep.robust.as_ref().and_then(|r| r.sphere_radius) {
        outln!(
            "  certified sphere radius sqrt(beta) = {r:.5} for every {}",
            params.join(", ")
        );
    }
    if rep.verified && rep.beta > min_mc {
        log::error!(
            "UNSOUND: the robust beta {:.5} exceeds a Monte Carlo upper bound {min_mc:.5}",
            rep.beta
        );
        return Ok(ExitCode::from(EXIT_UNSOUND));
    }
    if !rep.verified {
        log::warn!("NOT VERIFIED: no result passed the post-solve check");
        return Ok(ExitCode::from(EXIT_REFUSED));
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `job` with a spinner and a line per iteration on standard error.
pub(super) fn run_with_progress(job: Job<'_>) -> Result<Run, String> {
    let spinner = Spinner::start("starting");
    let run = job.run(|event| match event {
        Event::Started { size, degree } => {
            log::info!(
                "largest SOS program: Gram block <= {}, <= {} equality rows (degree {}); starting at degree {degree}",
                size.gram, size.rows, size.degree
            );
            spinner.message(format!("degree {degree}: first certificate"));
        }
        Event::Iteration(rec) => {
            log::info!(
                "{} iteration {:>2}: beta = {:.5} (best {:.5}), gamma step {:.2}s, beta step {:.2}s, {} {:.2}s, {} SDPs, Gram <= {}",
                stretch_name(rec.degree, rec.minimal_s2),
                rec.iteration,
                rec.beta,
                rec.best_beta,
                rec.t_gamma_s,
                rec.t_beta_s,
                if rec.joint { "joint step" } else { "V step" },
                rec.t_v_s,
                rec.solves,
                rec.max_gram
            );
            spinner.message(format!(
                "{} best beta {:.5}",
                stretch_name(rec.degree, rec.minimal_s2),
                rec.best_beta
            ));
        }
        Event::Checkpoint { path, beta } => {
            log::info!("checkpoint: {} (beta {beta:.5})", path.display())
        }
    });
    drop(spinner);
    Ok(run?)
}

/// `degree D: why at beta B[, beta grew G% over the last W iterations]`.
pub(super) fn stop_line(s: &roaguard_certifier::roa::DegreeStop, opt: &RoaOptions) -> String {
    use roaguard_certifier::roa::StopReason;
    let why = match s.reason {
        StopReason::Converged => "converged".to_string(),
        StopReason::StepFailed => "no further step certified".to_string(),
        StopReason::NoFirstCertificate => "no first certificate at this degree".to_string(),
        StopReason::IterationLimit => format!("iteration limit ({})", opt.max_iterations),
        StopReason::Interrupted => "interrupted".to_string(),
    };
    let growth = s.growth.map_or(String::new(), |g| {
        format!(
            ", beta grew {:.2}% over the last {} iterations",
            100.0 * g,
            opt.stall_window
        )
    });
    format!(
        "{}: {why} at beta {:.5}{growth}",
        stretch_name(s.degree, s.minimal_s2),
        s.beta
    )
}

/// Why each degree stopped; where the iteration limit cut a degree short while beta still
/// grew, or the last degree's steps failed while it still grew, the command that goes on
/// from the certificate.
fn print_stops(rep: &roaguard_certifier::report::CertifyReport, opt: &RoaOptions, a: &CertifyArgs) {
    let resume = |degree: u32, more_iterations: bool| {
        let max_iter = if more_iterations {
            format!(" --max-iter {}", 2 * opt.max_iterations)
        } else {
            String::new()
        };
        match &a.out {
            Some(out) => format!(
                "roaguard certify {} --start {} --degree {degree}{max_iter}",
                a.model,
                out.display(),
            ),
            None if more_iterations => format!(
                "roaguard certify {} --degree {}{max_iter} (add --out FILE to keep and resume it)",
                a.model, a.solve.degree,
            ),
            // The same command again runs the same path: only a resumed run differs.
            None => format!(
                "roaguard certify {} --start FILE --degree {degree}, FILE written with --out",
                a.model,
            ),
        }
    };
    for (k, s) in rep.stops.iter().enumerate() {
        outln!("  {}", stop_line(s, opt));
        let last = k + 1 == rep.stops.len();
        if s.cut_short(opt.warm_start_stall_rel_tol) && !last {
            outln!(
                "  degree {} was cut short while beta still grew (a larger --max-iter gives it more)",
                s.degree
            );
        } else if s.cut_short(opt.stall_rel_tol) {
            outln!(
                "  degree {} was cut short while beta still grew; go on with: {}",
                s.degree,
                resume(s.degree, true)
            );
        } else if last && s.failed_while_growing(opt.stall_rel_tol) {
            outln!(
                "  degree {} had not converged (beta still grew when its V step failed); a run \
                 resumed from the certificate certifies V afresh and may go further: {}",
                s.degree,
                resume(s.degree, false)
            );
        }
    }
}
