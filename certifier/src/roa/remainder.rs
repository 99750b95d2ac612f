//! The gamma step robust to a bounded remainder (non-polynomial models): with V fixed, is
//! `Vdot < 0` on `{V <= gamma}` for *every* field `f + r` with `|r_k(z)| <= rho_k(z)`?
//!
//! Along such a field `Vdot = grad V . f + sum_k V_k r_k <= grad V . f + sum_k |V_k| rho_k`
//! (`V_k = dV/dz_k`). The absolute value is bounded by the AM-GM inequality with a pair of
//! scalars per component, `lambda_k mu_k >= 1` (a 2x2 PSD block `[[lambda, 1], [1, mu]]`):
//! `|V_k| rho_k <= (lambda_k V_k^2 + mu_k) rho_k / 2` (`rho_k >= 0`), which keeps every term
//! polynomial, of even degree, and zero to order 4 at the origin when `rho` is quartic. The
//! condition proved is
//!
//! `(V - gamma) s2 - (grad V . f + eps |z|^2) - sum_k (lambda_k V_k^2 + mu_k) rho_k / 2` SOS,
//!
//! with `s2` SOS, and `{V <= gamma}` inside the problem's side constraints (the box where
//! the remainder bound holds). Everything is in the problem's coordinates: `rho` must be the
//! bound of the remainder of `zdot` there ([`remainder_in`]).

use super::level::maximize_level;
use super::steps::{
    beta_feasible, check_constraint, even_ceil, multiplier, program, require_side, side_certs,
    vanishing_basis, BetaCert, SideCert, StepStats,
};
use super::{Problem, RoaOptions};
use crate::sos::{AffExpr, AffPoly, GramMatrix, Margin};
use roaguard_models::{Mono, Poly};
use roaguard_shared::ConstraintMargin;

/// A checked robust gamma-step solution.
#[derive(Clone, Debug)]
pub struct RemainderGammaCert {
    /// The level.
    pub gamma: f64,
    /// The multiplier (SOS by construction).
    pub s2: Poly,
    /// The multiplier's Gram matrix as the solver left it, for an exact proof.
    pub s2_gram: GramMatrix,
    /// `lambda_k` per component.
    pub lambda: Vec<f64>,
    /// `mu_k` per component, `lambda_k mu_k >= 1`.
    pub mu: Vec<f64>,
    /// Check of the containment constraint.
    pub margin: ConstraintMargin,
    /// One per side constraint, in order.
    pub side: Vec<SideCert>,
}

/// `rho` in the problem's coordinates `w = T z`: the remainder of `wdot = T zdot` has
/// `|r_w,k| <= sum_i |T_ki| rho_i(T^-1 w)`.
pub fn remainder_in(prob: &Problem, rho_z: &[Poly]) -> Vec<Poly> {
    let n = prob.n;
    let in_w: Vec<Poly> = rho_z.iter().map(|r| r.linear_change(&prob.t_inv)).collect();
    (0..n)
        .map(|k| {
            let mut acc = Poly::zero(n);
            for (i, r) in in_w.iter().enumerate() {
                let c = prob.t[k * n + i].abs();
                if c != 0.0 && !r.is_zero() {
                    acc = &acc + &r.scale(c);
                }
            }
            acc
        })
        .collect()
}

/// `sum_k (lambda_k V_k^2 + mu_k) rho_k / 2`.
pub fn remainder_term(v: &Poly, rho: &[Poly], lambda: &[f64], mu: &[f64]) -> Poly {
    let mut acc = Poly::zero(v.nvars());
    for (k, r) in rho.iter().enumerate() {
        if r.is_zero() {
            continue;
        }
        let vk = v.deriv(k);
        let term = &(&(&vk * &vk).scale(lambda[k]) * r) + &r.scale(mu[k]);
        acc = &acc + &term.scale(0.5);
    }
    acc
}

