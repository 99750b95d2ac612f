//! roaguard-models: polynomial algebra, the aircraft models of the seed papers, model files
//! and simulation.
//!
//! Conventions (kept here, used everywhere):
//! - monomial order: graded lexicographic, see [`mono`];
//! - model coordinates: shifted to trim, in the model's own units, see [`model`].
#![deny(missing_docs)]

pub mod catalog;
pub mod design;
pub mod expr;
pub mod f18;
pub mod f18_full;
pub mod files;
pub mod gtm;
pub mod interval;
pub mod linear;
pub mod model;
pub mod modelfile;
pub mod mono;
pub mod nonpoly;
pub mod parametric;
pub mod parse;
pub mod poly;
pub mod rcam;
mod ring;
pub mod series;
pub mod sim;
pub mod toy;

pub use catalog::{
    builtin, builtin_nonpoly, builtin_parametric, load_model, load_nonpoly, load_parametric,
    BUILTIN_NAMES, NONPOLY_NAMES, PARAMETRIC_NAMES,
};
pub use model::PolyModel;
pub use mono::Mono;
pub use parametric::ParametricModel;
pub use poly::Poly;
