//! Small dense linear algebra the models and the certifier share: eigenvalues, Lyapunov
//! equations, least squares. Matrices are row-major `Vec<f64>` of size `n x n` at the API.

use nalgebra::{DMatrix, DVector};

/// Converts a row-major slice to a nalgebra matrix.
pub fn to_dmatrix(a: &[f64], n: usize) -> DMatrix<f64> {
    assert_eq!(a.len(), n * n);
    DMatrix::from_row_slice(n, n, a)
}

/// Eigenvalues of a real `n x n` matrix as `(re, im)` pairs, sorted by real part then
/// imaginary part.
pub fn eigenvalues(a: &[f64], n: usize) -> Vec<(f64, f64)> {
    let m = to_dmatrix(a, n);
    let mut ev: Vec<(f64, f64)> = m
        .complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect();
    ev.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    ev
}

/// True when every eigenvalue has a negative real part.
pub fn is_hurwitz(a: &[f64], n: usize) -> bool {
    eigenvalues(a, n).iter().all(|(re, _)| *re < 0.0)
}

/// Solves `A' P + P A = -Q` for symmetric `P` (row-major), by the Kronecker form.
/// Returns `None` when the equation is singular (A has eigenvalues summing to zero).
pub fn lyapunov(a: &[f64], q: &[f64], n: usize) -> Option<Vec<f64>> {
    let am = to_dmatrix(a, n);
    let at = am.transpose();
    let id = DMatrix::<f64>::identity(n, n);
    // vec(A'P + PA) = (I kron A' + A' kron I) vec(P), column-major vec.
    let k = id.kronecker(&at) + at.kronecker(&id);
    let qm = to_dmatrix(q, n);
    let rhs = DVector::from_iterator(n * n, qm.iter().map(|v| -v));
    let sol = k.lu().solve(&rhs)?;
    let p = DMatrix::from_column_slice(n, n, sol.as_slice());
    let p = (&p + p.transpose()) * 0.5;
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = p[(i, j)];
        }
    }
    Some(out)
}

/// Least-squares solution of `A x ~ b` for a tall `rows x cols` row-major `A` (QR, via SVD
/// for robustness).
pub fn least_squares(a: &[f64], rows: usize, cols: usize, b: &[f64]) -> Vec<f64> {
    let am = DMatrix::from_row_slice(rows, cols, a);
    let bv = DVector::from_column_slice(b);
    let svd = am.svd(true, true);
    svd.solve(&bv, 1e-14)
        .expect("SVD with U and V computed")
        .as_slice()
        .to_vec()
}

/// An eigenvalue `(re, im)` as `-1.2345` or `-1.2345+0.5000i`, with `digits` decimals.
pub fn format_eigenvalue((re, im): (f64, f64), digits: usize) -> String {
    if im == 0.0 {
        format!("{re:.digits$}")
    } else {
        format!("{re:.digits$}{im:+.digits$}i")
    }
}

/// Symmetric eigenvalues (ascending) of a row-major symmetric matrix.
pub fn symmetric_eigenvalues(a: &[f64], n: usize) -> Vec<f64> {
    let m = to_dmatrix(a, n);
    let mut ev: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    ev
}

/// Cholesky factor check and upper-triangular `T` with `T' T = N` (so `x'Nx = |Tx|^2`).
/// Returns `None` when `N` is not positive definite.
pub fn sqrt_factor(n_mat: &[f64], n: usize) -> Option<Vec<f64>> {
    let m = to_dmatrix(n_mat, n);
    let ch = m.cholesky()?;
    let l = ch.l(); // N = L L'
    let t = l.transpose(); // T = L', T'T = L L' = N
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = t[(i, j)];
        }
    }
    Some(out)
}

/// Inverse of a row-major square matrix, `None` when singular.
pub fn inverse(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let m = to_dmatrix(a, n).try_inverse()?;
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = m[(i, j)];
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lyapunov_solves() {
        let a = [-1.0, 2.0, -3.0, -4.0];
        let p = lyapunov(&a, &[1.0, 0.0, 0.0, 1.0], 2).unwrap();
        // Residual of A'P + PA + I.
        let am = to_dmatrix(&a, 2);
        let pm = to_dmatrix(&p, 2);
        let r = am.transpose() * &pm + &pm * am + DMatrix::identity(2, 2);
        assert!(r.norm() < 1e-12);
    }

    #[test]
    fn eigen_and_factor() {
        let ev = eigenvalues(&[0.0, 1.0, -4.0, 0.0], 2);
        assert!((ev[0].1 + 2.0).abs() < 1e-12 && (ev[1].1 - 2.0).abs() < 1e-12);
        let t = sqrt_factor(&[4.0, 2.0, 2.0, 3.0], 2).unwrap();
        let x = [0.3, -0.7];
        let tx = [t[0] * x[0] + t[1] * x[1], t[2] * x[0] + t[3] * x[1]];
        let xnx = 4.0 * 0.09 + 2.0 * 2.0 * 0.3 * -0.7 + 3.0 * 0.49;
        assert!((tx[0] * tx[0] + tx[1] * tx[1] - xnx).abs() < 1e-12);
    }

    #[test]
    fn least_squares_fits_line() {
        let a = [1.0, 0.0, 1.0, 1.0, 1.0, 2.0];
        let x = least_squares(&a, 3, 2, &[1.0, 3.0, 5.0]);
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12);
    }
}
