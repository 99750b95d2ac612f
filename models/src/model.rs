//! The polynomial aircraft model type shared by every part of roaguard.
//!
//! **Coordinates.** A model's vector field `f` is written in *shifted* coordinates
//! `x = x_phys - x_trim`, in the model's own units (the units listed per state), with the trim
//! point at the origin. Shape matrices `N` are in the same shifted coordinates and units, so
//! `p(x) = x' N x`. The validity box is in *physical* units (absolute values, as the papers
//! state them).

use crate::linear;
use crate::poly::{jacobian_at, Poly};
pub use roaguard_shared::ModelKind;
use serde::{Deserialize, Serialize};

/// One state of a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateInfo {
    /// Name used in expressions and reports (`alpha`).
    pub name: String,
    /// Unit of the state (`rad`, `rad/s`, `m/s`, `ft/s`).
    pub unit: String,
    /// Trim value in physical units.
    pub trim: f64,
}

impl StateInfo {
    /// A state with its name, unit and trim (physical units).
    pub fn new(name: &str, unit: &str, trim: f64) -> StateInfo {
        StateInfo {
            name: name.into(),
            unit: unit.into(),
            trim,
        }
    }
}

/// An input held fixed (at trim, or through a feedback law written into `f`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeldInput {
    /// Input name (`delta_elev`).
    pub name: String,
    /// Unit (`rad`, `%`).
    pub unit: String,
    /// Trim value in physical units.
    pub trim: f64,
}

impl HeldInput {
    /// A held input with its name, unit and trim (physical units).
    pub fn new(name: &str, unit: &str, trim: f64) -> HeldInput {
        HeldInput {
            name: name.into(),
            unit: unit.into(),
            trim,
        }
    }
}

/// A named shape matrix `N` (row-major, shifted coordinates, model units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    /// Name (`N1`).
    pub name: String,
    /// Row-major `n x n` symmetric positive definite matrix.
    pub matrix: Vec<f64>,
}

impl Shape {
    /// `N = diag(r)^-2` from the semi-axes `r` of the unit ellipsoid.
    pub fn from_radii(name: &str, radii: &[f64]) -> Shape {
        let n = radii.len();
        let mut m = vec![0.0; n * n];
        for (i, r) in radii.iter().enumerate() {
            m[i * n + i] = 1.0 / (r * r);
        }
        Shape {
            name: name.into(),
            matrix: m,
        }
    }

    /// `p(x) = x' N x`.
    pub fn eval(&self, x: &[f64]) -> f64 {
        let n = x.len();
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                s += x[i] * self.matrix[i * n + j] * x[j];
            }
        }
        s
    }
}

/// A closed interval `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// A number a seed paper publishes for this model, kept beside the model for comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Published {
    /// What it is (`beta_lower_deg6`, `beta_mc`, `gamma`).
    pub key: String,
    /// The printed value.
    pub value: f64,
    /// Where it is printed (`000 Sec 4.1`).
    pub source: String,
}

/// A side constraint `g(x) >= 0` (shifted coordinates, model units) that every certified
/// region must lie inside, for example `V - dv >= 0` when `f` is a rational field multiplied
/// through by a denominator that is positive only there (001 Prog 3): inside the region the
/// multiplied field has the trajectories of the original, reparametrised in time.
#[derive(Clone, Debug, PartialEq)]
pub struct SideConstraint {
    /// What it says (`airspeed above 10 m/s`).
    pub name: String,
    /// `g`, required `>= 0` on the region; `g(0) > 0`.
    pub g: Poly,
}

/// A polynomial vector field `xdot = f(x)` in shifted coordinates, with its metadata.
#[derive(Clone, Debug, PartialEq)]
pub struct PolyModel {
    /// Model name (`gtm-sp-cubic`).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Where the model comes from (seed and equations).
    pub source: String,
    /// States in order.
    pub states: Vec<StateInfo>,
    /// Inputs held at trim or closed through feedback.
    pub held_inputs: Vec<HeldInput>,
    /// Right-hand sides in shifted coordinates, one per state.
    pub f: Vec<Poly>,
    /// Named shape matrices; the first is the default.
    pub shapes: Vec<Shape>,
    /// Region of validity of the polynomial approximation (physical units), if known.
    pub validity: Option<Vec<Interval>>,
    /// The seeds' published numbers for this model.
    pub published: Vec<Published>,
    /// Side constraints every certified region must satisfy (usually none).
    pub side: Vec<SideConstraint>,
    /// What `f` is: the model itself ([`ModelKind::Polynomial`]), or the Taylor polynomial
    /// of a non-polynomial model's exact equations, whose certificates hold for those
    /// equations inside the validity box ([`ModelKind::ExactEquations`]). Part of the
    /// fingerprint.
    pub kind: ModelKind,
}

