//! A certification job as the command line runs it: the problem built from a model and a
//! shape (fresh, resumed from a certificate, or robust over uncertain parameters), the
//! options validated and the program's size checked before anything is solved, the run with
//! its best certificate kept on disk as it improves, the report, and the certificate and set
//! files. The library's one orchestration layer, so that the command line, the bench and the
//! sweeps all run the same thing.

use crate::certificate::{build_certificate, write_atomic, write_certificate};
use crate::error::Error;
use crate::report::{build_report, markdown, CertifyReport};
use crate::roa::union::{rounds_002, rounds_auto, union_rounds};
use crate::roa::{
    certify, certify_at, certify_from, check_program_size,
    steps::{GammaProbe, StepStats},
    Certified, IterationRecord, Problem, Proceed, ProgramSize, RoaOptions, RoaResult,
};
use roaguard_models::{ParametricModel, PolyModel};
use roaguard_shared::Certificate;
use std::ops::ControlFlow;
use std::path::Path;

/// Where a job starts.
#[derive(Clone, Copy, Debug)]
pub enum Start<'a> {
    /// From V_LIN.
    Fresh,
    /// From a certificate's V, in its own coordinates.
    Resume(&'a Certificate),
    /// From V_LIN of the nominal model, certifying for every parameter of the model's box
    /// (the job's model is then the nominal model; no checkpoints are written).
    Robust(&'a ParametricModel),
}

/// What a running job reports, for progress output.
#[derive(Clone, Copy, Debug)]
pub enum Event<'a> {
    /// The program is checked and the first degree starts.
    Started {
        /// The largest SOS program of the run.
        size: ProgramSize,
        /// The first degree.
        degree: u32,
    },
    /// One V-s iteration finished.
    Iteration(&'a IterationRecord),
    /// The best certificate so far was written to the checkpoint file.
    Checkpoint {
        /// The file.
        path: &'a Path,
        /// Its beta (model units).
        beta: f64,
    },
}

/// One certification: a model, a shape and the options, from a start.
pub struct Job<'a> {
    /// The model (the nominal model of a robust job).
    pub model: PolyModel,
    /// The shape's name (`custom` for one given as numbers).
    pub shape_name: String,
    /// `N`, row-major, model units.
    pub shape: Vec<f64>,
    /// The options.
    pub options: RoaOptions,
    /// Where it starts.
    pub start: Start<'a>,
    /// A certificate file kept up to date with the best result during the run (atomically
    /// replaced), so that an interrupted run loses nothing and can go on from it. A resumed
    /// job never writes a lower beta there than the certificate it started from.
    pub checkpoint: Option<&'a Path>,
}

/// A finished job.
pub struct Run {
    /// The model.
    pub model: PolyModel,
    /// The problem in its starting coordinates.
    pub problem: Problem,
    /// The algorithm's result.
    pub result: RoaResult,
    /// The report.
    pub report: CertifyReport,
}

