//! roaguard-certifier: the SOS/SDP engine on Clarabel, region-of-attraction algorithms,
//! certificate files and reports.
#![deny(missing_docs)]
// The docs describe the engine's internals too (a binary's library): links to private
// items are meant.
#![allow(rustdoc::private_intra_doc_links)]

pub mod bound;
pub mod certificate;
pub mod cholesky_proof;
pub mod containment;
pub mod coverage;
pub mod error;
pub mod exact;
pub mod job;
pub mod nonpoly;
pub mod plot;
pub mod report;
pub mod roa;
pub mod set_proof;
pub mod shape;
pub mod sos;
pub mod sweep;
pub mod verify;
