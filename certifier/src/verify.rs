//! The independent verifier: from a certificate file and the model alone, prove the three
//! claims of a region-of-attraction certificate in exact rational arithmetic.
//!
//! In the certificate's coordinates `z = T x` (x the deviation from trim, model units), with
//! `f_z(z) = T f(T^-1 z)` and `p(z) = z' T^-T N T^-1 z` computed exactly (T^-1 by exact
//! Gauss-Jordan), and `eps = 1e-6`:
//! 1. positivity: `V - eps z'z` is SOS;
//! 2. gamma containment: `(V - gamma) s2 - (grad V . f_z + eps z'z)` is SOS with `s2` SOS,
//!    so `Vdot <= -eps |z|^2` on `{V <= gamma}`;
//! 3. beta containment: `(gamma - V) + (p - beta) s1` is SOS with `s1` SOS, so
//!    `{x'Nx <= beta}` lies in `{V <= gamma}`.
//!
//! The multipliers and Gram matrices are not in the file: the verifier finds them again
//! with floating-point SDPs (V, gamma and beta held fixed), then discards every floating
//! claim and proves each SOS condition exactly. For `P = m'Qm + R` (R the exact residual of
//! the float Gram matrix `Q`), R is absorbed into `Q' = Q + E` (every monomial of R must be a
//! product of two basis monomials), and `Q' >= 0` follows from `Q - cI > 0` (decided exactly
//! by the leading principal minors) and `||E||_F <= c` (compared exactly). Multipliers are
//! `m'(S + dI)m` with `S` the PSD projection of the solver's block and `d > 0`, proved
//! positive definite the same way.

use crate::cholesky_proof::{min_eigenvalue_above, FloatProof};
use crate::error::Error;
use crate::exact::{gram_qpoly, inverse, positive_definite, rational, to_f64, QPoly, Rational};
use crate::roa::steps::{s1_basis, s2_basis};
use crate::roa::{Problem, RoaOptions};
use crate::sos::check::{clip_psd, min_eigenvalue, project_onto_coefficients};
use crate::sos::{AffPoly, GramMatrix, Margin, SosProgram};
use num_traits::Zero;
use roaguard_models::{Mono, PolyModel};
use roaguard_shared::Certificate;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// `eps` of `l1 = eps z'z` and `l2 = eps z'z` (the certifier's defaults).
pub const EPS: f64 = 1e-6;

/// The verdict on one SOS condition.
#[derive(Clone, Debug, Serialize)]
pub struct ConditionCheck {
    /// `positivity`, `gamma containment` or `beta containment`.
    pub name: String,
    /// Proved exactly.
    pub verified: bool,
    /// Size of the Gram basis.
    pub basis_size: usize,
    /// A rigorous lower bound on the smallest eigenvalue of the exact Gram matrix
    /// `c - ||E||_F` (rounded to f64 for the report); 0 when not verified.
    pub min_eig_lower: f64,
    /// `||E||_F` of the exact residual correction (rounded).
    pub residual_frobenius: f64,
    /// Whether the multiplier (if any) was proved SOS.
    pub multiplier_sos: bool,
    /// Why it failed, when it did.
    pub failure: Option<String>,
}

/// The verifier's report.
#[derive(Clone, Debug, Serialize)]
pub struct VerifyReport {
    /// Model name.
    pub model: String,
    /// The model fingerprint recomputed from the certificate's own fields equals the
    /// model's (every field copied from the model is the model's).
    pub fingerprint_matches: bool,
    /// What differs between the certificate's copies of the model's fields and the model,
    /// one line per field (empty when bound). The conditions are not tried when it is not.
    pub binding: Vec<String>,
    /// Every condition proved.
    pub verified: bool,
    /// The three conditions.
    pub conditions: Vec<ConditionCheck>,
    /// Claimed levels.
    pub gamma: f64,
    /// Claimed beta (model coordinates).
    pub beta: f64,
    /// Wall time (s).
    pub wall_s: f64,
}

