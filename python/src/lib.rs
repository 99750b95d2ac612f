//! The Python interface of roaguard: the native module `roaguard._roaguard`, wrapped by the
//! pure-Python package `roaguard` (SymPy models, NumPy arrays, matplotlib pictures). Every
//! computation is the Rust library's: models and their files (`roaguard-models`), the
//! certification job, the bound and the exact proof (`roaguard-certifier`), and the flight
//! monitor (`roaguard-monitor`), so Python sees the command line's results and messages.

mod certify;
mod errors;
mod logging;
mod model;
mod monitor;
mod set;

use pyo3::prelude::*;

/// The native part of the `roaguard` package (use `import roaguard`).
#[pymodule]
fn _roaguard(m: &Bound<'_, PyModule>) -> PyResult<()> {
    logging::init();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<certify::PyCertificate>()?;
    m.add_class::<monitor::PyMonitor>()?;
    m.add_class::<set::PyMonitorSet>()?;
    m.add_function(wrap_pyfunction!(model::builtin_names, m)?)?;
    m.add_function(wrap_pyfunction!(certify::certify, m)?)?;
    m.add_function(wrap_pyfunction!(certify::bound, m)?)?;
    m.add_function(wrap_pyfunction!(certify::verify, m)?)?;
    m.add_function(wrap_pyfunction!(certify::options, m)?)?;
    m.add_function(wrap_pyfunction!(certify::slice_svg, m)?)?;
    Ok(())
}
