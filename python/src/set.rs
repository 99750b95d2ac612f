//! `MonitorSet`: a certificate set (a sweep's `.set` file) in the flight monitor, selecting
//! the certificate of the cell the scheduling variables are in.

use crate::errors::{input, raise, Kind};
use pyo3::prelude::*;
use roaguard_monitor::ScheduledSet;
use std::path::PathBuf;

/// The most certificates a set loads (as `roaguard check`).
const CAPACITY: usize = 64;

/// What a set comes as: the file's bytes or its path.
#[derive(FromPyObject)]
pub enum SetSource {
    Bytes(Vec<u8>),
    Path(PathBuf),
}

/// A certificate set in the flight monitor.
#[pyclass(name = "MonitorSet", module = "roaguard._roaguard", frozen)]
pub struct PyMonitorSet {
    inner: Box<ScheduledSet<CAPACITY>>,
    pinned: bool,
}

#[pymethods]
impl PyMonitorSet {
    /// Loads a set as flight software does: with `digest` (the set digest `roaguard verify
    /// FILE.set` prints) it must be that file (`ScheduledSet::load_pinned`);
    /// `unverified=True` loads it trusting every entry (`ScheduledSet::load_unverified`).
    #[new]
    #[pyo3(signature = (source, digest = None, unverified = false))]
    fn new(source: SetSource, digest: Option<u64>, unverified: bool) -> PyResult<Self> {
        let (bytes, what) = match source {
            SetSource::Bytes(b) => (b, "certificate set bytes".to_string()),
            SetSource::Path(p) => (
                roaguard_models::files::read_bytes(
                    &p,
                    roaguard_models::files::MAX_CERTIFICATE_BYTES,
                    "a certificate set",
                )
                .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?,
                p.display().to_string(),
            ),
        };
        let loaded = match (digest, unverified) {
            (Some(d), false) => ScheduledSet::<CAPACITY>::load_pinned(&bytes, d),
            (None, true) => ScheduledSet::<CAPACITY>::load_unverified(&bytes),
            (Some(_), true) => {
                return Err(input(
                    "unverified=True loads without a digest; pass either digest or unverified=True",
                ))
            }
            (None, false) => {
                return Err(input(
                    "MonitorSet needs the set digest `roaguard verify FILE.set` prints, as flight software loads it; pass unverified=True to trust every entry unchecked",
                ))
            }
        };
        let set = loaded.map_err(|e| raise(Kind::Certificate, format!("{what}: {e}")))?;
        Ok(PyMonitorSet {
            inner: Box::new(set),
            pinned: digest.is_some(),
        })
    }

    /// The number of scheduling variables.
    #[getter]
    fn dims(&self) -> usize {
        self.inner.dims()
    }

    /// Whether it was loaded pinned to a digest.
    #[getter]
    fn pinned(&self) -> bool {
        self.pinned
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The verdict at the scheduling point `s` for the physical state `x`:
    /// `(verdict, v_ratio, p_ratio)`, the verdict as the C ABI's code (`OUT_OF_VALIDITY`
    /// outside every cell).
    #[pyo3(signature = (s, x, f32 = false))]
    fn check(&self, s: Vec<f64>, x: Vec<f64>, f32: bool) -> (u8, f64, f64) {
        let c = if f32 {
            let x: Vec<f32> = x.iter().map(|v| *v as f32).collect();
            self.inner.check_at_f32(&s, &x)
        } else {
            self.inner.check_at(&s, &x)
        };
        (c.verdict.code(), c.v_ratio, c.p_ratio)
    }

    fn __repr__(&self) -> String {
        format!(
            "MonitorSet({} certificates, {} scheduling variable(s){})",
            self.inner.len(),
            self.inner.dims(),
            if self.pinned {
                ", pinned"
            } else {
                ", unverified"
            }
        )
    }
}
