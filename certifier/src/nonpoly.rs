//! Certificates for non-polynomial models: the robust V-s iteration on the model's rigorous
//! expansion ([`roaguard_models::nonpoly`]), plus the one part of the expansion that is not
//! a polynomial uncertainty: the enclosure width of the linear coefficients.
//!
//! **Linear-error budget.** The expansion's linear part `A` may differ from the exact
//! Jacobian at the equilibrium by `|J - A| <= E` entrywise (about `1e-13` relative). In the
//! certificate's coordinates `w = T z` that is `E_w = |T| E |T^-1|`. The gamma condition
//! proves `Vdot <= -eps |w|^2` on `{V <= gamma}` for every field of the family; along the
//! exact field `Vdot` gains at most `|grad V(w)| |E_w w| <= L ||E_w||_F |w|^2`, where
//! `L >= ||Hess V||_F` on the box (`grad V(0) = 0`). So the exact field decreases V strictly
//! when `L ||E_w||_F < eps`, checked here in interval arithmetic.

use crate::error::Error;
use crate::roa::remainder::{remainder_in, remainder_levels, remainder_v_step, RemainderGammaCert};
use crate::roa::steps::{BetaCert, StepStats};
use crate::roa::{Certified, Problem, RoaOptions};
use roaguard_models::interval::{eval_poly, Iv};
use roaguard_models::model::Interval;
use roaguard_models::nonpoly::{Expansion, NonPolyModel};
use roaguard_models::Poly;
use serde::Serialize;

/// The linear-error budget of a certificate (see the module documentation).
#[derive(Clone, Debug, Serialize)]
pub struct LinearBudget {
    /// `L`: an upper bound on `||Hess V||_F` over the certificate's box.
    pub hessian_bound: f64,
    /// An upper bound on `||E_w||_F`.
    pub error_bound: f64,
    /// `L ||E_w||_F` (rounded up).
    pub product: f64,
    /// The decay margin `eps` of the gamma condition.
    pub eps: f64,
    /// `product < eps`.
    pub holds: bool,
}

fn up_sum(a: f64, b: f64) -> f64 {
    (a + b).next_up()
}

fn up_mul(a: f64, b: f64) -> f64 {
    (a * b).next_up()
}

/// The budget for `v` (in `w = T z`, `n` states then any parameters), with `t` and `t_inv`
/// row-major `n x n`, against the gamma condition's margin `eps`.
pub fn linear_budget(
    exp: &Expansion,
    v: &Poly,
    t: &[f64],
    t_inv: &[f64],
    eps: f64,
) -> LinearBudget {
    let nominal = &exp.taylor;
    let n = nominal.dim();
    // The box in z (deviation from trim), then in w = T z.
    let z_box: Vec<Iv> = nominal
        .validity
        .iter()
        .flatten()
        .zip(&nominal.states)
        .map(|(iv, s)| Iv::new(iv.lo, iv.hi).sub(&Iv::point(s.trim)))
        .collect();
    let mut w_box: Vec<Iv> = (0..n)
        .map(|i| {
            (0..n).fold(Iv::ZERO, |acc, j| {
                acc.add(&Iv::point(t[i * n + j]).mul(&z_box[j]))
            })
        })
        .collect();
    // Parameters anywhere in [-1, 1].
    w_box.extend((n..v.nvars()).map(|_| Iv::new(-1.0, 1.0)));
    let mut h2 = 0.0f64;
    for i in 0..n {
        let vi = v.deriv(i);
        for j in 0..n {
            let m = eval_poly(&vi.deriv(j), &w_box).mag();
            h2 = up_sum(h2, up_mul(m, m));
        }
    }
    let hessian_bound = h2.sqrt().next_up();
    let e = &exp.linear_error;
    let mut e2 = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let mut acc = 0.0f64;
            for k in 0..n {
                for l in 0..n {
                    let c = up_mul(
                        up_mul(t[i * n + k].abs(), e[k * n + l]),
                        t_inv[l * n + j].abs(),
                    );
                    acc = up_sum(acc, c);
                }
            }
            e2 = up_sum(e2, up_mul(acc, acc));
        }
    }
    let error_bound = e2.sqrt().next_up();
    let product = up_mul(hessian_bound, error_bound);
    LinearBudget {
        hessian_bound,
        error_bound,
        product,
        eps,
        holds: product.is_finite() && product < eps,
    }
}

