//! The three SOS steps of the V-s iteration (000 Sec 3, 003 Sec II) and the positivity
//! check, all in the scaled coordinates `z` of a [`Problem`] (where `p(z) = z'z`).
//!
//! Every step is accepted only when the solver reports `Solved` **and** the post-solve check
//! of each SOS constraint passes ([`crate::sos::check`]); multipliers are projected onto the
//! PSD cone before the check, so they are SOS by construction.

use super::{Problem, RoaOptions};
use crate::sos::check::{check_gram, clip_psd, gram_poly};
use crate::sos::{AffExpr, AffPoly, Margin, SolveOutcome, SosProgram};
use roaguard_models::{Mono, Poly};
use roaguard_shared::ConstraintMargin;

/// Statistics of one step (possibly many SDPs in a bisection).
#[derive(Clone, Copy, Debug, Default)]
pub struct StepStats {
    /// SDPs solved.
    pub solves: usize,
    /// Wall time in the solver (s).
    pub solver_s: f64,
    /// Solver panics contained.
    pub panics: usize,
    /// Largest Gram block.
    pub max_gram: usize,
}

impl StepStats {
    fn record(&mut self, out: &SolveOutcome, secs: f64, max_gram: usize) {
        self.solves += 1;
        self.solver_s += secs;
        self.max_gram = self.max_gram.max(max_gram);
        if matches!(out, SolveOutcome::SolverPanic(_)) {
            self.panics += 1;
        }
    }
}

/// The largest level of `p = x'Nx` (model units) the beta steps try: `1e8` is an
/// ellipsoid `1e4` times the shape's own in every direction, far beyond any aircraft
/// model's validity. A run that reaches it has found no edge of the region of attraction
/// (a globally stable field, for example), and certificates stay well scaled.
pub const MAX_BETA: f64 = 1e8;

/// The largest level of V the gamma steps try, relative to V's largest coefficient: above
/// it the containment's multiplier would have to be smaller than the solver's accuracy.
pub const MAX_GAMMA_RATIO: f64 = 1e6;

/// A checked gamma-step solution: `-(gamma - V) s2 - (Vdot + l2)` is SOS, and `{V <= gamma}`
/// lies inside each side constraint.
#[derive(Clone, Debug)]
pub struct GammaCert {
    /// The level.
    pub gamma: f64,
    /// The multiplier (SOS by construction).
    pub s2: Poly,
    /// Check of the containment constraint.
    pub margin: ConstraintMargin,
    /// One per side constraint of the problem, in order.
    pub side: Vec<SideCert>,
}

/// A checked side-constraint containment: `g - s (gamma - V)` is SOS, so `g >= 0` on
/// `{V <= gamma}`.
#[derive(Clone, Debug)]
pub struct SideCert {
    /// The multiplier (SOS by construction).
    pub s: Poly,
    /// Check of the constraint.
    pub margin: ConstraintMargin,
}

/// Monomial basis of a side-constraint multiplier: degrees `0..=(deg g - deg V)/2`.
pub(crate) fn side_basis(prob: &Problem, g: &Poly, v_degree: u32) -> Vec<Mono> {
    let half = g.degree().saturating_sub(v_degree) / 2;
    Mono::all_up_to(prob.n, 0, half)
}

/// Requires `g - s (gamma - V)` SOS for each side constraint `g`, with fresh multipliers
/// `s`; returns `(constraint, multiplier gram)` per side constraint.
fn require_side(
    prob: &Problem,
    prog: &mut SosProgram,
    v: &Poly,
    gamma: f64,
    degree: u32,
    opt: &RoaOptions,
) -> Vec<(usize, usize)> {
    let g_minus_v = (-v).add_const(gamma);
    prob.side
        .iter()
        .map(|g| {
            let (sj, gram) =
                prog.new_sos_poly(side_basis(prob, g, degree), Margin::Fixed(opt.gram_margin));
            let h = AffPoly::from_poly(g).sub(&sj.mul_poly(&g_minus_v));
            let c = prog.require_sos("side constraint", h, Margin::Fixed(opt.gram_margin));
            (c, gram)
        })
        .collect()
}

