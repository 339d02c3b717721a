#![recursion_limit = "256"]
//! hac: hierarchical adaptive flight controllers from a declarative spec.
//!
//! This crate is the `hac` command-line tool; it re-exports the libraries it is built on so a
//! user can depend on one crate.

pub use hac_codegen as codegen;
pub use hac_dsl as dsl;
pub use hac_runtime as runtime;
pub use hac_synth as synth;

pub mod atomic;
pub mod campaign;
pub mod chart;
pub mod check;
pub mod figure;
pub mod fmu;
pub mod import;
pub mod import_lateral;
pub mod jsbsim;
pub mod metrics;
pub mod plot;
pub mod record;
pub mod report;
pub mod run;
pub mod sim;
pub mod single;
pub mod synth_report;
pub mod vehicle;