/// A certificate for a non-polynomial model's own equations, limited to a box.
#[derive(Clone, Debug)]
pub struct ExactCertificate {
    /// The box the remainder was bounded on (physical units); `{V <= gamma}` lies in it.
    pub region_box: Vec<Interval>,
    /// The expansion on that box.
    pub expansion: Expansion,
    /// The problem (the certified V's coordinates) with the box as its side constraints.
    pub problem: Problem,
    /// V in the problem's coordinates.
    pub v: Poly,
    /// The robust gamma step.
    pub gamma: RemainderGammaCert,
    /// The beta step.
    pub beta: BetaCert,
    /// beta in model units.
    pub beta_model: f64,
    /// The linear-error budget.
    pub budget: LinearBudget,
}

/// A box around `{V <= level}`, 1.25 times its extent in each state, cut to `outer`: for a
/// quadratic V `trim +- 1.25 sqrt(level (M^-1)_ii)` (`M` V's matrix in model coordinates),
/// otherwise measured along rays ([`ray_exit`]). A guess: the side constraints prove whether
/// `{V <= gamma}` lies in it.
fn box_around(
    v: &Poly,
    prob: &Problem,
    trim: &[f64],
    level: f64,
    outer: &[Interval],
) -> Option<Vec<Interval>> {
    let n = prob.n;
    let mut p = vec![0.0; n * n];
    for (m, c) in v.terms().filter(|(m, _)| m.degree() == 2) {
        let idx: Vec<usize> = (0..n)
            .flat_map(|i| std::iter::repeat_n(i, m.exp(i) as usize))
            .collect();
        let (i, j) = (idx[0], idx[1]);
        if i == j {
            p[i * n + i] += c;
        } else {
            p[i * n + j] += 0.5 * c;
            p[j * n + i] += 0.5 * c;
        }
    }
    // M = T' P T.
    let t = &prob.t;
    let mut m = vec![0.0; n * n];
    for a in 0..n {
        for b in 0..n {
            m[a * n + b] = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| t[i * n + a] * p[i * n + j] * t[j * n + b])
                .sum();
        }
    }
    let inv = roaguard_models::linear::inverse(&m, n)?;
    // A quadratic V: the extents of {V <= level} are exact. A higher degree: where V's
    // quadratic part is weak its ellipsoid is far larger than the level set, so the extents
    // are measured along rays instead (the quadratic part's extreme directions and a fixed
    // pseudo-random set).
    let extent: Vec<f64> = if v.degree() <= 2 {
        (0..n)
            .map(|i| (level * inv[i * n + i]).max(0.0).sqrt())
            .collect()
    } else {
        let mut dirs: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| inv[j * n + i]).collect())
            .collect();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..RAY_SAMPLES {
            dirs.push(
                (0..n)
                    .map(|_| {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                    })
                    .collect(),
            );
        }
        let mut ext = vec![0.0f64; n];
        for d in dirs
            .iter()
            .flat_map(|d| [d.clone(), d.iter().map(|x| -x).collect()])
        {
            let t = ray_exit(v, &prob.t, &d, level, &outer_scale(outer, trim))?;
            for (e, di) in ext.iter_mut().zip(&d) {
                *e = e.max(t * di.abs());
            }
        }
        ext
    };
    (0..n)
        .map(|i| {
            let r = 1.25 * extent[i];
            let (lo, hi) = (
                (trim[i] - r).max(outer[i].lo),
                (trim[i] + r).min(outer[i].hi),
            );
            (r.is_finite() && lo < trim[i] && trim[i] < hi).then_some(Interval { lo, hi })
        })
        .collect()
}

/// The smallest fraction of the Taylor-certified gamma whose box [`exact_levels`] tries.
const MIN_LEVEL_FRACTION: f64 = 1.0 / 1048576.0;

