//! `roaguard codegen`.

use super::common::check_outputs;
use super::EXIT_REFUSED;
use roaguard_certifier::certificate::write_atomic;
use roaguard_certifier::set_proof::prove_certificate;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct CodegenArgs {
    /// Certificate file. It is proved first (as `roaguard verify` proves it), since the
    /// generated module pins its digest for `Monitor::load_pinned`.
    file: PathBuf,
    /// The model file to prove it against (default: the built-in model it names).
    #[arg(long)]
    model: Option<String>,
    /// Rust file to write (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn cmd_codegen(a: CodegenArgs) -> Result<ExitCode, String> {
    check_outputs(&[("--out", a.out.as_deref())])?;
    // Read once: the bytes proved are the bytes whose digest the module pins.
    let bytes = roaguard_certifier::certificate::read_certificate_bytes(&a.file)?;
    let cert = roaguard_shared::decode(&bytes).map_err(|e| format!("{}: {e}", a.file.display()))?;
    let (proof, _) = prove_certificate(&cert, a.model.as_deref())?;
    if !proof.verified {
        log::error!(
            "{}: NOT VERIFIED (roaguard verify {} says why); no code generated, since it would pin this file",
            a.file.display(),
            a.file.display()
        );
        return Ok(ExitCode::from(EXIT_REFUSED));
    }
    let code = roaguard_monitor_codegen::rust_source(&bytes)
        .map_err(|e| format!("{}: {e}", a.file.display()))?;
    match &a.out {
        Some(p) => {
            write_atomic(p, code.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
            log::info!("wrote {} (V and p of {})", p.display(), a.file.display());
        }
        None => out!("{code}"),
    }
    Ok(ExitCode::SUCCESS)
}
