//! The `roaguard` command-line tool.

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use roaguard_certifier::bound::{monte_carlo_bound, BoundOptions};
use roaguard_certifier::certificate::{
    binding_mismatches, build_certificate, certificate_v, is_v1, read_certificate,
    read_certificate_file, upgrade_v1, write_atomic, write_certificate,
};
use roaguard_certifier::coverage::coverage;
use roaguard_certifier::plot::{
    default_plane, plot_history, plot_slice, plot_sweep, HistoryPoint, SliceInput,
};
use roaguard_certifier::report::{build_report, markdown};
use roaguard_certifier::roa::union::{rounds_002, rounds_auto, union_rounds};
use roaguard_certifier::roa::{
    certify, certify_from, check_program_size, DegreeSeed, JointStep, LevelSearch, Problem,
    RoaOptions,
};
use roaguard_certifier::shape::ShapeSpec;
use roaguard_certifier::sos::{Backend, SolverSettings};
use roaguard_certifier::verify::verify;
use roaguard_models::modelfile::to_toml;
use roaguard_models::sim::{simulate, PolyField, SimOptions};
use roaguard_models::{builtin, load_model, ParametricModel, PolyModel, BUILTIN_NAMES};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "roaguard",
    version,
    about = "Sum-of-squares region-of-attraction certificates for polynomial aircraft models"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in models (states, degree, trim, eigenvalues), or export one.
    Models(ModelsArgs),
    /// Integrate one upset of a model and print or write the trajectory (CSV).
    Simulate(SimulateArgs),
    /// Certify a region of attraction and write the certificate, a JSON report and a plot.
    Certify(CertifyArgs),
    /// Decode a certificate file and print what it claims.
    Inspect {
        /// Certificate file.
        file: PathBuf,
    },
    /// Monte Carlo upper bound: search for divergent upsets on shrinking ellipsoids.
    Bound(BoundArgs),
    /// Prove a certificate's claims in exact arithmetic (exit code 0 only when verified).
    Verify(VerifyArgs),
    /// Draw a certificate: a slice with the Monte Carlo bound, and the convergence history.
    Plot(PlotArgs),
    /// Coverage: the share of the stable grid points of the validity box that are certified.
    Coverage(CoverageArgs),
    /// Envelope sweep: certify a model at many trim speeds and write a certificate set.
    Sweep(SweepArgs),
    /// Generate straight-line Rust for a certificate's V and p, for
    /// `Monitor::with_compiled` (bit-identical to the monitor's own evaluation).
    Codegen {
        /// Certificate file.
        file: PathBuf,
        /// Rust file to write (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Reproduce the seeds' lower-bound table (our beta beside the paper's).
    Bench(BenchArgs),
    /// Convert a format version 1 certificate to the current format: checks it against its
    /// model, proves it again, and writes it only when verified.
    Upgrade(UpgradeArgs),
}

