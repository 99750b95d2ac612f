//! The text model format (TOML) that users write their own models in, and that every
//! built-in model exports to (`roaguard models export NAME`).
//!
//! ```toml
//! format = 1
//! name = "my-model"
//! description = "..."
//! source = "..."
//!
//! [parameters]            # optional named constants usable in the expressions
//! k = 0.0698
//!
//! [[states]]              # in order; trim and validity in physical units
//! name = "alpha"
//! unit = "rad"
//! trim = 0.04924
//! valid = [-0.0873, 0.873]
//!
//! [[held_inputs]]         # optional: inputs held at trim (documentation)
//! name = "delta_th"
//! unit = "%"
//! trim = 14.33
//!
//! [dynamics]              # one right-hand side per state, in SHIFTED coordinates:
//! alpha = "-1.49*alpha^3 + 0.92*q"   # each state name means its deviation from trim
//!
//! [[shapes]]              # first is the default; `diag` or full `matrix` (rows)
//! name = "N1"
//! diag = [8.2, 1.3]
//!
//! [[published]]           # optional: the paper's numbers, for comparison
//! key = "beta_lower_N1"
//! value = 1.76
//! source = "000 Sec 4.1"
//!
//! [[uncertain]]           # optional: certified for every value in range (robust, 001);
//! name = "k"              # the dynamics use its physical value, and must vanish at the
//! unit = "1"              # origin (shifted coordinates) for every value
//! nominal = 1.0
//! range = [0.5, 1.5]
//!
//! [[side]]                # optional: g >= 0 must hold on the certified set (001 Prog 3)
//! name = "airspeed above 10 m/s"
//! expr = "V + 80"         # states mean deviations from trim
//! ```
//! Errors name the file, the line and the field.

use crate::model::{HeldInput, Interval, PolyModel, Published, Shape, SideConstraint, StateInfo};
use crate::nonpoly::NonPolyModel;
use crate::parametric::{fix_params, ParametricModel, UncertainParam};
use crate::parse::{parse_poly, Scope};
use crate::poly::Poly;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use toml::Spanned;

/// Version of the model format this build reads and writes.
pub const MODEL_FORMAT: u32 = 1;

/// A model-file error: file, line (1-based, when known), field, message.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFileError {
    /// File path as given.
    pub file: String,
    /// Line of the offending field.
    pub line: Option<usize>,
    /// Field path (`dynamics.q`).
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for ModelFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(
                f,
                "{}:{}: field '{}': {}",
                self.file, l, self.field, self.message
            ),
            None => write!(f, "{}: field '{}': {}", self.file, self.field, self.message),
        }
    }
}

impl std::error::Error for ModelFileError {}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileState {
    name: String,
    /// Optional for dimensionless systems ("1").
    #[serde(default = "dimensionless")]
    unit: String,
    /// Required; an `Option` so that the error can name the state.
    #[serde(default)]
    trim: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    valid: Option<[f64; 2]>,
}

/// The unit of a state that gives none.
fn dimensionless() -> String {
    "1".into()
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileInput {
    name: String,
    unit: String,
    trim: f64,
}

/// An uncertain parameter (seed 001): the dynamics may use its name, meaning its physical
/// value; every condition is then certified for every value in `range`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileUncertain {
    name: String,
    unit: String,
    nominal: f64,
    range: [f64; 2],
}

/// A side constraint `expr >= 0` (states mean their deviations from trim).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSide<S> {
    name: String,
    expr: S,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileShape {
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    diag: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    matrix: Option<Vec<Vec<f64>>>,
}

