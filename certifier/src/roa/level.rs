//! The level searches of the gamma and beta steps for a fixed V: bisection
//! ([`maximize_level`]) or the linear step from a known certificate, and [`certify_v`],
//! which runs the gamma step and then the beta step.

use super::options::{LevelSearch, RoaOptions};
use super::problem::Problem;
use super::steps::{self, BetaCert, GammaCert, StepStats};
use roaguard_models::Poly;
use std::time::Instant;

/// level with the known multiplier, `feasible` certifies a level with a fresh multiplier.
fn linear_step<T>(
    known_level: f64,
    known: T,
    max_fixed: Option<f64>,
    backoff: f64,
    mut feasible: impl FnMut(f64) -> Option<T>,
) -> (f64, T) {
    if let Some(top) = max_fixed.filter(|t| *t > known_level) {
        let target = top - backoff * (top - known_level);
        if let Some(c) = feasible(target) {
            return (target, c);
        }
    }
    match feasible(known_level) {
        Some(c) => (known_level, c),
        None => (known_level, known),
    }
}

/// First upward steps (relative) of the gamma and beta searches from known levels
/// ([`steps::maximize_level`]), and the relative tolerances the searches stop at. The
/// iteration sets them from the growth of the previous iteration, so that a level that barely
/// moves costs two probes instead of six, and a level that moves fast is not bisected to a
/// precision the next iteration overtakes anyway.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UpSteps {
    gamma: f64,
    beta: f64,
    /// The gamma search's tolerance; `None`: `bisect_rel_tol`.
    gamma_tol: Option<f64>,
    /// The beta search's tolerance; `None`: `bisect_rel_tol`.
    beta_tol: Option<f64>,
}

/// [`UpSteps::from_growth`]: a level that grew by `g` is next searched to `g /
/// GROWTH_PER_TOLERANCE`, so that the bisection stops three halvings below the first
/// upward step `2 g`.
const GROWTH_PER_TOLERANCE: f64 = 4.0;

/// [`UpSteps::from_growth`]: the coarsest tolerance, as a multiple of `bisect_rel_tol`.
const COARSEST_TOLERANCE: f64 = 5.0;

impl UpSteps {
    /// Without history: [`LEVEL_UP_STEP`] for both, at `bisect_rel_tol`.
    pub(crate) const DEFAULT: UpSteps = UpSteps {
        gamma: LEVEL_UP_STEP,
        beta: LEVEL_UP_STEP,
        gamma_tol: None,
        beta_tol: None,
    };

    /// After a joint step, which holds gamma and spends the slack it leaves on beta: the
    /// gamma search only checks that the level does not move (its first step up is twice
    /// the tolerance `rel_tol`, three probes when it fails); beta is searched as without
    /// history. Measured on the gtm-design quartic: after every joint step the default
    /// search (5% up, then halving to `rel_tol`) probed six levels above the held one, and
    /// none certified.
    pub(super) fn after_joint_step(rel_tol: f64) -> UpSteps {
        UpSteps {
            gamma: 2.0 * rel_tol,
            ..UpSteps::DEFAULT
        }
    }

    /// Twice the relative growth of each level in the last iteration (`new / known - 1`),
    /// at least twice the bisection tolerance `rel_tol` and at most 1; the tolerance a
    /// quarter of that growth, from `rel_tol` (a level that has nearly converged) up to
    /// [`COARSEST_TOLERANCE`] times `rel_tol`. The search never returns less than its known
    /// level, so a coarse tolerance costs at most that fraction of one iteration's growth,
    /// and near convergence the searches are at `rel_tol` again.
    pub(super) fn from_growth(gamma_growth: f64, beta_growth: f64, rel_tol: f64) -> UpSteps {
        let step = |g: f64| {
            if g.is_finite() {
                (2.0 * g).clamp(2.0 * rel_tol, 1.0)
            } else {
                LEVEL_UP_STEP
            }
        };
        let tol = |g: f64| {
            g.is_finite()
                .then(|| (g / GROWTH_PER_TOLERANCE).clamp(rel_tol, COARSEST_TOLERANCE * rel_tol))
        };
        UpSteps {
            gamma: step(gamma_growth),
            beta: step(beta_growth),
            gamma_tol: tol(gamma_growth),
            beta_tol: tol(beta_growth),
        }
    }
}