impl PolyModel {
    /// Number of states.
    pub fn dim(&self) -> usize {
        self.states.len()
    }

    /// State names.
    pub fn state_names(&self) -> Vec<&str> {
        self.states.iter().map(|s| s.name.as_str()).collect()
    }

    /// Highest degree of the vector field.
    pub fn degree(&self) -> u32 {
        self.f.iter().map(|p| p.degree()).max().unwrap_or(0)
    }

    /// Linearisation `A = df/dx` at the origin (row-major).
    pub fn linearization(&self) -> Vec<f64> {
        jacobian_at(&self.f, &vec![0.0; self.dim()])
    }

    /// Eigenvalues of the linearisation, `(re, im)` pairs.
    pub fn eigenvalues(&self) -> Vec<(f64, f64)> {
        linear::eigenvalues(&self.linearization(), self.dim())
    }

    /// `max_i |f_i(0)|`: how far the origin is from an equilibrium.
    pub fn equilibrium_residual(&self) -> f64 {
        let z = vec![0.0; self.dim()];
        // NaN-aware: a non-finite residual is infinite, never hidden by `max`.
        self.f
            .iter()
            .map(|p| p.eval(&z).abs())
            .map(|r| if r.is_nan() { f64::INFINITY } else { r })
            .fold(0.0, f64::max)
    }

    /// The shape named `name`.
    pub fn shape(&self, name: &str) -> Option<&Shape> {
        self.shapes.iter().find(|s| s.name == name)
    }

    /// The default shape (the paper's for this model).
    pub fn default_shape(&self) -> &Shape {
        &self.shapes[0]
    }

    /// Trim point in physical units.
    pub fn trim(&self) -> Vec<f64> {
        self.states.iter().map(|s| s.trim).collect()
    }

    /// The published value with this key.
    pub fn published(&self, key: &str) -> Option<f64> {
        self.published
            .iter()
            .find(|p| p.key == key)
            .map(|p| p.value)
    }

    /// The digest of the vector field `f` (shifted coordinates) and of the side constraints
    /// the model declares, as `roaguard_shared::binding::FieldDigest` defines it: every term
    /// of every component, in graded-lex order, then every term of every declared side
    /// constraint ([`PolyModel::declared_sides`]). The side constraints say where the field
    /// holds, so a certificate of the same field without them is not one of this model.
    pub fn field_digest(&self) -> u64 {
        let n = self.dim();
        let mut h = roaguard_shared::binding::FieldDigest::new(n);
        let feed = |h: &mut roaguard_shared::binding::FieldDigest, p: &Poly| {
            h.component(p.len());
            for (m, c) in p.terms() {
                h.term((0..n).map(|i| m.exp(i) as u8), c);
            }
        };
        for p in &self.f {
            feed(&mut h, p);
        }
        let sides = self.declared_sides();
        h.side_constraints(sides.len());
        for g in sides {
            feed(&mut h, g);
        }
        h.finish()
    }

    /// The side constraints the model itself declares, in order: those that are not one of
    /// the validity box's own ([`PolyModel::box_side_constraints`], which `--inside-box`
    /// adds and the box in the fingerprint already fixes).
    pub fn declared_sides(&self) -> Vec<&Poly> {
        let from_box = self.box_side_constraints();
        self.side
            .iter()
            .map(|s| &s.g)
            .filter(|g| !from_box.iter().any(|b| b.g == **g))
            .collect()
    }

