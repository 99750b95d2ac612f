//! The three SOS steps of the V-s iteration (000 Sec 3, 003 Sec II) and the positivity
//! check, all in the scaled coordinates `z` of a [`Problem`] (where `p(z) = z'z`).
//!
//! Every step is accepted only when the solver reports `Solved` **and** the post-solve check
//! of each SOS constraint passes ([`crate::sos::check`]); multipliers are projected onto the
//! PSD cone before the check, so they are SOS by construction.

use super::{Problem, RoaOptions};
use crate::sos::check::{check_gram, clip_psd, gram_poly};
use crate::sos::{
    AffExpr, AffPoly, CsdpPoint, GramSetId, Margin, SdpSize, SolveOutcome, SosProgram, WarmStart,
};
use roaguard_models::{Mono, Poly};
use roaguard_shared::ConstraintMargin;
use std::sync::Arc;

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
    /// Most equality rows of one SDP.
    pub max_rows: usize,
    /// Level probes solved beside another on a second thread, speculatively (their SDPs
    /// are in `solves`; see [`super::level::maximize_level_speculative`]).
    pub speculative: usize,
}

impl StepStats {
    /// Adds the counts and times of `other`.
    pub fn merge(&mut self, other: &StepStats) {
        self.solves += other.solves;
        self.solver_s += other.solver_s;
        self.panics += other.panics;
        self.max_gram = self.max_gram.max(other.max_gram);
        self.max_rows = self.max_rows.max(other.max_rows);
        self.speculative += other.speculative;
    }

