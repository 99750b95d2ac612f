//! Region-of-attraction algorithms: beta_LIN and the V-s iteration of the seeds, with
//! warm starts across Lyapunov degrees and a V step that maximises beta.
//!
//! **Coordinates.** A [`Problem`] works in scaled coordinates `z = T x`, where `x` is the
//! model's shifted state and `T'T = N / s` (the upper-triangular Cholesky factor of `N`,
//! divided by `sqrt(s)`), so the shape function is `p = x'Nx = s z'z`. The seeds' state
//! scaling (000 Sec 4.2, 004 Sec 4) is the case `s = 1` with diagonal `N`; the iteration
//! changes `s` as beta grows ([`Problem::rescaled`]). V is reported in `z`, beta in model
//! units ([`Certified::beta_model`]).

pub mod options;
pub mod steps;
pub mod union;

pub use options::{
    check_program_size, DegreeSeed, JointStep, LevelSearch, ProgramSize, RoaOptions,
};

use roaguard_models::{linear, ParametricModel, Poly, PolyModel};
use roaguard_shared::ConstraintMargin;
use serde::Serialize;
use std::time::Instant;
use steps::{maximize_level, BetaCert, GammaCert, StepStats};

/// A model and a shape, in the scaled coordinates `z = T x` with `p = z'z`.
///
/// A robust problem (built by [`Problem::parametric`]) also has `n_params` normalised
/// uncertain parameters `u` in `[-1, 1]`: its polynomials live in `n + n_params` variables,
/// `(z, u)`, and its field has `n_params` trailing zero entries (`udot = 0`), so that Lie
/// derivatives and changes of the state coordinates leave `u` alone.
#[derive(Clone, Debug)]
pub struct Problem {
    /// State dimension.
    pub n: usize,
    /// Number of uncertain parameters (0 for an ordinary model).
    pub n_params: usize,
    /// Vector field in `z`: `zdot = T f(T^-1 z)` (then `n_params` zeros).
    pub f: Vec<Poly>,
    /// `T`, row-major `n x n`, `z = T x`.
    pub t: Vec<f64>,
    /// `T^-1`, row-major.
    pub t_inv: Vec<f64>,
    /// The shape matrix `N` in model coordinates.
    pub shape: Vec<f64>,
    /// `s` in `p(x) = x'Nx = s z'z`: 1 for [`Problem::new`]; the iteration rescales the
    /// coordinates as beta grows so that the region of interest stays of size ~1.
    pub scale: f64,
    /// The model's side constraints `g(z) >= 0` in `z`, which `{V <= gamma}` must lie inside.
    pub side: Vec<Poly>,
}

impl Problem {
    /// Builds the scaled problem for `model` and the row-major shape matrix `shape`.
    pub fn new(model: &PolyModel, shape: &[f64]) -> Result<Problem, String> {
        let n = model.dim();
        if let Some((i, c)) = model
            .f
            .iter()
            .enumerate()
            .map(|(i, p)| (i, p.coeff(roaguard_models::Mono::ONE)))
            .find(|(_, c)| *c != 0.0)
        {
            return Err(format!(
                "the origin is not an exact equilibrium: the right-hand side of '{}' has the constant term {c:e}; shift the model to its trim",
                model.states[i].name
            ));
        }
        model.check_exponentially_stable()?;
        let (t, t_inv) = shape_transform(shape, n)?;
        Problem::from_parts(&model.f, &side_polys(model), 0, t, t_inv, shape, 1.0)
    }

    /// The robust problem of a parametric model: every condition must hold for all
    /// normalised parameters `u` in `[-1, 1]^m` (see [`roaguard_models::parametric`]).
    pub fn parametric(model: &ParametricModel, shape: &[f64]) -> Result<Problem, String> {
        model.validate()?;
        model.nominal.check_exponentially_stable()?;
        let (t, t_inv) = shape_transform(shape, model.dim())?;
        let (n, nv) = (model.dim(), model.dim() + model.n_params());
        let map: Vec<Option<usize>> = (0..n).map(Some).collect();
        let side: Vec<Poly> = side_polys(&model.nominal)
            .iter()
            .map(|g| g.remap_vars(nv, &map))
            .collect();
        Problem::from_parts(&model.f, &side, model.n_params(), t, t_inv, shape, 1.0)
    }

