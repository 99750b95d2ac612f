//! `roaguard bench`: the seeds' lower-bound table, reproduced with the default options, and
//! written with the machine, the date and the commit to a results file.

use super::common::{load, resolve_shape};
use clap::Args;
use roaguard_certifier::certificate::{build_certificate, write_atomic};
use roaguard_certifier::job::{robust_certificates, robust_grid, Event, Job, Start};
use roaguard_certifier::roa::options::degrees_up_to;
use roaguard_certifier::roa::RoaOptions;
use roaguard_certifier::shape::ShapeSpec;
use roaguard_certifier::sos::{Backend, SolverSettings};
use roaguard_certifier::verify::verify;
use std::fmt::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct BenchArgs {
    /// Run only these rows: comma-separated, each a text the model name contains, with
    /// `:D` for the row of highest degree D only (`gtm-sp,f18-baseline:2`; with `--scaling`,
    /// `vdp-chain-6:2`).
    #[arg(long)]
    only: Option<String>,
    /// V-s iterations per degree at most.
    #[arg(long, default_value_t = 100)]
    max_iter: usize,
    /// Run only the rows whose highest degree is at most this.
    #[arg(long)]
    max_degree: Option<u32>,
    /// Results file to write (Markdown: the machine, date, commit and the table).
    #[arg(long, default_value = "bench-results.md")]
    out: PathBuf,
    /// After each row, run it again on each SDP path (CSDP in process with and without warm
    /// starts, the `csdp` program, Clarabel) for at most this many iterations per degree,
    /// and tabulate the time per SDP and per run of each against the in-process path (a
    /// second table).
    #[arg(long, value_name = "ITERATIONS")]
    compare_solvers: Option<usize>,
    /// Instead of the seed table, the scaling family `vdp-chain-K` (K coupled Van der Pol
    /// oscillators, 2 to 12 states): quadratic V at every size and quartic V up to 8
    /// states; the table goes to the results file, seconds against states to an SVG beside
    /// it.
    #[arg(long)]
    scaling: bool,
}

impl BenchArgs {
    /// Whether `--only` and `--max-degree` keep the row of model `name` at highest degree
    /// `deg`.
    fn keeps(&self, name: &str, deg: u32) -> bool {
        self.only
            .as_ref()
            .is_none_or(|o| row_selected(o, name, deg))
            && self.max_degree.is_none_or(|m| deg <= m)
    }
}

/// Rows of `--scaling`: (oscillators K, V degree); 2K states.
const SCALING_ROWS: [(usize, u32); 10] = [
    (1, 2),
    (2, 2),
    (3, 2),
    (4, 2),
    (5, 2),
    (6, 2),
    (1, 4),
    (2, 4),
    (3, 4),
    (4, 4),
];

/// The process's peak resident memory (MiB, `VmHWM`), and a reset of it so that the next
/// reading covers what runs after (Linux: writing 5 to `/proc/self/clear_refs`).
fn peak_memory_mib(reset: bool) -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib: f64 = text
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    if reset {
        let _ = std::fs::write("/proc/self/clear_refs", "5");
    }
    Some(kib / 1024.0)
}

