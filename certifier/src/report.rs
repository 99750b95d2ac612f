//! The JSON report of a certification and its Markdown summary.

use crate::plot::display_unit;
use crate::roa::{IterationRecord, RoaResult};
use roaguard_models::{linear, PolyModel};
use roaguard_shared::ConstraintMargin;
use serde::Serialize;

/// One checked SOS constraint in the report.
#[derive(Clone, Debug, Serialize)]
pub struct MarginReport {
    /// Smallest Gram eigenvalue.
    pub min_eig: f64,
    /// Largest coefficient residual.
    pub max_residual: f64,
    /// Gram basis size.
    pub basis_size: u32,
    /// `min_eig > basis_size * max_residual`.
    pub passes: bool,
}

impl From<ConstraintMargin> for MarginReport {
    fn from(m: ConstraintMargin) -> Self {
        MarginReport {
            min_eig: m.min_eig,
            max_residual: m.max_residual,
            basis_size: m.basis_size,
            passes: m.passes(),
        }
    }
}

/// The three checked constraints.
#[derive(Clone, Debug, Serialize)]
pub struct Margins {
    /// `V - l1 in SOS`.
    pub positivity: MarginReport,
    /// `{V <= gamma} in {Vdot < 0}`.
    pub gamma_containment: MarginReport,
    /// `{p <= beta} in {V <= gamma}`.
    pub beta_containment: MarginReport,
    /// `{V <= gamma}` inside each of the model's side constraints, in order.
    pub side_constraints: Vec<MarginReport>,
}

/// Extent of the certified ellipsoid along one state axis.
#[derive(Clone, Debug, Serialize)]
pub struct AxisExtent {
    /// State name.
    pub state: String,
    /// Model unit.
    pub unit: String,
    /// Trim value (model unit).
    pub trim: f64,
    /// Half-width `sqrt(beta (N^-1)_ii)` of `{x'Nx <= beta}` along the axis (model unit).
    pub half_width: f64,
    /// The same in the display unit (deg, deg/s for angles and rates).
    pub half_width_display: f64,
    /// Display unit.
    pub display_unit: String,
}

/// The paper's numbers for this run.
#[derive(Clone, Debug, Serialize)]
pub struct PaperFigures {
    /// Published lower bound for this shape/degree.
    pub beta_lower: Option<f64>,
    /// Published Monte Carlo upper bound.
    pub beta_mc: Option<f64>,
    /// Published beta_LIN.
    pub beta_lin: Option<f64>,
}

/// The JSON report of `roaguard certify`.
#[derive(Clone, Debug, Serialize)]
pub struct CertifyReport {
    /// The roaguard version that wrote it.
    pub roaguard_version: String,
    /// The command line that made it (empty when made through the library).
    pub command_line: Vec<String>,
    /// The options it ran with, so that the run can be repeated from the report.
    pub options: Option<crate::roa::RoaOptions>,
    /// Model name.
    pub model: String,
    /// Model fingerprint (hex).
    pub model_fingerprint: String,
    /// Degree of the certified V.
    pub degree: u32,
    /// Degrees run, in order.
    pub degrees_run: Vec<u32>,
    /// Shape name (or `custom`).
    pub shape_name: String,
    /// `N` as rows.
    pub shape: Vec<Vec<f64>>,
    /// What beta means.
    pub beta_meaning: String,
    /// Certified level of `p(x) = x'Nx` (0 when nothing was certified).
    pub beta: f64,
    /// Certified level of V.
    pub gamma: f64,
    /// beta from the linearisation's Lyapunov function.
    pub beta_lin: Option<f64>,
    /// V-s iterations run (all degrees).
    pub iterations: usize,
    /// Wall time (s).
    pub wall_s: f64,
    /// True when every SOS constraint of the certificate passed the post-solve check.
    pub verified: bool,
    /// Checked margins.
    pub margins: Option<Margins>,
    /// Iteration history.
    pub history: Vec<IterationRecord>,
    /// Why each degree stopped.
    pub stops: Vec<crate::roa::DegreeStop>,
    /// SDPs solved.
    pub sdp_solves: usize,
    /// Wall time inside the SDP solver, summed over the solves (s; solves on two threads
    /// at once both count).
    pub sdp_solver_s: f64,
    /// Level probes solved speculatively on a second thread (their SDPs are in
    /// `sdp_solves`).
    pub sdp_speculative: usize,
    /// Solver panics contained (each counted as a failed step).
    pub solver_panics: usize,
    /// Largest Gram block of any SDP solved (the size that dominates the cost).
    pub sdp_max_gram: usize,
    /// Most equality rows of any SDP solved.
    #[serde(default)]
    pub sdp_max_rows: usize,
    /// The paper's figures.
    pub paper: PaperFigures,
    /// Extents of the certified ellipsoid.
    pub envelope: Vec<AxisExtent>,
    /// Number of terms of V.
    pub v_terms: usize,
    /// Certificate file written, if any.
    pub certificate: Option<String>,
    /// Certificate size (bytes).
    pub certificate_bytes: Option<usize>,
    /// Our Monte Carlo upper bound, when `--bound-sims` asked for one.
    pub monte_carlo: Option<crate::bound::MonteCarloBound>,
    /// The exact verification of the written certificate, when `--verify` asked for it.
    pub exact_verification: Option<crate::verify::VerifyReport>,
    /// Whether the certified set `{V <= gamma}` lies inside the model's validity box
    /// (decided in exact arithmetic for the written certificate; `None` without a box or a
    /// certificate).
    pub inside_box: Option<crate::containment::BoxContainment>,
    /// The union method's rounds after the first, when `--union` asked for them (seed 002).
    pub union_rounds: Option<Vec<crate::roa::union::RoundRecord>>,
    /// For a model with uncertain parameters: the box, and the region's checks at fixed
    /// parameter values.
    pub robust: Option<RobustSection>,
    /// For a non-polynomial model: its equilibrium, expansion and linear-error budget.
    pub exact: Option<ExactSection>,
}

