//! `roaguard certify` for a non-polynomial model: expand it rigorously, certify the Taylor
//! polynomial inside the validity box (the V-s iteration), search the levels of that V again
//! with the remainder bound (every field within it), check the linear-error budget, and
//! bound the region on the exact equations by Monte Carlo.

use super::certify::{run_with_progress, CertifyArgs};
use super::common::{print_summary, resolve_shape};
use super::{EXIT_REFUSED, EXIT_UNSOUND};
use roaguard_certifier::bound::{monte_carlo_bound_on, BoundOptions};
use roaguard_certifier::certificate::write_certificate;
use roaguard_certifier::job::{add_box_constraints, write_report, Job, Start};
use roaguard_certifier::nonpoly::{exact_certificate_file, exact_levels, verify_exact};
use roaguard_certifier::report::ExactSection;
use roaguard_certifier::roa::steps::StepStats;
use roaguard_certifier::roa::RoaOptions;
use roaguard_models::interval::{eval_poly, Iv};
use roaguard_models::nonpoly::{NonPolyModel, ShiftedField};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

/// `certify` for a model whose field is not a polynomial.
pub fn cmd_certify_exact(a: CertifyArgs, model: NonPolyModel) -> Result<ExitCode, String> {
    for (flag, given) in [
        ("--start", a.start.is_some()),
        ("--union", a.union.is_some()),
        ("--grid", a.grid.is_some()),
        ("--param-degree", a.param_degree.is_some()),
        ("--out-set", a.out_set.is_some()),
        ("--plot", a.plot.is_some()),
    ] {
        if given {
            return Err(format!(
                "{flag} is not available yet for the non-polynomial model '{}'",
                model.name
            ));
        }
    }
    let opt = RoaOptions {
        v_param_degree: 0,
        ..a.solve.options()?
    };
    opt.validate()?;
    let t0 = Instant::now();
    let o = model.expansion;
    log::info!(
        "expanding {} at its equilibrium: Taylor degree {}, remainder of order {} bounded on {} sub-boxes of the validity box",
        model.name,
        o.order,
        o.order + 1,
        o.subdivisions.pow(model.dim() as u32)
    );
    let exp = model
        .expand()
        .map_err(|e| format!("model '{}': {e}", model.name))?;
    let expand_s = t0.elapsed().as_secs_f64();
    let eq = &exp.equilibrium;
    let states: Vec<String> = model
        .states
        .iter()
        .zip(eq.point.iter().zip(eq.radius()))
        .map(|(s, (x, r))| format!("{} = {x:.10} {} (+-{r:.1e})", s.name, s.unit))
        .collect();
    log::info!("equilibrium (Krawczyk-proved): {}", states.join(", "));
    let mut taylor = exp.taylor.clone();
    add_box_constraints(&mut taylor)?;
    let corners = remainder_at_corners(&exp);
    for (s, c) in model.states.iter().zip(&corners) {
        log::info!(
            "  remainder bound of d{}/dt at the box corners: <= {c:.3e} {}/s",
            s.name,
            s.unit
        );
    }
    log::info!("expansion: {expand_s:.2} s");
    let (shape_name, shape) = resolve_shape(&taylor, a.shape.shape.as_ref())?;
    log::info!(
        "certifying the Taylor polynomial of {} inside the validity box with shape {} at degrees {:?}",
        model.name,
        shape_name,
        opt.degrees
    );
    // One degree at a time (each from the last one's V), so that every degree's V gets its
    // robust levels: a higher degree fits the Taylor polynomial better but its gradient
    // squared grows faster in the remainder term, so a lower degree can win.
    let mut exact: Option<roaguard_certifier::nonpoly::ExactCertificate> = None;
    let mut rep = None;
    let mut per_degree = Vec::new();
    let mut previous: Option<roaguard_shared::Certificate> = None;
    for &degree in &opt.degrees {
        let job_opt = RoaOptions {
            degrees: vec![degree],
            ..opt.clone()
        };
        let run = run_with_progress(Job {
            model: taylor.clone(),
            shape_name: shape_name.clone(),
            shape: shape.clone(),
            options: job_opt,
            start: previous.as_ref().map_or(Start::Fresh, Start::Resume),
            checkpoint: None,
        })?;
        for s in &run.report.stops {
            log::info!(
                "{} (the Taylor polynomial)",
                super::certify::stop_line(s, &opt)
            );
        }
        let Some(best) = run.result.best.as_ref() else {
            rep.get_or_insert(run.report.clone());
            break;
        };
        log::info!(
            "degree {degree}: robust level search, the same V against the remainder bound on boxes around its region"
        );
        let mut st = StepStats::default();
        let t1 = Instant::now();
        let found = exact_levels(&model, &exp.equilibrium, best, &opt, &mut st, |line| {
            log::info!("  {line}")
        })?;
        log::info!(
            "degree {degree}: Taylor polynomial beta {:.5}, exact equations beta {} ({} SDPs, {:.2} s)",
            best.beta_model(),
            found
                .as_ref()
                .map_or("not certified".into(), |c| format!("{:.5}", c.beta_model)),
            st.solves,
            t1.elapsed().as_secs_f64()
        );
        per_degree.push((
            degree,
            best.beta_model(),
            found.as_ref().map(|c| c.beta_model),
        ));
        if found
            .as_ref()
            .is_some_and(|c| exact.as_ref().is_none_or(|e| c.beta_model > e.beta_model))
        {
            exact = found;
            rep = Some(run.report.clone());
        } else if rep.is_none() {
            rep = Some(run.report.clone());
        }
        previous = Some(roaguard_certifier::certificate::build_certificate(
            &taylor, best,
        )?);
    }
    // A lower degree won: lift its robust V to the highest degree with robust V steps (the
    // V-s iteration's V of that degree was chosen without the remainder).
    let top = opt.degrees.iter().copied().max().unwrap_or(2);
    let mut lifted_to = None;
    if let Some(c) = exact.as_ref().filter(|c| c.v.degree() < top) {
        log::info!(
            "degree {top}: robust V steps from the degree-{} robust V",
            c.v.degree()
        );
        let mut st = StepStats::default();
        let lifted = roaguard_certifier::nonpoly::robust_v_steps(
            c.clone(),
            top,
            &opt,
            &mut st,
            &mut |line: &str| log::info!("  {line}"),
        );
        if lifted.v.degree() == top && lifted.beta_model > c.beta_model {
            log::info!(
                "degree {top}: exact equations beta {:.5} (from the degree-{} robust V, {} SDPs)",
                lifted.beta_model,
                c.v.degree(),
                st.solves
            );
            // The top degree's row gets the better of its own V and the lifted one.
            if let Some(row) = per_degree.iter_mut().find(|r| r.0 == top) {
                row.2 = Some(
                    row.2
                        .map_or(lifted.beta_model, |b| b.max(lifted.beta_model)),
                );
            }
            exact = Some(lifted);
            lifted_to = Some(top);
        }
    }
    let mut rep = rep.ok_or("no degree was run")?;
    if let Some(d) = lifted_to {
        rep.degree = d;
    }
    rep.command_line = std::env::args().collect();
    let beta_taylor = per_degree
        .iter()
        .map(|p| p.1)
        .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
    match &exact {
        Some(c) => {
            let b = &c.budget;
            log::info!(
                "linear-error budget: ||Hess V|| <= {:.3e}, ||E|| <= {:.3e}, product {:.3e} < eps {:.1e}",
                b.hessian_bound,
                b.error_bound,
                b.product,
                b.eps
            );
            rep.gamma = c.gamma.gamma;
            rep.beta = c.beta_model;
        }
        None => {
            rep.verified = false;
            rep.beta = 0.0;
        }
    }
    let beta_mc_exact = if a.bound_sims > 0 {
        let bo = BoundOptions {
            sims: a.bound_sims,
            ..BoundOptions::default()
        };
        let field = Arc::new(ShiftedField {
            field: model.field.clone(),
            trim: eq.point.clone(),
        });
        log::info!(
            "Monte Carlo upper bound on the exact equations ({} simulations)",
            a.bound_sims
        );
        monte_carlo_bound_on(&taylor, field, &shape, &bo, |_, _| {})?.beta_mc
    } else {
        None
    };
    rep.exact = Some(ExactSection {
        meaning: "beta holds for the model's own (non-polynomial) equations: {x'Nx <= beta} lies in {V <= gamma}, which lies inside the validity box, and on it Vdot < 0 for every field within the rigorous remainder bound of the expansion; x is the deviation from the exact equilibrium, which lies within equilibrium_radius of the trim".into(),
        equilibrium: eq.point.clone(),
        equilibrium_radius: eq.radius(),
        taylor_degree: o.order,
        sub_boxes: exp.boxes,
        remainder_at_corners: corners,
        linear_budget: exact.as_ref().map(|c| c.budget.clone()),
        region_box: exact.as_ref().map(|c| c.region_box.clone()),
        beta_taylor,
        per_degree: per_degree
            .iter()
            .map(|(d, t, e)| roaguard_certifier::report::ExactDegree {
                degree: *d,
                beta_taylor: *t,
                beta_exact: *e,
            })
            .collect(),
        beta_mc_exact,
        expand_s,
    });
    let mut proved = None;
    if let (Some(path), Some(c)) = (&a.out, exact.as_ref()) {
        let file = exact_certificate_file(c, &opt)?;
        let bytes =
            write_certificate(path, &file).map_err(|e| format!("{}: {e}", path.display()))?;
        log::info!("certificate written: {} ({bytes} bytes)", path.display());
        if a.verify {
            log::info!("proving the certificate in exact arithmetic");
            let r = verify_exact(&file, &model)?;
            for c in r.conditions.iter().filter(|c| !c.verified) {
                log::info!(
                    "  {} NOT PROVED: {}",
                    c.name,
                    c.failure.as_deref().unwrap_or("?")
                );
            }
            log::info!(
                "exact verification: {} in {:.2} s",
                if r.verified { "VERIFIED" } else { "NOT PROVED" },
                r.wall_s
            );
            proved = Some(r.verified);
        }
    } else if a.verify {
        return Err("--verify needs --out FILE (the certificate to prove)".into());
    }
    if let Some(path) = &a.report {
        write_report(path, &rep)?;
    }
    print_summary(&rep);
    outln!(
        "  for the exact equations of {} inside its validity box (the Taylor polynomial alone: {}); Monte Carlo upper bound on the exact equations: {}",
        model.name,
        beta_taylor.map_or("not certified".into(), |b| format!("{b:.5}")),
        beta_mc_exact.map_or("- (use --bound-sims N)".into(), |b| format!("{b:.5}"))
    );
    if let Some(mc) = beta_mc_exact {
        if rep.verified && rep.beta > mc {
            log::error!(
                "UNSOUND: the certified beta {:.5} exceeds a Monte Carlo upper bound {mc:.5} on the exact equations",
                rep.beta
            );
            return Ok(ExitCode::from(EXIT_UNSOUND));
        }
    }
    if !rep.verified {
        log::warn!(
            "NOT VERIFIED: no result passed the post-solve check and the linear-error budget"
        );
        return Ok(ExitCode::from(EXIT_REFUSED));
    }
    if proved == Some(false) {
        log::warn!("NOT PROVED: the exact verification of the certificate failed");
        return Ok(ExitCode::from(EXIT_REFUSED));
    }
    Ok(ExitCode::SUCCESS)
}

/// Per state, the largest `rho_i` over the corners of the (shrunk) validity box.
fn remainder_at_corners(exp: &roaguard_models::nonpoly::Expansion) -> Vec<f64> {
    let nominal = &exp.taylor;
    let n = nominal.dim();
    let b: Vec<(f64, f64)> = nominal
        .validity
        .iter()
        .flatten()
        .zip(&nominal.states)
        .map(|(iv, s)| (iv.lo - s.trim, iv.hi - s.trim))
        .collect();
    exp.remainder
        .iter()
        .map(|r| {
            (0..1usize << n)
                .map(|corner| {
                    let z: Vec<Iv> = (0..n)
                        .map(|j| Iv::point(if corner >> j & 1 == 1 { b[j].1 } else { b[j].0 }))
                        .collect();
                    eval_poly(&r.rho, &z).hi
                })
                .fold(0.0, f64::max)
        })
        .collect()
}
