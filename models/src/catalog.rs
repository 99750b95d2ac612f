//! The built-in models, by name, and loading a model from a name or a file.

use crate::design::{design_model, design_model_at};
use crate::f18::{f18_model, ControlLaw};
use crate::gtm::{longitudinal, longitudinal_at, short_period, short_period_at, Damping};
use crate::model::PolyModel;
use crate::modelfile::{read_model_file, ModelFileError};
use std::path::Path;

/// Names of the built-in models, in the order `roaguard models` lists them.
pub const BUILTIN_NAMES: [&str; 11] = [
    "gtm-sp-cubic",
    "gtm-sp-linear",
    "gtm-long",
    "gtm-long-cubic",
    "gtm-design",
    "f18-baseline",
    "f18-revised",
    "rcam-sp",
    "rcam-long",
    "toy-2d",
    "toy-1d-rational",
];

/// Names of the built-in models with uncertain parameters (robust analyses).
pub const PARAMETRIC_NAMES: [&str; 3] = ["rcam-sp-xcg", "rcam-long-xcg", "toy-1d-param"];

/// Names of the built-in models with non-polynomial fields (certified for their own
/// equations through a rigorous expansion, [`crate::nonpoly`]).
pub const NONPOLY_NAMES: [&str; 3] = ["gtm-design-exact", "f18-baseline-exact", "sin-decay"];

/// The built-in non-polynomial model `name`, or `None`.
pub fn builtin_nonpoly(name: &str) -> Option<crate::nonpoly::NonPolyModel> {
    match name {
        "gtm-design-exact" => Some(crate::design::design_exact_model()),
        "sin-decay" => Some(crate::nonpoly::sin_decay()),
        "f18-baseline-exact" => Some(crate::f18_full::f18_exact_model(
            crate::f18::ControlLaw::Baseline,
        )),
        _ => None,
    }
}

/// The non-polynomial model `spec`: a built-in name ([`NONPOLY_NAMES`]) or a model file with
/// `field = "exact"`; `Ok(None)` for anything else (a polynomial model, or no such file).
pub fn load_nonpoly(spec: &str) -> Result<Option<crate::nonpoly::NonPolyModel>, ModelFileError> {
    if let Some(m) = builtin_nonpoly(spec) {
        return Ok(Some(m));
    }
    let path = Path::new(spec);
    if builtin(spec).is_some() || !path.is_file() {
        return Ok(None);
    }
    crate::modelfile::read_exact_file(path)
}

/// The built-in parametric model `name`, or `None`.
pub fn builtin_parametric(name: &str) -> Option<crate::ParametricModel> {
    match name {
        "rcam-sp-xcg" => Some(crate::rcam::short_period_xcg()),
        "rcam-long-xcg" => Some(crate::rcam::longitudinal_xcg()),
        "toy-1d-param" => Some(crate::parametric::toy_cubic()),
        _ => None,
    }
}

/// The built-in model `name`, or `None`. A parametric built-in at fixed parameter values
/// in its box is `NAME[p=v,...]` (`rcam-sp-xcg[xcg=0.15]`). The GTM models also take a trim speed,
/// `NAME@SPEED` in the model's speed unit (`gtm-sp-cubic@40` is trimmed at 40 m/s,
/// `gtm-design@140` at 140 ft/s), for envelope sweeps; `vdp-chain-K` is the scaling family
/// of K coupled oscillators (2K states, K from 1 to 6, [`crate::toy::van_der_pol_chain`]); the two RCAM models with uncertain
/// centre of gravity take both (`rcam-sp-xcg@85[xcg=0.25]`), and the GTM short-period and
/// longitudinal models a flight-path angle in degrees (`gtm-sp-cubic@45[fpa=3]`, climbing), for two-variable
/// envelopes.
pub fn builtin(name: &str) -> Option<PolyModel> {
    let (head, fixed) = match name.split_once('[') {
        Some((h, rest)) => (h, Some(rest.strip_suffix(']')?)),
        None => (name, None),
    };
    let (base, speed) = match head.split_once('@') {
        Some((b, s)) => (
            b,
            Some(
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v > 0.0)?,
            ),
        ),
        None => (head, None),
    };
    // A trim that does not converge, or a trim point that is not an equilibrium, is no
    // model to certify.
    let converged = |m: PolyModel| (m.equilibrium_residual() < 1e-9).then_some(m);
    if let Some(body) = fixed {
        let pm = match (base, speed) {
            (b, None) => builtin_parametric(b),
            ("rcam-sp-xcg", Some(v)) => Some(crate::rcam::xcg_model_at(true, v)),
            ("rcam-long-xcg", Some(v)) => Some(crate::rcam::xcg_model_at(false, v)),
            _ => None,
        };
        if let Some(pm) = pm {
            let mut theta: Vec<f64> = pm.params.iter().map(|p| p.nominal).collect();
            for item in body.split(',') {
                let (k, v) = item.split_once('=')?;
                let i = pm.params.iter().position(|p| p.name == k.trim())?;
                theta[i] = v.trim().parse().ok().filter(|v: &f64| v.is_finite())?;
            }
            let inside = pm
                .params
                .iter()
                .zip(&theta)
                .all(|(p, t)| (p.range.lo..=p.range.hi).contains(t));
            return inside.then(|| pm.at(&theta)).and_then(converged);
        }
        let (k, g) = body.split_once('=')?;
        let g: f64 = g
            .trim()
            .parse()
            .ok()
            .filter(|g: &f64| g.is_finite() && g.abs() <= 15.0)?;
        if k.trim() != "fpa" {
            return None;
        }
        let v = speed.unwrap_or(crate::gtm::V_TRIM);
        let m = match base {
            "gtm-sp-cubic" => crate::gtm::short_period_trim(Damping::Cubic, v, g),
            "gtm-sp-linear" => crate::gtm::short_period_trim(Damping::Linear, v, g),
            "gtm-long" => crate::gtm::longitudinal_trim(Damping::Linear, v, g),
            "gtm-long-cubic" => crate::gtm::longitudinal_trim(Damping::Cubic, v, g),
            _ => return None,
        };
        return converged(m);
    }
    if let Some(v) = speed {
        let m = match base {
            "gtm-sp-cubic" => short_period_at(Damping::Cubic, v),
            "gtm-sp-linear" => short_period_at(Damping::Linear, v),
            "gtm-long" => longitudinal_at(Damping::Linear, v),
            "gtm-long-cubic" => longitudinal_at(Damping::Cubic, v),
            "gtm-design" => design_model_at(v),
            "rcam-long" => crate::rcam::longitudinal_at(v),
            _ => return None,
        };
        return converged(m);
    }
    Some(match name {
        "gtm-sp-cubic" => short_period(Damping::Cubic),
        "gtm-sp-linear" => short_period(Damping::Linear),
        "gtm-long" => longitudinal(Damping::Linear),
        "gtm-long-cubic" => longitudinal(Damping::Cubic),
        "gtm-design" => design_model(),
        "f18-baseline" => f18_model(ControlLaw::Baseline),
        "f18-revised" => f18_model(ControlLaw::Revised),
        "rcam-sp" => crate::rcam::short_period(),
        "rcam-long" => crate::rcam::longitudinal_at(90.0),
        "toy-2d" => crate::toy::van_der_pol(),
        "toy-1d-rational" => crate::toy::rational(),
        _ => {
            let k = name.strip_prefix("vdp-chain-")?.parse().ok()?;
            return crate::toy::van_der_pol_chain(k);
        }
    })
}

