//! The options of the region-of-attraction algorithms: every knob with its default, and
//! their validation ([`RoaOptions::validate`]), which the command line runs before any work.
//! The command line's flags map one to one onto these fields (`roaguard certify --help`),
//! and `RoaOptions::default()` is what `roaguard certify MODEL` runs. The `Auto` choices are
//! resolved here, from the problem's size ([`LevelSearch::resolve`],
//! [`DegreeSeed::resolve`]). Reports record the options they were made with (serde).

use crate::error::{check_range, Error};
use crate::sos::SolverSettings;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// Knobs of the ROA algorithms, with documented defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RoaOptions {
    /// Lyapunov degrees run in sequence, each warm-started from the previous best V
    /// (default `[2, 4]`).
    pub degrees: Vec<u32>,
    /// V-s iterations per degree at most (default 100): a limit, not the stopping rule; a
    /// degree normally stops when beta has converged (`stall_rel_tol`).
    pub max_iterations: usize,
    /// The last degree stops when beta grew by less than this fraction over
    /// `stall_window` iterations (default 3e-4: with 1e-3 the F/A-18 quadratic stopped
    /// 0.05% short of where a few more iterations take it).
    pub stall_rel_tol: f64,
    /// The same for the degrees below the last, which only start the next one (default
    /// 1e-3).
    pub warm_start_stall_rel_tol: f64,
    /// See `stall_rel_tol` (default 3).
    pub stall_window: usize,
    /// `l1 = eps_l1 z'z` in `V - l1 in SOS` (default 1e-6).
    pub eps_l1: f64,
    /// `l2 = eps_l2 z'z` in the gamma containment (default 1e-6).
    pub eps_l2: f64,
    /// Every Gram matrix of the gamma and beta steps must satisfy `Q >= gram_margin I`
    /// (default 0: interior-point solutions of these feasibility problems are interior).
    pub gram_margin: f64,
    /// The V step fixes beta at `beta* - backoff (beta* - beta_prev)` and then maximises the
    /// Gram margins, so the new V is strictly feasible (default 0.25).
    pub v_step_backoff: f64,
    /// Relative tolerance of the gamma and beta bisections (default 2e-3).
    pub bisect_rel_tol: f64,
    /// The top-degree term added to a lower-degree V when the next degree starts from it
    /// (`--degree-seed`, default [`DegreeSeed::Auto`]).
    pub degree_seed: DegreeSeed,
    /// Extra degree of the gamma-step multiplier s2 for V of degree > 2 (see
    /// [`super::steps::s2_basis`]). `None` (default): 2 for models with at most
    /// [`super::steps::S2_EXTRA_MAX_STATES`] states, else 0
    /// (the Gram blocks grow too fast with more states).
    pub s2_extra_degree: Option<u32>,
    /// `Some(block)`: a degree whose s2 has an extra degree and whose gamma Gram block with
    /// it would be `block` or more, entered from a lower degree's V, first runs with the
    /// minimal s2 (its smaller SDPs) until beta grows by less than
    /// `warm_start_stall_rel_tol`, and then with the extra degree from the V it reached.
    /// Default `None` (never): measured faster, but ending lower on the rows it changes
    /// (see [`MINIMAL_S2_FIRST_GRAM`], the block `--minimal-s2-first true` uses).
    pub minimal_s2_first: Option<usize>,
    /// How the gamma and beta steps search their levels inside the iteration
    /// (`--level-search`, default [`LevelSearch::Auto`]; the first certificate of each
    /// degree always bisects).
    pub level_search: LevelSearch,
    /// When the iteration uses joint V-s2 steps instead of the V step (default
    /// [`JointStep::OnStall`]).
    pub joint_step: JointStep,
    /// With [`JointStep::OnStall`], the alternation hands over to joint steps when beta grew
    /// by less than this fraction over `stall_window` iterations (default 0.03).
    pub joint_handover_rel_tol: f64,
    /// Robust problems: the highest degree of V in the uncertain parameters (0, the default:
    /// one V for every parameter value; 1 or 2: a parameter-dependent V(z, u) as in 001 Prog
    /// 2, whose level set moves with the parameter).
    pub v_param_degree: u32,
    /// Use the model's sign symmetries (default true): multipliers and V invariant under
    /// the flips that keep the field, and every Gram matrix block-diagonal by the parity
    /// classes of its polynomial's support. Lossless for each SDP, but it changes the
    /// numerical path of the iteration; false solves the unsplit programs.
    pub sign_symmetry: bool,
    /// Let a two-solve V step aim at the target that the frontier's reach, extrapolated from
    /// the last two measured steps, places, and skip the solve that measures beta* while that
    /// target certifies (`--predict-v-target`; default false). Faster to the same beta where
    /// it was measured (vdp-chain-6's quadratic 1.6x, gtm-design 2/4 9%), but the path
    /// changes: f18-baseline 2/4 then stopped at 2.0211 and gtm-long 2/4/6 at 3.5421 (a V
    /// step failed after the joint steps) where the default path reaches 2.0240 and 3.5664.
    pub predict_v_target: bool,
    /// Solver settings.
    pub solver: SolverSettings,
}