    /// The model fingerprint (`roaguard_shared::binding`): SHA-256 of the name, the kind, the states'
    /// names, units and trims, the validity box and [`PolyModel::field_digest`], truncated
    /// to 64 bits. A certificate loads for this fingerprint only when every one of those
    /// fields in the file is this model's.
    pub fn fingerprint(&self) -> u64 {
        let states = self
            .states
            .iter()
            .map(|s| roaguard_shared::binding::BoundState {
                name: &s.name,
                unit: &s.unit,
                trim: s.trim,
            });
        let validity: Vec<(f64, f64)> = self
            .validity
            .iter()
            .flatten()
            .map(|iv| (iv.lo, iv.hi))
            .collect();
        roaguard_shared::binding::model_fingerprint(
            &self.name,
            self.kind,
            self.field_digest(),
            states,
            validity.into_iter(),
        )
    }

    /// The validity box as side constraints `(x_i - lo_i)(hi_i - x_i) >= 0` (shifted
    /// coordinates), so that a region certified with them lies inside the box where the
    /// polynomial model holds. Empty when the model has no box.
    pub fn box_side_constraints(&self) -> Vec<SideConstraint> {
        let n = self.dim();
        let Some(b) = &self.validity else {
            return Vec::new();
        };
        self.states
            .iter()
            .zip(b)
            .enumerate()
            .map(|(i, (s, iv))| {
                let x = Poly::var(n, i);
                let lo = x.add_const(s.trim - iv.lo);
                let hi = (-&x).add_const(iv.hi - s.trim);
                SideConstraint {
                    name: format!("{} in [{}, {}] {}", s.name, iv.lo, iv.hi, s.unit),
                    g: &lo * &hi,
                }
            })
            .collect()
    }

