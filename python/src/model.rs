//! `Model`: a closed-loop polynomial model (built-in, model file, or model-file text), its
//! data as NumPy arrays, and simulation.

use crate::errors::input;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use roaguard_models::sim::trajectory;
use roaguard_models::{catalog, load_model, modelfile, PolyModel};
use std::path::PathBuf;

/// A polynomial model `xdot = f(x)` in shifted coordinates `x = x_phys - trim`, model units.
#[pyclass(name = "Model", module = "roaguard._roaguard", frozen)]
#[derive(Clone)]
pub struct PyModel {
    pub inner: PolyModel,
}

/// The names of the built-in models.
#[pyfunction]
pub fn builtin_names() -> Vec<&'static str> {
    catalog::BUILTIN_NAMES.to_vec()
}

fn checked(model: PolyModel) -> PyResult<PyModel> {
    model.validate().map_err(input)?;
    Ok(PyModel { inner: model })
}

/// `x` as a vector of the model's length with finite entries; `what` names it in errors.
pub fn state_vector(model: &PolyModel, x: &[f64], what: &str) -> PyResult<Vec<f64>> {
    let n = model.dim();
    if x.len() != n {
        return Err(input(format!(
            "{what} has {} values, the model '{}' has {n} states ({})",
            x.len(),
            model.name,
            model.state_names().join(", ")
        )));
    }
    if let Some(k) = x.iter().position(|v| !v.is_finite()) {
        return Err(input(format!(
            "{what}: state {} ({}) is {}, every value must be a finite number",
            k, model.states[k].name, x[k]
        )));
    }
    Ok(x.to_vec())
}

/// A validity box as NumPy arrays `(lo, hi)`, or `None`.
pub type BoxArrays<'py> = Option<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)>;

/// `(lo, hi)` as NumPy arrays; `None` for an empty box (no box given).
pub fn box_arrays(py: Python<'_>, lo: Vec<f64>, hi: Vec<f64>) -> BoxArrays<'_> {
    (!lo.is_empty()).then(|| (lo.into_pyarray(py), hi.into_pyarray(py)))
}

/// A row-major `n x n` matrix as a NumPy array.
pub fn matrix<'py>(py: Python<'py>, m: &[f64], n: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = m.chunks(n.max(1)).map(<[f64]>::to_vec).collect();
    PyArray2::from_vec2(py, &rows).map_err(|e| input(e.to_string()))
}