/// The exact data of a certificate.
pub(crate) struct ExactProblem {
    n: usize,
    /// V, exact, in the certificate's coordinates.
    pub(crate) v: QPoly,
    f: Vec<QPoly>,
    p: QPoly,
    zz: QPoly,
    /// `T^-1`, exact.
    t_inv: Vec<Rational>,
}

/// The exact data of `cert` for `model` (T^-1 by exact Gauss-Jordan).
pub(crate) fn exact_problem(cert: &Certificate, model: &PolyModel) -> Result<ExactProblem, Error> {
    let n = cert.dim();
    if model.dim() != n {
        return Err(Error::Other(format!(
            "the certificate has {n} states, model '{}' has {}",
            model.name,
            model.dim()
        )));
    }
    let t: Vec<Rational> = cert.transform.iter().map(|v| rational(*v)).collect();
    let t_inv = inverse(&t, n).ok_or("the certificate's transform T is singular")?;
    let fx: Vec<QPoly> = model.f.iter().map(QPoly::from_poly).collect();
    let fx_z: Vec<QPoly> = fx.iter().map(|fi| fi.linear_change(&t_inv)).collect();
    let f: Vec<QPoly> = (0..n)
        .map(|i| {
            let mut acc = QPoly::zero(n);
            for (j, fj) in fx_z.iter().enumerate() {
                acc = acc.add_scaled(fj, &t[i * n + j]);
            }
            acc
        })
        .collect();
    let v = QPoly::from_poly(&crate::certificate::certificate_v(cert));
    // p(z) = x'Nx at x = T^-1 z.
    let mut px = QPoly::zero(n);
    for i in 0..n {
        for j in 0..n {
            px.add_term(
                Mono::var(i).mul(Mono::var(j)),
                &rational(cert.shape[i * n + j]),
            );
        }
    }
    let p = px.linear_change(&t_inv);
    let mut zz = QPoly::zero(n);
    for i in 0..n {
        zz.add_term(Mono::var(i).mul(Mono::var(i)), &rational(1.0));
    }
    Ok(ExactProblem {
        n,
        v,
        f,
        p,
        zz,
        t_inv,
    })
}

/// The check of the first of `tries` that is proved, else of the last one that reached a
/// solution, else `none`. `attempt` is `None` when its SDP was not solved.
fn first_proved<T>(
    tries: impl IntoIterator<Item = T>,
    none: ConditionCheck,
    mut attempt: impl FnMut(T) -> Option<ConditionCheck>,
) -> ConditionCheck {
    let mut check = none;
    for t in tries {
        if let Some(c) = attempt(t) {
            check = c;
            if check.verified {
                break;
            }
        }
    }
    check
}

/// Which Gram matrix a verification program asks the solver for.
#[derive(Clone, Copy, Debug)]
enum GramChoice {
    /// Any positive semidefinite one (a feasibility problem): the first try.
    Feasible,
    /// The most interior one, the largest `t <= 1` with `Q - tI >= 0`: the retry when the
    /// first matrix was too close to singular for the exact proof (a feasibility solution
    /// can sit within the solver's tolerance of the cone's boundary).
    MostInterior,
}

impl GramChoice {
    const ALL: [GramChoice; 2] = [GramChoice::Feasible, GramChoice::MostInterior];

    /// The margin of the condition's Gram block (with its objective and bound added to
    /// `prog` for [`GramChoice::MostInterior`]).
    fn margin(self, prog: &mut SosProgram) -> Margin {
        match self {
            GramChoice::Feasible => Margin::Fixed(0.0),
            GramChoice::MostInterior => Margin::Var(prog.maximize_margin()),
        }
    }
}

/// The outcome of the exact check of one SOS condition.
struct Proof {
    verified: bool,
    min_eig_lower: f64,
    residual_frobenius: f64,
    failure: Option<String>,
}

