//! Monte Carlo upper bound on the certifiable level of a shape (000 Sec 3, 003 Sec II).
//!
//! Initial conditions are drawn uniformly on the boundary `x'Nx = beta_try` (x the
//! deviation from trim, model units) and simulated. Every state on a divergent trajectory
//! is itself a divergent initial condition, so on a divergent run the bound drops to the
//! smallest `p` along it; that point is re-simulated to confirm it diverges, and the search
//! goes on at `0.995` of it. A confirmed divergent `x_div` proves that no ellipsoid
//! `{x'Nx <= beta}` with `beta >= p(x_div)` lies in the region of attraction.
//!
//! Once a divergent point is known, half of each batch is drawn near its direction (a
//! local search; every bound is still a confirmed divergent point, so this only changes
//! how fast the bound tightens). Deterministic for a given seed: sample `i` draws from its
//! own generator seeded by `(seed, i)`, batches run in parallel (rayon) and are reduced in
//! sample order.

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use roaguard_models::sim::{simulate, Outcome, PolyField, SimOptions};
use roaguard_models::PolyModel;
use serde::Serialize;
use std::time::Instant;

/// Options of the Monte Carlo search.
#[derive(Clone, Debug)]
pub struct BoundOptions {
    /// Simulation budget (each confirmation re-simulation counts).
    pub sims: usize,
    /// Seed of the sample generators.
    pub seed: u64,
    /// First level to try; `None`: start at 1 and double until a divergent run is found.
    pub beta_start: Option<f64>,
    /// Samples per parallel batch (the bound is updated between batches).
    pub batch: usize,
    /// Final time of each simulation (s).
    pub t_end: f64,
    /// Fraction of each batch drawn near the best divergent direction found so far (a
    /// Gaussian perturbation of it on the unit sphere of the shape, standard deviation
    /// [`BoundOptions::local_spread`]); the rest is uniform on the boundary.
    pub local_fraction: f64,
    /// See `local_fraction`.
    pub local_spread: f64,
}

