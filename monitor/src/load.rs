//! Loading a certificate: decoding it, building the block table of the layered evaluation,
//! packing the bands of T and of the shape, and the error bounds.

use crate::rounding::{self, next_down, next_up};
use crate::{Block, LoadError, Monitor, Tables, MAX_BLOCKS, MAX_MONOMIALS, MONO_BUF};
use roaguard_shared::{decode_into, monomials, Certificate, MAX_MATRIX, MAX_STATES};

impl Monitor {
    /// Loads a certificate from its file bytes **trusting its claims**: it checks the frame,
    /// the content and the recorded margins, but neither which model the file is for nor
    /// that V, gamma, T, N and beta are the ones `roaguard verify` proved, so an edited file
    /// (gamma raised, T scaled, CRC recomputed) loads and may call any state inside. For
    /// tools that inspect files; flight software uses [`Monitor::load_pinned`].
    pub fn load_unverified(bytes: &[u8]) -> Result<Monitor, LoadError> {
        let mut cert = Certificate::empty();
        decode_into(bytes, &mut cert)?;
        Monitor::from_certificate(&cert)
    }

    /// Loads a certificate and checks that it is bound to the model with this fingerprint
    /// (`roaguard models` prints it), **trusting its proved fields**: the fingerprint is
    /// recomputed from the file's own name, states, units, trim, validity box and field
    /// digest, so a file for another model, or with any of those fields changed, is refused
    /// with [`roaguard_shared::CertError::ModelMismatch`]; but V, gamma, T, N and beta are
    /// not checked, so a file whose gamma was raised still loads. Flight software uses
    /// [`Monitor::load_pinned`], which also pins the file `roaguard verify` proved.
    pub fn load_for_model_unverified(bytes: &[u8], fingerprint: u64) -> Result<Monitor, LoadError> {
        let mut cert = Certificate::empty();
        decode_into(bytes, &mut cert)?;
        cert.check_model(fingerprint)?;
        Monitor::from_certificate(&cert)
    }

    /// The loader for flight software: as [`Monitor::load_for_model_unverified`], and the
    /// file must be the one `roaguard verify` proved: its certificate digest (SHA-256 of the whole file, first 8 bytes, as
    /// `verify` prints it) must be `digest`, else
    /// [`roaguard_shared::CertError::DigestMismatch`]. Every field the monitor reads is then
    /// either proved or bound to the model.
    pub fn load_pinned(bytes: &[u8], fingerprint: u64, digest: u64) -> Result<Monitor, LoadError> {
        // Decoded first, so that a damaged file is reported as what it is (truncated, bad
        // CRC) rather than as another file.
        let mut cert = Certificate::empty();
        decode_into(bytes, &mut cert)?;
        roaguard_shared::check_digest(bytes, digest)?;
        cert.check_model(fingerprint)?;
        Monitor::from_certificate(&cert)
    }