/// Proves `p` SOS exactly from the float Gram matrix `q` over `basis`.
fn prove_sos(p: &QPoly, basis: &[Mono], q: &[f64]) -> Proof {
    let k = basis.len();
    let n = p.nvars();
    let fail = |msg: String| Proof {
        verified: false,
        min_eig_lower: 0.0,
        residual_frobenius: f64::NAN,
        failure: Some(msg),
    };
    if k == 0 {
        return if p.terms().next().is_none() {
            Proof {
                verified: true,
                min_eig_lower: f64::INFINITY,
                residual_frobenius: 0.0,
                failure: None,
            }
        } else {
            fail("empty Gram basis for a non-zero polynomial".into())
        };
    }
    // Float projection first (shrinks the residual), then everything exact.
    let proj = project_onto_coefficients(&p.to_poly(), basis, q).unwrap_or_else(|| q.to_vec());
    let lam = min_eigenvalue(&proj, k);
    if lam.is_nan() || lam <= 0.0 {
        return fail(format!(
            "the Gram matrix is not positive definite (lambda_min ~ {lam:.3e})"
        ));
    }
    // Entries on a common dyadic grid fine enough that the rounding (absorbed into E like
    // any residual) costs at most 1/1000 of the margin: the exact elimination then works on
    // integers of a bounded size, so its cost is predictable.
    let grid = dyadic_grid(lam * 1e-3 / k as f64, &proj);
    let qq: Vec<Rational> = proj.iter().map(|v| rational(on_grid(*v, grid))).collect();
    let residual = p.sub(&gram_qpoly(basis, &qq, n));
    let mut count: BTreeMap<Mono, usize> = BTreeMap::new();
    for a in basis {
        for b in basis {
            *count.entry(a.mul(*b)).or_default() += 1;
        }
    }
    let mut e_frob2 = Rational::zero();
    for (m, r) in residual.terms() {
        let Some(c) = count.get(m) else {
            return fail(format!(
                "the residual has a monomial (degree {}) that the Gram basis cannot produce",
                m.degree()
            ));
        };
        e_frob2 += r * r / Rational::from_integer((*c as i64).into());
    }
    let e_frob = to_f64(&e_frob2).sqrt();
    let grid_q: Vec<f64> = proj.iter().map(|v| on_grid(*v, grid)).collect();
    // Every shift first by the floating-point Cholesky proof (k^3/3 flops), then, for a
    // matrix it cannot decide, by the exact elimination.
    let levels: Vec<(f64, Rational)> = [0.5, 0.1, 0.01]
        .iter()
        .map(|frac| on_grid(lam * frac, grid))
        .map(|c| (c, rational(c)))
        .filter(|(_, c_q)| e_frob2 <= c_q * c_q)
        .collect();
    let proved = |c: f64| Proof {
        verified: true,
        min_eig_lower: (c - e_frob) * (1.0 - 1e-12),
        residual_frobenius: e_frob,
        failure: None,
    };
    if let Some((c, _)) = levels
        .iter()
        .find(|(c, _)| min_eigenvalue_above(&grid_q, k, *c) == FloatProof::Proved)
    {
        return proved(*c);
    }
    if !levels.is_empty() {
        log::debug!("Gram {k} x {k}: floating-point Cholesky proof undecided; exact elimination");
    }
    for (c, c_q) in &levels {
        let mut shifted = qq.clone();
        for i in 0..k {
            shifted[i * k + i] -= c_q;
        }
        if positive_definite(&shifted, k).is_ok() {
            return proved(*c);
        }
    }
    fail(format!(
        "no shift c with Q - cI > 0 and ||E||_F <= c (lambda_min ~ {lam:.3e}, ||E||_F ~ {e_frob:.3e})"
    ))
}

/// The largest power of two at most `fine`, or `None` when the entries of `m` would need
/// more than 52 bits on it (then the entries are used as they are).
fn dyadic_grid(fine: f64, m: &[f64]) -> Option<f64> {
    let top = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if !(fine.is_finite() && fine > 0.0) || top / fine >= 2f64.powi(52) {
        return None;
    }
    Some(2f64.powi(fine.log2().floor() as i32))
}

/// `v` rounded to the nearest multiple of `grid` (exact in f64: `grid` is a power of two and
/// the quotient fits 52 bits); `v` itself without a grid.
fn on_grid(v: f64, grid: Option<f64>) -> f64 {
    match grid {
        Some(g) => (v / g).round() * g,
        None => v,
    }
}