/// A checked beta-step solution: `(gamma - V) + (p - beta) s1` is SOS.
#[derive(Clone, Debug)]
pub struct BetaCert {
    /// The level of `p`.
    pub beta: f64,
    /// The level of V it was checked with.
    pub gamma: f64,
    /// The multiplier (SOS by construction).
    pub s1: Poly,
    /// Check of the containment constraint.
    pub margin: ConstraintMargin,
}

fn even_ceil(d: i64) -> u32 {
    let d = d.max(0) as u32;
    d + (d % 2)
}

/// Models with at most this many states get `extra = 2` in [`s2_basis`] by default. With 4
/// states and a quintic field the gamma-step Gram block is then 125 for quartic V (CSDP:
/// 1-6 s a solve) and 209 for sextic V (10-20 s); with 7 states and a cubic field (the
/// F/A-18) it would be 329 for quartic V (2-2.5 min), so larger models keep the minimal s2.
/// Measured from the degree-2 fixtures: gtm-long's quartic reached 3.3775 with it against
/// 3.1958 without, gtm-design's 1.86+ against a stall at 1.66.
pub const S2_EXTRA_MAX_STATES: usize = 4;

/// The default extra degree of s2 for a model with `n` states (see [`S2_EXTRA_MAX_STATES`]).
pub fn default_s2_extra(n: usize) -> u32 {
    if n <= S2_EXTRA_MAX_STATES {
        2
    } else {
        0
    }
}

/// The extra degree of s2 in use: `opt.s2_extra_degree`, or its default for the model size.
fn s2_extra(prob: &Problem, opt: &RoaOptions) -> u32 {
    opt.s2_extra_degree.unwrap_or(default_s2_extra(prob.n))
}

/// Monomial basis of the gamma-step multiplier s2: degrees 1..=deg/2 (no constant, since the
/// containment polynomial vanishes at the origin), deg = max(2, deg Vdot - deg V) + extra.
///
/// With the minimal degree, the top-degree part of the containment polynomial is
/// `V_top s2_top - grad(V_top) f_top`, which ties s2 to the field's top-degree terms for any
/// V of degree > 2 however small its top part; `extra = 2` makes the top part
/// `V_top s2_top` instead, which lets a quartic V grow from a quadratic one.
pub fn s2_basis(prob: &Problem, v_degree: u32, extra: u32) -> Vec<Mono> {
    let vdot_deg = v_degree as i64 - 1 + prob.field_degree() as i64;
    let d = even_ceil(vdot_deg - v_degree as i64).max(2) + if v_degree > 2 { extra } else { 0 };
    vanishing_basis(prob, d / 2)
}

/// Monomials in the problem's variables (states and parameters) of degree `1..=half` with
/// state degree at least 1: the Gram basis of a multiplier that must vanish at `z = 0` for
/// every parameter value.
fn vanishing_basis(prob: &Problem, half: u32) -> Vec<Mono> {
    Mono::all_up_to(prob.nvars(), 1, half)
        .into_iter()
        .filter(|m| roaguard_models::parametric::state_degree(*m, prob.n) >= 1)
        .collect()
}

/// The monomials of V: degrees 2..=`degree` in the states (no constant or linear part),
/// times the parameter monomials of degree up to `opt.v_param_degree` on robust problems.
pub fn v_basis(prob: &Problem, degree: u32, opt: &RoaOptions) -> Vec<Mono> {
    let states = Mono::all_up_to(prob.n, 2, degree);
    if prob.n_params == 0 || opt.v_param_degree == 0 {
        return states;
    }
    let params: Vec<Mono> = Mono::all_up_to(prob.nvars(), 0, opt.v_param_degree)
        .into_iter()
        .filter(|m| roaguard_models::parametric::state_degree(*m, prob.n) == 0)
        .collect();
    states
        .iter()
        .flat_map(|x| params.iter().map(move |u| x.mul(*u)))
        .collect()
}

/// An empty SOS program over the problem's variables.
fn program(prob: &Problem) -> SosProgram {
    SosProgram::with_parameters(prob.nvars(), prob.n)
}

