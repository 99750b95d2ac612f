//! Solving an [`SosProgram`] with CSDP (COIN-OR's primal-dual interior-point SDP solver):
//! in the certifier's own process through CSDP's C library (when the build found Debian's
//! `libsdp-dev`; see `csrc/csdp_inprocess.c`), or as the `csdp` program (package
//! `coinor-csdp`) on the SDPA file of [`super::sdpa`] ([`solve_program`]). Both solve the same SDPA problem
//! with the same parameters; the library path writes no files and starts no process.
//!
//! Why a second solver: CSDP reduces each Newton step to the Schur complement on the
//! equality rows (one per monomial), so its cost per iteration grows with the number of
//! monomials, not with the cube of the Gram blocks' `svec` length as Clarabel's KKT
//! factorisation does. Whatever solved it, a solution is only used after the post-solve
//! check.

use super::{SolveOutcome, SolverSettings, SosProgram};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The CSDP program's name (looked up on `PATH`).
pub const CSDP_PROGRAM: &str = "csdp";

static RUNS: AtomicUsize = AtomicUsize::new(0);

/// True when the `csdp` program can be started.
pub fn available() -> bool {
    Command::new(CSDP_PROGRAM)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// A scratch folder that is removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// CSDP's parameters, field for field as `struct paramstruc` (`csdp/parameters.h`) has them:
/// its defaults, with our tolerance and iteration limit. The one definition of what CSDP
/// runs with, in process (passed to the shim) or as the program (written to `param.csdp`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
struct Parameters {
    axtol: f64,
    atytol: f64,
    objtol: f64,
    pinftol: f64,
    dinftol: f64,
    maxiter: std::os::raw::c_int,
    minstepfrac: f64,
    maxstepfrac: f64,
    minstepp: f64,
    minstepd: f64,
    usexzgap: std::os::raw::c_int,
    tweakgap: std::os::raw::c_int,
    affine: std::os::raw::c_int,
    perturbobj: f64,
    fastmode: std::os::raw::c_int,
}

impl Parameters {
    fn new(settings: &SolverSettings) -> Parameters {
        let tol = settings.tolerance;
        Parameters {
            axtol: tol,
            atytol: tol,
            objtol: tol,
            pinftol: 1.0e8,
            dinftol: 1.0e8,
            maxiter: settings
                .max_iter
                .try_into()
                .unwrap_or(std::os::raw::c_int::MAX),
            minstepfrac: 0.90,
            maxstepfrac: 0.97,
            minstepp: 1.0e-8,
            minstepd: 1.0e-8,
            usexzgap: 1,
            tweakgap: 0,
            affine: 0,
            perturbobj: 1.0,
            fastmode: 0,
        }
    }

    /// The parameter file for the `csdp` program, at print level 1 (the log it prints is
    /// where the iteration count is read).
    fn file_text(&self) -> String {
        let p = self;
        format!(
            "axtol={:e}\natytol={:e}\nobjtol={:e}\npinftol={:e}\ndinftol={:e}\nmaxiter={}\n\
             minstepfrac={:e}\nmaxstepfrac={:e}\nminstepp={:e}\nminstepd={:e}\nusexzgap={}\n\
             tweakgap={}\naffine={}\nprintlevel=1\nperturbobj={:e}\nfastmode={}\n",
            p.axtol,
            p.atytol,
            p.objtol,
            p.pinftol,
            p.dinftol,
            p.maxiter,
            p.minstepfrac,
            p.maxstepfrac,
            p.minstepp,
            p.minstepd,
            p.usexzgap,
            p.tweakgap,
            p.affine,
            p.perturbobj,
            p.fastmode
        )
    }
}

/// What CSDP's exit code means (its manual, section "return codes").
fn status_name(code: i32) -> &'static str {
    match code {
        0 => "Solved",
        1 => "PrimalInfeasible",
        2 => "DualInfeasible",
        3 => "PartialSuccess",
        4 => "MaxIterations",
        5 => "StuckAtPrimalEdge",
        6 => "StuckAtDualEdge",
        7 => "LackOfProgress",
        8 => "Singular",
        9 => "NaNOrInf",
        10 => "TimeLimit",
        _ => "UnknownExit",
    }
}

/// Reads the primal matrix `X` (lines `2 block i j value`) of a CSDP solution file.
fn read_primal(path: &Path) -> Result<Vec<(usize, usize, usize, f64)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read CSDP solution {}: {e}", path.display()))?;
    let mut x = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 5 || f[0] != "2" {
            continue;
        }
        let num = |s: &str| s.parse::<usize>().ok();
        let (Some(b), Some(i), Some(j), Ok(v)) = (num(f[1]), num(f[2]), num(f[3]), f[4].parse())
        else {
            return Err(format!(
                "CSDP solution {}: bad line {line:?}",
                path.display()
            ));
        };
        x.push((b, i, j, v));
    }
    Ok(x)
}