/// `--scaling`: each of [`SCALING_ROWS`] with the default options (the iteration limit
/// from `--max-iter`), the table written after every row.
fn cmd_scaling(a: &BenchArgs) -> Result<ExitCode, String> {
    let header = provenance();
    let mut table = String::from(
        "| model | states | V degree | largest Gram: bound / solved | rows: bound / solved | iterations | SDPs | beta | seconds | peak memory (MiB) | stopped |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let rows: Vec<(usize, u32, String)> = SCALING_ROWS
        .iter()
        .map(|&(k, d)| (k, d, format!("vdp-chain-{k}")))
        .collect();
    check_selection(a, rows.iter().map(|(_, d, n)| (n.as_str(), *d)))?;
    let svg = a.out.with_extension("svg");
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (k, degree, name) in rows {
        if !a.keeps(&name, degree) {
            continue;
        }
        log::info!(
            "bench --scaling: {name} ({} states), V degree {degree}",
            2 * k
        );
        let _ = peak_memory_mib(true);
        let options = RoaOptions {
            degrees: degrees_up_to(degree)?,
            max_iterations: a.max_iter,
            ..RoaOptions::default()
        };
        let (run, planned) = run_row(&name, "I", options)?;
        let peak = peak_memory_mib(false);
        let rep = &run.report;
        let stopped = rep.stops.last().map_or("-".to_string(), |s| {
            format!("{:?}", s.reason).to_lowercase()
        });
        let row = format!(
            "| {name} | {} | {degree} | {} / {} | {} / {} | {} | {} | {:.4} | {:.1} | {} | {stopped} |",
            2 * k,
            planned.map_or("-".into(), |p| p.gram.to_string()),
            rep.sdp_max_gram,
            planned.map_or("-".into(), |p| p.rows.to_string()),
            rep.sdp_max_rows,
            rep.iterations,
            rep.sdp_solves,
            rep.beta,
            rep.wall_s,
            peak.map_or("-".into(), |m| format!("{m:.0}")),
        );
        outln!("{row}");
        let _ = writeln!(table, "{row}");
        let label = format!("V degree {degree}");
        match series.iter_mut().find(|s| s.0 == label) {
            Some(s) => s.1.push(((2 * k) as f64, rep.wall_s)),
            None => series.push((label, vec![((2 * k) as f64, rep.wall_s)])),
        }
        roaguard_certifier::plot::plot_scaling(
            &svg,
            "roaguard bench --scaling: vdp-chain-K",
            &series,
        )?;
        let text = format!(
            "# roaguard bench --scaling\n\n{header}- command: `{}`\n- family: `vdp-chain-K`, K time-reversed Van der Pol oscillators coupled in a line (2K states, cubic field, odd: the programs split by sign symmetry), shape I; seconds against states: [{}]({})\n\n{SIZE_NOTE}\n\n{table}",
            std::env::args().collect::<Vec<_>>().join(" "),
            svg.display(),
            svg.file_name().map_or(String::new(), |f| f.to_string_lossy().into_owned()),
        );
        write_atomic(&a.out, text.as_bytes()).map_err(|e| format!("{}: {e}", a.out.display()))?;
    }
    log::info!("results written: {} and {}", a.out.display(), svg.display());
    Ok(ExitCode::SUCCESS)
}

/// The SDP paths `--compare-solvers` runs, in the table's order, each with whether CSDP
/// warm-starts the level probes ([`SolverSettings::warm_start`]); the first is the
/// reference.
const COMPARED: [(Backend, bool, &str); 4] = [
    (Backend::Csdp, false, "CSDP in process"),
    (Backend::Csdp, true, "CSDP in process, warm starts"),
    (Backend::CsdpProgram, false, "`csdp` program"),
    (Backend::Clarabel, false, "Clarabel"),
];

/// `--compare-solvers` leaves Clarabel out of rows whose largest Gram block is above this:
/// its KKT factorisation is cubic in the block's `svec` length, and one solve of a
/// 125-block takes minutes.
const CLARABEL_COMPARE_MAX_GRAM: usize = 60;

/// One row's run on one SDP path, for the comparison table.
struct PathRun {
    path: &'static str,
    sdps: usize,
    solver_s: f64,
    wall_s: f64,
    beta: f64,
}

impl PathRun {
    fn ms_per_sdp(&self) -> f64 {
        1e3 * self.solver_s / self.sdps.max(1) as f64
    }
}

/// Runs a row (the model, its shape and degrees) with `options`, returning the run and the
/// largest program's size as planned.
fn run_row(
    name: &str,
    shape: &str,
    options: RoaOptions,
) -> Result<
    (
        roaguard_certifier::job::Run,
        Option<roaguard_certifier::roa::ProgramSize>,
    ),
    String,
> {
    let model = load(name)?;
    let (shape_name, matrix) = resolve_shape(&model, Some(&ShapeSpec::Named(shape.into())))?;
    let job = Job {
        model,
        shape_name,
        shape: matrix,
        options,
        start: Start::Fresh,
        checkpoint: None,
    };
    // The largest program's size as planned (Gram blocks from every monomial up to half
    // the degree; rows from every coefficient), beside the largest block solved.
    let mut planned = None;
    let run = job.run(|event| {
        if let Event::Started { size, .. } = event {
            planned = Some(size);
        }
    })?;
    Ok((run, planned))
}

/// The comparison runs of one row: each of [`COMPARED`] for at most `iterations` per
/// degree (Clarabel left out above [`CLARABEL_COMPARE_MAX_GRAM`]), as table rows.
fn compare_paths(
    name: &str,
    shape: &str,
    degrees: &[u32],
    iterations: usize,
    planned_gram: Option<usize>,
) -> Result<String, String> {
    let mut runs: Vec<PathRun> = Vec::new();
    let mut out = String::new();
    for (backend, warm_start, path) in COMPARED {
        if backend == Backend::Clarabel
            && planned_gram.is_some_and(|g| g > CLARABEL_COMPARE_MAX_GRAM)
        {
            let _ = writeln!(
                out,
                "| {name} | {shape} | {} | {iterations} | {path} | not run (Gram block {} > {CLARABEL_COMPARE_MAX_GRAM}) | | | | | | |",
                join_degrees(degrees),
                planned_gram.unwrap_or(0)
            );
            continue;
        }
        log::info!("bench: {name} {shape} on {path}, at most {iterations} iterations per degree");
        let options = RoaOptions {
            degrees: degrees.to_vec(),
            max_iterations: iterations,
            solver: SolverSettings {
                backend,
                warm_start,
                ..SolverSettings::default()
            },
            ..RoaOptions::default()
        };
        let (run, _) = run_row(name, shape, options)?;
        runs.push(PathRun {
            path,
            sdps: run.report.sdp_solves,
            solver_s: run.report.sdp_solver_s,
            wall_s: run.report.wall_s,
            beta: run.report.beta,
        });
    }
    let reference = runs.first().map(|r| (r.ms_per_sdp(), r.wall_s));
    for r in &runs {
        let (per_sdp, per_run) = reference.map_or((f64::NAN, f64::NAN), |(ms, wall)| {
            (r.ms_per_sdp() / ms, r.wall_s / wall)
        });
        let _ = writeln!(
            out,
            "| {name} | {shape} | {} | {iterations} | {} | {} | {:.2} | {:.1} | {:.2} | {:.4} | {per_sdp:.1}x | {per_run:.1}x |",
            join_degrees(degrees),
            r.path,
            r.sdps,
            r.solver_s,
            r.ms_per_sdp(),
            r.wall_s,
            r.beta,
        );
    }
    Ok(out)
}

fn join_degrees(degrees: &[u32]) -> String {
    degrees
        .iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join("/")
}

/// Whether `--only` (`TEXT[:D],...`) selects the row of model `name` and highest degree
/// `deg`.
fn row_selected(only: &str, name: &str, deg: u32) -> bool {
    only.split(',')
        .map(str::trim)
        .any(|item| match item.split_once(':') {
            Some((text, d)) => name.contains(text) && d.parse() == Ok(deg),
            None => name.contains(item),
        })
}

/// Refuses a selection (`--only`, `--max-degree`) that keeps none of `rows` (model name,
/// highest degree), naming the rows there are: checked before any row runs.
fn check_selection<'a>(
    a: &BenchArgs,
    rows: impl IntoIterator<Item = (&'a str, u32)>,
) -> Result<(), String> {
    let rows: Vec<(&str, u32)> = rows.into_iter().collect();
    if rows.iter().any(|&(n, d)| a.keeps(n, d)) {
        return Ok(());
    }
    let mut names: Vec<String> = Vec::new();
    for (n, d) in rows {
        let name = format!("{n}:{d}");
        if !names.contains(&name) {
            names.push(name);
        }
    }
    let selection = match (&a.only, a.max_degree) {
        (Some(o), Some(m)) => format!("--only '{o}' with --max-degree {m}"),
        (Some(o), None) => format!("--only '{o}'"),
        (None, Some(m)) => format!("--max-degree {m}"),
        (None, None) => "the selection".to_string(),
    };
    Err(format!(
        "{selection} selects no row; the rows are {}",
        names.join(", ")
    ))
}

/// What the results file says about where they were measured.
fn provenance() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or("unknown".into(), |kb| format!("{:.1} GiB", kb / 1048576.0));
    let run = |cmd: &str, args: &[&str]| {
        std::process::Command::new(cmd)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit =
        run("git", &["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = run("git", &["status", "--porcelain", "--untracked-files=no"])
        .is_some_and(|s| !s.is_empty());
    let date = run("date", &["-u", "+%Y-%m-%d %H:%M UTC"]).unwrap_or_else(|| "unknown".into());
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();
    format!(
        "- machine: {cpu}, {cores} cores, {mem}\n- date: {date}\n- commit: {commit}{}\n- {} ; load average at the start {load}\n",
        if dirty { " (with uncommitted changes)" } else { "" },
        roaguard_certifier::certificate::CERTIFIER_VERSION
    )
}

/// What the size columns of the tables mean.
const SIZE_NOTE: &str = "Sizes: *bound* is the largest gamma containment as planned before \
     the run, with a Gram basis of every monomial up to half its degree and a row for every \
     coefficient; *solved* is the largest PSD block and the most equality rows of any SDP \
     the run solved, after the Gram bases are pruned to the half Newton polytope's degree \
     bounds and split by sign symmetry where the program has one. A V step holds several \
     conditions in one SDP, so its rows can exceed the bound.";

/// The robust rows of seed 001: (parametric model, shape, highest degree), with the
/// defaults (above degree 2 the quartic then starts from the quadratic plus `V^2`, as
/// `--degree-seed auto` does for a robust problem).
const ROBUST_ROWS: [(&str, &str, u32); 4] = [
    ("rcam-sp-xcg", "sphere", 2),
    ("rcam-sp-xcg", "sphere", 4),
    ("rcam-long-xcg", "sphere", 2),
    ("rcam-long-xcg", "sphere", 4),
];

/// Header of the robust table.
const ROBUST_HEADER: &str = "| model | shape | degrees | robust beta | radius sqrt(beta) | 001's radius (its controller) | iterations | SDPs | certify s | post-solve check | exact proof at the grid values (s) |\n|---|---|---|---|---|---|---|---|---|---|---|\n";

/// One robust row: one V for every centre of gravity in the model's interval, then that V
/// re-checked at three values of it and each of those certificates proved exactly. The
/// claim for the whole interval rests on the post-solve check (the exact verifier proves
/// certificates of fixed models).
fn robust_row(name: &str, shape: &str, deg: u32, max_iter: usize) -> Result<String, String> {
    let pm = roaguard_models::load_parametric(name)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("{name}: not a model with uncertain parameters"))?;
    let (shape_name, matrix) = resolve_shape(&pm.nominal, Some(&ShapeSpec::Named(shape.into())))?;
    let degrees = degrees_up_to(deg)?;
    let options = RoaOptions {
        degrees: degrees.clone(),
        max_iterations: max_iter,
        ..RoaOptions::default()
    };
    log::info!("bench: {name} {shape} degrees {degrees:?}, one V for every parameter value");
    let run = Job {
        model: pm.nominal.clone(),
        shape_name,
        shape: matrix.clone(),
        options: options.clone(),
        start: Start::Robust(&pm),
        checkpoint: None,
    }
    .run(|_| {})?;
    let rep = &run.report;
    let proof = match (&run.result.best, rep.verified) {
        (Some(best), true) => {
            log::info!("bench: {name}: the robust V at three parameter values, proved exactly");
            let grid = robust_grid(&pm, 3);
            // A value where the robust V does not pass the re-check is a finding of the
            // row (the robust claim still rests on its post-solve check), not the end of
            // the bench.
            match robust_certificates(&pm, best, &matrix, &grid, &options) {
                Ok(certs) => {
                    let (mut proved, mut secs) = (0, 0.0);
                    for (fixed, cert) in &certs {
                        let v = verify(cert, fixed)?;
                        proved += usize::from(v.verified);
                        secs += v.wall_s;
                    }
                    format!("{proved} of {} proved ({secs:.1})", certs.len())
                }
                Err(e) => {
                    log::warn!("bench: {name}: {e}");
                    format!("not proved: {e}")
                }
            }
        }
        _ => "no certificate".into(),
    };
    let paper = pm
        .nominal
        .published("gamma_sphere_xcg")
        .map_or("-".into(), |g| g.to_string());
    Ok(format!(
        "| {name} | {shape} | {} | {:.4} | {:.4} | {paper} | {} | {} | {:.1} | {} | {proof} |",
        join_degrees(&degrees),
        rep.beta,
        rep.beta.max(0.0).sqrt(),
        rep.iterations,
        rep.sdp_solves,
        rep.wall_s,
        if rep.verified { "passed" } else { "FAILED" },
    ))
}

/// Writes the results file: provenance, the seed table and its total, the robust table
/// and the SDP-path comparison (each only when it has rows).
fn write_results(
    out: &std::path::Path,
    header: &str,
    table: &str,
    total: &str,
    robust: &str,
    paths: &str,
) -> Result<(), String> {
    let robust = if robust.is_empty() {
        String::new()
    } else {
        format!(
            "\n## Robust regions (001)\n\nOne V for every centre of gravity in the model's \
             interval (0.15 to 0.31 cbar), with the trim moving with it. The claim for the \
             interval rests on the post-solve check; the robust V is then re-checked at three \
             values of the interval, and each of those certificates is proved exactly.\n\n\
             {ROBUST_HEADER}{robust}"
        )
    };
    let comparison = if paths.is_empty() {
        String::new()
    } else {
        format!(
            "\n## SDP paths\n\nEach row again on each SDP path, at most the given iterations per \
             degree (the paths' iterates differ slightly, so their SDP counts do too). \
             Solver s: wall time inside the solver; the ratios are against CSDP in process \
             (per SDP: solver time per SDP; per run: the whole run).\n\n\
             | model | shape | degrees | iterations per degree (at most) | SDP path | SDPs | solver s | ms per SDP | run s | beta | per SDP | per run |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|\n{paths}"
        )
    };
    let seed = if table.lines().count() > 2 {
        format!("{SIZE_NOTE}\n\n{table}{total}")
    } else {
        String::new()
    };
    let text = format!(
        "# roaguard bench\n\n{header}- command: `{}`\n\n{seed}{robust}{comparison}",
        std::env::args().collect::<Vec<_>>().join(" ")
    );
    write_atomic(out, text.as_bytes()).map_err(|e| format!("{}: {e}", out.display()))
}

pub fn cmd_bench(a: BenchArgs) -> Result<ExitCode, String> {
    if a.scaling {
        return cmd_scaling(&a);
    }
    // (model, shape, highest degree, paper lower bound, paper time)
    let rows: [(&str, &str, u32, f64, &str); 9] = [
        ("gtm-sp-cubic", "N1", 6, 1.76, "-"),
        ("gtm-sp-cubic", "N2", 6, 5.69, "-"),
        ("gtm-design", "D", 2, 0.21, "363 s"),
        ("gtm-design", "D", 4, 1.86, "7075 s"),
        ("gtm-long", "N", 6, 3.36, "-"),
        ("f18-baseline", "N", 2, 0.8921, "0.11 h"),
        ("f18-baseline", "N", 4, 2.006, "7.9 h"),
        ("f18-revised", "N", 2, 3.719, "0.11 h"),
        ("f18-revised", "N", 4, 4.299, "7.4 h"),
    ];
    // Every number is checked before the first row runs.
    if a.compare_solvers == Some(0) {
        return Err(
            "--compare-solvers must be at least 1 (the iterations per degree of each solver path), got 0"
                .into(),
        );
    }
    if a.max_iter == 0 {
        return Err("--max-iter must be at least 1, got 0".into());
    }
    check_selection(
        &a,
        rows.iter()
            .map(|r| (r.0, r.2))
            .chain(ROBUST_ROWS.iter().map(|r| (r.0, r.2))),
    )?;
    let mut table = String::from(
        "| model | shape | degrees | our beta | paper beta | paper MC ceiling | iterations | SDPs | largest Gram: bound / solved | rows: bound / solved | certify s | paper time | post-solve check | exact proof (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let (mut total_certify, mut total_proof, mut total_sdps, mut proved, mut count) =
        (0.0, 0.0, 0usize, 0usize, 0usize);
    let header = provenance();
    let mut paths = String::new();
    let mut last_total = String::new();
    log::info!(
        "bench: {} rows and {} robust rows (results in {})",
        rows.iter().filter(|r| a.keeps(r.0, r.2)).count(),
        ROBUST_ROWS.iter().filter(|r| a.keeps(r.0, r.2)).count(),
        a.out.display()
    );
    for (name, shape, deg, paper, ptime) in rows {
        if !a.keeps(name, deg) {
            continue;
        }
        let degrees = degrees_up_to(deg)?;
        log::info!("bench: {name} {shape} degrees {degrees:?}");
        let options = RoaOptions {
            degrees: degrees.clone(),
            max_iterations: a.max_iter,
            ..RoaOptions::default()
        };
        let (run, planned) = run_row(name, shape, options)?;
        let mc = run
            .model
            .published(&format!("beta_mc_{shape}"))
            .or_else(|| run.model.published("beta_mc"));
        let rep = &run.report;
        // The exact proof of the row's certificate, from the file's contents and the model
        // alone (what `roaguard verify` does).
        let proof = match (&run.result.best, rep.verified) {
            (Some(best), true) => {
                let cert = build_certificate(&run.model, best)?;
                let bytes = roaguard_certifier::certificate::to_bytes(&cert);
                let decoded =
                    roaguard_shared::decode(&bytes).map_err(|e| e.message().to_string())?;
                log::info!("bench: proving {name} {shape} exactly");
                let v = verify(&decoded, &run.model)?;
                Some((v.verified, v.wall_s))
            }
            _ => None,
        };
        count += 1;
        total_certify += rep.wall_s;
        total_sdps += rep.sdp_solves;
        if let Some((ok, t)) = proof {
            total_proof += t;
            proved += usize::from(ok);
        }
        let row = format!(
            "| {name} | {shape} | {} | {:.4} | {paper} | {} | {} | {} | {} / {} | {} / {} | {:.1} | {ptime} | {} | {} |",
            join_degrees(&degrees),
            rep.beta,
            mc.map_or("-".into(), |m| m.to_string()),
            rep.iterations,
            rep.sdp_solves,
            planned.map_or("-".into(), |p| p.gram.to_string()),
            rep.sdp_max_gram,
            planned.map_or("-".into(), |p| p.rows.to_string()),
            rep.sdp_max_rows,
            rep.wall_s,
            if rep.verified { "passed" } else { "FAILED" },
            match proof {
                Some((true, t)) => format!("proved ({t:.1})"),
                Some((false, t)) => format!("NOT PROVED ({t:.1})"),
                None => "no certificate".into(),
            }
        );
        outln!("{row}");
        let _ = writeln!(table, "{row}");
        if let Some(iterations) = a.compare_solvers {
            let rows = compare_paths(name, shape, &degrees, iterations, planned.map(|p| p.gram))?;
            out!("{rows}");
            paths.push_str(&rows);
        }
        let total = format!(
            "| total ({count} rows) | | | | | | | {total_sdps} | | | {total_certify:.1} | | | {proved} of {count} proved ({total_proof:.1}) |\n"
        );
        // Written after every row, so that an interrupted bench keeps what it measured.
        write_results(&a.out, &header, &table, &total, "", &paths)?;
        last_total = total;
    }
    let mut robust = String::new();
    for (name, shape, deg) in ROBUST_ROWS {
        if !a.keeps(name, deg) {
            continue;
        }
        let row = robust_row(name, shape, deg, a.max_iter)?;
        outln!("{row}");
        let _ = writeln!(robust, "{row}");
        write_results(&a.out, &header, &table, &last_total, &robust, &paths)?;
    }
    log::info!("results written: {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}
