//! The V-s iteration: beta_LIN, then each degree in turn, warm-started from the previous
//! degree's V, alternating V steps (or joint V-s2 steps) with gamma and beta steps until beta
//! stops growing.

use super::level::{certify_v, KnownGamma, UpSteps};
use super::options::{containment_size, DegreeSeed, JointStep, RoaOptions, AUTO_LIFT_GRAM};
use super::problem::Problem;
use super::result::{Certified, DegreeStop, IterationRecord, Proceed, RoaResult, StopReason};
use super::steps::{self, BetaCert, GammaCert, StepStats};
use super::vstep;
use roaguard_models::{linear, Poly};
use std::time::Instant;

/// Runs beta_LIN and then the V-s iteration for each degree of `opt.degrees`, warm-starting
/// each degree from the previous best V. `progress` is called after every iteration, with
/// the new best result when that iteration improved it (for checkpoints); it returns `()`,
/// or a `ControlFlow` that can stop the run there ([`Proceed`]).
pub fn certify<R: Proceed>(
    prob: &Problem,
    opt: &RoaOptions,
    mut progress: impl FnMut(&IterationRecord, Option<&Certified>) -> R,
) -> RoaResult {
    let start = Instant::now();
    let n = prob.n;
    let mut total = StepStats::default();
    let mut history = Vec::new();
    // V_LIN from the Lyapunov equation in model coordinates, rewritten in z.
    let a_x = {
        // A_x = T^-1 A_z T
        let a_z = prob.linearization();
        let mut tmp = vec![0.0; n * n];
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                tmp[i * n + j] = (0..n).map(|k| a_z[i * n + k] * prob.t[k * n + j]).sum();
            }
        }
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| prob.t_inv[i * n + k] * tmp[k * n + j]).sum();
            }
        }
        a
    };
    let eye: Vec<f64> = (0..n * n)
        .map(|k| if k % (n + 1) == 0 { 1.0 } else { 0.0 })
        .collect();
    let (mut beta_lin, mut gamma_lin) = (None, None);
    let mut v0: Option<(Poly, f64)> = None;
    let quad = |p: &[f64]| prob.quadratic(p);
    // beta_LIN as the papers define it: A'P + PA = -I in model coordinates. The iteration
    // then starts from the better of that V and the same construction in the scaled
    // coordinates (better conditioned when the states have very different units).
    // A robust problem adds a V that decreases along the linearisation for every parameter.
    let candidates = [
        linear::lyapunov(&a_x, &eye, n).map(|p| prob.to_scaled(&quad(&p))),
        linear::lyapunov(&prob.linearization(), &eye, n).map(|p| quad(&p)),
        (prob.n_params > 0)
            .then(|| steps::robust_quadratic(prob, opt, &mut total))
            .flatten(),
    ];
    let mut interrupted = false;
    let mut tried: Vec<Poly> = Vec::new();
    for (k, cand) in candidates.into_iter().enumerate() {
        let Some(vz) = cand else { continue };
        if interrupted {
            break;
        }
        // Unit largest coefficient, so the level search starts near the right scale.
        let vz = vz.scale(1.0 / vz.max_abs_coeff().max(f64::MIN_POSITIVE));
        // Where the scaled coordinates are the model's (T = I), the first two candidates
        // are the same V: its levels are not searched twice.
        if tried.iter().any(|t| same_up_to_rounding(t, &vz)) {
            continue;
        }
        tried.push(vz.clone());
        let mut st = StepStats::default();
        if let Some((gc, bc, tg, tb)) = certify_v(
            prob,
            2,
            &vz,
            None,
            None,
            None,
            UpSteps::DEFAULT,
            opt,
            &mut st,
        ) {
            if k == 0 {
                gamma_lin = Some(gc.gamma);
                beta_lin = Some(bc.beta);
            }
            let rec = IterationRecord {
                degree: 2,
                iteration: 0,
                gamma: gc.gamma,
                beta: bc.beta,
                best_beta: bc.beta.max(v0.as_ref().map_or(0.0, |v| v.1)),
                t_gamma_s: tg,
                t_beta_s: tb,
                t_v_s: 0.0,
                joint: false,
                solves: st.solves,
                max_gram: st.max_gram,
                max_rows: st.max_rows,
                minimal_s2: false,
            };
            interrupted = progress(&rec, None).stops();
            history.push(rec);
            if v0.as_ref().is_none_or(|v| v.1 < bc.beta) {
                v0 = Some((vz.scale(1.0 / gc.gamma), bc.beta));
            }
        }
        total.merge(&st);
    }
    let v0 = v0.map(|v| v.0);
    let mut log = RunLog {
        history,
        total,
        stops: Vec::new(),
    };
    if interrupted {
        log.stops
            .push(DegreeStop::new(2, StopReason::Interrupted, 0.0, None));
    }
    let best = match v0.filter(|_| !interrupted) {
        Some(v_start) => {
            // No level hint for the first degree: on a globally stable field the hinted
            // search's gentler upward steps stop at a level where the beta step then
            // failed (toy-1d-rational without its side constraint, measured); the blind
            // search's x4 steps do not. The first quadratic certificate is cheap anyway.
            iterate_degrees(prob, v_start, None, opt, &mut progress, &mut log)
        }
        None => None,
    };
    RoaResult {
        best,
        beta_lin,
        gamma_lin,
        history: log.history,
        solves: log.total.solves,
        solver_s: log.total.solver_s,
        speculative: log.total.speculative,
        panics: log.total.panics,
        wall_s: start.elapsed().as_secs_f64(),
        stops: log.stops,
    }
}

