//! `Monitor`: the flight monitor (`roaguard-monitor`, the same code the Rust and C APIs run)
//! on single states and on NumPy arrays of states.

use crate::certify::PyCertificate;
use crate::errors::{input, raise, Kind};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use roaguard_monitor::{Check, LoadError, Monitor};
use std::path::PathBuf;

/// What a certificate comes as: a `Certificate`, the file's bytes, or its path.
#[derive(FromPyObject)]
pub enum Source<'py> {
    Certificate(PyRef<'py, PyCertificate>),
    Bytes(Vec<u8>),
    Path(PathBuf),
}

fn load_error(what: &str, e: LoadError) -> PyErr {
    raise(Kind::Certificate, format!("{what}: {}", e.message()))
}

/// The flight monitor for one certificate.
#[pyclass(name = "Monitor", module = "roaguard._roaguard", frozen)]
pub struct PyMonitor {
    inner: Box<Monitor>,
    pinned: bool,
}

impl PyMonitor {
    fn checked(&self, x: &[f64], f32: bool) -> Check {
        if !f32 {
            return self.inner.check(x);
        }
        let mut buf = [0f32; roaguard_shared::MAX_STATES];
        match buf.get_mut(..x.len()) {
            Some(head) => {
                for (b, v) in head.iter_mut().zip(x) {
                    *b = *v as f32;
                }
                self.inner.check_f32(head)
            }
            // Longer than any certificate: the monitor's own verdict for a wrong length.
            None => self.inner.check(x),
        }
    }