impl Default for RoaOptions {
    fn default() -> Self {
        RoaOptions {
            degrees: vec![2, 4],
            max_iterations: 100,
            stall_rel_tol: 3e-4,
            warm_start_stall_rel_tol: 1e-3,
            stall_window: 3,
            eps_l1: 1e-6,
            eps_l2: 1e-6,
            gram_margin: 0.0,
            v_step_backoff: 0.25,
            bisect_rel_tol: 2e-3,
            degree_seed: DegreeSeed::Auto,
            s2_extra_degree: None,
            minimal_s2_first: None,
            level_search: LevelSearch::Auto,
            joint_step: JointStep::OnStall,
            joint_handover_rel_tol: 0.03,
            v_param_degree: 0,
            sign_symmetry: true,
            predict_v_target: false,
            solver: SolverSettings::default(),
        }
    }
}

/// The top-degree term `c q` added to a lower-degree V when the next degree starts from
/// it, so that every Gram matrix of the new degree can be strictly positive definite.
/// Written `norm:C`, `power:C`, `fit:C` or `auto` on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum DegreeSeed {
    /// `fit:1e-6` where s2 has its minimal degree (more than
    /// [`super::steps::S2_EXTRA_MAX_STATES`] states, or `s2_extra_degree = Some(0)`);
    /// [`DegreeSeed::Lift`] where s2 has an extra degree and the degree's gamma containment
    /// a Gram block of [`AUTO_LIFT_GRAM`] or more ([`containment_size`]); `power:1` for the
    /// quartic of a robust problem with one V for every parameter value (`v_param_degree`
    /// 0); `norm:1e-4` elsewhere.
    Auto,
    /// `c (z'z)^(d/2)`: the same in every direction.
    Norm(f64),
    /// `c V^(d / deg V)` (for a quadratic V and d = 4, `V^2`): V's own level sets, so that
    /// `V + c V^2` certifies the same set as V at the level `gamma + c gamma^2`.
    Power(f64),
    /// `c q`, q the form most compatible with the field's top-degree terms and the previous
    /// V's multiplier ([`super::steps::top_degree_seed`], one SDP); `Norm` where that does
    /// not apply or fails.
    Fit(f64),
    /// No added term: the degree's first certificate is a V step at the new degree with the
    /// lower degree's multipliers held (the lower V, whose new top-degree part is zero, is
    /// feasible there), then its level searches; `norm:1e-4` where there is no lower
    /// certificate (a `--start` file) or that step fails.
    Lift,
}

impl DegreeSeed {
    /// `Auto` resolved for a problem with `n` states and the given s2 extra degree.
    pub fn resolve(self, n: usize, s2_extra_degree: Option<u32>) -> DegreeSeed {
        match self {
            DegreeSeed::Auto => {
                let extra = s2_extra_degree.unwrap_or_else(|| super::steps::default_s2_extra(n));
                if extra == 0 {
                    DegreeSeed::Fit(1e-6)
                } else {
                    DegreeSeed::Norm(1e-4)
                }
            }
            other => other,
        }
    }

