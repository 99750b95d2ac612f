//! The V step (000 Sec 3): a new V for the multipliers the gamma and beta steps found, at a
//! larger beta; and the joint V-s2 candidate (the gamma containment's bilinear term
//! linearised), which moves where the alternation stalls.

use super::options::RoaOptions;
use super::problem::Problem;
use super::steps::*;
use crate::sos::{AffExpr, AffPoly, Margin, SosProgram};
use roaguard_models::{Mono, Poly};
use roaguard_shared::ConstraintMargin;

/// A containment the V step keeps: `{p <= beta * scale} ⊂ {V <= gamma}`, proved with the
/// multiplier `s1` held. `beta` is the V step's common level; a single shape has `scale =
/// 1`, the union method (seed 002) one containment per shape function with `scale` its
/// last certified level, so that `beta` is their common growth factor.
#[derive(Clone, Copy, Debug)]
pub struct Containment<'a> {
    /// The shape function, in `z`.
    pub p: &'a Poly,
    /// Its beta-step multiplier.
    pub s1: &'a Poly,
    /// Its level per unit of `beta`.
    pub scale: f64,
}

/// A checked V-step solution: the new V certifies `beta` with the old multipliers.
#[derive(Clone, Debug)]
pub struct VStep {
    /// The new V.
    pub v: Poly,
    /// The level of the new V that the old multipliers prove: the old level, or a decision
    /// of the V step when [`gamma_free`].
    pub gamma: f64,
    /// The beta it certifies with the old s1 (the common factor for several containments).
    pub beta: f64,
    /// Check of `V - l1 in SOS`.
    pub positivity: ConstraintMargin,
    /// Check of the gamma containment with the old s2.
    pub gamma_margin: ConstraintMargin,
    /// Check of each side-constraint containment with its old multiplier.
    pub side_margins: Vec<ConstraintMargin>,
    /// Check of each beta containment with its old s1, in the order given.
    pub beta_margins: Vec<ConstraintMargin>,
    /// The common Gram margin the solve kept (`Q >= margin I` on every block of the
    /// program, before the check): where the next V step aims ([`v_step`]).
    pub margin: f64,
    /// The frontier's relative reach `beta* / beta_prev - 1` that the two-solve step's first
    /// solve measured, when it ran (`None` for a one-solve step or a predicted target):
    /// where later V steps aim without that solve ([`v_step`]'s `reach_hint`).
    pub reach: Option<f64>,
}

/// The held polynomials of a V-step program: `extra`, each containment's shape and
/// multiplier, and the side-constraint multipliers of `gc` (for [`symmetric_program`]).
fn held_data<'a>(
    extra: &[&'a Poly],
    contain: &[Containment<'a>],
    gc: &'a GammaCert,
) -> Vec<&'a Poly> {
    let mut data = extra.to_vec();
    data.extend(contain.iter().flat_map(|c| [c.p, c.s1]));
    data.extend(gc.side.iter().map(|c| &c.s));
    data
}

