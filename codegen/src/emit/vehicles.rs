//! The vehicle kinds whose simulation hac generates: one registration each. A kind renders its
//! own model behind [`hac_emit_kit::SimulatedVehicle`]; everything else in a generated
//! simulation is the emitter's (`simulation.rs`). A kind flown by co-simulation (JSBSim) has no
//! model to render and is not listed.

use hac_dsl::spec::Spec;
use hac_emit_kit::SimulatedVehicle;

use super::EmitError;

/// Every kind with a generated simulation.
pub static SIMULATED: &[&dyn SimulatedVehicle] = &[&hac_ghv::emit::Ghv];

/// The kind of `spec`'s vehicle block (`shown`: the spec's name for messages), or why its
/// simulation cannot be generated.
pub(super) fn simulated(
    shown: &str,
    spec: &Spec,
) -> Result<&'static dyn SimulatedVehicle, EmitError> {
    let Some(v) = &spec.vehicle else {
        return Err(EmitError::Simulation {
            message: format!(
                "`{shown}` has no `vehicle` block: the specialised simulation flies the \
                 nonlinear vehicle model"
            ),
        });
    };
    SIMULATED
        .iter()
        .copied()
        .find(|k| k.kind() == v.name)
        .ok_or_else(|| EmitError::Simulation {
            message: format!(
                "vehicle {} has no generated simulation (kinds that have one: {}); `hac run` \
                 flies it through the generic engine",
                v.name,
                SIMULATED
                    .iter()
                    .map(|k| k.kind())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })
}