/// An exact SOS multiplier `m'(S + dI)m` from a solver block, with its PD proof.
fn exact_multiplier(gram: &GramMatrix, n: usize) -> (QPoly, bool) {
    let (basis, k) = (&gram.basis, gram.size());
    let (s, _) = clip_psd(&gram.q, k);
    let scale = (0..k)
        .map(|i| s[i * k + i].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    let d = 1e-12 * scale;
    // The multiplier is whatever the rounded matrix is; the grid only has to keep it
    // positive definite, which `d / 4k` does (the rounding moves eigenvalues by less).
    let grid = dyadic_grid(d / (4.0 * k as f64), &s);
    let d = on_grid(d, grid);
    let mut sq: Vec<Rational> = s.iter().map(|v| rational(on_grid(*v, grid))).collect();
    for i in 0..k {
        sq[i * k + i] += rational(d);
    }
    // The same matrix in f64 (grid values plus d on the diagonal are exact there when the
    // grid exists; otherwise the float proof is skipped).
    let sq_f: Vec<f64> = (0..k * k)
        .map(|e| on_grid(s[e], grid) + if e % (k + 1) == 0 { d } else { 0.0 })
        .collect();
    let same = grid.is_some() && sq_f.iter().zip(&sq).all(|(f, q)| rational(*f) == *q);
    let ok = (same && min_eigenvalue_above(&sq_f, k, d / 2.0) == FloatProof::Proved) || {
        log::debug!(
            "multiplier {k} x {k}: floating-point Cholesky proof undecided; exact elimination"
        );
        let mut half = sq.clone();
        for i in 0..k {
            half[i * k + i] -= rational(d / 2.0);
        }
        positive_definite(&half, k).is_ok()
    };
    (gram_qpoly(basis, &sq, n), ok)
}

fn condition(name: &str, k: usize, proof: Proof, multiplier_sos: bool) -> ConditionCheck {
    let mut failure = proof.failure;
    if !multiplier_sos && failure.is_none() {
        failure = Some("the multiplier is not provably SOS".into());
    }
    ConditionCheck {
        name: name.into(),
        verified: proof.verified && multiplier_sos,
        basis_size: k,
        min_eig_lower: proof.min_eig_lower,
        residual_frobenius: proof.residual_frobenius,
        multiplier_sos,
        failure,
    }
}

fn failed(name: &str, why: &str) -> ConditionCheck {
    ConditionCheck {
        name: name.into(),
        verified: false,
        basis_size: 0,
        min_eig_lower: 0.0,
        residual_frobenius: f64::NAN,
        multiplier_sos: false,
        failure: Some(why.into()),
    }
}

/// Proves `g >= 0` on `{V <= level}` in exact arithmetic: `g - s (level - V)` SOS with `s`
/// SOS, `g` in the model's shifted coordinates, tried with the multiplier degrees of
/// [`crate::roa::steps::side_basis`] and 2 more.
pub(crate) fn side_condition(
    ex: &ExactProblem,
    prob: &Problem,
    v: &roaguard_models::Poly,
    level: f64,
    name: &str,
    g_model: &roaguard_models::Poly,
    opt: &RoaOptions,
) -> ConditionCheck {
    let n = ex.n;
    let vdeg = v.degree();
    let g = QPoly::from_poly(g_model).linear_change(&ex.t_inv);
    let g_float = g.to_poly();
    let tries = [0, 2]
        .into_iter()
        .flat_map(|extra| GramChoice::ALL.map(|choice| (extra, choice)));
    first_proved(
        tries,
        failed(name, "no multiplier found (SDP not solved)"),
        |(extra, choice)| {
            let basis: Vec<Mono> = {
                let base = crate::roa::steps::side_basis(prob, &g_float, vdeg);
                let top = base.iter().map(|m| m.degree()).max().unwrap_or(0) + extra / 2;
                Mono::all_up_to(n, 0, top)
            };
            let mut prog = SosProgram::new(n);
            let (s, gs) = prog.new_sos_poly(basis.clone(), Margin::Fixed(0.0));
            let g_minus_v = (-v).add_const(level);
            let h = AffPoly::from_poly(&g_float).sub(&s.mul_poly(&g_minus_v));
            let margin = choice.margin(&mut prog);
            let c = prog.require_sos(name, h, margin);
            let (out, _, _) = prog.solve(&opt.solver);
            let y = out.solution()?;
            let (sq, s_ok) = exact_multiplier(&prog.gram_matrix(gs, y), n);
            let target = g.sub(&sq.mul(&QPoly::zero(n).sub(&ex.v).add_const(&rational(level))));
            let gram = prog.constraint_gram(c, y);
            let proof = prove_sos(&target, &gram.basis, &gram.q);
            Some(condition(name, gram.size(), proof, s_ok))
        },
    )
}

/// How the gamma containment is stated.
#[derive(Clone, Copy, Debug)]
pub enum GammaCondition<'a> {
    /// `dV/dt` along the model's polynomial field (condition 2 of the module docs).
    Field,
    /// For every field within `rho` of the model's (`rho` one polynomial per state, in the
    /// model's shifted coordinates, see [`crate::roa::remainder`]), at the level
    /// `gamma + offset`: a non-polynomial model's expansion, whose exact equilibrium is
    /// within `offset` (in V) of the certificate's trim. The side constraints are then
    /// proved at that level too.
    Remainder {
        /// The remainder bound per state.
        rho: &'a [roaguard_models::Poly],
        /// Added to the certificate's gamma (rounded up).
        offset: f64,
    },
}

