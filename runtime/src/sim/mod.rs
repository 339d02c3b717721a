//! Plants, scenarios and traces: the generic simulation that flies a certified design.

pub mod actuator;
pub mod plant;

pub use actuator::{Actuator, ActuatorModel};
/// The spec language's command generators, defined by `hac-signal` (owned by the language).
pub use hac_signal as signal;
pub use hac_signal::Signal;
pub use plant::{Integration, Plant, PlantError, PlantEvent};
pub mod linear;
pub use linear::{LinearPlant, LinearSubsystem};
pub mod scenario;
pub use scenario::{
    Action, Bound, Event, Loop, LoopLaw, Native, Outcome, Rk4, Sample, Scenario, SimError,
    StepInput,
};
pub mod stiffness;
pub mod trace;
pub use trace::{Band, Column, LoopNames, Trace};