/// One degree of an exact-equations run.
#[derive(Clone, Debug, Serialize)]
pub struct ExactDegree {
    /// Lyapunov degree.
    pub degree: u32,
    /// beta for the Taylor polynomial.
    pub beta_taylor: f64,
    /// beta for the exact equations, when certified.
    pub beta_exact: Option<f64>,
}

/// The non-polynomial part of a report: beta holds for the model's own equations inside
/// its validity box (see [`crate::nonpoly`]).
#[derive(Clone, Debug, Serialize)]
pub struct ExactSection {
    /// What beta means.
    pub meaning: String,
    /// The equilibrium (physical units): the certificate's trim.
    pub equilibrium: Vec<f64>,
    /// How far the exact equilibrium can be from it, per state (Krawczyk enclosure).
    pub equilibrium_radius: Vec<f64>,
    /// Degree of the Taylor polynomial.
    pub taylor_degree: u32,
    /// Sub-boxes the remainder's derivative bounds were taken over.
    pub sub_boxes: usize,
    /// Per state: the largest remainder bound `rho_i` at the corners of the box, in the
    /// state's derivative units.
    pub remainder_at_corners: Vec<f64>,
    /// The box the certificate is limited to (physical units): the remainder was bounded on
    /// it and `{V <= gamma}` lies in it (absent when nothing was certified).
    pub region_box: Option<Vec<roaguard_models::model::Interval>>,
    /// The linear-error budget of the certified V (absent when nothing was certified).
    pub linear_budget: Option<crate::nonpoly::LinearBudget>,
    /// beta certified for the Taylor polynomial alone (no remainder), the best degree.
    pub beta_taylor: Option<f64>,
    /// Per degree: the Taylor polynomial's beta and the exact equations' (each degree's V
    /// searched again against the remainder; the best is the report's beta).
    pub per_degree: Vec<ExactDegree>,
    /// Our Monte Carlo upper bound on the exact equations, when asked for.
    pub beta_mc_exact: Option<f64>,
    /// Time of the expansion (s).
    pub expand_s: f64,
}

/// The robust part of a report (seed 001): one V certified for every parameter value in the
/// box, with fixed-parameter runs beside it.
#[derive(Clone, Debug, Serialize)]
pub struct RobustSection {
    /// The uncertain parameters and their intervals.
    pub parameters: Vec<roaguard_models::parametric::UncertainParam>,
    /// What the robust beta means.
    pub meaning: String,
    /// Radius of the certified ball, `sqrt(beta)`, when the shape is the model's `sphere`
    /// (001's spherical domain).
    pub sphere_radius: Option<f64>,
    /// Fixed-parameter results on a grid of the box.
    pub points: Vec<ParameterPoint>,
}

