//! Region-of-attraction algorithms: beta_LIN and the V-s iteration of the seeds, with
//! warm starts across Lyapunov degrees and a V step that maximises beta.
//!
//! **Coordinates.** A [`Problem`] works in scaled coordinates `z = T x`, where `x` is the
//! model's shifted state and `T'T = N / s` (the upper-triangular Cholesky factor of `N`,
//! divided by `sqrt(s)`), so the shape function is `p = x'Nx = s z'z`. The seeds' state
//! scaling (000 Sec 4.2, 004 Sec 4) is the case `s = 1` with diagonal `N`; the iteration
//! changes `s` as beta grows ([`Problem::rescaled`]). V is reported in `z`, beta in model
//! units ([`Certified::beta_model`]).
//!
//! Data flows one way through the modules: [`options`] and [`problem`] set up, [`iterate`]
//! runs the degrees and the V-s iteration, [`level`] searches the gamma and beta levels of a
//! fixed V, and [`steps`] and [`vstep`] state the SOS programs each step solves (on
//! [`crate::sos`]). [`union`] is seed 002's union method on top.

pub mod iterate;
pub mod level;
pub mod options;
pub mod problem;
pub mod remainder;
pub mod result;
pub mod steps;
pub mod union;
pub mod vstep;

pub use iterate::{certify, certify_at, certify_from};
pub use options::{
    check_program_size, DegreeSeed, JointStep, LevelSearch, ProgramSize, RoaOptions,
};
pub use problem::Problem;
pub use result::{
    stretch_name, Certified, DegreeStop, IterationRecord, Proceed, RoaResult, StopReason,
};
