//! What a certification returns: the certified result, its history, its statistics.

use super::problem::Problem;
use super::steps::{BetaCert, GammaCert};
use roaguard_models::Poly;
use roaguard_shared::ConstraintMargin;
use serde::Serialize;

/// One V-s iteration, for the history.
#[derive(Clone, Debug, Serialize)]
pub struct IterationRecord {
    /// Lyapunov degree.
    pub degree: u32,
    /// Iteration within the degree (0: the starting V).
    pub iteration: usize,
    /// gamma of the (normalised) V.
    pub gamma: f64,
    /// Certified beta after this iteration.
    pub beta: f64,
    /// Best certified beta so far.
    pub best_beta: f64,
    /// Wall time of the gamma step (s).
    pub t_gamma_s: f64,
    /// Wall time of the beta step (s).
    pub t_beta_s: f64,
    /// Wall time of the V step (s), or of the joint candidate's SDPs.
    pub t_v_s: f64,
    /// Whether V came from a joint V-s2 step ([`super::JointStep`]) instead of the V step.
    pub joint: bool,
    /// SDPs solved in this iteration.
    pub solves: usize,
    /// Largest Gram block in this iteration.
    pub max_gram: usize,
    /// Most equality rows of one SDP in this iteration.
    #[serde(default)]
    pub max_rows: usize,
    /// Whether the degree ran with its minimal s2 here, before the extra degree
    /// ([`super::RoaOptions::minimal_s2_first`]).
    #[serde(default)]
    pub minimal_s2: bool,
}

/// `degree D`, or `degree D (minimal s2)` for a degree's stretch before its s2 gets the
/// extra degree ([`super::RoaOptions::minimal_s2_first`]).
pub fn stretch_name(degree: u32, minimal_s2: bool) -> String {
    if minimal_s2 {
        format!("degree {degree} (minimal s2)")
    } else {
        format!("degree {degree}")
    }
}

/// A certified result in the scaled coordinates of its own [`Problem`].
#[derive(Clone, Debug)]
pub struct Certified {
    /// The coordinates the certificate is written in (`z = T x`, `p = s z'z`).
    pub problem: Problem,
    /// Lyapunov degree.
    pub degree: u32,
    /// V in `z`.
    pub v: Poly,
    /// Certified gamma-step solution.
    pub gamma: GammaCert,
    /// Certified beta-step solution.
    pub beta: BetaCert,
    /// Check of `V - l1 in SOS`.
    pub positivity: ConstraintMargin,
}

impl Certified {
    /// Whether every SOS condition passed its post-solve check (positivity, gamma and beta
    /// containment).
    pub fn passes_checks(&self) -> bool {
        self.positivity.passes()
            && self.gamma.margin.passes()
            && self.gamma.side.iter().all(|c| c.margin.passes())
            && self.beta.margin.passes()
    }

    /// Certified level of `p(x) = x'Nx` in model units (`s * beta_z`).
    pub fn beta_model(&self) -> f64 {
        self.beta.beta * self.problem.scale
    }
}

/// The result of [`super::certify`].
#[derive(Clone, Debug)]
pub struct RoaResult {
    /// The best certified result (every SOS condition checked), if any.
    pub best: Option<Certified>,
    /// beta from the linearisation's Lyapunov function (`A'P + PA = -I` in model
    /// coordinates), if certified.
    pub beta_lin: Option<f64>,
    /// gamma of V_LIN (scaled to a largest coefficient of 1, in the scaled coordinates).
    pub gamma_lin: Option<f64>,
    /// Iteration history.
    pub history: Vec<IterationRecord>,
    /// SDPs solved in total.
    pub solves: usize,
    /// Wall time inside the SDP solver, summed over the solves (s; solves on two threads
    /// at once both count).
    pub solver_s: f64,
    /// Level probes solved speculatively beside another (their SDPs are in `solves`).
    pub speculative: usize,
    /// Solver panics contained.
    pub panics: usize,
    /// Wall time (s).
    pub wall_s: f64,
    /// Why each degree stopped, in order.
    pub stops: Vec<DegreeStop>,
}

