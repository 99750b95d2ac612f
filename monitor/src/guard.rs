//! A small stateful guard on top of the per-frame verdicts: debounce and hysteresis, and
//! latching of invalid input.

use crate::Verdict;

/// What the guard reports after a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuardState {
    /// Inside the envelope (or not yet outside for `raise_after` frames).
    Nominal,
    /// Outside for fewer than `raise_after` consecutive frames.
    Pending,
    /// Outside the envelope for at least `raise_after` consecutive frames, and not yet back
    /// inside for `clear_after` consecutive frames.
    Alarm,
    /// An `Invalid` verdict was seen: latched until [`Guard::reset`].
    Latched,
}

/// Debounce: raise an alarm after `raise_after` consecutive non-`Inside` frames, clear it
/// after `clear_after` consecutive `Inside` frames; any `Invalid` frame latches.
#[derive(Clone, Copy, Debug)]
pub struct Guard {
    raise_after: u16,
    clear_after: u16,
    bad_run: u16,
    good_run: u16,
    alarm: bool,
    latched: bool,
}

impl Guard {
    /// A guard in the nominal state; `raise_after` and `clear_after` of 0 act as 1.
    pub const fn new(raise_after: u16, clear_after: u16) -> Guard {
        Guard {
            raise_after: if raise_after == 0 { 1 } else { raise_after },
            clear_after: if clear_after == 0 { 1 } else { clear_after },
            bad_run: 0,
            good_run: 0,
            alarm: false,
            latched: false,
        }
    }

    /// Feeds one frame's verdict.
    pub fn update(&mut self, v: Verdict) -> GuardState {
        match v {
            Verdict::Invalid => self.latched = true,
            Verdict::Inside => {
                self.bad_run = 0;
                self.good_run = self.good_run.saturating_add(1);
                if self.alarm && self.good_run >= self.clear_after {
                    self.alarm = false;
                }
            }
            Verdict::Outside | Verdict::OutOfValidity => {
                self.good_run = 0;
                self.bad_run = self.bad_run.saturating_add(1);
                if self.bad_run >= self.raise_after {
                    self.alarm = true;
                }
            }
        }
        self.state()
    }

    /// The current state.
    pub fn state(&self) -> GuardState {
        if self.latched {
            GuardState::Latched
        } else if self.alarm {
            GuardState::Alarm
        } else if self.bad_run > 0 {
            GuardState::Pending
        } else {
            GuardState::Nominal
        }
    }

    /// Clears everything, including a latch.
    pub fn reset(&mut self) {
        *self = Guard::new(self.raise_after, self.clear_after);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debounce_and_hysteresis() {
        let mut g = Guard::new(3, 2);
        assert_eq!(g.update(Verdict::Outside), GuardState::Pending);
        assert_eq!(g.update(Verdict::Outside), GuardState::Pending);
        assert_eq!(g.update(Verdict::Inside), GuardState::Nominal);
        for _ in 0..2 {
            g.update(Verdict::Outside);
        }
        assert_eq!(g.update(Verdict::OutOfValidity), GuardState::Alarm);
        assert_eq!(g.update(Verdict::Inside), GuardState::Alarm);
        assert_eq!(g.update(Verdict::Inside), GuardState::Nominal);
        assert_eq!(g.update(Verdict::Invalid), GuardState::Latched);
        assert_eq!(g.update(Verdict::Inside), GuardState::Latched);
        g.reset();
        assert_eq!(g.state(), GuardState::Nominal);
    }
}