    /// The coefficient `c` (`Auto`: none until resolved).
    pub fn coefficient(self) -> Option<f64> {
        match self {
            DegreeSeed::Auto | DegreeSeed::Lift => None,
            DegreeSeed::Norm(c) | DegreeSeed::Power(c) | DegreeSeed::Fit(c) => Some(c),
        }
    }
}

impl FromStr for DegreeSeed {
    type Err = Error;

    fn from_str(s: &str) -> Result<DegreeSeed, Error> {
        let bad = || Error::InvalidOption {
            option: "--degree-seed (degree_seed)",
            value: s.to_string(),
            expected: "auto, lift, or norm:C, power:C or fit:C with C in [0, 1]",
        };
        match s {
            "auto" => return Ok(DegreeSeed::Auto),
            "lift" => return Ok(DegreeSeed::Lift),
            _ => {}
        }
        let (kind, c) = s.split_once(':').ok_or_else(bad)?;
        let c: f64 = c.parse().map_err(|_| bad())?;
        if !(c.is_finite() && (0.0..=1.0).contains(&c)) {
            return Err(bad());
        }
        match kind {
            "norm" => Ok(DegreeSeed::Norm(c)),
            "power" => Ok(DegreeSeed::Power(c)),
            "fit" => Ok(DegreeSeed::Fit(c)),
            _ => Err(bad()),
        }
    }
}

/// When the V-s iteration replaces its V step by a joint step in V and s2 (see
/// [`super::vstep::joint_candidate`]), which can move along directions the alternation
/// cannot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum JointStep {
    /// Never.
    Off,
    /// Once the alternation slows down (`joint_handover_rel_tol`), until the joint steps
    /// stall or converge; then the alternation again until it stalls.
    OnStall,
    /// From the first iteration (slower than the alternation far from a stall).
    Always,
}

/// How the gamma and beta steps search their level once a certificate is known.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LevelSearch {
    /// [`LevelSearch::Linear`] up to 2 states, [`LevelSearch::Bisection`] above (where the
    /// linear search stalls early).
    Auto,
    /// Bisection with a free multiplier (the seeds' way): about 8 SDPs per step.
    Bisection,
    /// One SDP for the largest level with the known multiplier held, then one feasibility
    /// SDP with a free multiplier at a level part of the way there (to refresh the
    /// multiplier and obtain a checked certificate): 2 SDPs per step.
    Linear,
}

impl LevelSearch {
    /// `Auto` resolved for a problem with `n` states.
    pub fn resolve(self, n: usize) -> LevelSearch {
        match self {
            LevelSearch::Auto if n > 2 => LevelSearch::Bisection,
            LevelSearch::Auto => LevelSearch::Linear,
            other => other,
        }
    }
}

/// The block from which `--minimal-s2-first true` runs the minimal s2 first
/// ([`RoaOptions::minimal_s2_first`], [`containment_size`]): the sextic V of a 4-state model
/// with a quintic field (209, against 125 with the minimal s2), not its quartic (125 against
/// 69). Measured (docs/algorithm.md, "The minimal s2 first"): gtm-long 2/4/6 with it ended at
/// 3.5402 in 46 min, below the default path's 3.5664 (the lifted sextic); from 60 up,
/// gtm-design's quartic took 232 s against 335 s but ended at 1.95698 against 1.95715; on the
/// GTM short period (blocks of 20 against 10) the minimal s2's quartic ended at 0.958 where
/// the quadratic had reached 1.507.
pub const MINIMAL_S2_FIRST_GRAM: usize = 150;

/// The gamma containment's Gram block from which [`DegreeSeed::Auto`] lifts a degree
/// ([`DegreeSeed::Lift`]) where s2 has an extra degree: the sextic of a 4-state model with a
/// quintic field (209), not its quartic (125). Measured on the 2-core machine: the gtm-long
/// sextic starts at beta 3.3405 lifted against 0.498 with `norm:1e-4`, and gtm-long 2/4/6
/// ends at 3.5664 in 24 min (the earlier fixture, minimal s2: 3.5494); lifted, gtm-design 2/4
/// (block 125) ended at 1.95691 against 1.95715 and gtm-sp-cubic N2 2/4/6 (block 20) at
/// 5.73705 against 5.73736.
pub const AUTO_LIFT_GRAM: usize = 150;