/// Why a degree's V-s iteration stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// beta grew by less than `stall_rel_tol` over `stall_window` iterations.
    Converged,
    /// `max_iterations` ran out (beta may still be growing: see [`DegreeStop::growth`]).
    IterationLimit,
    /// No step could improve on the current certificate (every retry failed).
    StepFailed,
    /// The degree's first certificate could not be found (later degrees are not run).
    NoFirstCertificate,
    /// The progress callback asked the run to stop (Ctrl-C in the Python interface); later
    /// degrees are not run, and the best certificate so far is the result.
    Interrupted,
}

/// What a progress callback returns: `()` to go on, or a [`std::ops::ControlFlow`] whose
/// `Break` stops the run after the iteration just reported ([`StopReason::Interrupted`]).
pub trait Proceed {
    /// Whether the run stops here.
    fn stops(self) -> bool;
}

impl Proceed for () {
    fn stops(self) -> bool {
        false
    }
}

impl Proceed for std::ops::ControlFlow<()> {
    fn stops(self) -> bool {
        self.is_break()
    }
}

/// How one degree ended.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct DegreeStop {
    /// The Lyapunov degree.
    pub degree: u32,
    /// Why it stopped.
    pub reason: StopReason,
    /// The best beta at this degree (model units; 0 when none).
    pub beta: f64,
    /// beta's relative growth over the last `stall_window` iterations, when that many ran.
    pub growth: Option<f64>,
    /// Whether this was the degree's stretch with the minimal s2, which only starts the
    /// stretch with the extra degree ([`super::RoaOptions::minimal_s2_first`]).
    pub minimal_s2: bool,
}

impl DegreeStop {
    /// A record.
    pub fn new(degree: u32, reason: StopReason, beta: f64, growth: Option<f64>) -> DegreeStop {
        DegreeStop {
            degree,
            reason,
            beta,
            growth,
            minimal_s2: false,
        }
    }

    /// Whether a limit stopped the degree while beta was still growing by more than the
    /// convergence tolerance `stall_rel_tol`.
    pub fn cut_short(&self, stall_rel_tol: f64) -> bool {
        self.reason == StopReason::IterationLimit && self.growth.is_none_or(|g| g >= stall_rel_tol)
    }

    /// Whether no further step certified while beta was still growing by `stall_rel_tol` or
    /// more over the last iterations: the degree had not converged, and a run resumed from
    /// its certificate (which certifies V afresh) may go further.
    pub fn failed_while_growing(&self, stall_rel_tol: f64) -> bool {
        self.reason == StopReason::StepFailed && self.growth.is_some_and(|g| g >= stall_rel_tol)
    }
}

#[cfg(test)]
mod tests {
    use super::{DegreeStop, StopReason};

    #[test]
    fn a_stop_is_cut_short_or_failed_while_growing_only_above_the_tolerance() {
        let tol = 3e-4;
        let stop = |reason, growth| DegreeStop::new(6, reason, 3.56643, growth);
        // The gtm-long sextic's stop: its V step failed with beta 0.55% up over 3 iterations.
        let failed = stop(StopReason::StepFailed, Some(5.5e-3));
        assert!(failed.failed_while_growing(tol) && !failed.cut_short(tol));
        let limit = stop(StopReason::IterationLimit, Some(5.5e-3));
        assert!(limit.cut_short(tol) && !limit.failed_while_growing(tol));
        // Below the tolerance, or too few iterations to tell: a failure is not flagged.
        assert!(!stop(StopReason::StepFailed, Some(1e-4)).failed_while_growing(tol));
        assert!(!stop(StopReason::StepFailed, None).failed_while_growing(tol));
        assert!(!stop(StopReason::Converged, Some(5.5e-3)).failed_while_growing(tol));
    }
}