/// Whether the V step frees the level gamma: exactly when every beta multiplier s1 is a
/// constant c (a quadratic V). Then the beta constraint's constant term is `gamma - c beta`,
/// and with gamma held the V step cannot move beta past `gamma / c`, the old beta: it would
/// only re-centre V. With a non-constant s1 that bound is gone, and holding gamma does
/// better over a whole run (the gamma step raises it between V steps).
fn gamma_free(contain: &[Containment<'_>]) -> bool {
    contain.iter().all(|c| c.s1.degree() == 0)
}

/// The V step: with the multipliers `s1` (of each containment) and `s2` held, find a new V
/// (degree `degree`, no constant or linear part) that maximises beta subject to all the SOS
/// conditions, and with it the level gamma when the s1 are constants ([`gamma_free`]).
///
/// The V step's feasible set trades beta against the common Gram margin `t` (`Q >= t I` on
/// every block): a concave frontier from the previous beta (largest margin) to beta* (margin
/// 0). Any point of it with a positive margin is a valid step. With `margin_hint` (the
/// margin the previous V step kept) one SDP finds the largest beta at that margin; it is
/// kept if it passes the post-solve check and beats `beta_prev` by more than the level
/// search's tolerance (by less, it is kept only if the two solves below do no better).
/// Otherwise, or without a hint, two SDPs: the first finds beta*, the
/// second fixes beta between the previous beta and beta* and maximises `t` (`t <= 1`), so
/// that the new V is strictly inside every constraint and passes the post-solve check. If
/// the second fails, it is retried nearer the previous beta ([`v_step_targets`]), at most
/// twice; if only the previous beta passes, once more where the margins' chord says it
/// still should ([`chord_target`]). With `reach_hint`, a predicted reach `r` of the frontier
/// (`beta* ~ beta_prev (1 + r)`, from the reach earlier steps measured), the two solves
/// start with the second one at the target that prediction places, and run the first only
/// when that fails: one SDP instead of two while the prediction holds. Returns the new V and
/// its beta, or `None` when every try failed.
#[allow(clippy::too_many_arguments)]
pub fn v_step(
    prob: &Problem,
    degree: u32,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    beta_prev: f64,
    margin_hint: Option<f64>,
    reach_hint: Option<f64>,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<VStep> {
    // The one-solve step, when it gains less than the tolerance: kept in case the two
    // solves do no better (near convergence they can fail where it passed).
    let mut small_gain = None;
    if let Some(margin) = margin_hint.filter(|m| m.is_finite() && *m > 0.0) {
        let goal = Objective::Beta { margin };
        let one = v_step_solve(prob, degree, contain, gc, goal, opt, stats).0;
        log::debug!(
            "v_step at margin {margin}: beta {:?} (previous {beta_prev})",
            one.as_ref().map(|vs| vs.beta)
        );
        match one {
            Some(vs) if vs.beta > beta_prev * (1.0 + opt.bisect_rel_tol) => return Some(vs),
            Some(vs) if vs.beta > beta_prev => small_gain = Some(vs),
            _ => {}
        }
    }
    let two = two_solve_v_step(prob, degree, contain, gc, beta_prev, reach_hint, opt, stats);
    match (two, small_gain) {
        (Some(two), Some(one)) => Some(if one.beta > two.beta { one } else { two }),
        (two, one) => two.or(one),
    }
}

/// The two-solve V step of [`v_step`]: beta*, then the largest margin part of the way back;
/// with `reach_hint`, first the second solve alone at the target the predicted beta* places.
#[allow(clippy::too_many_arguments)]
fn two_solve_v_step(
    prob: &Problem,
    degree: u32,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    beta_prev: f64,
    reach_hint: Option<f64>,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<VStep> {
    let debug = log::log_enabled!(log::Level::Debug);
    // The nearest failed try with a solved (negative) margin, for the chord below.
    let mut nearest_failure: Option<(f64, f64)> = None;
    if let Some(r) = reach_hint.filter(|r| r.is_finite() && *r > 0.0) {
        let b = beta_prev * (1.0 + (1.0 - opt.v_step_backoff) * r);
        let goal = Objective::Margin { beta: b };
        match v_step_solve(prob, degree, contain, gc, goal, opt, stats) {
            (Some(vs), _) => {
                log::debug!("v_step at the predicted target {b} (reach {r}) passed");
                return Some(vs);
            }
            (None, t) => {
                log::debug!("v_step at the predicted target {b} (reach {r}) failed");
                nearest_failure = t.filter(|t| t.is_finite()).map(|t| (b, t));
            }
        }
    }
    // Phase 1: beta* with plain PSD Gram matrices.
    let goal = Objective::Beta {
        margin: opt.gram_margin,
    };
    let VStepProgram { prog, beta, .. } = v_step_program(prob, degree, contain, gc, opt, goal);
    let (out, size, secs) = prog.solve(&opt.solver.for_target());
    stats.record(&out, &size, secs);
    if debug && out.solution().is_none() {
        log::debug!("v_step phase 1 failed: {out:?}");
    }
    let b_star = out.solution().map(|y| y[beta]);
    let reach = b_star
        .map(|bs| bs / beta_prev - 1.0)
        .filter(|r| r.is_finite() && *r > 0.0);
    // Phase 2: beta fixed part of the way back towards the previous (strictly feasible)
    // beta, maximise the Gram margin. By concavity of lambda_min the margin there is at
    // least `v_step_backoff` times the previous one. If that solve or its check fails, back
    // off further, down to the previous beta itself (where the old V is strictly feasible,
    // so the step can at least re-centre V); if phase 1 failed, go there directly.
    let mut recentred = None;
    for b in v_step_targets(b_star, beta_prev, opt.v_step_backoff) {
        match v_step_solve(
            prob,
            degree,
            contain,
            gc,
            Objective::Margin { beta: b },
            opt,
            stats,
        ) {
            (Some(vs), t0) if b == beta_prev => {
                recentred = Some((vs, t0));
                break;
            }
            (Some(vs), _) => return Some(VStep { reach, ..vs }),
            (None, t) => {
                nearest_failure = t
                    .filter(|t| t.is_finite())
                    .map(|t| (b, t))
                    .or(nearest_failure);
                if debug {
                    log::debug!(
                        "v_step at beta {b} failed (beta* {b_star:?}, previous {beta_prev})"
                    );
                }
            }
        }
    }
    // Only re-centred. If a try above failed with a solved margin, the margin at fixed beta
    // is concave in beta, so it stays positive up to where the chord from here to that try
    // crosses zero: try once a bit short of that.
    let (vs, t0) = recentred?;
    let chord = t0
        .zip(nearest_failure)
        .and_then(|(t0, (b1, t1))| chord_target(beta_prev, t0, b1, t1));
    if let Some(bc) = chord {
        let goal = Objective::Margin { beta: bc };
        if let (Some(better), _) = v_step_solve(prob, degree, contain, gc, goal, opt, stats) {
            return Some(VStep { reach, ..better });
        }
        if debug {
            log::debug!("v_step at the chord target {bc} failed too");
        }
    }
    Some(VStep { reach, ..vs })
}

/// `V - l1 in SOS` on the parameter box, for a decision V.
pub(super) fn require_positive_v(
    prob: &Problem,
    prog: &mut SosProgram,
    v: &AffPoly,
    margin: Margin,
    opt: &RoaOptions,
) -> OnBox {
    let h = v.sub(&AffPoly::from_poly(&prob.norm_squared(opt.eps_l1)));
    require_on_box(prob, prog, "positivity", h, margin, true, opt)
}

/// `(gamma - V) + (p - beta scale) s1` with `c`'s s1 held, for a decision V and the
/// decision variable `beta` (gamma an affine expression).
pub(super) fn beta_containment(
    v: &AffPoly,
    gamma: &AffExpr,
    c: &Containment<'_>,
    beta: usize,
) -> AffPoly {
    let mut h = v.scale(-1.0).add(&AffPoly::from_poly(&(c.s1 * c.p)));
    h.add_term(Mono::ONE, gamma, 1.0);
    h.add_var_times(beta, c.s1, -c.scale);
    h
}

/// A joint V and s2 step, the V step's alternative once the alternation slows down: V and the
/// gamma-step multiplier s2 move together, with the bilinear term of the gamma containment
/// linearised at the current `(v0, s2_0)`: `V s2 ~ V s2_0 + v0 s2 - v0 s2_0`. Every
/// coefficient of s2 stays within `radius` times s2_0's largest (a trust region, so that the
/// dropped term `(V - v0)(s2 - s2_0)` stays small), the s1 are held, gamma is held, and
/// beta is maximised (one SDP).
///
/// The result is only a candidate: the linearised containment proves nothing about the
/// exact one. The caller certifies V from scratch (fresh gamma and beta steps) before it
/// uses it. Returns the candidate V and the beta of the linearised program.
#[allow(clippy::too_many_arguments)]
pub fn joint_candidate(
    prob: &Problem,
    degree: u32,
    v0: &Poly,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    radius: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<(Poly, f64)> {
    let s2_0 = &gc.s2;
    let gamma = gc.gamma;
    let mut prog = symmetric_program(prob, &held_data(&[v0, s2_0], contain, gc), opt);
    let v = prog.new_free_poly(&prog.invariant_monomials(&v_basis(prob, degree, opt)));
    let beta = prog.new_scalar();
    let margin = Margin::Fixed(opt.gram_margin);
    let (s2, _) = prog.new_sos_poly(s2_basis(prob, degree, s2_extra(prob, opt)), margin);
    let r = radius * s2_0.terms().map(|(_, c)| c.abs()).fold(0.0, f64::max);
    for (m, e) in s2.terms() {
        // |e - c0| <= r
        let c0 = s2_0.coeff(*m);
        let mut below = AffExpr::constant(c0 + r);
        below.add_scaled(e, -1.0);
        let mut above = e.clone();
        above.constant += r - c0;
        prog.require_nonnegative(below);
        prog.require_nonnegative(above);
    }
    require_positive_v(prob, &mut prog, &v, margin, opt);
    // V s2_0 + (v0 - gamma) s2 - v0 s2_0 - Vdot - l2 in SOS
    let fixed = &(v0 * s2_0) + &prob.norm_squared(opt.eps_l2);
    let h2 = v
        .mul_poly(s2_0)
        .add(&s2.mul_poly(&v0.add_const(-gamma)))
        .sub(&v.lie_derivative(&prob.f))
        .sub(&AffPoly::from_poly(&fixed));
    require_on_box(prob, &mut prog, "gamma containment", h2, margin, true, opt);
    for c in contain {
        let h3 = beta_containment(&v, &AffExpr::constant(gamma), c, beta);
        require_on_box(prob, &mut prog, "beta containment", h3, margin, false, opt);
    }
    for (g, sc) in prob.side.iter().zip(&gc.side) {
        let h4 = AffPoly::from_poly(&(g - &(&sc.s * &(-v0).add_const(gamma))))
            .add(&v.sub(&AffPoly::from_poly(v0)).mul_poly(&sc.s));
        prog.require_sos("side constraint", h4, margin);
    }
    prog.minimize(AffExpr::var(beta, -1.0));
    let (out, size, secs) = prog.solve(&opt.solver);
    stats.record(&out, &size, secs);
    if log::log_enabled!(log::Level::Debug) && out.solution().is_none() {
        log::debug!("joint step failed: {out:?}");
    }
    let y = out.solution()?;
    let b = y[beta];
    (b.is_finite() && b > 0.0).then(|| (v.eval_decision(y), b))
}

/// The fraction of the way to the chord's zero that [`chord_target`] goes (a safety factor
/// against the solver's inaccuracy in the two margins).
const CHORD_SAFETY: f64 = 0.8;

/// The beta at which [`v_step`] tries once more after it could only re-centre V: with margin
/// `t0 > 0` solved at `beta_prev` and `t1 < 0` at a failed `b1 > beta_prev`, the chord between
/// them crosses zero at `beta_prev + (b1 - beta_prev) t0 / (t0 - t1)`; return
/// [`CHORD_SAFETY`] of the way there. The largest common Gram margin at a fixed beta is
/// concave in beta (the V step's feasible set is convex in V, beta and t), so it lies above
/// the chord and is at least `(1 - CHORD_SAFETY) t0 > 0` there. `None` when the signs or the
/// order do not fit.
fn chord_target(beta_prev: f64, t0: f64, b1: f64, t1: f64) -> Option<f64> {
    (t0 > 0.0 && t1 < 0.0 && b1 > beta_prev && t0.is_finite() && t1.is_finite())
        .then(|| beta_prev + CHORD_SAFETY * (b1 - beta_prev) * t0 / (t0 - t1))
}

/// The betas at which [`v_step`]'s second phase is tried, in order: `backoff` of the way back
/// from `b_star` to `beta_prev`, then half-way between that and `beta_prev`, then `beta_prev`.
/// Only `beta_prev` when phase 1 gave nothing above it.
fn v_step_targets(b_star: Option<f64>, beta_prev: f64, backoff: f64) -> Vec<f64> {
    match b_star {
        Some(bs) if bs.is_finite() && bs > beta_prev => {
            let first = bs - backoff * (bs - beta_prev);
            vec![first, 0.5 * (first + beta_prev), beta_prev]
        }
        _ => vec![beta_prev],
    }
}

/// One checked V-step solve at the candidate tolerance: phase 2 of [`v_step`]
/// ([`Objective::Margin`]: beta fixed, the common Gram margin maximised) or its one-solve
/// path ([`Objective::Beta`] with a positive margin), then a check of every constraint with
/// the numeric V. Returns the step (`None` if the solve or a check fails) and the solved
/// margin `t` of a margin objective (`None` if the solve failed or there is none).
fn v_step_solve(
    prob: &Problem,
    degree: u32,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    goal: Objective,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> (Option<VStep>, Option<f64>) {
    let debug = log::log_enabled!(log::Level::Debug);
    let s2 = &gc.s2;
    let VStepProgram {
        prog,
        v,
        beta: beta_var,
        gamma: gamma_var,
        t,
        cons,
    } = v_step_program(prob, degree, contain, gc, opt, goal);
    let mut settings = opt.solver.for_candidate();
    if let Objective::Beta { margin } = goal {
        settings.tolerance = margin_solve_tolerance(margin, settings.tolerance);
    }
    let (out, size, secs) = prog.solve(&settings);
    stats.record(&out, &size, secs);
    if debug && out.solution().is_none() {
        log::debug!("v_step solve for {goal:?} failed: {out:?}");
    }
    let Some(y) = out.solution() else {
        return (None, None);
    };
    let t_solved = t.map(|t| y[t]);
    let (b, margin) = match goal {
        Objective::Margin { beta } => (beta, t_solved.unwrap_or(0.0)),
        Objective::Beta { margin } => (y[beta_var], margin),
    };
    let vn = v.eval_decision(y);
    let gamma = y[gamma_var];
    if !(gamma.is_finite() && gamma > 0.0) {
        return (None, t_solved);
    }
    // Check all three with the numeric V (and the numeric parameter-box multipliers) before
    // accepting it.
    let check = |k: usize, p: &Poly| cons[k].check(prob, &prog, p, y);
    let p1 = &vn - &prob.norm_squared(opt.eps_l1);
    let p2 = &(&(&(&vn * s2) - &s2.scale(gamma)) - &vn.lie_derivative(&prob.f))
        - &prob.norm_squared(opt.eps_l2);
    let m1 = check(0, &p1);
    let m2 = check(1, &p2);
    let m3: Vec<ConstraintMargin> = contain
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let p3 = (-&vn).add_const(gamma) + &(c.s1 * &c.p.add_const(-b * c.scale));
            check(2 + k, &p3)
        })
        .collect();
    let m4: Vec<ConstraintMargin> = prob
        .side
        .iter()
        .zip(&gc.side)
        .enumerate()
        .map(|(k, (g, sc))| {
            let p4 = g - &(&sc.s * &(-&vn).add_const(gamma));
            check(2 + contain.len() + k, &p4)
        })
        .collect();
    let ok = m1.passes()
        && m2.passes()
        && m3.iter().all(|m| m.passes())
        && m4.iter().all(|m| m.passes());
    if debug {
        log::debug!("v_step at beta {b}: t {margin} checks {m1:?} {m2:?} {m3:?}");
    }
    let step = (ok && b.is_finite() && b > 0.0).then_some(VStep {
        v: vn,
        gamma,
        beta: b,
        positivity: m1,
        gamma_margin: m2,
        side_margins: m4,
        beta_margins: m3,
        margin,
        reach: None,
    });
    (step, t_solved)
}

/// The V-step program and the handles of its decisions.
struct VStepProgram {
    prog: SosProgram,
    /// V.
    v: AffPoly,
    /// beta (fixed by an equality when the program fixes it).
    beta: usize,
    /// gamma (held by an equality unless [`gamma_free`]).
    gamma: usize,
    /// The common Gram margin, when maximised.
    t: Option<usize>,
    /// The constraints: positivity, gamma containment, each beta containment, each side
    /// constraint.
    cons: Vec<OnBox>,
}

/// The solver tolerance of a one-solve V step at Gram margin `margin`: `margin` times
/// [`MARGIN_TOLERANCE_RATIO`], between `candidate` (the phase-2 tolerance) and
/// [`MARGIN_TOLERANCE_MAX`]. Every Gram matrix is kept `>= margin I` exactly by the
/// interior-point iterates; what the tolerance bounds is the coefficient residual, which
/// the post-solve check needs well below `margin / basis size`.
fn margin_solve_tolerance(margin: f64, candidate: f64) -> f64 {
    (margin * MARGIN_TOLERANCE_RATIO).clamp(candidate, MARGIN_TOLERANCE_MAX.max(candidate))
}

/// See [`margin_solve_tolerance`].
const MARGIN_TOLERANCE_RATIO: f64 = 1e-3;

/// See [`margin_solve_tolerance`]. On the gtm-design quartic (margins 2e-4 to 2e-3) the
/// one-solve V step took 42-50 interior-point iterations at 1e-7 against 80 at 1e-9, with
/// the same beta to four digits.
const MARGIN_TOLERANCE_MAX: f64 = 1e-7;

/// What a V-step program optimises.
#[derive(Clone, Copy, Debug)]
enum Objective {
    /// Maximise beta with every Gram matrix `>= margin I`.
    Beta { margin: f64 },
    /// Fix beta and maximise the common Gram margin `t`.
    Margin { beta: f64 },
}

/// Builds the V-step program for `goal` ([`Objective`]). The
/// multipliers s1 and s2 are held. Gamma is held at the old level
/// unless [`gamma_free`]; then it is free, at most `V_STEP_GAMMA_GROWTH` times the old
/// one (a guard against an unbounded step; V is renormalised afterwards).
fn v_step_program(
    prob: &Problem,
    degree: u32,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    opt: &RoaOptions,
    goal: Objective,
) -> VStepProgram {
    let s2 = &gc.s2;
    let mut prog = symmetric_program(prob, &held_data(&[s2], contain, gc), opt);
    let v = prog.new_free_poly(&prog.invariant_monomials(&v_basis(prob, degree, opt)));
    let beta = prog.new_scalar();
    let gamma = prog.new_scalar();
    if gamma_free(contain) {
        let mut cap = AffExpr::var(gamma, -1.0);
        cap.constant = V_STEP_GAMMA_GROWTH * gc.gamma;
        prog.require_nonnegative(cap);
    } else {
        let mut held = AffExpr::var(gamma, 1.0);
        held.constant = -gc.gamma;
        prog.require_zero(held);
    }
    let (margin, t) = match goal {
        Objective::Beta { margin } => (Margin::Fixed(margin), None),
        Objective::Margin { beta: b } => {
            prog.require_zero({
                let mut e = AffExpr::var(beta, 1.0);
                e.constant = -b;
                e
            });
            let t = prog.maximize_margin();
            (Margin::Var(t), Some(t))
        }
    };
    let c1 = require_positive_v(prob, &mut prog, &v, margin, opt);
    // (V - gamma) s2 - Vdot - l2 in SOS (on the parameter box)
    let vdot = v.lie_derivative(&prob.f);
    let mut h2 = v
        .mul_poly(s2)
        .sub(&vdot)
        .sub(&AffPoly::from_poly(&prob.norm_squared(opt.eps_l2)));
    h2.add_var_times(gamma, s2, -1.0);
    let c2 = require_on_box(prob, &mut prog, "gamma containment", h2, margin, true, opt);
    // (gamma - V) + (p - beta scale) s1 in SOS, for each containment
    let mut cons = vec![c1, c2];
    for c in contain {
        let h3 = beta_containment(&v, &AffExpr::var(gamma, 1.0), c, beta);
        cons.push(require_on_box(
            prob,
            &mut prog,
            "beta containment",
            h3,
            margin,
            false,
            opt,
        ));
    }
    // g - s (gamma - V) in SOS, for each side constraint, with its multiplier held
    for (g, sc) in prob.side.iter().zip(&gc.side) {
        let mut h4 = AffPoly::from_poly(g).add(&v.mul_poly(&sc.s));
        h4.add_var_times(gamma, &sc.s, -1.0);
        cons.push(OnBox {
            constraint: prog.require_sos("side constraint", h4, margin),
            box_grams: Vec::new(),
        });
    }
    if let Objective::Beta { .. } = goal {
        prog.minimize(AffExpr::var(beta, -1.0));
    }
    VStepProgram {
        prog,
        v,
        beta,
        gamma,
        t,
        cons,
    }
}

/// See [`v_step_program`].
const V_STEP_GAMMA_GROWTH: f64 = 100.0;

/// How far below the lower degree's gamma and beta [`lifted_v`] holds them (relative): at
/// the lower degree's own levels the converged gamma containment has no margin left, and
/// neither does the lifted program.
const LIFT_BACKOFF: f64 = 0.01;

/// The V that [`DegreeSeed::Lift`](super::options::DegreeSeed::Lift) starts a degree from:
/// a V of `degree` (no constant or linear part) for the multiplier of `gc` held, with a
/// fresh beta multiplier s1 of this degree, gamma and beta fixed [`LIFT_BACKOFF`] below
/// `gc`'s level and `beta` (the
/// program is then linear), every Gram matrix's common margin maximised. A lower degree's
/// certificate is a point of this program (its V with a zero top-degree part), where a held
/// lower-degree s1 would force V's new top-degree part to zero (the beta containment's top
/// degree is `-V`'s). The result is a candidate for fresh level searches. `None` when the
/// solve fails or the margin it reaches is not positive.
pub fn lifted_v(
    prob: &Problem,
    degree: u32,
    gc: &GammaCert,
    beta: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<Poly> {
    let s2 = &gc.s2;
    let (level, beta) = (gc.gamma * (1.0 - LIFT_BACKOFF), beta * (1.0 - LIFT_BACKOFF));
    let shape = prob.shape_poly();
    let mut data = vec![s2, &shape];
    data.extend(gc.side.iter().map(|c| &c.s));
    let mut prog = symmetric_program(prob, &data, opt);
    let v = prog.new_free_poly(&prog.invariant_monomials(&v_basis(prob, degree, opt)));
    let t = prog.maximize_margin();
    let margin = Margin::Var(t);
    require_positive_v(prob, &mut prog, &v, margin, opt);
    // (V - gamma) s2 - Vdot - l2 in SOS (on the parameter box)
    let h2 = v
        .mul_poly(s2)
        .sub(&v.lie_derivative(&prob.f))
        .sub(&AffPoly::from_poly(
            &(&prob.norm_squared(opt.eps_l2) + &s2.scale(level)),
        ));
    require_on_box(prob, &mut prog, "gamma containment", h2, margin, true, opt);
    // (gamma - V) + (p - beta) s1 in SOS, s1 fresh
    let (s1, _) = prog.new_sos_poly(s1_basis(prob, degree), margin);
    let mut h3 = v.scale(-1.0).add(&s1.mul_poly(&shape.add_const(-beta)));
    h3.add_term(Mono::ONE, &AffExpr::constant(level), 1.0);
    require_on_box(prob, &mut prog, "beta containment", h3, margin, false, opt);
    // g - s (gamma - V) in SOS, for each side constraint, with its multiplier held
    for (g, sc) in prob.side.iter().zip(&gc.side) {
        let h4 = v
            .mul_poly(&sc.s)
            .add(&AffPoly::from_poly(&(g - &sc.s.scale(level))));
        prog.require_sos("side constraint", h4, margin);
    }
    let (out, size, secs) = prog.solve(&opt.solver.for_candidate());
    stats.record(&out, &size, secs);
    let y = out.solution()?;
    log::debug!("lifted V at degree {degree}, beta {beta}: margin {}", y[t]);
    (y[t] > 0.0).then(|| v.eval_decision(y))
}

#[cfg(test)]
mod tests {
    use super::{
        chord_target, margin_solve_tolerance, v_step_targets, CHORD_SAFETY, MARGIN_TOLERANCE_MAX,
    };

    #[test]
    fn the_one_solve_tolerance_follows_the_margin_within_bounds() {
        // A large margin: the loosest tolerance; a tiny one: the candidate tolerance.
        assert_eq!(margin_solve_tolerance(1e-2, 1e-9), MARGIN_TOLERANCE_MAX);
        assert_eq!(margin_solve_tolerance(1e-10, 1e-9), 1e-9);
        // In between, a thousandth of the margin.
        let t = margin_solve_tolerance(1e-5, 1e-9);
        assert!((t - 1e-8).abs() < 1e-20, "{t}");
        // A candidate tolerance looser than the cap wins.
        assert_eq!(margin_solve_tolerance(1e-2, 1e-6), 1e-6);
    }

    #[test]
    fn chord_target_lies_short_of_the_chords_zero() {
        // Margin +2 at beta 1, -2 at beta 2: the chord crosses zero at 1.5.
        let b = chord_target(1.0, 2.0, 2.0, -2.0).unwrap();
        assert!((b - (1.0 + CHORD_SAFETY * 0.5)).abs() < 1e-12, "{b}");
        assert!(b > 1.0 && b < 1.5);
        // A steeper fall moves it towards the previous beta.
        assert!(chord_target(1.0, 2.0, 2.0, -20.0).unwrap() < b);
        // Wrong signs, a try below the previous beta, or non-numbers: no target.
        assert_eq!(chord_target(1.0, -1.0, 2.0, -2.0), None);
        assert_eq!(chord_target(1.0, 1.0, 2.0, 0.5), None);
        assert_eq!(chord_target(1.0, 1.0, 0.5, -1.0), None);
        assert_eq!(chord_target(1.0, f64::NAN, 2.0, -1.0), None);
    }

    #[test]
    fn v_step_targets_back_off_towards_the_previous_beta() {
        let t = v_step_targets(Some(2.0), 1.0, 0.25);
        assert_eq!(t.len(), 3);
        assert!((t[0] - 1.75).abs() < 1e-12, "{t:?}");
        assert!(t.windows(2).all(|w| w[0] > w[1]), "{t:?}");
        assert_eq!(t[2], 1.0);
        // Phase 1 failed, found nothing higher, or gave a non-number: only the previous beta.
        for b_star in [None, Some(0.9), Some(1.0), Some(f64::NAN)] {
            assert_eq!(v_step_targets(b_star, 1.0, 0.25), vec![1.0], "{b_star:?}");
        }
    }
}
