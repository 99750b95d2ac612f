//! SVG figures like the seeds': a 2-D slice through the trim point of the certified
//! ellipsoid `{x'Nx <= beta}` and the level curve `{V = gamma}`, the validity box, and for
//! 2-state models a phase portrait of converging and diverging trajectories (000 Fig 8).
//! Angles and rates are drawn in degrees and deg/s.

use crate::error::Error;
use crate::roa::Problem;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use roaguard_models::sim::{simulate, PolyField, SimOptions};
use roaguard_models::{Poly, PolyModel};
use std::path::Path;

/// Factor from the model unit to the displayed unit, and the displayed unit's name.
pub fn display_unit(unit: &str) -> (f64, String) {
    match unit {
        "rad" => (180.0 / std::f64::consts::PI, "deg".into()),
        "rad/s" => (180.0 / std::f64::consts::PI, "deg/s".into()),
        u => (1.0, u.into()),
    }
}

/// The pair of states a slice is drawn in: alpha-q for the GTM (000 Fig 9), alpha-beta
/// for the F/A-18 (003 Fig 8), else the first two states.
pub fn default_plane(model: &PolyModel) -> (usize, usize) {
    let idx = |n: &str| model.states.iter().position(|s| s.name == n);
    match (idx("alpha"), idx("q"), idx("beta")) {
        (Some(a), _, Some(b)) => (b, a),
        (Some(a), Some(q), None) => (a, q),
        _ => (0, 1.min(model.dim() - 1)),
    }
}

/// What to draw.
pub struct SliceInput<'a> {
    /// The model.
    pub model: &'a PolyModel,
    /// The scaled problem (for `z = T x`).
    pub problem: &'a Problem,
    /// V in `z`, with its level.
    pub v: Option<(&'a Poly, f64)>,
    /// Certified beta.
    pub beta: f64,
    /// A Monte Carlo (or paper) upper bound to draw as a dashed ellipse.
    pub beta_upper: Option<f64>,
    /// A divergent initial condition (deviation from trim, model units), drawn projected
    /// onto the plane.
    pub divergent: Option<Vec<f64>>,
    /// States on the horizontal and vertical axes.
    pub plane: (usize, usize),
    /// Title.
    pub title: String,
    /// Shape functions of the union method with their certified levels, drawn as thin
    /// ellipses (their slice through the centre, in the plane).
    pub union_shapes: Vec<(crate::roa::union::ShapeFunction, f64)>,
}

fn ray_point(n: usize, plane: (usize, usize), theta: f64, r: f64) -> Vec<f64> {
    let mut x = vec![0.0; n];
    x[plane.0] = r * theta.cos();
    x[plane.1] = r * theta.sin();
    x
}

fn ellipse_radius(shape: &[f64], n: usize, u: &[f64], level: f64) -> f64 {
    let mut q = 0.0;
    for i in 0..n {
        for j in 0..n {
            q += u[i] * shape[i * n + j] * u[j];
        }
    }
    (level / q).sqrt()
}

fn apply(t: &[f64], x: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| (0..n).map(|j| t[i * n + j] * x[j]).sum())
        .collect()
}

/// First radius along the ray where `V(T x) >= gamma`, searched up to `r_max`.
fn level_radius(
    prob: &Problem,
    v: &Poly,
    gamma: f64,
    plane: (usize, usize),
    theta: f64,
    r_max: f64,
) -> Option<f64> {
    let n = prob.n;
    let f = |r: f64| v.eval(&apply(&prob.t, &ray_point(n, plane, theta, r))) - gamma;
    let steps = 400;
    let mut prev = 0.0;
    for k in 1..=steps {
        let r = r_max * k as f64 / steps as f64;
        if f(r) >= 0.0 {
            let (mut a, mut b) = (prev, r);
            for _ in 0..50 {
                let m = 0.5 * (a + b);
                if f(m) >= 0.0 {
                    b = m;
                } else {
                    a = m;
                }
            }
            return Some(0.5 * (a + b));
        }
        prev = r;
    }
    None
}

