//! Monte Carlo upper bound on the certifiable level of a shape (000 Sec 3, 003 Sec II).
//!
//! A state `x` (deviation from trim, model units) **refutes** the level `p(x) = x'Nx`
//! when its trajectory does not return to the trim: then no ellipsoid `{x'Nx <= beta}`
//! with `beta >= p(x)` lies in the region of attraction. A run *returns* when it enters a
//! small neighbourhood of the trim that is provably in the region of attraction (a level
//! set of the linearisation's Lyapunov function on which the nonlinear terms cannot undo
//! the decrease, [`ReturnRegion`]). It *does not return* when it escapes, blows up, or,
//! after a second, longer simulation, still has not returned and has stopped approaching
//! the trim (it settled at another equilibrium or on a limit cycle). Runs that are still
//! approaching slowly are *undecided* and refute nothing.
//!
//! The search goes along rays. For a direction `u` (a point of the unit ellipsoid
//! `u'Nu = 1`) the state at level `b` is `sqrt(b) u`. A ray is tried just below the best
//! refuted level so far; if that state does not return, the ray's first crossing is
//! bracketed by halving the level until a state returns, then bisected to a relative
//! width of [`BoundOptions::rel_tol`]. So the result does not depend on the starting level.
//! Every state on a trajectory that does not return does not return either, so the lowest
//! `p` along such a trajectory is a candidate too (confirmed by its own run).
//!
//! Directions are drawn uniformly, and once a refuting state is known, a share of them
//! near the best direction (Gaussian perturbations on several scales). Deterministic for a
//! given seed: ray `i` draws from its own generator seeded by `(seed, i)`, rays run in
//! parallel batches (rayon) and are reduced in ray order.

use crate::error::{check_range, Error};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use roaguard_models::sim::{simulate, Dynamics, Outcome, PolyField, SimOptions};
use roaguard_models::{linear, PolyModel};
use serde::Serialize;
use std::time::Instant;

/// Options of the Monte Carlo search.
#[derive(Clone, Debug)]
pub struct BoundOptions {
    /// Simulation budget (every run counts, second looks included).
    pub sims: usize,
    /// Seed of the direction generators.
    pub seed: u64,
    /// First level to try (default 1; the result does not depend on it).
    pub beta_start: Option<f64>,
    /// Rays per parallel batch (the best level is updated between batches).
    pub batch: usize,
    /// Final time of the first simulation of a state (s); the second look runs
    /// `max(10 t_end, 20 / sigma)`, sigma the slowest decay rate of the linearisation.
    pub t_end: f64,
    /// Share of the rays drawn near the best direction once one is known.
    pub local_fraction: f64,
    /// Largest standard deviation of those perturbations (on the unit sphere of the shape);
    /// each ray draws its own from `local_spread * [0.01, 1]`, log-uniformly.
    pub local_spread: f64,
    /// Relative width to which a ray's crossing is bisected.
    pub rel_tol: f64,
}

impl Default for BoundOptions {
    fn default() -> Self {
        BoundOptions {
            sims: 10_000,
            seed: 1,
            beta_start: None,
            batch: 64,
            t_end: 30.0,
            local_fraction: 0.5,
            local_spread: 0.3,
            rel_tol: 1e-3,
        }
    }
}

impl BoundOptions {
    /// Checks every option against its range.
    pub fn validate(&self) -> Result<(), Error> {
        if !(1..=100_000_000).contains(&self.sims) {
            return Err(Error::InvalidOption {
                option: "--sims (sims)",
                value: self.sims.to_string(),
                expected: "from 1 to 100000000",
            });
        }
        if let Some(b) = self.beta_start {
            check_range("--beta-start", b, 1e-300, 1e300, "a positive, finite level")?;
        }
        check_range(
            "--t-end (t_end)",
            self.t_end,
            1e-3,
            1e6,
            "in [0.001, 1e6] seconds",
        )?;
        check_range("local_fraction", self.local_fraction, 0.0, 1.0, "in [0, 1]")?;
        check_range(
            "local_spread",
            self.local_spread,
            1e-6,
            10.0,
            "in [1e-6, 10]",
        )?;
        check_range("rel_tol", self.rel_tol, 1e-9, 0.1, "in [1e-9, 0.1]")?;
        if self.batch == 0 {
            return Err(Error::InvalidOption {
                option: "batch",
                value: "0".into(),
                expected: "at least 1",
            });
        }
        Ok(())
    }
}

/// One improvement of the bound.
#[derive(Clone, Debug, Serialize)]
pub struct BoundStep {
    /// Simulations run when it was found.
    pub sims: usize,
    /// The new bound `p(x_div)`.
    pub beta: f64,
}

