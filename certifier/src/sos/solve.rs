//! Compiling an [`SosProgram`] to Clarabel's conic form and solving it (or handing it to
//! CSDP, [`super::csdp`], when [`Backend`] says so).
//!
//! Clarabel solves `min q'x  s.t.  A x + s = b, s in K`. Every constraint of ours is
//! "an affine expression `e(y) = c + a'y` lies in a cone", which is the row `A = -a`, `b = c`.
//! Cones, in order: one `ZeroConeT` for coefficient matching and explicit equalities, one
//! `NonnegativeConeT` for scalar bounds, then one `PSDTriangleConeT` per Gram block with
//! `s = svec(Q - margin I)` (see [`super::svec`]).
//!
//! Clarabel 0.11 can panic inside the PSD step length on near-infeasible problems; such a
//! panic is caught here and reported as [`SolveOutcome::SolverPanic`], a failed step.

use super::csdp::WarmStart;
use super::{svec, AffExpr, Margin, SosProgram};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Once, OnceLock};
use std::time::Instant;

/// Which SDP solver runs a program.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// Clarabel (linked in): exact KKT factorisation, cost cubic in the Gram blocks' `svec`
    /// length.
    Clarabel,
    /// CSDP (see [`super::csdp`]): Schur complement on the monomial rows. In process when
    /// the build linked CSDP's library, else the `csdp` program.
    Csdp,
    /// CSDP as the `csdp` program on an SDPA file, even when the library is linked (for
    /// comparisons, and for programs too large to risk in process).
    CsdpProgram,
    /// Clarabel for programs whose Gram matrices are all smaller than [`AUTO_CSDP_GRAM`] (a
    /// solve takes milliseconds with either, and Clarabel's solutions of the level probes
    /// are more central, which measured up to 0.04% more beta on the seed rows), CSDP for
    /// the rest: in process when the build linked CSDP's library (5-10x faster than
    /// Clarabel on Gram blocks of 34), else the `csdp` program from Gram blocks of
    /// [`AUTO_CSDP_PROGRAM_GRAM`] (below that, starting a process costs more than it saves),
    /// else Clarabel.
    Auto,
}

/// The Gram block size from which [`Backend::Auto`] picks CSDP when its library is linked.
pub const AUTO_CSDP_GRAM: usize = 24;

/// The Gram block size from which [`Backend::Auto`] picks the `csdp` program when CSDP's
/// library is not linked.
pub const AUTO_CSDP_PROGRAM_GRAM: usize = 40;

impl Backend {
    /// The solver that runs a program of this size.
    pub fn resolve(self, size: &SdpSize) -> Backend {
        static CSDP_FOUND: OnceLock<bool> = OnceLock::new();
        match self {
            Backend::Auto => {
                let linked = super::csdp::library_linked();
                let threshold = if linked {
                    AUTO_CSDP_GRAM
                } else {
                    AUTO_CSDP_PROGRAM_GRAM
                };
                // On the whole Gram matrix, so that a block-diagonal one goes where the same
                // matrix without its symmetry would.
                if size.largest_gram_matrix < threshold {
                    return Backend::Clarabel;
                }
                let found = linked
                    || *CSDP_FOUND.get_or_init(|| {
                        let found = super::csdp::available();
                        if !found {
                            log::warn!(
                                "CSDP's library is not linked (Debian package libsdp-dev, at build \
                                 time) and the `{}` program was not found (coinor-csdp), \
                                 so SDPs with Gram blocks of {AUTO_CSDP_PROGRAM_GRAM} or more go to Clarabel, \
                                 which is 20-70x slower on them",
                                super::csdp::CSDP_PROGRAM
                            );
                        }
                        found
                    });
                if found {
                    Backend::Csdp
                } else {
                    Backend::Clarabel
                }
            }
            b => b,
        }
    }
}