/// Highest Lyapunov degree.
pub const MAX_V_DEGREE: u32 = 8;

/// Largest Gram block [`check_program_size`] lets through: beyond it one SDP takes hours
/// and gigabytes (the largest the seeds need is 125).
pub const MAX_GRAM: usize = 400;

/// Most equality rows (coefficients matched) of one SOS constraint [`check_program_size`]
/// lets through (the Schur complement is a dense square of this size).
pub const MAX_ROWS: usize = 8000;

impl RoaOptions {
    /// Checks every option against its range; the error names the command-line flag and
    /// the field.
    pub fn validate(&self) -> Result<(), Error> {
        if self.degrees.is_empty()
            || self
                .degrees
                .iter()
                .any(|d| *d < 2 || d % 2 == 1 || *d > MAX_V_DEGREE)
            || self.degrees.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(Error::InvalidOption {
                option: "--degree (degrees)",
                value: format!("{:?}", self.degrees),
                expected: "even degrees from 2 to 8 in increasing order",
            });
        }
        let count = |option, v: usize, lo: usize, hi: usize, expected| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(Error::InvalidOption {
                    option,
                    value: v.to_string(),
                    expected,
                })
            }
        };
        count(
            "--max-iter (max_iterations)",
            self.max_iterations,
            1,
            100_000,
            "from 1 to 100000",
        )?;
        count("stall_window", self.stall_window, 1, 100, "from 1 to 100")?;
        check_range(
            "--stall-tol (stall_rel_tol)",
            self.stall_rel_tol,
            0.0,
            0.5,
            "in [0, 0.5]",
        )?;
        check_range(
            "warm_start_stall_rel_tol",
            self.warm_start_stall_rel_tol,
            0.0,
            0.5,
            "in [0, 0.5]",
        )?;
        check_range("eps_l1", self.eps_l1, 1e-12, 1e-2, "in [1e-12, 1e-2]")?;
        check_range("eps_l2", self.eps_l2, 1e-12, 1e-2, "in [1e-12, 1e-2]")?;
        check_range("gram_margin", self.gram_margin, 0.0, 1.0, "in [0, 1]")?;
        check_range(
            "--v-step-backoff (v_step_backoff)",
            self.v_step_backoff,
            0.0,
            0.95,
            "in [0, 0.95]",
        )?;
        check_range(
            "--bisect-tol (bisect_rel_tol)",
            self.bisect_rel_tol,
            1e-6,
            0.25,
            "in [1e-6, 0.25] (a relative tolerance)",
        )?;
        if let Some(c) = self.degree_seed.coefficient() {
            check_range(
                "--degree-seed (degree_seed)",
                c,
                0.0,
                1.0,
                "a coefficient in [0, 1]",
            )?;
        }
        check_range(
            "joint_handover_rel_tol",
            self.joint_handover_rel_tol,
            0.0,
            1.0,
            "in [0, 1]",
        )?;
        if let Some(e) = self.s2_extra_degree {
            count(
                "--s2-extra (s2_extra_degree)",
                e as usize,
                0,
                8,
                "from 0 to 8",
            )?;
        }
        count(
            "--param-degree (v_param_degree)",
            self.v_param_degree as usize,
            0,
            2,
            "0, 1 or 2",
        )?;
        self.solver.validate()
    }
}

