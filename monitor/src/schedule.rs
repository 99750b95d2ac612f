//! A certificate set indexed by a scheduling variable (e.g. airspeed), for gain-scheduled
//! envelopes: each certificate covers a band `[lo, hi)` of the variable, bands never
//! overlap, and a check uses the certificate of the band the variable is in.

use crate::{Check, LoadError, Monitor, Verdict};
use roaguard_shared::set::decode_set;
use roaguard_shared::CertError;

/// Why a certificate could not be added to a [`ScheduledSet`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScheduleError {
    /// All `K` slots are in use.
    Full,
    /// `lo < hi` does not hold, or a bound is NaN.
    InvalidBand,
    /// The band overlaps one already in the set.
    Overlap,
}

impl ScheduleError {
    /// A short message.
    pub const fn message(self) -> &'static str {
        match self {
            ScheduleError::Full => "scheduled set is full",
            ScheduleError::InvalidBand => "scheduling band must satisfy lo < hi",
            ScheduleError::Overlap => "scheduling band overlaps another band",
        }
    }
}

/// Up to `K` monitors, each valid for a band of the scheduling variable.
#[derive(Clone, Debug)]
pub struct ScheduledSet<const K: usize> {
    bands: [(f64, f64); K],
    monitors: [Option<Monitor>; K],
    len: usize,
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
            bands: [(0.0, 0.0); K],
            monitors: [const { None }; K],
            len: 0,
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

    /// Adds `monitor` for the band `lo <= s < hi` of the scheduling variable `s` (in the
    /// units the caller schedules with, e.g. m/s of airspeed).
    pub fn insert(&mut self, lo: f64, hi: f64, monitor: Monitor) -> Result<(), ScheduleError> {
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return Err(ScheduleError::InvalidBand);
        }
        let used = self.bands.get(..self.len).unwrap_or(&[]);
        if used.iter().any(|(a, b)| lo < *b && *a < hi) {
            return Err(ScheduleError::Overlap);
        }
        match (
            self.bands.get_mut(self.len),
            self.monitors.get_mut(self.len),
        ) {
            (Some(band), Some(slot)) => {
                *band = (lo, hi);
                *slot = Some(monitor);
                self.len += 1;
                Ok(())
            }
            _ => Err(ScheduleError::Full),
        }
    }

    /// The monitor whose band contains `s`, if any.
    pub fn select(&self, s: f64) -> Option<&Monitor> {
        let used = self.bands.get(..self.len).unwrap_or(&[]);
        let k = used.iter().position(|(a, b)| s >= *a && s < *b)?;
        self.monitors.get(k).and_then(Option::as_ref)
    }

    /// Checks `x` (f64) against the certificate of the band containing `s`. A NaN `s` is
    /// `Invalid`; an `s` in no band is `OutOfValidity` (no certificate vouches for it).
    pub fn check(&self, s: f64, x: &[f64]) -> Check {
        match self.pick(s) {
            Ok(m) => m.check(x),
            Err(c) => c,
        }
    }

    /// As [`ScheduledSet::check`], in single precision.
    pub fn check_f32(&self, s: f32, x: &[f32]) -> Check {
        match self.pick(s as f64) {
            Ok(m) => m.check_f32(x),
            Err(c) => c,
        }
    }

    fn pick(&self, s: f64) -> Result<&Monitor, Check> {
        let none = |verdict| Check {
            verdict,
            v_ratio: f64::NAN,
            p_ratio: f64::NAN,
        };
        if !s.is_finite() {
            return Err(none(Verdict::Invalid));
        }
        self.select(s).ok_or(none(Verdict::OutOfValidity))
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

impl<const K: usize> ScheduledSet<K> {
    /// Loads a certificate set file (`roaguard sweep` writes them; layout in FORMAT.md).
    /// Every entry must load and every band must be valid and disjoint, or nothing loads.
    pub fn load(bytes: &[u8]) -> Result<Self, SetLoadError> {
        let entries = decode_set(bytes).map_err(SetLoadError::File)?;
        let mut set = ScheduledSet::new();
        for (index, (lo, hi, cert)) in entries.enumerate() {
            let m = Monitor::load(cert).map_err(|error| SetLoadError::Entry { index, error })?;
            set.insert(lo, hi, m)
                .map_err(|error| SetLoadError::Band { index, error })?;
        }
        Ok(set)
    }
}
