//! The problem a certification solves: a model's field and a shape in scaled coordinates.

use crate::error::Error;
use crate::sos::symmetry::{self, Flip};
use roaguard_models::{linear, ParametricModel, Poly, PolyModel};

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
    pub fn new(model: &PolyModel, shape: &[f64]) -> Result<Problem, Error> {
        let n = model.dim();
        if let Some((i, c)) = model
            .f
            .iter()
            .enumerate()
            .map(|(i, p)| (i, p.coeff(roaguard_models::Mono::ONE)))
            .find(|(_, c)| *c != 0.0)
        {
            return Err(Error::Other(format!(
                "the origin is not an exact equilibrium: the right-hand side of '{}' has the constant term {c:e}; shift the model to its trim",
                model.states[i].name
            )));
        }
        model.check_exponentially_stable()?;
        let (t, t_inv) = shape_transform(shape, n)?;
        Problem::from_parts(&model.f, &side_polys(model), 0, t, t_inv, shape, 1.0)
    }

    /// The robust problem of a parametric model: every condition must hold for all
    /// normalised parameters `u` in `[-1, 1]^m` (see [`roaguard_models::parametric`]).
    pub fn parametric(model: &ParametricModel, shape: &[f64]) -> Result<Problem, Error> {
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
    ) -> Result<Problem, Error> {
        let n = model.dim();
        if t.len() != n * n || shape.len() != n * n {
            return Err(Error::Other(format!(
                "model '{}' has {n} states, so the transform and the shape need {} entries each; they have {} and {} (is it the certificate's model?)",
                model.name,
                n * n,
                t.len(),
                shape.len()
            )));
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
    ) -> Result<Problem, Error> {
        let n = f_x.len();
        let nv = n + n_params;
        if let Some(p) = f_x.iter().find(|p| p.nvars() != nv) {
            return Err(Error::Other(format!(
                "the field has {} variables, expected {nv}",
                p.nvars()
            )));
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

    /// Generators of the sign flips of the states (never the parameters) that this problem
    /// and the polynomials `data` keep: `f_i(Fz) = +-f_i(z)` with the sign of `z_i` under
    /// the flip `F`, and every side constraint and every polynomial of `data` unchanged
    /// (see [`crate::sos::symmetry`]). The shape `z'z` and the margins `eps z'z` are always
    /// kept. Empty for a problem without sign symmetry, such as any model with a trim offset
    /// in its polynomial terms of even degree.
    pub fn sign_symmetries(&self, data: &[&Poly]) -> Vec<Flip> {
        let kept: Vec<&Poly> = self.side.iter().chain(data.iter().copied()).collect();
        symmetry::field_flips(&self.f, self.n, &kept)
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
fn shape_transform(shape: &[f64], n: usize) -> Result<(Vec<f64>, Vec<f64>), Error> {
    if shape.len() != n * n {
        return Err(Error::Other(format!(
            "the shape matrix has {} entries, expected {}",
            shape.len(),
            n * n
        )));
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