    /// The problem in the coordinates `z = T x` of a given transform (for example a
    /// certificate's), with `p(x) = x'Nx`; `scale` is `s` in `T'T = N / s`.
    pub fn with_transform(
        model: &PolyModel,
        t: &[f64],
        shape: &[f64],
        scale: f64,
    ) -> Result<Problem, String> {
        let n = model.dim();
        if t.len() != n * n || shape.len() != n * n {
            return Err(format!(
                "model '{}' has {n} states, so the transform and the shape need {} entries each; they have {} and {} (is it the certificate's model?)",
                model.name,
                n * n,
                t.len(),
                shape.len()
            ));
        }
        model.check_exponentially_stable()?;
        let t_inv = linear::inverse(t, n).ok_or("the transform T is singular")?;
        Problem::from_parts(
            &model.f,
            &side_polys(model),
            0,
            t.to_vec(),
            t_inv,
            shape,
            scale,
        )
    }

    fn from_parts(
        f_x: &[Poly],
        side_x: &[Poly],
        n_params: usize,
        t: Vec<f64>,
        t_inv: Vec<f64>,
        shape: &[f64],
        scale: f64,
    ) -> Result<Problem, String> {
        let n = f_x.len();
        let nv = n + n_params;
        if let Some(p) = f_x.iter().find(|p| p.nvars() != nv) {
            return Err(format!(
                "the field has {} variables, expected {nv}",
                p.nvars()
            ));
        }
        let mut f_full = f_x.to_vec();
        f_full.extend((0..n_params).map(|_| Poly::zero(nv)));
        let t_inv_full = extend_identity(&t_inv, n, nv);
        let f = transformed_field(&f_full, &extend_identity(&t, n, nv), &t_inv_full);
        let side = side_x
            .iter()
            .map(|g| g.linear_change(&t_inv_full))
            .collect();
        Ok(Problem {
            n,
            n_params,
            f,
            t,
            t_inv,
            shape: shape.to_vec(),
            scale,
            side,
        })
    }

    /// Number of polynomial variables: states, then parameters.
    pub fn nvars(&self) -> usize {
        self.n + self.n_params
    }

    /// The same problem in coordinates `w = z / sqrt(k)`: `wdot = f(sqrt(k) w) / sqrt(k)`,
    /// `p = (s k) w'w`. A V in `z` becomes `V(sqrt(k) w)` ([`Problem::rescale_v`]).
    pub fn rescaled(&self, k: f64) -> Problem {
        let r = k.sqrt();
        let diag = self.state_scaling(r);
        Problem {
            n: self.n,
            n_params: self.n_params,
            f: self
                .f
                .iter()
                .map(|fi| fi.linear_change(&diag).scale(1.0 / r))
                .collect(),
            t: self.t.iter().map(|v| v / r).collect(),
            t_inv: self.t_inv.iter().map(|v| v * r).collect(),
            shape: self.shape.clone(),
            scale: self.scale * k,
            side: self.side.iter().map(|g| g.linear_change(&diag)).collect(),
        }
    }

    /// `V(sqrt(k) w)`: a polynomial in this problem's coordinates moved to
    /// [`Problem::rescaled`]`(k)` (parameters untouched).
    pub fn rescale_v(&self, v: &Poly, k: f64) -> Poly {
        v.linear_change(&self.state_scaling(k.sqrt()))
    }

    /// `diag(r, ..., r, 1, ..., 1)`: the states scaled by `r`, the parameters kept.
    fn state_scaling(&self, r: f64) -> Vec<f64> {
        let nv = self.nvars();
        (0..nv * nv)
            .map(|i| {
                if i % (nv + 1) != 0 {
                    0.0
                } else if i / nv < self.n {
                    r
                } else {
                    1.0
                }
            })
            .collect()
    }

    /// Degree of the vector field (in states and parameters together).
    pub fn field_degree(&self) -> u32 {
        self.f.iter().map(|p| p.degree()).max().unwrap_or(1)
    }

    /// `p(z) / s = z'z`.
    pub fn shape_poly(&self) -> Poly {
        self.norm_squared(1.0)
    }

