//! The plant a scenario flies: anything that integrates `x' = f(x, u)` and can report, for each
//! controlled subsystem, the perturbation of that subsystem's design states about its operating
//! point. The linear design model (1.6) and every vehicle crate's model implement [`Plant`]; the
//! scenario engine knows none of them.

use nalgebra::DMatrix;

/// A change of the plant switched on in flight by a scenario event.
#[derive(Clone, Debug, PartialEq)]
pub enum PlantEvent {
    /// Linear model (1.6): `Lambda` (m x m) and `Psi_p` (n_p x m) of one subsystem.
    LinearUncertainty {
        /// Subsystem index (spec order).
        subsystem: usize,
        /// Control effectiveness Lambda.
        lambda: DMatrix<f64>,
        /// Matched uncertainty Psi_p.
        psi_p: DMatrix<f64>,
    },
    /// Nonlinear model: changes of the vehicle itself, each a parameter the vehicle declares
    /// (by name) set to a value in base units; a parameter not named is unchanged. The GHV's
    /// are the cases of thesis Sec. 4.6 (`surface_effectiveness`, `cg_shift_aft`, ...), a
    /// JSBSim aircraft's its own. A plant refuses a name it does not have.
    Physical(Vec<(String, f64)>),
}

/// Why a plant refused an event or a configuration.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PlantError(pub String);

/// How the engine advances a plant over one controller sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integration {
    /// The engine integrates [`Plant::derivative`] by RK4 with `u` held.
    Rk4,
    /// The plant advances itself ([`Plant::advance`]): a co-simulated model that integrates
    /// its own equations with its own integrators (JSBSim), whose derivative the engine cannot
    /// evaluate at states of its choosing. RK4 substeps and the stiffness check do not apply.
    Own,
}

/// A plant flown by the scenario engine.
///
/// Inputs: the concatenation of every subsystem's `u` in spec order (the plant does the
/// allocation, if any). States: whatever the plant integrates (physical states, actuator states);
/// the engine integrates them by RK4 with `u` held over a controller sample.
pub trait Plant {
    /// Number of integrated states.
    fn state_len(&self) -> usize;
    /// Names of the integrated states (for traces), `state_len()` of them.
    fn state_names(&self) -> Vec<String>;
    /// The display unit of state `i` as (unit, display value per base value), for the states
    /// the spec does not name (a vehicle's own, such as its surface deflections), so figures
    /// and reports show them in the units their readers expect. `None`: the spec's, or base.
    fn state_unit(&self, i: usize) -> Option<(String, f64)> {
        let _ = i;
        None
    }
    /// The state at t = 0 (the trim, for a nonlinear plant; zero for the linear model).
    fn initial_state(&self) -> Vec<f64>;
    /// Number of inputs (sum of the subsystems' m).
    fn input_len(&self) -> usize;
    /// `dx = f(x, u)`. A plant that advances itself ([`Integration::Own`]) is never asked.
    fn derivative(&self, x: &[f64], u: &[f64], dx: &mut [f64]);
    /// Who integrates this plant: the engine by RK4 (the default), or the plant itself.
    fn integration(&self) -> Integration {
        Integration::Rk4
    }
    /// Advance `x` over `dt` with `u` held, for a plant that integrates itself
    /// ([`Integration::Own`]). An error (the co-simulation failed, not the flight) stops the
    /// run as a set-up error; a flight that diverges shows it in `x` (non-finite values).
    fn advance(&mut self, x: &mut [f64], u: &[f64], dt: f64) -> Result<(), PlantError> {
        let _ = (x, u, dt);
        Err(PlantError(
            "this plant is integrated by the engine (RK4) and does not advance itself".into(),
        ))
    }
    /// The inputs the plant's dynamics see at `x` with the command `u` held (`input_len()` of
    /// them, like `u`), which actuators make differ from `u`: a trace logs both, so that a
    /// reader sees what the controller asked for and what it got. The default is `u` itself: a
    /// plant whose actuators are its own states (the GHV's surfaces) names them as states.
    fn achieved_inputs(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        let _ = x;
        out.copy_from_slice(u);
    }
    /// Design-state perturbations of subsystem `sub` at `x`: `x_p` (inner states, spec order) and
    /// `x_g` (outer states), in the spec's base units, from which the engine forms
    /// `y_p = C_p x_p`, `z_p = C_pz x_p + D_pz u`, `y_g = C_g x_g`.
    fn design_states(&self, x: &[f64], sub: usize, x_p: &mut [f64], x_g: &mut [f64]);
    /// Set one design-state perturbation in the state `x` (a scenario's `initial` values). The
    /// default refuses: a plant supports it only where a design state maps to one of its states.
    fn set_design_state(
        &self,
        x: &mut [f64],
        sub: usize,
        outer: bool,
        index: usize,
        value: f64,
    ) -> Result<(), PlantError> {
        let _ = (x, value);
        Err(PlantError(format!(
            "this plant cannot set {} state {index} of subsystem {sub} initially",
            if outer { "outer" } else { "inner" }
        )))
    }
    /// Apply an event. A plant that cannot represent it (a physical case on the linear model)
    /// returns an error naming it.
    fn apply(&mut self, event: &PlantEvent) -> Result<(), PlantError>;
}
