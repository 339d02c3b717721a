//! Synthesis (numerics and certificates) and code emission for hac controllers.
//!
//! `numeric` is the dense linear-algebra core every synthesis step is built on; `emit` turns a
//! certified design into fixed-size `no_std` Rust ([`Builder`] for build scripts).
pub mod emit;
pub mod numeric;
pub mod runtime_data;
pub mod scenario_data;
pub mod synth;
pub mod vehicle_data;

pub use emit::Builder;