    /// `eps * z'z` (states only) in this problem's variables.
    pub fn norm_squared(&self, eps: f64) -> Poly {
        let mut p = Poly::zero(self.nvars());
        for i in 0..self.n {
            p.add_term(
                roaguard_models::Mono::var(i).mul(roaguard_models::Mono::var(i)),
                eps,
            );
        }
        p
    }

    /// `x' M x` for an `n x n` row-major `M`, in this problem's variables.
    pub fn quadratic(&self, m: &[f64]) -> Poly {
        Poly::quadratic_form(&extend_zero(m, self.n, self.nvars()), self.nvars())
    }

    /// A polynomial in model coordinates `x` rewritten in `z`: `q(z) = v(T^-1 z)`.
    pub fn to_scaled(&self, v_x: &Poly) -> Poly {
        v_x.linear_change(&extend_identity(&self.t_inv, self.n, v_x.nvars()))
    }

    /// Linearisation of the scaled field at the origin (`n x n`, states only, at the centre
    /// of the parameter box).
    pub fn linearization(&self) -> Vec<f64> {
        let (n, nv) = (self.n, self.nvars());
        let full = roaguard_models::poly::jacobian_at(&self.f, &vec![0.0; nv]);
        (0..n * n).map(|k| full[(k / n) * nv + k % n]).collect()
    }

    /// The parameter box as S-procedure polynomials `1 - u_k^2 >= 0`.
    pub fn parameter_box(&self) -> Vec<Poly> {
        let nv = self.nvars();
        (self.n..nv)
            .map(|k| {
                let mut h = Poly::constant(nv, 1.0);
                h.add_term(
                    roaguard_models::Mono::var(k).mul(roaguard_models::Mono::var(k)),
                    -1.0,
                );
                h
            })
            .collect()
    }
}

/// The side constraints' polynomials of a model (in `x`).
fn side_polys(model: &PolyModel) -> Vec<Poly> {
    model.side.iter().map(|c| c.g.clone()).collect()
}

/// `T` (the upper-triangular factor with `T'T = N`) and `T^-1` of a shape matrix.
fn shape_transform(shape: &[f64], n: usize) -> Result<(Vec<f64>, Vec<f64>), String> {
    if shape.len() != n * n {
        return Err(format!(
            "the shape matrix has {} entries, expected {}",
            shape.len(),
            n * n
        ));
    }
    let t = linear::sqrt_factor(shape, n).ok_or("the shape matrix is not positive definite")?;
    let t_inv = linear::inverse(&t, n).ok_or("the shape matrix is singular")?;
    Ok((t, t_inv))
}

/// `blockdiag(M, I)` of size `nv` for an `n x n` row-major `M`.
fn extend_identity(m: &[f64], n: usize, nv: usize) -> Vec<f64> {
    let mut out = extend_zero(m, n, nv);
    for k in n..nv {
        out[k * nv + k] = 1.0;
    }
    out
}

/// `blockdiag(M, 0)` of size `nv` for an `n x n` row-major `M`.
fn extend_zero(m: &[f64], n: usize, nv: usize) -> Vec<f64> {
    let mut out = vec![0.0; nv * nv];
    for i in 0..n {
        for j in 0..n {
            out[i * nv + j] = m[i * n + j];
        }
    }
    out
}

/// `zdot = T f(T^-1 z)` for the field `f` in `x`.
fn transformed_field(f: &[Poly], t: &[f64], t_inv: &[f64]) -> Vec<Poly> {
    let n = f.len();
    let fx: Vec<Poly> = f.iter().map(|p| p.linear_change(t_inv)).collect();
    (0..n)
        .map(|i| {
            let mut acc = Poly::zero(n);
            for (j, fj) in fx.iter().enumerate() {
                if t[i * n + j] != 0.0 {
                    acc = &acc + &fj.scale(t[i * n + j]);
                }
            }
            acc
        })
        .collect()
}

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
    /// Whether V came from a joint V-s2 step ([`JointStep`]) instead of the V step.
    pub joint: bool,
    /// SDPs solved in this iteration.
    pub solves: usize,
    /// Largest Gram block in this iteration.
    pub max_gram: usize,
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