/// Result of the Monte Carlo search.
#[derive(Clone, Debug, Serialize)]
pub struct MonteCarloBound {
    /// `p(x_div)` of the best refuting state; `None` when every state tried returned (then
    /// there is no upper bound).
    pub beta_mc: Option<f64>,
    /// The refuting state as a deviation from trim (model units).
    pub x_div_deviation: Option<Vec<f64>>,
    /// The same in physical units (trim added).
    pub x_div_physical: Option<Vec<f64>>,
    /// How its trajectory leaves: `escapes` (to infinity, or blows up) or `settles away`
    /// (at another equilibrium or on a limit cycle).
    pub x_div_fate: Option<String>,
    /// Simulations run.
    pub sims: usize,
    /// Runs that did not return to trim.
    pub divergent_runs: usize,
    /// Runs that were still approaching the trim at the end of the second look (they refute
    /// nothing).
    pub undecided_runs: usize,
    /// Wall time (s).
    pub wall_s: f64,
    /// Simulations per second.
    pub sims_per_s: f64,
    /// Threads used.
    pub threads: usize,
    /// Every improvement of the bound.
    pub history: Vec<BoundStep>,
    /// The seed.
    pub seed: u64,
}

/// A neighbourhood of the trim that lies in the region of attraction: the level set
/// `{x'Px < c}`, where `A'P + PA = -I` and `c = lambda_min(P) r^2`, with `r` such that on
/// the ball `|x| <= r` the nonlinear terms `g = f - Ax` satisfy `2 |P| |g(x)| < |x| / 2`
/// (a bound from the coefficients: `|g_i(x)| <= sum |c| |x|^deg`), so that
/// `d/dt x'Px <= -|x|^2 / 2 < 0` on the level set, which lies in the ball.
pub struct ReturnRegion {
    /// `P`, row-major.
    pub p: Vec<f64>,
    /// The level `c`.
    pub level: f64,
}

impl ReturnRegion {
    /// The region of `model` (whose trim must be exponentially stable). The bound is taken
    /// in balanced coordinates `y = D x` (`D` from the diagonal of the first `P`), so that
    /// states in very different units do not make it needlessly small.
    pub fn of(model: &PolyModel) -> Result<ReturnRegion, Error> {
        let n = model.dim();
        let eye: Vec<f64> = (0..n * n)
            .map(|k| if k % (n + 1) == 0 { 1.0 } else { 0.0 })
            .collect();
        let lyap = |a: &[f64]| {
            linear::lyapunov(a, &eye, n).ok_or_else(|| {
                Error::Other("the Lyapunov equation A'P + PA = -I has no solution".into())
            })
        };
        let p_x = lyap(&model.linearization())?;
        let d: Vec<f64> = (0..n).map(|i| p_x[i * n + i].max(1e-300).sqrt()).collect();
        // f_y(y) = D f(D^-1 y).
        let d_inv: Vec<f64> = (0..n * n)
            .map(|k| {
                if k % (n + 1) == 0 {
                    1.0 / d[k / (n + 1)]
                } else {
                    0.0
                }
            })
            .collect();
        let f_y: Vec<roaguard_models::Poly> = model
            .f
            .iter()
            .enumerate()
            .map(|(i, fi)| fi.linear_change(&d_inv).scale(d[i]))
            .collect();
        let a_y = roaguard_models::poly::jacobian_at(&f_y, &vec![0.0; n]);
        let p = lyap(&a_y)?;
        let ev = linear::symmetric_eigenvalues(&p, n);
        let (lo, hi) = (ev[0], ev[n - 1]);
        if !(lo > 0.0 && hi.is_finite()) {
            return Err(Error::Other(
                "the linearisation's Lyapunov matrix is not positive definite".into(),
            ));
        }
        // |g(y)| <= sqrt(sum_i (sum_k |c_ik| r^(d_ik - 2))^2) |y|^2 on |y| <= r.
        let g_bound = |r: f64| -> f64 {
            f_y.iter()
                .map(|fi| {
                    let s: f64 = fi
                        .terms()
                        .filter(|(m, _)| m.degree() >= 2)
                        .map(|(m, c)| c.abs() * r.powi(m.degree() as i32 - 2))
                        .sum();
                    s * s
                })
                .sum::<f64>()
                .sqrt()
        };
        // The largest r of a halving sequence from 1e3 with 2 |P| C(r) r < 1/2.
        let mut r = 1e3f64;
        while r > 1e-12 && 2.0 * hi * g_bound(r) * r >= 0.5 {
            r *= 0.5;
        }
        // Back in x: y'P y = x' (D P D) x.
        let p_back: Vec<f64> = (0..n * n).map(|k| d[k / n] * p[k] * d[k % n]).collect();
        Ok(ReturnRegion {
            p: p_back,
            level: lo * r * r,
        })
    }
}

