//! `roaguard codegen`.

use roaguard_certifier::certificate::write_atomic;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct CodegenArgs {
    /// Certificate file.
    file: PathBuf,
    /// Rust file to write (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn cmd_codegen(a: CodegenArgs) -> Result<ExitCode, String> {
    let bytes = roaguard_certifier::certificate::read_certificate_bytes(&a.file)?;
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
