//! `certify`, `bound`, `verify` and the options, through the library's certification job;
//! `Certificate`, a certificate file's contents.

use crate::errors::{input, raise, Kind, OrRaise};
use crate::model::{box_arrays, matrix, BoxArrays, PyModel};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roaguard_certifier::bound::{monte_carlo_bound, BoundOptions};
use roaguard_certifier::certificate::{
    binding_mismatches, build_certificate, certificate_v, to_bytes,
};
use roaguard_certifier::job::{Event, Job, Start};
use roaguard_certifier::plot::{default_plane, plot_slice, SliceInput};
use roaguard_certifier::roa::{Problem, RoaOptions};
use roaguard_certifier::shape::ShapeSpec;
use roaguard_shared::Certificate;
use std::ops::ControlFlow;
use std::path::PathBuf;

/// A shape as Python gives it: a spec string (`N1`, `diag:1,2`, `radii:...`, `matrix:...`,
/// `file:PATH`) or the rows of N.
#[derive(FromPyObject)]
pub enum ShapeArg {
    Spec(String),
    Rows(Vec<Vec<f64>>),
}

fn resolve_shape(model: &PyModel, shape: Option<ShapeArg>) -> PyResult<(String, Vec<f64>)> {
    let spec = match shape {
        None => None,
        Some(ShapeArg::Spec(s)) => Some(
            s.parse()
                .map_err(|e: String| input(format!("shape: {e}")))?,
        ),
        Some(ShapeArg::Rows(r)) => Some(ShapeSpec::Matrix(r)),
    };
    ShapeSpec::resolve_or_default(spec.as_ref(), &model.inner).or_raise()
}

/// The options for `options_json` (a JSON table of overrides), validated.
fn parse_options(options_json: &str) -> PyResult<RoaOptions> {
    let value: serde_json::Value =
        serde_json::from_str(options_json).map_err(|e| input(format!("options: {e}")))?;
    let serde_json::Value::Object(map) = value else {
        return Err(input("options must be a table of names and values"));
    };
    RoaOptions::from_overrides(&map).or_raise()
}

/// The full options (every field, defaults filled in) for the overrides in `options_json`,
/// as JSON: the one options type of the Rust side, validated there.
#[pyfunction]
#[pyo3(signature = (options_json = "{}"))]
pub fn options(options_json: &str) -> PyResult<String> {
    let opt = parse_options(options_json)?;
    serde_json::to_string(&opt).map_err(|e| input(e.to_string()))
}

/// A certificate: the file's contents, with the run's report when it was just certified.
#[pyclass(name = "Certificate", module = "roaguard._roaguard", frozen)]
pub struct PyCertificate {
    cert: Certificate,
    bytes: Vec<u8>,
    report_json: Option<String>,
    interrupted: bool,
}

impl PyCertificate {
    fn new(cert: Certificate, report_json: Option<String>, interrupted: bool) -> PyCertificate {
        PyCertificate {
            bytes: to_bytes(&cert),
            cert,
            report_json,
            interrupted,
        }
    }

    /// The certificate itself.
    pub fn certificate(&self) -> &Certificate {
        &self.cert
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
}

#[pymethods]
impl PyCertificate {
    /// Decodes and validates certificate file bytes.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<PyCertificate> {
        let cert = roaguard_shared::decode(data).map_err(|e| {
            raise(
                Kind::Certificate,
                format!("not a valid certificate: {}", e.message()),
            )
        })?;
        Ok(PyCertificate {
            cert,
            bytes: data.to_vec(),
            report_json: None,
            interrupted: false,
        })
    }