/// How an exact field is expanded (defaults: [`crate::nonpoly::ExpansionOptions::for_states`]).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileExpansion {
    #[serde(default)]
    order: Option<u32>,
    #[serde(default)]
    subdivisions: Option<usize>,
    #[serde(default)]
    remainder_degree: Option<u32>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePublished {
    key: String,
    value: f64,
    source: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileModel<S> {
    format: u32,
    name: String,
    /// `"polynomial"` (default) or `"exact"`: the dynamics are then expressions with
    /// elementary functions in the *physical* states, and the trims only a guess of the
    /// equilibrium (see [`from_toml_exact`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    field: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    expansion: Option<FileExpansion>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    source: String,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    parameters: BTreeMap<String, f64>,
    states: Vec<FileState>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    uncertain: Vec<FileUncertain>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    held_inputs: Vec<FileInput>,
    dynamics: BTreeMap<String, S>,
    shapes: Vec<FileShape>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    published: Vec<FilePublished>,
    #[serde(default = "Vec::new", skip_serializing_if = "Vec::is_empty")]
    side: Vec<FileSide<S>>,
}

/// Writes `model` in the text format, with round-trip exact numbers.
pub fn to_toml(model: &PolyModel) -> String {
    write_toml(model, &[], &model.f)
}

/// Writes a parametric model in the text format: its dynamics in the states and the
/// parameters' physical values (`u_k = (theta_k - c_k) / r_k` substituted back), the
/// nominal trim as the states' trims.
pub fn to_toml_parametric(model: &ParametricModel) -> String {
    let n = model.dim();
    let nv = n + model.n_params();
    let subs: Vec<Poly> = (0..nv)
        .map(|i| {
            if i < n {
                Poly::var(nv, i)
            } else {
                let p = &model.params[i - n];
                Poly::var(nv, i)
                    .scale(1.0 / p.half_width())
                    .add_const(-p.centre() / p.half_width())
            }
        })
        .collect();
    let f: Vec<Poly> = model.f.iter().map(|p| p.compose(&subs)).collect();
    write_toml(&model.nominal, &model.params, &f)
}

fn write_toml(model: &PolyModel, params: &[UncertainParam], f: &[Poly]) -> String {
    let mut names = model.state_names();
    names.extend(params.iter().map(|p| p.name.as_str()));
    let n = model.dim();
    let fm = FileModel::<String> {
        field: None,
        expansion: None,
        format: MODEL_FORMAT,
        name: model.name.clone(),
        description: model.description.clone(),
        source: model.source.clone(),
        parameters: BTreeMap::new(),
        states: model
            .states
            .iter()
            .enumerate()
            .map(|(i, s)| FileState {
                name: s.name.clone(),
                unit: s.unit.clone(),
                trim: Some(s.trim),
                valid: model.validity.as_ref().map(|v| [v[i].lo, v[i].hi]),
            })
            .collect(),
        uncertain: params
            .iter()
            .map(|p| FileUncertain {
                name: p.name.clone(),
                unit: p.unit.clone(),
                nominal: p.nominal,
                range: [p.range.lo, p.range.hi],
            })
            .collect(),
        held_inputs: model
            .held_inputs
            .iter()
            .map(|h| FileInput {
                name: h.name.clone(),
                unit: h.unit.clone(),
                trim: h.trim,
            })
            .collect(),
        dynamics: model
            .states
            .iter()
            .zip(f)
            .map(|(s, p)| (s.name.clone(), p.to_string_exact(&names)))
            .collect(),
        shapes: model
            .shapes
            .iter()
            .map(|s| {
                let diagonal = (0..n).all(|i| (0..n).all(|j| i == j || s.matrix[i * n + j] == 0.0));
                if diagonal {
                    FileShape {
                        name: s.name.clone(),
                        diag: Some((0..n).map(|i| s.matrix[i * n + i]).collect()),
                        matrix: None,
                    }
                } else {
                    FileShape {
                        name: s.name.clone(),
                        diag: None,
                        matrix: Some(s.matrix.chunks(n).map(|r| r.to_vec()).collect()),
                    }
                }
            })
            .collect(),
        published: model
            .published
            .iter()
            .map(|p| FilePublished {
                key: p.key.clone(),
                value: p.value,
                source: p.source.clone(),
            })
            .collect(),
        side: model
            .side
            .iter()
            .map(|c| FileSide {
                name: c.name.clone(),
                expr: c.g.to_string_exact(&model.state_names()),
            })
            .collect(),
    };
    let body = toml::to_string(&fm).expect("model serialises to TOML");
    format!(
        "# roaguard model file (format {MODEL_FORMAT}). Dynamics are in shifted coordinates:\n\
         # each state name stands for its deviation from trim, in the state's unit.\n{body}"
    )
}

fn line_of(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())]
        .bytes()
        .filter(|b| *b == b'\n')
        .count()
        + 1
}