/// Requires `h >= 0` for every parameter in the box: `h - sum_k s_k (1 - u_k^2)` SOS, with a
/// fresh SOS multiplier `s_k` per parameter whose degree matches `h` (none when `h` does not
/// involve the parameters). `vanishing`: `h` vanishes to second order at `z = 0` for every
/// `u`, so the `s_k` must vanish there too. The result checks itself after the solve
/// ([`OnBox::check`]).
fn require_on_box(
    prob: &Problem,
    prog: &mut SosProgram,
    name: &str,
    h: AffPoly,
    margin: Margin,
    vanishing: bool,
    opt: &RoaOptions,
) -> OnBox {
    let support = h.support();
    let uses_params = support
        .iter()
        .any(|m| (prob.n..prob.nvars()).any(|k| m.exp(k) > 0));
    let mut h = h;
    let mut grams = Vec::new();
    if uses_params {
        let deg = support.iter().map(|m| m.degree()).max().unwrap_or(2).max(2);
        let half = (deg - 1) / 2;
        for hk in prob.parameter_box() {
            let basis = if vanishing {
                vanishing_basis(prob, half)
            } else {
                Mono::all_up_to(prob.nvars(), 0, half)
            };
            let (sk, g) = prog.new_sos_poly(basis, Margin::Fixed(opt.gram_margin));
            h = h.sub(&sk.mul_poly(&hk));
            grams.push(g);
        }
    }
    OnBox {
        constraint: prog.require_sos(name, h, margin),
        box_grams: grams,
    }
}

/// An SOS constraint required on the parameter box ([`require_on_box`]): the constraint and
/// the Gram blocks of its box multipliers (none on a problem without parameters).
struct OnBox {
    constraint: usize,
    box_grams: Vec<usize>,
}

impl OnBox {
    /// The post-solve check against the numeric polynomial `p` (the condition without its
    /// box terms): `p - sum_k s_k (1 - u_k^2)` with the solved, PSD-projected `s_k`.
    fn check(&self, prob: &Problem, prog: &SosProgram, p: &Poly, y: &[f64]) -> ConstraintMargin {
        let mut q = p.clone();
        for (g, hk) in self.box_grams.iter().zip(prob.parameter_box()) {
            q = &q - &(&multiplier(prog, *g, y) * &hk);
        }
        check_constraint(prog, self.constraint, &q, y)
    }
}

/// Monomial basis of the beta-step multiplier s1: degrees 0..=(deg V - 2)/2.
pub fn s1_basis(prob: &Problem, v_degree: u32) -> Vec<Mono> {
    let d = even_ceil(v_degree as i64 - 2);
    Mono::all_up_to(prob.n, 0, d / 2)
}

/// `eps * z'z`.
pub fn eps_norm(n: usize, eps: f64) -> Poly {
    let mut p = Poly::zero(n);
    for i in 0..n {
        p.add_term(
            Mono::from_exponents(
                &(0..n)
                    .map(|k| if k == i { 2 } else { 0 })
                    .collect::<Vec<_>>(),
            ),
            eps,
        );
    }
    p
}

/// Extracts a multiplier `z'Qz` with `Q` projected onto the PSD cone.
fn multiplier(prog: &SosProgram, gram: usize, y: &[f64]) -> Poly {
    let g = &prog.grams()[gram];
    let (q, _) = clip_psd(&g.value(y), g.size());
    gram_poly(&g.basis, &q, prog.nvars())
}

/// Checks constraint `c` of a solved program against the recomputed polynomial `p`.
fn check_constraint(prog: &SosProgram, c: usize, p: &Poly, y: &[f64]) -> ConstraintMargin {
    let con = &prog.constraints()[c];
    let g = &prog.grams()[con.gram];
    check_gram(p, &g.basis, &g.value(y))
}

fn max_gram(prog: &SosProgram) -> usize {
    prog.grams().iter().map(|g| g.size()).max().unwrap_or(0)
}

