//! The union method of seed 002: one Lyapunov function whose sublevel set `{V <= gamma}`
//! contains several shape functions `p_i(x) = (x - c_i)' N_i (x - c_i)` with shifted
//! centres (002 Eqs 9-15), run in rounds, each starting from the previous round's V with
//! new shapes (002 Table 1).
//!
//! One iteration of a round (002 Sec 4): the gamma step for V; a beta step for each shape
//! (`{p_i <= beta_i} ⊂ {V <= gamma}`); a V step that keeps every containment with its
//! multiplier held and maximises their common growth factor (the V step of the single-shape
//! iteration with one [`Containment`] per shape); then V is rescaled to `V / gamma`. A round
//! stops when the sum of the betas grows by less than `stall_rel_tol` over `stall_window`
//! iterations, or after `max_iterations`.
//!
//! Only `{V <= gamma}` is certified; the shapes are a device that pushes it where they sit.
//! The result is re-certified for the problem's own shape (its beta is what the
//! certificate reports), and every SOS condition is checked after the solve as for the
//! single-shape iteration.

use super::level::{self, maximize_level};
use super::steps::{self, BetaCert, StepStats};
use super::vstep::{self, Containment};
use super::{Certified, Problem, RoaOptions};
use roaguard_models::{linear, Poly, PolyModel};

/// A shape function `p(x) = (x - c)' N (x - c)` in model coordinates (deviation from trim,
/// model units).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ShapeFunction {
    /// Centre `c` (deviation from trim).
    pub center: Vec<f64>,
    /// `N`, row-major, positive definite.
    pub n: Vec<f64>,
}

impl ShapeFunction {
    /// `p` in the problem's scaled coordinates `z = T x`.
    pub fn in_z(&self, prob: &Problem) -> Poly {
        let minus_c: Vec<f64> = self.center.iter().map(|c| -c).collect();
        prob.to_scaled(&Poly::quadratic_form(&self.n, prob.n).shift(&minus_c))
    }
}

/// Where a shape of a round goes: centred at trim, or at `sigma` of the way from trim to
/// where the ray along `direction` (model coordinates) leaves `{V <= gamma}` (002 Eqs
/// 14-15; in 2 states `direction = (cos psi, sin psi)`).
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeSpec {
    /// Ray direction in model coordinates; `None` for a shape centred at trim.
    pub direction: Option<Vec<f64>>,
    /// Fraction of the ray's length at which the centre sits.
    pub sigma: f64,
    /// `N`, row-major, model units.
    pub n: Vec<f64>,
}

/// What one round did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RoundRecord {
    /// Round number (from 1).
    pub round: usize,
    /// Shapes used (those whose ray left `{V <= gamma}`, so a centre could be placed).
    pub shapes: Vec<ShapeFunction>,
    /// Iterations run.
    pub iterations: usize,
    /// The last certified beta of each shape.
    pub betas: Vec<f64>,
    /// SDPs solved.
    pub solves: usize,
    /// Wall time (s).
    pub wall_s: f64,
}

/// Distance along the unit ray `u` (model coordinates) at which `V(T x)` first reaches
/// `gamma`, by stepping out and bisecting; `None` if it stays below up to `max_len`.
pub fn ray_exit(prob: &Problem, v: &Poly, gamma: f64, u: &[f64], max_len: f64) -> Option<f64> {
    let n = prob.n;
    let at = |r: f64| {
        let x: Vec<f64> = u.iter().map(|c| c * r).collect();
        let z: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| prob.t[i * n + j] * x[j]).sum())
            .collect();
        v.eval(&z)
    };
    let steps = 400;
    let mut lo = 0.0;
    for k in 1..=steps {
        let r = max_len * k as f64 / steps as f64;
        if at(r) > gamma {
            let mut hi = r;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if at(mid) > gamma {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return Some(lo);
        }
        lo = r;
    }
    None
}

/// Places the shapes of a round for the current V (see [`ShapeSpec`]).
fn place(prob: &Problem, v: &Poly, gamma: f64, specs: &[ShapeSpec]) -> Vec<ShapeFunction> {
    specs
        .iter()
        .filter_map(|s| {
            let center = match &s.direction {
                None => vec![0.0; prob.n],
                Some(d) => {
                    let norm = d.iter().map(|c| c * c).sum::<f64>().sqrt();
                    let u: Vec<f64> = d.iter().map(|c| c / norm).collect();
                    let r = ray_exit(prob, v, gamma, &u, 100.0)?;
                    u.iter().map(|c| c * s.sigma * r).collect()
                }
            };
            Some(ShapeFunction {
                center,
                n: s.n.clone(),
            })
        })
        .collect()
}