    /// Builds a monitor from an already decoded and validated certificate.
    pub fn from_certificate(c: &Certificate) -> Result<Monitor, LoadError> {
        c.validate()?;
        let n = c.dim();
        if c.validity_lo.len() != n {
            return Err(LoadError::NoValidityBox);
        }
        let hi_deg = c.v_degree_hi as u32;
        let lo_deg = c.v_degree_lo as u32;
        let total = monomials::graded_lex_count(n, 0, hi_deg).ok_or(LoadError::TooManyMonomials)?;
        if total > MAX_MONOMIALS || total > u16::MAX as usize {
            return Err(LoadError::TooManyMonomials);
        }
        let skip = monomials::graded_lex_count(n, 0, lo_deg.saturating_sub(1)).unwrap_or(0);
        let skip = if lo_deg == 0 { 0 } else { skip };
        let mut m = Monitor {
            n,
            blocks: [Block::default(); MAX_BLOCKS],
            block_count: 0,
            stored_count: 0,
            t_band: [(0, 0); MAX_STATES],
            q_band: [(0, 0); MAX_STATES],
            p64: Tables::ZERO,
            p32: Tables::ZERO,
            gamma: c.gamma,
            beta: c.beta,
            bound64: 0.0,
            bound32: 0.0,
            fingerprint: c.model_fingerprint(),
            model_kind: c.model_kind,
            v_digest: c.v_digest(),
            monomials: total,
            compiled: None,
            leaves_box: false,
        };
        copy_into(m.p64.coeff.iter_mut().skip(skip), &c.v_coeffs);
        copy_into(m.p64.trim.iter_mut(), &c.trim);
        let mut q = [0.0f64; MAX_MATRIX];
        shape_in_certificate_coordinates(&c.transform, &c.shape, n, &mut q)?;
        band_structure(&c.transform, n, false, &mut m.t_band);
        band_structure(&q, n, true, &mut m.q_band);
        pack_bands(&c.transform, n, &m.t_band, &mut m.p64.t);
        pack_bands(&q, n, &m.q_band, &mut m.p64.q);
        copy_into(m.p64.lo.iter_mut(), &c.validity_lo);
        copy_into(m.p64.hi.iter_mut(), &c.validity_hi);
        m.p64.inv_gamma = 1.0 / c.gamma;
        m.p64.inv_beta = 1.0 / c.beta;
        // `q` is free again: the workspace of the box check.
        m.leaves_box = ellipsoid_leaves_box(c, n, &mut q);
        m.build_blocks(hi_deg, total)?;
        (m.bound64, m.bound32) = rounding::error_bounds(c, &m.p64, n, total, hi_deg)?;
        m.p64.threshold = c.gamma - m.bound64;
        // Round the f32 threshold down so the comparison in f32 is never looser.
        let t32 = (c.gamma - m.bound32) as f32;
        m.p32 = m.p64.to_f32();
        m.p32.threshold = if (t32 as f64) > c.gamma - m.bound32 {
            next_down(t32)
        } else {
            t32
        };
        Ok(m)
    }

    /// Builds the block table of the layered evaluation for V of degree `hi_deg` in `n`
    /// states with `total` monomials of degree 0..=hi_deg (see [`Block`]), and checks the
    /// invariants `evaluate` relies on: every run lies in the values already written, and
    /// the stored blocks tile the buffer in order.
    fn build_blocks(&mut self, hi_deg: u32, total: usize) -> Result<(), LoadError> {
        let n = self.n;
        let count = |vars: usize, k: u32| monomials::graded_lex_count(vars, k, k);
        // Buffer position of the first monomial of degree k (its rank minus 1).
        let first = |k: u32| monomials::graded_lex_count(n, 0, k.saturating_sub(1));
        let bad = LoadError::MonomialTable;
        let mut written = n;
        let mut b = 0;
        for k in 2..=hi_deg {
            let (src0, dst0) = (first(k - 1).ok_or(bad)?, first(k).ok_or(bad)?);
            let (all_src, all_dst) = (count(n, k - 1).ok_or(bad)?, count(n, k).ok_or(bad)?);
            for j in 0..n {
                let len = count(n - j, k - 1).ok_or(bad)?;
                let src = (src0 + all_src).checked_sub(len + 1).ok_or(bad)?;
                let dst = (dst0 + all_dst)
                    .checked_sub(count(n - j, k).ok_or(bad)? + 1)
                    .ok_or(bad)?;
                let stored = k < hi_deg;
                let fits = src + len <= written
                    && dst + 1 + len <= total
                    && dst + len <= MONO_BUF
                    && (!stored || dst == written);
                let slot = self.blocks.get_mut(b).ok_or(LoadError::TooManyMonomials)?;
                if !fits {
                    return Err(bad);
                }
                *slot = Block {
                    src: u16::try_from(src).map_err(|_| bad)?,
                    dst: u16::try_from(dst).map_err(|_| bad)?,
                    len: u16::try_from(len).map_err(|_| bad)?,
                    var: j as u8,
                };
                if stored {
                    written += len;
                    self.stored_count = b + 1;
                }
                b += 1;
            }
        }
        self.block_count = b;
        Ok(())
    }
}

