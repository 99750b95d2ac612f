//! Flags shared by several subcommands, parsed into typed values before any work starts,
//! and the one place where they become the library's [`RoaOptions`]
//! ([`SolveFlags::options`]).

use roaguard_certifier::error::Error;
use roaguard_certifier::roa::options::degrees_up_to;
use roaguard_certifier::roa::options::MINIMAL_S2_FIRST_GRAM;
use roaguard_certifier::roa::{DegreeSeed, JointStep, LevelSearch, RoaOptions};
use roaguard_certifier::shape::ShapeSpec;
use roaguard_certifier::sos::{Backend, SolverSettings};

/// `--level-search`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum LevelSearchArg {
    /// Linear up to 2 states, bisection above.
    Auto,
    /// 2 SDPs per step: the largest level with the known multiplier, then a fresh one.
    Linear,
    /// About 8 SDPs per step, the seeds' way.
    Bisection,
}

/// `--joint-step`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum JointStepArg {
    /// Never.
    Off,
    /// Once the alternation slows down, until the joint steps converge.
    OnStall,
    /// From the first iteration.
    Always,
}

/// `--sdp-solver`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SolverArg {
    /// CSDP for programs with a Gram block of 24 or more (in process; 40 or more with the
    /// `csdp` program when the library is not linked), else Clarabel.
    Auto,
    /// Clarabel (linked in).
    Clarabel,
    /// CSDP: its C library in process (Debian package libsdp-dev, at build time), else the
    /// `csdp` program (coinor-csdp).
    Csdp,
    /// CSDP as the `csdp` program on an SDPA file (for comparisons).
    CsdpProgram,
}

/// `--union`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum UnionArg {
    /// 002 Table 1's shapes (the GTM short period only).
    #[value(name = "002")]
    Paper002,
    /// Shapes on rays through the shape's principal directions and diagonals.
    Auto,
}

/// The knobs of the V-s iteration, shared by `certify`, `sweep` and `bench`.
#[derive(clap::Args, Clone, Debug)]
pub struct SolveFlags {
    /// Highest Lyapunov degree; degrees 2, 4, ..., D are run, each warm-started from the
    /// previous best V.
    #[arg(long, default_value_t = 4)]
    pub degree: u32,
    /// V-s iterations per degree at most (default 100); a degree normally stops earlier,
    /// when beta has converged.
    #[arg(long)]
    pub max_iter: Option<usize>,
    /// The last degree has converged when beta grew by less than this fraction over the
    /// last 3 iterations (the degrees below it, which only start the next, at 1e-3).
    #[arg(long, default_value_t = RoaOptions::default().stall_rel_tol)]
    pub stall_tol: f64,
    /// Level search in the gamma and beta steps.
    #[arg(long, value_enum, default_value_t = LevelSearchArg::Auto)]
    pub level_search: LevelSearchArg,
    /// V step: fix beta at beta* - b (beta* - beta_prev) before maximising the Gram margin.
    #[arg(long, default_value_t = RoaOptions::default().v_step_backoff)]
    pub v_step_backoff: f64,
    /// Replace the V step by a joint step in V and s2 (the bilinear term linearised, a
    /// trust region on s2, every point certified from scratch).
    #[arg(long, value_enum, default_value_t = JointStepArg::OnStall)]
    pub joint_step: JointStepArg,
    /// Relative tolerance of the gamma and beta bisections.
    #[arg(long, default_value_t = RoaOptions::default().bisect_rel_tol)]
    pub bisect_tol: f64,
    /// Extra degree of the gamma-step multiplier s2 for V of degree > 2 (default: 2 for
    /// models with at most 4 states, else 0; larger means bigger SDPs).
    #[arg(long)]
    pub s2_extra: Option<u32>,
    /// A degree whose s2 has an extra degree and a gamma Gram block of 150 or more (the
    /// sextic of a 4-state model) first runs with the minimal s2 until beta converges to 0.1%,
    /// then with the extra degree from there (smaller SDPs for most of the degree; on the
    /// rows measured it ended lower).
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub minimal_s2_first: bool,
    /// Interior-point iteration limit of each SDP solve (a solve that reaches it is a
    /// failed step).
    #[arg(long, default_value_t = SolverSettings::default().max_iter)]
    pub solver_max_iter: u32,
    /// Feasibility and gap tolerance of each SDP solve.
    #[arg(long, default_value_t = SolverSettings::default().tolerance)]
    pub solver_tol: f64,
    /// SDP solver.
    #[arg(long, value_enum, default_value_t = SolverArg::Auto)]
    pub sdp_solver: SolverArg,
    /// Use the model's sign symmetries (multipliers and V invariant under the flips that
    /// keep the field, Gram matrices split by parity class). `false` solves the unsplit
    /// programs: each SDP gives the same bound either way, but the iteration may take
    /// another path.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub sign_symmetry: bool,
    /// Threads that form CSDP's Schur complement on Gram blocks of 64 and more (0: every
    /// core when a solve runs alone, one when solves run side by side). Certificates do not
    /// depend on it.
    #[arg(long, default_value_t = 0)]
    pub solver_threads: usize,
    /// Start CSDP's solves of each gamma search from the solution that certified the last
    /// V's level (25-30% less time in the gamma steps; the run's path, and so its beta,
    /// changes slightly). Default: every SDP from CSDP's own start.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub warm_start: bool,
    /// Let a V step aim at the target that the last two V steps' measured reach of the
    /// frontier predicts, skipping the SDP that measures it while that target certifies
    /// (Gram blocks of 24 or more). Faster to the same beta on the rows measured, but the
    /// path, and so the beta, changes. Default: every such V step measures.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub predict_v_target: bool,
    /// When a degree starts from the previous degree's V, add `c (z'z)^(d/2)` (`norm:c`),
    /// `c V^(d/deg V)` (`power:c`) or `c q` (`fit:c`, q fitted to the field's top-degree
    /// terms; one extra SDP). `lift`: no added term; the degree starts from a V step at the
    /// new degree with the lower certificate's s2 held and a fresh s1, 1% below its levels
    /// (falls back to `norm:1e-4`). `auto`: `fit:1e-6` where s2 has its minimal degree (more
    /// than 4 states, or `--s2-extra 0`), `lift` where its extra degree gives a gamma Gram
    /// block of 150 or more (the sextic of a 4-state model), `power:1` for the quartic of
    /// a model with uncertain parameters and one V for all of them, `norm:1e-4` otherwise.
    #[arg(long, default_value = "auto")]
    pub degree_seed: DegreeSeed,
}