impl Job<'_> {
    /// Validates the options, checks the program's size, and runs. Errors come before any
    /// SDP is solved. `events` returns `()`, or a `ControlFlow` whose `Break` (after an
    /// iteration) stops the run there with the best certificate so far as its result.
    pub fn run<R: Proceed>(self, mut events: impl FnMut(Event<'_>) -> R) -> Result<Run, Error> {
        let Job {
            model,
            shape_name,
            shape,
            options: opt,
            start,
            checkpoint,
        } = self;
        opt.validate()?;
        let problem = match start {
            Start::Resume(c) => {
                Problem::with_transform(&model, &c.transform, &c.shape, transform_scale(c))?
            }
            Start::Fresh => Problem::new(&model, &shape)?,
            Start::Robust(pm) => Problem::parametric(pm, &shape)?,
        };
        let size = check_program_size(&problem, &opt)?;
        let checkpoint = checkpoint.filter(|_| !matches!(start, Start::Robust(_)));
        if let Some(path) = checkpoint.filter(|_| model.dim() > roaguard_shared::MAX_STATES) {
            return Err(Error::Other(format!(
                "{}: a certificate file holds at most {} states, {} has {} (run without a \
                 certificate file to see its beta)",
                path.display(),
                roaguard_shared::MAX_STATES,
                model.name,
                model.dim()
            )));
        }
        let floor = match start {
            Start::Resume(c) => c.beta,
            _ => 0.0,
        };
        // A stop asked for before the first iteration takes effect at the first one.
        let mut stop = events(Event::Started {
            size,
            degree: opt.degrees[0],
        })
        .stops();
        let mut on_iteration = |rec: &IterationRecord, improved: Option<&Certified>| {
            stop |= events(Event::Iteration(rec)).stops();
            if let (Some(path), Some(best)) = (checkpoint, improved) {
                let written = best.passes_checks()
                    && best.beta_model() > floor
                    && build_certificate(&model, best)
                        .ok()
                        .and_then(|c| write_certificate(path, &c).ok())
                        .is_some();
                if written {
                    stop |= events(Event::Checkpoint {
                        path,
                        beta: best.beta_model(),
                    })
                    .stops();
                }
            }
            if stop {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        };
        let result = match start {
            Start::Resume(c) => certify_from(
                &problem,
                &crate::certificate::certificate_v(c),
                Some(c.gamma),
                &opt,
                &mut on_iteration,
            ),
            Start::Fresh | Start::Robust(_) => certify(&problem, &opt, &mut on_iteration),
        };
        let mut report = build_report(&model, &shape_name, &problem.shape, &opt.degrees, &result);
        report.options = Some(opt);
        Ok(Run {
            model,
            problem,
            result,
            report,
        })
    }
}

/// The union method's further rounds (after the iteration, which is 002's first round).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnionRounds {
    /// 002 Table 1's shapes (the GTM short period only).
    Paper002,
    /// Shapes placed on rays through the shape's principal directions and diagonals.
    Auto,
}

impl Run {
    /// The certificate of the best result, when one passed the post-solve check.
    pub fn certificate(&self) -> Result<Option<Certificate>, Error> {
        match (&self.result.best, self.report.verified) {
            (Some(best), true) => Ok(Some(build_certificate(&self.model, best)?)),
            _ => Ok(None),
        }
    }

    /// Writes the best result's certificate to `path` when it passed the post-solve check,
    /// and records the file in the report. Returns the certificate written.
    pub fn write_certificate(&mut self, path: &Path) -> Result<Option<Certificate>, Error> {
        let (Some(best), true) = (&self.result.best, self.report.verified) else {
            return Ok(None);
        };
        let cert = build_certificate(&self.model, best)?;
        let bytes =
            write_certificate(path, &cert).map_err(|e| format!("{}: {e}", path.display()))?;
        self.report.certificate = Some(path.display().to_string());
        self.report.certificate_bytes = Some(bytes);
        Ok(Some(cert))
    }

    /// Replaces the best result by the union V of further rounds, and rebuilds the report.
    pub fn union(&mut self, which: UnionRounds, opt: &RoaOptions) -> Result<(), Error> {
        let start = self
            .result
            .best
            .clone()
            .ok_or("--union: the first round certified nothing".to_string())?;
        let rounds = match which {
            UnionRounds::Paper002 => rounds_002(&self.model)?,
            UnionRounds::Auto => rounds_auto(&self.problem.shape, self.model.dim(), 2),
        };
        log::info!(
            "union method: {} more round(s) from beta {:.5}",
            rounds.len(),
            start.beta_model()
        );
        let (best, records) = union_rounds(&start, &rounds, opt, |r| {
            log::info!(
                "round {}: {} shapes, {} iterations, betas {:?}, {} SDPs, {:.1} s",
                r.round,
                r.shapes.len(),
                r.iterations,
                r.betas
                    .iter()
                    .map(|b| format!("{b:.4}"))
                    .collect::<Vec<_>>(),
                r.solves,
                r.wall_s
            )
        })
        .ok_or("--union: the final V could not be certified".to_string())?;
        log::info!(
            "union V certified: beta (own shape) {:.5}, gamma {:.5}",
            best.beta_model(),
            best.gamma.gamma
        );
        self.result.best = Some(best);
        let degrees = self.report.degrees_run.clone();
        let options = self.report.options.take();
        self.report = build_report(
            &self.model,
            &self.report.shape_name,
            &self.problem.shape,
            &degrees,
            &self.result,
        );
        self.report.options = options;
        self.report.union_rounds = Some(records);
        Ok(())
    }
}