#[derive(Args)]
struct UpgradeArgs {
    /// Version 1 certificate file.
    file: PathBuf,
    /// Model name or model file (default: the name recorded in the certificate).
    #[arg(long)]
    model: Option<String>,
    /// Where to write the converted certificate (default: replace FILE).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct SweepArgs {
    /// A built-in model that takes a trim speed as NAME@SPEED (gtm-sp-cubic, gtm-sp-linear,
    /// gtm-long, gtm-long-cubic, gtm-design, rcam-long).
    model: String,
    /// Trim speeds in the model's speed unit: `a:b:step` or `v1,v2,...`.
    #[arg(long)]
    speeds: String,
    /// Shape, as for `certify` (a name, diag:, radii:, matrix: or file:).
    #[arg(long)]
    shape: Option<String>,
    /// Highest Lyapunov degree.
    #[arg(long, default_value_t = 4)]
    degree: u32,
    /// V-s iterations per degree at most.
    #[arg(long, default_value_t = 30)]
    max_iter: usize,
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

#[derive(Args)]
struct CoverageArgs {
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

#[derive(Args)]
struct PlotArgs {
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

#[derive(Args)]
struct VerifyArgs {
    /// Certificate file.
    file: PathBuf,
    /// Built-in model name or model file (default: the built-in model the certificate names).
    #[arg(long)]
    model: Option<String>,
    /// JSON report to write.
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(Args)]
struct BoundArgs {
    /// Built-in model name or model file.
    model: String,
    /// Shape, as for `certify`. Default: the paper's shape.
    #[arg(long)]
    shape: Option<String>,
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

#[derive(Args)]
struct ModelsArgs {
    /// One model to describe in full (a built-in name or a model file): its states, trim,
    /// box, linearisation, eigenvalues and shapes. Default: list every built-in model.
    model: Option<String>,
    /// Print the list as a JSON array.
    #[arg(long)]
    json: bool,
    #[command(subcommand)]
    action: Option<ModelsAction>,
}

#[derive(Subcommand)]
enum ModelsAction {
    /// Write a built-in model in the text model format (TOML).
    Export {
        /// Built-in model name.
        name: String,
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Args)]
struct SimulateArgs {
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

#[derive(Args)]
struct CertifyArgs {
    /// Built-in model name or model file.
    model: String,
    /// Shape N of p = x'Nx (model units): a shape name of the model, `diag:n1,n2,...`
    /// (N's diagonal), `radii:r1,r2,...` (N = diag(r)^-2), `matrix:a,b;c,d` (rows) or
    /// `file:PATH` (one row per line). Default: the model's first shape.
    #[arg(long)]
    shape: Option<String>,
    /// Highest Lyapunov degree; degrees 2, 4, ..., D are run, each warm-started from the
    /// previous best V.
    #[arg(long, default_value_t = 4)]
    degree: u32,
    /// V-s iterations per degree at most.
    #[arg(long, default_value_t = 30)]
    max_iter: usize,
    /// Level search in the gamma and beta steps: `linear` (2 SDPs per step), `bisection`
    /// (about 8, the seeds' way), or `auto` (linear up to 2 states, bisection above).
    #[arg(long, default_value = "auto", value_parser = ["auto", "linear", "bisection"])]
    level_search: String,
    /// V step: fix beta at beta* - b (beta* - beta_prev) before maximising the Gram margin.
    #[arg(long, default_value_t = 0.25)]
    v_step_backoff: f64,
    /// Replace the V step by a joint step in V and s2 (the bilinear term linearised, a
    /// trust region on s2, every point certified from scratch): `off`, `on-stall` (once
    /// the alternation slows down, until the joint steps converge) or `always`.
    #[arg(long, value_enum, default_value_t = JointStepArg::OnStall)]
    joint_step: JointStepArg,
    /// Relative tolerance of the gamma and beta bisections (a larger one leaves the
    /// multipliers the V step inherits further inside their feasible sets).
    #[arg(long, default_value_t = RoaOptions::default().bisect_rel_tol)]
    bisect_tol: f64,
    /// Certificate file to write. During the run it holds the best result so far (replaced
    /// atomically after each improving iteration), so an interrupted run can go on with
    /// `--start`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// JSON report to write (a Markdown summary is written beside it).
    #[arg(long)]
    report: Option<PathBuf>,
    /// SVG slice figure to write.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Also run the Monte Carlo upper bound with this many simulations (0: none); the
    /// report and the plot then show our bound instead of the paper's.
    #[arg(long, default_value_t = 0)]
    bound_sims: usize,
    /// Also prove the written certificate in exact arithmetic (`roaguard verify`); the exit
    /// code is then 0 only if that proof succeeds too.
    #[arg(long)]
    verify: bool,
    /// Resume from a certificate of this model (its V, coordinates and shape), for example
    /// one written by an earlier, interrupted run: with `--degree` equal to its degree the
    /// iteration continues at that degree, with a higher `--degree` it goes on from the
    /// next degree up.
    #[arg(long)]
    start: Option<PathBuf>,
    /// After the iteration (002's first round), run the union method's further rounds:
    /// `002` (002 Table 1, gtm-sp-cubic only) or `auto` (shapes placed on rays through the
    /// shape's principal directions and diagonals, no hand tuning).
    #[arg(long)]
    union: Option<String>,
    /// Models with uncertain parameters: also certify each of this many parameter values
    /// alone (evenly spaced over the interval), beside the robust result; with
    /// `--bound-sims` each also gets a Monte Carlo upper bound (default 3).
    #[arg(long)]
    grid: Option<usize>,
    /// Models with uncertain parameters: degree of V in the parameters (0: one common V;
    /// 1 or 2: a parameter-dependent V, 001 Prog 2; default 0).
    #[arg(long)]
    param_degree: Option<u32>,
    /// Extra degree of the gamma-step multiplier s2 for V of degree > 2 (default: 2 for
    /// models with at most 4 states, else 0; larger means bigger SDPs).
    #[arg(long)]
    s2_extra: Option<u32>,
    /// Interior-point iteration limit of each SDP solve (a solve that reaches it is a failed
    /// step).
    #[arg(long, default_value_t = SolverSettings::default().max_iter)]
    solver_max_iter: u32,
    /// Feasibility and gap tolerance of each SDP solve (smaller: more accurate multipliers
    /// near the numerical floor, more solver iterations).
    #[arg(long, default_value_t = SolverSettings::default().tolerance)]
    solver_tol: f64,
    /// SDP solver: `clarabel` (linked in), `csdp` (the `csdp` program, Debian package
    /// `coinor-csdp`; 20-70x faster on Gram blocks above 100) or `auto` (csdp for
    /// programs with a Gram block of 40 or more when it is installed, else clarabel).
    #[arg(long, default_value = "auto", value_parser = ["clarabel", "csdp", "auto"])]
    sdp_solver: String,
    /// When a degree starts from the previous degree's V, add `c (z'z)^(d/2)` (`norm:c`),
    /// `c V^(d/deg V)` (`power:c`, V's own level sets) or `c q` (`fit:c`, q the form of
    /// degree d most compatible with the field's top-degree terms and the previous V's
    /// multiplier; one extra SDP). `auto`: `fit:1e-6` where s2 has its minimal degree (more
    /// than 4 states, or `--s2-extra 0`), `norm:1e-4` otherwise.
    #[arg(long, default_value = "auto")]
    degree_seed: String,
    /// Models with uncertain parameters: write into this folder one monitor certificate per
    /// `--grid` value (the robust V, re-checked at that value with its trim) and a set file
    /// scheduled on the parameter, its bands clipped to the parameter's interval.
    #[arg(long)]
    out_set: Option<PathBuf>,
    /// Also require the certified set {V <= gamma} to lie inside the model's validity box
    /// (side constraints), so that the whole claim is where the polynomial model holds.
    #[arg(long)]
    inside_box: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// Run only the rows whose model name contains this text.
    #[arg(long)]
    only: Option<String>,
    /// V-s iterations per degree at most.
    #[arg(long, default_value_t = 100)]
    max_iter: usize,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Models(a) => cmd_models(a),
        Command::Simulate(a) => cmd_simulate(a),
        Command::Certify(a) => cmd_certify(a),
        Command::Inspect { file } => cmd_inspect(&file),
        Command::Bench(a) => cmd_bench(a),
        Command::Bound(a) => cmd_bound(a),
        Command::Verify(a) => cmd_verify(a),
        Command::Plot(a) => cmd_plot(a),
        Command::Coverage(a) => cmd_coverage(a),
        Command::Sweep(a) => cmd_sweep(a),
        Command::Codegen { file, out } => cmd_codegen(&file, out.as_deref()),
        Command::Upgrade(a) => cmd_upgrade(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn load(spec: &str) -> Result<PolyModel, String> {
    load_model(spec).map_err(|e| e.to_string())
}

fn cmd_models(a: ModelsArgs) -> Result<ExitCode, String> {
    if let Some(ModelsAction::Export { name, out }) = a.action {
        let text = match (builtin(&name), roaguard_models::builtin_parametric(&name)) {
            (Some(m), _) => to_toml(&m),
            (None, Some(pm)) => roaguard_models::modelfile::to_toml_parametric(&pm),
            (None, None) => {
                return Err(format!(
                    "no built-in model '{name}' (built-in: {}; with uncertain parameters: {})",
                    BUILTIN_NAMES.join(", "),
                    roaguard_models::PARAMETRIC_NAMES.join(", ")
                ))
            }
        };
        match out {
            Some(p) => {
                write_atomic(&p, text.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?
            }
            None => print!("{text}"),
        }
        return Ok(ExitCode::SUCCESS);
    }
    let models: Vec<PolyModel> = match &a.model {
        Some(spec) => vec![load(spec)?],
        None => BUILTIN_NAMES.iter().filter_map(|n| builtin(n)).collect(),
    };
    if a.json {
        let arr: Vec<serde_json::Value> = models
            .iter()
            .map(|m| {
                let mut trim = serde_json::Map::new();
                for s in &m.states {
                    trim.insert(s.name.clone(), s.trim.into());
                }
                for h in &m.held_inputs {
                    trim.insert(h.name.clone(), h.trim.into());
                }
                serde_json::json!({
                    "name": m.name,
                    "description": m.description,
                    "states": m.state_names(),
                    "units": m.states.iter().map(|s| s.unit.clone()).collect::<Vec<_>>(),
                    "degree": m.degree(),
                    "eigenvalues": m.eigenvalues().iter().map(|(re, im)| [*re, *im]).collect::<Vec<_>>(),
                    "trim": trim,
                    "shapes": m.shapes.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
                    "validity": m.validity.as_ref().map(|b| b.iter().map(|iv| [iv.lo, iv.hi]).collect::<Vec<_>>()),
                    "fingerprint": format!("{:016x}", m.fingerprint()),
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&arr).map_err(|e| e.to_string())?
        );
        return Ok(ExitCode::SUCCESS);
    }
    for m in &models {
        println!("{}  ({} states, degree {})", m.name, m.dim(), m.degree());
        if !m.description.is_empty() {
            println!("    {}", m.description);
        }
        let states: Vec<String> = m
            .states
            .iter()
            .map(|s| format!("{} [{}] = {:.6}", s.name, s.unit, s.trim))
            .collect();
        println!("    trim: {}", states.join(", "));
        if !m.held_inputs.is_empty() {
            let h: Vec<String> = m
                .held_inputs
                .iter()
                .map(|h| format!("{} [{}] = {:.6}", h.name, h.unit, h.trim))
                .collect();
            println!("    held: {}", h.join(", "));
        }
        let ev: Vec<String> = m
            .eigenvalues()
            .iter()
            .map(|(re, im)| {
                if *im == 0.0 {
                    format!("{re:.4}")
                } else {
                    format!("{re:.4}{im:+.4}i")
                }
            })
            .collect();
        println!("    eigenvalues: {}", ev.join(", "));
        if let Some(b) = &m.validity {
            let parts: Vec<String> = m
                .states
                .iter()
                .zip(b)
                .map(|(s, iv)| format!("{} in [{}, {}]", s.name, iv.lo, iv.hi))
                .collect();
            println!("    validity box: {}", parts.join(", "));
        }
        println!("    fingerprint: {:016x}", m.fingerprint());
        for c in &m.side {
            println!(
                "    side constraint: {} >= 0 ({})",
                c.g.to_string_with(&m.state_names(), 6),
                c.name
            );
        }
        println!(
            "    shapes: {}",
            m.shapes
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        if a.model.is_some() {
            describe_model(m);
        }
    }
    if a.model.is_some() {
        return Ok(ExitCode::SUCCESS);
    }
    for name in roaguard_models::PARAMETRIC_NAMES {
        let Some(pm) = roaguard_models::builtin_parametric(name) else {
            continue;
        };
        let params: Vec<String> = pm
            .params
            .iter()
            .map(|p| {
                format!(
                    "{} in [{}, {}] {} (nominal {})",
                    p.name, p.range.lo, p.range.hi, p.unit, p.nominal
                )
            })
            .collect();
        println!(
            "{name}  ({} states, uncertain: {}; certified robustly)",
            pm.dim(),
            params.join(", ")
        );
        println!("    {}", pm.nominal.description);
    }
    Ok(ExitCode::SUCCESS)
}

/// The details `roaguard models MODEL` adds: the linearisation, whether the trim is
/// exponentially stable, and each shape matrix with its check.
fn describe_model(m: &PolyModel) {
    let n = m.dim();
    let a = m.linearization();
    println!("    linearisation A = df/dx at trim (rows):");
    for i in 0..n {
        let row: Vec<String> = (0..n).map(|j| format!("{:>12.6}", a[i * n + j])).collect();
        println!("      {:<16} {}", m.states[i].name, row.join(" "));
    }
    match m.check_exponentially_stable() {
        Ok(()) => println!(
            "    the trim is exponentially stable (every eigenvalue has a negative real part)"
        ),
        Err(e) => println!("    NOT CERTIFIABLE: {e}"),
    }
    for s in &m.shapes {
        let check = roaguard_certifier::shape::check_shape_matrix(&s.matrix, n);
        println!(
            "    shape {}: {}",
            s.name,
            match check {
                Ok(()) => "symmetric, positive definite".to_string(),
                Err(e) => format!("UNUSABLE ({e})"),
            }
        );
    }
    for p in &m.published {
        println!("    published {} = {} ({})", p.key, p.value, p.source);
    }
}

fn cmd_simulate(a: SimulateArgs) -> Result<ExitCode, String> {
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
    let field = PolyField::new(&m.f);
    let mut opt = SimOptions::new(n);
    opt.t_end = a.t_end;
    opt.record = true;
    opt.converge_radius = vec![1e-9; n];
    let r = simulate(&field, &dx0, &opt);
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
        None => print!("{csv}"),
    }
    eprintln!(
        "outcome: {:?} at t = {:.3} s after {} steps",
        r.outcome,
        r.t,
        r.trajectory.len()
    );
    Ok(ExitCode::SUCCESS)
}

/// Resolves `--shape` to a name and a row-major matrix.
fn resolve_shape(m: &PolyModel, spec: Option<&str>) -> Result<(String, Vec<f64>), String> {
    let spec: ShapeSpec = match spec {
        Some(s) => s.parse()?,
        None => ShapeSpec::Named(m.default_shape().name.clone()),
    };
    Ok(spec.resolve(m)?)
}

/// The model a certificate names, or the one given with `--model`; an error when the
/// certificate is not bound to it.
fn certificate_model(
    cert: &roaguard_shared::Certificate,
    given: Option<&str>,
) -> Result<PolyModel, String> {
    let spec = given.map_or_else(|| cert.model_name.to_string(), str::to_string);
    let model = load(&spec).map_err(|e| {
        if given.is_none() {
            format!(
                "{e} (the certificate names model '{spec}'; pass --model FILE for a model file)"
            )
        } else {
            e
        }
    })?;
    let why = binding_mismatches(cert, &model);
    if !why.is_empty() {
        return Err(format!(
            "the certificate (model '{}', {} states) is not bound to model '{}' ({} states): {}",
            cert.model_name,
            cert.dim(),
            model.name,
            model.dim(),
            why.join("; ")
        ));
    }
    Ok(model)
}

/// `--plane a,q` as state indices (default: [`default_plane`]).
fn parse_plane(model: &PolyModel, names: Option<&[String]>) -> Result<(usize, usize), String> {
    let Some(names) = names else {
        return Ok(default_plane(model));
    };
    let idx = |s: &str| {
        model
            .states
            .iter()
            .position(|st| st.name == s)
            .ok_or_else(|| {
                format!(
                    "--plane: model '{}' has no state '{s}' (states: {})",
                    model.name,
                    model.state_names().join(", ")
                )
            })
    };
    match names {
        [x, y] if x != y => Ok((idx(x)?, idx(y)?)),
        _ => Err("--plane needs two different state names, e.g. alpha,q".into()),
    }
}

fn cmd_sweep(a: SweepArgs) -> Result<ExitCode, String> {
    use rayon::prelude::*;
    use roaguard_certifier::sweep::{
        bands, parse_shard, parse_speeds, point_file, point_model, shard_indices,
    };
    let speeds = parse_speeds(&a.speeds)?;
    let degrees = degrees_up_to(a.degree)?;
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
        eprintln!(
            "sweep {}: {} of {} trim speeds in this shard, degrees {:?}",
            a.model,
            mine.len(),
            speeds.len(),
            degrees
        );
        let results: Vec<Result<String, String>> = mine
            .par_iter()
            .map(|&i| {
                let v = speeds[i];
                let model = roaguard_models::builtin(&point_model(&a.model, v))
                    .ok_or_else(|| format!("no model at {v}"))?;
                let (shape_name, shape) = resolve_shape(&model, a.shape.as_deref())?;
                let opt = RoaOptions {
                    degrees: degrees.clone(),
                    max_iterations: a.max_iter,
                    level_search: LevelSearch::for_states(model.dim()),
                    ..RoaOptions::default()
                };
                let mut run = run_certify(model, shape_name, shape, opt, false)?;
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
                eprintln!("{line}");
                Ok(line)
            })
            .collect();
        for r in &results {
            if let Err(e) = r {
                return Err(e.clone());
            }
        }
    }
    // Assemble when every point's certificate is there (from this run or other shards).
    let files: Vec<PathBuf> = speeds
        .iter()
        .map(|v| point_file(&a.out_dir, &a.model, *v, "cert"))
        .collect();
    let missing: Vec<&PathBuf> = files.iter().filter(|f| !f.exists()).collect();
    if !missing.is_empty() {
        eprintln!(
            "{} of {} certificates missing (other shards, or points that did not certify): {}; rerun with --assemble when they are there",
            missing.len(),
            files.len(),
            missing.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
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

fn cmd_coverage(a: CoverageArgs) -> Result<ExitCode, String> {
    let cert = read_certificate(&a.file)?;
    let model = certificate_model(&cert, a.model.as_deref())?;
    let plane = parse_plane(&model, a.plane.as_deref())?;
    let c = coverage(&model, &cert, plane, a.grid)?;
    println!(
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

fn read_json(path: &Path) -> Result<serde_json::Value, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: not valid JSON: {e}", path.display()))
}

fn cmd_plot(a: PlotArgs) -> Result<ExitCode, String> {
    let cert = read_certificate(&a.file)?;
    let model = certificate_model(&cert, a.model.as_deref())?;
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
    eprintln!("plot written: {}", a.out.display());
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
        eprintln!("plot written: {}", h.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_verify(a: VerifyArgs) -> Result<ExitCode, String> {
    let (cert, digest) = read_certificate_file(&a.file)?;
    let spec = a
        .model
        .clone()
        .unwrap_or_else(|| cert.model_name.to_string());
    let model = load(&spec).map_err(|e| {
        if a.model.is_none() {
            format!(
                "{e} (the certificate names model '{spec}'; pass --model FILE for a model file)"
            )
        } else {
            e
        }
    })?;
    let r = verify(&cert, &model)?;
    println!(
        "{}: model {} (fingerprint {:016x} {})",
        a.file.display(),
        r.model,
        model.fingerprint(),
        if r.fingerprint_matches {
            "matches"
        } else {
            "DOES NOT MATCH"
        }
    );
    for why in &r.binding {
        println!("  not bound to the model: {why}");
    }
    for c in &r.conditions {
        if c.verified {
            println!(
                "  {:<18} proved: Gram {} x {}, lambda_min >= {:.3e} (||E||_F = {:.1e}){}",
                c.name,
                c.basis_size,
                c.basis_size,
                c.min_eig_lower,
                c.residual_frobenius,
                if c.name == "positivity" {
                    ""
                } else {
                    ", multiplier SOS"
                }
            );
        } else {
            println!(
                "  {:<18} NOT PROVED: {}",
                c.name,
                c.failure.as_deref().unwrap_or("unknown")
            );
        }
    }
    println!(
        "  {} (gamma = {}, beta = {}) in {:.2} s",
        if r.verified {
            "VERIFIED"
        } else {
            "NOT VERIFIED"
        },
        r.gamma,
        r.beta,
        r.wall_s
    );
    if r.verified {
        println!(
            "  certificate digest {digest:016x}: flight software pins this file with \
             Monitor::load_pinned / roaguard_monitor_load_pinned (fingerprint {:016x})",
            model.fingerprint()
        );
    }
    if let Some(path) = &a.report {
        let text = serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?;
        write_atomic(path, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(if r.verified {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn cmd_upgrade(a: UpgradeArgs) -> Result<ExitCode, String> {
    let bytes =
        std::fs::read(&a.file).map_err(|e| format!("{}: cannot read: {e}", a.file.display()))?;
    if !is_v1(&bytes) {
        return Err(format!(
            "{}: not a format version 1 certificate (nothing to upgrade)",
            a.file.display()
        ));
    }
    // The model name sits where it does in every version: right after the header.
    let named = bytes
        .get(roaguard_shared::HEADER_LEN..)
        .and_then(|p| postcard::take_from_bytes::<heapless::String<32>>(p).ok())
        .map(|(name, _)| name.to_string());
    let spec = a.model.clone().or(named).ok_or_else(|| {
        format!(
            "{}: cannot read the model name; pass --model",
            a.file.display()
        )
    })?;
    let model = load(&spec)?;
    let cert = upgrade_v1(&bytes, &model).map_err(|e| format!("{}: {e}", a.file.display()))?;
    eprintln!(
        "upgrade: proving {} again against model '{}'",
        a.file.display(),
        model.name
    );
    let r = verify(&cert, &model)?;
    if !r.verified {
        for c in r.conditions.iter().filter(|c| !c.verified) {
            eprintln!(
                "  {}: {}",
                c.name,
                c.failure.as_deref().unwrap_or("not proved")
            );
        }
        println!("{}: NOT VERIFIED, nothing written", a.file.display());
        return Ok(ExitCode::from(1));
    }
    let out = a.out.as_deref().unwrap_or(&a.file);
    let n = write_certificate(out, &cert)
        .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    println!(
        "{}: format version {} ({n} bytes), model fingerprint {:016x}, VERIFIED in {:.2} s",
        out.display(),
        roaguard_shared::FORMAT_VERSION,
        cert.model_fingerprint(),
        r.wall_s
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_bound(a: BoundArgs) -> Result<ExitCode, String> {
    let model = load(&a.model)?;
    let (shape_name, shape) = resolve_shape(&model, a.shape.as_deref())?;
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
    let pb = ProgressBar::new(a.sims as u64);
    pb.set_style(
        ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {pos}/{len} sims {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let r = monte_carlo_bound(&model, &shape, &opt, |sims, beta| {
        pb.set_position(sims as u64);
        if let Some(b) = beta {
            pb.set_message(format!("beta_MC = {b:.5}"));
        }
    })?;
    pb.finish_and_clear();
    let paper = model
        .published(&format!("beta_mc_{shape_name}"))
        .or_else(|| model.published("beta_mc"));
    match (r.beta_mc, &r.x_div_physical) {
        (Some(b), Some(x)) => {
            println!(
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
            println!(
                "  an initial condition that does not return to trim ({}): {}",
                r.x_div_fate.as_deref().unwrap_or("leaves"),
                parts.join(", ")
            );
        }
        _ => println!(
            "{}: every state tried returned to trim in {} simulations (no upper bound)",
            model.name, r.sims
        ),
    }
    println!(
        "  {} sims ({} not returning, {} undecided) in {:.2} s: {:.0} sims/s on {} threads",
        r.sims, r.divergent_runs, r.undecided_runs, r.wall_s, r.sims_per_s, r.threads
    );
    if let Some(path) = &a.report {
        let mut v = serde_json::to_value(&r).map_err(|e| e.to_string())?;
        v["model"] = model.name.clone().into();
        v["shape_name"] = shape_name.into();
        v["beta_mc_paper"] = paper.into();
        let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
        write_atomic(path, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        eprintln!("report written: {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn degrees_up_to(d: u32) -> Result<Vec<u32>, String> {
    if d < 2 || d % 2 == 1 || d > 8 {
        return Err(format!(
            "--degree must be an even number from 2 to 8, got {d}"
        ));
    }
    Ok((1..=d / 2).map(|k| 2 * k).collect())
}

/// `s` in `T'T = N / s` for a certificate's transform and shape (from the largest diagonal
/// entry of `N`).
fn transform_scale(c: &roaguard_shared::Certificate) -> f64 {
    let n = c.dim();
    let k = (0..n)
        .max_by(|&a, &b| c.shape[a * n + a].total_cmp(&c.shape[b * n + b]))
        .unwrap_or(0);
    let ttk: f64 = (0..n).map(|r| c.transform[r * n + k].powi(2)).sum();
    c.shape[k * n + k] / ttk
}

struct Run {
    model: PolyModel,
    problem: Problem,
    result: roaguard_certifier::roa::RoaResult,
    report: roaguard_certifier::report::CertifyReport,
}

impl Run {
    /// Writes the best result's certificate to `path` when it passed the post-solve check,
    /// and records the file in the report. Returns the certificate written.
    fn write_certificate(
        &mut self,
        path: &Path,
    ) -> Result<Option<roaguard_shared::Certificate>, String> {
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
}

fn run_certify(
    model: PolyModel,
    shape_name: String,
    shape: Vec<f64>,
    opt: RoaOptions,
    show: bool,
) -> Result<Run, String> {
    run_certify_from(model, shape_name, shape, opt, show, Start::Fresh, None)
}

/// Where [`run_certify_from`] starts.
#[derive(Clone, Copy)]
enum Start<'a> {
    /// From V_LIN.
    Fresh,
    /// From a certificate's V, in its own coordinates.
    Resume(&'a roaguard_shared::Certificate),
    /// From V_LIN of the nominal model, certifying for every parameter of the model's box
    /// (the `model` passed is then its nominal model; no checkpoints are written).
    Robust(&'a ParametricModel),
}

/// As [`run_certify`], from `start`; `checkpoint` is the certificate file kept up to date
/// with the best result during the run.
fn run_certify_from(
    model: PolyModel,
    shape_name: String,
    shape: Vec<f64>,
    opt: RoaOptions,
    show: bool,
    start: Start<'_>,
    checkpoint: Option<&Path>,
) -> Result<Run, String> {
    let problem = match start {
        Start::Resume(c) => {
            Problem::with_transform(&model, &c.transform, &c.shape, transform_scale(c))?
        }
        Start::Fresh => Problem::new(&model, &shape)?,
        Start::Robust(pm) => Problem::parametric(pm, &shape)?,
    };
    opt.validate()?;
    let size = check_program_size(&problem, &opt)?;
    let checkpoint = checkpoint.filter(|_| !matches!(start, Start::Robust(_)));
    let degrees = opt.degrees.clone();
    let pb = if show {
        ProgressBar::new_spinner()
    } else {
        ProgressBar::hidden()
    };
    pb.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    pb.enable_steady_tick(Duration::from_millis(120));
    let interactive = show && !pb.is_hidden();
    let on_iteration =
        |rec: &roaguard_certifier::roa::IterationRecord,
         improved: Option<&roaguard_certifier::roa::Certified>| {
            let line = format!(
            "degree {} iteration {:>2}: beta = {:.5} (best {:.5}), gamma step {:.2}s, beta step {:.2}s, {} {:.2}s, {} SDPs, Gram <= {}",
            rec.degree, rec.iteration, rec.beta, rec.best_beta, rec.t_gamma_s, rec.t_beta_s,
            if rec.joint { "joint step" } else { "V step" }, rec.t_v_s, rec.solves, rec.max_gram
        );
            if interactive {
                pb.println(&line);
                pb.set_message(format!(
                    "degree {} best beta {:.5}",
                    rec.degree, rec.best_beta
                ));
            } else if show {
                eprintln!("{line}");
            }
            // A long run keeps its best certificate on disk as it goes (atomically replaced),
            // so an interrupted run loses nothing and can go on with `--start`.
            // A resumed run never replaces the certificate it started from by a lower one.
            let floor = match start {
                Start::Resume(c) => c.beta,
                _ => 0.0,
            };
            if let (Some(path), Some(best)) = (checkpoint, improved) {
                let written = best.passes_checks()
                    && best.beta_model() > floor
                    && build_certificate(&model, best)
                        .ok()
                        .and_then(|c| write_certificate(path, &c).ok())
                        .is_some();
                if written {
                    let msg = format!(
                        "checkpoint: {} (beta {:.5})",
                        path.display(),
                        best.beta_model()
                    );
                    if interactive {
                        pb.println(&msg);
                    } else if show {
                        eprintln!("{msg}");
                    }
                }
            }
        };
    if show {
        let line = format!(
            "largest SOS program: Gram block <= {}, <= {} equality rows (degree {}); starting at degree {}",
            size.gram, size.rows, size.degree, degrees[0]
        );
        if interactive {
            pb.println(&line);
        } else {
            eprintln!("{line}");
        }
        pb.set_message(format!("degree {}: first certificate", degrees[0]));
    }
    let result = match start {
        Start::Resume(c) => certify_from(
            &problem,
            &certificate_v(c),
            Some(c.gamma),
            &opt,
            on_iteration,
        ),
        Start::Fresh | Start::Robust(_) => certify(&problem, &opt, on_iteration),
    };
    pb.finish_and_clear();
    let report = build_report(&model, &shape_name, &problem.shape, &degrees, &result);
    Ok(Run {
        model,
        problem,
        result,
        report,
    })
}

/// The union method's rounds after the first (`certify --union`): replaces the run's best
/// result by the re-certified union V, and rebuilds its report.
fn run_union(run: &mut Run, which: &str, opt: &RoaOptions) -> Result<(), String> {
    let start = run
        .result
        .best
        .clone()
        .ok_or("--union: the first round certified nothing")?;
    let rounds = match which {
        "002" => rounds_002(&run.model)?,
        "auto" => rounds_auto(&run.problem.shape, run.model.dim(), 2),
        other => return Err(format!("--union {other}: expected `002` or `auto`")),
    };
    eprintln!(
        "union method: {} more round(s) from beta {:.5}",
        rounds.len(),
        start.beta_model()
    );
    let (best, records) = union_rounds(&start, &rounds, opt, |r| {
        eprintln!(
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
    .ok_or("--union: the final V could not be certified")?;
    eprintln!(
        "union V certified: beta (own shape) {:.5}, gamma {:.5}",
        best.beta_model(),
        best.gamma.gamma
    );
    run.result.best = Some(best);
    let degrees = run.report.degrees_run.clone();
    run.report = build_report(
        &run.model,
        &run.report.shape_name,
        &run.problem.shape,
        &degrees,
        &run.result,
    );
    run.report.union_rounds = Some(records);
    Ok(())
}

impl CertifyArgs {
    /// The solver settings these arguments choose.
    fn solver_settings(&self) -> Result<SolverSettings, String> {
        let backend = match self.sdp_solver.as_str() {
            "csdp" => Backend::Csdp,
            "auto" => Backend::Auto,
            _ => Backend::Clarabel,
        };
        if backend == Backend::Csdp && !roaguard_certifier::sos::csdp::available() {
            return Err(format!(
                "--sdp-solver csdp: the `{}` program was not found on PATH (install the Debian \
                 package coinor-csdp, or use --sdp-solver clarabel)",
                roaguard_certifier::sos::csdp::CSDP_PROGRAM
            ));
        }
        Ok(SolverSettings {
            backend,
            max_iter: self.solver_max_iter,
            tolerance: self.solver_tol,
            ..SolverSettings::default()
        })
    }
}

fn cmd_certify(a: CertifyArgs) -> Result<ExitCode, String> {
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
    match a.union.as_deref() {
        None | Some("auto") => {}
        Some("002") => {
            rounds_002(&model)?;
        }
        Some(other) => return Err(format!("--union must be 002 or auto, got '{other}'")),
    }
    if a.inside_box {
        add_box_constraints(&mut model)?;
    }
    let (mut shape_name, mut shape) = resolve_shape(&model, a.shape.as_deref())?;
    let mut degrees = degrees_up_to(a.degree)?;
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
            if a.shape.is_some() && shape != c.shape.as_slice() {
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
            degrees.retain(|d| *d > d0 || (*d == d0 && a.degree == d0));
            if degrees.is_empty() {
                return Err(format!(
                    "--start {}: its V has degree {d0}; --degree must be at least that",
                    path.display()
                ));
            }
            eprintln!(
                "resuming from {} (degree {d0}, beta {:.5})",
                path.display(),
                c.beta
            );
            Some(c)
        }
    };
    eprintln!(
        "certifying {} with shape {} at degrees {:?}",
        model.name, shape_name, degrees
    );
    let search = level_search(&a.level_search, model.dim());
    let (degree_seed, degree_step_seed) =
        parse_degree_seed(&a.degree_seed, model.dim(), a.s2_extra)?;
    let opt = RoaOptions {
        degree_seed,
        degree_step_seed,
        s2_extra_degree: a.s2_extra,
        solver: a.solver_settings()?,
        degrees,
        max_iterations: a.max_iter,
        level_search: search,
        v_step_backoff: a.v_step_backoff,
        joint_step: match a.joint_step {
            JointStepArg::Off => JointStep::Off,
            JointStepArg::OnStall => JointStep::OnStall,
            JointStepArg::Always => JointStep::Always,
        },
        bisect_rel_tol: a.bisect_tol,
        ..RoaOptions::default()
    };
    let mut run = run_certify_from(
        model,
        shape_name,
        shape,
        opt.clone(),
        true,
        start.as_ref().map_or(Start::Fresh, Start::Resume),
        a.out.as_deref(),
    )?;
    if let Some(which) = &a.union {
        run_union(&mut run, which, &opt)?;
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
            eprintln!(
                "certificate written: {} (the starting certificate)",
                path.display()
            );
            written = Some(c.clone());
        }
    } else if let Some(path) = &a.out {
        written = run.write_certificate(path)?;
        if let Some(cert) = &written {
            eprintln!(
                "certificate written: {} ({} bytes, {} terms of V)",
                path.display(),
                run.report.certificate_bytes.unwrap_or(0),
                cert.v_coeffs.len()
            );
        }
    }
    let mut rep = run.report.clone();
    if a.bound_sims > 0 {
        let opt = BoundOptions {
            sims: a.bound_sims,
            ..BoundOptions::default()
        };
        let mc = monte_carlo_bound(&run.model, &run.problem.shape, &opt, |_, _| {})?;
        eprintln!(
            "Monte Carlo: beta_MC = {} after {} simulations ({:.0}/s)",
            mc.beta_mc
                .map_or("none found".into(), |b| format!("{b:.5}")),
            mc.sims,
            mc.sims_per_s
        );
        rep.monte_carlo = Some(mc);
    }
    if a.verify {
        match &written {
            Some(cert) => {
                let v = verify(cert, &run.model)?;
                eprintln!(
                    "exact verification: {}",
                    if v.verified { "proved" } else { "NOT PROVED" }
                );
                rep.exact_verification = Some(v);
            }
            None => eprintln!("--verify: no certificate was written (needs --out and a result)"),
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
        eprintln!("plot written: {}", path.display());
    }
    print_summary(&rep);
    if let Some(c) = below_start {
        println!(
            "  result: the starting certificate (degree {}, beta {:.5}), which the run did not improve on",
            c.v_degree_hi, c.beta
        );
        return Ok(ExitCode::SUCCESS);
    }
    let proved = match (&rep.exact_verification, a.verify) {
        (Some(v), _) => v.verified,
        (None, asked) => !asked,
    };
    if !rep.verified {
        eprintln!("NOT VERIFIED: no result passed the post-solve check; no certificate written");
        Ok(ExitCode::from(1))
    } else if !proved {
        eprintln!("NOT PROVED: the exact verification of the certificate failed (see the report)");
        Ok(ExitCode::from(1))
    } else {
        Ok(ExitCode::SUCCESS)
    }
}

/// `certify` for a model with uncertain parameters (seed 001): one common V certified for
/// every parameter value of the box, then fixed-parameter runs (and, with `--bound-sims`,
/// Monte Carlo bounds) on a grid of the box beside it.
fn cmd_certify_robust(a: CertifyArgs, mut pm: ParametricModel) -> Result<ExitCode, String> {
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
    let (shape_name, shape) = resolve_shape(&nominal, a.shape.as_deref())?;
    let degrees = degrees_up_to(a.degree)?;
    let params: Vec<String> = pm
        .params
        .iter()
        .map(|p| format!("{} in [{}, {}] {}", p.name, p.range.lo, p.range.hi, p.unit))
        .collect();
    eprintln!(
        "certifying {} with shape {} at degrees {:?} for every {}",
        nominal.name,
        shape_name,
        degrees,
        params.join(", ")
    );
    let (degree_seed, degree_step_seed) =
        parse_degree_seed(&a.degree_seed, nominal.dim(), a.s2_extra)?;
    let opt = RoaOptions {
        degrees: degrees.clone(),
        max_iterations: a.max_iter,
        level_search: level_search(&a.level_search, nominal.dim()),
        v_step_backoff: a.v_step_backoff,
        bisect_rel_tol: a.bisect_tol,
        v_param_degree: a.param_degree.unwrap_or(0),
        degree_seed,
        degree_step_seed,
        s2_extra_degree: a.s2_extra,
        solver: a.solver_settings()?,
        ..RoaOptions::default()
    };
    let run = run_certify_from(
        nominal.clone(),
        shape_name.clone(),
        shape.clone(),
        opt.clone(),
        true,
        Start::Robust(&pm),
        None,
    )?;
    let mut rep = run.report.clone();
    // Fixed-parameter runs on a grid of the box (one parameter: `--grid` values from lo to
    // hi; several: the nominal and the corners).
    let grid: Vec<Vec<f64>> = match pm.params.as_slice() {
        [p] => {
            let k = a.grid.unwrap_or(3).max(2);
            (0..k)
                .map(|i| {
                    // Rounded to 12 digits, so that names like `NAME[xcg=0.23]` read back
                    // as exactly the value certified.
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
    };
    if let (Some(dir), Some(best)) = (&a.out_set, run.result.best.as_ref()) {
        write_robust_set(dir, &pm, best, &shape, &grid, &opt)?;
    }
    let mut points = Vec::new();
    for theta in grid {
        let fixed = pm.at(&theta);
        let r = run_certify(
            fixed.clone(),
            shape_name.clone(),
            shape.clone(),
            opt.clone(),
            false,
        )?;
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
        eprintln!(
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
        eprintln!("plot written: {}", path.display());
    }
    print_summary(&rep);
    if let Some(r) = rep.robust.as_ref().and_then(|r| r.sphere_radius) {
        println!(
            "  certified sphere radius sqrt(beta) = {r:.5} for every {}",
            params.join(", ")
        );
    }
    if rep.verified && rep.beta > min_mc {
        eprintln!(
            "UNSOUND: the robust beta {:.5} exceeds a Monte Carlo upper bound {min_mc:.5}",
            rep.beta
        );
        return Ok(ExitCode::from(2));
    }
    if !rep.verified {
        eprintln!("NOT VERIFIED: no result passed the post-solve check");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// `certify --out-set`: the robust V at each grid value of the (single) parameter, re-checked
/// there (positivity, gamma and beta containment, with fresh multipliers, in that value's
/// own shifted coordinates) and written as a certificate of the model fixed at that value;
/// then the set file scheduled on the parameter. A value where a re-check fails gets no
/// certificate, and the set is not written.
fn write_robust_set(
    dir: &Path,
    pm: &ParametricModel,
    best: &roaguard_certifier::roa::Certified,
    shape: &[f64],
    grid: &[Vec<f64>],
    opt: &RoaOptions,
) -> Result<(), String> {
    use roaguard_certifier::roa::{certify_at, steps::StepStats};
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    let n = pm.dim();
    let param = &pm.params[0];
    let mut certs = Vec::new();
    for theta in grid {
        let fixed = pm.at(theta);
        let prob = Problem::with_transform(&fixed, &best.problem.t, shape, best.problem.scale)?;
        let v = roaguard_models::parametric::fix_params(&best.v, n, &pm.normalise(theta));
        let mut st = StepStats::default();
        let (g, b) = (best.gamma.gamma, best.beta.beta);
        let checked = certify_at(&prob, best.degree, &v, g, b, opt, &mut st);
        let Some(c) = checked.filter(|c| c.passes_checks()) else {
            return Err(format!(
                "--out-set: the robust V did not pass the re-check at {}={}; no set written",
                param.name, theta[0]
            ));
        };
        let cert = build_certificate(&fixed, &c)?;
        let path = dir.join(format!("{}.cert", fixed.name));
        write_certificate(&path, &cert).map_err(|e| format!("{}: {e}", path.display()))?;
        eprintln!(
            "  {} = {}: certificate {}",
            param.name,
            theta[0],
            path.display()
        );
        certs.push(std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?);
    }
    let values: Vec<f64> = grid.iter().map(|t| t[0]).collect();
    let mut band = roaguard_certifier::sweep::bands(&values);
    if let Some(first) = band.first_mut() {
        first.0 = first.0.max(param.range.lo);
    }
    // The last band ends just above the interval's end, so that [lo, hi) contains it.
    if let Some(last) = band.last_mut() {
        last.1 = f64::from_bits(last.1.min(param.range.hi).to_bits() + 1);
    }
    let set_path = dir.join(format!("{}.set", pm.nominal.name));
    write_set(&set_path, &band, &certs)?;
    eprintln!(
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

/// Writes a certificate set file: `certs[i]` scheduled on the band `bands[i]` (atomically).
/// Returns its size in bytes.
fn write_set(path: &Path, bands: &[(f64, f64)], certs: &[Vec<u8>]) -> Result<usize, String> {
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

/// `--degree-seed` for a model with `n` states and `--s2-extra` `s2_extra`: the seed and
/// its size `C`.
fn parse_degree_seed(
    spec: &str,
    n: usize,
    s2_extra: Option<u32>,
) -> Result<(DegreeSeed, f64), String> {
    if spec == "auto" {
        return Ok(auto_degree_seed(n, s2_extra));
    }
    let bad =
        || format!("--degree-seed '{spec}': expected auto, norm:C, power:C or fit:C with C > 0");
    let (kind, c) = spec.split_once(':').ok_or_else(bad)?;
    let c: f64 = c.parse().map_err(|_| bad())?;
    if !(c.is_finite() && c > 0.0) {
        return Err(bad());
    }
    match kind {
        "norm" => Ok((DegreeSeed::Norm, c)),
        "power" => Ok((DegreeSeed::Power, c)),
        "fit" => Ok((DegreeSeed::Fit, c)),
        _ => Err(bad()),
    }
}

/// `--degree-seed auto`: the fitted seed where s2 has its minimal degree, whose top-degree
/// tie holds a round seed's opening down (the F/A-18 quartic opened at 0.4991 with it and at
/// 0.8750 with `fit:1e-6`); the round seed elsewhere, where the fitted one does not apply.
fn auto_degree_seed(n: usize, s2_extra: Option<u32>) -> (DegreeSeed, f64) {
    if s2_extra.unwrap_or(roaguard_certifier::roa::steps::default_s2_extra(n)) == 0 {
        (DegreeSeed::Fit, 1e-6)
    } else {
        (DegreeSeed::Norm, 1e-4)
    }
}

/// `--joint-step` (see [`JointStep`]).
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum JointStepArg {
    Off,
    OnStall,
    Always,
}

/// The `--level-search` choice for a model with `n` states.
fn level_search(choice: &str, n: usize) -> LevelSearch {
    match choice {
        "bisection" => LevelSearch::Bisection,
        "linear" => LevelSearch::Linear,
        _ => LevelSearch::for_states(n),
    }
}

/// Writes a certify report as JSON at `path` and as Markdown beside it (atomically).
fn write_report(
    path: &Path,
    rep: &roaguard_certifier::report::CertifyReport,
) -> Result<(), String> {
    let json = serde_json::to_string_pretty(rep).map_err(|e| e.to_string())?;
    write_atomic(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    let md = path.with_extension("md");
    write_atomic(&md, markdown(rep).as_bytes()).map_err(|e| format!("{}: {e}", md.display()))?;
    eprintln!("report written: {} and {}", path.display(), md.display());
    Ok(())
}

/// `--inside-box`: the validity box as side constraints (the fingerprint, which covers the
/// vector field and the trim, does not change: the certificate holds for the same model).
fn add_box_constraints(model: &mut PolyModel) -> Result<(), String> {
    let b = model.box_side_constraints();
    if b.is_empty() {
        return Err(format!(
            "--inside-box: the model '{}' has no validity box",
            model.name
        ));
    }
    model.side.extend(b);
    Ok(())
}

fn print_summary(rep: &roaguard_certifier::report::CertifyReport) {
    println!(
        "{}: beta = {:.5} (paper {}), gamma = {:.5}, degree {}, {} iterations, {:.2} s, verified = {}",
        rep.model,
        rep.beta,
        rep.paper.beta_lower.map_or("-".into(), |b| b.to_string()),
        rep.gamma,
        rep.degree,
        rep.iterations,
        rep.wall_s,
        rep.verified
    );
    if let Some(m) = &rep.margins {
        println!(
            "  margins (min eig / max residual / basis): positivity {:.2e}/{:.1e}/{}, gamma {:.2e}/{:.1e}/{}, beta {:.2e}/{:.1e}/{}",
            m.positivity.min_eig,
            m.positivity.max_residual,
            m.positivity.basis_size,
            m.gamma_containment.min_eig,
            m.gamma_containment.max_residual,
            m.gamma_containment.basis_size,
            m.beta_containment.min_eig,
            m.beta_containment.max_residual,
            m.beta_containment.basis_size
        );
    }
    if rep.beta >= 0.99 * roaguard_certifier::roa::steps::MAX_BETA {
        println!(
            "  beta reached the largest level the search tries ({:e}, an ellipsoid 1e4 times the shape's): the region of attraction contains it and may be unbounded (a globally stable field)",
            roaguard_certifier::roa::steps::MAX_BETA
        );
    }
}

fn cmd_codegen(file: &Path, out: Option<&Path>) -> Result<ExitCode, String> {
    let bytes = std::fs::read(file).map_err(|e| format!("{}: {e}", file.display()))?;
    let code = roaguard_monitor_codegen::rust_source(&bytes)
        .map_err(|e| format!("{}: {e}", file.display()))?;
    match out {
        Some(p) => {
            write_atomic(p, code.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
            eprintln!("wrote {} (V and p of {})", p.display(), file.display());
        }
        None => print!("{code}"),
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_inspect(file: &Path) -> Result<ExitCode, String> {
    let (c, digest) = read_certificate_file(file)?;
    println!(
        "certificate {} ({}, digest {digest:016x})",
        file.display(),
        c.certifier_version
    );
    println!(
        "  model {} fingerprint {:016x} (field digest {:016x})",
        c.model_name,
        c.model_fingerprint(),
        c.field_digest
    );
    let states: Vec<String> = c
        .state_names
        .iter()
        .zip(&c.state_units)
        .zip(&c.trim)
        .map(|((n, u), t)| format!("{n} [{u}] trim {t:.6}"))
        .collect();
    println!("  states: {}", states.join(", "));
    println!(
        "  V: degree {}..{}, {} terms; gamma = {:.6}",
        c.v_degree_lo,
        c.v_degree_hi,
        c.v_coeffs.len(),
        c.gamma
    );
    println!(
        "  beta = {:.6} (level of x'Nx, x = deviation from trim)",
        c.beta
    );
    for (name, m) in [
        ("positivity", c.margin_positivity),
        ("gamma", c.margin_gamma),
        ("beta", c.margin_beta),
    ] {
        println!(
            "  {name}: min eig {:.3e}, max residual {:.3e}, basis {}, passes {}",
            m.min_eig,
            m.max_residual,
            m.basis_size,
            m.passes()
        );
    }
    let v = certificate_v(&c);
    println!("  V(0) = {}", v.eval(&vec![0.0; c.dim()]));
    Ok(ExitCode::SUCCESS)
}

fn cmd_bench(a: BenchArgs) -> Result<ExitCode, String> {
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
    println!("| model | shape | degrees | our beta | paper beta | MC ceiling | iterations | wall s | paper time | verified |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, shape, deg, paper, ptime) in rows {
        if a.only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let model = load(name)?;
        let (sname, smat) = resolve_shape(&model, Some(shape))?;
        let degrees = degrees_up_to(deg)?;
        let search = LevelSearch::for_states(model.dim());
        let mc = model
            .published(&format!("beta_mc_{shape}"))
            .or_else(|| model.published("beta_mc"));
        let (degree_seed, degree_step_seed) = auto_degree_seed(model.dim(), None);
        let opt = RoaOptions {
            degrees: degrees.clone(),
            max_iterations: a.max_iter,
            level_search: search,
            degree_seed,
            degree_step_seed,
            ..RoaOptions::default()
        };
        let run = run_certify(model, sname, smat, opt, false)?;
        let rep = &run.report;
        println!(
            "| {name} | {shape} | {} | {:.4} | {paper} | {} | {} | {:.1} | {ptime} | {} |",
            degrees
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join("/"),
            rep.beta,
            mc.map_or("-".into(), |m| m.to_string()),
            rep.iterations,
            rep.wall_s,
            rep.verified
        );
    }
    Ok(ExitCode::SUCCESS)
}
