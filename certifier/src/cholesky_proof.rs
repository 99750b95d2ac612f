//! A rigorous positive-definiteness test in floating point: a Cholesky factorization with
//! an a-priori bound on its rounding error (the idea of Rump's `isspd`, BIT 46 (2006)
//! 433-452), so that the verifier's matrix proofs cost `k^3 / 3` floating-point operations
//! instead of a fraction-free elimination on integers of thousands of bits.
//!
//! The argument, for a symmetric matrix `A` whose entries are the given `f64` values
//! (exactly), and a level `c >= 0`:
//!
//! 1. `B = fl(A - s I)` (only the diagonal is rounded: `B_ii = (a_ii - s)(1 + t_i)`,
//!    `|t_i| <= u = 2^-53`), for a shift `s > c`.
//! 2. If the Cholesky factorization of `B` runs to completion in IEEE double arithmetic
//!    (round to nearest, no fused operations, no underflow), its computed factor satisfies
//!    `R'R = B + dB` with `|dB| <= g |R'||R|` elementwise, `g = (k+1)u / (1 - (k+1)u)`
//!    (Demmel 1989; Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed.,
//!    Theorem 10.3; any summation order).
//! 3. `B + dB = R'R` is positive semidefinite, so `lambda_min(B) >= -|dB|_2`, and
//!    `|dB|_2 <= g || |R'||R| ||_2 <= g |R|_F^2 <= g tr(B) / (1 - g)` (the trace of
//!    `R'R` is `tr(B) + tr(dB) <= tr(B) + g |R|_F^2`).
//! 4. `A - s I = B - D` with `D = diag(B_ii - (a_ii - s))`, `|D_ii| <= u (a_ii - s)`, hence
//!    `lambda_min(A) >= s - g tr(B) / (1 - g) - u max_i (a_ii - s)`, and `tr(B) <=
//!    (1 + u) sum_i (a_ii - s)`.
//!
//! Step 4's inequality `lambda_min(A) > c` is then checked in exact rational arithmetic
//! from the exact entries. Underflow is excluded rather than bounded: every non-zero entry
//! of the computed factor must be at least `2^-480` in magnitude (so every product of two
//! of them is a normal number) and every value finite; otherwise the test is undecided and
//! the caller proves the matrix exactly. The test never answers "proved" for a matrix that
//! is not: it can only be undecided for one that is (near the level `c`).

use crate::exact::{rational, Rational};
use num_traits::{One, Zero};

/// The outcome of [`min_eigenvalue_above`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FloatProof {
    /// `lambda_min(A) > c` is proved.
    Proved,
    /// The floating-point test cannot decide (too close to the level, not symmetric, not
    /// finite, or at risk of underflow): prove exactly instead.
    Undecided,
}

/// Smallest non-zero magnitude allowed in the computed factor (see the module comment).
const SMALLEST_FACTOR_ENTRY: f64 = f64::from_bits((1023 - 480) << 52);

