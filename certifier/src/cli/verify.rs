//! `roaguard verify`, `inspect` and `upgrade`.

use super::common::load;
use super::EXIT_REFUSED;
use clap::Args;
use roaguard_certifier::certificate::{
    certificate_v, decode_certificate_file, old_version, read_certificate_bytes, upgrade_v1,
    upgrade_v2, write_atomic, write_certificate,
};
use roaguard_certifier::set_proof::{model_spec, prove_certificate, prove_set};
use roaguard_certifier::verify::verify;
use roaguard_shared::ModelKind;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args)]
pub struct VerifyArgs {
    /// Certificate file, or certificate set file (`roaguard sweep` writes them): every entry
    /// is then proved against the built-in model it names.
    file: PathBuf,
    /// Built-in model name or model file (default: the built-in model the certificate names).
    #[arg(long)]
    model: Option<String>,
    /// JSON report to write.
    #[arg(long)]
    report: Option<PathBuf>,
}

pub fn cmd_verify(a: VerifyArgs) -> Result<ExitCode, String> {
    let bytes = read_certificate_bytes(&a.file)?;
    if bytes.starts_with(&roaguard_shared::set::SET_MAGIC) {
        return verify_set(&a, &bytes);
    }
    let (cert, digest) = decode_certificate_file(&a.file, &bytes)?;
    let (r, fingerprint) = prove_certificate(&cert, a.model.as_deref())?;
    // Where the claim holds: inside the validity box or beyond it (polynomial models; an
    // exact-equation certificate holds only inside its box by construction).
    let inside_box = match (r.verified, cert.model_kind) {
        (true, ModelKind::Polynomial) => {
            let model = load(&model_spec(&cert, a.model.as_deref())?)?;
            roaguard_certifier::containment::prove_inside_box(&cert, &model)?
        }
        _ => None,
    };
    outln!(
        "{}: model {} (fingerprint {:016x} {})",
        a.file.display(),
        r.model,
        fingerprint,
        if r.fingerprint_matches {
            "matches"
        } else {
            "DOES NOT MATCH"
        }
    );
    for why in &r.binding {
        outln!("  not bound to the model: {why}");
    }
    for c in &r.conditions {
        if c.verified {
            outln!(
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
            outln!(
                "  {:<18} NOT PROVED: {}",
                c.name,
                c.failure.as_deref().unwrap_or("unknown")
            );
        }
    }
    outln!(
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
    if let Some(b) = &inside_box {
        outln!("  {}", b.describe());
    }
    if r.verified {
        outln!(
            "  certificate digest {digest:016x}: flight software pins this file with \
             Monitor::load_pinned / roaguard_monitor_load_pinned (fingerprint {fingerprint:016x})"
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
        ExitCode::from(EXIT_REFUSED)
    })
}

/// `verify FILE.set`: every entry proved against the built-in model it names, at a point of
/// its own cell; the set digest printed when all are.
fn verify_set(a: &VerifyArgs, bytes: &[u8]) -> Result<ExitCode, String> {
    if a.model.is_some() {
        return Err(format!(
            "{}: --model applies to one certificate; each entry of a set is proved against the built-in model it names",
            a.file.display()
        ));
    }
    let proof = prove_set(bytes, |e| {
        let cell: Vec<String> = e
            .cell
            .iter()
            .map(|(lo, hi)| format!("[{lo}, {hi})"))
            .collect();
        match (&e.refused, &e.report) {
            (Some(why), _) => outln!("  entry {} {}: REFUSED: {why}", e.index, cell.join(" x ")),
            (None, Some(r)) => {
                let failed: Vec<String> = r
                    .binding
                    .iter()
                    .cloned()
                    .chain(r.conditions.iter().filter(|c| !c.verified).map(|c| {
                        format!(
                            "{}: {}",
                            c.name,
                            c.failure.as_deref().unwrap_or("not proved")
                        )
                    }))
                    .collect();
                if r.verified {
                    outln!(
                        "  entry {} {}: model {}, VERIFIED (gamma = {}, beta = {})",
                        e.index,
                        cell.join(" x "),
                        r.model,
                        r.gamma,
                        r.beta
                    );
                } else {
                    outln!(
                        "  entry {} {}: model {}, NOT VERIFIED: {}",
                        e.index,
                        cell.join(" x "),
                        r.model,
                        failed.join("; ")
                    );
                }
            }
            (None, None) => {}
        }
    })
    .map_err(|e| format!("{}: {e}", a.file.display()))?;
    let proved = proof.entries.iter().filter(|e| e.verified()).count();
    if proof.verified() {
        outln!(
            "{}: certificate set of {} entries, VERIFIED; set digest {:016x}: flight software pins this file with ScheduledSet::load_pinned",
            a.file.display(),
            proof.entries.len(),
            proof.digest
        );
        Ok(ExitCode::SUCCESS)
    } else {
        outln!(
            "{}: certificate set NOT VERIFIED ({proved} of {} entries proved)",
            a.file.display(),
            proof.entries.len()
        );
        Ok(ExitCode::from(EXIT_REFUSED))
    }
}

/// `inspect FILE.set`: each entry's cell, model and levels, unproved.
fn inspect_set(file: &Path, bytes: &[u8]) -> Result<ExitCode, String> {
    let entries = roaguard_shared::set::decode_set(bytes)
        .map_err(|e| format!("{}: not a certificate set: {e}", file.display()))?;
    outln!(
        "certificate set {} ({} scheduling variable{}, set digest {:016x}; `roaguard verify` proves it)",
        file.display(),
        entries.dims(),
        if entries.dims() == 1 { "" } else { "s" },
        roaguard_shared::certificate_digest(bytes)
    );
    for (k, e) in entries.enumerate() {
        let cell: Vec<String> = e.cell[..e.dims]
            .iter()
            .map(|(lo, hi)| format!("[{lo}, {hi})"))
            .collect();
        match roaguard_shared::decode(e.cert) {
            Ok(c) => outln!(
                "  entry {k} {}: model {}, degree {}, gamma {}, beta {}",
                cell.join(" x "),
                c.model_name,
                c.v_degree_hi,
                c.gamma,
                c.beta
            ),
            Err(err) => outln!("  entry {k} {}: does not load: {err}", cell.join(" x ")),
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Args)]
pub struct UpgradeArgs {
    /// Certificate file of format version 1 or 2.
    file: PathBuf,
    /// Model name or model file (default: the name recorded in the certificate).
    #[arg(long)]
    model: Option<String>,
    /// Where to write the converted certificate (default: replace FILE).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn cmd_upgrade(a: UpgradeArgs) -> Result<ExitCode, String> {
    let bytes = read_certificate_bytes(&a.file)?;
    let Some(version) = old_version(&bytes) else {
        return Err(format!(
            "{}: not a format version 1 or 2 certificate (nothing to upgrade)",
            a.file.display()
        ));
    };
    // The model name sits where it does in every version: right after the header.
    let named = bytes
        .get(roaguard_shared::HEADER_LEN..)
        .and_then(|p| postcard::take_from_bytes::<heapless::String<32>>(p).ok())
        .map(|(name, _)| name.to_string());
    let spec = match (a.model.clone(), named) {
        (Some(given), _) => given,
        (None, Some(name)) => {
            roaguard_models::catalog::check_builtin_name(&name).map_err(|e| {
                format!(
                    "{}: the certificate names model '{name}': {e}; pass --model FILE with the model file it was certified for",
                    a.file.display()
                )
            })?;
            name.to_string()
        }
        (None, None) => {
            return Err(format!(
                "{}: cannot read the model name; pass --model",
                a.file.display()
            ))
        }
    };
    let in_file = |e: String| format!("{}: {e}", a.file.display());
    // A non-polynomial model: the file is about its exact equations, and verify_exact
    // checks the binding to the Taylor model on the file's box.
    let (cert, r) = match roaguard_models::load_nonpoly(&spec).map_err(|e| e.to_string())? {
        Some(m) if version == 2 => {
            let cert = upgrade_v2(&bytes, ModelKind::ExactEquations)
                .map_err(|e| in_file(e.to_string()))?;
            log::info!(
                "upgrade: proving {} again against the exact equations of '{}'",
                a.file.display(),
                m.name
            );
            let r = roaguard_certifier::nonpoly::verify_exact(&cert, &m)?;
            (cert, r)
        }
        Some(m) => {
            return Err(in_file(format!(
                "a version 1 file cannot be about the exact equations of '{}'",
                m.name
            )))
        }
        None => {
            let model = load(&spec)?;
            let upgraded = if version == 1 {
                upgrade_v1(&bytes, &model)
            } else {
                upgrade_v2(&bytes, model.kind)
            };
            let cert = match upgraded {
                Ok(c) => c,
                // Not bound to the model: refused, as `verify` refuses it (exit code 1).
                Err(roaguard_certifier::error::Error::NotBound(why)) => {
                    log::warn!("  {why}");
                    outln!("{}: NOT VERIFIED, nothing written", a.file.display());
                    return Ok(ExitCode::from(EXIT_REFUSED));
                }
                Err(e) => return Err(in_file(e.to_string())),
            };
            log::info!(
                "upgrade: proving {} again against model '{}'",
                a.file.display(),
                model.name
            );
            let r = verify(&cert, &model)?;
            (cert, r)
        }
    };
    if !r.verified {
        for why in &r.binding {
            log::info!("  not bound to the model: {why}");
        }
        for c in r.conditions.iter().filter(|c| !c.verified) {
            log::info!(
                "  {}: {}",
                c.name,
                c.failure.as_deref().unwrap_or("not proved")
            );
        }
        outln!("{}: NOT VERIFIED, nothing written", a.file.display());
        return Ok(ExitCode::from(EXIT_REFUSED));
    }
    let out = a.out.as_deref().unwrap_or(&a.file);
    let n = write_certificate(out, &cert)
        .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    outln!(
        "{}: format version {} ({n} bytes), model fingerprint {:016x}, VERIFIED in {:.2} s",
        out.display(),
        roaguard_shared::FORMAT_VERSION,
        cert.model_fingerprint(),
        r.wall_s
    );
    Ok(ExitCode::SUCCESS)
}

pub fn cmd_inspect(file: &Path) -> Result<ExitCode, String> {
    let bytes = read_certificate_bytes(file)?;
    if bytes.starts_with(&roaguard_shared::set::SET_MAGIC) {
        return inspect_set(file, &bytes);
    }
    let (c, digest) = decode_certificate_file(file, &bytes)?;
    outln!(
        "certificate {} ({}, digest {digest:016x})",
        file.display(),
        c.certifier_version
    );
    outln!(
        "  model {}: the file's model fields have fingerprint {:016x} (field digest {:016x}); `roaguard verify` compares them with the model's",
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
    outln!("  states: {}", states.join(", "));
    if !c.validity_lo.is_empty() {
        let b: Vec<String> = c
            .state_names
            .iter()
            .zip(c.validity_lo.iter().zip(&c.validity_hi))
            .map(|(n, (lo, hi))| format!("{n} in [{lo:.6}, {hi:.6}]"))
            .collect();
        outln!("  limited to the box: {}", b.join(", "));
        if c.model_kind == ModelKind::Polynomial {
            let (beyond, _) = roaguard_certifier::containment::ellipsoid_beyond_box(&c);
            if beyond.is_empty() {
                outln!(
                    "  whether {{V <= gamma}} stays inside the box: `roaguard verify` decides it"
                );
            } else {
                outln!(
                    "  the certified set reaches outside the box ({}), as the file claims: there the claim is about the polynomial model only",
                    beyond.join(", ")
                );
            }
        }
    }
    outln!("  about the {}", c.model_kind.describe());
    outln!(
        "  V: degree {}..{}, {} terms; gamma = {:.6}",
        c.v_degree_lo,
        c.v_degree_hi,
        c.v_coeffs.len(),
        c.gamma
    );
    outln!(
        "  beta = {:.6} (level of x'Nx, x = deviation from trim)",
        c.beta
    );
    for (name, m) in [
        ("positivity", c.margin_positivity),
        ("gamma", c.margin_gamma),
        ("beta", c.margin_beta),
    ] {
        outln!(
            "  {name}: min eig {:.3e}, max residual {:.3e}, basis {}, passes {}",
            m.min_eig,
            m.max_residual,
            m.basis_size,
            m.passes()
        );
    }
    let v = certificate_v(&c);
    outln!("  V(0) = {}", v.eval(&vec![0.0; c.dim()]));
    Ok(ExitCode::SUCCESS)
}