/// Solver settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SolverSettings {
    /// Which solver runs the programs (default [`Backend::Auto`]).
    pub backend: Backend,
    /// Interior-point iteration limit (default 80). Solves that succeed take 7-50
    /// iterations on these SDPs; the ones that run to a much higher limit are failures
    /// (numerical trouble near infeasibility), so a lower limit loses no result.
    pub max_iter: u32,
    /// Wall-time limit per solve (s).
    pub time_limit: f64,
    /// Use faer's sparse LDL (several times faster than QDLDL on SOS problems).
    pub faer: bool,
    /// Print Clarabel's log.
    pub verbose: bool,
    /// Feasibility and (absolute and relative) gap tolerances of every solve (default 1e-9)
    /// except the V step's two, below.
    pub tolerance: f64,
    /// Tolerance of the V step's first solve (default 1e-6, never below `tolerance`): of
    /// its solution only the level it reaches is used, to place the second solve's target.
    pub target_tolerance: f64,
    /// Tolerance of the V step's second solve (default 1e-9, never below `tolerance`): the
    /// V it returns is checked with its Gram matrices and then proved again by the level
    /// steps that follow. 1e-8 saves about a tenth of its iterations, but near convergence
    /// its margins are that small: the gtm-design quartic then ended 0.06% lower.
    pub candidate_tolerance: f64,
    /// Threads that form CSDP's Schur complement in process, on Gram blocks of 64 and more
    /// (smaller ones take one; 0, the default: every core this process may use when the
    /// solve runs alone, one when other solves run beside it, see [`SideBySide`]). The
    /// answer is the same bit for bit whatever the count.
    pub threads: usize,
    /// Let CSDP start a solve from the end point of an earlier one where the caller gives
    /// one ([`WarmStart`]): the level probes of each gamma search start from the probe that
    /// certified the last V. Off by default: the gamma steps take 25-30% less time, but on
    /// the gtm-design quartic the run ends 0.03% lower (1.95665-1.95710 against 1.95715
    /// cold), below the seed row's floor.
    pub warm_start: bool,
}

impl SolverSettings {
    /// These settings for the V step's first solve (see `target_tolerance`).
    pub fn for_target(&self) -> SolverSettings {
        SolverSettings {
            tolerance: self.target_tolerance.max(self.tolerance),
            ..self.clone()
        }
    }

    /// These settings for the V step's second solve (see `candidate_tolerance`).
    pub fn for_candidate(&self) -> SolverSettings {
        SolverSettings {
            tolerance: self.candidate_tolerance.max(self.tolerance),
            ..self.clone()
        }
    }

    /// The threads a solve with these settings uses now: `threads` when set, else one
    /// inside a [`SideBySide`] section or a rayon pool's worker, else every core this
    /// process may use (at most 16).
    pub fn threads_now(&self) -> usize {
        if self.threads > 0 {
            return self.threads;
        }
        if SIDE_BY_SIDE.load(Ordering::SeqCst) > 0 || rayon::current_thread_index().is_some() {
            return 1;
        }
        std::thread::available_parallelism().map_or(1, |n| n.get().min(16))
    }
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            backend: Backend::Auto,
            max_iter: 80,
            time_limit: 600.0,
            faer: true,
            verbose: false,
            tolerance: 1e-9,
            target_tolerance: 1e-6,
            candidate_tolerance: 1e-9,
            threads: 0,
            warm_start: false,
        }
    }
}

/// How many sections of this process run solves side by side (see [`SideBySide`]).
static SIDE_BY_SIDE: AtomicUsize = AtomicUsize::new(0);

/// Marks a section in which solves run side by side (the level search's parallel probes, a
/// sweep's points): while one is alive, each solve forms its Schur complement on one
/// thread, so that two solves on two cores do not start four threads.
#[must_use = "the section ends when the guard is dropped"]
pub struct SideBySide(());

impl SideBySide {
    /// Starts such a section; it ends when the guard is dropped.
    pub fn enter() -> SideBySide {
        SIDE_BY_SIDE.fetch_add(1, Ordering::SeqCst);
        SideBySide(())
    }
}

