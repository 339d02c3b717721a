//! What every hac emitter shares, in a crate of its own so that a vehicle crate can render its
//! part of a generated simulation without depending on the emitter (which registers it).
//!
//! - [`tokens`]: literals that parse back to the same `f64`, and sums in the order nalgebra
//!   forms them, which is what keeps generated code bit-identical to the runtime.
//! - [`vehicle`]: the seam. A vehicle kind whose model hac can generate implements
//!   [`SimulatedVehicle`]; the emitter renders the scenarios, the controllers and the
//!   integration, the vehicle only its model.
pub mod tokens;
pub mod vehicle;

pub use tokens::{idx, lin, lit, lit_f32, mat_rows, sum};
pub use vehicle::{PlantCode, SimulatedVehicle};