/// A drawn trajectory: whether it returns to trim (`None`: undecided) and its points in
/// display units.
type Trajectory = (Option<bool>, Vec<(f64, f64)>);

/// `a` and `b` printed with 4 decimals, or as many more (up to 12) as it takes for them to
/// read differently when they differ.
fn distinct(a: f64, b: Option<f64>) -> (String, String) {
    let b = b.unwrap_or(a);
    for d in 4..=12 {
        let (x, y) = (format!("{a:.d$}"), format!("{b:.d$}"));
        if x != y || a == b {
            return (x, y);
        }
    }
    (format!("{a:e}"), format!("{b:e}"))
}

/// Draws the slice figure to an SVG file.
pub fn plot_slice(path: &Path, inp: &SliceInput) -> Result<(), Error> {
    let m = inp.model;
    let n = m.dim();
    let (i, j) = inp.plane;
    let (sx, ux) = display_unit(&m.states[i].unit);
    let (sy, uy) = display_unit(&m.states[j].unit);
    let shape = &inp.problem.shape;
    let to_disp = |x: &[f64]| (x[i] * sx, x[j] * sy);
    let ring = |level: f64| -> Vec<(f64, f64)> {
        (0..=360)
            .map(|k| {
                let th = k as f64 * std::f64::consts::PI / 180.0;
                let u = ray_point(n, (i, j), th, 1.0);
                let r = ellipse_radius(shape, n, &u, level);
                to_disp(&ray_point(n, (i, j), th, r))
            })
            .collect()
    };
    let inner = ring(inp.beta);
    let outer = inp.beta_upper.map(ring);
    let r_big = inner
        .iter()
        .map(|(a, b)| (a / sx).hypot(b / sy))
        .fold(0.0, f64::max)
        .max(1e-9)
        * 4.0;
    let level: Option<Vec<(f64, f64)>> = inp.v.map(|(v, g)| {
        (0..=360)
            .filter_map(|k| {
                let th = k as f64 * std::f64::consts::PI / 180.0;
                level_radius(inp.problem, v, g, (i, j), th, r_big)
                    .map(|r| to_disp(&ray_point(n, (i, j), th, r)))
            })
            .collect()
    });
    // Phase portrait for 2-state models.
    // Each trajectory is drawn for 8 s, and coloured by whether it returns to trim as
    // `roaguard bound` decides it (longer runs): green returns, red does not, grey
    // undecided.
    let mut trajectories: Vec<Trajectory> = Vec::new();
    if n == 2 {
        let field = PolyField::new(&m.f);
        let mut opt = SimOptions::new(2);
        opt.t_end = 8.0;
        opt.record = true;
        let start_level = 2.0 * inp.beta_upper.unwrap_or(inp.beta).max(inp.beta);
        let r_far = ellipse_radius(shape, 2, &ray_point(2, (i, j), 0.0, 1.0), start_level).max(
            ellipse_radius(
                shape,
                2,
                &ray_point(2, (i, j), std::f64::consts::FRAC_PI_2, 1.0),
                start_level,
            ),
        );
        opt.escape_radius = vec![r_far * 4.0; 2];
        for k in 0..24 {
            let th = k as f64 * std::f64::consts::PI / 12.0;
            let u = ray_point(2, (i, j), th, 1.0);
            let x0 = ray_point(2, (i, j), th, ellipse_radius(shape, 2, &u, start_level));
            let res = simulate(&field, &x0, &opt);
            let fate = crate::bound::returns_to_trim(m, shape, &x0, 30.0).map_err(String::from)?;
            trajectories.push((
                fate,
                res.trajectory.iter().map(|(_, x)| to_disp(x)).collect(),
            ));
        }
    }
    let marks: Vec<(f64, f64)> = inp.divergent.iter().map(|d| to_disp(d)).collect();
    // Union shapes: {(x - c)'N(x - c) = beta} around c in the plane.
    let shape_rings: Vec<Vec<(f64, f64)>> = inp
        .union_shapes
        .iter()
        .filter(|(_, b)| *b > 0.0)
        .map(|(sf, b)| {
            (0..=120)
                .map(|k| {
                    let th = k as f64 * std::f64::consts::PI / 60.0;
                    let u = ray_point(n, (i, j), th, 1.0);
                    let r = ellipse_radius(&sf.n, n, &u, *b);
                    let mut x = ray_point(n, (i, j), th, r);
                    for (xk, ck) in x.iter_mut().zip(&sf.center) {
                        *xk += ck;
                    }
                    to_disp(&x)
                })
                .collect()
        })
        .collect();
    let all: Vec<(f64, f64)> = inner
        .iter()
        .chain(outer.iter().flatten())
        .chain(level.iter().flatten())
        .chain(marks.iter())
        .copied()
        .collect();
    let xmax = all.iter().map(|p| p.0.abs()).fold(0.0, f64::max) * 1.3;
    let ymax = all.iter().map(|p| p.1.abs()).fold(0.0, f64::max) * 1.3;
    // Equal aspect: one display unit is as long on both axes (the plot area is 710 x 610
    // pixels after margins and labels), so ellipses keep their shape.
    let (plot_w, plot_h) = (820.0 - 40.0 - 70.0, 700.0 - 40.0 - 50.0 - 30.0);
    let per_px = (2.0 * xmax / plot_w).max(2.0 * ymax / plot_h).max(1e-300);
    let (xmax, ymax) = (per_px * plot_w / 2.0, per_px * plot_h / 2.0);
    let root = SVGBackend::new(path, (820, 700)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| format!("{}: cannot draw: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&inp.title, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(-xmax..xmax, -ymax..ymax)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(format!("{} - trim ({ux})", m.states[i].name))
        .y_desc(format!("{} - trim ({uy})", m.states[j].name))
        .draw()
        .map_err(|e| err(&e))?;
    let clip = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
        pts.iter()
            .map(|(a, b)| (a.clamp(-xmax, xmax), b.clamp(-ymax, ymax)))
            .collect()
    };
    for (fate, t) in &trajectories {
        let color = match fate {
            Some(true) => RGBColor(120, 190, 120),
            Some(false) => RGBColor(230, 120, 120),
            None => RGBColor(160, 160, 160),
        };
        chart
            .draw_series(LineSeries::new(clip(t), color.stroke_width(1)))
            .map_err(|e| err(&e))?;
    }
    if let Some(b) = &m.validity {
        let (lo_x, hi_x) = (
            (b[i].lo - m.states[i].trim) * sx,
            (b[i].hi - m.states[i].trim) * sx,
        );
        let (lo_y, hi_y) = (
            (b[j].lo - m.states[j].trim) * sy,
            (b[j].hi - m.states[j].trim) * sy,
        );
        let rect = vec![
            (lo_x, lo_y),
            (hi_x, lo_y),
            (hi_x, hi_y),
            (lo_x, hi_y),
            (lo_x, lo_y),
        ];
        chart
            .draw_series(LineSeries::new(clip(&rect), BLACK.mix(0.4).stroke_width(1)))
            .map_err(|e| err(&e))?
            .label("validity box")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.4)));
    }
    for (k, r) in shape_rings.iter().enumerate() {
        let orange = RGBColor(230, 140, 20);
        let s = chart
            .draw_series(LineSeries::new(clip(r), orange.stroke_width(1)))
            .map_err(|e| err(&e))?;
        if k == 0 {
            s.label("union shape functions (certified levels)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], orange));
        }
    }
    if let Some(l) = &level {
        chart
            .draw_series(LineSeries::new(clip(l), BLUE.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label("V = gamma (certified invariant set)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    }
    chart
        .draw_series(LineSeries::new(inner.clone(), BLACK.stroke_width(3)))
        .map_err(|e| err(&e))?
        .label(format!(
            "x'Nx = {} (certified)",
            distinct(inp.beta, inp.beta_upper).0
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(3)));
    if let Some(o) = &outer {
        let dashed: Vec<Vec<(f64, f64)>> = o.chunks(6).step_by(2).map(|c| c.to_vec()).collect();
        for (k, d) in dashed.iter().enumerate() {
            let s = chart
                .draw_series(LineSeries::new(d.clone(), RED.stroke_width(2)))
                .map_err(|e| err(&e))?;
            if k == 0 {
                s.label(format!(
                    "x'Nx = {} (upper bound)",
                    distinct(inp.beta, inp.beta_upper).1
                ))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
            }
        }
    }
    chart
        .draw_series(std::iter::once(Cross::new(
            (0.0, 0.0),
            6,
            BLACK.stroke_width(2),
        )))
        .map_err(|e| err(&e))?
        .label("trim")
        .legend(|(x, y)| Cross::new((x + 10, y), 4, BLACK.stroke_width(2)));
    if let Some(d) = &inp.divergent {
        let (a, b) = to_disp(d);
        let what = if n > 2 {
            "divergent initial condition (projected)"
        } else {
            "divergent initial condition"
        };
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                (a.clamp(-xmax, xmax), b.clamp(-ymax, ymax)),
                7,
                RED.filled(),
            )))
            .map_err(|e| err(&e))?
            .label(what)
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 5, RED.filled()));
    }
    finish(&mut chart, &root, SeriesLabelPosition::UpperRight, path)
}