impl Drop for SideBySide {
    fn drop(&mut self) {
        SIDE_BY_SIDE.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Sizes of a compiled SDP.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SdpSize {
    /// Scalar decision variables.
    pub variables: usize,
    /// Equality rows.
    pub equality_rows: usize,
    /// Gram block sizes.
    pub gram_sizes: Vec<usize>,
    /// The largest Gram matrix: one SOS polynomial's blocks together (a sign symmetry
    /// splits one matrix into several blocks; see [`super::symmetry`]), or a lone block.
    pub largest_gram_matrix: usize,
    /// Nonzeros of `A`.
    pub nonzeros: usize,
}

/// What a solve returned.
#[derive(Clone, Debug)]
pub enum SolveOutcome {
    /// Clarabel reports `Solved` or `AlmostSolved`: `y` is the decision vector.
    Solved {
        /// Decision vector.
        y: Vec<f64>,
        /// Objective value.
        objective: f64,
        /// Interior-point iterations.
        iterations: u32,
        /// CSDP's end point, which can start a solve of a program of the same shape
        /// ([`super::csdp::WarmStart`]), kept only with `warm_start` on; `None` from Clarabel and
        /// the `csdp` program.
        end: Option<std::sync::Arc<super::csdp::CsdpPoint>>,
    },
    /// Infeasible, inaccurate or out of iterations; the status as Clarabel prints it.
    Failed(String),
    /// Clarabel panicked (contained).
    SolverPanic(String),
}

impl SolveOutcome {
    /// The decision vector when solved.
    pub fn solution(&self) -> Option<&[f64]> {
        match self {
            SolveOutcome::Solved { y, .. } => Some(y),
            _ => None,
        }
    }
}

thread_local! {
    static IN_SOLVER: Cell<bool> = const { Cell::new(false) };
}
static QUIET_HOOK: Once = Once::new();

extern "C" {
    /// OpenBLAS's own thread-count setting (libopenblas, which Clarabel's SDP path links).
    fn openblas_set_num_threads(num_threads: std::os::raw::c_int);
}

static ONE_BLAS_THREAD: Once = Once::new();

/// Runs OpenBLAS on one thread (once per process), whatever `OPENBLAS_NUM_THREADS` says: a
/// multi-threaded BLAS sums in an order that depends on the thread count, so the same
/// program would give different certificates (bit for bit) on different machines or under
/// different schedulers. The Gram blocks here are small; the parallelism that pays is across
/// solves.
pub fn single_threaded_blas() {
    // SAFETY: a plain setter of OpenBLAS's global thread count, with no pointers.
    ONE_BLAS_THREAD.call_once(|| unsafe { openblas_set_num_threads(1) });
}

/// Installs (once) a panic hook that stays silent for panics inside a Clarabel solve, which
/// are contained and reported as failed steps; other panics print as usual.
fn install_quiet_panic_hook() {
    single_threaded_blas();
    QUIET_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_SOLVER.with(|f| f.get()) {
                previous(info);
            }
        }));
    });
}

struct Rows {
    /// Per row: sparse (column, value) of A and the entry of b.
    a: Vec<Vec<(usize, f64)>>,
    b: Vec<f64>,
}

impl Rows {
    fn push_expr(&mut self, e: &AffExpr) {
        self.a
            .push(e.linear.iter().map(|(k, v)| (*k, -v)).collect());
        self.b.push(e.constant);
    }
}

/// Environment variable naming a folder: when set, every program is written there in SDPA
/// format (`sdp-NNNN.dat-s`, see [`super::sdpa`]) before it is solved.
pub const SDPA_DUMP_ENV: &str = "ROAGUARD_SDPA_DIR";

static DUMPED: AtomicUsize = AtomicUsize::new(0);

impl SosProgram {
    /// Writes the program to the [`SDPA_DUMP_ENV`] folder when that is set (a warning, not
    /// an error, if the file cannot be written).
    fn dump_sdpa(&self) {
        let Some(dir) = std::env::var_os(SDPA_DUMP_ENV) else {
            return;
        };
        let k = DUMPED.fetch_add(1, Ordering::Relaxed);
        let path = std::path::Path::new(&dir).join(format!("sdp-{k:04}.dat-s"));
        if let Err(e) = std::fs::write(&path, self.to_sdpa().0) {
            log::warn!("cannot write {}: {e}", path.display());
        }
    }

