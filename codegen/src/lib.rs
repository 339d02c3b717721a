//! Synthesis (numerics and certificates) and code emission for hac controllers.
//!
//! `numeric` is the dense linear-algebra core every synthesis step is built on.
pub mod numeric;
pub mod runtime_data;
pub mod synth;
pub mod vehicle_data;