/// Whether the smallest eigenvalue of the symmetric row-major `k x k` matrix `a` (its
/// entries taken as exact numbers) is provably greater than `c >= 0`.
pub fn min_eigenvalue_above(a: &[f64], k: usize, c: f64) -> FloatProof {
    if k == 0 {
        return FloatProof::Proved;
    }
    let u = f64::EPSILON / 2.0;
    let symmetric_and_finite = a.len() == k * k
        && a.iter().all(|v| v.is_finite())
        && (0..k).all(|i| (0..i).all(|j| a[i * k + j] == a[j * k + i]));
    let level_ok = c.is_finite() && c >= 0.0;
    if !(symmetric_and_finite && level_ok) || ((k + 1) as f64) * u > 1e-3 {
        return FloatProof::Undecided;
    }
    let diag_max = (0..k)
        .map(|i| a[i * k + i])
        .fold(f64::NEG_INFINITY, f64::max);
    if diag_max <= c {
        return FloatProof::Undecided;
    }
    // Scale by a power of two (exact) so that the largest diagonal entry is about 1: no
    // overflow in the factorization, and the underflow guard is relative to the matrix.
    let scale = 2f64.powi(-(diag_max.log2().ceil() as i32));
    if !(scale.is_finite() && scale > 0.0) {
        return FloatProof::Undecided;
    }
    let scaled: Vec<f64> = a.iter().map(|v| v * scale).collect();
    if scaled
        .iter()
        .zip(a)
        .any(|(s, v)| *s / scale != *v || (*v != 0.0 && s.abs() < f64::MIN_POSITIVE))
    {
        return FloatProof::Undecided;
    }
    let c_scaled = c * scale;
    if c_scaled / scale != c {
        return FloatProof::Undecided;
    }
    // The shift: the level plus 1.5 times the error bound of step 4 (estimated in floating
    // point; step 4 is then checked exactly, so the estimate only has to be generous).
    let g = (k + 1) as f64 * u / (1.0 - (k + 1) as f64 * u);
    let diag_sum: f64 = (0..k).map(|i| scaled[i * k + i].max(0.0)).sum();
    let slack = 1.5 * (g / (1.0 - g) * (1.0 + u) * diag_sum * (1.0 + 2.0 * k as f64 * u) + u);
    let s = c_scaled + slack;
    if !factor_completes(&scaled, k, s) {
        return FloatProof::Undecided;
    }
    if error_bound_holds(&scaled, k, s, c_scaled) {
        FloatProof::Proved
    } else {
        FloatProof::Undecided
    }
}

/// Whether the Cholesky factorization of `fl(a - s I)` runs to completion with every
/// pivot positive and every non-zero factor entry at least [`SMALLEST_FACTOR_ENTRY`].
/// Column-oriented (left-looking), lower triangle only.
fn factor_completes(a: &[f64], k: usize, s: f64) -> bool {
    let mut l = vec![0.0f64; k * k];
    for j in 0..k {
        let mut d = a[j * k + j] - s;
        for p in 0..j {
            d -= l[j * k + p] * l[j * k + p];
        }
        // NaN fails too.
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let r = d.sqrt();
        if r < SMALLEST_FACTOR_ENTRY || !r.is_finite() {
            return false;
        }
        l[j * k + j] = r;
        for i in j + 1..k {
            let mut x = a[i * k + j];
            for p in 0..j {
                x -= l[i * k + p] * l[j * k + p];
            }
            let v = x / r;
            if !v.is_finite() || (v != 0.0 && v.abs() < SMALLEST_FACTOR_ENTRY) {
                return false;
            }
            l[i * k + j] = v;
        }
    }
    true
}