/// The largest certified beta of `p` inside `{V <= gamma}` (bisection), if any.
fn beta_of(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    p: &Poly,
    gamma: f64,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<BetaCert> {
    maximize_level(
        |b| steps::beta_feasible(prob, degree, v, p, gamma, b, opt, st),
        None,
        gamma,
        false,
        opt.bisect_rel_tol,
        level::LEVEL_UP_STEP,
    )
    .map(|(_, c)| c)
}

/// Runs the rounds from `start` (a certified result of the single-shape iteration, which
/// is 002's first round) and re-certifies the final V for the problem's shape. `progress`
/// gets each round's record. Returns `None` if the final V cannot be certified.
pub fn union_rounds(
    start: &Certified,
    rounds: &[Vec<ShapeSpec>],
    opt: &RoaOptions,
    mut progress: impl FnMut(&RoundRecord),
) -> Option<(Certified, Vec<RoundRecord>)> {
    let prob = &start.problem;
    let degree = start.degree;
    let mut v = start.v.scale(1.0 / start.gamma.gamma);
    let mut records = Vec::new();
    for (k, specs) in rounds.iter().enumerate() {
        let t0 = std::time::Instant::now();
        let mut st = StepStats::default();
        let shapes = place(prob, &v, 1.0, specs);
        let polys: Vec<Poly> = shapes.iter().map(|s| s.in_z(prob)).collect();
        let mut sums: Vec<f64> = Vec::new();
        let mut betas = vec![0.0; polys.len()];
        let mut iterations = 0;
        for _ in 0..opt.max_iterations {
            let Some((_, gc)) = maximize_level(
                |g| steps::gamma_feasible(prob, degree, &v, g, opt, &mut st),
                None,
                1.0,
                false,
                opt.bisect_rel_tol,
                level::LEVEL_UP_STEP,
            ) else {
                break;
            };
            let certs: Vec<Option<BetaCert>> = polys
                .iter()
                .map(|p| beta_of(prob, degree, &v, p, gc.gamma, opt, &mut st))
                .collect();
            let contain: Vec<Containment<'_>> = polys
                .iter()
                .zip(&certs)
                .filter_map(|(p, c)| {
                    c.as_ref().map(|c| Containment {
                        p,
                        s1: &c.s1,
                        scale: c.beta,
                    })
                })
                .collect();
            if contain.is_empty() {
                break;
            }
            for (b, c) in betas.iter_mut().zip(&certs) {
                *b = c.as_ref().map_or(0.0, |c| c.beta);
            }
            let Some(vs) =
                vstep::v_step(prob, degree, &contain, &gc, 1.0, None, None, opt, &mut st)
            else {
                break;
            };
            iterations += 1;
            v = vs.v.scale(1.0 / vs.gamma);
            sums.push(betas.iter().sum());
            if sums.len() > opt.stall_window {
                let old = sums[sums.len() - 1 - opt.stall_window];
                if sums[sums.len() - 1] < old * (1.0 + opt.stall_rel_tol) {
                    break;
                }
            }
        }
        let rec = RoundRecord {
            round: k + 2,
            shapes,
            iterations,
            betas,
            solves: st.solves,
            wall_s: t0.elapsed().as_secs_f64(),
        };
        progress(&rec);
        records.push(rec);
    }
    // Certify the final V for the problem's own shape, every condition checked.
    let mut st = StepStats::default();
    let cert = super::iterate::certify_fresh(prob, degree, v, Some(1.0), opt, &mut st)?;
    Some((cert, records))
}

/// 002 Table 1, rounds 2 and 3, for the 2-state short period `[alpha, q]`: angles psi in
/// the (alpha, q) plane, sigma = 0.8 (002 Sec 6), and the shape matrices as printed, where
/// `[0.3491 0; 0 0.8727]` is N1 written by its radii (20 deg, 50 deg/s) and the others are
/// matrices.
pub fn rounds_002(model: &PolyModel) -> Result<Vec<Vec<ShapeSpec>>, String> {
    if model.dim() != 2 || !model.name.starts_with("gtm-sp") {
        return Err(format!(
            "--union 002: 002's shapes (Table 1) are for the GTM short period (gtm-sp-cubic, gtm-sp-linear), not '{}'; use --union auto",
            model.name
        ));
    }
    let n1 = vec![1.0 / 0.3491f64.powi(2), 0.0, 0.0, 1.0 / 0.8727f64.powi(2)];
    let spec = |psi: f64, n: &[f64]| ShapeSpec {
        direction: Some(vec![psi.to_radians().cos(), psi.to_radians().sin()]),
        sigma: 0.8,
        n: n.to_vec(),
    };
    let a2 = [98.529, -11.975, -11.975, 2.471];
    let a3 = [221.6731, -27.0953, -27.0953, 4.3269];
    let b3 = [219.5183, -34.6099, -34.6099, 6.4817];
    Ok(vec![
        vec![
            spec(82.0, &a2),
            spec(98.0, &n1),
            spec(257.5, &a2),
            spec(350.0, &n1),
        ],
        vec![
            spec(82.0, &a3),
            spec(108.0, &n1),
            spec(257.0, &b3),
            spec(350.0, &n1),
        ],
    ])
}

/// Automatic rounds: in each, one shape `N` (the problem's shape) centred at trim and one
/// on each ray along `+-` the principal axes of `N` and, for up to 3 states, their
/// diagonals, at sigma = 0.8. No angles or matrices to choose.
pub fn rounds_auto(shape: &[f64], n: usize, rounds: usize) -> Vec<Vec<ShapeSpec>> {
    let t = linear::sqrt_factor(shape, n).unwrap_or_else(|| {
        (0..n * n)
            .map(|i| if i % (n + 1) == 0 { 1.0 } else { 0.0 })
            .collect()
    });
    let t_inv = linear::inverse(&t, n).unwrap_or_else(|| t.clone());
    // Directions in the shape's normalised coordinates, mapped back to model coordinates.
    let mut dirs: Vec<Vec<f64>> = Vec::new();
    for k in 0..n {
        for s in [1.0, -1.0] {
            let mut e = vec![0.0; n];
            e[k] = s;
            dirs.push(e);
        }
    }
    if n <= 3 {
        for i in 0..n {
            for j in i + 1..n {
                for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    let mut e = vec![0.0; n];
                    e[i] = a;
                    e[j] = b;
                    dirs.push(e);
                }
            }
        }
    }
    let mut specs = vec![ShapeSpec {
        direction: None,
        sigma: 0.0,
        n: shape.to_vec(),
    }];
    for e in dirs {
        let d: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| t_inv[i * n + j] * e[j]).sum())
            .collect();
        specs.push(ShapeSpec {
            direction: Some(d),
            sigma: 0.8,
            n: shape.to_vec(),
        });
    }
    vec![specs; rounds]
}