/// The result of [`certify`].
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
    /// Solver panics contained.
    pub panics: usize,
    /// Wall time (s).
    pub wall_s: f64,
}

/// Moves from a known certificate towards a larger level: `max_fixed` gives the largest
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
/// ([`steps::maximize_level`]). The iteration sets them from the growth of the previous
/// iteration, so that a level that barely moves costs two probes instead of six.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UpSteps {
    gamma: f64,
    beta: f64,
}

impl UpSteps {
    /// Without history: [`steps::LEVEL_UP_STEP`] for both.
    pub(crate) const DEFAULT: UpSteps = UpSteps {
        gamma: steps::LEVEL_UP_STEP,
        beta: steps::LEVEL_UP_STEP,
    };

    /// Twice the relative growth of each level in the last iteration (`new / known - 1`),
    /// at least twice the bisection tolerance and at most 1.
    fn from_growth(gamma_growth: f64, beta_growth: f64, rel_tol: f64) -> UpSteps {
        let step = |g: f64| {
            if g.is_finite() {
                (2.0 * g).clamp(2.0 * rel_tol, 1.0)
            } else {
                steps::LEVEL_UP_STEP
            }
        };
        UpSteps {
            gamma: step(gamma_growth),
            beta: step(beta_growth),
        }
    }
}