/// A gamma certificate known for the V that [`certify_v`] certifies: the lower end of its
/// gamma search.
#[derive(Clone, Debug)]
pub(super) enum KnownGamma {
    /// An older V's multiplier, proved for this V (the V step's): if nothing higher
    /// certifies, the level is solved again for a fresh multiplier.
    Held(GammaCert),
    /// Solved for this V already (its multiplier is fresh).
    Fresh(GammaCert),
}

/// Gamma step then beta step for a fixed V, starting from known certificates when given
/// (their levels are then lower bounds of the search), else by bisection. `gamma_hint`
/// (without `known_g`): a level expected to be just below the optimum, for example that of
/// the lower-degree V a new degree starts from. It is tried first, and when it certifies
/// the search only steps up from it, which saves half the SDPs of a blind bracket. `up`:
/// the first upward steps from known levels.
#[allow(clippy::too_many_arguments)]
pub(super) fn certify_v(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    known_g: Option<KnownGamma>,
    known_b: Option<BetaCert>,
    gamma_hint: Option<f64>,
    up: UpSteps,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<(GammaCert, BetaCert, f64, f64)> {
    let t0 = Instant::now();
    let tol = up.gamma_tol.unwrap_or(opt.bisect_rel_tol);
    let (known_g, fresh) = match known_g {
        Some(KnownGamma::Held(k)) => (Some(k), false),
        Some(KnownGamma::Fresh(k)) => (Some(k), true),
        None => (None, false),
    };
    // Every probe of the search starts from the known certificate's end point (the same
    // one, so the result does not depend on which probe the two threads solve first).
    let start = known_g.as_ref().and_then(|k| k.end.clone());
    let probe = steps::GammaProbe {
        start: start.as_deref().into(),
        ..steps::GammaProbe::default()
    };
    let feasible_g =
        |g: f64, st: &mut StepStats| steps::gamma_feasible_from(prob, degree, v, g, probe, opt, st);
    let gc = match (known_g, opt.level_search.resolve(prob.n)) {
        (Some(k), LevelSearch::Linear) => {
            let top = steps::gamma_max_fixed(prob, v, &k.s2, opt, st);
            linear_step(k.gamma, k, top, opt.v_step_backoff, |g| feasible_g(g, st)).1
        }
        (Some(k), _) => {
            // Search upward from the known level. If nothing higher certifies, a held level
            // (the V step's, with the old multiplier) is solved again: the alternation needs
            // *fresh* multipliers for the new V (the old one is then the fallback).
            let level = k.gamma;
            let (found, cert) = maximize_level_speculative(
                feasible_g,
                Some((level, k)),
                level,
                false,
                tol,
                up.gamma,
                st,
            )?;
            if found == level && !fresh {
                feasible_g(level, st).unwrap_or(cert)
            } else {
                cert
            }
        }
        (None, _) => {
            let known = gamma_hint.and_then(|h| feasible_g(h, st).map(|c| (h, c)));
            let hint_failed = gamma_hint.is_some() && known.is_none();
            maximize_level_speculative(
                feasible_g,
                known,
                gamma_hint.unwrap_or(1.0),
                hint_failed,
                tol,
                up.gamma,
                st,
            )?
            .1
        }
    };
    let tg = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let gamma = gc.gamma;
    let shape = prob.shape_poly();
    let feasible_b = |b: f64, st: &mut StepStats| {
        steps::beta_feasible(prob, degree, v, &shape, gamma, b, opt, st)
    };
    let bc = match (known_b, opt.level_search.resolve(prob.n)) {
        // A known beta certificate is reused only if it was checked at this very gamma, so
        // that the recorded margins are always those of the recorded polynomials.
        (Some(k), LevelSearch::Linear) if k.gamma == gamma => {
            let top = steps::beta_max_fixed(prob, v, &shape, gamma, &k.s1, opt, st);
            linear_step(k.beta, k, top, opt.v_step_backoff, |b| feasible_b(b, st)).1
        }
        (known, _) => {
            // A beta known at this gamma or a lower one is still a feasible level here
            // ({V <= gamma_old} lies inside {V <= gamma}); it gets a fresh multiplier and
            // the search steps up from it. Without one (or if that solve fails) the search
            // brackets from the known beta, or from gamma, geometrically.
            let start = known.as_ref().map_or(gamma, |k| k.beta);
            let (known, start_failed) = match known.filter(|c| c.gamma <= gamma) {
                Some(c) => match feasible_b(c.beta, st) {
                    Some(fresh) => (Some((c.beta, fresh)), false),
                    None if c.gamma == gamma => (Some((c.beta, c)), false),
                    None => (None, true),
                },
                None => (None, false),
            };
            let tol = up.beta_tol.unwrap_or(opt.bisect_rel_tol);
            maximize_level_speculative(feasible_b, known, start, start_failed, tol, up.beta, st)?.1
        }
    };
    Some((gc, bc, tg, t1.elapsed().as_secs_f64()))
}

/// The first upward step of [`maximize_level`] from a known level (relative) when nothing
/// better is known.
pub const LEVEL_UP_STEP: f64 = 0.05;

/// [`maximize_level`] with each probe's likely successor solved beside it, on a second
/// thread: the successor the search would probe if this probe fails (found by running the
/// search on the outcomes known so far, without solving anything). The first probe above a
/// known level sits at twice the last iteration's growth, so it usually fails: measured on
/// the gtm-design quadratic, 65% of the guesses were right (30% when guessing that probes
/// certify). When the guess is right, two steps of the search cost one solve's time. Every outcome is a fact about its
/// level, kept whether or not the search uses it, and the result is the one the sequential
/// search returns: the same probes in the same order with the same answers. With one core
/// the successor is not solved. `feasible` records its solves in the statistics it is
/// given; the parallel ones are added to `st` afterwards.
pub(crate) fn maximize_level_speculative<T: Clone + Send>(
    feasible: impl Fn(f64, &mut StepStats) -> Option<T> + Sync,
    known: Option<(f64, T)>,
    start: f64,
    start_failed: bool,
    rel_tol: f64,
    up_step: f64,
    st: &mut StepStats,
) -> Option<(f64, T)> {
    let known_level = known.as_ref().map(|k| k.0);
    let two_cores = std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
    let mut memo: Vec<(f64, Option<T>)> = Vec::new();
    // The first level the search asks for whose outcome is neither known nor guessed (the
    // guess: the level `guessed_failing` does not certify).
    let next_unknown = |memo: &[(f64, Option<T>)], guessed_failing: Option<f64>| {
        let mut missing = None;
        let _ = maximize_level(
            |x| {
                if missing.is_some() {
                    return None;
                }
                if let Some((_, outcome)) = memo.iter().find(|(l, _)| *l == x) {
                    return outcome.as_ref().map(|_| ());
                }
                if guessed_failing == Some(x) {
                    return None;
                }
                missing = Some(x);
                None
            },
            known_level.map(|l| (l, ())),
            start,
            start_failed,
            rel_tol,
            up_step,
        );
        missing
    };
    while let Some(p) = next_unknown(&memo, None) {
        let q = if two_cores {
            next_unknown(&memo, Some(p)).filter(|q| *q != p)
        } else {
            None
        };
        match q {
            Some(q) => {
                let (mut st_p, mut st_q) = (StepStats::default(), StepStats::default());
                let _both_cores = crate::sos::SideBySide::enter();
                let (at_p, at_q) = std::thread::scope(|scope| {
                    let other = scope.spawn(|| feasible(q, &mut st_q));
                    let at_p = feasible(p, &mut st_p);
                    // A probe that panicked (none should: solver panics are contained)
                    // is a level that did not certify.
                    (at_p, other.join().unwrap_or(None))
                });
                st.merge(&st_p);
                st.merge(&st_q);
                st.speculative += 1;
                memo.push((p, at_p));
                memo.push((q, at_q));
            }
            None => {
                let at_p = feasible(p, st);
                memo.push((p, at_p));
            }
        }
    }
    maximize_level(
        |x| {
            memo.iter()
                .find(|(l, _)| *l == x)
                .and_then(|(_, outcome)| outcome.clone())
        },
        known,
        start,
        start_failed,
        rel_tol,
        up_step,
    )
}

/// Maximises a level by bisection. `feasible(level)` returns a certificate or `None`.
/// Starts from a known feasible `(lo, cert)` when given and searches upward from it, first at
/// `lo (1 + up_step)`, then with steps 4 times larger while those certify. Without one it
/// starts from `start`, searching geometrically (factors of 4) in both directions; with
/// `start` already known to fail (`start_failed`, e.g. a hint the caller tried) it searches
/// only downwards from it, without solving it again, first at `start / (1 + up_step)`.
/// Stops when the bracket is within `rel_tol` (relative).
pub fn maximize_level<T>(
    mut feasible: impl FnMut(f64) -> Option<T>,
    known: Option<(f64, T)>,
    start: f64,
    start_failed: bool,
    rel_tol: f64,
    up_step: f64,
) -> Option<(f64, T)> {
    let (mut lo, mut best, mut hi) = match known {
        Some((l, c)) => {
            let mut hi = l * (1.0 + up_step);
            let mut lo = l;
            let mut best = c;
            // Expand upward while feasible.
            let mut grow = 0;
            loop {
                match feasible(hi) {
                    Some(c) if grow < 12 => {
                        lo = hi;
                        best = c;
                        hi = lo * (1.0 + up_step * 4f64.powi(grow + 1));
                        grow += 1;
                    }
                    Some(c) => {
                        return Some((hi, c));
                    }
                    None => break,
                }
            }
            (lo, best, hi)
        }
        None => {
            let mut x = start;
            let first = if start_failed { None } else { feasible(x) };
            match first {
                Some(c) => {
                    let mut lo = x;
                    let mut best = c;
                    let mut steps = 0;
                    loop {
                        x *= 4.0;
                        steps += 1;
                        match feasible(x) {
                            Some(c) if steps < 20 => {
                                lo = x;
                                best = c;
                            }
                            Some(c) => return Some((x, c)),
                            None => break (lo, best, x),
                        }
                    }
                }
                None => {
                    // A failed hint is usually a slight overshoot: step down from it as
                    // the upward search steps up (`up_step`, then 4 times larger). A blind
                    // start divides by 4 at once.
                    let mut hi = x;
                    let mut steps = 0;
                    loop {
                        x = if start_failed {
                            start / (1.0 + up_step * 4f64.powi(steps))
                        } else {
                            x / 4.0
                        };
                        steps += 1;
                        if steps > 20 {
                            return None;
                        }
                        if let Some(c) = feasible(x) {
                            break (x, c, hi);
                        }
                        hi = x;
                    }
                }
            }
        }
    };
    while (hi - lo) > rel_tol * lo {
        let mid = 0.5 * (lo + hi);
        match feasible(mid) {
            Some(c) => {
                lo = mid;
                best = c;
            }
            None => hi = mid,
        }
    }
    Some((lo, best))
}

#[cfg(test)]
mod tests {
    use super::{maximize_level, UpSteps};

    /// Runs [`maximize_level`] against "feasible up to 3": returns the level and the probes.
    fn search(known: Option<f64>, start: f64, start_failed: bool, up: f64) -> (f64, Vec<f64>) {
        let mut probes = Vec::new();
        let found = maximize_level(
            |x| {
                probes.push(x);
                (x <= 3.0).then_some(x)
            },
            known.map(|k| (k, k)),
            start,
            start_failed,
            1e-3,
            up,
        );
        let (level, cert) = found.expect("a feasible level exists");
        assert_eq!(level, cert);
        (level, probes)
    }

    #[test]
    fn the_speculative_search_returns_what_the_sequential_one_returns() {
        use super::super::steps::StepStats;
        use super::maximize_level_speculative;
        use std::sync::Mutex;
        for (known, start, failed, up) in [
            (None, 1.0, false, 0.05),
            (None, 20.0, true, 0.05),
            (Some(2.9), 0.0, false, 0.05),
            (Some(2.999), 0.0, false, 0.002),
            (None, 3.03, true, 0.05),
        ] {
            let (level, sequential) = search(known, start, failed, up);
            let expected = Some((level, level));
            let probed = Mutex::new(Vec::new());
            let mut st = StepStats::default();
            let found = maximize_level_speculative(
                |x, st: &mut StepStats| {
                    st.solves += 1;
                    probed.lock().unwrap().push(x);
                    (x <= 3.0).then_some(x)
                },
                known.map(|k| (k, k)),
                start,
                failed,
                1e-3,
                up,
                &mut st,
            );
            assert_eq!(found, expected, "{known:?} {start} {failed}");
            let probed = probed.into_inner().unwrap();
            // Every level the sequential search solves is solved, once; the speculative
            // ones come on top, and each is counted.
            for x in &sequential {
                assert_eq!(
                    probed.iter().filter(|p| *p == x).count(),
                    1,
                    "{x} in {probed:?}"
                );
            }
            assert_eq!(st.solves, probed.len());
            assert!(probed.len() <= 2 * sequential.len(), "{probed:?}");
        }
    }

    #[test]
    fn a_fast_growing_level_is_searched_coarsely_and_a_converging_one_finely() {
        use super::UpSteps;
        let rel_tol = 2e-3;
        // Gamma grew 4%: step 8%, tolerance 1% (a quarter of the growth, under the cap of
        // 5 rel_tol). Beta grew 0.01%: step 2 rel_tol, tolerance rel_tol.
        let up = UpSteps::from_growth(0.04, 1e-4, rel_tol);
        assert!((up.gamma - 0.08).abs() < 1e-15, "{up:?}");
        assert_eq!(up.gamma_tol, Some(0.01));
        assert_eq!(up.beta, 2.0 * rel_tol);
        assert_eq!(up.beta_tol, Some(rel_tol));
        // A huge growth is capped at 5 rel_tol; an unknown one keeps the defaults.
        let up = UpSteps::from_growth(3.0, f64::NAN, rel_tol);
        assert_eq!(up.gamma_tol, Some(5.0 * rel_tol));
        assert_eq!(up.beta_tol, None);
        assert_eq!(up.beta, super::LEVEL_UP_STEP);
        // The coarse search stops within its tolerance of the optimum, never below the known
        // level, with fewer probes than the fine one.
        let (coarse, coarse_probes) = {
            let mut probes = Vec::new();
            let found = maximize_level(
                |x| {
                    probes.push(x);
                    (x <= 3.0).then_some(x)
                },
                Some((2.9, 2.9)),
                0.0,
                false,
                0.01,
                0.08,
            );
            (found.map(|f| f.0), probes)
        };
        let coarse = coarse.expect("the known level certifies");
        assert!((3.0 * (1.0 - 0.01)..=3.0).contains(&coarse), "{coarse}");
        let (_, fine_probes) = search(Some(2.9), 0.0, false, 0.08);
        assert!(
            coarse_probes.len() < fine_probes.len(),
            "{coarse_probes:?} against {fine_probes:?}"
        );
    }

    #[test]
    fn maximize_level_brackets_and_bisects() {
        for (known, start, failed) in [
            (None, 1.0, false),
            (None, 20.0, true),
            (Some(2.9), 0.0, false),
        ] {
            let (level, probes) = search(known, start, failed, 0.05);
            assert!(
                (3.0 * (1.0 - 1e-3)..=3.0).contains(&level),
                "{level} from {probes:?}"
            );
            if failed {
                assert!(
                    !probes.contains(&start),
                    "re-solved the failed start: {probes:?}"
                );
            }
        }
    }

    #[test]
    fn maximize_level_steps_down_gently_from_a_failed_hint() {
        // A hint 1% above the optimum: the first probe below it already certifies.
        let (level, probes) = search(None, 3.03, true, 0.05);
        assert!(level >= 3.0 * (1.0 - 1e-3), "{level}");
        assert!((probes[0] - 3.03 / 1.05).abs() < 1e-12, "{probes:?}");
        assert!(probes.len() <= 7, "{probes:?}");
    }

    #[test]
    fn maximize_level_small_up_step_saves_probes_near_the_optimum() {
        let (_, wide) = search(Some(2.999), 0.0, false, 0.05);
        let (level, narrow) = search(Some(2.999), 0.0, false, 0.002);
        assert!(level >= 2.999);
        assert!(narrow.len() < wide.len(), "{narrow:?} against {wide:?}");
    }

    #[test]
    fn after_a_joint_step_a_held_optimum_costs_three_probes() {
        // The known level is the optimum (nothing above it certifies).
        let probes = |up: UpSteps| {
            let mut probes = Vec::new();
            let found = maximize_level(
                |x| {
                    probes.push(x);
                    (x <= 1.0).then_some(())
                },
                Some((1.0, ())),
                1.0,
                false,
                2e-3,
                up.gamma,
            );
            assert_eq!(found.map(|f| f.0), Some(1.0));
            probes
        };
        let held = probes(UpSteps::after_joint_step(2e-3));
        assert!(held.len() <= 3, "{held:?}");
        let default = probes(UpSteps::DEFAULT);
        assert!(default.len() >= held.len() + 3, "{default:?}");
        assert_eq!(UpSteps::after_joint_step(2e-3).beta, UpSteps::DEFAULT.beta);
    }
}
