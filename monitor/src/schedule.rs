//! A certificate set indexed by scheduling variables, for gain-scheduled envelopes: each
//! certificate covers a cell of the variables (a band `[lo, hi)` of one variable such as
//! airspeed, or a box `[lo_1, hi_1) x [lo_2, hi_2) ...` of up to
//! [`MAX_SCHED_DIMS`](roaguard_shared::set::MAX_SCHED_DIMS) of them, such as airspeed and
//! centre of gravity), cells never overlap, and a check uses the certificate of the cell the
//! variables are in. A sweep's cells are the nearest-grid-point cells of its grid (each
//! boundary halfway between grid values), so a check uses the certificate computed at the
//! nearest grid point: a scheduling choice, not a claim about points between them. Outside
//! every cell no certificate vouches for the state.

use crate::{Check, LoadError, Monitor, Verdict};
use roaguard_shared::set::{decode_set, Cell, MAX_SCHED_DIMS};
use roaguard_shared::CertError;

/// Why a certificate could not be added to a [`ScheduledSet`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScheduleError {
    /// All `K` slots are in use.
    Full,
    /// `lo < hi` does not hold, or a bound is not finite.
    InvalidBand,
    /// The band overlaps one already in the set.
    Overlap,
    /// The cell has another number of scheduling variables than the set's first cell (or
    /// none, or more than [`MAX_SCHED_DIMS`]).
    Dimensions,
    /// The certificate has another number of states than the set's first certificate.
    States,
}

impl ScheduleError {
    /// A short message.
    pub const fn message(self) -> &'static str {
        match self {
            ScheduleError::Full => "scheduled set is full",
            ScheduleError::InvalidBand => "scheduling band must have finite bounds with lo < hi",
            ScheduleError::Overlap => "scheduling band overlaps another band",
            ScheduleError::Dimensions => "scheduling cell has the wrong number of variables",
            ScheduleError::States => {
                "certificate has another number of states than the set's first certificate"
            }
        }
    }
}

/// Up to `K` monitors, each valid for a cell of the scheduling variables.
#[derive(Clone, Debug)]
pub struct ScheduledSet<const K: usize> {
    cells: [Cell; K],
    monitors: [Option<Monitor>; K],
    len: usize,
    /// The number of scheduling variables (0 while empty).
    dims: usize,
}

impl<const K: usize> Default for ScheduledSet<K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const K: usize> ScheduledSet<K> {
    /// An empty set.
    pub const fn new() -> Self {
        ScheduledSet {
            cells: [[(0.0, 0.0); MAX_SCHED_DIMS]; K],
            monitors: [const { None }; K],
            len: 0,
            dims: 0,
        }
    }

