//! Helpers the subcommands share: models and shapes by name, certificates with their models.

use roaguard_certifier::certificate::binding_mismatches;
use roaguard_certifier::plot::default_plane;
use roaguard_certifier::shape::ShapeSpec;
use roaguard_models::{load_model, PolyModel};
use std::path::Path;

/// Refuses, before any work starts, an output path that exists and is not a regular file
/// (a directory, a device such as `/dev/full`, a pipe): files are replaced by renaming, which
/// would put a regular file in its place.
pub fn check_outputs(outputs: &[(&str, Option<&Path>)]) -> Result<(), String> {
    for (flag, path) in outputs {
        let Some(path) = path else { continue };
        if let Ok(meta) = std::fs::metadata(path) {
            if !meta.is_file() {
                return Err(format!(
                    "{flag} {}: exists and is not a regular file (a directory, device or pipe is not replaced); name a file",
                    path.display()
                ));
            }
        }
    }
    Ok(())
}

pub fn load(spec: &str) -> Result<PolyModel, String> {
    load_model(spec).map_err(|e| e.to_string())
}

/// Resolves `--shape` to a name and a row-major matrix.
/// The shape `spec` names for model `m` (default: the model's first shape), checked.
pub fn resolve_shape(
    m: &PolyModel,
    spec: Option<&ShapeSpec>,
) -> Result<(String, Vec<f64>), String> {
    Ok(ShapeSpec::resolve_or_default(spec, m)?)
}

/// The model a certificate names, or the one given with `--model`; an error when the
/// certificate is not bound to it.
pub fn certificate_model(
    cert: &roaguard_shared::Certificate,
    given: Option<&str>,
) -> Result<PolyModel, String> {
    let spec = roaguard_certifier::set_proof::model_spec(cert, given)?;
    let model = load(&spec)?;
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
pub fn parse_plane(model: &PolyModel, names: Option<&[String]>) -> Result<(usize, usize), String> {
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

pub fn read_json(path: &Path) -> Result<serde_json::Value, String> {
    let text = roaguard_models::files::read_text(
        path,
        roaguard_models::files::MAX_TEXT_BYTES,
        "a JSON file",
    )
    .map_err(|e| e.to_string())?;
    serde_json::from_str(&text).map_err(|e| format!("{}: not valid JSON: {e}", path.display()))
}

pub fn print_summary(rep: &roaguard_certifier::report::CertifyReport) {
    outln!(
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
        outln!(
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
        outln!(
            "  beta reached the largest level the search tries ({:e}, an ellipsoid 1e4 times the shape's): the region of attraction contains it and may be unbounded (a globally stable field)",
            roaguard_certifier::roa::steps::MAX_BETA
        );
    }
}

/// A certificate file and the model it is bound to (`model`, or the one the file names).
pub fn certificate_and_model(
    file: &Path,
    model: Option<&str>,
) -> Result<(roaguard_shared::Certificate, PolyModel), String> {
    let cert = roaguard_certifier::certificate::read_certificate(file)?;
    let model = certificate_model(&cert, model)?;
    Ok((cert, model))
}