impl SolveFlags {
    /// The library's options for these flags, validated; `max_iter` when `--max-iter` is
    /// not given.
    pub fn options_with(&self, max_iter: usize) -> Result<RoaOptions, Error> {
        let backend = match self.sdp_solver {
            SolverArg::Auto => Backend::Auto,
            SolverArg::Clarabel => Backend::Clarabel,
            SolverArg::Csdp => Backend::Csdp,
            SolverArg::CsdpProgram => Backend::CsdpProgram,
        };
        let program_needed = backend == Backend::CsdpProgram
            || (backend == Backend::Csdp && !roaguard_certifier::sos::csdp::library_linked());
        if program_needed && !roaguard_certifier::sos::csdp::available() {
            return Err(Error::Other(format!(
                "--sdp-solver csdp: the `{}` program was not found on PATH (install the Debian \
                 package coinor-csdp, or use --sdp-solver clarabel)",
                roaguard_certifier::sos::csdp::CSDP_PROGRAM
            )));
        }
        let opt = RoaOptions {
            degrees: degrees_up_to(self.degree)?,
            max_iterations: self.max_iter.unwrap_or(max_iter),
            stall_rel_tol: self.stall_tol,
            level_search: match self.level_search {
                LevelSearchArg::Auto => LevelSearch::Auto,
                LevelSearchArg::Linear => LevelSearch::Linear,
                LevelSearchArg::Bisection => LevelSearch::Bisection,
            },
            v_step_backoff: self.v_step_backoff,
            joint_step: match self.joint_step {
                JointStepArg::Off => JointStep::Off,
                JointStepArg::OnStall => JointStep::OnStall,
                JointStepArg::Always => JointStep::Always,
            },
            bisect_rel_tol: self.bisect_tol,
            s2_extra_degree: self.s2_extra,
            minimal_s2_first: self.minimal_s2_first.then_some(MINIMAL_S2_FIRST_GRAM),
            degree_seed: self.degree_seed,
            sign_symmetry: self.sign_symmetry,
            predict_v_target: self.predict_v_target,
            solver: SolverSettings {
                backend,
                max_iter: self.solver_max_iter,
                tolerance: self.solver_tol,
                threads: self.solver_threads,
                warm_start: self.warm_start,
                ..SolverSettings::default()
            },
            ..RoaOptions::default()
        };
        opt.validate()?;
        Ok(opt)
    }

    /// [`SolveFlags::options_with`] the library's default iteration limit.
    pub fn options(&self) -> Result<RoaOptions, Error> {
        self.options_with(RoaOptions::default().max_iterations)
    }
}

/// `--shape`, shared by `certify`, `bound` and `sweep`.
#[derive(clap::Args, Clone, Debug)]
pub struct ShapeFlag {
    /// Shape N of p = x'Nx (model units): a shape name of the model, `diag:n1,n2,...`
    /// (N's diagonal), `radii:r1,r2,...` (N = diag(r)^-2), `matrix:a,b;c,d` (rows) or
    /// `file:PATH` (one row per line). Default: the model's first shape.
    #[arg(long, value_parser = parse_shape)]
    pub shape: Option<ShapeSpec>,
}

/// `--shape` as given (a name, `diag:`, `radii:`, `matrix:` or `file:`).
pub fn parse_shape(s: &str) -> Result<ShapeSpec, String> {
    s.parse()
}