#[pymethods]
impl PyModel {
    /// A built-in model by name (`gtm-sp-cubic`, `gtm-design@140`, ...).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<PyModel> {
        if catalog::builtin_parametric(name).is_some() {
            return Err(input(format!(
                "'{name}' has uncertain parameters: its robust analysis runs from the command \
                 line (roaguard certify {name}); a fixed parameter value is a model here, \
                 for example '{name}[{}]'",
                catalog::builtin_parametric(name)
                    .map(|p| format!("{}={}", p.params[0].name, p.params[0].nominal))
                    .unwrap_or_default()
            )));
        }
        match catalog::builtin(name) {
            Some(m) => checked(m),
            None => Err(input(format!(
                "no built-in model '{name}' (built-in: {}; the GTM models also take NAME@SPEED)",
                catalog::BUILTIN_NAMES.join(", ")
            ))),
        }
    }

    /// A model file (TOML, docs/model-file.md), or a built-in name.
    #[staticmethod]
    fn load(spec: PathBuf) -> PyResult<PyModel> {
        let spec = spec.to_string_lossy().to_string();
        checked(load_model(&spec).map_err(|e| input(e.to_string()))?)
    }

    /// A model from model-file text (TOML); `source` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_toml(text: &str, source: &str) -> PyResult<PyModel> {
        checked(modelfile::from_toml(text, source).map_err(|e| input(e.to_string()))?)
    }

    /// The model as model-file text (TOML).
    fn to_toml(&self) -> String {
        modelfile::to_toml(&self.inner)
    }

    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    #[getter]
    fn description(&self) -> &str {
        &self.inner.description
    }

    /// State names, in order.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.inner.states.iter().map(|s| s.name.clone()).collect()
    }

    /// State units, in order.
    #[getter]
    fn units(&self) -> Vec<String> {
        self.inner.states.iter().map(|s| s.unit.clone()).collect()
    }

    /// The trim, physical units.
    #[getter]
    fn trim<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.trim().into_pyarray(py)
    }

    /// The validity box `(lo, hi)`, physical units, or `None`.
    #[getter]
    fn r#box<'py>(&self, py: Python<'py>) -> BoxArrays<'py> {
        let b = self.inner.validity.as_deref().unwrap_or_default();
        box_arrays(
            py,
            b.iter().map(|i| i.lo).collect(),
            b.iter().map(|i| i.hi).collect(),
        )
    }

    /// The model fingerprint the monitor binds certificates to.
    #[getter]
    fn fingerprint(&self) -> u64 {
        self.inner.fingerprint()
    }

    /// The highest degree of the field.
    #[getter]
    fn degree(&self) -> u32 {
        self.inner.degree()
    }

    /// The shapes `{name: N}` (shifted coordinates, model units), the default first.
    fn shapes<'py>(&self, py: Python<'py>) -> PyResult<Vec<(String, Bound<'py, PyArray2<f64>>)>> {
        let n = self.inner.dim();
        self.inner
            .shapes
            .iter()
            .map(|s| Ok((s.name.clone(), matrix(py, &s.matrix, n)?)))
            .collect()
    }

    /// `A = df/dx` at trim.
    fn linearization<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.inner.linearization(), self.inner.dim())
    }

    /// The terms of each component of the field: `[[(coefficient, exponents), ...], ...]`.
    fn field_terms(&self) -> Vec<Vec<(f64, Vec<u32>)>> {
        let n = self.inner.dim();
        self.inner
            .f
            .iter()
            .map(|p| {
                p.terms()
                    .map(|(m, c)| (c, (0..n).map(|i| m.exp(i)).collect()))
                    .collect()
            })
            .collect()
    }

    /// `f(x)` at a deviation `x` from trim.
    fn field<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = state_vector(&self.inner, x.as_slice()?, "x")?;
        Ok(self
            .inner
            .f
            .iter()
            .map(|p| p.eval(&x))
            .collect::<Vec<_>>()
            .into_pyarray(py))
    }

    /// Integrates one upset (Dormand-Prince 5(4)) from `x0` (physical units, or a deviation
    /// from trim with `deviation=True`) for `t_end` seconds: `(t, X)`, X in physical units,
    /// one row per accepted step, and how it ended (`converged`, `diverged`, `blowup`,
    /// `undecided`).
    #[pyo3(signature = (x0, t_end = 20.0, deviation = false))]
    #[allow(clippy::type_complexity)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        x0: PyReadonlyArray1<'py, f64>,
        t_end: f64,
        deviation: bool,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, String)> {
        let m = &self.inner;
        let x0 = state_vector(m, x0.as_slice()?, "x0")?;
        if !(t_end.is_finite() && (1e-6..=1e7).contains(&t_end)) {
            return Err(input(format!(
                "t_end must be in [1e-6, 1e7] seconds, got {t_end}"
            )));
        }
        let trim = m.trim();
        let dx0: Vec<f64> = if deviation {
            x0
        } else {
            x0.iter().zip(&trim).map(|(x, t)| x - t).collect()
        };
        let r = py.detach(|| trajectory(&m.f, &dx0, t_end));
        let t: Vec<f64> = r.trajectory.iter().map(|(t, _)| *t).collect();
        let rows: Vec<Vec<f64>> = r
            .trajectory
            .iter()
            .map(|(_, x)| x.iter().zip(&trim).map(|(d, tr)| d + tr).collect())
            .collect();
        let outcome = format!("{:?}", r.outcome).to_lowercase();
        Ok((
            t.into_pyarray(py),
            PyArray2::from_vec2(py, &rows).map_err(|e| input(e.to_string()))?,
            outcome,
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Model('{}', states=[{}], degree {}, fingerprint {:016x})",
            self.inner.name,
            self.inner.state_names().join(", "),
            self.inner.degree(),
            self.inner.fingerprint()
        )
    }
}