/// The V-s iteration for each degree of `opt.degrees`, starting from `v_start` (in the
/// coordinates of `prob`) and warm-starting each degree from the previous best V.
/// Continues the V-s iteration from `v_start` (in `prob`'s coordinates, for example the V of
/// a certificate with `prob` built from its transform): each degree of `opt.degrees` in turn,
/// as [`certify`] does after its linear start. `beta_lin` is not computed. `gamma_hint` is a
/// level of `v_start` known to certify (a resumed certificate's gamma), where the first
/// gamma search starts (see [`certify_v`]).
pub fn certify_from<R: Proceed>(
    prob: &Problem,
    v_start: &Poly,
    gamma_hint: Option<f64>,
    opt: &RoaOptions,
    mut progress: impl FnMut(&IterationRecord, Option<&Certified>) -> R,
) -> RoaResult {
    let start = Instant::now();
    let mut log = RunLog {
        history: Vec::new(),
        total: StepStats::default(),
        stops: Vec::new(),
    };
    let best = iterate_degrees(
        prob,
        v_start.clone(),
        gamma_hint,
        opt,
        &mut progress,
        &mut log,
    );
    RoaResult {
        best,
        beta_lin: None,
        gamma_lin: None,
        history: log.history,
        solves: log.total.solves,
        solver_s: log.total.solver_s,
        speculative: log.total.speculative,
        panics: log.total.panics,
        wall_s: start.elapsed().as_secs_f64(),
        stops: log.stops,
    }
}

/// What a run accumulates over its degrees: the history, the solver statistics and why each
/// degree stopped.
struct RunLog {
    history: Vec<IterationRecord>,
    total: StepStats,
    stops: Vec<DegreeStop>,
}