/// Results at one fixed parameter value.
#[derive(Clone, Debug, Serialize)]
pub struct ParameterPoint {
    /// Parameter values (physical units).
    pub theta: Vec<f64>,
    /// Trim at these values (physical units, model state order).
    pub trim: Vec<f64>,
    /// beta certified for this parameter value alone (same shape and degrees).
    pub beta_fixed: Option<f64>,
    /// Our Monte Carlo upper bound at this parameter value, when asked for (the robust beta
    /// must not exceed it).
    pub beta_mc: Option<f64>,
}

/// Looks up the paper's figures for `model` with shape `shape` at `degree`.
pub fn paper_figures(model: &PolyModel, shape: &str, degree: u32) -> PaperFigures {
    PaperFigures {
        beta_lower: model
            .published(&format!("beta_lower_{shape}"))
            .or_else(|| model.published(&format!("beta_lower_deg{degree}"))),
        beta_mc: model
            .published(&format!("beta_mc_{shape}"))
            .or_else(|| model.published("beta_mc")),
        beta_lin: model.published("beta_lin"),
    }
}

/// Half-widths of `{x'Nx <= beta}` along each axis.
pub fn envelope(model: &PolyModel, shape: &[f64], beta: f64) -> Vec<AxisExtent> {
    let n = model.dim();
    let inv = linear::inverse(shape, n).unwrap_or_else(|| vec![f64::NAN; n * n]);
    model
        .states
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let hw = (beta * inv[i * n + i]).sqrt();
            let (f, u) = display_unit(&s.unit);
            AxisExtent {
                state: s.name.clone(),
                unit: s.unit.clone(),
                trim: s.trim,
                half_width: hw,
                half_width_display: hw * f,
                display_unit: u,
            }
        })
        .collect()
}

/// Builds the report (without the certificate fields).
pub fn build_report(
    model: &PolyModel,
    shape_name: &str,
    shape: &[f64],
    degrees: &[u32],
    r: &RoaResult,
) -> CertifyReport {
    let n = model.dim();
    let (beta, gamma, degree, margins, v_terms) = match &r.best {
        Some(b) => (
            b.beta_model(),
            b.gamma.gamma,
            b.degree,
            Some(Margins {
                positivity: b.positivity.into(),
                gamma_containment: b.gamma.margin.into(),
                beta_containment: b.beta.margin.into(),
                side_constraints: b.gamma.side.iter().map(|c| c.margin.into()).collect(),
            }),
            b.v.len(),
        ),
        None => (0.0, 0.0, 0, None, 0),
    };
    let verified = r.best.as_ref().is_some_and(|b| b.passes_checks());
    CertifyReport {
        roaguard_version: crate::certificate::CERTIFIER_VERSION.into(),
        command_line: Vec::new(),
        options: None,
        model: model.name.clone(),
        model_fingerprint: format!("{:016x}", model.fingerprint()),
        degree,
        degrees_run: degrees.to_vec(),
        shape_name: shape_name.into(),
        shape: shape.chunks(n).map(|c| c.to_vec()).collect(),
        beta_meaning: "certified level of p(x) = x'Nx, x the deviation from trim in the model's state order and units".into(),
        beta,
        gamma,
        beta_lin: r.beta_lin,
        iterations: r.history.iter().filter(|h| h.iteration > 0).count(),
        wall_s: r.wall_s,
        verified,
        margins,
        history: r.history.clone(),
        stops: r.stops.clone(),
        sdp_solves: r.solves,
        sdp_solver_s: r.solver_s,
        sdp_speculative: r.speculative,
        solver_panics: r.panics,
        sdp_max_gram: r.history.iter().map(|h| h.max_gram).max().unwrap_or(0),
        sdp_max_rows: r.history.iter().map(|h| h.max_rows).max().unwrap_or(0),
        paper: paper_figures(model, shape_name, degree.max(*degrees.last().unwrap_or(&2))),
        envelope: envelope(model, shape, beta),
        v_terms,
        certificate: None,
        certificate_bytes: None,
        monte_carlo: None,
        exact_verification: None,
        inside_box: None,
        union_rounds: None,
        robust: None,
        exact: None,
    }
}