/// How one state's trajectory ends.
#[derive(Clone, Debug)]
enum Fate {
    Returns,
    /// Does not return: the state of smallest `p` on the trajectory, its `p`, and how.
    Leaves {
        lowest: (Vec<f64>, f64),
        how: &'static str,
    },
    Undecided,
}

/// Runs states and says whether they return (see the module docs).
struct Judge {
    field: std::sync::Arc<dyn Dynamics + Send + Sync>,
    shape: DMatrix<f64>,
    first: SimOptions,
    second: SimOptions,
}

impl Judge {
    /// The judge for `model` with the shape `n_mat` (its `sqrt(p)` measures how far a
    /// state is), first runs of `t_end` seconds.
    fn new(
        model: &PolyModel,
        field: std::sync::Arc<dyn Dynamics + Send + Sync>,
        n_mat: DMatrix<f64>,
        t_end: f64,
    ) -> Result<Judge, Error> {
        let n = model.dim();
        let region = ReturnRegion::of(model)?;
        let slowest = model
            .eigenvalues()
            .iter()
            .map(|(re, _)| -re)
            .fold(f64::INFINITY, f64::min);
        let mut first = SimOptions::new(n);
        first.t_end = t_end;
        first.record = true;
        first.max_steps = 20_000;
        // Error control alone sets the step (the default 0.1 s cap only slows slow modes).
        first.h_max = 1.0;
        first.converge_radius = vec![0.0; n];
        first.converge_level_set = Some((region.p, region.level));
        let mut second = first.clone();
        second.t_end = (10.0 * t_end).max(20.0 / slowest).min(1e6);
        second.max_steps = 200_000;
        Ok(Judge {
            field,
            shape: n_mat,
            first,
            second,
        })
    }

    fn p(&self, x: &[f64]) -> f64 {
        let v = DVector::from_column_slice(x);
        (v.transpose() * &self.shape * &v)[(0, 0)]
    }

    fn lowest<'b>(&self, traj: impl Iterator<Item = &'b Vec<f64>>) -> (Vec<f64>, f64) {
        let mut best: Option<(Vec<f64>, f64)> = None;
        for x in traj.filter(|x| x.iter().all(|v| v.is_finite())) {
            let p = self.p(x);
            if best.as_ref().is_none_or(|b| p < b.1) {
                best = Some((x.clone(), p));
            }
        }
        best.unwrap_or((Vec::new(), f64::INFINITY))
    }

    /// The fate of `x0` and the simulations it took (1 or 2).
    fn judge(&self, x0: &[f64]) -> (Fate, usize) {
        let r1 = simulate(self.field.as_ref(), x0, &self.first);
        let escaped = |o: Outcome| matches!(o, Outcome::Diverged | Outcome::Blowup);
        match r1.outcome {
            Outcome::Converged => return (Fate::Returns, 1),
            o if escaped(o) => {
                let lowest = self.lowest(r1.trajectory.iter().map(|(_, x)| x));
                return (
                    Fate::Leaves {
                        lowest,
                        how: "escapes",
                    },
                    1,
                );
            }
            _ => {}
        }
        let r2 = simulate(self.field.as_ref(), &r1.x, &self.second);
        let lowest = || {
            self.lowest(
                r1.trajectory
                    .iter()
                    .chain(r2.trajectory.iter())
                    .map(|(_, x)| x),
            )
        };
        let fate = match r2.outcome {
            Outcome::Converged => Fate::Returns,
            o if escaped(o) => Fate::Leaves {
                lowest: lowest(),
                how: "escapes",
            },
            _ if self.settled_away(&r2.trajectory, r2.t) => Fate::Leaves {
                lowest: lowest(),
                how: "settles away",
            },
            _ => Fate::Undecided,
        };
        (fate, 2)
    }

    /// Whether a trajectory of duration `t_end` stopped approaching the trim: its largest
    /// `sqrt(p)` over the last quarter is at least 0.9 of that over the quarter before.
    fn settled_away(&self, traj: &[(f64, Vec<f64>)], t_end: f64) -> bool {
        let peak = |a: f64, b: f64| {
            traj.iter()
                .filter(|(t, _)| *t >= a * t_end && *t <= b * t_end)
                .map(|(_, x)| self.p(x).sqrt())
                .fold(0.0, f64::max)
        };
        let (earlier, last) = (peak(0.5, 0.75), peak(0.75, 1.0));
        earlier > 0.0 && last >= 0.9 * earlier
    }
}