/// The robust gamma step at the level `gamma` (see the module documentation).
pub fn remainder_gamma_feasible(
    prob: &Problem,
    v: &Poly,
    rho: &[Poly],
    gamma: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<RemainderGammaCert> {
    let degree = v.degree();
    let vdot_l2 = &v.lie_derivative(&prob.f) + &prob.norm_squared(opt.eps_l2);
    // Highest degree of the condition: Vdot, or V_k^2 rho_k.
    let rho_deg = rho.iter().map(|r| r.degree()).max().unwrap_or(0);
    let top = vdot_l2.degree().max(2 * (degree - 1) + rho_deg);
    let s2_deg = even_ceil(top as i64 - degree as i64).max(2);
    let mut prog = program(prob, opt);
    let (s2, g2) = prog.new_sos_poly(
        vanishing_basis(prob, s2_deg / 2),
        Margin::Fixed(opt.gram_margin),
    );
    let v_minus_g = v.add_const(-gamma);
    let mut h = s2.mul_poly(&v_minus_g).sub(&AffPoly::from_poly(&vdot_l2));
    // One 2x2 block [[lambda, 1], [1, mu]] per component with a remainder.
    let mut pairs = Vec::new();
    for (k, r) in rho.iter().enumerate() {
        if r.is_zero() {
            pairs.push(None);
            continue;
        }
        let g = prog.new_psd_block(vec![Mono::ONE, Mono::var(0)], Margin::Fixed(0.0));
        let block = &prog.grams()[g];
        let (lam, mu, off) = (block.var(0, 0), block.var(1, 1), block.var(0, 1));
        let mut e = AffExpr::var(off, 1.0);
        e.constant = -1.0;
        prog.require_zero(e);
        let vk = v.deriv(k);
        h.add_var_times(lam, &(&(&vk * &vk) * r), -0.5);
        h.add_var_times(mu, r, -0.5);
        pairs.push(Some((lam, mu)));
    }
    let con = prog.require_sos(
        "remainder gamma containment",
        h,
        Margin::Fixed(opt.gram_margin),
    );
    let sides = require_side(prob, &mut prog, v, gamma, degree, opt);
    let (out, size, secs) = prog.solve(&opt.solver);
    stats.record(&out, &size, secs);
    if log::log_enabled!(log::Level::Debug) && out.solution().is_none() {
        log::debug!("remainder gamma {gamma} solve failed: {out:?}");
    }
    let y = out.solution()?;
    // lambda mu >= 1 exactly: mu raised to 1/lambda where the solver left it short.
    let (mut lambda, mut mu) = (vec![0.0; rho.len()], vec![0.0; rho.len()]);
    for (k, p) in pairs.iter().enumerate() {
        if let Some((l, m)) = p {
            let l = y[*l].max(f64::MIN_POSITIVE);
            lambda[k] = l;
            mu[k] = y[*m].max((1.0 / l) * (1.0 + 1e-12));
        }
    }
    let s2n = multiplier(&prog, g2, y);
    let s2_gram = prog.gram_matrix(g2, y);
    let p = &(&(&s2n * &v_minus_g) - &vdot_l2) - &remainder_term(v, rho, &lambda, &mu);
    let margin = check_constraint(&prog, con, &p, y);
    let side = side_certs(prob, &prog, &sides, &v_minus_g, y);
    if log::log_enabled!(log::Level::Debug) {
        log::debug!("remainder gamma {gamma} check {margin:?}");
    }
    (margin.passes() && side.iter().all(|c| c.margin.passes())).then_some(RemainderGammaCert {
        gamma,
        s2: s2n,
        s2_gram,
        lambda,
        mu,
        margin,
        side,
    })
}

/// The largest robust gamma for `v` (bisection below `start`, which is tried first) and the
/// largest beta with `{p <= beta}` inside it. `None` when no level certifies.
pub fn remainder_levels(
    prob: &Problem,
    v: &Poly,
    rho: &[Poly],
    start: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<(RemainderGammaCert, BetaCert)> {
    let tol = opt.bisect_rel_tol;
    let (_, gc) = maximize_level(
        |g| remainder_gamma_feasible(prob, v, rho, g, opt, stats),
        None,
        start,
        false,
        tol,
        super::level::LEVEL_UP_STEP,
    )?;
    let shape = prob.shape_poly();
    let gamma = gc.gamma;
    let degree = v.degree();
    let mut st = StepStats::default();
    let (_, bc) = maximize_level(
        |b| beta_feasible(prob, degree, v, &shape, gamma, b, opt, &mut st),
        None,
        gamma,
        false,
        tol,
        super::level::LEVEL_UP_STEP,
    )?;
    stats.merge(&st);
    Some((gc, bc))
}

/// A V step that sees the remainder (a search heuristic; the robust gamma step with the new
/// V fixed is what proves anything): with the robust gamma step's `s2`, `lambda`, `mu`, the
/// side multipliers and the beta step's `s1` held, find a V maximising beta subject to
/// positivity, the beta containment, the side constraints and the robust containment with
/// `V_k^2` replaced by its tangent at the current `v0`, `2 V_k v0_k - v0_k^2` (which is below
/// it, so the program is looser than the robust condition). The new V has degree `degree`
/// (at least `v0`'s: a higher one lifts a robust V to the next degree). Phase 1 finds beta*, phase 2
/// fixes beta halfway from `beta_prev` and maximises the common Gram margin (`t <= 1`), so
/// that the candidate is strictly inside. Returns the candidate V, or `None`.
#[allow(clippy::too_many_arguments)]
pub fn remainder_v_step(
    prob: &Problem,
    degree: u32,
    v0: &Poly,
    rho: &[Poly],
    rc: &RemainderGammaCert,
    bc: &BetaCert,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<Poly> {
    let solve = |fixed_beta: Option<f64>, stats: &mut StepStats| -> Option<(Poly, f64)> {
        let mut prog = program(prob, opt);
        let v = prog.new_free_poly(&super::steps::v_basis(prob, degree, opt));
        let beta = prog.new_scalar();
        let margin = match fixed_beta {
            None => {
                prog.minimize(AffExpr::var(beta, -1.0));
                Margin::Fixed(opt.gram_margin)
            }
            Some(b) => {
                let mut e = AffExpr::var(beta, 1.0);
                e.constant = -b;
                prog.require_zero(e);
                Margin::Var(prog.maximize_margin())
            }
        };
        super::vstep::require_positive_v(prob, &mut prog, &v, margin, opt);
        let gamma = rc.gamma;
        let mut h = v
            .mul_poly(&rc.s2)
            .sub(&v.lie_derivative(&prob.f))
            .sub(&AffPoly::from_poly(
                &(&rc.s2.scale(gamma) + &prob.norm_squared(opt.eps_l2)),
            ));
        for (k, r) in rho.iter().enumerate() {
            if r.is_zero() {
                continue;
            }
            let v0k = v0.deriv(k);
            // -(lambda (2 V_k v0_k - v0_k^2) + mu) rho / 2
            let lin = v.deriv(k).mul_poly(&(&v0k * r)).scale(-rc.lambda[k]);
            h = h.add(&lin).add(&AffPoly::from_poly(
                &(&(&(&v0k * &v0k) * r).scale(0.5 * rc.lambda[k]) - &r.scale(0.5 * rc.mu[k])),
            ));
        }
        prog.require_sos("remainder gamma containment", h, margin);
        let contain = super::vstep::Containment {
            p: &prob.shape_poly(),
            s1: &bc.s1,
            scale: 1.0,
        };
        let h3 = super::vstep::beta_containment(&v, &AffExpr::constant(gamma), &contain, beta);
        prog.require_sos("beta containment", h3, margin);
        for (g, sc) in prob.side.iter().zip(&rc.side) {
            let mut h4 = AffPoly::from_poly(g).add(&v.mul_poly(&sc.s));
            h4 = h4.sub(&AffPoly::from_poly(&sc.s.scale(gamma)));
            prog.require_sos("side constraint", h4, margin);
        }
        let (out, size, secs) = prog.solve(&opt.solver);
        stats.record(&out, &size, secs);
        let y = out.solution()?;
        Some((v.eval_decision(y), y[beta]))
    };
    let (_, b_star) = solve(None, stats)?;
    let target = 0.5 * (bc.beta + b_star);
    if target.partial_cmp(&bc.beta) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    solve(Some(target), stats).map(|(v, _)| v)
}