    /// Checks internal consistency: dimensions, names that fit a certificate (unique, model
    /// name at most [`MAX_MODEL_NAME`] bytes, state names [`MAX_STATE_NAME`], units
    /// [`MAX_UNIT`]), finite numbers, a field of degree at most [`MAX_FIELD_DEGREE`] with
    /// the origin an exact equilibrium, shapes positive definite, and the box.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.dim();
        if n == 0 || n > crate::mono::MAX_VARS {
            return Err(format!(
                "a model needs 1 to {} states, found {n}",
                crate::mono::MAX_VARS
            ));
        }
        check_model_name(&self.name)?;
        for (i, s) in self.states.iter().enumerate() {
            if s.name.is_empty() || s.name.len() > MAX_STATE_NAME {
                return Err(format!(
                    "state {i}: the name '{}' must have 1 to {MAX_STATE_NAME} bytes, it has {}",
                    s.name,
                    s.name.len()
                ));
            }
            if s.unit.len() > MAX_UNIT {
                return Err(format!(
                    "state '{}': the unit '{}' must have at most {MAX_UNIT} bytes, it has {}",
                    s.name,
                    s.unit,
                    s.unit.len()
                ));
            }
            if self.states[..i].iter().any(|o| o.name == s.name) {
                return Err(format!("state '{}' is listed twice", s.name));
            }
            if !s.trim.is_finite() {
                return Err(format!(
                    "state '{}': the trim must be a finite number, got {}",
                    s.name, s.trim
                ));
            }
        }
        if self.degree() > MAX_FIELD_DEGREE {
            let (i, _) = self
                .f
                .iter()
                .enumerate()
                .max_by_key(|(_, p)| p.degree())
                .unwrap_or((0, &self.f[0]));
            return Err(format!(
                "the right-hand side of '{}' has degree {}; roaguard certifies fields of degree at most {MAX_FIELD_DEGREE} (the SOS programs grow with the degree: fit a lower-degree polynomial)",
                self.states[i].name,
                self.f[i].degree()
            ));
        }
        if self.f.len() != n {
            return Err(format!("{} right-hand sides for {n} states", self.f.len()));
        }
        for (i, p) in self.f.iter().enumerate() {
            if p.nvars() != n {
                return Err(format!(
                    "right-hand side of '{}' has {} variables",
                    self.states[i].name,
                    p.nvars()
                ));
            }
            if p.terms().any(|(_, c)| !c.is_finite()) {
                return Err(format!(
                    "right-hand side of '{}' has a non-finite coefficient",
                    self.states[i].name
                ));
            }
            let c0 = p.coeff(crate::mono::Mono::ONE);
            if c0 != 0.0 {
                return Err(format!(
                    "the trim is not an equilibrium: the right-hand side of '{}' is {c0:e} at the trim (dynamics are in shifted coordinates, so they may have no constant term)",
                    self.states[i].name
                ));
            }
        }
        for c in &self.side {
            if c.g.nvars() != n || !c.g.terms().all(|(_, v)| v.is_finite()) {
                return Err(format!(
                    "side constraint '{}' must be a finite polynomial in the {n} states",
                    c.name
                ));
            }
            let g0 = c.g.coeff(crate::mono::Mono::ONE);
            if g0 <= 0.0 {
                return Err(format!(
                    "side constraint '{}' is {g0} at the trim; it must hold strictly there",
                    c.name
                ));
            }
        }
        if self.shapes.is_empty() {
            return Err("a model needs at least one shape matrix".into());
        }
        for (i, s) in self.shapes.iter().enumerate() {
            if self.shapes[..i].iter().any(|o| o.name == s.name) {
                return Err(format!(
                    "shape '{}' is listed twice (shape names must differ)",
                    s.name
                ));
            }
            if s.matrix.len() != n * n {
                return Err(format!("shape '{}' must be {n}x{n}", s.name));
            }
            if s.matrix.iter().any(|v| !v.is_finite()) {
                return Err(format!("shape '{}' has a non-finite entry", s.name));
            }
            // Symmetry and positive definiteness are checked where a shape is used
            // (`roaguard_certifier::shape`), so that a model file with one bad shape can
            // still be run with another.
        }
        if let Some(v) = &self.validity {
            if v.len() != n {
                return Err(format!(
                    "validity box has {} intervals for {n} states",
                    v.len()
                ));
            }
            for (i, iv) in v.iter().enumerate() {
                if !(iv.lo.is_finite() && iv.hi.is_finite()) {
                    return Err(format!(
                        "validity interval of '{}' is [{}, {}]; both ends must be finite (leave 'valid' out for no box)",
                        self.states[i].name, iv.lo, iv.hi
                    ));
                }
                let ordered = iv.lo.partial_cmp(&iv.hi) == Some(std::cmp::Ordering::Less);
                if !ordered || !(iv.lo..=iv.hi).contains(&self.states[i].trim) {
                    return Err(format!(
                        "validity interval of '{}' is [{}, {}], which must be ordered and contain the trim {}",
                        self.states[i].name, iv.lo, iv.hi, self.states[i].trim
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Longest model name a certificate holds (bytes).
pub const MAX_MODEL_NAME: usize = 32;

/// `Ok` for a model name a certificate may carry: 1 to [`MAX_MODEL_NAME`] bytes of ASCII
/// letters, digits and `- _ . @ [ ] = , +`, not starting with `.`. A name is never a path
/// (no `/` or `\\`), because tools that read a certificate look its model up by name.
pub fn check_model_name(name: &str) -> Result<(), String> {
    if name.is_empty() || name.len() > MAX_MODEL_NAME {
        return Err(format!(
            "the model name '{name}' must have 1 to {MAX_MODEL_NAME} bytes (it is written into certificates), it has {}",
            name.len()
        ));
    }
    let allowed = |c: char| c.is_ascii_alphanumeric() || "-_.@[]=,+".contains(c);
    if let Some(c) = name.chars().find(|c| !allowed(*c)) {
        return Err(format!(
            "the model name '{name}' has the character {c:?}; a model name has ASCII letters, digits and - _ . @ [ ] = , + only (it is a name, not a path)"
        ));
    }
    if name.starts_with('.') {
        return Err(format!(
            "the model name '{name}' starts with '.'; a model name is a name, not a path"
        ));
    }
    Ok(())
}
/// Longest state name a certificate holds (bytes).
pub const MAX_STATE_NAME: usize = 16;
/// Longest unit a certificate holds (bytes).
pub const MAX_UNIT: usize = 8;
/// Highest degree of a vector field roaguard certifies: the gamma containment's Gram
/// blocks grow with `deg V - 1 + deg f`.
pub const MAX_FIELD_DEGREE: u32 = 15;

impl PolyModel {
    /// `Ok` when the trim is exponentially stable (every eigenvalue of the linearisation
    /// has a negative real part), which a region-of-attraction certificate needs (its
    /// `Vdot <= -eps |z|^2` holds near the trim only then); otherwise the eigenvalues that
    /// are not, in the message.
    pub fn check_exponentially_stable(&self) -> Result<(), String> {
        let ev = self.eigenvalues();
        let scale = ev.iter().map(|(re, im)| re.hypot(*im)).fold(0.0, f64::max);
        let show = |ev: &[(f64, f64)]| -> String {
            ev.iter()
                .map(|e| linear::format_eigenvalue(*e, 6))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let bad: Vec<(f64, f64)> = ev
            .iter()
            .copied()
            .filter(|(re, _)| *re >= -1e-9 * scale.max(1e-300) || !re.is_finite())
            .collect();
        if bad.is_empty() {
            return Ok(());
        }
        Err(format!(
            "the trim of model '{}' is not exponentially stable, so it has no certifiable region of attraction: the linearisation has eigenvalues with real part >= 0: {} (all eigenvalues: {})",
            self.name,
            show(&bad),
            show(&ev)
        ))
    }
}

/// Removes the constant terms left by a numerical trim from a field shifted to trim, so that
/// the origin is an *exact* equilibrium of the model as defined (SOS conditions need
/// `f(0) = 0` exactly). A constant of `1e-9` or more (or one that is not finite) is kept:
/// the shift point was not a trim, and [`PolyModel::equilibrium_residual`] then says so.
pub fn drop_trim_residual(f: Vec<Poly>) -> Vec<Poly> {
    f.into_iter()
        .map(|p| {
            let c = p.coeff(crate::mono::Mono::ONE);
            if c.abs() < 1e-9 {
                p.filter(|m, _| m != crate::mono::Mono::ONE)
            } else {
                p
            }
        })
        .collect()
}

/// Level-flight trim of a 4-state longitudinal model over the six variables
/// `[speed, alpha, q, theta, input_1, input_2]`: `speed` fixed, `q = 0`, `theta = alpha`, and
/// `(alpha, input_1, input_2)` solving `f1 = f2 = f3 = 0` by Newton from `guess`. Returns the
/// full 6-vector and the residual (max-abs).
pub fn level_flight_trim(f: &[Poly], speed: f64, guess: [f64; 3]) -> (Vec<f64>, f64) {
    climb_trim(f, speed, 0.0, guess)
}

/// As [`level_flight_trim`], on a straight flight path at angle `fpa` (rad, positive
/// climbing): `theta = alpha + fpa`.
pub fn climb_trim(f: &[Poly], speed: f64, fpa: f64, guess: [f64; 3]) -> (Vec<f64>, f64) {
    let point = |u: &[f64]| vec![speed, u[0], 0.0, u[0] + fpa, u[1], u[2]];
    let g = |u: &[f64]| {
        let x = point(u);
        vec![f[0].eval(&x), f[1].eval(&x), f[2].eval(&x)]
    };
    let (u, res) = newton(g, &guess, 1e-13, 60);
    (point(&u), res)
}

/// Solves `g(u) = 0` by Newton's method with a finite-difference Jacobian, from `u0`.
/// Returns the root and the final residual norm (max-abs).
pub fn newton(
    g: impl Fn(&[f64]) -> Vec<f64>,
    u0: &[f64],
    tol: f64,
    max_iter: usize,
) -> (Vec<f64>, f64) {
    let n = u0.len();
    let mut u = u0.to_vec();
    let mut r = g(&u);
    for _ in 0..max_iter {
        let norm = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if norm < tol {
            break;
        }
        let mut jac = vec![0.0; n * n];
        for j in 0..n {
            let h = 1e-7 * u[j].abs().max(1e-3);
            let mut up = u.clone();
            up[j] += h;
            let mut um = u.clone();
            um[j] -= h;
            let (rp, rm) = (g(&up), g(&um));
            for i in 0..n {
                jac[i * n + j] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let Some(inv) = linear::inverse(&jac, n) else {
            break;
        };
        for i in 0..n {
            let step: f64 = (0..n).map(|j| inv[i * n + j] * r[j]).sum();
            u[i] -= step;
        }
        r = g(&u);
    }
    let norm = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    (u, norm)
}
