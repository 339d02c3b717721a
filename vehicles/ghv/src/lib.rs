//! A GHV-LIKE nonlinear evaluation model (thesis Ch. 4), NOT the AFRL Generic Hypersonic Vehicle.
//!
//! The AFRL aerodynamic/propulsion tables and inertias are not public (DESIGN.md section 4,
//! THESIS-NOTES D). This model has the thesis's structure: the 12-state rigid-body equations
//! (4.1)-(4.6) over a spherical rotating Earth ([`model`]), the 1976 standard atmosphere
//! ([`atmosphere`]), second-order rate- and position-limited surface actuators and a first-order
//! throttle ([`actuators`]), the allocation of Sec. 4.2.2 ([`plant`]). Its forces and moments come
//! from a dimensional-derivative deck anchored at the Table 4.5 trim and scaled with dynamic
//! pressure ([`data::Deck`]), with numbers chosen in `specs/ghv.spec` so that the linearisation
//! at trim ([`linearise`]) reproduces Appendix A's inner-loop matrices. [`trim`] anchors and
//! trims, [`modal`] is the modal analysis of Sec. 4.3.2, [`analyze`] the report of all three.
//!
//! Every number comes from [`data::VehicleData`], which [`spec`] fills from the spec's
//! `vehicle ghv { ... }` block: nothing about the vehicle is a constant here.
//!
//! This crate is the GHV vehicle kind behind hac's vehicle seam (docs/vehicles.md): the model,
//! its trim, linearisation and modal analysis, the [`hac_runtime::sim::Plant`] the scenario
//! engine flies, and the reading of its spec block. hac registers it in `src/vehicle.rs`, and
//! `emit` (feature `emit`) renders its model for the generated simulation, registered in
//! `hac_codegen`'s `emit::vehicles`; the generated code names this crate as `::hac_ghv`.

pub mod actuators;
pub mod analyze;
pub mod atmosphere;
pub mod data;
#[cfg(feature = "emit")]
pub mod emit;
pub mod linearise;
pub mod modal;
pub mod model;
pub mod plant;
pub mod spec;
pub mod trim;

pub use data::{ActuatorData, Deck, Earth, Inertia, TrimData, Units, VehicleData};
pub use linearise::Linearisation;
pub use modal::{modal_analysis, ModalAnalysis, ModalError, Mode, ModeKind};
pub use model::{state, GhvModel, ModelError, Uncertainty, INPUT_NAMES};
pub use plant::{GhvPlant, SubsystemSignals};
pub use trim::{TrimError, TrimGuess, TrimSolution};

/// The truncated state (4.10) the thesis's modal analysis uses, in the order of (4.15): heading
/// and position dropped ("insignificant", Sec. 4.3).
pub const MODAL_STATES: [usize; 9] = [
    state::V,
    state::ALPHA,
    state::Q,
    state::THETA,
    state::H,
    state::BETA,
    state::P,
    state::R,
    state::PHI,
];

impl GhvModel {
    /// Modal analysis (Sec. 4.3.2) of the linearisation at trim on the truncated state (4.10).
    pub fn modal_analysis(&self) -> Result<ModalAnalysis, ModalError> {
        let lin = self.linearise_at_trim();
        let a = lin.a_block(&MODAL_STATES, &MODAL_STATES);
        let names: Vec<&str> = MODAL_STATES.iter().map(|&i| state::NAMES[i]).collect();
        modal_analysis(&a, &names)
    }
}

#[cfg(test)]
mod tests;