impl Tables<f64> {
    /// Every number rounded to f32 (the threshold is set by the caller, rounded down).
    fn to_f32(&self) -> Tables<f32> {
        let mut out = Tables::<f32>::ZERO;
        for (d, s) in out.lo.iter_mut().zip(self.lo.iter()) {
            let r = *s as f32;
            *d = if (r as f64) < *s { next_up(r) } else { r };
        }
        for (d, s) in out.hi.iter_mut().zip(self.hi.iter()) {
            let r = *s as f32;
            *d = if (r as f64) > *s { next_down(r) } else { r };
        }
        out.inv_gamma = self.inv_gamma as f32;
        out.inv_beta = self.inv_beta as f32;
        for (d, s) in out.trim.iter_mut().zip(self.trim.iter()) {
            *d = *s as f32;
        }
        for (d, s) in out.t.iter_mut().zip(self.t.iter()) {
            *d = *s as f32;
        }
        for (d, s) in out.q.iter_mut().zip(self.q.iter()) {
            *d = *s as f32;
        }
        for (d, s) in out.coeff.iter_mut().zip(self.coeff.iter()) {
            *d = *s as f32;
        }
        out
    }
}

/// Packs the bands of the row-major `n x n` matrix `m` into `out`, last row first (the
/// order `evaluate` reads them in).
fn pack_bands(m: &[f64], n: usize, bands: &[(u8, u8); MAX_STATES], out: &mut [f64; MAX_MATRIX]) {
    let mut slots = out.iter_mut();
    for (i, band) in bands.iter().enumerate().take(n).rev() {
        let (lo, len) = (band.0 as usize, band.1 as usize);
        let row = m.get(i * n + lo..i * n + lo + len).unwrap_or(&[]);
        // `row` first: zip stops on it without taking a slot too many.
        for (v, slot) in row.iter().zip(slots.by_ref()) {
            *slot = *v;
        }
    }
}

/// The band `(first, len)` of each row of the row-major `n x n` matrix `m`: from the first
/// to the last non-zero column (for `upper`, from the diagonal on). An all-zero row gets an
/// empty band.
fn band_structure(m: &[f64], n: usize, upper: bool, bands: &mut [(u8, u8); MAX_STATES]) {
    for (i, band) in bands.iter_mut().enumerate().take(n) {
        let start = if upper { i } else { 0 };
        let nonzero = |j: &usize| m.get(i * n + j).is_some_and(|v| *v != 0.0);
        let lo = (start..n).find(nonzero);
        let hi = (start..n).rev().find(nonzero);
        *band = match (lo, hi) {
            (Some(lo), Some(hi)) => (lo as u8, (hi + 1 - lo) as u8),
            _ => (i as u8, 0),
        };
    }
}

/// `Q = T^-T N T^-1` for the row-major `t` and `shape`, stored as [`Tables::q`] says.
/// `T^-1` by Gauss-Jordan elimination with partial pivoting.
fn shape_in_certificate_coordinates(
    t: &[f64],
    shape: &[f64],
    n: usize,
    q: &mut [f64; MAX_MATRIX],
) -> Result<(), LoadError> {
    let at = |m: &[f64], i: usize, j: usize| m.get(i * n + j).copied().unwrap_or(0.0);
    let mut a = [0.0f64; MAX_MATRIX];
    let mut inv = [0.0f64; MAX_MATRIX];
    copy_into(a.iter_mut(), t.get(..n * n).unwrap_or(&[]));
    for i in 0..n {
        if let Some(e) = inv.get_mut(i * n + i) {
            *e = 1.0;
        }
    }
    let scale = t.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&r, &s| at(&a, r, col).abs().total_cmp(&at(&a, s, col).abs()))
            .unwrap_or(col);
        let pv = at(&a, pivot, col);
        if pv.is_nan() || pv.abs() <= 1e-12 * scale {
            return Err(LoadError::SingularTransform);
        }
        swap_rows(&mut a, n, col, pivot);
        swap_rows(&mut inv, n, col, pivot);
        for j in 0..n {
            if let (Some(x), Some(y)) = (a.get_mut(col * n + j), inv.get_mut(col * n + j)) {
                *x /= pv;
                *y /= pv;
            }
        }
        for r in (0..n).filter(|&r| r != col) {
            let f = at(&a, r, col);
            for j in 0..n {
                let (ac, ic) = (at(&a, col, j), at(&inv, col, j));
                if let (Some(x), Some(y)) = (a.get_mut(r * n + j), inv.get_mut(r * n + j)) {
                    *x -= f * ac;
                    *y -= f * ic;
                }
            }
        }
    }
    // Q_full = inv' N inv, then the upper triangle with doubled off-diagonals.
    let mut ni = [0.0f64; MAX_MATRIX];
    for i in 0..n {
        for j in 0..n {
            if let Some(e) = ni.get_mut(i * n + j) {
                *e = (0..n).map(|k| at(shape, i, k) * at(&inv, k, j)).sum();
            }
        }
    }
    let mut diag_max = 0.0f64;
    for i in 0..n {
        for j in i..n {
            let v: f64 = (0..n).map(|k| at(&inv, k, i) * at(&ni, k, j)).sum();
            let w: f64 = (0..n).map(|k| at(&inv, k, j) * at(&ni, k, i)).sum();
            let sym = 0.5 * (v + w);
            if i == j {
                diag_max = diag_max.max(sym.abs());
            }
            if let Some(e) = q.get_mut(i * n + j) {
                *e = if i == j { sym } else { 2.0 * sym };
            }
        }
    }
    for e in q.iter_mut() {
        if e.abs() <= 1e-12 * diag_max {
            *e = 0.0;
        }
    }
    Ok(())
}