impl SolverSettings {
    /// Checks the solver options against their ranges.
    pub fn validate(&self) -> Result<(), Error> {
        if !(1..=10_000).contains(&self.max_iter) {
            return Err(Error::InvalidOption {
                option: "--solver-max-iter (solver.max_iter)",
                value: self.max_iter.to_string(),
                expected: "from 1 to 10000",
            });
        }
        check_range(
            "--solver-tol (solver.tolerance)",
            self.tolerance,
            1e-14,
            1e-3,
            "in [1e-14, 1e-3]",
        )?;
        for (option, value) in [
            ("solver.target_tolerance", self.target_tolerance),
            ("solver.candidate_tolerance", self.candidate_tolerance),
        ] {
            check_range(option, value, 1e-14, 1e-3, "in [1e-14, 1e-3]")?;
        }
        if self.threads > 256 {
            return Err(Error::InvalidOption {
                option: "--solver-threads (solver.threads)",
                value: self.threads.to_string(),
                expected: "from 0 (automatic) to 256",
            });
        }
        check_range(
            "solver.time_limit",
            self.time_limit,
            1e-3,
            1e7,
            "in [0.001, 1e7] seconds",
        )
    }
}

/// `C(m + k, k)`, the number of monomials of degree at most `k` in `m` variables,
/// saturating at `usize::MAX`.
fn monomials_up_to(m: usize, k: usize) -> usize {
    let mut c: u128 = 1;
    for i in 1..=k as u128 {
        c = c.saturating_mul(m as u128 + i) / i;
        if c > usize::MAX as u128 {
            return usize::MAX;
        }
    }
    c as usize
}

/// The size of the largest SOS constraint the iteration will solve, from degrees alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProgramSize {
    /// The Lyapunov degree with the largest program.
    pub degree: u32,
    /// Gram block of the gamma containment (an upper bound: monomials up to half its
    /// degree).
    pub gram: usize,
    /// Coefficients it matches (equality rows, an upper bound).
    pub rows: usize,
}

/// The gamma containment's size at V degree `d` with s2 of extra degree `extra` (applied
/// above degree 2), from the degrees alone: a Gram block of every monomial up to half its
/// degree `max(deg s2 + d, d - 1 + deg f)` but the constant, a row for every coefficient.
pub fn containment_size(
    prob: &super::Problem,
    d: u32,
    extra: u32,
    opt: &RoaOptions,
) -> ProgramSize {
    let nv = prob.nvars();
    let deg_f = prob.field_degree() as i64;
    let (d, extra) = (d as i64, extra as i64);
    let vdot = d - 1 + deg_f;
    let even = |x: i64| x + x.rem_euclid(2);
    let s2 = even(vdot - d).max(2) + if d > 2 { extra } else { 0 };
    let h = (s2 + d).max(vdot) + (opt.v_param_degree as i64);
    let half = ((h + 1) / 2) as usize;
    ProgramSize {
        degree: d as u32,
        gram: monomials_up_to(nv, half).saturating_sub(1),
        rows: monomials_up_to(nv, h as usize),
    }
}

/// The largest gamma containment of the run `opt` describes on `prob`
/// (`s2 (V - gamma) - Vdot - l2`, whose degree is `max(deg s2 + deg V, deg V - 1 + deg f)`),
/// or [`Error::ProgramTooLarge`] when it exceeds [`MAX_GRAM`] or [`MAX_ROWS`], with what
/// would make it smaller. Computed from counts, without building anything, so it answers at
/// once.
pub fn check_program_size(prob: &super::Problem, opt: &RoaOptions) -> Result<ProgramSize, Error> {
    let deg_f = prob.field_degree();
    let extra = opt
        .s2_extra_degree
        .unwrap_or(super::steps::default_s2_extra(prob.n));
    let mut largest = ProgramSize {
        degree: 0,
        gram: 0,
        rows: 0,
    };
    for &d in &opt.degrees {
        let size = containment_size(prob, d, extra, opt);
        if size.gram > largest.gram {
            largest = size;
        }
    }
    if largest.gram > MAX_GRAM || largest.rows > MAX_ROWS {
        return Err(Error::ProgramTooLarge(format!(
            "at degree {} the gamma containment would have a Gram block of up to {} and {} equality rows (limits {MAX_GRAM} and {MAX_ROWS}): {} states, a field of degree {deg_f}, s2 extra degree {extra}; lower --degree or --s2-extra, or fit a field of lower degree",
            largest.degree, largest.gram, largest.rows, prob.n
        )));
    }
    Ok(largest)
}

