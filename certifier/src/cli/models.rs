//! `roaguard models`.

use super::common::load;
use clap::{Args, Subcommand};
use roaguard_certifier::certificate::write_atomic;
use roaguard_models::modelfile::to_toml;
use roaguard_models::{builtin, PolyModel, BUILTIN_NAMES};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ModelsArgs {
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
pub enum ModelsAction {
    /// Write a built-in model in the text model format (TOML).
    Export {
        /// Built-in model name.
        name: String,
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

pub fn cmd_models(a: ModelsArgs) -> Result<ExitCode, String> {
    if let Some(ModelsAction::Export { name, out }) = a.action {
        let text = match (builtin(&name), roaguard_models::builtin_parametric(&name)) {
            (Some(m), _) => to_toml(&m),
            (None, Some(pm)) => roaguard_models::modelfile::to_toml_parametric(&pm),
            (None, None) => {
                return Err(format!(
                    "no built-in model '{name}' (built-in: {}, vdp-chain-K for K = 1..6; with uncertain parameters: {})",
                    BUILTIN_NAMES.join(", "),
                    roaguard_models::PARAMETRIC_NAMES.join(", ")
                ))
            }
        };
        match out {
            Some(p) => {
                write_atomic(&p, text.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?
            }
            None => out!("{text}"),
        }
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(spec) = a.model.as_deref().filter(|_| !a.json) {
        if list_parametric(spec) || list_nonpoly(spec) {
            return Ok(ExitCode::SUCCESS);
        }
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
        outln!(
            "{}",
            serde_json::to_string_pretty(&arr).map_err(|e| e.to_string())?
        );
        return Ok(ExitCode::SUCCESS);
    }
    for m in &models {
        outln!("{}  ({} states, degree {})", m.name, m.dim(), m.degree());
        if !m.description.is_empty() {
            outln!("    {}", m.description);
        }
        let list = |items: &mut dyn Iterator<Item = (&str, &str, f64)>| {
            items
                .map(|(name, unit, trim)| format!("{name} [{unit}] = {trim:.6}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut states = m
            .states
            .iter()
            .map(|s| (s.name.as_str(), s.unit.as_str(), s.trim));
        outln!("    trim: {}", list(&mut states));
        if !m.held_inputs.is_empty() {
            let mut held = m
                .held_inputs
                .iter()
                .map(|h| (h.name.as_str(), h.unit.as_str(), h.trim));
            outln!("    held: {}", list(&mut held));
        }
        let ev: Vec<String> = m
            .eigenvalues()
            .iter()
            .map(|e| roaguard_models::linear::format_eigenvalue(*e, 4))
            .collect();
        outln!("    eigenvalues: {}", ev.join(", "));
        if let Some(b) = &m.validity {
            let parts: Vec<String> = m
                .states
                .iter()
                .zip(b)
                .map(|(s, iv)| format!("{} in [{}, {}]", s.name, iv.lo, iv.hi))
                .collect();
            outln!("    validity box: {}", parts.join(", "));
        }
        outln!("    fingerprint: {:016x}", m.fingerprint());
        for c in &m.side {
            outln!(
                "    side constraint: {} >= 0 ({})",
                c.g.to_string_with(&m.state_names(), 6),
                c.name
            );
        }
        outln!(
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
        list_parametric(name);
    }
    for name in roaguard_models::NONPOLY_NAMES {
        list_nonpoly(name);
    }
    Ok(ExitCode::SUCCESS)
}

/// Prints the listing of the built-in model with uncertain parameters `name`; `false` when
/// there is none of that name.
fn list_parametric(name: &str) -> bool {
    let Some(pm) = roaguard_models::builtin_parametric(name) else {
        return false;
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
    outln!(
        "{name}  ({} states, uncertain: {}; certified robustly)",
        pm.dim(),
        params.join(", ")
    );
    outln!("    {}", pm.nominal.description);
    true
}

/// Prints the listing of the built-in model with a non-polynomial field `name`; `false`
/// when there is none of that name.
fn list_nonpoly(name: &str) -> bool {
    let Some(m) = roaguard_models::builtin_nonpoly(name) else {
        return false;
    };
    let states: Vec<&str> = m.states.iter().map(|s| s.name.as_str()).collect();
    outln!(
        "{name}  ({} state{}: {}; non-polynomial field, certified for its own equations inside its box)",
        m.dim(),
        if m.dim() == 1 { "" } else { "s" },
        states.join(", ")
    );
    outln!("    {}", m.description);
    true
}

/// The details `roaguard models MODEL` adds: the linearisation, whether the trim is
/// exponentially stable, and each shape matrix with its check.
pub fn describe_model(m: &PolyModel) {
    let n = m.dim();
    let a = m.linearization();
    outln!("    linearisation A = df/dx at trim (rows):");
    for i in 0..n {
        let row: Vec<String> = (0..n).map(|j| format!("{:>12.6}", a[i * n + j])).collect();
        outln!("      {:<16} {}", m.states[i].name, row.join(" "));
    }
    let side: Vec<&roaguard_models::Poly> = m.side.iter().map(|c| &c.g).collect();
    let flips = roaguard_certifier::sos::symmetry::field_flips(&m.f, n, &side);
    if flips.is_empty() {
        outln!("    sign symmetry: none (no flip of states maps the field to itself)");
    }
    for f in &flips {
        let names: Vec<&str> = (0..n)
            .filter(|i| f >> i & 1 == 1)
            .map(|i| m.states[i].name.as_str())
            .collect();
        outln!(
            "    sign symmetry: flipping {} maps the field to itself (the SOS programs split by it where the shape keeps it too)",
            names.join(", ")
        );
    }
    match m.check_exponentially_stable() {
        Ok(()) => outln!(
            "    the trim is exponentially stable (every eigenvalue has a negative real part)"
        ),
        Err(e) => outln!("    NOT CERTIFIABLE: {e}"),
    }
    for s in &m.shapes {
        let check = roaguard_certifier::shape::check_shape_matrix(&s.matrix, n);
        outln!(
            "    shape {}: {}",
            s.name,
            match check {
                Ok(()) => "symmetric, positive definite".to_string(),
                Err(e) => format!("UNUSABLE ({e})"),
            }
        );
    }
    for p in &m.published {
        outln!("    published {} = {} ({})", p.key, p.value, p.source);
    }
}