    /// Number of certificates in the set.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The number of scheduling variables (0 while empty).
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Adds `monitor` for the band `lo <= s < hi` of the scheduling variable `s` (in the
    /// units the caller schedules with, e.g. m/s of airspeed).
    pub fn insert(&mut self, lo: f64, hi: f64, monitor: Monitor) -> Result<(), ScheduleError> {
        self.insert_cell(&[(lo, hi)], monitor)
    }

    /// Adds `monitor` for the cell `lo_k <= s_k < hi_k` of the scheduling variables, one
    /// `(lo_k, hi_k)` per variable; every cell of a set has the same number of variables.
    pub fn insert_cell(
        &mut self,
        cell: &[(f64, f64)],
        monitor: Monitor,
    ) -> Result<(), ScheduleError> {
        let d = cell.len();
        if d == 0 || d > MAX_SCHED_DIMS || (self.len > 0 && d != self.dims) {
            return Err(ScheduleError::Dimensions);
        }
        if cell
            .iter()
            .any(|(lo, hi)| !lo.is_finite() || !hi.is_finite() || lo >= hi)
        {
            return Err(ScheduleError::InvalidBand);
        }
        let first_dim = self
            .monitors
            .first()
            .and_then(|m| m.as_ref())
            .map(Monitor::dim);
        if first_dim.is_some_and(|n| n != monitor.dim()) {
            return Err(ScheduleError::States);
        }
        let used = self.cells.get(..self.len).unwrap_or(&[]);
        let overlaps = |c: &Cell| {
            c.iter()
                .zip(cell)
                .all(|((a, b), (lo, hi))| *lo < *b && *a < *hi)
        };
        if used.iter().any(overlaps) {
            return Err(ScheduleError::Overlap);
        }
        match (
            self.cells.get_mut(self.len),
            self.monitors.get_mut(self.len),
        ) {
            (Some(slot_cell), Some(slot)) => {
                for (c, v) in slot_cell.iter_mut().zip(cell) {
                    *c = *v;
                }
                *slot = Some(monitor);
                self.len += 1;
                self.dims = d;
                Ok(())
            }
            _ => Err(ScheduleError::Full),
        }
    }

    /// The monitor whose band contains `s`, if any (a set on one variable).
    pub fn select(&self, s: f64) -> Option<&Monitor> {
        self.select_at(&[s])
    }

    /// The monitor whose cell contains the scheduling point `s` (one value per variable),
    /// if any.
    pub fn select_at(&self, s: &[f64]) -> Option<&Monitor> {
        if s.len() != self.dims {
            return None;
        }
        let used = self.cells.get(..self.len).unwrap_or(&[]);
        let k = used
            .iter()
            .position(|c| c.iter().zip(s).all(|((a, b), v)| *v >= *a && *v < *b))?;
        self.monitors.get(k).and_then(Option::as_ref)
    }

    /// Checks `x` (f64) against the certificate of the band containing `s`. A NaN `s` is
    /// `Invalid`; an `s` in no band is `OutOfValidity` (no certificate vouches for it).
    pub fn check(&self, s: f64, x: &[f64]) -> Check {
        self.check_at(&[s], x)
    }

    /// As [`ScheduledSet::check`], in single precision.
    pub fn check_f32(&self, s: f32, x: &[f32]) -> Check {
        self.check_at_f32(&[s as f64], x)
    }

    /// Checks `x` (f64) against the certificate of the cell containing the scheduling point
    /// `s`. A NaN or infinite `s`, or one with the wrong number of variables, is `Invalid`;
    /// an `s` in no cell is `OutOfValidity`.
    pub fn check_at(&self, s: &[f64], x: &[f64]) -> Check {
        match self.pick(s) {
            Ok(m) => m.check(x),
            Err(c) => c,
        }
    }

    /// As [`ScheduledSet::check_at`], in single precision.
    pub fn check_at_f32(&self, s: &[f64], x: &[f32]) -> Check {
        match self.pick(s) {
            Ok(m) => m.check_f32(x),
            Err(c) => c,
        }
    }

    fn pick(&self, s: &[f64]) -> Result<&Monitor, Check> {
        let none = |verdict| Check {
            verdict,
            v_ratio: f64::NAN,
            p_ratio: f64::NAN,
        };
        if s.iter().any(|v| !v.is_finite()) || (self.len > 0 && s.len() != self.dims) {
            return Err(none(Verdict::Invalid));
        }
        self.select_at(s).ok_or(none(Verdict::OutOfValidity))
    }
}

/// Why a certificate set file could not be loaded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetLoadError {
    /// The set file itself is damaged or of another format.
    File(CertError),
    /// Entry `index` does not load.
    Entry {
        /// Entry number, from 0.
        index: usize,
        /// Why.
        error: LoadError,
    },
    /// Entry `index` cannot be scheduled (bad or overlapping band, too many entries).
    Band {
        /// Entry number, from 0.
        index: usize,
        /// Why.
        error: ScheduleError,
    },
}

impl SetLoadError {
    /// What went wrong, and with which entry, as one line.
    pub fn describe(&self, out: &mut impl core::fmt::Write) -> core::fmt::Result {
        match self {
            SetLoadError::File(e) => write!(out, "{}", e.message()),
            SetLoadError::Entry { index, error } => {
                write!(out, "entry {index}: {}", error.message())
            }
            SetLoadError::Band { index, error } => {
                write!(out, "entry {index}: {}", error.message())
            }
        }
    }
}

impl core::fmt::Display for SetLoadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        self.describe(f)
    }
}

impl<const K: usize> ScheduledSet<K> {
    /// The loader for flight software: loads a certificate set file only if it is the one
    /// `roaguard verify FILE.set` proved, whose *set digest* (the first 8 bytes, little
    /// endian, of the SHA-256 of the whole set file, as `verify` prints it) is `digest`;
    /// else [`SetLoadError::File`] with [`CertError::DigestMismatch`]. A damaged file is
    /// reported as what it is (truncated, bad CRC) first. Every entry is then a certificate
    /// `verify` proved against its model at its scheduling point.
    pub fn load_pinned(bytes: &[u8], digest: u64) -> Result<Self, SetLoadError> {
        decode_set(bytes).map_err(SetLoadError::File)?;
        roaguard_shared::check_digest(bytes, digest).map_err(SetLoadError::File)?;
        Self::load_unverified(bytes)
    }

    /// Loads a certificate set file (`roaguard sweep` writes them; layout in FORMAT.md)
    /// **trusting its entries**: every entry must load and every cell must be valid and
    /// disjoint, or nothing loads, but no entry is checked against its model or its proof,
    /// so an edited entry (CRCs recomputed) loads. For tools; flight software uses
    /// [`ScheduledSet::load_pinned`].
    pub fn load_unverified(bytes: &[u8]) -> Result<Self, SetLoadError> {
        let entries = decode_set(bytes).map_err(SetLoadError::File)?;
        let mut set = ScheduledSet::new();
        for (index, e) in entries.enumerate() {
            let m = Monitor::load_unverified(e.cert)
                .map_err(|error| SetLoadError::Entry { index, error })?;
            let cell = e.cell.get(..e.dims).unwrap_or(&[]);
            set.insert_cell(cell, m)
                .map_err(|error| SetLoadError::Band { index, error })?;
        }
        Ok(set)
    }
}