/// A built-in parametric model by name, or a model file that declares uncertain parameters;
/// `Ok(None)` for anything else (a fixed model, or no such file).
pub fn load_parametric(spec: &str) -> Result<Option<crate::ParametricModel>, ModelFileError> {
    if let Some(m) = builtin_parametric(spec) {
        return Ok(Some(m));
    }
    let path = Path::new(spec);
    if builtin(spec).is_some() || !path.is_file() {
        return Ok(None);
    }
    crate::modelfile::read_parametric_file(path)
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
            message: not_a_model(spec),
        });
    }
    read_model_file(path)
}

/// Why `spec` names no polynomial model and no file: a built-in model of another kind, a
/// trim point the built-in model has no equilibrium at, or no model at all.
fn not_a_model(spec: &str) -> String {
    if NONPOLY_NAMES.contains(&spec) {
        return format!(
            "'{spec}' is a built-in model with a non-polynomial field: `roaguard certify {spec}` certifies it for its own equations; this command needs a polynomial model (see `roaguard models`)"
        );
    }
    if PARAMETRIC_NAMES.contains(&spec) {
        return format!(
            "'{spec}' is a built-in model with uncertain parameters: `roaguard certify {spec}` certifies it for every parameter value; for one value write NAME[p=v], e.g. rcam-sp-xcg[xcg=0.25]"
        );
    }
    let head = spec.split_once('[').map_or(spec, |(h, _)| h);
    if let Some((base, at)) = head.split_once('@') {
        let known = BUILTIN_NAMES.contains(&base) || PARAMETRIC_NAMES.contains(&base);
        if known {
            return match at.parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => format!(
                    "the built-in model '{base}' has no trim at speed {at} (the trim search found no equilibrium there, or this model takes no speed); pick a speed inside its flight envelope"
                ),
                _ => format!("'{at}' is not a trim speed (a positive number, in the model's speed unit)"),
            };
        }
    }
    format!(
        "neither a built-in model ({}, vdp-chain-K for K = 1..6; the GTM models also as NAME@SPEED, e.g. gtm-sp-cubic@40) nor an existing file",
        BUILTIN_NAMES.join(", ")
    )
}

/// `Ok` when `spec` is the name of a built-in model of any kind (with its trim speed and
/// parameter values), else why not. Tools that find a certificate's model by the name the
/// file carries use this, so that a name is never opened as a path.
pub fn check_builtin_name(spec: &str) -> Result<(), String> {
    if builtin(spec).is_some()
        || builtin_nonpoly(spec).is_some()
        || builtin_parametric(spec).is_some()
    {
        Ok(())
    } else {
        Err(not_a_model(spec))
    }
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
    fn trim_speed_variants() {
        let a = builtin("gtm-sp-cubic@45").unwrap();
        let b = builtin("gtm-sp-cubic").unwrap();
        assert_eq!(a.f, b.f);
        assert_eq!(a.name, "gtm-sp-cubic");
        let c = builtin("gtm-sp-cubic@40").unwrap();
        assert_eq!(c.name, "gtm-sp-cubic@40");
        assert!(c.published.is_empty());
        assert!((c.held_inputs[0].trim - 40.0).abs() < 1e-12);
        assert_ne!(c.fingerprint(), b.fingerprint());
        assert!(crate::linear::is_hurwitz(&c.linearization(), 2));
        assert!(builtin("gtm-sp-cubic@x").is_none());
        assert!(builtin("f18-baseline@40").is_none());
        assert_eq!(builtin("gtm-design@140").unwrap().states[0].trim, 140.0);
    }

    #[test]
    fn unknown_names_and_missing_files_are_clear_errors() {
        let e = load_model("no-such-model").unwrap_err();
        assert!(e.to_string().contains("gtm-sp-cubic"), "{e}");
    }
}