/// `s` in `T'T = N / s` for a certificate's transform and shape (from the largest diagonal
/// entry of `N`).
pub fn transform_scale(c: &Certificate) -> f64 {
    let n = c.dim();
    let k = (0..n)
        .max_by(|&a, &b| c.shape[a * n + a].total_cmp(&c.shape[b * n + b]))
        .unwrap_or(0);
    let ttk: f64 = (0..n).map(|r| c.transform[r * n + k].powi(2)).sum();
    c.shape[k * n + k] / ttk
}

/// Writes a certify report as JSON at `path` and as Markdown beside it (atomically).
pub fn write_report(path: &Path, rep: &CertifyReport) -> Result<(), Error> {
    let json = serde_json::to_string_pretty(rep).map_err(|e| e.to_string())?;
    write_atomic(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    let md = path.with_extension("md");
    write_atomic(&md, markdown(rep).as_bytes()).map_err(|e| format!("{}: {e}", md.display()))?;
    log::info!("report written: {} and {}", path.display(), md.display());
    Ok(())
}

/// `--inside-box`: the model with its validity box as side constraints, so that the
/// certified set must lie inside it. The fingerprint does not change (side constraints are
/// not part of it): the certificate holds for the same model.
pub fn add_box_constraints(model: &mut PolyModel) -> Result<(), Error> {
    let b = model.box_side_constraints();
    if b.is_empty() {
        return Err(Error::Other(format!(
            "--inside-box: the model '{}' has no validity box",
            model.name
        )));
    }
    model.side.extend(b);
    Ok(())
}

/// Writes a certificate set file: `certs[i]` scheduled on the band `bands[i]` (atomically).
/// Returns its size in bytes.
pub fn write_set(path: &Path, bands: &[(f64, f64)], certs: &[Vec<u8>]) -> Result<usize, Error> {
    let entries: Vec<(f64, f64, &[u8])> = bands
        .iter()
        .zip(certs)
        .map(|((lo, hi), c)| (*lo, *hi, c.as_slice()))
        .collect();
    let mut buf = vec![0u8; certs.iter().map(|c| c.len() + 20).sum::<usize>() + 64];
    let len = roaguard_shared::set::encode_set(&entries, &mut buf).map_err(|e| e.to_string())?;
    write_atomic(path, &buf[..len]).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(len)
}

/// Writes a certificate set file scheduled on several variables: `certs[i]` on the cell
/// `cells[i]` (one `(lo, hi)` per variable; format version 2; atomically). Returns its size.
pub fn write_set_cells(
    path: &Path,
    cells: &[Vec<(f64, f64)>],
    certs: &[Vec<u8>],
) -> Result<usize, Error> {
    let dims = cells.first().map_or(1, Vec::len);
    let entries: Vec<roaguard_shared::set::CellEntry<'_>> = cells
        .iter()
        .zip(certs)
        .map(|(c, b)| (c.as_slice(), b.as_slice()))
        .collect();
    let mut buf = vec![0u8; certs.iter().map(|c| c.len() + 16 * dims + 4).sum::<usize>() + 64];
    let len = roaguard_shared::set::encode_set_cells(dims, &entries, &mut buf)
        .map_err(|e| e.message().to_string())?;
    write_atomic(path, &buf[..len]).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(len)
}

/// The parameter values a robust job also certifies alone: one parameter, `k` values from
/// its interval's lower end to its upper end (rounded to 12 significant digits, so that
/// names like `NAME[xcg=0.23]` read back as exactly the value certified); several, the
/// nominal values and every corner of the box.
pub fn robust_grid(pm: &ParametricModel, k: usize) -> Vec<Vec<f64>> {
    match pm.params.as_slice() {
        [p] => {
            let k = k.max(2);
            (0..k)
                .map(|i| {
                    let v = p.range.lo + (p.range.hi - p.range.lo) * i as f64 / (k - 1) as f64;
                    let v: f64 = roaguard_models::poly::format_sig(v, 12)
                        .parse()
                        .unwrap_or(v);
                    vec![v.clamp(p.range.lo, p.range.hi)]
                })
                .collect()
        }
        ps => {
            let mut g = vec![ps.iter().map(|p| p.nominal).collect::<Vec<f64>>()];
            for corner in 0..(1usize << ps.len()) {
                g.push(
                    ps.iter()
                        .enumerate()
                        .map(|(k, p)| {
                            if corner >> k & 1 == 1 {
                                p.range.hi
                            } else {
                                p.range.lo
                            }
                        })
                        .collect(),
                );
            }
            g
        }
    }
}

/// The robust V at each grid value of the parameters, re-checked there (positivity, gamma
/// and beta containment, with fresh multipliers, in that value's own shifted coordinates):
/// for each value, the model fixed at it and its certificate. A value where a re-check
/// fails is an error naming it.
pub fn robust_certificates(
    pm: &ParametricModel,
    best: &Certified,
    shape: &[f64],
    grid: &[Vec<f64>],
    opt: &RoaOptions,
) -> Result<Vec<(PolyModel, Certificate)>, Error> {
    let n = pm.dim();
    let mut out = Vec::new();
    for theta in grid {
        let fixed = pm.at(theta);
        let prob = Problem::with_transform(&fixed, &best.problem.t, shape, best.problem.scale)?;
        let v = roaguard_models::parametric::fix_params(&best.v, n, &pm.normalise(theta));
        let mut st = StepStats::default();
        let (g, b) = (best.gamma.gamma, best.beta.beta);
        // The robust s2 at this value has the robust s2's degree in the states, which the
        // fixed field's degree (lower: the parameter's terms are gone) may not give.
        let s2_states = best
            .gamma
            .s2
            .terms()
            .map(|(m, _)| roaguard_models::parametric::state_degree(m, n))
            .max()
            .unwrap_or(0);
        let probe = GammaProbe {
            min_s2_degree: s2_states,
            interior: true,
            ..GammaProbe::default()
        };
        let checked = certify_at(&prob, best.degree, &v, g, b, probe, opt, &mut st);
        let Some(c) = checked.filter(|c| c.passes_checks()) else {
            // The fixed model's name carries the values (`NAME[xcg=0.15]`).
            return Err(Error::Other(format!(
                "the robust V did not pass the re-check for {}",
                fixed.name
            )));
        };
        let cert = build_certificate(&fixed, &c)?;
        out.push((fixed, cert));
    }
    Ok(out)
}

/// The robust V at each grid value of the (single) parameter ([`robust_certificates`]),
/// written into `dir` as a certificate of the model fixed at that value; then the set file
/// scheduled on the parameter, its bands clipped to the parameter's interval. A value where
/// a re-check fails stops it: no set is written.
pub fn write_robust_set(
    dir: &Path,
    pm: &ParametricModel,
    best: &Certified,
    shape: &[f64],
    grid: &[Vec<f64>],
    opt: &RoaOptions,
) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let param = &pm.params[0];
    let checked = robust_certificates(pm, best, shape, grid, opt)
        .map_err(|e| Error::Other(format!("--out-set: {e}; no set written")))?;
    let mut certs = Vec::new();
    for (theta, (fixed, cert)) in grid.iter().zip(&checked) {
        let path = dir.join(format!("{}.cert", fixed.name));
        write_certificate(&path, cert).map_err(|e| format!("{}: {e}", path.display()))?;
        log::info!(
            "  {} = {}: certificate {}",
            param.name,
            theta[0],
            path.display()
        );
        certs.push(crate::certificate::read_certificate_bytes(&path)?);
    }
    let values: Vec<f64> = grid.iter().map(|t| t[0]).collect();
    let mut band = crate::sweep::bands(&values);
    if let Some(first) = band.first_mut() {
        first.0 = first.0.max(param.range.lo);
    }
    // The last band ends just above the interval's end, so that [lo, hi) contains it.
    if let Some(last) = band.last_mut() {
        last.1 = f64::from_bits(last.1.min(param.range.hi).to_bits() + 1);
    }
    let set_path = dir.join(format!("{}.set", pm.nominal.name));
    write_set(&set_path, &band, &certs)?;
    log::info!(
        "set written: {} ({} certificates scheduled on {} in [{}, {}] {})",
        set_path.display(),
        certs.len(),
        param.name,
        param.range.lo,
        param.range.hi,
        param.unit
    );
    Ok(())
}