/// The interior-point iteration count from CSDP's log (its last `Iter:` line).
fn iterations(log: &str) -> u32 {
    log.lines()
        .filter_map(|l| l.strip_prefix("Iter:"))
        .filter_map(|l| l.split_whitespace().next()?.parse().ok())
        .next_back()
        .unwrap_or(0)
}

/// CSDP's primal-dual point at the end of an in-process solve: X, y and Z in the layout of
/// its SDPA problem (each block's `k*k` values column-major, `|k|` for a diagonal block).
/// It starts another solve of a program of the same shape ([`WarmStart`]), for example the
/// next V's gamma probes, whose SDPs differ only in their coefficients.
pub struct CsdpPoint {
    /// The SDPA problem's rows and blocks (a start is used only on the same shape).
    rows: usize,
    blocks: Vec<i64>,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
}

impl std::fmt::Debug for CsdpPoint {
    /// The shape only (the values are thousands of numbers).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "CsdpPoint {{ rows: {}, blocks: {:?} }}",
            self.rows, self.blocks
        )
    }
}

impl CsdpPoint {
    /// True when this point can start a solve of `problem` (same rows and blocks).
    fn fits(&self, problem: &super::sdpa::SdpaProblem) -> bool {
        self.rows == problem.rhs.len() && self.blocks == problem.blocks
    }

    /// This point with `shift * I` added to X and Z: an end point lies on the boundary of
    /// the cones (a complementary pair), and CSDP started there took 30-48 iterations
    /// where a cold start takes 13-15; shifted into the interior, 8-10.
    fn shifted(&self, shift: f64) -> (Vec<f64>, Vec<f64>) {
        let (mut x, mut z) = (self.x.clone(), self.z.clone());
        let mut at = 0;
        for &k in &self.blocks {
            let n = k.unsigned_abs() as usize;
            for i in 0..n {
                let d = if k < 0 { at + i } else { at + i * n + i };
                x[d] += shift;
                z[d] += shift;
            }
            at += super::sdpa::SdpaProblem::dense_len(k);
        }
        (x, z)
    }
}

/// What a CSDP solve starts from: CSDP's default point, or the end point of an earlier solve
/// of a program of the same shape, shifted into the interior by [`WarmStart::SHIFT`]. A
/// warm start changes the point a solve ends at (not whether the program is feasible), so
/// the post-solve check judges its result as any other. Clarabel ignores it.
#[derive(Clone, Copy, Debug, Default)]
pub enum WarmStart<'a> {
    /// CSDP's own start (`initsoln`).
    #[default]
    Cold,
    /// Start from this point when its shape fits the program, else cold.
    From(&'a CsdpPoint),
}

impl<'a> From<Option<&'a CsdpPoint>> for WarmStart<'a> {
    /// From the point if there is one, else cold.
    fn from(point: Option<&'a CsdpPoint>) -> Self {
        point.map_or(WarmStart::Cold, WarmStart::From)
    }
}

impl WarmStart<'_> {
    /// The shift of a warm start's X and Z (absolute: both are of order 1 at the end of
    /// the gamma probes). Measured on gtm-design's quartic gamma probes (Gram blocks 34 and
    /// 125, 996 rows) started from the previous iteration's accepted probe: 1e-3 took 8-10
    /// CSDP iterations against 13-15 cold, with every verdict the same; 1e-2 and 1e-1 took
    /// 10-11; 0 took 30-48.
    pub const SHIFT: f64 = 1e-3;

    /// The most CSDP iterations a warm-started solve may take before it is given up and
    /// solved cold. A good start takes 4-11 on the seed rows' quartic probes, where a cold
    /// solve takes 13-16; a start far from the new program took 30-68 (the F/A-18 quartic's
    /// first iterations), several ending stuck (codes 5 and 7).
    pub const MAX_ITER: u32 = 20;
}

/// True when this build links CSDP's C library (the in-process path).
pub const fn library_linked() -> bool {
    cfg!(csdp_library)
}

/// How many SDPs CSDP can solve at once in this process: the copies of its library linked
/// in (2 when the build could rename one, 1 otherwise; 0 without the library).
pub const fn in_process_instances() -> usize {
    #[cfg(csdp_library)]
    {
        library::instances()
    }
    #[cfg(not(csdp_library))]
    {
        0
    }
}

