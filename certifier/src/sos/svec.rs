//! The PSD vectorisation Clarabel's `PSDTriangleConeT` expects — kept in this one place.
//!
//! A symmetric `k x k` matrix `Q` is stored as the upper triangle **column by column**,
//! `(0,0), (0,1), (1,1), (0,2), (1,2), (2,2), ...`, with every off-diagonal entry multiplied
//! by `sqrt(2)` so that the vector inner product equals the trace inner product.
//! Our decision variables are the *unscaled* entries `Q_ij` (`i <= j`) in the same order;
//! [`scale`] gives the factor that maps a variable to its svec slot.

/// Number of entries of the upper triangle of a `k x k` matrix.
pub const fn triangle_len(k: usize) -> usize {
    k * (k + 1) / 2
}

/// Position of entry `(i, j)` (either order) in the column-wise upper triangle.
pub fn index(i: usize, j: usize) -> usize {
    let (r, c) = if i <= j { (i, j) } else { (j, i) };
    c * (c + 1) / 2 + r
}

/// Factor between the unscaled entry `Q_ij` and its svec component: 1 on the diagonal,
/// `sqrt(2)` off it.
pub fn scale(i: usize, j: usize) -> f64 {
    if i == j {
        1.0
    } else {
        std::f64::consts::SQRT_2
    }
}

/// Expands unscaled upper-triangle entries (column-wise) to a full row-major `k x k` matrix.
pub fn to_dense(tri: &[f64], k: usize) -> Vec<f64> {
    let mut m = vec![0.0; k * k];
    for j in 0..k {
        for i in 0..=j {
            let v = tri[index(i, j)];
            m[i * k + j] = v;
            m[j * k + i] = v;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_wise_upper_triangle() {
        assert_eq!(index(0, 0), 0);
        assert_eq!(index(0, 1), 1);
        assert_eq!(index(1, 1), 2);
        assert_eq!(index(0, 2), 3);
        assert_eq!(index(2, 1), 4);
        assert_eq!(triangle_len(3), 6);
        let d = to_dense(&[1.0, 2.0, 3.0], 2);
        assert_eq!(d, vec![1.0, 2.0, 2.0, 3.0]);
    }
}