/// Gamma step then beta step for a fixed V, starting from known certificates when given
/// (their levels are then lower bounds of the search), else by bisection. `gamma_hint`
/// (without `known_g`): a level expected to be just below the optimum, for example that of
/// the lower-degree V a new degree starts from. It is tried first, and when it certifies
/// the search only steps up from it, which saves half the SDPs of a blind bracket. `up`:
/// the first upward steps from known levels.
#[allow(clippy::too_many_arguments)]
fn certify_v(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    known_g: Option<GammaCert>,
    known_b: Option<BetaCert>,
    gamma_hint: Option<f64>,
    up: UpSteps,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<(GammaCert, BetaCert, f64, f64)> {
    let t0 = Instant::now();
    let tol = opt.bisect_rel_tol;
    let gc = match (known_g, opt.level_search.resolve(prob.n)) {
        (Some(k), LevelSearch::Linear) => {
            let top = steps::gamma_max_fixed(prob, v, &k.s2, opt, st);
            linear_step(k.gamma, k, top, opt.v_step_backoff, |g| {
                steps::gamma_feasible(prob, degree, v, g, opt, st)
            })
            .1
        }
        (Some(k), _) => {
            // Search upward from the known level, whose old multiplier the V step proved
            // for the new V. Only if nothing higher certifies is the known level re-solved:
            // the alternation needs *fresh* multipliers for the new V (the old one is then
            // the fallback).
            let level = k.gamma;
            let (found, cert) = maximize_level(
                |g| steps::gamma_feasible(prob, degree, v, g, opt, st),
                Some((level, k)),
                level,
                false,
                tol,
                up.gamma,
            )?;
            if found == level {
                steps::gamma_feasible(prob, degree, v, level, opt, st).unwrap_or(cert)
            } else {
                cert
            }
        }
        (None, _) => {
            let known = gamma_hint
                .and_then(|h| steps::gamma_feasible(prob, degree, v, h, opt, st).map(|c| (h, c)));
            let hint_failed = gamma_hint.is_some() && known.is_none();
            maximize_level(
                |g| steps::gamma_feasible(prob, degree, v, g, opt, st),
                known,
                gamma_hint.unwrap_or(1.0),
                hint_failed,
                tol,
                up.gamma,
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
            maximize_level(
                |b| feasible_b(b, st),
                known,
                start,
                start_failed,
                tol,
                up.beta,
            )?
            .1
        }
    };
    Some((gc, bc, tg, t1.elapsed().as_secs_f64()))
}

/// Runs beta_LIN and then the V-s iteration for each degree of `opt.degrees`, warm-starting
/// each degree from the previous best V. `progress` is called after every iteration, with
/// the new best result when that iteration improved it (for checkpoints).
pub fn certify(
    prob: &Problem,
    opt: &RoaOptions,
    mut progress: impl FnMut(&IterationRecord, Option<&Certified>),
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
    for (k, cand) in candidates.into_iter().enumerate() {
        let Some(vz) = cand else { continue };
        // Unit largest coefficient, so the level search starts near the right scale.
        let vz = vz.scale(1.0 / vz.max_abs_coeff().max(f64::MIN_POSITIVE));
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
            };
            progress(&rec, None);
            history.push(rec);
            if v0.as_ref().is_none_or(|v| v.1 < bc.beta) {
                v0 = Some((vz.scale(1.0 / gc.gamma), bc.beta));
            }
        }
        accumulate(&mut total, &st);
    }
    let v0 = v0.map(|v| v.0);
    let best = match v0 {
        Some(v_start) => {
            // No level hint for the first degree: on a globally stable field the hinted
            // search's gentler upward steps stop at a level where the beta step then
            // failed (toy-1d-rational without its side constraint, measured); the blind
            // search's x4 steps do not. The first quadratic certificate is cheap anyway.
            iterate_degrees(
                prob,
                v_start,
                None,
                opt,
                &mut progress,
                &mut history,
                &mut total,
            )
        }
        None => None,
    };
    RoaResult {
        best,
        beta_lin,
        gamma_lin,
        history,
        solves: total.solves,
        panics: total.panics,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// The V-s iteration for each degree of `opt.degrees`, starting from `v_start` (in the
/// coordinates of `prob`) and warm-starting each degree from the previous best V.
/// Continues the V-s iteration from `v_start` (in `prob`'s coordinates, for example the V of
/// a certificate with `prob` built from its transform): each degree of `opt.degrees` in turn,
/// as [`certify`] does after its linear start. `beta_lin` is not computed. `gamma_hint` is a
/// level of `v_start` known to certify (a resumed certificate's gamma), where the first
/// gamma search starts (see [`certify_v`]).
pub fn certify_from(
    prob: &Problem,
    v_start: &Poly,
    gamma_hint: Option<f64>,
    opt: &RoaOptions,
    mut progress: impl FnMut(&IterationRecord, Option<&Certified>),
) -> RoaResult {
    let start = Instant::now();
    let mut total = StepStats::default();
    let mut history = Vec::new();
    let best = iterate_degrees(
        prob,
        v_start.clone(),
        gamma_hint,
        opt,
        &mut progress,
        &mut history,
        &mut total,
    );
    RoaResult {
        best,
        beta_lin: None,
        gamma_lin: None,
        history,
        solves: total.solves,
        panics: total.panics,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// `gamma_hint`: a level of `v_start` known to certify, if any (see [`certify_v`]).
fn iterate_degrees(
    prob: &Problem,
    mut v_start: Poly,
    mut gamma_hint: Option<f64>,
    opt: &RoaOptions,
    progress: &mut impl FnMut(&IterationRecord, Option<&Certified>),
    history: &mut Vec<IterationRecord>,
    total: &mut StepStats,
) -> Option<Certified> {
    let mut best: Option<Certified> = None;
    // Work in coordinates where the certified ellipsoid has size ~1 (conditioning).
    let mut cur_prob = prob.clone();
    let first_beta = history.iter().map(|h| h.beta).fold(0.0, f64::max);
    if first_beta > 0.0 && !(0.25..=4.0).contains(&first_beta) {
        v_start = cur_prob.rescale_v(&v_start, first_beta);
        cur_prob = cur_prob.rescaled(first_beta);
    }
    for &degree in &opt.degrees {
        let mut st = StepStats::default();
        let prob = &cur_prob.clone();
        // Start from the previous degree's V plus a small positive top-degree term, so that
        // every Gram matrix of this degree can be strictly positive definite; certify it at
        // this degree's multiplier degrees.
        if v_start.degree() < degree {
            let round = || prob.norm_squared(1.0).pow(degree / 2);
            let (top, c) = match opt.degree_seed.resolve(prob.n, opt.s2_extra_degree) {
                DegreeSeed::Power(c) => (v_start.pow(degree / v_start.degree().max(1)), c),
                DegreeSeed::Fit(c) => (
                    fitted_seed(prob, &v_start, gamma_hint, degree, opt, &mut st)
                        .unwrap_or_else(round),
                    c,
                ),
                DegreeSeed::Norm(c) => (round(), c),
                // `resolve` never returns Auto.
                DegreeSeed::Auto => (round(), 1e-4),
            };
            v_start = &v_start + &top.scale(c);
        }
        let Some((gc0, bc0, _, _)) = certify_v(
            prob,
            degree,
            &v_start,
            None,
            None,
            gamma_hint,
            UpSteps::DEFAULT,
            opt,
            &mut st,
        ) else {
            accumulate(total, &st);
            break;
        };
        let Some(pos0) = steps::positivity(prob, &v_start, opt, &mut st) else {
            accumulate(total, &st);
            break;
        };
        let mut cur = Certified {
            problem: prob.clone(),
            degree,
            v: v_start.clone(),
            gamma: gc0,
            beta: bc0,
            positivity: pos0,
        };
        normalize(prob, &mut cur, opt, &mut st);
        consider(&mut best, &cur);
        let mut recent: Vec<f64> = vec![cur.beta_model()];
        let mut up = UpSteps::DEFAULT;
        let mut joint = opt.joint_step == JointStep::Always;
        // OnStall: the joint steps run once per degree, between two stretches of the
        // alternation (the second one picks up what the joint steps leave).
        let mut joint_done = false;
        let mut radius = JOINT_RADIUS_START;
        for it in 1..=opt.max_iterations {
            let prob = &cur.problem.clone();
            let mut ist = StepStats::default();
            let shape = prob.shape_poly();
            let contain = [steps::Containment {
                p: &shape,
                s1: &cur.beta.s1,
                scale: 1.0,
            }];
            let step = if joint {
                joint_iteration(prob, degree, &cur, &contain, &mut radius, opt, &mut ist)
            } else {
                alternation_iteration(prob, degree, &cur, &contain, up, opt, &mut ist)
            };
            let Some(IterationStep {
                next,
                t_gamma_s: tg,
                t_beta_s: tb,
                t_v_s: tv,
                up: next_up,
            }) = step
            else {
                if joint && opt.joint_step == JointStep::OnStall {
                    log::info!("degree {degree}: joint steps converged; back to the alternation");
                    (joint, joint_done) = (false, true);
                    recent = vec![cur.beta_model()];
                    accumulate(&mut st, &ist);
                    continue;
                }
                accumulate(&mut st, &ist);
                break;
            };
            up = next_up;
            cur = next;
            normalize(prob, &mut cur, opt, &mut ist);
            let improved = consider(&mut best, &cur);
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
            };
            progress(&rec, best.as_ref().filter(|_| improved));
            history.push(rec);
            accumulate(&mut st, &ist);
            recent.push(cur.beta_model());
            if recent.len() > opt.stall_window {
                let old = recent[recent.len() - 1 - opt.stall_window];
                let on_stall = opt.joint_step == JointStep::OnStall;
                let handover = on_stall
                    && !joint
                    && !joint_done
                    && cur.beta_model() < old * (1.0 + opt.joint_handover_rel_tol);
                let stalled = cur.beta_model() < old * (1.0 + opt.stall_rel_tol);
                if handover {
                    log::info!(
                        "degree {degree}: the alternation slowed down; joint V-s2 steps from here"
                    );
                    joint = true;
                    recent = vec![cur.beta_model()];
                } else if stalled && joint && on_stall {
                    log::info!("degree {degree}: joint steps stalled; back to the alternation");
                    (joint, joint_done) = (false, true);
                    recent = vec![cur.beta_model()];
                } else if stalled {
                    break;
                }
            }
            if !(0.25..=4.0).contains(&cur.beta.beta) {
                if let Some(moved) = rescale_epoch(&cur, opt, &mut st) {
                    cur = moved;
                    cur_prob = cur.problem.clone();
                }
            }
        }
        accumulate(total, &st);
        if let Some(b) = &best {
            v_start = b.v.clone();
            gamma_hint = Some(b.gamma.gamma);
            cur_prob = b.problem.clone();
        }
    }
    best
}

/// One iteration's result: the new certified V and the times of its steps.
struct IterationStep {
    next: Certified,
    t_gamma_s: f64,
    t_beta_s: f64,
    t_v_s: f64,
    /// The first upward steps of the next iteration's level searches.
    up: UpSteps,
}

/// One iteration of the seeds' alternation: the V step with `cur`'s multipliers, then the
/// gamma and beta steps for the new V, searching upward from the levels the V step proved.
fn alternation_iteration(
    prob: &Problem,
    degree: u32,
    cur: &Certified,
    contain: &[steps::Containment<'_>],
    up: UpSteps,
    opt: &RoaOptions,
    ist: &mut StepStats,
) -> Option<IterationStep> {
    let t0 = Instant::now();
    let vs = steps::v_step(prob, degree, contain, &cur.gamma, cur.beta.beta, opt, ist)?;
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
        Some(known_g),
        Some(known_b),
        None,
        up,
        opt,
        ist,
    )?;
    let up = UpSteps::from_growth(
        g2.gamma / vs.gamma - 1.0,
        b2.beta / vs.beta - 1.0,
        opt.bisect_rel_tol,
    );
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
        up,
    })
}

/// The trust radius the first joint step starts with (see [`steps::joint_candidate`]).
const JOINT_RADIUS_START: f64 = 0.25;

/// How many joint candidates an iteration tries (each failure shrinks the trust radius).
const JOINT_TRIES: usize = 3;

/// The fractions of a joint candidate's move that [`joint_iteration`] tries, in order.
const JOINT_LINE_SEARCH: [f64; 3] = [1.0, 0.5, 0.25];

/// One joint iteration: a candidate V from [`steps::joint_candidate`] (V and s2 together,
/// linearised), then a line search from `cur`'s V towards it ([`joint_line_search`]).
/// When no point of the line passes, the trust radius is cut to a quarter and the
/// candidate is solved again, [`JOINT_TRIES`] times in all. `None` when every try failed,
/// or at once when the candidate's linearised beta is within the level search's tolerance
/// of the current one (a smaller trust region cannot do better: the joint steps have
/// converged).
fn joint_iteration(
    prob: &Problem,
    degree: u32,
    cur: &Certified,
    contain: &[steps::Containment<'_>],
    radius: &mut f64,
    opt: &RoaOptions,
    ist: &mut StepStats,
) -> Option<IterationStep> {
    let debug = log::log_enabled!(log::Level::Debug);
    for _ in 0..JOINT_TRIES {
        let t0 = Instant::now();
        let candidate =
            steps::joint_candidate(prob, degree, &cur.v, contain, &cur.gamma, *radius, opt, ist);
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
            return None;
        }
        if let Some(mut step) = joint_line_search(prob, degree, cur, &v1, radius, opt, ist) {
            step.t_v_s = t_v_s;
            return Some(step);
        }
        *radius *= 0.25;
    }
    None
}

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
        let at_level = steps::gamma_feasible(prob, degree, &v, cur.gamma.gamma, opt, ist);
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
            Some(at_level),
            None,
            None,
            UpSteps::DEFAULT,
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
                up: UpSteps::DEFAULT,
            });
        }
    }
    None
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
fn normalize(prob: &Problem, cur: &mut Certified, opt: &RoaOptions, st: &mut StepStats) {
    let g = cur.gamma.gamma;
    if (0.5..=2.0).contains(&g) {
        return;
    }
    let v = cur.v.scale(1.0 / g);
    if let Some(c) = certify_at(prob, cur.degree, &v, 1.0, cur.beta.beta, opt, st) {
        *cur = c;
    }
}

/// Certifies a given V at given levels, with fresh multipliers: positivity, the gamma
/// containment at `gamma` and the beta containment of `p = z'z` at `beta` (in `prob`'s
/// scaled units), each checked after its solve. `None` if any step fails.
pub fn certify_at(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    gamma: f64,
    beta: f64,
    opt: &RoaOptions,
    st: &mut StepStats,
) -> Option<Certified> {
    let positivity = steps::positivity(prob, v, opt, st)?;
    let gc = steps::gamma_feasible(prob, degree, v, gamma, opt, st)?;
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

fn accumulate(total: &mut StepStats, s: &StepStats) {
    total.solves += s.solves;
    total.solver_s += s.solver_s;
    total.panics += s.panics;
    total.max_gram = total.max_gram.max(s.max_gram);
}