/// Verifies `cert` against `model` (see the module docs).
pub fn verify(cert: &Certificate, model: &PolyModel) -> Result<VerifyReport, Error> {
    verify_with(cert, model, GammaCondition::Field)
}

/// [`verify`] with the gamma containment stated by `gamma_condition`.
pub fn verify_with(
    cert: &Certificate,
    model: &PolyModel,
    gamma_condition: GammaCondition<'_>,
) -> Result<VerifyReport, Error> {
    let start = Instant::now();
    let binding = crate::certificate::binding_mismatches(cert, model);
    let fingerprint_matches = binding.is_empty() && cert.model_fingerprint() == model.fingerprint();
    if !fingerprint_matches {
        return Ok(VerifyReport {
            model: model.name.clone(),
            fingerprint_matches,
            binding,
            verified: false,
            conditions: Vec::new(),
            gamma: cert.gamma,
            beta: cert.beta,
            wall_s: start.elapsed().as_secs_f64(),
        });
    }
    let ex = exact_problem(cert, model)?;
    let n = ex.n;
    let opt = RoaOptions::default();
    let v = ex.v.to_poly();
    let vdeg = v.degree();
    let gamma = rational(cert.gamma);
    let beta = rational(cert.beta);
    let eps_zz = {
        let mut e = QPoly::zero(n);
        for (m, c) in ex.zz.terms() {
            e.add_term(*m, &(c * rational(EPS)));
        }
        e
    };
    let mut conditions = Vec::new();

    // 1. Positivity.
    let target = ex.v.sub(&eps_zz);
    conditions.push(first_proved(
        GramChoice::ALL,
        failed("positivity", "no Gram matrix found (SDP not solved)"),
        |choice| {
            let mut prog = SosProgram::new(n);
            let margin = choice.margin(&mut prog);
            let c = prog.require_sos("positivity", AffPoly::from_poly(&target.to_poly()), margin);
            let (out, _, _) = prog.solve(&opt.solver);
            let y = out.solution()?;
            let g = prog.constraint_gram(c, y);
            let proof = prove_sos(&target, &g.basis, &g.q);
            Some(condition("positivity", g.size(), proof, true))
        },
    ));

    // The float problem the multiplier bases are chosen for.
    let prob = Problem::with_transform(model, &cert.transform, &cert.shape, 1.0)?;
    let vdot = ex.v.lie_derivative(&ex.f);

    // 2. Gamma containment: try the certifier's multiplier degrees, then 2 more.
    let side_gamma = match gamma_condition {
        GammaCondition::Field => cert.gamma,
        GammaCondition::Remainder { offset, .. } => (cert.gamma + offset).next_up(),
    };
    match gamma_condition {
        GammaCondition::Field => conditions.push(field_gamma_containment(
            cert, &ex, &prob, &v, &vdot, &eps_zz, &opt,
        )),
        GammaCondition::Remainder { rho, .. } => conditions.push(remainder_gamma_containment(
            &ex, &prob, &v, &vdot, &eps_zz, rho, side_gamma, &opt,
        )),
    }

    // 3. Beta containment.
    let basis = s1_basis(&prob, vdeg);
    conditions.push(first_proved(
        GramChoice::ALL,
        failed("beta containment", "no multiplier found (SDP not solved)"),
        |choice| {
            let mut prog = SosProgram::new(n);
            let (s1, g1) = prog.new_sos_poly(basis.clone(), Margin::Fixed(0.0));
            let g_minus_v = (-&v).add_const(cert.gamma);
            let p_minus_b = ex.p.to_poly().add_const(-cert.beta);
            let h = AffPoly::from_poly(&g_minus_v).add(&s1.mul_poly(&p_minus_b));
            let margin = choice.margin(&mut prog);
            let c = prog.require_sos("beta containment", h, margin);
            let (out, _, _) = prog.solve(&opt.solver);
            let y = out.solution()?;
            let (s1q, s1_ok) = exact_multiplier(&prog.gram_matrix(g1, y), n);
            let target = QPoly::zero(n)
                .sub(&ex.v)
                .add_const(&gamma)
                .add(&s1q.mul(&ex.p.add_const(&-beta.clone())));
            let g = prog.constraint_gram(c, y);
            let proof = prove_sos(&target, &g.basis, &g.q);
            Some(condition("beta containment", g.size(), proof, s1_ok))
        },
    ));
    // 4. Side constraints of the model: `g - s (gamma - V)` SOS with `s` SOS, so `g >= 0` on
    //    `{V <= gamma}` (the certified region lies where the model says its field holds).
    for side in &model.side {
        let name = format!("side: {}", side.name);
        conditions.push(side_condition(
            &ex, &prob, &v, side_gamma, &name, &side.g, &opt,
        ));
    }
    let verified = fingerprint_matches && conditions.iter().all(|c| c.verified);
    Ok(VerifyReport {
        model: model.name.clone(),
        fingerprint_matches,
        binding,
        verified,
        conditions,
        gamma: cert.gamma,
        beta: cert.beta,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Condition 2 along the model's field: `(V - gamma) s2 - (Vdot + eps z'z)` SOS.
fn field_gamma_containment(
    cert: &Certificate,
    ex: &ExactProblem,
    prob: &Problem,
    v: &roaguard_models::Poly,
    vdot: &QPoly,
    eps_zz: &QPoly,
    opt: &RoaOptions,
) -> ConditionCheck {
    let n = ex.n;
    let vdeg = v.degree();
    let gamma = rational(cert.gamma);
    let tries = [if n <= 2 { 2 } else { 0 }, 2, 4]
        .into_iter()
        .flat_map(|extra| GramChoice::ALL.map(|choice| (extra, choice)));
    first_proved(
        tries,
        failed("gamma containment", "no multiplier found (SDP not solved)"),
        |(extra, choice)| {
            let basis = s2_basis(prob, vdeg, extra);
            let mut prog = SosProgram::new(n);
            let (s2, g2) = prog.new_sos_poly(basis.clone(), Margin::Fixed(0.0));
            let v_minus_g = v.add_const(-cert.gamma);
            let vdot_l2 = &vdot.to_poly() + &eps_zz.to_poly();
            let h = s2.mul_poly(&v_minus_g).sub(&AffPoly::from_poly(&vdot_l2));
            let margin = choice.margin(&mut prog);
            let c = prog.require_sos("gamma containment", h, margin);
            let (out, _, _) = prog.solve(&opt.solver);
            let y = out.solution()?;
            let (s2q, s2_ok) = exact_multiplier(&prog.gram_matrix(g2, y), n);
            let target = s2q
                .mul(&ex.v.add_const(&-gamma.clone()))
                .sub(&vdot.add(eps_zz));
            let g = prog.constraint_gram(c, y);
            let proof = prove_sos(&target, &g.basis, &g.q);
            Some(condition("gamma containment", g.size(), proof, s2_ok))
        },
    )
}

/// Condition 2 for every field within `rho` of the model's, at the level `gamma`:
/// `(V - gamma) s2 - (Vdot + eps z'z) - sum_k (lambda_k V_k^2 + mu_k) rho_k / 2` SOS with
/// `s2` SOS and `lambda_k mu_k >= 1` (see [`crate::roa::remainder`]), all exact: `rho` in
/// the certificate's coordinates from the exact `T^-1`, `mu_k` raised to `1 / lambda_k`
/// where the rounded pair falls short.
#[allow(clippy::too_many_arguments)]
fn remainder_gamma_containment(
    ex: &ExactProblem,
    prob: &Problem,
    v: &roaguard_models::Poly,
    vdot: &QPoly,
    eps_zz: &QPoly,
    rho: &[roaguard_models::Poly],
    gamma: f64,
    opt: &RoaOptions,
) -> ConditionCheck {
    use num_traits::One;
    let n = ex.n;
    let name = "remainder gamma containment";
    let t: Vec<Rational> = prob.t.iter().map(|x| rational(*x)).collect();
    let rho_z: Vec<QPoly> = rho
        .iter()
        .map(|r| QPoly::from_poly(r).linear_change(&ex.t_inv))
        .collect();
    let rho_w: Vec<QPoly> = (0..n)
        .map(|k| {
            rho_z
                .iter()
                .enumerate()
                .fold(QPoly::zero(n), |acc, (i, r)| {
                    let c = &t[k * n + i];
                    let c = if c < &Rational::zero() {
                        -c.clone()
                    } else {
                        c.clone()
                    };
                    acc.add_scaled(r, &c)
                })
        })
        .collect();
    let rho_float = crate::roa::remainder::remainder_in(prob, rho);
    let mut stats = crate::roa::steps::StepStats::default();
    let Some(rc) = crate::roa::remainder::remainder_gamma_feasible(
        prob, v, &rho_float, gamma, opt, &mut stats,
    ) else {
        return failed(
            name,
            "no multipliers found at this level (SDP not solved or its check failed)",
        );
    };
    let (s2q, s2_ok) = exact_multiplier(&rc.s2_gram, n);
    let mut target = s2q
        .mul(&ex.v.add_const(&-rational(gamma)))
        .sub(&vdot.add(eps_zz));
    let half = Rational::new(1.into(), 2.into());
    for (k, r) in rho_w.iter().enumerate() {
        if r.terms().next().is_none() {
            continue;
        }
        let lam = rational(rc.lambda[k]);
        let mut mu = rational(rc.mu[k]);
        if lam <= Rational::zero() {
            return failed(name, "a lambda of the remainder bound is not positive");
        }
        if &lam * &mu < Rational::one() {
            mu = Rational::one() / &lam;
        }
        let vk = ex.v.deriv(k);
        let bound = QPoly::zero(n)
            .add_scaled(&vk.mul(&vk), &lam)
            .add_const(&mu)
            .mul(r);
        target = target.sub(&QPoly::zero(n).add_scaled(&bound, &half));
    }
    first_proved(
        GramChoice::ALL,
        failed(name, "no Gram matrix found (SDP not solved)"),
        |choice| {
            let mut prog = SosProgram::new(n);
            let margin = choice.margin(&mut prog);
            let c = prog.require_sos(name, AffPoly::from_poly(&target.to_poly()), margin);
            let (out, _, _) = prog.solve(&opt.solver);
            let y = out.solution()?;
            let g = prog.constraint_gram(c, y);
            let proof = prove_sos(&target, &g.basis, &g.q);
            Some(condition(name, g.size(), proof, s2_ok))
        },
    )
}
