//! The library's `log` records forwarded to Python's `logging` (logger `roaguard`), so that
//! a notebook or script configures them as it configures any other library's.

use pyo3::prelude::*;

struct PythonLogger;

static LOGGER: PythonLogger = PythonLogger;

impl log::Log for PythonLogger {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.target().starts_with("roaguard") && metadata.level() <= log::Level::Info
    }

    fn log(&self, record: &log::Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let level = match record.level() {
            log::Level::Error => 40,
            log::Level::Warn => 30,
            log::Level::Info => 20,
            _ => 10,
        };
        let message = record.args().to_string();
        Python::attach(|py| {
            let _ = py
                .import("logging")
                .and_then(|l| l.call_method1("getLogger", ("roaguard",)))
                .and_then(|lg| lg.call_method1("log", (level, message)));
        });
    }

    fn flush(&self) {}
}

/// Installs the forwarding logger (once per process; a second call does nothing).
pub fn init() {
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(log::LevelFilter::Info);
    }
}