    /// The file's bytes (what `save` writes).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        pyo3::types::PyBytes::new(py, &self.bytes)
    }

    /// Writes the file atomically.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        roaguard_certifier::certificate::write_atomic(&path, &self.bytes)
            .map_err(|e| roaguard_certifier::error::Error::io(&path, e))
            .or_raise()
    }

    #[getter]
    fn model_name(&self) -> &str {
        &self.cert.model_name
    }

    #[getter]
    fn states(&self) -> Vec<String> {
        self.cert
            .state_names
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    #[getter]
    fn units(&self) -> Vec<String> {
        self.cert
            .state_units
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// The trim, physical units.
    #[getter]
    fn trim<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.cert.trim.to_vec().into_pyarray(py)
    }

    /// `T`: `z = T (x - trim)`, the coordinates V is written in.
    #[getter]
    fn transform<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.cert.transform, self.cert.dim())
    }

    /// The shape `N` of `p(x) = x'Nx` (shifted coordinates, model units).
    #[getter]
    fn shape<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.cert.shape, self.cert.dim())
    }

    #[getter]
    fn gamma(&self) -> f64 {
        self.cert.gamma
    }

    #[getter]
    fn beta(&self) -> f64 {
        self.cert.beta
    }

    /// The degree of V.
    #[getter]
    fn degree(&self) -> u8 {
        self.cert.v_degree_hi
    }

    /// V's terms in `z`: `[(coefficient, exponents), ...]`.
    fn v_terms(&self) -> Vec<(f64, Vec<u32>)> {
        let n = self.cert.dim();
        certificate_v(&self.cert)
            .terms()
            .map(|(m, c)| (c, (0..n).map(|i| m.exp(i)).collect()))
            .collect()
    }

    /// V's coefficients as stored: every monomial of degree `degree_lo..=degree` in `z`, in
    /// graded-lex order.
    #[getter]
    fn v_coefficients<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.cert.v_coeffs.to_vec().into_pyarray(py)
    }

    #[getter]
    fn degree_lo(&self) -> u8 {
        self.cert.v_degree_lo
    }

    /// The validity box `(lo, hi)`, physical units, or `None`.
    #[getter]
    fn r#box<'py>(&self, py: Python<'py>) -> BoxArrays<'py> {
        box_arrays(
            py,
            self.cert.validity_lo.to_vec(),
            self.cert.validity_hi.to_vec(),
        )
    }

    /// The post-solve margins recorded in the file: `{condition: (min_eig, max_residual)}`.
    fn margins(&self) -> Vec<(&'static str, f64, f64)> {
        let c = &self.cert;
        [
            ("positivity", &c.margin_positivity),
            ("gamma_containment", &c.margin_gamma),
            ("beta_containment", &c.margin_beta),
        ]
        .into_iter()
        .map(|(k, m)| (k, m.min_eig, m.max_residual))
        .collect()
    }

    /// The model fingerprint recomputed from the file.
    #[getter]
    fn fingerprint(&self) -> u64 {
        self.cert.model_fingerprint()
    }

    /// The certificate digest (SHA-256 of the file, first 8 bytes), to pin.
    #[getter]
    fn digest(&self) -> u64 {
        roaguard_shared::certificate_digest(&self.bytes)
    }

    /// The certify report (JSON) when this certificate was just computed.
    #[getter]
    fn report_json(&self) -> Option<&str> {
        self.report_json.as_deref()
    }

    /// Whether Ctrl-C stopped the run that made it (it is then the best so far).
    #[getter]
    fn interrupted(&self) -> bool {
        self.interrupted
    }

    /// Why the file is not bound to `model` (empty when it is).
    fn binding_mismatches(&self, model: &PyModel) -> Vec<String> {
        binding_mismatches(&self.cert, &model.inner)
    }
}

/// A progress event as a Python dict.
fn event_dict<'py>(py: Python<'py>, event: &Event<'_>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match event {
        Event::Started { size, degree } => {
            d.set_item("event", "started")?;
            d.set_item("degree", degree)?;
            d.set_item("max_gram", size.gram)?;
            d.set_item("max_rows", size.rows)?;
        }
        Event::Iteration(r) => {
            d.set_item("event", "iteration")?;
            d.set_item("degree", r.degree)?;
            d.set_item("iteration", r.iteration)?;
            d.set_item("beta", r.beta)?;
            d.set_item("best_beta", r.best_beta)?;
            d.set_item("gamma", r.gamma)?;
            d.set_item("seconds", r.t_gamma_s + r.t_beta_s + r.t_v_s)?;
            d.set_item("sdps", r.solves)?;
            d.set_item("joint", r.joint)?;
        }
        Event::Checkpoint { path, beta } => {
            d.set_item("event", "checkpoint")?;
            d.set_item("path", path.display().to_string())?;
            d.set_item("beta", beta)?;
        }
    }
    Ok(d)
}