/// Gamma step at a fixed level (multiplier degrees chosen for a V of degree `degree`): is `{V <= gamma}` inside `{Vdot < 0}` (with l2)?
pub fn gamma_feasible(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    gamma: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<GammaCert> {
    if gamma > MAX_GAMMA_RATIO * v.max_abs_coeff() {
        return None;
    }
    let vdot_l2 = &v.lie_derivative(&prob.f) + &prob.norm_squared(opt.eps_l2);
    let mut prog = program(prob);
    let basis = s2_basis(prob, degree, s2_extra(prob, opt));
    let (s2, g2) = prog.new_sos_poly(basis, Margin::Fixed(opt.gram_margin));
    let v_minus_g = v.add_const(-gamma);
    let h = s2.mul_poly(&v_minus_g).sub(&AffPoly::from_poly(&vdot_l2));
    let con = require_on_box(
        prob,
        &mut prog,
        "gamma containment",
        h,
        Margin::Fixed(opt.gram_margin),
        true,
        opt,
    );
    let sides = require_side(prob, &mut prog, v, gamma, degree, opt);
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    if log::log_enabled!(log::Level::Debug) && out.solution().is_none() {
        log::debug!("gamma {gamma} solve failed: {out:?}");
    }
    let y = out.solution()?;
    let s2n = multiplier(&prog, g2, y);
    let margin = con.check(prob, &prog, &(&(&s2n * &v_minus_g) - &vdot_l2), y);
    let side: Vec<SideCert> = prob
        .side
        .iter()
        .zip(&sides)
        .map(|(g, (con, gram))| {
            let s = multiplier(&prog, *gram, y);
            let hn = g - &(&s * &v_minus_g.scale(-1.0));
            SideCert {
                margin: check_constraint(&prog, *con, &hn, y),
                s,
            }
        })
        .collect();
    if log::log_enabled!(log::Level::Debug) {
        log::debug!("gamma {gamma} check {margin:?}");
    }
    (margin.passes() && side.iter().all(|c| c.margin.passes())).then_some(GammaCert {
        gamma,
        s2: s2n,
        margin,
        side,
    })
}

/// Beta step at a fixed level: is `{p <= beta}` inside `{V <= gamma}`? `p` is the shape
/// function in `z` (usually [`Problem::shape_poly`]; a shifted one for the union method).
#[allow(clippy::too_many_arguments)]
pub fn beta_feasible(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    p: &Poly,
    gamma: f64,
    beta: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<BetaCert> {
    if beta * prob.scale > MAX_BETA {
        return None;
    }
    let mut prog = program(prob);
    let (s1, g1) = prog.new_sos_poly(s1_basis(prob, degree), Margin::Fixed(opt.gram_margin));
    let g_minus_v = (-v).add_const(gamma);
    let p_minus_b = p.add_const(-beta);
    let h = AffPoly::from_poly(&g_minus_v).add(&s1.mul_poly(&p_minus_b));
    let con = require_on_box(
        prob,
        &mut prog,
        "beta containment",
        h,
        Margin::Fixed(opt.gram_margin),
        false,
        opt,
    );
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    let y = out.solution()?;
    let s1n = multiplier(&prog, g1, y);
    let margin = con.check(prob, &prog, &(&g_minus_v + &(&s1n * &p_minus_b)), y);
    margin.passes().then_some(BetaCert {
        beta,
        gamma,
        s1: s1n,
        margin,
    })
}

/// Largest gamma for which the gamma containment holds with `s2` held fixed (one SDP,
/// linear in gamma). The value is a search target, not a certificate: it sits on the
/// boundary of the feasible set and is certified afterwards with a fresh multiplier.
pub fn gamma_max_fixed(
    prob: &Problem,
    v: &Poly,
    s2: &Poly,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<f64> {
    // (V - gamma) s2 - Vdot - l2 = [s2 V - Vdot - l2] - gamma s2
    let vdot_l2 = &v.lie_derivative(&prob.f) + &prob.norm_squared(opt.eps_l2);
    max_level_fixed(
        prob,
        &(&(s2 * v) - &vdot_l2),
        s2,
        ("gamma containment", true),
        opt,
        stats,
    )
}

/// Largest beta for which the beta containment of `p` holds with `s1` held fixed (one SDP).
/// A search target, like [`gamma_max_fixed`].
pub fn beta_max_fixed(
    prob: &Problem,
    v: &Poly,
    p: &Poly,
    gamma: f64,
    s1: &Poly,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<f64> {
    // (gamma - V) + (p - beta) s1 = [(gamma - V) + p s1] - beta s1
    let base = (-v).add_const(gamma) + &(s1 * p);
    max_level_fixed(prob, &base, s1, ("beta containment", false), opt, stats)
}

/// Largest `L > 0` with `base - L * multiplier` SOS on the parameter box (one SDP), or
/// `None`. `constraint`: its name, and whether it vanishes at `z = 0` (see
/// [`require_on_box`]).
fn max_level_fixed(
    prob: &Problem,
    base: &Poly,
    multiplier: &Poly,
    constraint: (&str, bool),
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<f64> {
    let mut prog = program(prob);
    let level = prog.new_scalar();
    let mut h = AffPoly::from_poly(base);
    h.add_var_times(level, multiplier, -1.0);
    let (name, vanishing) = constraint;
    require_on_box(prob, &mut prog, name, h, Margin::Fixed(0.0), vanishing, opt);
    prog.minimize(AffExpr::var(level, -1.0));
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    out.solution()
        .map(|y| y[level])
        .filter(|l| l.is_finite() && *l > 0.0)
}

/// Upper bound `C` in `|z|^d <= q <= C |z|^d` for [`top_degree_seed`] (keeps its SDP bounded
/// when many forms are equally compatible).
const TOP_SEED_SPREAD: f64 = 100.0;

/// A top-degree form for a V of degree `degree` that starts from a lower-degree V whose
/// gamma-step multiplier is `s2_prev`: the homogeneous `q` of degree `degree`, with
/// `|z|^d <= q <= TOP_SEED_SPREAD |z|^d` (as SOS conditions), that minimises `kappa` in
/// `q s2_top - grad(q) . f_top + kappa |z|^(d + deg s2_top) in SOS`, where `s2_top` and
/// `f_top` are the top-degree parts of `s2_prev` and of the field (one SDP).
///
/// Why: with the minimal s2 (`deg s2 = deg f - 1`) that expression is the top-degree part of
/// the gamma containment of `V_prev + c q` with the old multiplier, however small `c` is. A
/// `q` for which it is SOS (`kappa <= 0`) lets the old multiplier carry over, so the new
/// degree can open near the old beta; the round form `(z'z)^(d/2)` instead forces a larger
/// s2 and a smaller gamma. `None` when there is no such tie (a larger s2, an even field
/// degree, a problem with parameters) or the solve fails; then the caller uses the round
/// form. Returns `(q, kappa)`.
pub fn top_degree_seed(
    prob: &Problem,
    degree: u32,
    s2_prev: &Poly,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<(Poly, f64)> {
    let field_degree = prob.field_degree();
    let s2_degree = s2_prev.degree();
    if prob.n_params > 0
        || field_degree < 2
        || s2_degree + 1 != field_degree
        || !degree.is_multiple_of(2)
    {
        return None;
    }
    let top = |p: &Poly, d: u32| p.filter(|m, _| m.degree() == d);
    let s2_top = top(s2_prev, s2_degree);
    let f_top: Vec<Poly> = prob.f.iter().map(|fi| top(fi, field_degree)).collect();
    let mut prog = program(prob);
    let q = prog.new_free_poly(&Mono::all_up_to(prob.n, degree, degree));
    let round = prob.norm_squared(1.0).pow(degree / 2);
    prog.require_sos(
        "seed lower bound",
        q.sub(&AffPoly::from_poly(&round)),
        Margin::Fixed(0.0),
    );
    prog.require_sos(
        "seed upper bound",
        AffPoly::from_poly(&round.scale(TOP_SEED_SPREAD)).sub(&q),
        Margin::Fixed(0.0),
    );
    let kappa = prog.new_scalar();
    let mut h = q.mul_poly(&s2_top).sub(&q.lie_derivative(&f_top));
    let reference = prob.norm_squared(1.0).pow((degree + s2_degree) / 2);
    h.add_var_times(kappa, &reference, 1.0);
    prog.require_sos("seed top-degree containment", h, Margin::Fixed(0.0));
    prog.minimize(AffExpr::var(kappa, 1.0));
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    let y = out.solution()?;
    let qn = q.eval_decision(y);
    let k = y[kappa];
    (k.is_finite() && !qn.is_zero()).then_some((qn, k))
}

/// Positivity: `V - l1` is SOS.
pub fn positivity(
    prob: &Problem,
    v: &Poly,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<ConstraintMargin> {
    let mut prog = program(prob);
    let p = v - &prob.norm_squared(opt.eps_l1);
    let con = require_on_box(
        prob,
        &mut prog,
        "positivity",
        AffPoly::from_poly(&p),
        Margin::Fixed(opt.gram_margin),
        true,
        opt,
    );
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    let y = out.solution()?;
    let m = con.check(prob, &prog, &p, y);
    m.passes().then_some(m)
}

/// A quadratic `V = z'Pz` that is a Lyapunov function of the linearisation for every
/// parameter value of the box (robust problems, where the nominal V_LIN may not be): the
/// robust analogue of `A'P + PA = -I`, namely `-(grad V . A(u) z) >= z'z` on the box, with
/// `P <= t I` and `t` minimised (the smallest such P). One SDP; `None` when infeasible.
pub fn robust_quadratic(prob: &Problem, opt: &RoaOptions, stats: &mut StepStats) -> Option<Poly> {
    let n = prob.n;
    let mut prog = program(prob);
    let v = prog.new_free_poly(&Mono::all_up_to(n, 2, 2));
    let t = prog.new_scalar();
    let zz = prob.norm_squared(1.0);
    prog.require_sos(
        "positivity",
        v.sub(&AffPoly::from_poly(&prob.norm_squared(opt.eps_l1))),
        Margin::Fixed(opt.gram_margin),
    );
    let mut upper = v.scale(-1.0);
    for (m, c) in zz.terms() {
        upper.add_term(m, &AffExpr::var(t, c), 1.0);
    }
    prog.require_sos("P <= t I", upper, Margin::Fixed(opt.gram_margin));
    let f_lin: Vec<Poly> = prob
        .f
        .iter()
        .map(|fi| fi.filter(|m, _| roaguard_models::parametric::state_degree(m, n) == 1))
        .collect();
    let h = v
        .lie_derivative(&f_lin)
        .scale(-1.0)
        .sub(&AffPoly::from_poly(&zz));
    require_on_box(
        prob,
        &mut prog,
        "linear decrease",
        h,
        Margin::Fixed(opt.gram_margin),
        true,
        opt,
    );
    prog.minimize(AffExpr::var(t, 1.0));
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    let y = out.solution()?;
    Some(v.eval_decision(y))
}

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
}

/// Whether the V step frees the level gamma: exactly when every beta multiplier s1 is a
/// constant c (a quadratic V). Then the beta constraint's constant term is `gamma - c beta`,
/// and with gamma held the V step cannot move beta past `gamma / c`, the old beta: it would
/// only re-centre V. With a non-constant s1 that bound is gone. Holding gamma there was
/// measured to do better in the long run: on gtm-long, V of degree 4 with gamma free
/// reached 2.571 after 10 iterations and 2.902 after 22, and with gamma held 1.698 and
/// 3.130 after 23 (3.196 after 35). On the F/A-18 baseline quartic stalled at 1.9707, gamma
/// free for every V gained 0.14% in 5 iterations before stalling again (2026-12-15).
fn gamma_free(contain: &[Containment<'_>]) -> bool {
    contain.iter().all(|c| c.s1.degree() == 0)
}

/// The V step: with the multipliers `s1` (of each containment) and `s2` held, find a new V
/// (degree `degree`, no constant or linear part) that maximises beta subject to all the SOS
/// conditions, and with it the level gamma when the s1 are constants ([`gamma_free`]). Two
/// SDPs: the first finds the largest beta*, the
/// second fixes beta between the previous beta and beta* and maximises the common Gram
/// margin `t` (`Q >= t I` for every Gram matrix, `t <= 1`), so that the new V is strictly
/// inside every constraint and passes the post-solve check. If the second fails, it is
/// retried nearer the previous beta ([`v_step_targets`]), at most twice; if only the previous
/// beta passes, once more where the margins' chord says it still should ([`chord_target`]).
/// Returns the new V and its beta, or `None` when every try failed.
#[allow(clippy::too_many_arguments)]
pub fn v_step(
    prob: &Problem,
    degree: u32,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    beta_prev: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<VStep> {
    let debug = log::log_enabled!(log::Level::Debug);
    // Phase 1: beta* with plain PSD Gram matrices.
    let VStepProgram { prog, beta, .. } = v_step_program(prob, degree, contain, gc, opt, None);
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    if debug && out.solution().is_none() {
        log::debug!("v_step phase 1 failed: {out:?}");
    }
    let b_star = out.solution().map(|y| y[beta]);
    // Phase 2: beta fixed part of the way back towards the previous (strictly feasible)
    // beta, maximise the Gram margin. By concavity of lambda_min the margin there is at
    // least `v_step_backoff` times the previous one. If that solve or its check fails, back
    // off further, down to the previous beta itself (where the old V is strictly feasible,
    // so the step can at least re-centre V); if phase 1 failed, go there directly.
    // The nearest failed try with a solved (negative) margin, for the chord below.
    let mut nearest_failure: Option<(f64, f64)> = None;
    let mut recentred = None;
    for b in v_step_targets(b_star, beta_prev, opt.v_step_backoff) {
        match v_step_at(prob, degree, contain, gc, b, opt, stats) {
            (Some(vs), t0) if b == beta_prev => {
                recentred = Some((vs, t0));
                break;
            }
            (Some(vs), _) => return Some(vs),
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
        if let (Some(better), _) = v_step_at(prob, degree, contain, gc, bc, opt, stats) {
            return Some(better);
        }
        if debug {
            log::debug!("v_step at the chord target {bc} failed too");
        }
    }
    Some(vs)
}

/// `V - l1 in SOS` on the parameter box, for a decision V.
fn require_positive_v(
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
fn beta_containment(v: &AffPoly, gamma: &AffExpr, c: &Containment<'_>, beta: usize) -> AffPoly {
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
    let mut prog = program(prob);
    let v = prog.new_free_poly(&v_basis(prob, degree, opt));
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
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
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

/// Phase 2 of [`v_step`] at a fixed beta `b`: maximise the common Gram margin, then check
/// every constraint with the numeric V. Returns the step (`None` if the solve or a check
/// fails) and the solved margin `t` (`None` if the solve failed).
#[allow(clippy::too_many_arguments)]
fn v_step_at(
    prob: &Problem,
    degree: u32,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    b: f64,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> (Option<VStep>, Option<f64>) {
    let debug = log::log_enabled!(log::Level::Debug);
    let s2 = &gc.s2;
    let VStepProgram {
        prog,
        v,
        gamma: gamma_var,
        t,
        cons,
        ..
    } = v_step_program(prob, degree, contain, gc, opt, Some(b));
    let (out, _, secs) = prog.solve(&opt.solver);
    stats.record(&out, secs, max_gram(&prog));
    if debug && out.solution().is_none() {
        log::debug!("v_step phase 2 failed: {out:?}");
    }
    let Some(y) = out.solution() else {
        return (None, None);
    };
    let t_solved = t.map(|t| y[t]);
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
        log::debug!(
            "v_step at beta {b}: t {} checks {m1:?} {m2:?} {m3:?}",
            t_solved.unwrap_or(0.0)
        );
    }
    let step = (ok && b.is_finite() && b > 0.0).then_some(VStep {
        v: vn,
        gamma,
        beta: b,
        positivity: m1,
        gamma_margin: m2,
        side_margins: m4,
        beta_margins: m3,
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

/// Builds the V-step program. With `fixed_beta = None` beta is a decision variable to
/// maximise; with `Some(b)` beta is fixed and the common Gram margin `t` is maximised. The
/// multipliers s1 and s2 are held. Gamma is held at the old level
/// unless [`gamma_free`]; then it is free, at most `V_STEP_GAMMA_GROWTH` times the old
/// one (a guard against an unbounded step; V is renormalised afterwards).
fn v_step_program(
    prob: &Problem,
    degree: u32,
    contain: &[Containment<'_>],
    gc: &GammaCert,
    opt: &RoaOptions,
    fixed_beta: Option<f64>,
) -> VStepProgram {
    let s2 = &gc.s2;
    let mut prog = program(prob);
    let v = prog.new_free_poly(&v_basis(prob, degree, opt));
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
    let (margin, t) = match fixed_beta {
        None => (Margin::Fixed(opt.gram_margin), None),
        Some(b) => {
            prog.require_zero({
                let mut e = AffExpr::var(beta, 1.0);
                e.constant = -b;
                e
            });
            let t = prog.new_scalar();
            let mut cap = AffExpr::var(t, -1.0);
            cap.constant = 1.0;
            prog.require_nonnegative(cap);
            prog.minimize(AffExpr::var(t, -1.0));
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
    if fixed_beta.is_none() {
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

/// The first upward step of [`maximize_level`] from a known level (relative) when nothing
/// better is known.
pub const LEVEL_UP_STEP: f64 = 0.05;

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
    use super::{chord_target, maximize_level, v_step_targets, CHORD_SAFETY};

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
