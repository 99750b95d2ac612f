//! The shape matrix `N` of a run (`p(x) = x'Nx`, shifted coordinates, model units), as the
//! command line gives it: a shape of the model by name, or a matrix.

use crate::error::Error;
use roaguard_models::{linear, PolyModel};
use std::str::FromStr;

/// A shape as written: `NAME` (one of the model's), `diag:n1,n2,...` (N's diagonal),
/// `radii:r1,r2,...` (`N = diag(r)^-2`: the semi-axes of `{p <= 1}`),
/// `matrix:a,b;c,d` (full rows, `;` between rows) or `file:PATH` (a text file with one row
/// per line, numbers separated by spaces or commas).
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeSpec {
    /// A shape of the model.
    Named(String),
    /// The diagonal of N.
    Diag(Vec<f64>),
    /// Semi-axes: `N = diag(r)^-2`.
    Radii(Vec<f64>),
    /// Rows of N.
    Matrix(Vec<Vec<f64>>),
}

fn numbers(text: &str, what: &str) -> Result<Vec<f64>, String> {
    text.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| format!("{what}: '{t}' is not a number"))
        })
        .collect()
}

impl FromStr for ShapeSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<ShapeSpec, String> {
        if let Some(body) = s.strip_prefix("diag:") {
            return Ok(ShapeSpec::Diag(numbers(body, "--shape diag")?));
        }
        if let Some(body) = s.strip_prefix("radii:") {
            return Ok(ShapeSpec::Radii(numbers(body, "--shape radii")?));
        }
        if let Some(body) = s.strip_prefix("matrix:") {
            let rows = body
                .split(';')
                .map(|r| numbers(r, "--shape matrix"))
                .collect::<Result<Vec<_>, _>>()?;
            return Ok(ShapeSpec::Matrix(rows));
        }
        if let Some(path) = s.strip_prefix("file:") {
            let text = roaguard_models::files::read_text(
                std::path::Path::new(path),
                roaguard_models::files::MAX_TEXT_BYTES,
                "a shape file",
            )
            .map_err(|e| format!("--shape file:{e}"))?;
            let rows = text
                .lines()
                .map(|l| l.split('#').next().unwrap_or("").trim())
                .filter(|l| !l.is_empty())
                .map(|l| numbers(l, &format!("--shape file:{path}")))
                .collect::<Result<Vec<_>, _>>()?;
            return Ok(ShapeSpec::Matrix(rows));
        }
        if s.is_empty() {
            return Err(
                "--shape: empty (give a shape name, diag:, radii:, matrix: or file:)".into(),
            );
        }
        Ok(ShapeSpec::Named(s.to_string()))
    }
}

impl ShapeSpec {
    /// `spec` resolved for `model`, or the model's default (first) shape when there is none.
    pub fn resolve_or_default(
        spec: Option<&ShapeSpec>,
        model: &PolyModel,
    ) -> Result<(String, Vec<f64>), Error> {
        match spec {
            Some(s) => s.resolve(model),
            None => ShapeSpec::Named(model.default_shape().name.clone()).resolve(model),
        }
    }

    /// The shape's name (as reports show it) and `N` row-major for `model`, checked: `n x n`,
    /// finite, symmetric and positive definite.
    pub fn resolve(&self, model: &PolyModel) -> Result<(String, Vec<f64>), Error> {
        let n = model.dim();
        let bad = |why: String| Error::Other(format!("--shape: {why}"));
        let vector = |v: &[f64], what: &str| -> Result<(), Error> {
            if v.len() != n {
                return Err(bad(format!(
                    "{what} has {} values, model '{}' has {n} states",
                    v.len(),
                    model.name
                )));
            }
            if v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(bad(format!(
                    "every {what} value must be positive and finite"
                )));
            }
            Ok(())
        };
        let diag = |d: &[f64]| -> Vec<f64> {
            (0..n * n)
                .map(|k| {
                    if k % (n + 1) == 0 {
                        d[k / (n + 1)]
                    } else {
                        0.0
                    }
                })
                .collect()
        };
        let (name, matrix) = match self {
            ShapeSpec::Named(name) => match model.shape(name) {
                Some(s) => (s.name.clone(), s.matrix.clone()),
                None => {
                    return Err(bad(format!(
                        "model '{}' has no shape '{name}' (shapes: {}; or give diag:, radii:, matrix: or file:)",
                        model.name,
                        model
                            .shapes
                            .iter()
                            .map(|s| s.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )))
                }
            },
            ShapeSpec::Diag(d) => {
                vector(d, "diag")?;
                ("custom".into(), diag(d))
            }
            ShapeSpec::Radii(r) => {
                vector(r, "radii")?;
                let d: Vec<f64> = r.iter().map(|r| 1.0 / (r * r)).collect();
                ("custom".into(), diag(&d))
            }
            ShapeSpec::Matrix(rows) => {
                if rows.len() != n || rows.iter().any(|r| r.len() != n) {
                    return Err(bad(format!(
                        "the matrix must be {n} rows of {n} numbers (model '{}'), got {} rows",
                        model.name,
                        rows.len()
                    )));
                }
                ("custom".into(), rows.concat())
            }
        };
        check_shape_matrix(&matrix, n).map_err(|why| match self {
            // A named shape is the model's own: the fault is in the model, not the flag.
            ShapeSpec::Named(_) => Error::Other(format!(
                "model '{}': shape '{name}' is not usable: {why}",
                model.name
            )),
            _ => bad(format!("shape '{name}': {why}")),
        })?;
        Ok((name, matrix))
    }
}

/// `Ok` when the row-major `m` is `n x n`, finite, symmetric (to 1e-12 relative) and
/// positive definite.
pub fn check_shape_matrix(m: &[f64], n: usize) -> Result<(), Error> {
    if m.len() != n * n {
        return Err(Error::Other(format!(
            "{} entries, expected {}",
            m.len(),
            n * n
        )));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err("an entry is not finite".into());
    }
    for i in 0..n {
        for j in 0..i {
            let (a, b) = (m[i * n + j], m[j * n + i]);
            if (a - b).abs() > 1e-12 * a.abs().max(b.abs()).max(1.0) {
                return Err(Error::Other(format!(
                    "not symmetric: entry ({i},{j}) is {a}, ({j},{i}) is {b}"
                )));
            }
        }
    }
    if linear::sqrt_factor(m, n).is_none() {
        return Err("not positive definite".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses_and_is_checked() {
        let m = roaguard_models::builtin("gtm-sp-cubic").unwrap();
        let r = |s: &str| {
            s.parse::<ShapeSpec>()
                .and_then(|x| x.resolve(&m).map_err(|e| e.to_string()))
        };
        assert_eq!(r("N1").unwrap().1, m.shape("N1").unwrap().matrix);
        assert_eq!(r("diag:4,1").unwrap().1, vec![4.0, 0.0, 0.0, 1.0]);
        assert_eq!(r("radii:0.5,1").unwrap().1, vec![4.0, 0.0, 0.0, 1.0]);
        assert_eq!(r("matrix:4,1;1,2").unwrap().1, vec![4.0, 1.0, 1.0, 2.0]);
        for (bad, says) in [
            ("matrix:1,2;3,4", "not symmetric"),
            ("matrix:1,2;2,1", "not positive definite"),
            ("matrix:1,0", "2 rows of 2"),
            ("diag:1,nan", "positive and finite"),
            ("diag:1,x", "'x' is not a number"),
            ("radii:1", "1 values"),
            ("N9", "no shape 'N9'"),
        ] {
            let e = r(bad).unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