/// The degrees 2, 4, ..., `d` (`--degree D`).
pub fn degrees_up_to(d: u32) -> Result<Vec<u32>, Error> {
    if !(2..=MAX_V_DEGREE).contains(&d) || d % 2 == 1 {
        return Err(Error::InvalidOption {
            option: "--degree (degree)",
            value: d.to_string(),
            expected: "an even number from 2 to 8",
        });
    }
    Ok((1..=d / 2).map(|k| 2 * k).collect())
}

impl RoaOptions {
    /// The defaults with `overrides` applied and validated: what a front end other than the
    /// command line (the Python interface, a JSON configuration) passes as named options.
    /// Keys are the fields of [`RoaOptions`] (`solver` a table of [`SolverSettings`]
    /// fields), plus `degree` (`D` for `degrees = [2, 4, ..., D]`, as `--degree`); enum
    /// values are written as on the command line (`"bisection"`, `"on-stall"`, `"csdp"`,
    /// `"norm:1e-4"`). An unknown key is an error that lists the known ones.
    pub fn from_overrides(
        overrides: &serde_json::Map<String, serde_json::Value>,
    ) -> Result<RoaOptions, Error> {
        use serde_json::Value;
        let defaults =
            serde_json::to_value(RoaOptions::default()).map_err(|e| Error::Other(e.to_string()))?;
        let Value::Object(mut merged) = defaults else {
            return Err(Error::Other("options do not serialise to a table".into()));
        };
        let known = |table: &serde_json::Map<String, Value>, extra: &[&str]| {
            let mut k: Vec<String> = table.keys().cloned().collect();
            k.extend(extra.iter().map(|s| s.to_string()));
            k.sort();
            k.join(", ")
        };
        let mut degree_seed = None;
        for (key, value) in overrides {
            match (key.as_str(), value) {
                ("degree", v) => {
                    let d = v
                        .as_u64()
                        .and_then(|d| u32::try_from(d).ok())
                        .ok_or_else(|| Error::InvalidOption {
                            option: "degree",
                            value: v.to_string(),
                            expected: "an even number from 2 to 8",
                        })?;
                    let degrees = degrees_up_to(d)?;
                    merged.insert("degrees".into(), serde_json::json!(degrees));
                }
                ("degree_seed", Value::String(s)) => degree_seed = Some(s.parse::<DegreeSeed>()?),
                ("solver", Value::Object(table)) => {
                    let Some(Value::Object(solver)) = merged.get_mut("solver") else {
                        return Err(Error::Other("solver settings missing".into()));
                    };
                    for (k, v) in table {
                        if !solver.contains_key(k) {
                            return Err(Error::Other(format!(
                                "unknown solver option '{k}' (solver options: {})",
                                known(solver, &[])
                            )));
                        }
                        solver.insert(k.clone(), v.clone());
                    }
                }
                (k, v) => {
                    if !merged.contains_key(k) {
                        return Err(Error::Other(format!(
                            "unknown option '{k}' (options: {})",
                            known(&merged, &["degree"])
                        )));
                    }
                    merged.insert(k.to_string(), v.clone());
                }
            }
        }
        let mut opt: RoaOptions = match serde_json::from_value(Value::Object(merged.clone())) {
            Ok(o) => o,
            Err(e) => {
                // Name the option at fault: the first one that fails alone.
                let at_fault = overrides.keys().find(|k| {
                    let mut one = serde_json::to_value(RoaOptions::default()).unwrap_or_default();
                    if let (Value::Object(t), Some(v)) = (&mut one, merged.get(k.as_str())) {
                        t.insert(k.to_string(), v.clone());
                    }
                    serde_json::from_value::<RoaOptions>(one).is_err()
                });
                return Err(Error::Other(match at_fault {
                    Some(k) => format!("option '{k}': {e}"),
                    None => format!("options: {e}"),
                }));
            }
        };
        if let Some(seed) = degree_seed {
            opt.degree_seed = seed;
        }
        opt.validate()?;
        Ok(opt)
    }
}