/// `gamma_hint`: a level of `v_start` known to certify, if any (see [`certify_v`]).
fn iterate_degrees<R: Proceed>(
    prob: &Problem,
    mut v_start: Poly,
    mut gamma_hint: Option<f64>,
    opt: &RoaOptions,
    progress: &mut impl FnMut(&IterationRecord, Option<&Certified>) -> R,
    log: &mut RunLog,
) -> Option<Certified> {
    let RunLog {
        history,
        total,
        stops,
    } = log;
    let mut best: Option<Certified> = None;
    // Work in coordinates where the certified ellipsoid has size ~1 (conditioning).
    let mut cur_prob = prob.clone();
    let first_beta = history.iter().map(|h| h.beta).fold(0.0, f64::max);
    if first_beta > 0.0 && !(0.25..=4.0).contains(&first_beta) {
        v_start = cur_prob.rescale_v(&v_start, first_beta);
        cur_prob = cur_prob.rescaled(first_beta);
    }
    let stages = stages(prob, &v_start, opt);
    // The certificate the next degree starts from, with its multipliers (none for a V
    // given from outside): what [`DegreeSeed::Lift`] lifts.
    let mut lift_from: Option<Certified> = None;
    for (k, &(degree, minimal_s2)) in stages.iter().enumerate() {
        let stage_opt;
        let opt = if minimal_s2 {
            stage_opt = RoaOptions {
                s2_extra_degree: Some(0),
                ..opt.clone()
            };
            log::info!("degree {degree}: first with the minimal s2 (smaller SDPs)");
            &stage_opt
        } else {
            opt
        };
        let name = super::result::stretch_name(degree, minimal_s2);
        let mut st = StepStats::default();
        let stall_tol = if k + 1 == stages.len() {
            opt.stall_rel_tol
        } else {
            opt.warm_start_stall_rel_tol
        };
        let prob = &cur_prob.clone();
        // Start from the previous degree's V lifted to this degree (`DegreeSeed::Lift`), or
        // plus a small positive top-degree term, so that every Gram matrix of this degree
        // can be strictly positive definite; certify it at this degree's multiplier degrees.
        let seed = degree_seed(prob, degree, opt);
        let lifted = if seed == DegreeSeed::Lift && v_start.degree() < degree {
            // A V given from outside (a `--start` file) gets its multipliers at its own
            // degree first.
            let lower = lift_from.clone().or_else(|| {
                let own = v_start.degree();
                certify_fresh(prob, own, v_start.clone(), gamma_hint, opt, &mut st)
            });
            lower.and_then(|lower| lifted_start(&lower, degree, opt, &mut st))
        } else {
            None
        };
        if lifted.is_none() && v_start.degree() < degree {
            let round = || prob.norm_squared(1.0).pow(degree / 2);
            let (top, c) = match seed {
                DegreeSeed::Power(c) => (v_start.pow(degree / v_start.degree().max(1)), c),
                DegreeSeed::Fit(c) => (
                    fitted_seed(prob, &v_start, gamma_hint, degree, opt, &mut st)
                        .unwrap_or_else(round),
                    c,
                ),
                DegreeSeed::Norm(c) => (round(), c),
                // `resolve` never returns Auto; a lift that did not apply falls back here.
                DegreeSeed::Auto | DegreeSeed::Lift => (round(), 1e-4),
            };
            v_start = &v_start + &top.scale(c);
        }
        // The degree's first certificate: its levels, then V's positivity.
        let first = lifted
            .or_else(|| certify_fresh(prob, degree, v_start.clone(), gamma_hint, opt, &mut st));
        let Some(mut cur) = first else {
            total.merge(&st);
            stops.push(DegreeStop {
                minimal_s2,
                ..DegreeStop::new(degree, StopReason::NoFirstCertificate, 0.0, None)
            });
            break;
        };
        // The first V step moves the seed far (its top-degree terms start near zero): gamma
        // probes warm-started from the seed's end point took 62-68 CSDP iterations on the
        // F/A-18 quartic where cold ones take 15, so the first search starts cold.
        cur.gamma.end = None;
        normalize(prob, &mut cur, opt, &mut st);
        consider(&mut best, &cur);
        // The stretch's own best: a minimal-s2 stretch hands it to the next one even when
        // it stays below a lower degree's beta.
        let mut stage_best = cur.clone();
        let mut recent: Vec<f64> = vec![cur.beta_model()];
        let mut hints = NextHints::DEFAULT;
        let mut joint = opt.joint_step == JointStep::Always;
        // OnStall: the joint steps run once per degree, between two stretches of the
        // alternation (the second one picks up what the joint steps leave).
        let mut joint_done = false;
        let mut radius = JOINT_RADIUS_START;
        let mut reason = StopReason::IterationLimit;
        let mut betas = vec![cur.beta_model()];
        // Whether the last failed step was followed by a cold re-solve of the gamma level.
        let mut recentred = false;
        for it in 1..=opt.max_iterations {
            let prob = &cur.problem.clone();
            let mut ist = StepStats::default();
            let shape = prob.shape_poly();
            let contain = [vstep::Containment {
                p: &shape,
                s1: &cur.beta.s1,
                scale: 1.0,
            }];
            let step = if joint {
                joint_iteration(prob, degree, &cur, &contain, &mut radius, opt, &mut ist)
            } else {
                alternation_iteration(prob, degree, &cur, &contain, hints, opt, &mut ist)
            };
            let Some(IterationStep {
                next,
                t_gamma_s: tg,
                t_beta_s: tb,
                t_v_s: tv,
                hints: next_hints,
            }) = step
            else {
                if joint && opt.joint_step == JointStep::OnStall {
                    log::info!("{name}: joint steps converged; back to the alternation");
                    (joint, joint_done) = (false, true);
                    recent = vec![cur.beta_model()];
                    st.merge(&ist);
                    continue;
                }
                // A warm-started probe's multiplier can sit nearer the cone's boundary than
                // a cold solve's and leave the V step less room: certify the level once
                // more from CSDP's own start, and try the V step again.
                if !joint && !recentred && cur.gamma.end.is_some() {
                    recentred = true;
                    if let Some(g) = recentre_gamma(prob, degree, &cur, opt, &mut ist) {
                        log::info!(
                            "{name}: the V step failed; gamma {:.6} certified again \
                             from a cold start",
                            g.gamma
                        );
                        cur.gamma = g;
                        st.merge(&ist);
                        continue;
                    }
                }
                st.merge(&ist);
                reason = StopReason::StepFailed;
                break;
            };
            recentred = false;
            hints = next_hints;
            cur = next;
            if normalize(prob, &mut cur, opt, &mut ist) {
                // Margins scale with V.
                hints.v_margin = None;
            }
            let improved = consider(&mut best, &cur);
            if cur.beta_model() > stage_best.beta_model() {
                stage_best = cur.clone();
            }
            let rec = IterationRecord {
                degree,
                iteration: it,
                gamma: cur.gamma.gamma,
                beta: cur.beta_model(),
                best_beta: best.as_ref().map_or(0.0, |b| b.beta_model()),
                t_gamma_s: tg,
                t_beta_s: tb,
                t_v_s: tv,
                joint,
                solves: ist.solves,
                max_gram: ist.max_gram,
                max_rows: ist.max_rows,
                minimal_s2,
            };
            let stop = progress(&rec, best.as_ref().filter(|_| improved)).stops();
            history.push(rec);
            st.merge(&ist);
            if stop {
                reason = StopReason::Interrupted;
                betas.push(cur.beta_model());
                break;
            }
            recent.push(cur.beta_model());
            betas.push(cur.beta_model());
            if recent.len() > opt.stall_window {
                let old = recent[recent.len() - 1 - opt.stall_window];
                let on_stall = opt.joint_step == JointStep::OnStall;
                let handover = on_stall
                    && !joint
                    && !joint_done
                    && cur.beta_model() < old * (1.0 + opt.joint_handover_rel_tol);
                let stalled = cur.beta_model() < old * (1.0 + stall_tol);
                if handover {
                    log::info!("{name}: the alternation slowed down; joint V-s2 steps from here");
                    joint = true;
                    recent = vec![cur.beta_model()];
                } else if stalled && joint && on_stall {
                    log::info!("{name}: joint steps stalled; back to the alternation");
                    (joint, joint_done) = (false, true);
                    recent = vec![cur.beta_model()];
                } else if stalled {
                    reason = StopReason::Converged;
                    break;
                }
            }
            if !(0.25..=4.0).contains(&cur.beta.beta) {
                if let Some(moved) = rescale_epoch(&cur, opt, &mut st) {
                    cur = moved;
                    hints.v_margin = None;
                    cur_prob = cur.problem.clone();
                }
            }
        }
        total.merge(&st);
        // How much beta still grew over the last `stall_window` iterations.
        let growth = (betas.len() > opt.stall_window).then(|| {
            let old = betas[betas.len() - 1 - opt.stall_window];
            betas[betas.len() - 1] / old - 1.0
        });
        stops.push(DegreeStop {
            minimal_s2,
            ..DegreeStop::new(degree, reason, stage_best.beta_model(), growth)
        });
        if reason == StopReason::Interrupted {
            break;
        }
        // The next degree starts from the best V so far; the stretch with the extra s2
        // continues the minimal s2's own V (re-seeding a lower degree's V, with the extra
        // s2, started the gtm-long sextic at beta 0.498 where the minimal s2 had reached 2.60).
        let next = if minimal_s2 {
            Some(&stage_best)
        } else {
            best.as_ref()
        };
        if let Some(b) = next {
            v_start = b.v.clone();
            gamma_hint = Some(b.gamma.gamma);
            cur_prob = b.problem.clone();
            lift_from = Some(b.clone());
        }
    }
    best
}

/// The stretches of the iteration, in order: each degree of `opt.degrees` (the lowest may
/// be `v_start`'s own, which continues it), with whether it runs with the minimal s2. A
/// degree whose s2 has an extra degree, whose programs are large (the option's block) and
/// that starts from a lower degree's V first runs with the minimal s2
/// ([`RoaOptions::minimal_s2_first`]): its SDPs are far smaller (Gram blocks of 125 against
/// 209 on the gtm-long sextic) and take beta most of the way, and the stretch with the extra
/// degree only has the last part left.
fn stages(prob: &Problem, v_start: &Poly, opt: &RoaOptions) -> Vec<(u32, bool)> {
    let extra = steps::s2_extra(prob, opt);
    let warm_up = |d: u32| {
        opt.minimal_s2_first.is_some_and(|block| {
            d > 2
                && d > v_start.degree()
                && extra > 0
                && containment_size(prob, d, extra, opt).gram >= block
        })
    };
    opt.degrees
        .iter()
        .flat_map(|&d| {
            let first = warm_up(d).then_some((d, true));
            first.into_iter().chain([(d, false)])
        })
        .collect()
}

