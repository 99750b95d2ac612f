//! The built-in models, by name, and loading a model from a name or a file.

use crate::design::design_model;
use crate::f18::{f18_model, ControlLaw};
use crate::gtm::{longitudinal, short_period, Damping};
use crate::model::PolyModel;
use crate::modelfile::{read_model_file, ModelFileError};
use std::path::Path;

/// Names of the built-in models, in the order `roaguard models` lists them.
pub const BUILTIN_NAMES: [&str; 8] = [
    "gtm-sp-cubic",
    "gtm-sp-linear",
    "gtm-long",
    "gtm-long-cubic",
    "gtm-design",
    "f18-baseline",
    "f18-revised",
    "toy-2d",
];

/// The built-in model `name`, or `None`.
pub fn builtin(name: &str) -> Option<PolyModel> {
    Some(match name {
        "gtm-sp-cubic" => short_period(Damping::Cubic),
        "gtm-sp-linear" => short_period(Damping::Linear),
        "gtm-long" => longitudinal(Damping::Linear),
        "gtm-long-cubic" => longitudinal(Damping::Cubic),
        "gtm-design" => design_model(),
        "f18-baseline" => f18_model(ControlLaw::Baseline),
        "f18-revised" => f18_model(ControlLaw::Revised),
        "toy-2d" => crate::toy::van_der_pol(),
        _ => return None,
    })
}

/// Loads a built-in model by name, or else a model file by path.
pub fn load_model(spec: &str) -> Result<PolyModel, ModelFileError> {
    if let Some(m) = builtin(spec) {
        return Ok(m);
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(ModelFileError {
            file: spec.into(),
            line: None,
            field: "(model)".into(),
            message: format!(
                "neither a built-in model ({}) nor an existing file",
                BUILTIN_NAMES.join(", ")
            ),
        });
    }
    read_model_file(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_is_valid_hurwitz_and_at_equilibrium() {
        for name in BUILTIN_NAMES {
            let m = builtin(name).unwrap();
            m.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(m.name, name);
            assert!(
                m.equilibrium_residual() < 1e-9,
                "{name}: residual {}",
                m.equilibrium_residual()
            );
            assert!(
                crate::linear::is_hurwitz(&m.linearization(), m.dim()),
                "{name} is not Hurwitz: {:?}",
                m.eigenvalues()
            );
        }
    }

    #[test]
    fn unknown_names_and_missing_files_are_clear_errors() {
        let e = load_model("no-such-model").unwrap_err();
        assert!(e.to_string().contains("gtm-sp-cubic"), "{e}");
    }
}