/// Solves `prog` with CSDP: in process when the library is linked and the program fits in
/// memory ([`in_process_fits`]), from `start` when it fits the program; else with the
/// `csdp` program (from CSDP's own start).
pub fn solve(prog: &SosProgram, settings: &SolverSettings, start: WarmStart<'_>) -> SolveOutcome {
    #[cfg(csdp_library)]
    {
        let (problem, layout) = prog.to_sdpa_problem();
        if in_process_fits(&problem) {
            let point = match start {
                WarmStart::From(p) if p.fits(&problem) => Some(p),
                _ => None,
            };
            if let Some(p) = point {
                let capped = SolverSettings {
                    max_iter: settings.max_iter.min(WarmStart::MAX_ITER),
                    ..settings.clone()
                };
                let (out, code, its) = library::solve(prog, &problem, &layout, &capped, Some(p));
                log::debug!("warm-started CSDP solve: {its} iterations, code {code}");
                // A solved, infeasible or timed-out warm solve stands; numerical trouble or
                // the iteration cap may be the start's, so that program is solved again
                // from CSDP's own.
                if matches!(code, 0 | 1 | 3 | 10) {
                    return out;
                }
                log::debug!("warm-started CSDP solve failed ({out:?}); solving it cold");
            }
            return library::solve(prog, &problem, &layout, settings, None).0;
        }
        log::info!(
            "an SDP with {} rows needs more memory than is free for CSDP in process \
             (which would end the run if an allocation failed): solving it with the `{CSDP_PROGRAM}` program",
            problem.rhs.len()
        );
    }
    let _ = start;
    solve_program(prog, settings)
}

/// CSDP's memory for an SDPA problem (bytes, an upper estimate): the dense Schur complement
/// (`rows^2` doubles) and about 25 block-diagonal matrices of the blocks' size (X, Z, their
/// inverses and Cholesky factors, steps, work and best iterates).
pub fn memory_estimate(problem: &super::sdpa::SdpaProblem) -> f64 {
    let rows = problem.rhs.len() as f64;
    let blocks: usize = problem
        .blocks
        .iter()
        .map(|&k| super::sdpa::SdpaProblem::dense_len(k))
        .sum();
    let blocks = blocks as f64;
    8.0 * (rows * rows + 25.0 * blocks)
}

/// The memory available to this process (bytes, from `/proc/meminfo`), if known.
fn memory_available() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// True when CSDP's estimated memory ([`memory_estimate`]) is at most half of what is
/// available (or the available memory is unknown). CSDP ends the process when an
/// allocation fails, so larger programs go to the `csdp` program, whose end is contained.
pub fn in_process_fits(problem: &super::sdpa::SdpaProblem) -> bool {
    memory_available().is_none_or(|free| memory_estimate(problem) <= 0.5 * free)
}

/// CSDP's C library (libsdp.a) in process, through `csrc/csdp_inprocess.c`.
#[cfg(csdp_library)]
mod library {
    use super::super::sdpa::{SdpaLayout, SdpaProblem};
    use super::super::{SolveOutcome, SolverSettings, SosProgram};
    use std::os::raw::{c_double, c_int, c_long};
    use std::sync::Mutex;

    /// What the shim runs a solve with (`struct roaguard_csdp_settings`).
    #[repr(C)]
    struct Settings {
        params: super::Parameters,
        printlevel: c_int,
        time_limit_s: c_double,
        schur_threads: c_int,
    }

    /// A start point (`struct roaguard_csdp_point`): X and Z in the shim's layout, and y.
    #[repr(C)]
    struct Point {
        x: *const c_double,
        y: *const c_double,
        z: *const c_double,
    }

    /// The shim's entry point (`roaguard_csdp_solve` in `csrc/csdp_inprocess.c`).
    type SolveFn = unsafe extern "C" fn(
        n_rows: c_int,
        n_blocks: c_int,
        block_sizes: *const c_int,
        rhs: *const c_double,
        n_entries: c_long,
        mat: *const c_int,
        blk: *const c_int,
        row: *const c_int,
        col: *const c_int,
        val: *const c_double,
        settings: *const Settings,
        start: *const Point,
        x_out: *mut c_double,
        y_out: *mut c_double,
        z_out: *mut c_double,
        pobj: *mut c_double,
        dobj: *mut c_double,
        iterations: *mut c_int,
    ) -> c_int;

