//! The command line's one output channel to standard error: a `log` logger whose lines go
//! above the progress spinner when one is running (so they never interleave with it), and
//! the spinner itself. Results go to standard output through [`out`] (the `outln!` and
//! `out!` macros), which outlive a reader that went away.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// Set once standard output has gone (its reader closed the pipe, as `head` does).
static STDOUT_GONE: AtomicBool = AtomicBool::new(false);

/// Writes results text to standard output. When the reader has gone (a broken pipe, as in
/// `roaguard models | head -3`) this text and every later result are dropped and the work
/// goes on, so that the files it writes are still written and its exit code still says how
/// it went; another write error is a warning, once.
pub fn out(text: std::fmt::Arguments) {
    if STDOUT_GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout.write_fmt(text).and_then(|()| stdout.flush()) {
        STDOUT_GONE.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            log::warn!("cannot write to standard output ({e}); results go to files only");
        }
    }
}

/// `println!` to standard output through [`out`].
macro_rules! outln {
    () => {
        $crate::cli::output::out(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cli::output::out(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` to standard output through [`out`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::output::out(format_args!($($arg)*))
    };
}

/// The spinner in use, if any.
static BAR: Mutex<Option<ProgressBar>> = Mutex::new(None);

struct Logger;

impl log::Log for Logger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::max_level()
    }

    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let line = match r.level() {
            log::Level::Error => format!("error: {}", r.args()),
            log::Level::Warn => format!("warning: {}", r.args()),
            log::Level::Info => r.args().to_string(),
            log::Level::Debug | log::Level::Trace => format!("[{}] {}", r.target(), r.args()),
        };
        say(&line);
    }

    fn flush(&self) {}
}

/// Prints a line to standard error, above the spinner when one is running.
pub fn say(line: &str) {
    match BAR.lock().ok().as_ref().and_then(|b| b.as_ref()) {
        // A hidden bar (standard error is not a terminal) prints nothing of its own.
        Some(pb) if !pb.is_hidden() => pb.println(line),
        _ => eprintln!("{line}"),
    }
}

static LOGGER: Logger = Logger;

/// Installs the logger: `quiet` shows warnings and errors only, `verbose` 1 adds the
/// solver's debug lines, 2 everything.
pub fn init(quiet: bool, verbose: u8) {
    let level = match (quiet, verbose) {
        (true, _) => log::LevelFilter::Warn,
        (false, 0) => log::LevelFilter::Info,
        (false, 1) => log::LevelFilter::Debug,
        (false, _) => log::LevelFilter::Trace,
    };
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(level);
    }
}

/// A spinner with the elapsed time and a message, shown while it lives (on a terminal and
/// when not quiet); log lines print above it.
pub struct Spinner(ProgressBar);

impl Spinner {
    /// Starts one.
    pub fn start(message: &str) -> Spinner {
        let pb = if log::max_level() >= log::LevelFilter::Info {
            ProgressBar::new_spinner()
        } else {
            ProgressBar::hidden()
        };
        pb.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        pb.enable_steady_tick(Duration::from_millis(120));
        pb.set_message(message.to_string());
        if let Ok(mut b) = BAR.lock() {
            *b = Some(pb.clone());
        }
        Spinner(pb)
    }

    /// Sets its message.
    pub fn message(&self, m: String) {
        self.0.set_message(m);
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        if let Ok(mut b) = BAR.lock() {
            *b = None;
        }
        self.0.finish_and_clear();
    }
}

/// A progress bar over `len` steps (simulations, grid points), registered like the spinner.
pub struct Bar(ProgressBar);

impl Bar {
    /// Starts one; `unit` follows the counts (`sims`).
    pub fn start(len: u64, unit: &str) -> Bar {
        let pb = if log::max_level() >= log::LevelFilter::Info {
            ProgressBar::new(len)
        } else {
            ProgressBar::hidden()
        };
        pb.set_style(
            ProgressStyle::with_template(&format!(
                "[{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {unit} {{msg}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        if let Ok(mut b) = BAR.lock() {
            *b = Some(pb.clone());
        }
        Bar(pb)
    }

    /// Sets the position and the message.
    pub fn update(&self, pos: u64, message: String) {
        self.0.set_position(pos);
        self.0.set_message(message);
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        if let Ok(mut b) = BAR.lock() {
            *b = None;
        }
        self.0.finish_and_clear();
    }
}