/// What one ray found: the lowest refuting state, if any, and the simulations used.
struct RayResult {
    found: Option<(Vec<f64>, f64, &'static str)>,
    sims: usize,
    leaves: usize,
    undecided: usize,
}

/// The Monte Carlo search for `model` and shape `shape` (row-major `N`, model units).
/// `progress(sims, beta)` is called after every batch; it returns `()`, or a `ControlFlow`
/// whose `Break` ends the search there (what was found so far is still an upper bound).
pub fn monte_carlo_bound<R: crate::roa::Proceed>(
    model: &PolyModel,
    shape: &[f64],
    opt: &BoundOptions,
    progress: impl FnMut(usize, Option<f64>) -> R,
) -> Result<MonteCarloBound, Error> {
    let field = std::sync::Arc::new(PolyField::new(&model.f));
    monte_carlo_bound_on(model, field, shape, opt, progress)
}

/// [`monte_carlo_bound`] with the trajectories simulated on `field` (deviations from the
/// model's trim) instead of the model's polynomial: for example the exact equations of a
/// non-polynomial model, with `model` its expansion (which only sets the return test near
/// trim and the time scale).
pub fn monte_carlo_bound_on<R: crate::roa::Proceed>(
    model: &PolyModel,
    field: std::sync::Arc<dyn Dynamics + Send + Sync>,
    shape: &[f64],
    opt: &BoundOptions,
    mut progress: impl FnMut(usize, Option<f64>) -> R,
) -> Result<MonteCarloBound, Error> {
    opt.validate()?;
    let n = model.dim();
    if shape.len() != n * n {
        return Err(Error::Other(format!(
            "shape has {} entries, expected {}",
            shape.len(),
            n * n
        )));
    }
    model.validate()?;
    model.check_exponentially_stable()?;
    let n_mat = DMatrix::from_row_slice(n, n, shape);
    let chol = n_mat
        .clone()
        .cholesky()
        .ok_or("shape matrix N is not positive definite")?;
    // x = sqrt(beta) L^-T u maps the unit sphere onto x'Nx = beta.
    let l_inv_t = chol
        .l()
        .try_inverse()
        .ok_or("shape matrix N is singular")?
        .transpose();
    let l_t = chol.l().transpose();
    let judge = Judge::new(model, field, n_mat, opt.t_end)?;
    // Unit direction (in the shape's whitened coordinates) of a deviation x.
    let direction = |x: &[f64]| -> Vec<f64> {
        let u = &l_t * DVector::from_column_slice(x);
        let norm = u.norm().max(1e-300);
        u.iter().map(|v| v / norm).collect()
    };
    let at_level = |u: &[f64], beta: f64| -> Vec<f64> {
        (&l_inv_t * DVector::from_column_slice(u) * beta.sqrt())
            .iter()
            .copied()
            .collect()
    };
    let draw = |i: u64, near: Option<&[f64]>| -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(opt.seed);
        rng.set_stream(i);
        let mut u: Vec<f64> = (0..n)
            .map(|_| rng.sample::<f64, _>(StandardNormal))
            .collect();
        if let Some(d) = near {
            let spread = opt.local_spread * 0.01f64.powf(rng.random::<f64>());
            u.iter_mut()
                .zip(d)
                .for_each(|(ui, di)| *ui = di + spread * *ui);
        }
        let norm = u.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
        u.iter().map(|v| v / norm).collect()
    };
    // One ray below `ceiling`, with at most `budget` simulations.
    let ray = |u: &[f64], ceiling: f64, budget: usize| -> RayResult {
        let mut out = RayResult {
            found: None,
            sims: 0,
            leaves: 0,
            undecided: 0,
        };
        let try_level = |beta: f64, out: &mut RayResult| -> Option<(Vec<f64>, f64, &'static str)> {
            let x = at_level(u, beta);
            let (fate, used) = judge.judge(&x);
            out.sims += used;
            match fate {
                Fate::Leaves { lowest, how } => {
                    out.leaves += 1;
                    // The lowest state along the trajectory refutes a smaller level when
                    // its own run does not return either.
                    if lowest.1 < 0.999 * beta && out.sims < budget {
                        let (f2, used2) = judge.judge(&lowest.0);
                        out.sims += used2;
                        if let Fate::Leaves { how: how2, .. } = f2 {
                            return Some((lowest.0, lowest.1, how2));
                        }
                    }
                    Some((x, beta, how))
                }
                Fate::Undecided => {
                    out.undecided += 1;
                    None
                }
                Fate::Returns => None,
            }
        };
        let top = ceiling * (1.0 - 2.0 * opt.rel_tol);
        let Some(mut hi) = try_level(top, &mut out) else {
            return out;
        };
        // Bracket: halve until a state returns.
        let mut lo = hi.1 * 0.5;
        loop {
            if out.sims >= budget || lo < ceiling * 1e-12 {
                out.found = Some(hi);
                return out;
            }
            match try_level(lo, &mut out) {
                Some(h) => {
                    hi = h;
                    lo = hi.1 * 0.5;
                }
                None => break,
            }
        }
        // Bisect (geometrically) to the relative width.
        while hi.1 / lo > 1.0 + opt.rel_tol && out.sims < budget {
            let mid = (lo * hi.1).sqrt();
            match try_level(mid, &mut out) {
                Some(h) => hi = h,
                None => lo = mid,
            }
        }
        out.found = Some(hi);
        out
    };

