//! Plants, scenarios and traces: the generic simulation that flies a certified design.

pub mod plant;

pub use plant::{Plant, PlantError, PlantEvent};