/// Step 4 in exact arithmetic: `s - g (1 + u) sum (a_ii - s) / (1 - g) - u max (a_ii - s)
/// > c`, with `g = (k+1)u / (1 - (k+1)u)` and `u = 2^-53`.
fn error_bound_holds(a: &[f64], k: usize, s: f64, c: f64) -> bool {
    let u = Rational::new(1.into(), num_bigint::BigInt::one() << 53usize);
    let one = Rational::one();
    let ku = &u * Rational::from_integer(((k + 1) as i64).into());
    let g = &ku / (&one - &ku);
    let s_q = rational(s);
    let mut sum = Rational::zero();
    let mut max = Rational::zero();
    for i in 0..k {
        let d = rational(a[i * k + i]) - &s_q;
        if d > max {
            max = d.clone();
        }
        sum += d;
    }
    let bound = &g * (&one + &u) * &sum / (&one - &g) + &u * &max;
    s_q - bound > rational(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::positive_definite;

    /// A symmetric matrix with eigenvalues `eig` in a random orthogonal basis.
    fn with_spectrum(eig: &[f64], seed: u64) -> Vec<f64> {
        let k = eig.len();
        let mut state = seed;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let m = nalgebra::DMatrix::from_fn(k, k, |_, _| next());
        let q = m.qr().q();
        let a = &q
            * nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(eig))
            * q.transpose();
        let mut out = vec![0.0; k * k];
        for i in 0..k {
            for j in 0..=i {
                let v = 0.5 * (a[(i, j)] + a[(j, i)]);
                out[i * k + j] = v;
                out[j * k + i] = v;
            }
        }
        out
    }

    fn exact_min_above(a: &[f64], k: usize, c: f64) -> bool {
        let mut q: Vec<Rational> = a.iter().map(|v| rational(*v)).collect();
        for i in 0..k {
            q[i * k + i] -= rational(c);
        }
        positive_definite(&q, k).is_ok()
    }

    #[test]
    fn well_conditioned_matrices_are_proved() {
        for k in [1, 2, 5, 40, 125] {
            let eig: Vec<f64> = (0..k).map(|i| 1.0 + i as f64).collect();
            let a = with_spectrum(&eig, 7 + k as u64);
            assert_eq!(
                min_eigenvalue_above(&a, k, 0.5),
                FloatProof::Proved,
                "k = {k}"
            );
            assert_eq!(
                min_eigenvalue_above(&a, k, 0.0),
                FloatProof::Proved,
                "k = {k}"
            );
        }
    }

    #[test]
    fn a_level_above_the_smallest_eigenvalue_is_never_proved() {
        // Smallest eigenvalue 1e-9 (relative to a largest of 1): levels just above it must
        // not be proved, levels well below it are.
        let k = 30;
        let mut eig: Vec<f64> = (0..k).map(|i| 1.0 - i as f64 / k as f64).collect();
        eig[k - 1] = 1e-9;
        let a = with_spectrum(&eig, 3);
        assert_eq!(min_eigenvalue_above(&a, k, 0.5e-9), FloatProof::Proved);
        assert_eq!(min_eigenvalue_above(&a, k, 2e-9), FloatProof::Undecided);
        assert_eq!(min_eigenvalue_above(&a, k, 0.5), FloatProof::Undecided);
        // Indefinite and singular matrices.
        eig[k - 1] = -1e-12;
        let b = with_spectrum(&eig, 4);
        assert_eq!(min_eigenvalue_above(&b, k, 0.0), FloatProof::Undecided);
        let mut z = vec![0.0; 4];
        z[0] = 1.0;
        assert_eq!(min_eigenvalue_above(&z, 2, 0.0), FloatProof::Undecided);
    }

    #[test]
    fn agrees_with_the_exact_elimination_whenever_it_decides() {
        // Random spectra around the level: a "proved" is always confirmed exactly, and
        // the test decides every case with a clear gap.
        let mut decided = 0;
        for seed in 1..200u64 {
            let k = 2 + (seed % 23) as usize;
            let eig: Vec<f64> = (0..k)
                .map(|i| {
                    let t = ((seed * 2654435761 + i as u64 * 40503) % 1000) as f64 / 1000.0;
                    10f64.powf(-12.0 * t)
                })
                .collect();
            let lmin = eig.iter().copied().fold(f64::INFINITY, f64::min);
            let a = with_spectrum(&eig, seed);
            for c in [0.0, 0.5 * lmin, 0.99 * lmin, 1.01 * lmin, 2.0 * lmin] {
                let float = min_eigenvalue_above(&a, k, c);
                if float == FloatProof::Proved {
                    decided += 1;
                    assert!(exact_min_above(&a, k, c), "seed {seed}, k {k}, c {c:e}");
                }
            }
        }
        assert!(decided > 300, "only {decided} cases decided");
    }

    #[test]
    fn a_non_symmetric_or_non_finite_matrix_is_undecided() {
        assert_eq!(
            min_eigenvalue_above(&[2.0, 1.0, 0.5, 2.0], 2, 0.0),
            FloatProof::Undecided
        );
        assert_eq!(
            min_eigenvalue_above(&[f64::NAN, 0.0, 0.0, 1.0], 2, 0.0),
            FloatProof::Undecided
        );
        // Tiny entries that would underflow in the factor: undecided, not wrong.
        assert_eq!(
            min_eigenvalue_above(&[1.0, 1e-300, 1e-300, 1.0], 2, 0.0),
            FloatProof::Undecided
        );
    }
}