    /// Counts one solve of a program of `size` that took `secs`.
    pub(super) fn record(&mut self, out: &SolveOutcome, size: &SdpSize, secs: f64) {
        self.solves += 1;
        self.solver_s += secs;
        let largest = size.gram_sizes.iter().copied().max().unwrap_or(0);
        self.max_gram = self.max_gram.max(largest);
        self.max_rows = self.max_rows.max(size.equality_rows);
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
    /// CSDP's end point of the solve that certified it, if CSDP solved it in process with
    /// warm starts on: where the gamma probes of the next V start ([`GammaProbe::start`]).
    pub end: Option<Arc<CsdpPoint>>,
}

impl GammaCert {
    /// Where the gamma probes of a nearby V start: this certificate's CSDP end point, if
    /// it has one.
    pub fn warm_start(&self) -> WarmStart<'_> {
        self.end.as_deref().into()
    }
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
pub(super) fn require_side(
    prob: &Problem,
    prog: &mut SosProgram,
    v: &Poly,
    gamma: f64,
    degree: u32,
    opt: &RoaOptions,
) -> Vec<(usize, GramSetId)> {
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

/// The checked side containments of a solved program: for each side constraint `g` and its
/// `(constraint, multiplier gram)` from [`require_side`], `g - s (gamma - V)` with the solved
/// `s`. `v_minus_g` is `V - gamma`.
pub(super) fn side_certs(
    prob: &Problem,
    prog: &SosProgram,
    sides: &[(usize, GramSetId)],
    v_minus_g: &Poly,
    y: &[f64],
) -> Vec<SideCert> {
    prob.side
        .iter()
        .zip(sides)
        .map(|(g, (con, gram))| {
            let s = multiplier(prog, *gram, y);
            let hn = g - &(&s * &v_minus_g.scale(-1.0));
            SideCert {
                margin: check_constraint(prog, *con, &hn, y),
                s,
            }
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

pub(super) fn even_ceil(d: i64) -> u32 {
    let d = d.max(0) as u32;
    d + (d % 2)
}

/// Models with at most this many states get `extra = 2` in [`s2_basis`] by default. With 4
/// states and a quintic field the gamma-step Gram block is then 125 for quartic V and 209
/// for sextic V; with 7 states and a cubic field (the F/A-18) it would be 329 for quartic
/// V, so larger models keep the minimal s2.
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
pub(super) fn s2_extra(prob: &Problem, opt: &RoaOptions) -> u32 {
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
    vanishing_basis(prob, s2_degree(prob, v_degree, extra) / 2)
}

/// The degree of the gamma-step multiplier s2 for a V of degree `v_degree` (even): that of
/// `Vdot - V`, at least 2, plus `extra` above degree 2.
fn s2_degree(prob: &Problem, v_degree: u32, extra: u32) -> u32 {
    let vdot_deg = v_degree as i64 - 1 + prob.field_degree() as i64;
    even_ceil(vdot_deg - v_degree as i64).max(2) + if v_degree > 2 { extra } else { 0 }
}

/// Monomials in the problem's variables (states and parameters) of degree `1..=half` with
/// state degree at least 1: the Gram basis of a multiplier that must vanish at `z = 0` for
/// every parameter value.
pub(super) fn vanishing_basis(prob: &Problem, half: u32) -> Vec<Mono> {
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

/// An empty SOS program over the problem's variables whose multipliers keep the sign
/// symmetries of the problem and of the held polynomials `data` (V, multipliers, shapes:
/// every polynomial the program's constraints contain that is not a decision). Nothing is
/// lost by that (see [`crate::sos::symmetry`]); a decision V must then be built over
/// [`SosProgram::invariant_monomials`]. Without `opt.sign_symmetry`, a plain [`program`]
/// (the search for flips is skipped).
pub(super) fn symmetric_program(prob: &Problem, data: &[&Poly], opt: &RoaOptions) -> SosProgram {
    let prog = program(prob, opt);
    if opt.sign_symmetry {
        prog.with_sign_symmetries(prob.sign_symmetries(data))
    } else {
        prog
    }
}

/// An empty SOS program over the problem's variables; without `opt.sign_symmetry` its Gram
/// matrices are not split by parity class.
pub(super) fn program(prob: &Problem, opt: &RoaOptions) -> SosProgram {
    let prog = SosProgram::with_parameters(prob.nvars(), prob.n);
    if opt.sign_symmetry {
        prog
    } else {
        prog.without_sign_symmetry()
    }
}

/// Requires `h >= 0` for every parameter in the box: `h - sum_k s_k (1 - u_k^2)` SOS, with a
/// fresh SOS multiplier `s_k` per parameter whose degree matches `h` (none when `h` does not
/// involve the parameters). `vanishing`: `h` vanishes to second order at `z = 0` for every
/// `u`, so the `s_k` must vanish there too. The result checks itself after the solve
/// ([`OnBox::check`]).
pub(super) fn require_on_box(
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
pub(super) struct OnBox {
    pub(super) constraint: usize,
    pub(super) box_grams: Vec<GramSetId>,
}

impl OnBox {
    /// The post-solve check against the numeric polynomial `p` (the condition without its
    /// box terms): `p - sum_k s_k (1 - u_k^2)` with the solved, PSD-projected `s_k`.
    pub(super) fn check(
        &self,
        prob: &Problem,
        prog: &SosProgram,
        p: &Poly,
        y: &[f64],
    ) -> ConstraintMargin {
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

/// Extracts a multiplier `z'Qz` with `Q` projected onto the PSD cone (block by block, so
/// that a block-diagonal `Q` keeps its sign symmetry exactly).
pub(super) fn multiplier(prog: &SosProgram, gram: GramSetId, y: &[f64]) -> Poly {
    let mut p = Poly::zero(prog.nvars());
    for g in prog.gram_blocks(gram) {
        let (q, _) = clip_psd(&g.value(y), g.size());
        p = &p + &gram_poly(&g.basis, &q, prog.nvars());
    }
    p
}

/// Checks constraint `c` of a solved program against the recomputed polynomial `p`.
pub(super) fn check_constraint(
    prog: &SosProgram,
    c: usize,
    p: &Poly,
    y: &[f64],
) -> ConstraintMargin {
    let g = prog.constraint_gram(c, y);
    check_gram(p, &g.basis, &g.q)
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
    gamma_feasible_from(prob, degree, v, gamma, GammaProbe::default(), opt, stats)
}

/// How [`gamma_feasible_from`] departs from the plain gamma step: a warm start, and for
/// re-checking a V whose level is already known to hold (a robust V at one parameter
/// value), a multiplier degree and an interior solution.
#[derive(Clone, Copy, Debug, Default)]
pub struct GammaProbe<'a> {
    /// The multiplier s2 has at least this degree: a robust s2 at one parameter value is a
    /// polynomial of the robust s2's degree in the states, which the fixed model's own
    /// multiplier degree may not reach when its field's degree is lower.
    pub min_s2_degree: u32,
    /// Maximise the containment's Gram margin (`Q >= t I`, `t <= 1`) instead of accepting
    /// the solver's first feasible point: at a level where the certificate is tight the first
    /// point can sit on the boundary (an eigenvalue of -2e-10) while a strictly inside one
    /// exists.
    pub interior: bool,
    /// Where CSDP starts: the gamma probes of a search start from the end point of the
    /// probe that certified the last V's level (same shape, nearby coefficients).
    pub start: WarmStart<'a>,
}

/// [`gamma_feasible`] with the departures of `probe`.
pub fn gamma_feasible_from(
    prob: &Problem,
    degree: u32,
    v: &Poly,
    gamma: f64,
    probe: GammaProbe<'_>,
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<GammaCert> {
    if gamma > MAX_GAMMA_RATIO * v.max_abs_coeff() {
        return None;
    }
    let vdot_l2 = &v.lie_derivative(&prob.f) + &prob.norm_squared(opt.eps_l2);
    let mut prog = symmetric_program(prob, &[v], opt);
    let s2_deg =
        s2_degree(prob, degree, s2_extra(prob, opt)).max(even_ceil(probe.min_s2_degree as i64));
    let basis = vanishing_basis(prob, s2_deg / 2);
    let margin = if probe.interior {
        Margin::Var(prog.maximize_margin())
    } else {
        Margin::Fixed(opt.gram_margin)
    };
    // The margin maximised is the containment's; s2 needs only to be SOS (its own
    // smallest eigenvalue can be tiny in a perfectly good certificate).
    let (s2, g2) = prog.new_sos_poly(basis, Margin::Fixed(opt.gram_margin));
    let v_minus_g = v.add_const(-gamma);
    let h = s2.mul_poly(&v_minus_g).sub(&AffPoly::from_poly(&vdot_l2));
    let con = require_on_box(prob, &mut prog, "gamma containment", h, margin, true, opt);
    let sides = require_side(prob, &mut prog, v, gamma, degree, opt);
    let (out, size, secs) = prog.solve_from(&opt.solver, probe.start);
    stats.record(&out, &size, secs);
    if log::log_enabled!(log::Level::Debug) && out.solution().is_none() {
        log::debug!("gamma {gamma} solve failed: {out:?}");
    }
    let y = out.solution()?;
    let s2n = multiplier(&prog, g2, y);
    let margin = con.check(prob, &prog, &(&(&s2n * &v_minus_g) - &vdot_l2), y);
    let side = side_certs(prob, &prog, &sides, &v_minus_g, y);
    if log::log_enabled!(log::Level::Debug) {
        log::debug!("gamma {gamma} check {margin:?}");
    }
    let end = match &out {
        SolveOutcome::Solved { end, .. } => end.clone(),
        _ => None,
    };
    (margin.passes() && side.iter().all(|c| c.margin.passes())).then_some(GammaCert {
        gamma,
        s2: s2n,
        margin,
        side,
        end,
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
    let mut prog = symmetric_program(prob, &[v, p], opt);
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
    let (out, size, secs) = prog.solve(&opt.solver);
    stats.record(&out, &size, secs);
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
pub(super) fn max_level_fixed(
    prob: &Problem,
    base: &Poly,
    multiplier: &Poly,
    constraint: (&str, bool),
    opt: &RoaOptions,
    stats: &mut StepStats,
) -> Option<f64> {
    let mut prog = symmetric_program(prob, &[base, multiplier], opt);
    let level = prog.new_scalar();
    let mut h = AffPoly::from_poly(base);
    h.add_var_times(level, multiplier, -1.0);
    let (name, vanishing) = constraint;
    require_on_box(prob, &mut prog, name, h, Margin::Fixed(0.0), vanishing, opt);
    prog.minimize(AffExpr::var(level, -1.0));
    let (out, size, secs) = prog.solve(&opt.solver);
    stats.record(&out, &size, secs);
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
    let mut prog = symmetric_program(prob, &[s2_prev], opt);
    let q = prog.new_free_poly(&prog.invariant_monomials(&Mono::all_up_to(prob.n, degree, degree)));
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
    let (out, size, secs) = prog.solve(&opt.solver);
    stats.record(&out, &size, secs);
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
    let mut prog = symmetric_program(prob, &[v], opt);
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
    let (out, size, secs) = prog.solve(&opt.solver);
    stats.record(&out, &size, secs);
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
    let mut prog = symmetric_program(prob, &[], opt);
    let v = prog.new_free_poly(&prog.invariant_monomials(&Mono::all_up_to(n, 2, 2)));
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
    let (out, size, secs) = prog.solve(&opt.solver);
    stats.record(&out, &size, secs);
    let y = out.solution()?;
    Some(v.eval_decision(y))
}
