//! The canonical monomial enumeration: graded lexicographic order.
//!
//! Monomials of degree `d` come before those of degree `d + 1`; within one degree the
//! exponent vectors are in descending lexicographic order, so for `(x, y)`:
//! `1, x, y, x^2, xy, y^2, x^3, x^2 y, ...`. This is the order of seed 004 Eq 14 and the one
//! order used by roaguard everywhere (`roaguard_models::mono` follows it, certificates store
//! V's coefficients in it).

/// Advances `exps` to the next monomial in graded-lex order. Returns `false` (leaving `exps`
/// unspecified) when the next monomial would have total degree above `max_degree`.
/// An empty `exps` has only the constant monomial and always returns `false`.
pub fn next_graded_lex(exps: &mut [u8], max_degree: u32) -> bool {
    let n = exps.len();
    if n == 0 {
        return false;
    }
    // Rightmost position before the last that holds mass.
    let mut j = n - 1;
    let mut found = false;
    while j > 0 {
        j -= 1;
        if exps.get(j).copied().unwrap_or(0) > 0 {
            found = true;
            break;
        }
    }
    let degree: u32 = exps.iter().map(|e| *e as u32).sum();
    if found {
        let tail: u32 = exps.iter().skip(j + 1).map(|e| *e as u32).sum();
        if let Some(e) = exps.get_mut(j) {
            *e -= 1;
        }
        for (k, e) in exps.iter_mut().enumerate().skip(j + 1) {
            *e = if k == j + 1 { (tail + 1) as u8 } else { 0 };
        }
        true
    } else {
        let next = degree + 1;
        if next > max_degree || next > 255 {
            return false;
        }
        for (k, e) in exps.iter_mut().enumerate() {
            *e = if k == 0 { next as u8 } else { 0 };
        }
        true
    }
}

/// Sets `exps` to the first monomial of degree `d` (`[d, 0, ..., 0]`).
pub fn first_of_degree(exps: &mut [u8], d: u8) {
    for (k, e) in exps.iter_mut().enumerate() {
        *e = if k == 0 { d } else { 0 };
    }
}

/// Number of monomials in `n` variables with total degree in `lo..=hi`, or `None` on
/// overflow.
pub fn graded_lex_count(n: usize, lo: u32, hi: u32) -> Option<usize> {
    let mut total: usize = 0;
    for d in lo..=hi {
        // C(n + d - 1, d)
        let mut c: u128 = 1;
        if n == 0 {
            c = u128::from(d == 0);
        } else {
            for k in 1..=d as u128 {
                c = c.checked_mul(n as u128 - 1 + k)? / k;
            }
        }
        total = total.checked_add(usize::try_from(c).ok()?)?;
    }
    Some(total)
}

/// Position of the monomial with exponents `exps` in the graded-lex order (0 for the
/// constant), or `None` on overflow. The inverse of [`next_graded_lex`].
pub fn graded_lex_rank(exps: &[u8]) -> Option<usize> {
    let n = exps.len();
    let d: u32 = exps.iter().map(|e| *e as u32).sum();
    let mut rank = if d == 0 {
        0
    } else {
        graded_lex_count(n, 0, d - 1)?
    };
    // Monomials of degree d before this one: those lexicographically greater. At position
    // i they agree on 0..i and have a larger exponent f there; the n - i - 1 variables
    // after it share the remaining degree.
    let mut remaining = d;
    for (i, e) in exps.iter().enumerate().take(n.saturating_sub(1)) {
        let e = *e as u32;
        let vars_after = n - i - 1;
        for f in e + 1..=remaining {
            rank = rank.checked_add(graded_lex_count(vars_after, remaining - f, remaining - f)?)?;
        }
        remaining = remaining.checked_sub(e)?;
    }
    Some(rank)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enumerates_in_graded_lex_order() {
        let mut e = [0u8; 2];
        let mut seen = std::vec::Vec::new();
        loop {
            seen.push(e);
            if !next_graded_lex(&mut e, 3) {
                break;
            }
        }
        assert_eq!(
            seen,
            std::vec![
                [0, 0],
                [1, 0],
                [0, 1],
                [2, 0],
                [1, 1],
                [0, 2],
                [3, 0],
                [2, 1],
                [1, 2],
                [0, 3]
            ]
        );
        assert_eq!(graded_lex_count(2, 0, 3), Some(10));
        assert_eq!(graded_lex_count(7, 1, 4), Some(329));
    }

    #[test]
    fn rank_inverts_the_enumeration() {
        for n in 1..=5usize {
            let mut buf = [0u8; 5];
            let e = buf.get_mut(..n).unwrap_or(&mut []);
            let mut k = 0;
            loop {
                assert_eq!(graded_lex_rank(e), Some(k), "{e:?}");
                k += 1;
                if !next_graded_lex(e, 5) {
                    break;
                }
            }
            assert_eq!(Some(k), graded_lex_count(n, 0, 5));
        }
    }

    #[test]
    fn three_variables_degree_two() {
        let mut e = [2u8, 0, 0];
        let mut seen = std::vec![e];
        while next_graded_lex(&mut e, 2) {
            seen.push(e);
        }
        assert_eq!(
            seen,
            std::vec![
                [2, 0, 0],
                [1, 1, 0],
                [1, 0, 1],
                [0, 2, 0],
                [0, 1, 1],
                [0, 0, 2]
            ]
        );
    }
}