    let start = Instant::now();
    let mut out = MonteCarloBound {
        beta_mc: None,
        x_div_deviation: None,
        x_div_physical: None,
        x_div_fate: None,
        sims: 0,
        divergent_runs: 0,
        undecided_runs: 0,
        wall_s: 0.0,
        sims_per_s: 0.0,
        threads: rayon::current_num_threads(),
        history: Vec::new(),
        seed: opt.seed,
    };
    let mut ceiling = opt.beta_start.unwrap_or(1.0);
    let mut next_ray: u64 = 0;
    while out.sims < opt.sims {
        let left = opt.sims - out.sims;
        // Each ray may use up to 40 simulations; a batch never exceeds the budget left.
        let rays = opt.batch.min(left.div_ceil(2)).max(1);
        let per_ray = (left / rays).clamp(1, 40);
        let best_dir = out.x_div_deviation.as_deref().map(direction);
        let local = (opt.local_fraction * rays as f64) as usize;
        let results: Vec<RayResult> = (0..rays)
            .into_par_iter()
            .map(|j| {
                let near = if j < local { best_dir.as_deref() } else { None };
                let u = draw(next_ray + j as u64, near);
                ray(&u, ceiling, per_ray)
            })
            .collect();
        next_ray += rays as u64;
        let mut found_any = false;
        for r in results {
            out.sims += r.sims;
            out.divergent_runs += r.leaves;
            out.undecided_runs += r.undecided;
            if let Some((x, p, how)) = r.found {
                found_any = true;
                if out.beta_mc.is_none_or(|b| p < b) {
                    out.beta_mc = Some(p);
                    out.x_div_deviation = Some(x);
                    out.x_div_fate = Some(how.to_string());
                    out.history.push(BoundStep {
                        sims: out.sims,
                        beta: p,
                    });
                }
            }
        }
        match out.beta_mc {
            Some(b) => ceiling = b,
            // Nothing refuted yet: try larger ellipsoids.
            None if !found_any => ceiling *= 4.0,
            None => {}
        }
        if progress(out.sims, out.beta_mc).stops() {
            log::warn!("Monte Carlo search stopped after {} simulations", out.sims);
            break;
        }
        if ceiling > 1e12 {
            break;
        }
    }
    let trim = model.trim();
    out.x_div_physical = out
        .x_div_deviation
        .as_ref()
        .map(|d| d.iter().zip(&trim).map(|(a, t)| a + t).collect());
    out.wall_s = start.elapsed().as_secs_f64();
    out.sims_per_s = out.sims as f64 / out.wall_s.max(1e-9);
    Ok(out)
}

/// Whether the trajectory of `model` from `x0` (deviation from trim, model units) returns
/// to the trim, by the rule `roaguard bound` uses: `Some(true)` when it enters the
/// neighbourhood of [`ReturnRegion`], `Some(false)` when it escapes or settles away, `None`
/// when it is still approaching at the end of the second look. `shape` (row-major `N`)
/// measures the approach; `t_end` is the first run's horizon (s).
pub fn returns_to_trim(
    model: &PolyModel,
    shape: &[f64],
    x0: &[f64],
    t_end: f64,
) -> Result<Option<bool>, Error> {
    let n = model.dim();
    model.check_exponentially_stable()?;
    let judge = Judge::new(
        model,
        std::sync::Arc::new(PolyField::new(&model.f)),
        DMatrix::from_row_slice(n, n, shape),
        t_end,
    )?;
    Ok(match judge.judge(x0).0 {
        Fate::Returns => Some(true),
        Fate::Leaves { .. } => Some(false),
        Fate::Undecided => None,
    })
}