    /// An error for a state the monitor would call invalid, unless invalid states are
    /// allowed; `row` names it in a batch.
    fn refuse_invalid(&self, x: &[f64], row: Option<usize>) -> PyResult<()> {
        let at = row.map_or(String::new(), |r| format!(" (row {r})"));
        let n = self.inner.dim();
        if x.len() != n {
            return Err(input(format!(
                "a state has {} values{at}, the certificate has {n} states",
                x.len()
            )));
        }
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return Err(input(format!(
                "state {k}{at} is {}: the monitor checks finite states only (pass \
                 allow_invalid=True to get the verdict INVALID, as flight software does)",
                x[k]
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl PyMonitor {
    /// Loads a certificate (a `Certificate`, bytes or a path) as flight software does: with
    /// `fingerprint` and `digest`, the file must be bound to that model and be the file
    /// `verify` proved (`Monitor::load_pinned`). `unverified=True` loads without the digest,
    /// trusting the file's claims (`Monitor::load_for_model_unverified` with a fingerprint,
    /// `Monitor::load_unverified` without), for tools that inspect files.
    #[new]
    #[pyo3(signature = (source, fingerprint = None, digest = None, unverified = false))]
    fn new(
        source: Source<'_>,
        fingerprint: Option<u64>,
        digest: Option<u64>,
        unverified: bool,
    ) -> PyResult<Self> {
        let (bytes, what) = match source {
            Source::Certificate(c) => (c.bytes().to_vec(), "certificate".to_string()),
            Source::Bytes(b) => (b, "certificate bytes".to_string()),
            Source::Path(p) => (
                roaguard_models::files::read_bytes(
                    &p,
                    roaguard_models::files::MAX_CERTIFICATE_BYTES,
                    "a certificate",
                )
                .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?,
                p.display().to_string(),
            ),
        };
        let loaded = match (fingerprint, digest, unverified) {
            (Some(f), Some(d), false) => Monitor::load_pinned(&bytes, f, d),
            (Some(f), None, true) => Monitor::load_for_model_unverified(&bytes, f),
            (None, None, true) => Monitor::load_unverified(&bytes),
            (_, Some(_), true) => {
                return Err(input(
                    "unverified=True loads without a digest; pass either digest or unverified=True",
                ))
            }
            (None, Some(_), false) => {
                return Err(input(
                    "digest needs the model fingerprint too (Monitor(source, fingerprint, digest))",
                ))
            }
            (_, None, false) => {
                return Err(input(
                    "Monitor needs the model's fingerprint and the file's digest (Certificate.digest, or the one `roaguard verify` printed), as flight software loads it; pass unverified=True to trust the file's claims unchecked",
                ))
            }
        };
        Ok(PyMonitor {
            inner: Box::new(loaded.map_err(|e| load_error(&what, e))?),
            pinned: digest.is_some(),
        })
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn gamma(&self) -> f64 {
        self.inner.gamma()
    }

    #[getter]
    fn beta(&self) -> f64 {
        self.inner.beta()
    }

    #[getter]
    fn fingerprint(&self) -> u64 {
        self.inner.fingerprint()
    }

    /// What the certificate is about: `"polynomial"` (a polynomial model) or
    /// `"exact-equations"` (the model's own equations, inside the validity box).
    #[getter]
    fn model_kind(&self) -> &'static str {
        match self.inner.model_kind() {
            roaguard_monitor::ModelKind::Polynomial => "polynomial",
            roaguard_monitor::ModelKind::ExactEquations => "exact-equations",
        }
    }

    /// Whether it was loaded pinned to a digest.
    #[getter]
    fn pinned(&self) -> bool {
        self.pinned
    }

    /// Whether the certified set provably reaches outside the validity box
    /// (`Monitor::leaves_box`).
    #[getter]
    fn leaves_box(&self) -> bool {
        self.inner.leaves_box()
    }

    /// The rounding-error bound on V of the double-precision evaluation (and of `f32`).
    #[pyo3(signature = (f32 = false))]
    fn error_bound(&self, f32: bool) -> f64 {
        if f32 {
            self.inner.error_bound_f32()
        } else {
            self.inner.error_bound_f64()
        }
    }

    /// One state (physical units): `(verdict, v_ratio, p_ratio)`, the verdict as the C
    /// ABI's code, the ratios `V/gamma` and `x'Nx/beta` as computed.
    #[pyo3(signature = (x, f32 = false, allow_invalid = false))]
    fn check(
        &self,
        x: PyReadonlyArray1<'_, f64>,
        f32: bool,
        allow_invalid: bool,
    ) -> PyResult<(u8, f64, f64)> {
        let x = x.as_slice()?;
        if !allow_invalid {
            self.refuse_invalid(x, None)?;
        }
        let c = self.checked(x, f32);
        Ok((c.verdict.code(), c.v_ratio, c.p_ratio))
    }

    /// Every row of `states` (physical units): arrays of verdict codes, `V/gamma` and
    /// `x'Nx/beta`.
    #[pyo3(signature = (states, f32 = false, allow_invalid = false))]
    #[allow(clippy::type_complexity)]
    fn check_many<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, f64>,
        f32: bool,
        allow_invalid: bool,
    ) -> PyResult<(
        Bound<'py, PyArray1<u8>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let a = states.as_array();
        let (rows, cols) = a.dim();
        let n = self.inner.dim();
        if cols != n {
            return Err(input(format!(
                "states has {cols} columns, the certificate has {n} states"
            )));
        }
        let mut verdicts = Vec::with_capacity(rows);
        let mut v = Vec::with_capacity(rows);
        let mut p = Vec::with_capacity(rows);
        let mut x = vec![0.0; n];
        for (r, row) in a.outer_iter().enumerate() {
            for (xi, ri) in x.iter_mut().zip(row.iter()) {
                *xi = *ri;
            }
            if !allow_invalid {
                self.refuse_invalid(&x, Some(r))?;
            }
            let c = self.checked(&x, f32);
            verdicts.push(c.verdict.code());
            v.push(c.v_ratio);
            p.push(c.p_ratio);
        }
        Ok((
            verdicts.into_pyarray(py),
            v.into_pyarray(py),
            p.into_pyarray(py),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Monitor({} states, {}, gamma {}, beta {}, fingerprint {:016x}{})",
            self.inner.dim(),
            self.model_kind(),
            self.inner.gamma(),
            self.inner.beta(),
            self.inner.fingerprint(),
            if self.pinned { ", pinned" } else { "" }
        )
    }
}