    fn compile(&self) -> (Rows, Vec<SupportedConeT<f64>>, SdpSize) {
        let mut rows = Rows {
            a: Vec::new(),
            b: Vec::new(),
        };
        let mut cones = Vec::new();
        let matching = self.matching_rows();
        let n_eq = matching.len() + self.equalities.len();
        for e in matching.iter().chain(&self.equalities) {
            rows.push_expr(e);
        }
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        for e in &self.nonnegatives {
            rows.push_expr(e);
        }
        if !self.nonnegatives.is_empty() {
            cones.push(SupportedConeT::NonnegativeConeT(self.nonnegatives.len()));
        }
        for g in &self.grams {
            let k = g.size();
            // svec order: column j, then row i <= j.
            for j in 0..k {
                for i in 0..=j {
                    let sc = svec::scale(i, j);
                    match (i == j, g.margin) {
                        (true, Margin::Fixed(m)) => {
                            rows.a.push(vec![(g.var(i, j), -sc)]);
                            rows.b.push(-m);
                        }
                        (true, Margin::Var(t)) => {
                            rows.a.push(vec![(g.var(i, j), -sc), (t, 1.0)]);
                            rows.b.push(0.0);
                        }
                        (false, _) => {
                            rows.a.push(vec![(g.var(i, j), -sc)]);
                            rows.b.push(0.0);
                        }
                    }
                }
            }
            cones.push(SupportedConeT::PSDTriangleConeT(k));
        }
        let size = SdpSize {
            variables: self.n_decision,
            equality_rows: n_eq,
            gram_sizes: self.grams.iter().map(|g| g.size()).collect(),
            largest_gram_matrix: self.largest_gram_matrix(),
            nonzeros: rows.a.iter().map(|r| r.len()).sum(),
        };
        (rows, cones, size)
    }

    /// Solves with the solver `settings.backend` resolves to (see [`Backend::resolve`]).
    /// Returns the outcome, the SDP size and the wall time of the solve (s).
    pub fn solve(&self, settings: &SolverSettings) -> (SolveOutcome, SdpSize, f64) {
        self.solve_from(settings, WarmStart::Cold)
    }

    /// [`SosProgram::solve`], CSDP starting from `start` (see [`WarmStart`]) unless
    /// `settings.warm_start` is off.
    pub fn solve_from(
        &self,
        settings: &SolverSettings,
        start: WarmStart<'_>,
    ) -> (SolveOutcome, SdpSize, f64) {
        let start = if settings.warm_start {
            start
        } else {
            WarmStart::Cold
        };
        self.dump_sdpa();
        let (rows, cones, size) = self.compile();
        let backend = settings.backend.resolve(&size);
        let clock = Instant::now();
        let outcome = match backend {
            Backend::Csdp => super::csdp::solve(self, settings, start),
            Backend::CsdpProgram => super::csdp::solve_program(self, settings),
            _ => self.solve_clarabel(rows, &cones, settings),
        };
        let elapsed = clock.elapsed().as_secs_f64();
        if log::log_enabled!(log::Level::Debug) {
            let status = match &outcome {
                SolveOutcome::Solved {
                    objective,
                    iterations,
                    ..
                } => format!("solved in {iterations} iterations, objective {objective:e}"),
                SolveOutcome::Failed(m) => format!("failed: {m}"),
                SolveOutcome::SolverPanic(m) => format!("panicked: {m}"),
            };
            log::debug!("sdp ({backend:?}): solve {elapsed:.3}s size {size:?} {status}");
        }
        (outcome, size, elapsed)
    }

