//! Code emission for hac controllers, and the bridges from a certified design to the runtime.
//!
//! Synthesis itself (numerics, the thesis's procedures, certificates) lives in `hac-synth`;
//! this crate turns its designs into fixed-size `no_std` Rust ([`Builder`] for build scripts)
//! and, through [`bridge`], into the runtime's data, the one place where the spec, the design
//! and the runtime meet.
pub mod bridge;
pub mod emit;
pub mod law;

pub use emit::Builder;