/// Reads a model from TOML text; `file` names the source in errors. A file that declares
/// uncertain parameters is refused here (read it with [`from_toml_parametric`]).
pub fn from_toml(text: &str, file: &str) -> Result<PolyModel, ModelFileError> {
    match parse_toml(text, file)? {
        Parsed::Exact(m) => Err(ModelFileError {
            file: file.into(),
            line: None,
            field: "field".into(),
            message: format!("'{}' has a non-polynomial field (field = \"exact\"): `roaguard certify` certifies it for its own equations; this command needs a polynomial model", m.name),
        }),
        Parsed::Poly(model, None) => Ok(*model),
        Parsed::Poly(_, Some(_)) => Err(ModelFileError {
            file: file.into(),
            line: None,
            field: "uncertain".into(),
            message: "this model has uncertain parameters: it can only be certified robustly (`roaguard certify` does so), not used where one fixed model is needed".into(),
        }),
    }
}

/// Reads a model with uncertain parameters (`[[uncertain]]`) from TOML text; `Ok(None)` when
/// the file declares none.
pub fn from_toml_parametric(
    text: &str,
    file: &str,
) -> Result<Option<ParametricModel>, ModelFileError> {
    Ok(match parse_toml(text, file)? {
        Parsed::Poly(_, p) => p.map(|b| *b),
        Parsed::Exact(_) => None,
    })
}

/// Reads a model with a non-polynomial field (`field = "exact"`) from TOML text; `Ok(None)`
/// for a polynomial model file. Its dynamics are expressions ([`crate::expr`]) in the
/// physical states; every state needs `valid` (the box the certificate is limited to) and
/// `trim` (a guess of the equilibrium, which the certifier finds).
pub fn from_toml_exact(text: &str, file: &str) -> Result<Option<NonPolyModel>, ModelFileError> {
    Ok(match parse_toml(text, file)? {
        Parsed::Poly(..) => None,
        Parsed::Exact(m) => Some(*m),
    })
}

/// Reads a non-polynomial model file from disk; `Ok(None)` for a polynomial one.
pub fn read_exact_file(path: &Path) -> Result<Option<NonPolyModel>, ModelFileError> {
    from_toml_exact(&read_text(path)?, &path.display().to_string())
}

/// What a model file holds.
enum Parsed {
    /// A polynomial model, and the parametric model when it declares uncertain parameters.
    Poly(Box<PolyModel>, Option<Box<ParametricModel>>),
    /// A non-polynomial model.
    Exact(Box<NonPolyModel>),
}