/// A Markdown summary of a report.
pub fn markdown(rep: &CertifyReport) -> String {
    let mut s = String::new();
    s.push_str(&format!("# roaguard certificate: {}\n\n", rep.model));
    s.push_str(&format!(
        "- shape: {}; V degree {} (degrees run {:?})\n- **certified beta = {:.5}** (gamma = {:.5}), {}\n",
        rep.shape_name,
        rep.degree,
        rep.degrees_run,
        rep.beta,
        rep.gamma,
        if rep.verified { "every SOS constraint checked after the solve" } else { "NOT VERIFIED" }
    ));
    if let Some(b) = rep.paper.beta_lower {
        s.push_str(&format!("- paper's lower bound: {b}\n"));
    }
    if let Some(b) = rep.paper.beta_mc {
        s.push_str(&format!("- paper's Monte Carlo upper bound: {b}\n"));
    }
    if let Some(mc) = &rep.monte_carlo {
        match mc.beta_mc {
            Some(b) => s.push_str(&format!(
                "- our Monte Carlo upper bound: {b:.5} ({} simulations, {:.0}/s; divergent initial condition {:?})\n",
                mc.sims,
                mc.sims_per_s,
                mc.x_div_physical.as_deref().unwrap_or(&[])
            )),
            None => s.push_str(&format!(
                "- our Monte Carlo search: no divergent run in {} simulations\n",
                mc.sims
            )),
        }
    }
    if let Some(b) = &rep.inside_box {
        s.push_str(&format!("- where it holds: {}\n", b.describe()));
    }
    if let Some(v) = &rep.exact_verification {
        s.push_str(&format!(
            "- exact verification (rational arithmetic): **{}**",
            if v.verified { "proved" } else { "NOT PROVED" }
        ));
        for c in &v.conditions {
            s.push_str(&format!(
                "; {} lambda_min >= {:.3e}{}",
                c.name,
                c.min_eig_lower,
                if c.verified { "" } else { " (failed)" }
            ));
        }
        s.push('\n');
    }
    if let Some(r) = &rep.robust {
        for p in &r.parameters {
            s.push_str(&format!(
                "- **robust**: one V certified for every {} in [{}, {}] {} (nominal {})\n",
                p.name, p.range.lo, p.range.hi, p.unit, p.nominal
            ));
        }
        if let Some(radius) = r.sphere_radius {
            s.push_str(&format!(
                "- certified sphere radius sqrt(beta) = {radius:.5}\n"
            ));
        }
        for pt in &r.points {
            s.push_str(&format!(
                "- at {:?}: beta certified for this value alone {}, Monte Carlo upper bound {}\n",
                pt.theta,
                pt.beta_fixed.map_or("-".into(), |b| format!("{b:.5}")),
                pt.beta_mc.map_or("-".into(), |b| format!("{b:.5}"))
            ));
        }
    }
    if let Some(b) = rep.beta_lin {
        s.push_str(&format!(
            "- beta_LIN (Lyapunov of the linearisation): {b:.4e}\n"
        ));
    }
    s.push_str(&format!(
        "- {} V-s iterations, {} SDPs, {:.2} s wall\n\n",
        rep.iterations, rep.sdp_solves, rep.wall_s
    ));
    if let Some(m) = &rep.margins {
        s.push_str(
            "| constraint | min eig(Q) | max residual | basis | passes |\n|---|---|---|---|---|\n",
        );
        let mut rows = vec![
            ("V - l1 SOS", &m.positivity),
            ("gamma containment", &m.gamma_containment),
            ("beta containment", &m.beta_containment),
        ];
        rows.extend(m.side_constraints.iter().map(|r| ("side constraint", r)));
        for (name, r) in rows {
            s.push_str(&format!(
                "| {name} | {:.3e} | {:.3e} | {} | {} |\n",
                r.min_eig, r.max_residual, r.basis_size, r.passes
            ));
        }
        s.push('\n');
    }
    s.push_str("Envelope (half-widths of the certified ellipsoid along each state axis, from trim):\n\n| state | trim | half-width |\n|---|---|---|\n");
    for e in &rep.envelope {
        let (f, _) = display_unit(&e.unit);
        s.push_str(&format!(
            "| {} | {:.4} {} | {:.3} {} |\n",
            e.state,
            e.trim * f,
            e.display_unit,
            e.half_width_display,
            e.display_unit
        ));
    }
    s
}