/// `cur`'s gamma level certified once more with a fresh multiplier from CSDP's own start
/// (not a warm start), at the same level, so that `cur`'s beta certificate still holds;
/// `None` when that solve does not certify it. Tried with the containment's Gram margin
/// maximised instead ([`steps::GammaProbe::interior`]): at the tight level where the V step
/// failed, that solve ended with an eigenvalue of -1.4e-9 and did not certify.
fn recentre_gamma(
    prob: &Problem,
    degree: u32,
    cur: &Certified,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<GammaCert> {
    steps::gamma_feasible(prob, degree, &cur.v, cur.gamma.gamma, opt, st)
}

/// One iteration's result: the new certified V and the times of its steps.
struct IterationStep {
    next: Certified,
    t_gamma_s: f64,
    t_beta_s: f64,
    t_v_s: f64,
    /// Where the next iteration's searches start.
    hints: NextHints,
}

/// What an iteration passes to the next: where its searches start.
#[derive(Clone, Copy, Debug)]
struct NextHints {
    /// The first upward steps of the level searches.
    up: UpSteps,
    /// The Gram margin the next V step keeps in one solve (`None`: it takes two; see
    /// [`V_MARGIN_DECAY`] and [`V_ONE_SOLVE_MIN_GROWTH`]).
    v_margin: Option<f64>,
    /// The frontier's reach as the two-solve V steps measured it, for predicting the next.
    reach: Option<Reach>,
}

impl NextHints {
    /// No history: the default upward steps, no margin and no reach.
    const DEFAULT: NextHints = NextHints {
        up: UpSteps::DEFAULT,
        v_margin: None,
        reach: None,
    };
}

/// The smallest Gram block of a V step's SDPs for which the next V step may aim at a
/// predicted target ([`Reach`]): the Gram size from which the default solver choice runs
/// CSDP and one V-step SDP takes a second or more. Below it a solve takes milliseconds,
/// and on the one such seed row where it was measured (gtm-sp-cubic N2 2/4/6) the
/// predicted targets took 1.9 s instead of 2.5 s but ended at 5.73727 instead of 5.73736.
const REACH_MIN_GRAM: usize = crate::sos::AUTO_CSDP_GRAM;

/// How many V steps in a row may aim at a predicted target ([`Reach::predict`]) before one
/// measures the reach again.
const REACH_PREDICTIONS: u32 = 2;

/// The relative reach `beta* / beta - 1` of the V step's frontier ([`vstep::VStep::reach`])
/// as last measured, and how it shrinks: near convergence it falls by a roughly constant
/// factor an iteration (0.55-0.65 on vdp-chain-6's quadratic), so the next V step can place
/// its target without the solve that measures beta*.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Reach {
    /// The last measured reach.
    last: f64,
    /// Its factor per iteration between the last two measurements (`None` after one).
    ratio: Option<f64>,
    /// V steps since the last measurement.
    age: u32,
}

impl Reach {
    /// The reach after a V step whose first solve measured the reach `measured` (`None`:
    /// it did not run), from `prev`.
    fn after(prev: Option<Reach>, measured: Option<f64>) -> Option<Reach> {
        match (prev, measured) {
            (_, Some(g)) => Some(Reach {
                last: g,
                ratio: prev
                    .map(|p| (g / p.last).powf(1.0 / f64::from(p.age + 1)))
                    .filter(|q| q.is_finite() && *q > 0.0 && *q < 1.0),
                age: 0,
            }),
            (Some(p), None) => Some(Reach {
                age: p.age + 1,
                ..p
            }),
            (None, None) => None,
        }
    }

    /// The reach the next V step predicts, when two measurements say how it shrinks, at most
    /// [`REACH_PREDICTIONS`] steps after the last, and when the gain it aims at is no smaller
    /// than `min_gain` (relative; below, near the stall rule's threshold, the step measures
    /// again, so that the stop is decided on measured steps).
    fn predict(&self, backoff: f64, min_gain: f64) -> Option<f64> {
        let q = self.ratio?;
        if self.age >= REACH_PREDICTIONS {
            return None;
        }
        let r = self.last * q.powi(self.age as i32 + 1);
        ((1.0 - backoff) * r >= min_gain).then_some(r)
    }
}