/// Draws the legend at `pos` and writes the figure to `path`.
fn finish<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    root: &DrawingArea<DB, plotters::coord::Shift>,
    pos: SeriesLabelPosition,
    path: &Path,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    let err = |e: &dyn std::fmt::Display| format!("{}: cannot draw: {e}", path.display());
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| Error::Other(err(&e)))
}

/// One point of a convergence history: the iteration number counted over all degrees, the
/// degree, and the certified beta (model coordinates).
#[derive(Clone, Copy, Debug)]
pub struct HistoryPoint {
    /// Iteration, counted over all degrees from 1.
    pub step: usize,
    /// Lyapunov degree.
    pub degree: u32,
    /// Best certified beta so far.
    pub beta: f64,
}

/// Draws the convergence history of the certified beta against the upper bound (as 004
/// Fig 3): one line per Lyapunov degree, the Monte Carlo bound dashed, the paper's lower
/// bound dotted.
pub fn plot_history(
    path: &Path,
    title: &str,
    points: &[HistoryPoint],
    beta_upper: Option<f64>,
    beta_paper: Option<f64>,
) -> Result<(), Error> {
    let err = |e: &dyn std::fmt::Display| format!("{}: cannot draw: {e}", path.display());
    if points.is_empty() {
        return Err(Error::Other(format!(
            "{}: no iterations to draw",
            path.display()
        )));
    }
    let last = points.iter().map(|p| p.step).max().unwrap_or(1) as f64;
    let top = points
        .iter()
        .map(|p| p.beta)
        .chain(beta_upper)
        .chain(beta_paper)
        .fold(0.0, f64::max)
        * 1.1;
    let root = SVGBackend::new(path, (820, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..last + 1.0, 0.0..top)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("V-s iteration (all degrees)")
        .y_desc("certified beta (x'Nx <= beta)")
        .draw()
        .map_err(|e| err(&e))?;
    let colors = [BLUE, GREEN, MAGENTA, CYAN];
    let mut degrees: Vec<u32> = points.iter().map(|p| p.degree).collect();
    degrees.dedup();
    for (k, d) in degrees.iter().enumerate() {
        let c = colors[k % colors.len()];
        let line: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.degree == *d)
            .map(|p| (p.step as f64, p.beta))
            .collect();
        chart
            .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(format!("degree {d}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(line.iter().map(|p| Circle::new(*p, 2, c.filled())))
            .map_err(|e| err(&e))?;
    }
    let hline = |y: f64| -> Vec<Vec<(f64, f64)>> {
        let segs = 60;
        (0..segs)
            .step_by(2)
            .map(|k| {
                let a = (last + 1.0) * k as f64 / segs as f64;
                let b = (last + 1.0) * (k + 1) as f64 / segs as f64;
                vec![(a, y), (b, y)]
            })
            .collect()
    };
    for (value, color, label) in [
        (beta_upper, RED, "Monte Carlo upper bound"),
        (beta_paper, RGBColor(110, 110, 110), "paper's lower bound"),
    ] {
        let Some(y) = value else { continue };
        for (k, seg) in hline(y).into_iter().enumerate() {
            let s = chart
                .draw_series(LineSeries::new(seg, color.stroke_width(2)))
                .map_err(|e| err(&e))?;
            if k == 0 {
                s.label(format!("{label} {y:.4}")).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
        }
    }
    finish(&mut chart, &root, SeriesLabelPosition::LowerRight, path)
}

/// Draws the certified beta of a sweep against the scheduling variable (trim speed).
pub fn plot_sweep(
    path: &Path,
    title: &str,
    x_label: &str,
    points: &[(f64, f64)],
) -> Result<(), Error> {
    let err = |e: &dyn std::fmt::Display| format!("{}: cannot draw: {e}", path.display());
    if points.is_empty() {
        return Err(Error::Other(format!(
            "{}: no points to draw",
            path.display()
        )));
    }
    let (xmin, xmax) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let pad = ((xmax - xmin) * 0.05).max(0.5);
    let top = points.iter().map(|p| p.1).fold(0.0, f64::max) * 1.15;
    let root = SVGBackend::new(path, (820, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(xmin - pad..xmax + pad, 0.0..top.max(1e-9))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("certified beta (x'Nx <= beta)")
        .draw()
        .map_err(|e| err(&e))?;
    chart
        .draw_series(LineSeries::new(points.to_vec(), BLUE.stroke_width(2)))
        .map_err(|e| err(&e))?;
    chart
        .draw_series(points.iter().map(|p| Circle::new(*p, 4, BLUE.filled())))
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// The certified beta over a two-variable envelope as a heat map (SVG): one cell per grid
/// point, coloured by beta (light to dark blue, the scale in the legend), its value
/// printed in it; a point that did not certify is a grey cell with a cross.
/// `betas[i][j]` belongs to `xs[i]`, `ys[j]` (`None`: not certified).
pub fn plot_envelope(
    path: &Path,
    title: &str,
    labels: (&str, &str),
    xs: &[f64],
    ys: &[f64],
    betas: &[Vec<Option<f64>>],
) -> Result<(), Error> {
    let err = |e: &dyn std::fmt::Display| format!("{}: cannot draw: {e}", path.display());
    if xs.is_empty()
        || ys.is_empty()
        || betas.len() != xs.len()
        || betas.iter().any(|r| r.len() != ys.len())
    {
        return Err(Error::Other(format!(
            "{}: the grid and its betas disagree",
            path.display()
        )));
    }
    let edges = |v: &[f64]| -> Vec<f64> {
        let b = crate::sweep::bands(v);
        let mut e: Vec<f64> = b.iter().map(|c| c.0).collect();
        e.push(b.last().map_or(0.0, |c| c.1));
        e
    };
    let (ex, ey) = (edges(xs), edges(ys));
    let known: Vec<f64> = betas.iter().flatten().flatten().copied().collect();
    let (lo, hi) = known
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let shade = |b: f64| {
        let t = if hi > lo { (b - lo) / (hi - lo) } else { 0.5 };
        let mix = |a: f64, z: f64| (a + (z - a) * t).round() as u8;
        RGBColor(mix(222.0, 8.0), mix(235.0, 48.0), mix(247.0, 107.0))
    };
    let root = SVGBackend::new(path, (860, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (main, legend) = root.split_horizontally(740);
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 19))
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(ex[0]..ex[ex.len() - 1], ey[0]..ey[ey.len() - 1])
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .draw()
        .map_err(|e| err(&e))?;
    for (i, row) in betas.iter().enumerate() {
        for (j, beta) in row.iter().enumerate() {
            let (x0, x1, y0, y1) = (ex[i], ex[i + 1], ey[j], ey[j + 1]);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            match beta {
                Some(b) => {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x0, y0), (x1, y1)],
                            shade(*b).filled(),
                        )))
                        .map_err(|e| err(&e))?;
                    let t = if hi > lo { (b - lo) / (hi - lo) } else { 0.5 };
                    let ink = if t > 0.55 { WHITE } else { BLACK };
                    chart
                        .draw_series(std::iter::once(Text::new(
                            format!("{b:.3}"),
                            (cx, cy),
                            ("sans-serif", 14)
                                .into_font()
                                .color(&ink)
                                .pos(Pos::new(HPos::Center, VPos::Center)),
                        )))
                        .map_err(|e| err(&e))?;
                }
                None => {
                    let grey = RGBColor(200, 200, 200);
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x0, y0), (x1, y1)],
                            grey.filled(),
                        )))
                        .map_err(|e| err(&e))?;
                    let dark = RGBColor(150, 30, 30).stroke_width(2);
                    chart
                        .draw_series([
                            PathElement::new(vec![(x0, y0), (x1, y1)], dark),
                            PathElement::new(vec![(x0, y1), (x1, y0)], dark),
                        ])
                        .map_err(|e| err(&e))?;
                }
            }
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, y0), (x1, y1)],
                    WHITE.stroke_width(1),
                )))
                .map_err(|e| err(&e))?;
        }
    }
    // The colour scale, with the failed-cell key below it.
    let style = ("sans-serif", 13).into_font();
    let steps = 40;
    for k in 0..steps {
        let t = k as f64 / (steps - 1) as f64;
        let y = 460 - k * 9;
        legend
            .draw(&Rectangle::new(
                [(20, y - 9), (44, y)],
                shade(lo + t * (hi - lo)).filled(),
            ))
            .map_err(|e| err(&e))?;
    }
    let fmt = |v: f64| {
        if v.is_finite() {
            format!("{v:.3}")
        } else {
            "-".into()
        }
    };
    legend
        .draw(&Text::new(fmt(hi), (50, 95), style.clone()))
        .map_err(|e| err(&e))?;
    legend
        .draw(&Text::new(fmt(lo), (50, 452), style.clone()))
        .map_err(|e| err(&e))?;
    legend
        .draw(&Text::new("beta", (20, 80), style.clone()))
        .map_err(|e| err(&e))?;
    legend
        .draw(&Rectangle::new(
            [(20, 490), (44, 506)],
            RGBColor(200, 200, 200).filled(),
        ))
        .map_err(|e| err(&e))?;
    legend
        .draw(&Text::new("failed", (50, 494), style))
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Seconds against the number of states, one line per V degree, log-scaled seconds (SVG):
/// the picture of `roaguard bench --scaling`. `series`: (label, points (states, seconds)).
pub fn plot_scaling(
    path: &Path,
    title: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), Error> {
    let err = |e: &dyn std::fmt::Display| format!("{}: cannot draw: {e}", path.display());
    let all: Vec<(f64, f64)> = series.iter().flat_map(|s| s.1.iter().copied()).collect();
    if all.is_empty() {
        return Err(Error::Other(format!(
            "{}: no points to draw",
            path.display()
        )));
    }
    let xmax = all.iter().map(|p| p.0).fold(2.0, f64::max);
    let lo = all
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .max(1e-3);
    let hi = all.iter().map(|p| p.1).fold(0.0, f64::max).max(lo * 10.0);
    let root = SVGBackend::new(path, (820, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..xmax + 1.0, (lo / 2.0..hi * 2.0).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("states")
        .y_desc("seconds (log scale)")
        .draw()
        .map_err(|e| err(&e))?;
    let colours = [BLUE, RED, GREEN, MAGENTA];
    for (k, (label, points)) in series.iter().enumerate() {
        let c = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(points.clone(), c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(points.iter().map(|p| Circle::new(*p, 4, c.filled())))
            .map_err(|e| err(&e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn legend_numbers_differ_when_the_levels_do() {
        assert_eq!(
            super::distinct(1.76171, Some(1.76172)),
            ("1.76171".into(), "1.76172".into())
        );
        assert_eq!(super::distinct(1.7617, Some(1.9)).0, "1.7617");
        assert_eq!(
            super::distinct(2.0, None),
            ("2.0000".into(), "2.0000".into())
        );
    }
}
