//! The `roaguard` command line: flags parsed into typed values before any work starts
//! ([`flags`]), one module per subcommand, and one output channel ([`output`]). The work
//! itself is the library's (`roaguard_certifier::job` and the modules it uses).

// First, for its `outln!` and `out!` macros.
#[macro_use]
mod output;

mod bench;
mod bound;
mod certify;
mod certify_exact;
mod check;
mod codegen;
mod common;
mod flags;
mod models;
mod plot;
mod simulate;
mod sweep;
mod verify;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "roaguard",
    version,
    about = "Sum-of-squares region-of-attraction certificates for polynomial aircraft models"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Print only warnings and errors (no progress).
    #[arg(short, long, global = true)]
    quiet: bool,
    /// More detail on standard error: -v the solver's steps, -vv everything.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in models (states, degree, trim, eigenvalues, fingerprint), describe
    /// one model or model file, or export a built-in model.
    Models(models::ModelsArgs),
    /// Integrate one upset of a model and print or write the trajectory (CSV).
    Simulate(simulate::SimulateArgs),
    /// Certify a region of attraction and write the certificate, a JSON report and a plot.
    Certify(Box<certify::CertifyArgs>),
    /// Decode a certificate file and print what it claims.
    Inspect {
        /// Certificate file.
        file: PathBuf,
    },
    /// The flight monitor's verdicts for states read from a CSV file.
    Check(check::CheckArgs),
    /// Monte Carlo upper bound: search for upsets that do not return to trim.
    Bound(bound::BoundArgs),
    /// Prove a certificate's claims in exact arithmetic (exit code 0 only when verified).
    Verify(verify::VerifyArgs),
    /// Draw a certificate: a slice with the Monte Carlo bound, and the convergence history.
    Plot(plot::PlotArgs),
    /// Coverage: the share of the stable grid points of the validity box that are certified.
    Coverage(plot::CoverageArgs),
    /// Envelope sweep: certify a model at many trim speeds and write a certificate set.
    Sweep(sweep::SweepArgs),
    /// Generate straight-line Rust for a certificate's V and p, for
    /// `Monitor::with_compiled` (bit-identical to the monitor's own evaluation).
    Codegen(codegen::CodegenArgs),
    /// Reproduce the seeds' lower-bound table (our beta beside the paper's) and write it,
    /// with the machine, date and commit, to a results file.
    Bench(bench::BenchArgs),
    /// Convert a format version 1 certificate to the current format: checks it against its
    /// model, proves it again, and writes it only when verified.
    Upgrade(verify::UpgradeArgs),
}

/// Exit code: the claim was not proved, or the input was refused (a certificate that does
/// not verify, a file not bound to its model).
pub const EXIT_REFUSED: u8 = 1;
/// Exit code: bad input (a flag, file, field or value), reported before the work starts.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code: a certified claim failed a check of its own after the solve (UNSOUND: a
/// certified level above a Monte Carlo counterexample). Always printed, at error level.
pub const EXIT_UNSOUND: u8 = 3;

/// Parses the command line, runs the subcommand and maps an error to [`EXIT_BAD_INPUT`].
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    output::init(cli.quiet, cli.verbose);
    let result = match cli.command {
        Command::Models(a) => models::cmd_models(a),
        Command::Simulate(a) => simulate::cmd_simulate(a),
        Command::Certify(a) => certify::cmd_certify(*a),
        Command::Inspect { file } => verify::cmd_inspect(&file),
        Command::Bench(a) => bench::cmd_bench(a),
        Command::Bound(a) => bound::cmd_bound(a),
        Command::Check(a) => check::cmd_check(a),
        Command::Verify(a) => verify::cmd_verify(a),
        Command::Plot(a) => plot::cmd_plot(a),
        Command::Coverage(a) => plot::cmd_coverage(a),
        Command::Sweep(a) => sweep::cmd_sweep(a),
        Command::Codegen(a) => codegen::cmd_codegen(a),
        Command::Upgrade(a) => verify::cmd_upgrade(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            output::say(&format!("error: {e}"));
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}
