//! The post-solve check of an SOS certificate (Löfberg 2009): for `p = z'Qz + r`, with `r`
//! the coefficient residual, `p` is SOS when `lambda_min(Q) > |z| * max|r|` and every
//! monomial of `r` is a product of two basis monomials (so that `r` can be absorbed into `Q`).

use nalgebra::{DMatrix, SymmetricEigen};
use roaguard_models::{Mono, Poly};
use roaguard_shared::ConstraintMargin;
use std::collections::BTreeMap;

/// `z' Q z` as a polynomial (row-major dense `Q`).
pub fn gram_poly(basis: &[Mono], q: &[f64], nvars: usize) -> Poly {
    let k = basis.len();
    let mut p = Poly::zero(nvars);
    for i in 0..k {
        for j in 0..k {
            p.add_term(basis[i].mul(basis[j]), q[i * k + j]);
        }
    }
    p
}

/// Smallest eigenvalue of a symmetric row-major matrix (`+inf` for an empty one).
pub fn min_eigenvalue(q: &[f64], k: usize) -> f64 {
    if k == 0 {
        return f64::INFINITY;
    }
    let m = DMatrix::from_row_slice(k, k, q);
    m.symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// Projects a symmetric matrix onto the PSD cone (negative eigenvalues set to zero).
/// Returns the projection and the smallest eigenvalue before projection.
pub fn clip_psd(q: &[f64], k: usize) -> (Vec<f64>, f64) {
    if k == 0 {
        return (Vec::new(), f64::INFINITY);
    }
    let m = DMatrix::from_row_slice(k, k, q);
    let m = (&m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(m);
    let lmin = eig
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    if lmin >= 0.0 {
        let mut out = vec![0.0; k * k];
        let full = eig.recompose();
        for i in 0..k {
            for j in 0..k {
                out[i * k + j] = full[(i, j)];
            }
        }
        return (out, lmin);
    }
    let mut vals = eig.eigenvalues.clone();
    vals.iter_mut().for_each(|v| *v = v.max(0.0));
    let clipped = &eig.eigenvectors * DMatrix::from_diagonal(&vals) * eig.eigenvectors.transpose();
    let mut out = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            out[i * k + j] = 0.5 * (clipped[(i, j)] + clipped[(j, i)]);
        }
    }
    (out, lmin)
}

/// Checks `p in SOS` through the Gram matrix `q` over `basis`.
///
/// The solver's `Q` matches `p` only to its tolerance (residuals ~1e-10). Before the check,
/// `Q` is projected onto the affine set `{Q : z'Qz = p}`: the residual of each monomial is
/// spread evenly over the Gram entries that produce it, which is the least-squares
/// (Frobenius) correction because distinct monomials use disjoint entries. The check is
/// then Löfberg's rule on the projected matrix, whose residual is only floating-point
/// rounding. The residual of a monomial that is not a product of two basis monomials counts
/// as infinite.
pub fn check_gram(p: &Poly, basis: &[Mono], q: &[f64]) -> ConstraintMargin {
    let k = basis.len();
    let Some(projected) = project_onto_coefficients(p, basis, q) else {
        return ConstraintMargin {
            min_eig: min_eigenvalue(q, k),
            max_residual: f64::INFINITY,
            basis_size: k as u32,
        };
    };
    let max_res = (p - &gram_poly(basis, &projected, p.nvars())).max_abs_coeff();
    // What floating point cannot see: the computed residual is exact only to the rounding
    // of the sums that form it, and a symmetric eigensolver's eigenvalues to about
    // k eps |Q|_F (backward stability). Both are charged against the margin, so that the
    // check does not pass a Gram matrix whose margin is rounding noise (a level of 1e12
    // with a "margin" of 1e-13, which the exact verifier then refuses).
    let eps = f64::EPSILON;
    let frobenius = projected.iter().map(|v| v * v).sum::<f64>().sqrt();
    let coeff_scale = p
        .max_abs_coeff()
        .max(projected.iter().fold(0.0, |m, v| m.max(v.abs())));
    ConstraintMargin {
        min_eig: min_eigenvalue(&projected, k) - 4.0 * k as f64 * eps * frobenius,
        max_residual: max_res + 2.0 * (k as f64 + 1.0) * eps * coeff_scale,
        basis_size: k as u32,
    }
}

/// `Q` projected onto the affine set `{Q : z'Qz = p}` (least squares in the Frobenius
/// norm): the residual of each monomial is spread evenly over the Gram entries that
/// produce it. `None` when the residual has a monomial that no pair of basis monomials
/// produces.
pub fn project_onto_coefficients(p: &Poly, basis: &[Mono], q: &[f64]) -> Option<Vec<f64>> {
    let k = basis.len();
    let residual = p - &gram_poly(basis, q, p.nvars());
    let mut entries: BTreeMap<Mono, Vec<(usize, usize)>> = BTreeMap::new();
    for i in 0..k {
        for j in 0..k {
            entries
                .entry(basis[i].mul(basis[j]))
                .or_default()
                .push((i, j));
        }
    }
    let mut projected = q.to_vec();
    for (m, c) in residual.terms() {
        let e = entries.get(&m)?;
        let share = c / e.len() as f64;
        for (i, j) in e {
            projected[i * k + j] += share;
        }
    }
    Some(projected)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_and_fails_as_expected() {
        // x^2 + 2xy + 2y^2 = [x y] [[1,1],[1,2]] [x y]'
        let basis = vec![Mono::from_exponents(&[1, 0]), Mono::from_exponents(&[0, 1])];
        let p = Poly::from_terms(
            2,
            &[(vec![2, 0], 1.0), (vec![1, 1], 2.0), (vec![0, 2], 2.0)],
        );
        let q = [1.0, 1.0, 1.0, 2.0];
        let m = check_gram(&p, &basis, &q);
        assert!(m.passes(), "{m:?}");
        assert!(m.max_residual < 1e-14);
        // A residual in a monomial the basis cannot reach fails.
        let p2 = &p + &Poly::constant(2, 1e-3);
        assert!(!check_gram(&p2, &basis, &q).passes());
        // An indefinite Gram matrix fails.
        let q3 = [1.0, 2.0, 2.0, 1.0];
        let p3 = gram_poly(&basis, &q3, 2);
        assert!(!check_gram(&p3, &basis, &q3).passes());
        // A margin below what rounding can resolve fails: eigenvalues of a matrix with
        // entries of 1e12 are known to about 1e-3, so 1e-6 is noise.
        let q4 = [1e12, 0.0, 0.0, 1e-6];
        let p4 = gram_poly(&basis, &q4, 2);
        assert!(!check_gram(&p4, &basis, &q4).passes());
        let q5 = [1e12, 0.0, 0.0, 1.0];
        assert!(check_gram(&gram_poly(&basis, &q5, 2), &basis, &q5).passes());
    }

    #[test]
    fn clipping_makes_psd() {
        let (c, lmin) = clip_psd(&[1.0, 2.0, 2.0, 1.0], 2);
        assert!(lmin < 0.0);
        assert!(min_eigenvalue(&c, 2) > -1e-12);
    }
}
