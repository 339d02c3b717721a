//! The seam between the generated simulation and a vehicle's model.
//!
//! The emitter (`hac-codegen`) renders everything a scenario does that the generic engine does
//! (`hac_runtime::sim::Scenario::run`: events, bounds, the controllers, the log, RK4 over a
//! sample with `u` held). What it does not know is the vehicle: a kind renders its model as the
//! items of the generated `plant` module, reads the loops' design states out of the plant state,
//! and applies its physical uncertainty events. The code it renders must repeat the kind's
//! runtime [`Plant`] operation for operation, because the generated simulation is tested to be
//! bit-identical to the engine flying that plant.
//!
//! Adding a kind: implement [`SimulatedVehicle`] in the vehicle's crate and add it to the
//! emitter's list (`hac_codegen::emit::vehicles`); docs/vehicles.md has the whole recipe.

use hac_dsl::spec::Spec;
use hac_runtime::sim::Plant;
use proc_macro2::TokenStream;

/// A vehicle kind whose simulation hac can generate.
pub trait SimulatedVehicle: Sync {
    /// The block's name that selects it (`vehicle ghv { ... }`).
    fn kind(&self) -> &'static str;
    /// The spec's vehicle, built as the runtime builds it, ready to be rendered. The error is a
    /// sentence on why the model cannot be built.
    fn build(&self, spec: &Spec) -> Result<Box<dyn PlantCode>, String>;
}

/// One spec's vehicle, built, as the generated simulation renders it.
///
/// The generated `plant` module holds [`PlantCode::items`] and the emitter's own `advance`
/// (RK4), so the items must define, with these names and types:
///
/// - `pub const NX: usize` and `pub const NU: usize`: the plant's [`Plant::state_len`] and
///   [`Plant::input_len`];
/// - `pub const STATE_NAMES: [&str; NX]` and `pub const INITIAL: [f64; NX]`: its
///   [`Plant::state_names`] and [`Plant::initial_state`];
/// - a type `Uncertainty` (`Copy`) with `pub const NOMINAL: Uncertainty`: the physical
///   uncertainty in effect, which [`PlantCode::physical`]'s statements change;
/// - `pub fn derivative(x: &[f64; NX], u: &[f64; NU], unc: &Uncertainty) -> [f64; NX]`:
///   [`Plant::derivative`].
pub trait PlantCode {
    /// The runtime plant these items render: the emitter takes its sizes and its fastest mode
    /// (the RK4 substeps the engine would take) from it.
    fn plant(&self) -> &dyn Plant;
    /// One line for the module's doc comment: what model this is.
    fn about(&self) -> String;
    /// The items of the `plant` module (see the trait's docs).
    fn items(&self) -> TokenStream;
    /// Loop `subsystem`'s design states (inner `x_p`, outer `x_g`) as expressions of the plant
    /// state `x: [f64; pl::NX]`, `pl` being the `plant` module, as the runtime's
    /// `Plant::design_states` forms them; fewer than the loop has are padded with zeros.
    fn design_states(&self, subsystem: usize) -> Option<(Vec<TokenStream>, Vec<TokenStream>)>;
    /// The statements of a physical uncertainty event setting parameter `name` to `value` in
    /// `unc: pl::Uncertainty`, refused (with the runtime plant's reason) where the plant
    /// refuses it.
    fn physical(&self, name: &str, value: f64) -> Result<TokenStream, String>;
}