impl Default for BoundOptions {
    fn default() -> Self {
        BoundOptions {
            sims: 10_000,
            seed: 1,
            beta_start: None,
            batch: 256,
            t_end: 30.0,
            local_fraction: 0.5,
            local_spread: 0.1,
        }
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
    /// `p(x_div)` of the best confirmed divergent initial condition; `None` when no
    /// divergent run was found (then there is no upper bound).
    pub beta_mc: Option<f64>,
    /// The divergent initial condition as a deviation from trim (model units).
    pub x_div_deviation: Option<Vec<f64>>,
    /// The same in physical units (trim added).
    pub x_div_physical: Option<Vec<f64>>,
    /// Simulations run (including confirmations and the start-level search).
    pub sims: usize,
    /// Divergent runs seen.
    pub divergent_runs: usize,
    /// Runs that neither converged nor diverged by the final time (counted as not
    /// divergent).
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

/// What one simulation tells the search.
struct Run {
    outcome: Outcome,
    /// The initial condition and its `p`.
    start: (Vec<f64>, f64),
    /// The state of smallest `p` on the trajectory, and its `p`.
    lowest: (Vec<f64>, f64),
}

fn p_of(n_mat: &DMatrix<f64>, x: &[f64]) -> f64 {
    let n = x.len();
    let mut s = 0.0;
    for i in 0..n {
        for j in 0..n {
            s += x[i] * n_mat[(i, j)] * x[j];
        }
    }
    s
}

fn diverged(o: Outcome) -> bool {
    matches!(o, Outcome::Diverged | Outcome::Blowup)
}

/// The Monte Carlo search for `model` and shape `shape` (row-major `N`, model units).
/// `progress(sims, beta)` is called after every batch.
pub fn monte_carlo_bound(
    model: &PolyModel,
    shape: &[f64],
    opt: &BoundOptions,
    mut progress: impl FnMut(usize, Option<f64>),
) -> Result<MonteCarloBound, String> {
    let n = model.dim();
    if shape.len() != n * n {
        return Err(format!(
            "shape has {} entries, expected {}",
            shape.len(),
            n * n
        ));
    }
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
    let field = PolyField::new(&model.f);
    let mut sim_opt = SimOptions::new(n);
    sim_opt.t_end = opt.t_end;
    sim_opt.record = true;
    sim_opt.max_steps = 5_000;
    // Error control alone sets the step (the default 0.1 s cap only slows slow modes).
    sim_opt.h_max = 1.0;
    let trim = model.trim();
    let run = |x0: &[f64]| -> Run {
        let r = simulate(&field, x0, &sim_opt);
        let mut lowest = (x0.to_vec(), p_of(&n_mat, x0));
        if diverged(r.outcome) {
            for (_, x) in &r.trajectory {
                if x.iter().all(|v| v.is_finite()) {
                    let p = p_of(&n_mat, x);
                    if p < lowest.1 {
                        lowest = (x.clone(), p);
                    }
                }
            }
        }
        Run {
            outcome: r.outcome,
            start: (x0.to_vec(), p_of(&n_mat, x0)),
            lowest,
        }
    };
    let l_t = chol.l().transpose();
    // Unit direction (in the shape's whitened coordinates) of a deviation x.
    let direction = |x: &[f64]| -> Vec<f64> {
        let u = &l_t * nalgebra::DVector::from_column_slice(x);
        let norm = u.norm().max(1e-300);
        u.iter().map(|v| v / norm).collect()
    };
    let sample = |i: u64, beta: f64, near: Option<&[f64]>| -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(opt.seed);
        rng.set_stream(i);
        let mut u: Vec<f64> = (0..n)
            .map(|_| rng.sample::<f64, _>(StandardNormal))
            .collect();
        if let Some(d) = near {
            u.iter_mut()
                .zip(d)
                .for_each(|(ui, di)| *ui = di + opt.local_spread * *ui);
        }
        let norm = u.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
        let u = nalgebra::DVector::from_iterator(n, u.iter().map(|v| v / norm));
        (&l_inv_t * u * beta.sqrt()).iter().copied().collect()
    };

    let start = Instant::now();
    let mut out = MonteCarloBound {
        beta_mc: None,
        x_div_deviation: None,
        x_div_physical: None,
        sims: 0,
        divergent_runs: 0,
        undecided_runs: 0,
        wall_s: 0.0,
        sims_per_s: 0.0,
        threads: rayon::current_num_threads(),
        history: Vec::new(),
        seed: opt.seed,
    };
    let mut beta_try = opt.beta_start.unwrap_or(1.0);
    let mut next_index: u64 = 0;
    let batch = opt.batch.max(1);
    while out.sims < opt.sims {
        let count = batch.min(opt.sims - out.sims);
        let idx: Vec<u64> = (next_index..next_index + count as u64).collect();
        next_index += count as u64;
        let best_dir = out.x_div_deviation.as_deref().map(direction);
        let local = (opt.local_fraction.clamp(0.0, 1.0) * count as f64) as usize;
        let runs: Vec<Run> = idx
            .par_iter()
            .enumerate()
            .map(|(j, &i)| {
                let near = if j < local { best_dir.as_deref() } else { None };
                run(&sample(i, beta_try, near))
            })
            .collect();
        out.sims += count;
        let mut found_in_batch = false;
        for r in runs {
            match r.outcome {
                Outcome::Undecided => out.undecided_runs += 1,
                o if diverged(o) => {
                    out.divergent_runs += 1;
                    found_in_batch = true;
                    let (mut x, mut p) = r.lowest;
                    if out.beta_mc.is_some_and(|b| p >= b) {
                        continue;
                    }
                    // Confirm that the lowest point diverges by itself; if it does not (or
                    // the budget is spent), fall back to the sampled initial condition,
                    // which did diverge.
                    let confirmed = out.sims < opt.sims && {
                        out.sims += 1;
                        diverged(run(&x).outcome)
                    };
                    if !confirmed {
                        (x, p) = r.start;
                    }
                    if out.beta_mc.is_some_and(|b| p >= b) {
                        continue;
                    }
                    out.beta_mc = Some(p);
                    out.x_div_deviation = Some(x);
                    out.history.push(BoundStep {
                        sims: out.sims,
                        beta: p,
                    });
                }
                _ => {}
            }
        }
        match out.beta_mc {
            Some(b) => beta_try = 0.995 * b,
            // Nothing divergent yet: try larger ellipsoids (unless the user fixed a start).
            None if !found_in_batch && opt.beta_start.is_none() => beta_try *= 2.0,
            None => {}
        }
        if beta_try > 1e12 {
            break;
        }
        progress(out.sims, out.beta_mc);
    }
    out.x_div_physical = out
        .x_div_deviation
        .as_ref()
        .map(|d| d.iter().zip(&trim).map(|(a, t)| a + t).collect());
    out.wall_s = start.elapsed().as_secs_f64();
    out.sims_per_s = out.sims as f64 / out.wall_s.max(1e-9);
    Ok(out)
}