/// Swaps rows `r` and `s` of the row-major `n x n` matrix `m` (nothing if either is out of
/// range).
/// Whether `{(x - trim)' N (x - trim) <= beta}` reaches outside the validity box along some
/// state: its extreme along state `i` is `trim_i +- h_i` with `h_i^2 = beta (N^-1)_ii`, and
/// `(N^-1)_ii = sum_r y_r^2 / d_r` for `N = L D L'` (unit lower `L` below the diagonal of
/// `work`, `D` on it) and `y = L^-1 e_i`. Compared squared (no square root in `no_std`),
/// beyond a relative margin of 1e-9, so that rounding never says `true` for a set inside.
/// `false` when the shape does not factor (it then proves nothing either way).
fn ellipsoid_leaves_box(c: &Certificate, n: usize, work: &mut [f64; MAX_MATRIX]) -> bool {
    let get = |m: &[f64; MAX_MATRIX], i: usize, j: usize| m.get(i * n + j).copied().unwrap_or(0.0);
    for w in work.iter_mut() {
        *w = 0.0;
    }
    for j in 0..n {
        let mut d = c.shape.get(j * n + j).copied().unwrap_or(f64::NAN);
        for k in 0..j {
            d -= get(work, j, k) * get(work, j, k) * get(work, k, k);
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        if let Some(w) = work.get_mut(j * n + j) {
            *w = d;
        }
        for i in j + 1..n {
            let mut l = c.shape.get(i * n + j).copied().unwrap_or(f64::NAN);
            for k in 0..j {
                l -= get(work, i, k) * get(work, j, k) * get(work, k, k);
            }
            if let Some(w) = work.get_mut(i * n + j) {
                *w = l / d;
            }
        }
    }
    let mut y = [0.0f64; MAX_STATES];
    for i in 0..n {
        let mut inv_ii = 0.0;
        for r in 0..n {
            let mut sum = if r == i { 1.0 } else { 0.0 };
            for k in 0..r {
                sum -= get(work, r, k) * y.get(k).copied().unwrap_or(0.0);
            }
            if let Some(slot) = y.get_mut(r) {
                *slot = sum;
            }
            inv_ii += sum * sum / get(work, r, r);
        }
        let reach2 = c.beta * inv_ii;
        let (Some(t), Some(lo), Some(hi)) =
            (c.trim.get(i), c.validity_lo.get(i), c.validity_hi.get(i))
        else {
            return false;
        };
        let margin = 1e-9 * (1.0 + t.abs() + lo.abs() + hi.abs());
        let beyond = |room: f64| room + margin < 0.0 || reach2 > (room + margin) * (room + margin);
        if beyond(t - lo) || beyond(hi - t) {
            return true;
        }
    }
    false
}

fn swap_rows(m: &mut [f64; MAX_MATRIX], n: usize, r: usize, s: usize) {
    for j in 0..n {
        let (a, b) = (m.get(r * n + j).copied(), m.get(s * n + j).copied());
        if let (Some(a), Some(b)) = (a, b) {
            if let Some(e) = m.get_mut(r * n + j) {
                *e = b;
            }
            if let Some(e) = m.get_mut(s * n + j) {
                *e = a;
            }
        }
    }
}

/// Copies `src` into the slots `dst` yields (as many as both have).
fn copy_into<'a>(dst: impl Iterator<Item = &'a mut f64>, src: &[f64]) {
    for (d, s) in dst.zip(src.iter()) {
        *d = *s;
    }
}