    /// Solves the compiled program with Clarabel.
    fn solve_clarabel(
        &self,
        rows: Rows,
        cones: &[SupportedConeT<f64>],
        settings: &SolverSettings,
    ) -> SolveOutcome {
        let n = self.n_decision;
        let m = rows.b.len();
        // Assemble A column-wise (CSC).
        let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        for (r, row) in rows.a.iter().enumerate() {
            for (c, v) in row {
                if *v != 0.0 {
                    cols[*c].push((r, *v));
                }
            }
        }
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for col in &mut cols {
            col.sort_by_key(|(r, _)| *r);
            for (r, v) in col.iter() {
                rowval.push(*r);
                nzval.push(*v);
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m, n, colptr, rowval, nzval);
        let p = CscMatrix::zeros((n, n));
        let mut q = vec![0.0; n];
        for (k, v) in &self.objective.linear {
            q[*k] = *v;
        }
        let mut builder = DefaultSettingsBuilder::default();
        builder
            .verbose(settings.verbose)
            .max_iter(settings.max_iter)
            .time_limit(settings.time_limit)
            .tol_feas(settings.tolerance)
            .tol_gap_abs(settings.tolerance)
            .tol_gap_rel(settings.tolerance);
        if settings.faer {
            // faer's LDL on one thread: with 0 (Clarabel's default) it runs on rayon's
            // pool, sized by the machine's cores, whose threads spin between the small
            // factorisations here (gtm-sp-cubic N1 2/4/6: 3.05-3.09 s against 3.19-3.29 s,
            // the same certificate byte for byte) and could make a larger program's
            // answer depend on the core count (see `single_threaded_blas`).
            builder
                .direct_solve_method("faer".to_string())
                .max_threads(1);
        }
        let Ok(st) = builder.build() else {
            return SolveOutcome::Failed("invalid solver settings".into());
        };
        install_quiet_panic_hook();
        IN_SOLVER.with(|f| f.set(true));
        let result = catch_unwind(AssertUnwindSafe(|| {
            let mut solver = match DefaultSolver::new(&p, &q, &a, &rows.b, cones, st) {
                Ok(s) => s,
                Err(e) => return Err(format!("setup failed: {e:?}")),
            };
            solver.solve();
            let sol = &solver.solution;
            Ok((sol.status, sol.x.clone(), sol.obj_val, sol.iterations))
        }));
        IN_SOLVER.with(|f| f.set(false));
        match result {
            Err(payload) => {
                let msg = payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown panic".into());
                SolveOutcome::SolverPanic(msg)
            }
            Ok(Err(msg)) => SolveOutcome::Failed(msg),
            Ok(Ok((status, x, obj, iters))) => match status {
                // AlmostSolved (reduced accuracy) is returned too: every use of a solution
                // goes through the post-solve check, which is the arbiter.
                SolverStatus::Solved | SolverStatus::AlmostSolved => SolveOutcome::Solved {
                    y: x,
                    objective: obj + self.objective.constant,
                    iterations: iters,
                    end: None,
                },
                other => SolveOutcome::Failed(format!("{other:?}")),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use roaguard_models::Poly;

    #[test]
    fn finds_minimum_of_univariate_quartic() {
        // max t s.t. x^4 - 3x^2 + 2 - t is SOS: t* = -1/4 (min at x^2 = 3/2).
        let p = Poly::from_terms(1, &[(vec![4], 1.0), (vec![2], -3.0), (vec![0], 2.0)]);
        let (prog, t) = lower_bound_program(&p);
        let (out, size, _) = prog.solve(&SolverSettings::default());
        let y = out.solution().expect("solved");
        assert!((y[t] + 0.25).abs() < 1e-6, "t = {}", y[t]);
        // An even polynomial: the Gram matrix over 1, x, x^2 splits into {1, x^2} and {x}.
        assert_eq!(size.gram_sizes, vec![2, 1]);
        assert_eq!(size.largest_gram_matrix, 3);
    }

    #[test]
    fn infeasible_is_reported_not_solved() {
        // -x^2 - 1 is not SOS.
        let mut prog = SosProgram::new(1);
        let p = Poly::from_terms(1, &[(vec![2], -1.0), (vec![0], -1.0)]);
        prog.require_sos("negative", AffPoly::from_poly(&p), Margin::Fixed(0.0));
        let (out, _, _) = prog.solve(&SolverSettings::default());
        assert!(out.solution().is_none());
    }
}