/// One iteration of the seeds' alternation: the V step with `cur`'s multipliers, then the
/// gamma and beta steps for the new V, searching upward from the levels the V step proved.
fn alternation_iteration(
    prob: &Problem,
    degree: u32,
    cur: &Certified,
    contain: &[vstep::Containment<'_>],
    hints: NextHints,
    opt: &RoaOptions,
    ist: &mut StepStats,
) -> Option<IterationStep> {
    let t0 = Instant::now();
    let vs = vstep::v_step(
        prob,
        degree,
        contain,
        &cur.gamma,
        cur.beta.beta,
        hints.v_margin,
        hints
            .reach
            .and_then(|r| r.predict(opt.v_step_backoff, opt.stall_rel_tol)),
        opt,
        ist,
    )?;
    let tv = t0.elapsed().as_secs_f64();
    // The V step proves (gamma, s2) and (beta, s1) still work for the new V: they are the
    // lower ends of the next searches.
    let known_g = GammaCert {
        gamma: vs.gamma,
        s2: cur.gamma.s2.clone(),
        margin: vs.gamma_margin,
        side: cur
            .gamma
            .side
            .iter()
            .zip(&vs.side_margins)
            .map(|(c, m)| steps::SideCert {
                s: c.s.clone(),
                margin: *m,
            })
            .collect(),
        end: cur.gamma.end.clone(),
    };
    let known_b = BetaCert {
        beta: vs.beta,
        gamma: vs.gamma,
        s1: cur.beta.s1.clone(),
        margin: vs.beta_margins[0],
    };
    let (g2, b2, tg, tb) = certify_v(
        prob,
        degree,
        &vs.v,
        Some(KnownGamma::Held(known_g)),
        Some(known_b),
        None,
        hints.up,
        opt,
        ist,
    )?;
    let up = UpSteps::from_growth(
        g2.gamma / vs.gamma - 1.0,
        b2.beta / vs.beta - 1.0,
        opt.bisect_rel_tol,
    );
    // The one-solve V step only while beta grows fast.
    let grows_fast = b2.beta >= cur.beta.beta * (1.0 + V_ONE_SOLVE_MIN_GROWTH);
    let v_margin = grows_fast.then_some(vs.margin * V_MARGIN_DECAY);
    Some(IterationStep {
        next: Certified {
            problem: prob.clone(),
            degree,
            v: vs.v,
            gamma: g2,
            beta: b2,
            positivity: vs.positivity,
        },
        t_gamma_s: tg,
        t_beta_s: tb,
        t_v_s: tv,
        hints: NextHints {
            up,
            v_margin,
            reach: (opt.predict_v_target && ist.max_gram >= REACH_MIN_GRAM)
                .then(|| Reach::after(hints.reach, vs.reach))
                .flatten(),
        },
    })
}

/// The fraction of the last V step's Gram margin that the next V step keeps (see
/// [`vstep::v_step`]). Decaying, so that the margin follows the frontier down as beta
/// converges; on the gtm-design quartic, keeping the whole margin (1.0) slowed beta's
/// growth from 12% to 3-5% an iteration, while 0.5 outgrew the two-solve step.
const V_MARGIN_DECAY: f64 = 0.5;

/// The least growth of beta in an iteration (relative) after which the next V step tries
/// one solve at the decayed margin ([`V_MARGIN_DECAY`]); below it, the two solves. On the
/// gtm-design quartic the one-solve steps all the way to convergence left V with margins
/// of 1e-10 and stalled at 1.9563 (the two solves: 1.9572).
const V_ONE_SOLVE_MIN_GROWTH: f64 = 0.01;

/// The trust radius the first joint step starts with (see [`steps::joint_candidate`]).
const JOINT_RADIUS_START: f64 = 0.25;

/// How many joint candidates an iteration tries (each failure shrinks the trust radius).
const JOINT_TRIES: usize = 3;

/// The fractions of a joint candidate's move that [`joint_iteration`] tries, in order.
const JOINT_LINE_SEARCH: [f64; 4] = [1.0, 0.75, 0.5, 0.25];

/// One joint iteration: a candidate V from [`steps::joint_candidate`] (V and s2 together,
/// linearised), then a line search from `cur`'s V towards it ([`joint_line_search`]).
/// When no point of the line passes, the trust radius is cut to a quarter and the
/// candidate is solved again, [`JOINT_TRIES`] times in all. `None` when every try failed,
/// or when the candidate's linearised beta is within the level search's tolerance of the
/// current one at the starting radius [`JOINT_RADIUS_START`] or wider (a smaller trust
/// region cannot do better: the joint steps have converged); at a narrower radius the
/// candidate is solved again at the starting one first. A candidate in a shrunken region
/// that is the last failed one again ([`trust_region_idle`]: the region did not bind) is not
/// line-searched (its points just failed); the radius is quartered for the next try.
fn joint_iteration(
    prob: &Problem,
    degree: u32,
    cur: &Certified,
    contain: &[vstep::Containment<'_>],
    radius: &mut f64,
    opt: &RoaOptions,
    ist: &mut StepStats,
) -> Option<IterationStep> {
    let debug = log::log_enabled!(log::Level::Debug);
    // The last candidate whose line search failed, and its linearised beta.
    let mut failed: Option<(Poly, f64)> = None;
    for _ in 0..JOINT_TRIES {
        let t0 = Instant::now();
        let candidate =
            vstep::joint_candidate(prob, degree, &cur.v, contain, &cur.gamma, *radius, opt, ist);
        let t_v_s = t0.elapsed().as_secs_f64();
        let Some((v1, b_lin)) = candidate else {
            *radius *= 0.25;
            continue;
        };
        if debug {
            log::debug!(
                "joint candidate: linearised beta {b_lin} (from {}), radius {radius}",
                cur.beta.beta
            );
        }
        if b_lin < cur.beta.beta * (1.0 + opt.bisect_rel_tol) {
            // A small gain in a trust region that the line searches have shrunk says little:
            // widen it to the start once before calling the joint steps converged.
            if *radius < JOINT_RADIUS_START {
                *radius = JOINT_RADIUS_START;
                continue;
            }
            return None;
        }
        let idle = failed.as_ref().is_some_and(|(v_failed, b_failed)| {
            trust_region_idle(&cur.v, cur.beta.beta, (v_failed, *b_failed), (&v1, b_lin))
        });
        if idle {
            // Its line search would test the points that just failed; a smaller region
            // may still bind.
            if debug {
                log::debug!("joint candidate: the trust region did not bind; shrinking it");
            }
        } else if let Some(mut step) = joint_line_search(prob, degree, cur, &v1, radius, opt, ist) {
            step.t_v_s = t_v_s;
            return Some(step);
        } else {
            failed = Some((v1, b_lin));
        }
        *radius *= 0.25;
    }
    None
}

/// Whether a joint candidate `(v1, b_lin)` solved in a smaller trust region is the last one
/// whose line search failed, `(v_failed, b_failed)`, again: the same linearised gain over
/// the current `beta` and the same move from the current `v0`, both to [`JOINT_SAME_GAIN`]
/// (the move's largest coefficient). Then the region did not bind and the line search
/// would test the same points. The gain alone does not say so: where the linearised optimum
/// is not unique, a smaller region can give another V with the same gain, whose line search
/// may pass. A region that did not bind may still bind when it is smaller: on the robust
/// rcam-long-xcg quartic, ending the joint iteration here instead of shrinking on cost
/// beta 0.8952 -> 0.8858. Measured on the gtm-design quartic: at radii 0.0156, 0.0039 and
/// 0.00098 the linearised beta was 1.1986325, 1.1986325 and 1.1986285 (from 1.1928457), and
/// every line search failed at the current level.
fn trust_region_idle(
    v0: &Poly,
    beta: f64,
    (v_failed, b_failed): (&Poly, f64),
    (v1, b_lin): (&Poly, f64),
) -> bool {
    let gain = b_failed - beta;
    let same_gain = gain > 0.0 && (b_lin - b_failed).abs() <= JOINT_SAME_GAIN * gain;
    let moved = (v_failed - v0).max_abs_coeff();
    same_gain && moved > 0.0 && (v1 - v_failed).max_abs_coeff() <= JOINT_SAME_GAIN * moved
}

/// See [`trust_region_idle`]: the relative difference in the linearised gain, and in the
/// move of V, below which two joint candidates count as the same.
const JOINT_SAME_GAIN: f64 = 1e-3;

/// The line search of [`joint_iteration`]: the points `V + alpha (v1 - V)` for each alpha
/// of [`JOINT_LINE_SEARCH`], each certified from scratch by the gamma and beta steps and
/// the positivity check (a point that fails at `cur`'s level is rejected after that one
/// SDP). Returns the first point that certifies a larger beta than `cur`, and adapts the
/// trust radius: doubled (at most 1) when the whole move passes, else shrunk to the
/// fraction that passed. The step's `t_v_s` is left at 0 for the caller, which timed the
/// candidate.
fn joint_line_search(
    prob: &Problem,
    degree: u32,
    cur: &Certified,
    v1: &Poly,
    radius: &mut f64,
    opt: &RoaOptions,
    ist: &mut StepStats,
) -> Option<IterationStep> {
    let debug = log::log_enabled!(log::Level::Debug);
    let (mut tg, mut tb) = (0.0, 0.0);
    for alpha in JOINT_LINE_SEARCH {
        let v = &cur.v + &(v1 - &cur.v).scale(alpha);
        // A point that loses the current level is where the linearisation broke down: one
        // SDP says so, and the search only steps up from the level when it holds.
        let t_level = Instant::now();
        let at_level = steps::gamma_feasible_from(
            prob,
            degree,
            &v,
            cur.gamma.gamma,
            steps::GammaProbe {
                start: cur.gamma.warm_start(),
                ..steps::GammaProbe::default()
            },
            opt,
            ist,
        );
        tg += t_level.elapsed().as_secs_f64();
        let Some(at_level) = at_level else {
            if debug {
                log::debug!("joint step at {alpha}: the level {} fails", cur.gamma.gamma);
            }
            continue;
        };
        let certified = certify_v(
            prob,
            degree,
            &v,
            Some(KnownGamma::Fresh(at_level)),
            None,
            None,
            UpSteps::after_joint_step(opt.bisect_rel_tol),
            opt,
            ist,
        );
        let Some((gc, bc, g_s, b_s)) = certified else {
            continue;
        };
        tg += g_s;
        tb += b_s;
        let Some(positivity) = steps::positivity(prob, &v, opt, ist) else {
            continue;
        };
        let next = Certified {
            problem: prob.clone(),
            degree,
            v,
            gamma: gc,
            beta: bc,
            positivity,
        };
        if debug {
            log::debug!(
                "joint step at {alpha}: beta {} (from {})",
                next.beta.beta,
                cur.beta.beta
            );
        }
        if next.beta_model() > cur.beta_model() {
            *radius = if alpha == 1.0 {
                (2.0 * *radius).min(1.0)
            } else {
                *radius * alpha
            };
            return Some(IterationStep {
                next,
                t_gamma_s: tg,
                t_beta_s: tb,
                t_v_s: 0.0,
                hints: NextHints::DEFAULT,
            });
        }
    }
    None
}

/// How `degree` starts from a lower degree's V: `opt.degree_seed`, with `Auto` resolved
/// for this problem and degree as [`DegreeSeed::Auto`] states (the choices that need the
/// problem here, the rest in [`DegreeSeed::resolve`]).
fn degree_seed(prob: &Problem, degree: u32, opt: &RoaOptions) -> DegreeSeed {
    let extra = steps::s2_extra(prob, opt);
    let large = || containment_size(prob, degree, extra, opt).gram >= AUTO_LIFT_GRAM;
    match opt.degree_seed {
        // `power:c` adds a term of degree 4 only to a quadratic V (V^(d / deg V)).
        DegreeSeed::Auto if degree == 4 && prob.n_params > 0 && opt.v_param_degree == 0 => {
            DegreeSeed::Power(1.0)
        }
        DegreeSeed::Auto if degree > 2 && extra > 0 && large() => DegreeSeed::Lift,
        seed => seed.resolve(prob.n, opt.s2_extra_degree),
    }
}

/// [`DegreeSeed::Lift`]: the first certificate of `degree` from `lower`, a certificate of a
/// lower degree: V from [`vstep::lifted_v`] at `lower`'s gamma and beta, then its level
/// searches with fresh multipliers of this degree from `lower`'s gamma, then positivity.
/// The seeds' added term must instead be certified at a fresh level: on the gtm-long
/// sextic, whose quartic converged with Gram margins near zero, `norm:1e-4` started at
/// gamma 0.17 against the quartic's 1.82. `None` (with a message) when a step fails.
fn lifted_start(
    lower: &Certified,
    degree: u32,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<Certified> {
    let prob = &lower.problem;
    let lifted = vstep::lifted_v(prob, degree, &lower.gamma, lower.beta.beta, opt, st)
        .and_then(|v| certify_fresh(prob, degree, v, Some(lower.gamma.gamma), opt, st));
    match &lifted {
        Some(c) => log::info!(
            "degree {degree} seed: lifted from degree {} at beta {:.5} (from {:.5})",
            lower.degree,
            c.beta_model(),
            lower.beta_model()
        ),
        None => log::info!(
            "degree {degree} seed: the lift from degree {} failed; adding 1e-4 (z'z)^{}",
            lower.degree,
            degree / 2
        ),
    }
    lifted
}

/// `v` certified at `degree` with fresh multipliers (levels searched from `gamma_hint`,
/// then positivity): [`lifted_start`]'s lifted V, a V given from outside at its own degree
/// (for the multipliers a lift needs), or the union method's final V.
pub(super) fn certify_fresh(
    prob: &Problem,
    degree: u32,
    v: Poly,
    gamma_hint: Option<f64>,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<Certified> {
    let (gamma, beta, _, _) = certify_v(
        prob,
        degree,
        &v,
        None,
        None,
        gamma_hint,
        UpSteps::DEFAULT,
        opt,
        st,
    )?;
    let positivity = steps::positivity(prob, &v, opt, st)?;
    Some(Certified {
        problem: prob.clone(),
        degree,
        v,
        gamma,
        beta,
        positivity,
    })
}

/// [`DegreeSeed::Fit`]: re-solves the gamma step of `v_prev` (its own degree) at
/// `gamma_prev` for its multiplier, and fits the top-degree form to it. `None` (with a
/// message) when either step fails or does not apply.
fn fitted_seed(
    prob: &Problem,
    v_prev: &Poly,
    gamma_prev: Option<f64>,
    degree: u32,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<Poly> {
    let fitted = gamma_prev
        .and_then(|g| steps::gamma_feasible(prob, v_prev.degree(), v_prev, g, opt, st))
        .and_then(|gc| steps::top_degree_seed(prob, degree, &gc.s2, opt, st));
    match &fitted {
        Some((_, kappa)) => {
            log::info!("degree {degree} seed: fitted top-degree form, kappa {kappa:.3e}")
        }
        None => log::info!(
            "degree {degree} seed: no fitted top-degree form here; using (z'z)^{}",
            degree / 2
        ),
    }
    fitted.map(|(q, _)| q)
}

/// Keeps `cur` if it certifies a larger beta than `best`; returns whether it did.
fn consider(best: &mut Option<Certified>, cur: &Certified) -> bool {
    let better = best
        .as_ref()
        .is_none_or(|b| b.beta_model() < cur.beta_model());
    if better {
        *best = Some(cur.clone());
    }
    better
}

/// Moves `cur` to coordinates in which its beta is 1, re-certifying everything there
/// (`None` if that fails, and the caller keeps the old coordinates).
fn rescale_epoch(cur: &Certified, opt: &RoaOptions, st: &mut StepStats) -> Option<Certified> {
    let k = cur.beta.beta;
    let prob = cur.problem.rescaled(k);
    let v = cur.problem.rescale_v(&cur.v, k);
    let debug = log::log_enabled!(log::Level::Debug);
    let hint = Some(cur.gamma.gamma);
    let Some((gc, bc, _, _)) = certify_v(
        &prob,
        cur.degree,
        &v,
        None,
        None,
        hint,
        UpSteps::DEFAULT,
        opt,
        st,
    ) else {
        if debug {
            log::debug!("rescale by {k}: re-certification failed");
        }
        return None;
    };
    let pos = steps::positivity(&prob, &v, opt, st)?;
    if debug {
        log::debug!(
            "rescale by {k}: gamma {} beta_w {} beta {}",
            gc.gamma,
            bc.beta,
            bc.beta * prob.scale
        );
    }
    Some(Certified {
        problem: prob,
        degree: cur.degree,
        v,
        gamma: gc,
        beta: bc,
        positivity: pos,
    })
}

/// Rescales V to level 1 when gamma has drifted outside [0.5, 2] (for conditioning), and
/// re-checks every constraint on the rescaled polynomials so that the recorded margins are
/// those of what is recorded. If a re-check fails, `cur` is left as it was.
fn normalize(prob: &Problem, cur: &mut Certified, opt: &RoaOptions, st: &mut StepStats) -> bool {
    let g = cur.gamma.gamma;
    if (0.5..=2.0).contains(&g) {
        return false;
    }
    let v = cur.v.scale(1.0 / g);
    let plain = steps::GammaProbe::default();
    match certify_at(prob, cur.degree, &v, 1.0, cur.beta.beta, plain, opt, st) {
        Some(c) => {
            *cur = c;
            true
        }
        None => false,
    }
}

/// Certifies a given V at given levels, with fresh multipliers: positivity, the gamma
/// containment at `gamma` and the beta containment of `p = z'z` at `beta` (in `prob`'s
/// scaled units), each checked after its solve. `None` if any step fails. The gamma step
/// departs from the plain one as `probe` says ([`steps::gamma_feasible_from`]).
#[allow(clippy::too_many_arguments)]
pub fn certify_at(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    gamma: f64,
    beta: f64,
    probe: steps::GammaProbe<'_>,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<Certified> {
    let positivity = steps::positivity(prob, v, opt, st)?;
    let gc = steps::gamma_feasible_from(prob, degree, v, gamma, probe, opt, st)?;
    let shape = prob.shape_poly();
    let bc = steps::beta_feasible(prob, degree, v, &shape, gamma, beta, opt, st)?;
    Some(Certified {
        problem: prob.clone(),
        degree,
        v: v.clone(),
        gamma: gc,
        beta: bc,
        positivity,
    })
}

/// Whether two polynomials of largest coefficient 1 agree to rounding (every coefficient
/// within 1e-12).
fn same_up_to_rounding(a: &Poly, b: &Poly) -> bool {
    let diff = a - b;
    diff.max_abs_coeff() <= 1e-12
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reach_is_predicted_from_two_measurements_for_two_steps_above_the_least_gain() {
        let first = Reach::after(None, Some(0.004)).unwrap();
        assert_eq!(first.ratio, None);
        assert_eq!(
            first.predict(0.25, 3e-4),
            None,
            "one measurement says no trend"
        );
        let second = Reach::after(Some(first), Some(0.002)).unwrap();
        assert_eq!((second.ratio, second.age), (Some(0.5), 0));
        assert_eq!(second.predict(0.25, 3e-4), Some(0.001));
        // A predicted step measures nothing: the next prediction goes on shrinking.
        let aged = Reach::after(Some(second), None).unwrap();
        assert_eq!(aged.predict(0.25, 3e-4), Some(0.0005));
        let aged = Reach::after(Some(aged), None).unwrap();
        assert_eq!(aged.predict(0.25, 1e-6), None, "measured again after two");
        // Measured two steps later: the factor is per step.
        let third = Reach::after(Some(aged), Some(0.002 * 0.25 * 0.5)).unwrap();
        assert!((third.ratio.unwrap() - 0.5).abs() < 1e-12);
        // A gain below the least: measured.
        assert_eq!(second.predict(0.25, 1e-3), None);
        // A reach that grew is no trend to extrapolate.
        assert_eq!(Reach::after(Some(first), Some(0.005)).unwrap().ratio, None);
    }

    #[test]
    fn auto_picks_each_degrees_seed_from_the_problem() {
        use super::super::options::DegreeSeed;
        let problem = |name: &str| {
            let model = roaguard_models::builtin(name).unwrap();
            Problem::new(&model, &model.shapes[0].matrix).unwrap()
        };
        let auto = RoaOptions::default();
        // gtm-design (4 states, quintic field): blocks of 125 (quartic), 209 (sextic).
        let gtm = problem("gtm-design");
        assert_eq!(degree_seed(&gtm, 4, &auto), DegreeSeed::Norm(1e-4));
        assert_eq!(degree_seed(&gtm, 6, &auto), DegreeSeed::Lift);
        let minimal = RoaOptions {
            s2_extra_degree: Some(0),
            ..auto.clone()
        };
        assert_eq!(degree_seed(&gtm, 6, &minimal), DegreeSeed::Fit(1e-6));
        let norm = RoaOptions {
            degree_seed: DegreeSeed::Norm(1e-2),
            ..auto.clone()
        };
        assert_eq!(degree_seed(&gtm, 6, &norm), DegreeSeed::Norm(1e-2));
        // A robust problem with one V for every parameter value starts its quartic from
        // V + V^2; a sextic, or a V that depends on the parameter, is fitted.
        let pm = roaguard_models::load_parametric("rcam-sp-xcg")
            .unwrap()
            .unwrap();
        let robust = Problem::parametric(&pm, &pm.nominal.shapes[0].matrix).unwrap();
        assert_eq!(degree_seed(&robust, 4, &auto), DegreeSeed::Power(1.0));
        assert_eq!(degree_seed(&robust, 6, &auto), DegreeSeed::Fit(1e-6));
        assert_eq!(degree_seed(&robust, 4, &norm), DegreeSeed::Norm(1e-2));
        let moving = RoaOptions {
            v_param_degree: 1,
            ..auto.clone()
        };
        assert_eq!(degree_seed(&robust, 4, &moving), DegreeSeed::Fit(1e-6));
        // The short period's sextic: a block of 20.
        assert_eq!(
            degree_seed(&problem("gtm-sp-cubic"), 6, &auto),
            DegreeSeed::Norm(1e-4)
        );
    }

    #[test]
    fn only_large_extra_s2_programs_run_with_the_minimal_s2_first() {
        let problem = |name: &str| {
            let model = roaguard_models::builtin(name).unwrap();
            Problem::new(&model, &model.shapes[0].matrix).unwrap()
        };
        let opt = |degrees: Vec<u32>| RoaOptions {
            degrees,
            minimal_s2_first: Some(super::super::options::MINIMAL_S2_FIRST_GRAM),
            ..RoaOptions::default()
        };
        // 4 states, quintic field: blocks of 125 (quartic) and 209 (sextic) with the extra
        // degree.
        let gtm = problem("gtm-design");
        let run = opt(vec![2, 4, 6]);
        let v2 = Poly::from_terms(4, &[(vec![2, 0, 0, 0], 1.0)]);
        assert_eq!(
            stages(&gtm, &v2, &run),
            vec![(2, false), (4, false), (6, true), (6, false)]
        );
        // Resuming a sextic continues it with the extra degree at once.
        let v6 = Poly::from_terms(4, &[(vec![6, 0, 0, 0], 1.0)]);
        assert_eq!(stages(&gtm, &v6, &opt(vec![6])), vec![(6, false)]);
        let v4 = Poly::from_terms(4, &[(vec![4, 0, 0, 0], 1.0)]);
        assert_eq!(
            stages(&gtm, &v4, &opt(vec![6])),
            vec![(6, true), (6, false)]
        );
        // Off, or no extra degree.
        let off = RoaOptions {
            minimal_s2_first: None,
            ..run.clone()
        };
        let none = RoaOptions {
            s2_extra_degree: Some(0),
            ..run.clone()
        };
        for o in [&off, &none] {
            assert_eq!(
                stages(&gtm, &v2, o),
                vec![(2, false), (4, false), (6, false)]
            );
        }
        // 2 states: blocks of 20 at most.
        let sp = problem("gtm-sp-cubic");
        assert_eq!(
            stages(&sp, &Poly::from_terms(2, &[(vec![2, 0], 1.0)]), &run),
            vec![(2, false), (4, false), (6, false)]
        );
    }

    #[test]
    fn the_trust_region_did_not_bind_only_when_gain_and_move_repeat() {
        // V = x0^2 + x1^2 moved to a candidate; the measured gtm-design gains.
        let v0 = Poly::from_terms(2, &[(vec![2, 0], 1.0), (vec![0, 2], 1.0)]);
        let moved = |a: f64, b: f64| Poly::from_terms(2, &[(vec![2, 0], a), (vec![0, 2], b)]);
        let failed = moved(1.1, 0.9);
        let idle = |v1: &Poly, b_failed: f64, b_lin: f64| {
            trust_region_idle(&v0, 1.1928457, (&failed, b_failed), (v1, b_lin))
        };
        // The same V again, to rounding, with the same gain (radii 0.0156 and 0.0039).
        assert!(idle(&moved(1.1, 0.9), 1.1986325, 1.1986325));
        assert!(idle(&moved(1.10001, 0.9), 1.1986325, 1.1986285));
        // Another V at the same gain (a degenerate linearised optimum): try its line search.
        assert!(!idle(&moved(1.05, 0.95), 1.1986325, 1.1986325));
        // A region that binds: a clearly smaller gain.
        assert!(!idle(&moved(1.1, 0.9), 1.1986325, 1.1960));
        // No gain, or no move, to compare against.
        assert!(!idle(&failed, 1.1928457, 1.1928457));
        assert!(!trust_region_idle(&v0, 1.2, (&v0, 1.3), (&v0, 1.3)));
    }
}