/// One progress event of a detached run: attaches to the interpreter, runs `call` (the
/// progress callback) and Python's signal handlers (Ctrl-C), and asks the run to stop when
/// either raised; the first exception is kept in `stopped_by` for after the run.
fn poll(
    stopped_by: &mut Option<PyErr>,
    call: impl FnOnce(Python<'_>) -> PyResult<()>,
) -> ControlFlow<()> {
    if stopped_by.is_some() {
        return ControlFlow::Break(());
    }
    Python::attach(|py| match call(py).and_then(|_| py.check_signals()) {
        Ok(()) => ControlFlow::Continue(()),
        Err(e) => {
            *stopped_by = Some(e);
            ControlFlow::Break(())
        }
    })
}

/// Certifies `model`'s region of attraction: the command line's `certify` (the same job,
/// options and checks). `progress(event)` is called with a dict per event; Ctrl-C (or an
/// exception in `progress`) stops the run after the current iteration. With `out`, the
/// file holds the best certificate so far during the run.
#[pyfunction]
#[pyo3(signature = (model, shape = None, options_json = "{}", out = None, progress = None))]
pub fn certify(
    py: Python<'_>,
    model: &PyModel,
    shape: Option<ShapeArg>,
    options_json: &str,
    out: Option<PathBuf>,
    progress: Option<Py<PyAny>>,
) -> PyResult<PyCertificate> {
    let opt = parse_options(options_json)?;
    let (shape_name, shape) = resolve_shape(model, shape)?;
    let mut stopped_by: Option<PyErr> = None;
    let job = Job {
        model: model.inner.clone(),
        shape_name,
        shape,
        options: opt,
        start: Start::Fresh,
        checkpoint: out.as_deref(),
    };
    let run = py.detach(|| {
        job.run(|event| {
            poll(&mut stopped_by, |py| match &progress {
                Some(cb) => event_dict(py, &event)
                    .and_then(|d| cb.call1(py, (d,)))
                    .map(|_| ()),
                None => Ok(()),
            })
        })
    });
    let mut run = run.or_raise()?;
    let interrupted = match stopped_by {
        None => false,
        Some(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => {
            if run.result.best.is_none() || !run.report.verified {
                return Err(e);
            }
            log::warn!(
                "interrupted: the best certificate so far is the result (beta {:.5})",
                run.report.beta
            );
            true
        }
        Some(e) => return Err(e),
    };
    let (Some(best), true) = (&run.result.best, run.report.verified) else {
        let why: Vec<String> = run
            .result
            .stops
            .iter()
            .map(|s| {
                format!(
                    "{}: {:?}",
                    roaguard_certifier::roa::stretch_name(s.degree, s.minimal_s2),
                    s.reason
                )
            })
            .collect();
        return Err(raise(
            Kind::NotCertified,
            format!(
                "nothing certified for '{}' ({})",
                model.inner.name,
                why.join("; ")
            ),
        ));
    };
    let cert = build_certificate(&run.model, best).or_raise()?;
    if let Some(path) = &out {
        run.write_certificate(path).or_raise()?;
    }
    let report = serde_json::to_string(&run.report).map_err(|e| input(e.to_string()))?;
    Ok(PyCertificate::new(cert, Some(report), interrupted))
}

/// The Monte Carlo upper bound on beta (`roaguard bound`), as JSON. `progress(sims, beta)`
/// is called after each batch of simulations; Ctrl-C ends the search there (what was found
/// is still an upper bound).
#[pyfunction]
#[pyo3(signature = (model, shape = None, sims = 10_000, seed = 1, progress = None))]
pub fn bound(
    py: Python<'_>,
    model: &PyModel,
    shape: Option<ShapeArg>,
    sims: usize,
    seed: u64,
    progress: Option<Py<PyAny>>,
) -> PyResult<String> {
    let (_, shape) = resolve_shape(model, shape)?;
    let opt = BoundOptions {
        sims,
        seed,
        ..BoundOptions::default()
    };
    opt.validate().or_raise()?;
    let m = &model.inner;
    let mut stopped_by: Option<PyErr> = None;
    let mc = py
        .detach(|| {
            monte_carlo_bound(m, &shape, &opt, |done, beta| {
                poll(&mut stopped_by, |py| match &progress {
                    Some(cb) => cb.call1(py, (done, beta)).map(|_| ()),
                    None => Ok(()),
                })
            })
        })
        .or_raise()?;
    if let Some(e) = stopped_by {
        if !e.is_instance_of::<PyKeyboardInterrupt>(py) || mc.beta_mc.is_none() {
            return Err(e);
        }
    }
    serde_json::to_string(&mc).map_err(|e| input(e.to_string()))
}

/// Proves a certificate in exact arithmetic against `model` (`roaguard verify`), as JSON.
#[pyfunction]
pub fn verify(py: Python<'_>, cert: &PyCertificate, model: &PyModel) -> PyResult<String> {
    let (c, m) = (&cert.cert, &model.inner);
    let report = py
        .detach(|| roaguard_certifier::verify::verify(c, m))
        .or_raise()?;
    serde_json::to_string(&report).map_err(|e| input(e.to_string()))
}

/// Draws the certificate's slice figure (`roaguard plot`) to an SVG file.
#[pyfunction]
#[pyo3(signature = (cert, model, path, beta_upper = None))]
pub fn slice_svg(
    py: Python<'_>,
    cert: &PyCertificate,
    model: &PyModel,
    path: PathBuf,
    beta_upper: Option<f64>,
) -> PyResult<()> {
    let (c, m) = (&cert.cert, &model.inner);
    let why = binding_mismatches(c, m);
    if !why.is_empty() {
        return Err(raise(
            Kind::Certificate,
            format!(
                "the certificate is not bound to model '{}': {}",
                m.name,
                why.join("; ")
            ),
        ));
    }
    let problem = Problem::with_transform(m, &c.transform, &c.shape, 1.0).or_raise()?;
    let v = certificate_v(c);
    let input = SliceInput {
        model: m,
        problem: &problem,
        v: Some((&v, c.gamma)),
        beta: c.beta,
        beta_upper,
        divergent: None,
        plane: default_plane(m),
        title: format!(
            "{}: certified region (degree {}), slice through trim",
            m.name, c.v_degree_hi
        ),
        union_shapes: Vec::new(),
    };
    let (path, input) = (&path, &input);
    py.detach(|| plot_slice(path, input)).or_raise()?;
    Ok(())
}