    /// Declares shim entry points, each with [`SolveFn`]'s signature.
    macro_rules! shim_entries {
        ($($(#[$attr:meta])* $name:ident;)*) => {
            extern "C" {
                $(
                    $(#[$attr])*
                    #[allow(clippy::too_many_arguments)]
                    fn $name(
                        n_rows: c_int,
                        n_blocks: c_int,
                        block_sizes: *const c_int,
                        rhs: *const c_double,
                        n_entries: c_long,
                        mat: *const c_int,
                        blk: *const c_int,
                        row: *const c_int,
                        col: *const c_int,
                        val: *const c_double,
                        settings: *const Settings,
                        start: *const Point,
                        x_out: *mut c_double,
                        y_out: *mut c_double,
                        z_out: *mut c_double,
                        pobj: *mut c_double,
                        dobj: *mut c_double,
                        iterations: *mut c_int,
                    ) -> c_int;
                )*
            }
        };
    }

    shim_entries! {
        roaguard_csdp_solve;
        /// The second copy of CSDP and the shim (every symbol renamed by the build script).
        #[cfg(csdp_second_instance)]
        roaguard_csdp_solve_b;
    }

    /// The copies of CSDP linked in, each behind its lock: CSDP keeps static workspaces
    /// and the shim process-wide parameters, so each copy runs one solve at a time. The
    /// copies are the same machine code, so which one solves a program does not change
    /// its answer.
    #[cfg(csdp_second_instance)]
    static INSTANCES: [(Mutex<()>, SolveFn); 2] = [
        (Mutex::new(()), roaguard_csdp_solve as SolveFn),
        (Mutex::new(()), roaguard_csdp_solve_b as SolveFn),
    ];
    #[cfg(not(csdp_second_instance))]
    static INSTANCES: [(Mutex<()>, SolveFn); 1] =
        [(Mutex::new(()), roaguard_csdp_solve as SolveFn)];

    /// How many solves can run at once in process.
    pub(super) const fn instances() -> usize {
        INSTANCES.len()
    }

    /// Runs `f` with a free copy of CSDP (the first one free, else waiting for the first).
    /// A panic elsewhere while a lock was held leaves that copy as a finished solve leaves
    /// it, so a poisoned lock is still usable.
    fn with_instance<R>(f: impl FnOnce(SolveFn) -> R) -> R {
        use std::sync::TryLockError;
        for (lock, solve) in &INSTANCES {
            let guard = match lock.try_lock() {
                Ok(g) => Some(g),
                Err(TryLockError::Poisoned(p)) => Some(p.into_inner()),
                Err(TryLockError::WouldBlock) => None,
            };
            if let Some(_held) = guard {
                return f(*solve);
            }
        }
        let (lock, solve) = &INSTANCES[0];
        let _held = lock.lock().unwrap_or_else(|p| p.into_inner());
        f(*solve)
    }

    /// Solves the SDPA form of `prog` with CSDP in process, from `start` if given, with
    /// CSDP's return code and iteration count. Codes 0 and 3 are solutions (the post-solve
    /// check judges them); everything else is a failed step.
    pub(super) fn solve(
        prog: &SosProgram,
        problem: &SdpaProblem,
        layout: &SdpaLayout,
        settings: &SolverSettings,
        start: Option<&super::CsdpPoint>,
    ) -> (SolveOutcome, c_int, c_int) {
        let failed = |m: String| (SolveOutcome::Failed(m), -1, 0);
        let too_big = |what: &str| failed(format!("SDP too large for CSDP: {what}"));
        let Ok(n_rows) = c_int::try_from(problem.rhs.len()) else {
            return too_big("rows");
        };
        let Some(block_sizes) = problem
            .blocks
            .iter()
            .map(|&k| c_int::try_from(k).ok())
            .collect::<Option<Vec<c_int>>>()
        else {
            return too_big("block size");
        };
        if n_rows == 0 || block_sizes.is_empty() {
            return failed("empty SDP".into());
        }
        let n = problem.entries.len();
        let (mut mat, mut blk, mut row, mut col, mut val) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for (&(m, b, i, j), &v) in &problem.entries {
            let (Ok(m), Ok(b), Ok(i), Ok(j)) = (
                c_int::try_from(m),
                c_int::try_from(b),
                c_int::try_from(i),
                c_int::try_from(j),
            ) else {
                return too_big("index");
            };
            mat.push(m);
            blk.push(b);
            row.push(i);
            col.push(j);
            val.push(v);
        }
        let x_len: usize = problem
            .blocks
            .iter()
            .map(|&k| SdpaProblem::dense_len(k))
            .sum();
        // Z and y are only kept as the next solve's start when warm starts are on.
        let keep_end = settings.warm_start;
        let mut x = vec![0.0; x_len];
        let (mut z, mut y_dual) = if keep_end {
            (vec![0.0; x_len], vec![0.0; problem.rhs.len()])
        } else {
            (Vec::new(), Vec::new())
        };
        let out_or_null = |v: &mut Vec<f64>| {
            if keep_end {
                v.as_mut_ptr()
            } else {
                std::ptr::null_mut()
            }
        };
        let (y_out, z_out) = (out_or_null(&mut y_dual), out_or_null(&mut z));
        // The start's arrays live until the solve returns.
        let shifted = start.map(|p| (p.shifted(super::WarmStart::SHIFT), &p.y));
        let start_point = shifted.as_ref().map(|((sx, sz), sy)| Point {
            x: sx.as_ptr(),
            y: sy.as_ptr(),
            z: sz.as_ptr(),
        });
        let params = Settings {
            params: super::Parameters::new(settings),
            printlevel: c_int::from(settings.verbose),
            time_limit_s: settings.time_limit,
            schur_threads: c_int::try_from(settings.threads_now()).unwrap_or(1),
        };
        let (mut pobj, mut dobj, mut iterations) = (0.0, 0.0, 0);
        // Results must not depend on the machine's core count (see the Clarabel path).
        super::super::solve::single_threaded_blas();
        let code = with_instance(|solve| {
            // SAFETY: every array is valid for the length passed with it (the entries' five
            // arrays for `n`, `block_sizes` for its length, `rhs` for `n_rows`), the
            // entries are sorted and 1-based with i <= j within their blocks (as the
            // BTreeMap of `to_sdpa_problem` keeps them), and `x` holds k*k values per
            // matrix block and k per diagonal block, as the shim writes them, and so does
            // `z`; `y_dual` holds `n_rows` values (both are passed as NULL, which the shim
            // skips, when warm starts are off). A start's X and Z have the layout of
            // `x` and its y `n_rows` values ([`super::CsdpPoint::fits`] checked the shape).
            // The copy's lock keeps its static state to one solve at a time.
            unsafe {
                solve(
                    n_rows,
                    block_sizes.len() as c_int,
                    block_sizes.as_ptr(),
                    problem.rhs.as_ptr(),
                    n as c_long,
                    mat.as_ptr(),
                    blk.as_ptr(),
                    row.as_ptr(),
                    col.as_ptr(),
                    val.as_ptr(),
                    &params,
                    start_point
                        .as_ref()
                        .map_or(std::ptr::null(), |p| p as *const Point),
                    x.as_mut_ptr(),
                    y_out,
                    z_out,
                    &mut pobj,
                    &mut dobj,
                    &mut iterations,
                )
            }
        });
        if code != 0 && code != 3 {
            let message = if code < 0 {
                "CSDP: malformed SDP or out of memory".to_string()
            } else {
                super::status_name(code).to_string()
            };
            return (SolveOutcome::Failed(message), code, iterations);
        }
        // X's upper triangles, 1-based, as a solution file lists them.
        let mut entries = Vec::new();
        let mut at = 0;
        for (b, &k) in problem.blocks.iter().enumerate() {
            if k < 0 {
                let k = k.unsigned_abs() as usize;
                for i in 0..k {
                    entries.push((b + 1, i + 1, i + 1, x[at + i]));
                }
                at += k;
            } else {
                let k = k as usize;
                for j in 0..k {
                    for i in 0..=j {
                        entries.push((b + 1, i + 1, j + 1, x[at + j * k + i]));
                    }
                }
                at += k * k;
            }
        }
        let y = layout.decision(prog, &entries);
        let objective = prog.objective.eval(&y);
        let end = keep_end.then(|| {
            std::sync::Arc::new(super::CsdpPoint {
                rows: problem.rhs.len(),
                blocks: problem.blocks.clone(),
                x,
                y: y_dual,
                z,
            })
        });
        let out = SolveOutcome::Solved {
            y,
            objective,
            iterations: iterations.max(0) as u32,
            end,
        };
        (out, code, iterations)
    }
}

/// Solves `prog` with the `csdp` program on an SDPA file in a scratch folder. Exit codes 0
/// (solved) and 3 (partial success: a solution, not to full accuracy) give
/// [`SolveOutcome::Solved`]; the post-solve check is the arbiter. Everything else,
/// including a run past `settings.time_limit`, is a failed step.
pub fn solve_program(prog: &SosProgram, settings: &SolverSettings) -> SolveOutcome {
    let dir = std::env::temp_dir().join(format!(
        "roaguard-csdp-{}-{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    ));
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return SolveOutcome::Failed(format!("cannot create {}: {e}", dir.display()));
    }
    let scratch = Scratch(dir);
    let (text, layout) = prog.to_sdpa();
    let problem = scratch.0.join("problem.dat-s");
    let solution = scratch.0.join("solution");
    let written = std::fs::write(&problem, text).and_then(|_| {
        std::fs::write(
            scratch.0.join("param.csdp"),
            Parameters::new(settings).file_text(),
        )
    });
    if let Err(e) = written {
        return SolveOutcome::Failed(format!("cannot write in {}: {e}", scratch.0.display()));
    }
    let child = Command::new(CSDP_PROGRAM)
        .arg(&problem)
        .arg(&solution)
        .current_dir(&scratch.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn();
    let mut child = match child {
        Ok(c) => c,
        Err(e) => return SolveOutcome::Failed(format!("cannot start {CSDP_PROGRAM}: {e}")),
    };
    // Drain the log on a thread so that a full pipe cannot stall CSDP.
    let mut stdout = child.stdout.take();
    let reader = std::thread::spawn(move || {
        let mut log = String::new();
        if let Some(out) = stdout.as_mut() {
            let _ = out.read_to_string(&mut log);
        }
        log
    });
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(st)) => break Ok(st),
            Ok(None) if start.elapsed().as_secs_f64() > settings.time_limit => {
                let _ = child.kill();
                let _ = child.wait();
                break Err("TimeLimit".to_string());
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => break Err(format!("waiting for {CSDP_PROGRAM}: {e}")),
        }
    };
    let log = reader.join().unwrap_or_default();
    if settings.verbose {
        log::info!("{log}");
    }
    let code = match status {
        Ok(st) => st.code().unwrap_or(-1),
        Err(msg) => return SolveOutcome::Failed(msg),
    };
    if code != 0 && code != 3 {
        return SolveOutcome::Failed(status_name(code).into());
    }
    let x = match read_primal(&solution) {
        Ok(x) => x,
        Err(e) => return SolveOutcome::Failed(e),
    };
    let y = layout.decision(prog, &x);
    let objective = prog.objective.eval(&y);
    SolveOutcome::Solved {
        y,
        objective,
        iterations: iterations(&log),
        end: None,
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use roaguard_models::Poly;

    fn csdp_settings() -> SolverSettings {
        assert!(
            super::available(),
            "the csdp program is not installed (Debian package coinor-csdp; see the README)"
        );
        SolverSettings {
            backend: Backend::Csdp,
            ..SolverSettings::default()
        }
    }

    #[test]
    fn finds_the_minimum_of_a_univariate_quartic() {
        // max t s.t. x^4 - 3x^2 + 2 - t in SOS: t* = -1/4. The free t is eliminated through
        // the constant's matching row and recovered from the solution.
        let p = Poly::from_terms(1, &[(vec![4], 1.0), (vec![2], -3.0), (vec![0], 2.0)]);
        let (prog, t) = lower_bound_program(&p);
        let (out, _, _) = prog.solve(&csdp_settings());
        let y = out.solution().expect("solved");
        assert!((y[t] + 0.25).abs() < 1e-6, "t = {}", y[t]);
        // The Gram matrix recovered from CSDP's X reproduces the polynomial.
        let g = &prog.grams()[0];
        let q = g.value(y);
        let k = g.size();
        assert!(
            (q[k * k - 1] - 1.0).abs() < 1e-6,
            "x^4 coefficient {}",
            q[k * k - 1]
        );
    }

    /// A program with two Gram blocks, a free scalar that survives elimination (a Gram
    /// margin) and a `>= 0` row, so that the SDPA form has an LP block: the minimum of a
    /// bivariate quartic with a best margin on a second certificate.
    fn two_block_program() -> SosProgram {
        let p = Poly::from_terms(
            2,
            &[
                (vec![4, 0], 1.0),
                (vec![0, 4], 2.0),
                (vec![2, 2], 0.5),
                (vec![1, 1], -1.0),
                (vec![2, 0], -1.0),
                (vec![0, 0], 3.0),
            ],
        );
        let (mut prog, t) = lower_bound_program(&p);
        let m = prog.new_scalar();
        let q = Poly::from_terms(
            2,
            &[(vec![2, 0], 2.0), (vec![0, 2], 1.0), (vec![0, 0], 1.0)],
        );
        prog.require_sos("q", AffPoly::from_poly(&q), Margin::Var(m));
        let mut cap = AffExpr::var(m, -1.0);
        cap.constant = 0.5;
        prog.require_nonnegative(cap);
        let mut objective = AffExpr::var(t, -1.0);
        objective.add_var(m, -1e-3);
        prog.minimize(objective);
        prog
    }

    #[test]
    fn the_library_and_the_program_solve_alike() {
        if !super::library_linked() {
            assert!(
                !std::path::Path::new("/usr/include/csdp/declarations.h").exists(),
                "libsdp-dev is installed but the build did not link CSDP's library"
            );
            return;
        }
        let prog = two_block_program();
        let settings = csdp_settings();
        let (lib, _, _) = prog.solve(&settings);
        let program = SolverSettings {
            backend: Backend::CsdpProgram,
            ..settings
        };
        let (exe, _, _) = prog.solve(&program);
        let (a, b) = (
            lib.solution().expect("library"),
            exe.solution().expect("program"),
        );
        assert_eq!(a.len(), b.len());
        // The same optimum (the in-process path forms the Schur complement with its own
        // routine, so the iterates differ in rounding: the optimal Gram matrices are not
        // unique and the two may stop at different points of the optimal face).
        let objective = |o: &SolveOutcome| match o {
            SolveOutcome::Solved { objective, .. } => *objective,
            other => panic!("{other:?}"),
        };
        let (fa, fb) = (objective(&lib), objective(&exe));
        assert!(
            (fa - fb).abs() <= 1e-7 * (1.0 + fb.abs()),
            "{fa} against {fb}"
        );
        // The margin is capped at 0.5 by the `>= 0` row.
        assert!(a.iter().any(|v| (v - 0.5).abs() < 1e-6), "{a:?}");
        assert!(b.iter().any(|v| (v - 0.5).abs() < 1e-6), "{b:?}");
    }

    /// The lower bound of a dense polynomial of degree `2 k` in `vars` variables on the
    /// unit ball, `p - t - s (1 - |x|^2)` SOS (Gram of the monomials up to degree k, whose
    /// coefficient rows partition its entries) with `s` SOS (Gram of those up to k - 1, each
    /// entry in several rows, as a multiplier's), and its `t`. The coefficients are fixed
    /// pseudo-random numbers in [-0.15, 0.15], with 4 on the even monomials of top degree.
    fn dense_on_ball_program(vars: usize, k: u32) -> (SosProgram, VarId) {
        tilted_on_ball_program(vars, k, 0.0)
    }

    /// [`dense_on_ball_program`] with the pseudo-random coefficients scaled by `1 + tilt`: a
    /// program of the same shape with nearby coefficients.
    fn tilted_on_ball_program(vars: usize, k: u32, tilt: f64) -> (SosProgram, VarId) {
        let mut seed = 7u64;
        let terms: Vec<(Vec<u32>, f64)> = Mono::all_up_to(vars, 0, 2 * k)
            .into_iter()
            .map(|m| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                let r = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                let e = m.exponents(vars);
                let even = e.iter().all(|a| a % 2 == 0);
                let v = if m.degree() == 2 * k && even {
                    4.0
                } else {
                    0.3 * r * (1.0 + tilt)
                };
                (e, v)
            })
            .collect();
        let p = Poly::from_terms(vars, &terms);
        let mut ball_terms = vec![(vec![0; vars], 1.0)];
        for i in 0..vars {
            let mut e = vec![0; vars];
            e[i] = 2;
            ball_terms.push((e, -1.0));
        }
        let ball = Poly::from_terms(vars, &ball_terms);
        let mut prog = SosProgram::new(vars);
        let t = prog.new_scalar();
        let (s, _) = prog.new_sos_poly(Mono::all_up_to(vars, 0, k - 1), Margin::Fixed(0.0));
        let mut e = AffPoly::from_poly(&p);
        e.add_term(Mono::ONE, &AffExpr::var(t, -1.0), 1.0);
        let e = e.sub(&s.mul_poly(&ball));
        prog.require_sos("p - t - s (1 - |x|^2)", e, Margin::Fixed(0.0));
        prog.minimize(AffExpr::var(t, -1.0));
        (prog, t)
    }

    /// The in-process path forms the Schur complement with its own routine
    /// (`csrc/csdp_schur.c`); the `csdp` program with libsdp's. Both reach the same optimum
    /// on a program with the two kinds of Gram block of the ROA steps: the lower bound of a
    /// dense sextic in 3 variables on the unit ball (Gram 20, whose coefficient rows
    /// partition its entries, and 10, each entry in several rows, as a multiplier's).
    /// (Iteration counts are not compared: the program's are read from its log and differ
    /// from the in-process count with libsdp's own routine too, 20 against 25 on the
    /// unconstrained sextic.)
    #[test]
    fn the_own_schur_complement_solves_as_libsdps_does() {
        if !super::library_linked() {
            return;
        }
        let (prog, t) = dense_on_ball_program(3, 3);
        let settings = csdp_settings();
        let (lib, _, _) = prog.solve(&settings);
        let (exe, _, _) = prog.solve(&SolverSettings {
            backend: Backend::CsdpProgram,
            ..settings
        });
        let (a, b) = (
            lib.solution().expect("library"),
            exe.solution().expect("program"),
        );
        assert!(
            (a[t] - b[t]).abs() <= 1e-7 * (1.0 + b[t].abs()),
            "{} against {}",
            a[t],
            b[t]
        );
        assert_eq!(prog.grams().len(), 2);
    }

    /// The Schur complement's columns are dealt to threads, each entry summed by one of
    /// them in a fixed order: the answer is the same bit for bit for any thread count. On
    /// a degree-20 polynomial in 2 variables: Gram blocks of 66 (threaded) and 55 (one
    /// thread, below `MIN_THREADED_BLOCK`).
    #[test]
    fn the_schur_threads_do_not_change_the_answer() {
        if !super::library_linked() {
            return;
        }
        let (prog, _) = dense_on_ball_program(2, 10);
        assert!(prog.grams().iter().any(|g| g.size() >= 64));
        let solve = |threads| {
            let (out, _, _) = prog.solve(&SolverSettings {
                threads,
                ..csdp_settings()
            });
            out.solution().expect("solved").to_vec()
        };
        let one = solve(1);
        assert_eq!(one, solve(2));
        assert_eq!(one, solve(3));
    }

    #[test]
    fn both_copies_of_the_library_solve_at_once_and_alike() {
        if !super::library_linked() {
            return;
        }
        assert_eq!(
            super::in_process_instances(),
            2,
            "the build did not link a second CSDP (see the build script's warning)"
        );
        let prog = two_block_program();
        let settings = csdp_settings();
        let (alone, _, _) = prog.solve(&settings);
        let alone = alone.solution().expect("solved").to_vec();
        // Four threads, two copies: every solve gets a copy (or waits for one) and returns
        // the very same numbers as the solve alone.
        std::thread::scope(|s| {
            let runs: Vec<_> = (0..4)
                .map(|_| {
                    s.spawn(|| {
                        (0..5)
                            .map(|_| prog.solve(&settings).0.solution().map(|y| y.to_vec()))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for r in runs {
                for y in r.join().expect("no panic") {
                    assert_eq!(y.as_deref(), Some(alone.as_slice()));
                }
            }
        });
    }

    /// A solve started from the end point of a nearby program's (same shape, coefficients
    /// 5% apart) reaches the cold solve's optimum in fewer CSDP iterations; a start of
    /// another shape, or with warm starts switched off, is a cold solve to the bit (and with
    /// them off no end point is kept).
    #[test]
    fn a_warm_start_from_a_nearby_program_saves_iterations() {
        if !super::library_linked() {
            return;
        }
        let settings = SolverSettings {
            warm_start: true,
            ..csdp_settings()
        };
        let solved = |o: &SolveOutcome| match o {
            SolveOutcome::Solved {
                y, iterations, end, ..
            } => (y.clone(), *iterations, end.clone()),
            other => panic!("{other:?}"),
        };
        let (first, _) = tilted_on_ball_program(3, 3, 0.0);
        let (_, _, end) = solved(&first.solve(&settings).0);
        let end = end.expect("CSDP in process returns its end point");
        let (near, t) = tilted_on_ball_program(3, 3, 0.05);
        let (cold_y, cold_it, _) = solved(&near.solve(&settings).0);
        let (warm_y, warm_it, _) = solved(&near.solve_from(&settings, WarmStart::From(&end)).0);
        assert!(
            (warm_y[t] - cold_y[t]).abs() <= 1e-7 * (1.0 + cold_y[t].abs()),
            "{} against {}",
            warm_y[t],
            cold_y[t]
        );
        assert!(
            warm_it < cold_it,
            "warm {warm_it} against cold {cold_it} iterations"
        );
        // Off: the start is not used.
        let off = SolverSettings {
            warm_start: false,
            ..settings.clone()
        };
        let (off_y, off_it, off_end) = solved(&near.solve_from(&off, WarmStart::From(&end)).0);
        assert_eq!((off_y, off_it), (cold_y.clone(), cold_it));
        assert!(off_end.is_none(), "an end point kept with warm starts off");
        // Another shape (Gram blocks of another size): solved cold.
        let (other, _) = tilted_on_ball_program(2, 3, 0.0);
        let (other_cold, _, _) = solved(&other.solve(&settings).0);
        let (other_warm, _, _) = solved(&other.solve_from(&settings, WarmStart::From(&end)).0);
        assert_eq!(other_warm, other_cold);
    }

    #[test]
    fn the_library_stops_at_the_time_limit() {
        if !super::library_linked() {
            return;
        }
        let prog = two_block_program();
        let settings = SolverSettings {
            time_limit: 1e-12,
            ..csdp_settings()
        };
        let (out, _, _) = prog.solve(&settings);
        match out {
            SolveOutcome::Failed(m) => assert_eq!(m, "TimeLimit"),
            other => panic!("{other:?}"),
        }
        // The next solve starts clean.
        let (out, _, _) = prog.solve(&csdp_settings());
        assert!(out.solution().is_some(), "{out:?}");
    }

    #[test]
    fn maximises_a_gram_margin_and_reports_infeasibility() {
        // x^2 + 1 = z'Qz, z = (1, x): Q = I is the only choice, so the best margin is 1.
        let mut prog = SosProgram::new(1);
        let t = prog.new_scalar();
        let p = Poly::from_terms(1, &[(vec![2], 1.0), (vec![0], 1.0)]);
        prog.require_sos("p", AffPoly::from_poly(&p), Margin::Var(t));
        prog.minimize(AffExpr::var(t, -1.0));
        let (out, _, _) = prog.solve(&csdp_settings());
        let y = out.solution().expect("solved");
        assert!((y[t] - 1.0).abs() < 1e-6, "margin {}", y[t]);
        // -x^2 - 1 is not SOS.
        let mut bad = SosProgram::new(1);
        let p = Poly::from_terms(1, &[(vec![2], -1.0), (vec![0], -1.0)]);
        bad.require_sos("negative", AffPoly::from_poly(&p), Margin::Fixed(0.0));
        let (out, _, _) = bad.solve(&csdp_settings());
        assert!(out.solution().is_none(), "{out:?}");
    }
}
