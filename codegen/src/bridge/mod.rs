//! From a spec and its certified design to the runtime's data: the one home of the conversions
//! the CLI, the emitter and the tests all need, so that every consumer flies the same numbers.
//!
//! - [`controller`]: a subsystem's design as `hac_runtime::controller::ControllerData`.
//! - [`scenario`]: a spec scenario as the runtime's scenario engine (loops, commands, events).
//! - [`partition`]: the design model (1.6) flown directly, for checks and tests.
pub mod controller;
pub mod partition;
pub mod scenario;