#[cfg(test)]
mod tests {
    use super::*;
    use roaguard_models::builtin;

    #[test]
    fn shape_function_and_ray_exit() {
        let model = builtin("gtm-sp-cubic").unwrap();
        let shape = model.shapes[0].matrix.clone();
        let prob = Problem::new(&model, &shape).unwrap();
        let sf = ShapeFunction {
            center: vec![0.1, -0.2],
            n: vec![3.0, 0.5, 0.5, 2.0],
        };
        let p = sf.in_z(&prob);
        let x = [0.3, 0.4];
        let z: Vec<f64> = (0..2)
            .map(|i| (0..2).map(|j| prob.t[i * 2 + j] * x[j]).sum())
            .collect();
        let d = [x[0] - 0.1, x[1] + 0.2];
        let direct = 3.0 * d[0] * d[0] + 2.0 * 0.5 * d[0] * d[1] + 2.0 * d[1] * d[1];
        assert!(
            (p.eval(&z) - direct).abs() < 1e-12,
            "{} vs {direct}",
            p.eval(&z)
        );
        // V = p's own shape (z'z), level 4: the ray along a unit direction u leaves where
        // x'Nx = 4 (in model coordinates, p = s z'z with s = 1 here).
        let v = prob.shape_poly();
        let u = [0.6, 0.8];
        let r = ray_exit(&prob, &v, 4.0, &u, 100.0).unwrap();
        let x_exit: Vec<f64> = u.iter().map(|c| c * r).collect();
        let nx: f64 = (0..2)
            .map(|i| {
                (0..2)
                    .map(|j| x_exit[i] * shape[i * 2 + j] * x_exit[j])
                    .sum::<f64>()
            })
            .sum();
        assert!((nx - 4.0).abs() < 1e-9, "x'Nx at the exit {nx}");
    }
}