/// Pseudo-random rays along which [`box_around`] measures a non-quadratic level set.
const RAY_SAMPLES: usize = 4000;

/// Half-widths of `outer` around `trim` (largest distance to an end, per state).
fn outer_scale(outer: &[Interval], trim: &[f64]) -> Vec<f64> {
    outer
        .iter()
        .zip(trim)
        .map(|(iv, x)| (x - iv.lo).max(iv.hi - x))
        .collect()
}

/// Where the ray `t d` (model coordinates, `t >= 0`) first leaves `{V(T z) <= level}`:
/// stepped out by factors of 2 from well inside, then bisected; rays that stay inside to
/// 4 times the outer box's size stop there (`reach`). `None` when `V` is not finite.
fn ray_exit(v: &Poly, t: &[f64], d: &[f64], level: f64, reach: &[f64]) -> Option<f64> {
    let n = d.len();
    let at = |s: f64| -> f64 {
        let w: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| t[i * n + j] * s * d[j]).sum())
            .collect();
        v.eval(&w)
    };
    // The largest t that stays within 4 outer boxes in every state.
    let t_max = d
        .iter()
        .zip(reach)
        .filter(|(di, _)| di.abs() > 0.0)
        .map(|(di, r)| 4.0 * r / di.abs())
        .fold(f64::INFINITY, f64::min);
    if !t_max.is_finite() {
        return Some(0.0);
    }
    let (mut lo, mut hi) = (0.0, t_max * 1e-6);
    while at(hi) <= level {
        lo = hi;
        hi *= 2.0;
        if hi >= t_max {
            return Some(t_max);
        }
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if at(mid) <= level {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    at(hi).is_finite().then_some(hi)
}

/// The robust levels of the Taylor-certified `best` for the exact equations of `model`
/// (whose `equilibrium` the caller has found),
/// over a family of boxes around `{V <= c gamma}` (`c` from 1 down to 1/64, on down to
/// [`MIN_LEVEL_FRACTION`] while none certifies, then refined by factors of `sqrt 2` around
/// the best): on each the remainder is bounded again
/// ([`NonPolyModel::expand_on`]) and the robust gamma and beta are searched. The best box
/// whose linear-error budget holds wins; `None` when none certifies. `progress` hears one
/// line per box.
pub fn exact_levels(
    model: &NonPolyModel,
    equilibrium: &roaguard_models::nonpoly::Equilibrium,
    best: &Certified,
    opt: &RoaOptions,
    stats: &mut StepStats,
    mut progress: impl FnMut(&str),
) -> Result<Option<ExactCertificate>, Error> {
    let trim = equilibrium.point.clone();
    // Boxes stay 3 slacks (equilibrium radii and a few ulps) inside the validity box, so
    // that a certificate's box grown by two (what `verify_exact` bounds the remainder on)
    // still lies inside it.
    let outer: Vec<Interval> = model
        .validity
        .iter()
        .zip(equilibrium.radius())
        .map(|(iv, r)| Interval {
            lo: (iv.lo + 3.0 * slack(iv, r)).next_up(),
            hi: (iv.hi - 3.0 * slack(iv, r)).next_down(),
        })
        .collect();
    let gamma0 = best.gamma.gamma;
    let mut tried: Vec<(f64, Option<ExactCertificate>)> = Vec::new();
    let mut try_level = |c: f64, stats: &mut StepStats| -> Result<Option<f64>, Error> {
        let Some(bx) = box_around(&best.v, &best.problem, &trim, c * gamma0, &outer) else {
            return Ok(None);
        };
        let exp = match model.expand_on(&bx) {
            Ok(e) => e,
            Err(e) => {
                progress(&format!("box for {c:.4} gamma: {e}"));
                return Ok(None);
            }
        };
        let mut taylor = exp.taylor.clone();
        taylor.side = taylor.box_side_constraints();
        let prob = Problem::with_transform(
            &taylor,
            &best.problem.t,
            &best.problem.shape,
            best.problem.scale,
        )?;
        let rho_z: Vec<Poly> = exp.remainder.iter().map(|r| r.rho.clone()).collect();
        let rho = remainder_in(&prob, &rho_z);
        let found = remainder_levels(&prob, &best.v, &rho, c * gamma0, opt, stats);
        let budget = linear_budget(&exp, &best.v, &prob.t, &prob.t_inv, opt.eps_l2);
        let cert = found
            .filter(|_| budget.holds)
            .map(|(g, b)| ExactCertificate {
                region_box: bx.clone(),
                beta_model: b.beta * prob.scale,
                expansion: exp,
                problem: prob.clone(),
                v: best.v.clone(),
                gamma: g,
                beta: b,
                budget,
            });
        let beta = cert.as_ref().map(|c| c.beta_model);
        progress(&format!(
            "box around {{V <= {c:.4} gamma}}: {}",
            beta.map_or("not certified".into(), |b| format!("beta = {b:.5}"))
        ));
        tried.push((c, cert));
        Ok(beta)
    };
    let mut best_c: Option<(f64, f64)> = None;
    let mut c = 1.0;
    for _ in 0..7 {
        if let Some(b) = try_level(c, stats)? {
            if best_c.is_none_or(|(_, bb)| b > bb) {
                best_c = Some((c, b));
            }
        }
        c *= 0.5;
    }
    // Nothing yet: the remainder dominates the decay on all of these (a slow mode, or a
    // remainder that is only quadratic); smaller boxes, down to 2^-20 gamma.
    while best_c.is_none() && c >= MIN_LEVEL_FRACTION {
        if let Some(b) = try_level(c, stats)? {
            best_c = Some((c, b));
        }
        c *= 0.5;
    }
    if let Some((c, _)) = best_c {
        for f in [std::f64::consts::SQRT_2, std::f64::consts::FRAC_1_SQRT_2] {
            if c * f <= 1.0 {
                try_level(c * f, stats)?;
            }
        }
    }
    let best = tried
        .into_iter()
        .filter_map(|(_, c)| c)
        .max_by(|a, b| a.beta_model.total_cmp(&b.beta_model));
    Ok(best.map(|c| {
        let degree = c.v.degree();
        robust_v_steps(c, degree, opt, stats, &mut progress)
    }))
}

/// Robust V steps at most.
const ROBUST_V_STEPS: usize = 12;

/// Improves V on its box: remainder-aware V steps ([`remainder_v_step`]) to a V of degree
/// `degree`, each followed by the robust gamma and beta steps with the new V fixed (the
/// proof), while beta grows by more than 0.5%.
pub fn robust_v_steps(
    mut cur: ExactCertificate,
    degree: u32,
    opt: &RoaOptions,
    stats: &mut StepStats,
    progress: &mut impl FnMut(&str),
) -> ExactCertificate {
    let rho_z: Vec<Poly> = cur
        .expansion
        .remainder
        .iter()
        .map(|r| r.rho.clone())
        .collect();
    let rho = remainder_in(&cur.problem, &rho_z);
    for step in 1..=ROBUST_V_STEPS {
        let prob = &cur.problem;
        // Lifting to a higher degree: the beta step's multiplier s1 must have the degree the
        // new V needs (a constant s1 forces V's top degree to zero).
        let lifted_beta = (degree > cur.v.degree())
            .then(|| {
                crate::roa::steps::beta_feasible(
                    prob,
                    degree,
                    &cur.v,
                    &prob.shape_poly(),
                    cur.gamma.gamma,
                    cur.beta.beta,
                    opt,
                    stats,
                )
            })
            .flatten();
        let bc = lifted_beta.as_ref().unwrap_or(&cur.beta);
        let Some(v) = remainder_v_step(prob, degree, &cur.v, &rho, &cur.gamma, bc, opt, stats)
        else {
            progress(&format!("robust V step {step}: no candidate"));
            break;
        };
        let Some((g, b)) = remainder_levels(prob, &v, &rho, cur.gamma.gamma, opt, stats) else {
            progress(&format!(
                "robust V step {step}: the candidate did not certify"
            ));
            break;
        };
        let budget = linear_budget(&cur.expansion, &v, &prob.t, &prob.t_inv, opt.eps_l2);
        let beta_model = b.beta * prob.scale;
        progress(&format!(
            "robust V step {step}: beta = {beta_model:.5} (was {:.5})",
            cur.beta_model
        ));
        if !budget.holds || beta_model <= cur.beta_model {
            break;
        }
        let grew = beta_model / cur.beta_model - 1.0;
        cur = ExactCertificate {
            v,
            gamma: g,
            beta: b,
            budget,
            beta_model,
            ..cur
        };
        if grew < 5e-3 {
            break;
        }
    }
    cur
}

/// Relative amount a written certificate's gamma lies below the robust level it was
/// certified at: room for the offset between the trim and the exact equilibrium (about
/// `1e-13` in V), which [`verify_exact`] adds back.
pub const GAMMA_BACKOFF: f64 = 1e-9;

/// The slack of a box's interval: the equilibrium's radius `r` in that state plus a few
/// ulps of the interval's ends (the side constraints are written with rounded ends).
fn slack(iv: &Interval, r: f64) -> f64 {
    (r + 16.0 * f64::EPSILON * iv.lo.abs().max(iv.hi.abs())).next_up()
}

/// The box a certificate's validity box `s` came from: `s` grown by twice its slack (the
/// certifier keeps three inside the model's validity box).
fn grown(s: &[Interval], r: &[f64]) -> Vec<Interval> {
    s.iter()
        .zip(r)
        .map(|(iv, ri)| Interval {
            lo: (iv.lo - 2.0 * slack(iv, *ri)).next_down(),
            hi: (iv.hi + 2.0 * slack(iv, *ri)).next_up(),
        })
        .collect()
}

/// `G |d|`: how much V (in the certificate's coordinates) can differ between the deviation
/// from the trim and the deviation from the exact equilibrium, `d` the equilibrium's radius,
/// over the box `s` (physical units) around `trim`: `|grad V| <= G` there (interval bound).
fn trim_offset(v: &Poly, t: &[f64], trim: &[f64], s: &[Interval], radius: &[f64]) -> f64 {
    let n = trim.len();
    let z_box: Vec<Iv> = s
        .iter()
        .zip(trim)
        .map(|(iv, x)| Iv::new(iv.lo, iv.hi).sub(&Iv::point(*x)))
        .collect();
    let w_box: Vec<Iv> = (0..n)
        .map(|i| {
            (0..n).fold(Iv::ZERO, |acc, j| {
                acc.add(&Iv::point(t[i * n + j]).mul(&z_box[j]))
            })
        })
        .collect();
    // |d/dz V(Tz)| <= ||T||_F |grad_w V|.
    let grad2 = (0..n).fold(0.0f64, |acc, i| {
        let m = eval_poly(&v.deriv(i), &w_box).mag();
        up_sum(acc, up_mul(m, m))
    });
    let t_frob = t
        .iter()
        .fold(0.0f64, |acc, x| up_sum(acc, up_mul(*x, *x)))
        .sqrt()
        .next_up();
    let d = radius
        .iter()
        .fold(0.0f64, |acc, x| up_sum(acc, up_mul(*x, *x)))
        .sqrt()
        .next_up();
    up_mul(up_mul(grad2.sqrt().next_up(), t_frob), d)
}

/// The monitor certificate of an exact-equations certificate: the Taylor model limited to
/// the box, gamma backed off by [`GAMMA_BACKOFF`] and beta searched again at that level.
pub fn exact_certificate_file(
    exact: &ExactCertificate,
    opt: &RoaOptions,
) -> Result<roaguard_shared::Certificate, Error> {
    let mut taylor = exact.expansion.taylor.clone();
    taylor.side = taylor.box_side_constraints();
    let gamma = exact.gamma.gamma * (1.0 - GAMMA_BACKOFF);
    let prob = &exact.problem;
    let shape = prob.shape_poly();
    let degree = exact.v.degree();
    let mut st = StepStats::default();
    let (_, beta) = crate::roa::level::maximize_level(
        |b| {
            crate::roa::steps::beta_feasible(prob, degree, &exact.v, &shape, gamma, b, opt, &mut st)
        },
        None,
        exact.beta.beta,
        false,
        opt.bisect_rel_tol,
        crate::roa::level::LEVEL_UP_STEP,
    )
    .ok_or("the beta containment at the backed-off gamma did not certify")?;
    let positivity = crate::roa::steps::positivity(prob, &exact.v, opt, &mut st)
        .ok_or("the positivity of V did not certify")?;
    let cert = Certified {
        problem: prob.clone(),
        degree,
        v: exact.v.clone(),
        gamma: crate::roa::steps::GammaCert {
            gamma,
            s2: exact.gamma.s2.clone(),
            margin: exact.gamma.margin,
            side: exact.gamma.side.clone(),
            end: None,
        },
        beta,
        positivity,
    };
    crate::certificate::build_certificate(&taylor, &cert)
}

/// `roaguard verify` for a certificate of a non-polynomial model's own equations: the
/// equilibrium and the expansion are recomputed from the model alone on the box the file
/// records (grown by twice the equilibrium's radius, which must stay inside the model's
/// validity box), the file must be bound to that Taylor model, and the gamma containment is
/// proved for every field within the remainder bound at `gamma + G |d|`
/// ([`crate::verify::GammaCondition::Remainder`]); the linear-error budget is checked last.
pub fn verify_exact(
    cert: &roaguard_shared::Certificate,
    model: &NonPolyModel,
) -> Result<crate::verify::VerifyReport, Error> {
    let n = model.dim();
    let fail = |why: String| Error::Other(format!("model '{}': {why}", model.name));
    // What the file claims that the model refutes is a refusal (a report that is not
    // verified, exit code 1), like any other binding failure; only a model that cannot be
    // used at all is an error.
    let refused = |why: String| crate::verify::VerifyReport {
        model: model.name.clone(),
        fingerprint_matches: false,
        binding: vec![why],
        verified: false,
        conditions: Vec::new(),
        gamma: cert.gamma,
        beta: cert.beta,
        wall_s: 0.0,
    };
    if cert.dim() != n || cert.validity_lo.len() != n {
        return Ok(refused(format!(
            "the certificate has {} states and {} box intervals; the model has {n} states",
            cert.dim(),
            cert.validity_lo.len()
        )));
    }
    let eq = model.equilibrium().map_err(|e| fail(e.to_string()))?;
    let radius = eq.radius();
    let s: Vec<Interval> = cert
        .validity_lo
        .iter()
        .zip(&cert.validity_hi)
        .map(|(lo, hi)| Interval { lo: *lo, hi: *hi })
        .collect();
    let bx = grown(&s, &radius);
    let exp = match model.expand_on(&bx) {
        Ok(exp) => exp,
        Err(e) => {
            return Ok(refused(format!(
                "the certificate's validity box (grown by the equilibrium's enclosure): {e}"
            )))
        }
    };
    let mut taylor = exp.taylor.clone();
    taylor.validity = Some(s.clone());
    taylor.side = taylor.box_side_constraints();
    let v = crate::certificate::certificate_v(cert);
    let Some(t_inv) = roaguard_models::linear::inverse(&cert.transform, n) else {
        return Ok(refused("the certificate's transform T is singular".into()));
    };
    let offset = trim_offset(&v, &cert.transform, &taylor.trim(), &s, &radius);
    let rho: Vec<Poly> = exp.remainder.iter().map(|r| r.rho.clone()).collect();
    let mut report = crate::verify::verify_with(
        cert,
        &taylor,
        crate::verify::GammaCondition::Remainder { rho: &rho, offset },
    )?;
    if report.fingerprint_matches {
        let budget = linear_budget(&exp, &v, &cert.transform, &t_inv, crate::verify::EPS);
        report.conditions.push(crate::verify::ConditionCheck {
            name: "linear-error budget".into(),
            verified: budget.holds,
            basis_size: 0,
            min_eig_lower: budget.eps - budget.product,
            residual_frobenius: budget.product,
            multiplier_sos: true,
            failure: (!budget.holds).then(|| {
                format!(
                    "L ||E|| = {:.3e} is not below eps = {:.1e}",
                    budget.product, budget.eps
                )
            }),
        });
        report.verified = report.verified && budget.holds;
    }
    Ok(report)
}
