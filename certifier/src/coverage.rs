//! Coverage of a certificate (issue 6's measure): on a grid over the model's validity box
//! in a plane of two states (the others at trim), the fraction of the points from which the
//! model returns to trim that lie in the certified set `{V <= gamma}`.
//!
//! Each grid point is simulated (Dormand-Prince, 30 s). A point counts as stable when the
//! run converges or ends within 1e-3 (model units) of trim; as unstable when it diverges.
//! Runs that do neither are counted apart. A certified point that is not stable would
//! contradict the certificate and is reported (it must never happen).

use crate::certificate::certificate_v;
use crate::error::Error;
use rayon::prelude::*;
use roaguard_models::sim::{simulate, Outcome, PolyField, SimOptions};
use roaguard_models::PolyModel;
use roaguard_shared::Certificate;
use serde::Serialize;
use std::time::Instant;

/// The coverage measurement.
#[derive(Clone, Debug, Serialize)]
pub struct Coverage {
    /// States on the two grid axes.
    pub plane: (usize, usize),
    /// Points per axis.
    pub grid: usize,
    /// Grid points from which the model returns to trim.
    pub stable: usize,
    /// Grid points that diverge.
    pub unstable: usize,
    /// Grid points neither converged nor diverged within the final time.
    pub undecided: usize,
    /// Grid points in `{V <= gamma}`.
    pub certified: usize,
    /// Certified points that are stable.
    pub certified_stable: usize,
    /// Certified points that are *not* stable (must be 0).
    pub certified_not_stable: usize,
    /// `certified_stable / stable`.
    pub coverage: f64,
    /// Wall time (s).
    pub wall_s: f64,
}

/// Measures the coverage of `cert` for `model` on a `grid x grid` grid over the validity
/// box in the plane of states `plane`.
pub fn coverage(
    model: &PolyModel,
    cert: &Certificate,
    plane: (usize, usize),
    grid: usize,
) -> Result<Coverage, Error> {
    let n = model.dim();
    let bx = model
        .validity
        .as_ref()
        .ok_or_else(|| format!("model '{}' has no validity box to grid", model.name))?;
    if cert.dim() != n || plane.0 >= n || plane.1 >= n || plane.0 == plane.1 || grid < 2 {
        return Err("coverage: bad plane, grid or certificate dimension".into());
    }
    let start = Instant::now();
    let trim = model.trim();
    let v = certificate_v(cert);
    let field = PolyField::new(&model.f);
    let mut opt = SimOptions::new(n);
    opt.t_end = 30.0;
    opt.h_max = 1.0;
    opt.max_steps = 5000;
    let (i, j) = plane;
    let axis = |k: usize, g: usize| {
        let iv = bx[k];
        iv.lo + (iv.hi - iv.lo) * g as f64 / (grid - 1) as f64 - trim[k]
    };
    let points: Vec<(usize, usize)> = (0..grid)
        .flat_map(|a| (0..grid).map(move |b| (a, b)))
        .collect();
    let results: Vec<(bool, Outcome, bool)> = points
        .par_iter()
        .map(|&(a, b)| {
            let mut dx = vec![0.0; n];
            dx[i] = axis(i, a);
            dx[j] = axis(j, b);
            let z: Vec<f64> = (0..n)
                .map(|r| (0..n).map(|c| cert.transform[r * n + c] * dx[c]).sum())
                .collect();
            let certified = v.eval(&z) <= cert.gamma;
            let r = simulate(&field, &dx, &opt);
            let near = r.x.iter().all(|x| x.abs() < 1e-3);
            (certified, r.outcome, near)
        })
        .collect();
    let mut c = Coverage {
        plane,
        grid,
        stable: 0,
        unstable: 0,
        undecided: 0,
        certified: 0,
        certified_stable: 0,
        certified_not_stable: 0,
        coverage: 0.0,
        wall_s: 0.0,
    };
    for (certified, outcome, near) in results {
        let stable = outcome == Outcome::Converged || (outcome == Outcome::Undecided && near);
        match outcome {
            _ if stable => c.stable += 1,
            Outcome::Diverged | Outcome::Blowup => c.unstable += 1,
            _ => c.undecided += 1,
        }
        if certified {
            c.certified += 1;
            if stable {
                c.certified_stable += 1;
            } else {
                c.certified_not_stable += 1;
            }
        }
    }
    c.coverage = c.certified_stable as f64 / c.stable.max(1) as f64;
    c.wall_s = start.elapsed().as_secs_f64();
    Ok(c)
}