/// Parses a model file.
fn parse_toml(text: &str, file: &str) -> Result<Parsed, ModelFileError> {
    let err = |line: Option<usize>, field: &str, message: String| ModelFileError {
        file: file.into(),
        line,
        field: field.into(),
        message,
    };
    let fm: FileModel<Spanned<String>> = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start));
        err(line, "(document)", e.message().to_string())
    })?;
    if fm.format != MODEL_FORMAT {
        return Err(err(
            None,
            "format",
            format!(
                "this build reads model format {MODEL_FORMAT}, the file says {}",
                fm.format
            ),
        ));
    }
    crate::model::check_model_name(&fm.name).map_err(|m| err(None, "name", m))?;
    let exact = match fm.field.as_deref() {
        None | Some("polynomial") => false,
        Some("exact") => true,
        Some(other) => {
            return Err(err(
                None,
                "field",
                format!(
                    "'{other}' is not a kind of field: \"polynomial\" (the default) or \"exact\""
                ),
            ))
        }
    };
    if !exact && fm.expansion.is_some() {
        return Err(err(
            None,
            "expansion",
            "[expansion] applies to models with field = \"exact\"".into(),
        ));
    }
    if exact && (!fm.uncertain.is_empty() || !fm.side.is_empty()) {
        return Err(err(
            None,
            if fm.uncertain.is_empty() {
                "side"
            } else {
                "uncertain"
            },
            "a model with field = \"exact\" cannot have [[uncertain]] or [[side]] yet".into(),
        ));
    }
    let n = fm.states.len();
    if n == 0 || n > roaguard_shared::MAX_STATES {
        return Err(err(
            None,
            "states",
            format!(
                "expected 1 to {} states (what a certificate file holds), found {n}",
                roaguard_shared::MAX_STATES
            ),
        ));
    }
    let names: Vec<&str> = fm.states.iter().map(|s| s.name.as_str()).collect();
    let mut trims = Vec::with_capacity(n);
    for (k, s) in fm.states.iter().enumerate() {
        let field = format!("states[{k}] ({})", s.name);
        match s.trim {
            None => {
                return Err(err(
                    None,
                    &field,
                    "missing 'trim' (the state's trim value, physical units)".into(),
                ))
            }
            Some(t) if !t.is_finite() => {
                return Err(err(
                    None,
                    &field,
                    format!("'trim' must be a finite number, got {t}"),
                ))
            }
            Some(t) => trims.push(t),
        }
        if let Some([lo, hi]) = s.valid {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(err(
                    None,
                    &format!("{field}.valid"),
                    format!("[{lo}, {hi}] must be two finite numbers, lo < hi"),
                ));
            }
        }
        if names[..k].contains(&s.name.as_str()) {
            return Err(err(
                None,
                &field,
                format!("the state name '{}' is used twice", s.name),
            ));
        }
        if s.name.is_empty() || s.name.len() > crate::model::MAX_STATE_NAME {
            return Err(err(
                None,
                &field,
                format!(
                    "the name must have 1 to {} bytes (it is written into certificates), it has {}",
                    crate::model::MAX_STATE_NAME,
                    s.name.len()
                ),
            ));
        }
        if s.unit.len() > crate::model::MAX_UNIT {
            return Err(err(
                None,
                &format!("{field}.unit"),
                format!(
                    "'{}' has {} bytes; a unit may have at most {}",
                    s.unit,
                    s.unit.len(),
                    crate::model::MAX_UNIT
                ),
            ));
        }
    }
    let m = fm.uncertain.len();
    if n + m > crate::mono::MAX_VARS {
        return Err(err(
            None,
            "uncertain",
            format!(
                "{n} states and {m} uncertain parameters: at most {} in all",
                crate::mono::MAX_VARS
            ),
        ));
    }
    let mut params = Vec::with_capacity(m);
    for (k, u) in fm.uncertain.iter().enumerate() {
        let field = format!("uncertain[{k}] ({})", u.name);
        if names.contains(&u.name.as_str()) || fm.parameters.contains_key(&u.name) {
            return Err(err(
                None,
                &field,
                "an uncertain parameter may not share a state's or a constant's name".into(),
            ));
        }
        let [lo, hi] = u.range;
        if !(lo < hi && (lo..=hi).contains(&u.nominal)) {
            return Err(err(
                None,
                &field,
                format!(
                    "range [{lo}, {hi}] must be ordered and contain the nominal {}",
                    u.nominal
                ),
            ));
        }
        params.push(UncertainParam {
            name: u.name.clone(),
            unit: u.unit.clone(),
            nominal: u.nominal,
            range: Interval { lo, hi },
        });
    }
    let mut all_names = names.clone();
    all_names.extend(fm.uncertain.iter().map(|u| u.name.as_str()));
    let mut scope = Scope::with_vars(&all_names);
    for (k, v) in &fm.parameters {
        if names.contains(&k.as_str()) {
            return Err(err(
                None,
                &format!("parameters.{k}"),
                "a parameter may not share a state's name".into(),
            ));
        }
        scope = scope.constant(k, *v);
    }
    let mut f = Vec::with_capacity(n);
    let mut exprs = Vec::new();
    for s in &fm.states {
        let Some(expr) = fm.dynamics.get(&s.name) else {
            return Err(err(
                None,
                &format!("dynamics.{}", s.name),
                format!("missing right-hand side for state '{}'", s.name),
            ));
        };
        let at = |e: crate::parse::ParseError| {
            let hint = if !exact
                && crate::expr::FUNCTIONS
                    .iter()
                    .any(|f| expr.get_ref().contains(&format!("{f}(")))
            {
                " (functions need field = \"exact\" at the top of the file)"
            } else {
                ""
            };
            err(
                Some(line_of(text, expr.span().start)),
                &format!("dynamics.{}", s.name),
                format!(
                    "{} at character {} of the expression{hint}",
                    e.message,
                    e.pos + 1
                ),
            )
        };
        if exact {
            exprs.push(crate::expr::parse_expr(expr.get_ref(), &scope).map_err(at)?);
            f.push(Poly::zero(n));
        } else {
            f.push(parse_poly(expr.get_ref(), &scope).map_err(at)?);
        }
    }
    for (k, v) in &fm.dynamics {
        if !names.contains(&k.as_str()) {
            return Err(err(
                Some(line_of(text, v.span().start)),
                &format!("dynamics.{k}"),
                format!("'{k}' is not a state (states: {})", names.join(", ")),
            ));
        }
    }
    let mut side = Vec::with_capacity(fm.side.len());
    for (k, c) in fm.side.iter().enumerate() {
        let field = format!("side[{k}] ({})", c.name);
        let g = parse_poly(c.expr.get_ref(), &scope).map_err(|e| {
            err(
                Some(line_of(text, c.expr.span().start)),
                &field,
                format!("{} at character {} of the expression", e.message, e.pos + 1),
            )
        })?;
        if g.terms()
            .any(|(mono, _)| (n..n + m).any(|i| mono.exp(i) > 0))
        {
            return Err(err(
                Some(line_of(text, c.expr.span().start)),
                &field,
                "a side constraint may use the states only, not the uncertain parameters".into(),
            ));
        }
        let map: Vec<Option<usize>> = (0..n + m).map(|i| (i < n).then_some(i)).collect();
        side.push(SideConstraint {
            name: c.name.clone(),
            g: g.remap_vars(n, &map),
        });
    }
    // The parameters' physical values theta_k = c_k + r_k u_k in terms of the normalised u_k.
    let nv = n + m;
    let to_normalised: Vec<Poly> = (0..nv)
        .map(|i| {
            if i < n {
                Poly::var(nv, i)
            } else {
                let p = &params[i - n];
                Poly::var(nv, i).scale(p.half_width()).add_const(p.centre())
            }
        })
        .collect();
    let f_u: Vec<Poly> = f.iter().map(|p| p.compose(&to_normalised)).collect();
    let u_nominal: Vec<f64> = params.iter().map(|p| p.normalise(p.nominal)).collect();
    let f: Vec<Poly> = f_u.iter().map(|p| fix_params(p, n, &u_nominal)).collect();
    let mut shapes = Vec::new();
    for (k, s) in fm.shapes.iter().enumerate() {
        let field = format!("shapes[{k}] ({})", s.name);
        let matrix = match (&s.diag, &s.matrix) {
            (Some(d), None) => {
                if d.len() != n {
                    return Err(err(
                        None,
                        &field,
                        format!("diag has {} entries, expected {n}", d.len()),
                    ));
                }
                let mut m = vec![0.0; n * n];
                for i in 0..n {
                    m[i * n + i] = d[i];
                }
                m
            }
            (None, Some(rows)) => {
                if rows.len() != n || rows.iter().any(|r| r.len() != n) {
                    return Err(err(None, &field, format!("matrix must be {n} rows of {n}")));
                }
                rows.concat()
            }
            _ => {
                return Err(err(
                    None,
                    &field,
                    "give exactly one of 'diag' or 'matrix'".into(),
                ))
            }
        };
        shapes.push(Shape {
            name: s.name.clone(),
            matrix,
        });
    }
    let validity = if fm.states.iter().all(|s| s.valid.is_some()) {
        Some(
            fm.states
                .iter()
                .map(|s| {
                    s.valid
                        .map(|[lo, hi]| Interval { lo, hi })
                        .unwrap_or(Interval { lo: 0.0, hi: 0.0 })
                })
                .collect(),
        )
    } else if fm.states.iter().any(|s| s.valid.is_some()) {
        return Err(err(
            None,
            "states.valid",
            "give 'valid' for every state or for none".into(),
        ));
    } else {
        None
    };
    let model = PolyModel {
        side,
        name: fm.name,
        description: fm.description,
        source: fm.source,
        states: fm
            .states
            .iter()
            .zip(&trims)
            .map(|(s, trim)| StateInfo {
                name: s.name.clone(),
                unit: s.unit.clone(),
                trim: *trim,
            })
            .collect(),
        held_inputs: fm
            .held_inputs
            .iter()
            .map(|h| HeldInput {
                name: h.name.clone(),
                unit: h.unit.clone(),
                trim: h.trim,
            })
            .collect(),
        f,
        shapes,
        validity,
        published: fm
            .published
            .iter()
            .map(|p| Published {
                key: p.key.clone(),
                value: p.value,
                source: p.source.clone(),
            })
            .collect(),
        kind: crate::model::ModelKind::Polynomial,
    };
    if exact {
        let validity = model.validity.clone().ok_or_else(|| {
            err(
                None,
                "states.valid",
                "a model with field = \"exact\" needs 'valid' for every state: the box its certificate is limited to".into(),
            )
        })?;
        let mut expansion = crate::nonpoly::ExpansionOptions::for_states(n);
        if let Some(e) = &fm.expansion {
            expansion.order = e.order.unwrap_or(expansion.order);
            expansion.subdivisions = e.subdivisions.unwrap_or(expansion.subdivisions);
            expansion.remainder_degree = e.remainder_degree;
        }
        if let Some(c) = expansion
            .remainder_degree
            .filter(|c| *c < 2 || c % 2 == 1 || *c > expansion.order + 1)
        {
            return Err(err(
                None,
                "expansion.remainder_degree",
                format!(
                    "must be even, at least 2 and at most order + 1 = {}, got {c}",
                    expansion.order + 1
                ),
            ));
        }
        if !(1..=6).contains(&expansion.order) || !(1..=64).contains(&expansion.subdivisions) {
            return Err(err(
                None,
                "expansion",
                format!(
                    "order must be 1 to 6 and subdivisions 1 to 64, got {} and {}",
                    expansion.order, expansion.subdivisions
                ),
            ));
        }
        return Ok(Parsed::Exact(Box::new(NonPolyModel {
            name: model.name,
            description: model.description,
            source: model.source,
            states: model.states,
            held_inputs: model.held_inputs,
            field: std::sync::Arc::new(crate::expr::ExprField { exprs }),
            validity,
            shapes: model.shapes,
            published: model.published,
            expansion,
        })));
    }
    model.validate().map_err(|m| err(None, "(model)", m))?;
    if m == 0 {
        return Ok(Parsed::Poly(Box::new(model), None));
    }
    let parametric = ParametricModel {
        trim: model
            .states
            .iter()
            .map(|s| Poly::constant(m, s.trim))
            .collect(),
        nominal: model.clone(),
        params,
        f: f_u,
    };
    parametric
        .validate()
        .map_err(|msg| err(None, "dynamics", msg))?;
    Ok(Parsed::Poly(Box::new(model), Some(Box::new(parametric))))
}

/// Reads a model file with uncertain parameters from disk; `Ok(None)` when it declares none.
pub fn read_parametric_file(path: &Path) -> Result<Option<ParametricModel>, ModelFileError> {
    from_toml_parametric(&read_text(path)?, &path.display().to_string())
}

/// A model file's text, or an error naming the file.
fn read_text(path: &Path) -> Result<String, ModelFileError> {
    crate::files::read_text(path, crate::files::MAX_TEXT_BYTES, "a model file").map_err(|e| {
        ModelFileError {
            file: path.display().to_string(),
            line: None,
            field: "(file)".into(),
            message: e.reason(),
        }
    })
}

/// Reads a model file from disk.
pub fn read_model_file(path: &Path) -> Result<PolyModel, ModelFileError> {
    from_toml(&read_text(path)?, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_round_trips() {
        for name in crate::catalog::BUILTIN_NAMES {
            let m = crate::catalog::builtin(name).unwrap();
            let text = to_toml(&m);
            let back = from_toml(&text, "export.toml").unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(back, m, "{name} did not round-trip");
        }
    }

    #[test]
    fn parametric_models_round_trip_and_need_an_exact_equilibrium() {
        for name in crate::catalog::PARAMETRIC_NAMES {
            let m = crate::catalog::builtin_parametric(name).unwrap();
            let text = to_toml_parametric(&m);
            let back = from_toml_parametric(&text, "export.toml")
                .unwrap_or_else(|e| panic!("{name}: {e}"))
                .expect("parametric");
            assert_eq!(back.params, m.params);
            // Substituting the parameter back and forth rounds the coefficients: compare
            // values.
            let nv = m.dim() + m.n_params();
            for k in 0..20 {
                let x: Vec<f64> = (0..nv)
                    .map(|i| ((k * 7 + i * 3) % 11) as f64 / 11.0 - 0.5)
                    .collect();
                for (a, b) in m.f.iter().zip(&back.f) {
                    let (va, vb) = (a.eval(&x), b.eval(&x));
                    assert!(
                        (va - vb).abs() <= 1e-9 * va.abs().max(1.0),
                        "{name}: {va} vs {vb}"
                    );
                }
            }
            assert!(from_toml(&text, "export.toml").unwrap_err().field == "uncertain");
        }
        let text = r#"format = 1
name = "p"
[[states]]
name = "x"
unit = "1"
trim = 0.0
[[uncertain]]
name = "k"
unit = "1"
nominal = 1.0
range = [0.5, 1.5]
[dynamics]
x = "-x + k*x^3 + 0.1*(k - 1)"
[[shapes]]
name = "I"
diag = [1.0]
"#;
        let e = from_toml_parametric(text, "p.toml").unwrap_err();
        assert!(e.message.contains("equilibrium for every parameter"), "{e}");
        let ok = text.replace(" + 0.1*(k - 1)", "");
        let pm = from_toml_parametric(&ok, "p.toml").unwrap().unwrap();
        assert_eq!(
            pm.at(&[1.5]).f[0].coeff(crate::Mono::from_exponents(&[3])),
            1.5
        );
    }

    #[test]
    fn errors_name_file_line_field() {
        let text = r#"format = 1
name = "x"
[[states]]
name = "a"
unit = "rad"
trim = 0.0
[dynamics]
a = "-a + 2*b"
[[shapes]]
name = "N"
diag = [1.0]
"#;
        let e = from_toml(text, "m.toml").unwrap_err();
        assert_eq!(e.line, Some(8));
        assert_eq!(e.field, "dynamics.a");
        assert!(e.message.contains("unknown name 'b'"), "{e}");
        assert!(
            e.to_string().starts_with("m.toml:8: field 'dynamics.a'"),
            "{e}"
        );

        let text = text.replace("-a + 2*b", "-a + 2*a^3");
        from_toml(&text, "m.toml").unwrap();
        let bad_shape = text.replace("diag = [1.0]", "diag = [1.0, 2.0]");
        let e = from_toml(&bad_shape, "m.toml").unwrap_err();
        assert!(e.message.contains("expected 1"), "{e}");

        let syntax = text.replace("trim = 0.0", "trim = zero");
        let e = from_toml(&syntax, "m.toml").unwrap_err();
        assert_eq!(e.line, Some(6), "{e}");
    }

    /// A small valid model file to break one field at a time.
    const SMALL: &str = r#"format = 1
name = "small"
[[states]]
name = "x"
unit = "m"
trim = 1.0
valid = [0.0, 2.0]
[[states]]
name = "y"
unit = "m/s"
trim = 0.0
valid = [-1.0, 1.0]
[dynamics]
x = "-x + y"
y = "-y - x^3"
[[shapes]]
name = "I"
diag = [1.0, 1.0]
"#;

    fn error_of(text: &str) -> ModelFileError {
        from_toml(text, "m.toml").expect_err("the broken file was accepted")
    }

    #[test]
    fn unknown_fields_are_refused_where_they_are() {
        from_toml(SMALL, "m.toml").unwrap();
        let e = error_of(&SMALL.replace("valid = [0.0, 2.0]", "vaild = [0.0, 2.0]"));
        assert!(e.message.contains("unknown field `vaild`"), "{e}");
        assert_eq!(e.line, Some(7), "{e}");
        let e = error_of(&SMALL.replace("diag = [1.0, 1.0]", "diag = [1.0, 1.0]\ndaig = [1.0]"));
        assert!(e.message.contains("unknown field `daig`"), "{e}");
        let e = error_of(&SMALL.replace("name = \"small\"", "name = \"small\"\nformatt = 2"));
        assert!(e.message.contains("unknown field `formatt`"), "{e}");
    }

    #[test]
    fn values_are_checked_when_read() {
        for (from, to, says) in [
            ("trim = 1.0", "trim = nan", "'trim' must be a finite number"),
            ("trim = 1.0\n", "", "states[0] (x)': missing 'trim'"),
            (
                "valid = [0.0, 2.0]",
                "valid = [-inf, inf]",
                "must be two finite numbers",
            ),
            ("valid = [0.0, 2.0]", "valid = [2.0, 0.0]", "lo < hi"),
            (
                "name = \"y\"",
                "name = \"x\"",
                "the state name 'x' is used twice",
            ),
            (
                "name = \"small\"",
                "name = \"a-model-name-of-more-than-32-bytes\"",
                "1 to 32 bytes",
            ),
            (
                "name = \"y\"",
                "name = \"a_very_long_state_name\"",
                "1 to 16 bytes",
            ),
            (
                "unit = \"m/s\"",
                "unit = \"furlongs/fortnight\"",
                "a unit may have at most 8",
            ),
            ("-y - x^3", "-y - x^16", "degree 16"),
            ("-x + y", "-x + y + 0.5", "the trim is not an equilibrium"),
            ("diag = [1.0, 1.0]", "diag = [1.0, nan]", "non-finite"),
        ] {
            let text = SMALL.replacen(from, to, 1);
            assert_ne!(text, SMALL, "{from}");
            let e = error_of(&text);
            assert!(e.to_string().contains(says), "{from} -> {to}: {e}");
        }
    }

    #[test]
    fn dimensionless_states_may_leave_out_the_unit() {
        let m = from_toml(&SMALL.replace("unit = \"m\"\n", ""), "m.toml").unwrap();
        assert_eq!(m.states[0].unit, "1");
    }
}
