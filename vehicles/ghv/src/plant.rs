//! The GHV-like model as a [`Plant`] the scenario engine flies: rigid body, actuators, allocation.
//!
//! Integrated state (21): the 12 rigid-body states of [`state`], the four surface positions
//! `[r_elv, l_elv, r_rud, l_rud]`, their four rates, and the throttle state.
//!
//! Inputs: the concatenation of the subsystems' inputs in spec order, each a perturbation about
//! trim of one entry of `U = [u_th, u_elv, u_ail, u_rud]` (4.9), matched by name (`throttle`,
//! `elevator`, `aileron`, `rudder`). The plant adds the trim U, drives the five actuators through
//! the right inverse of the allocation (`U_5 = M'(MM')^-1 U`, Sec. 4.2.2) and feeds the
//! aerodynamics with `U = M U_5` of the actuator outputs, so a limited or lagging surface shows
//! in the loads as it would on the vehicle.
//!
//! Design states: each subsystem's named states (`V`, `alpha`, `q`, `theta`, `h`, `beta`, `p`, `r`,
//! `phi`, `psi`, ...) as perturbations about the trim, in the spec's base units (heading wrapped to
//! (-pi, pi]).

use nalgebra::{DMatrix, SMatrix};

use super::actuators::{surface_derivative, surface_output, throttle_derivative};
use super::model::{state, GhvModel, Uncertainty, INPUT_NAMES};
use hac_runtime::sim::{Plant, PlantError, PlantEvent};

/// Index of the first surface position state.
pub const SURFACE_POS: usize = state::N;
/// Index of the first surface rate state.
pub const SURFACE_RATE: usize = state::N + 4;
/// Index of the throttle state.
pub const THROTTLE: usize = state::N + 8;
/// Number of integrated states.
pub const STATE_LEN: usize = state::N + 9;
/// Names of the four surfaces (U_5 after the throttle).
pub const SURFACE_NAMES: [&str; 4] = ["r_elv", "l_elv", "r_rud", "l_rud"];

/// What the plant needs to know of one subsystem of the spec: the names of its design states and
/// inputs (in spec order).
#[derive(Clone, Debug, PartialEq)]
pub struct SubsystemSignals {
    /// Subsystem name (for errors).
    pub name: String,
    /// Inner design states x_p.
    pub inner_states: Vec<String>,
    /// Outer design states x_g.
    pub outer_states: Vec<String>,
    /// Inputs u.
    pub inputs: Vec<String>,
}

#[derive(Clone, Debug, PartialEq)]
struct SubMap {
    inner: Vec<usize>,
    outer: Vec<usize>,
}

/// The GHV-like vehicle with actuators, flown by the scenario engine.
#[derive(Clone, Debug, PartialEq)]
pub struct GhvPlant {
    model: GhvModel,
    subs: Vec<SubMap>,
    /// Plant input k drives U[input_map[k]].
    input_map: Vec<usize>,
    /// Allocation M (4 x 5) and its right inverse (5 x 4).
    allocation: SMatrix<f64, 4, 5>,
    right_inverse: SMatrix<f64, 5, 4>,
    initial: Vec<f64>,
}

fn state_index(name: &str) -> Option<usize> {
    state::NAMES.iter().position(|n| *n == name)
}

impl GhvPlant {
    /// Build the plant for the given subsystems. Errors name an unknown state or input, an input
    /// driven by two subsystems, or a singular allocation.
    pub fn new(model: GhvModel, subsystems: &[SubsystemSignals]) -> Result<GhvPlant, PlantError> {
        let mut subs = Vec::new();
        let mut input_map = Vec::new();
        for s in subsystems {
            let find = |n: &String| {
                state_index(n).ok_or_else(|| {
                    PlantError(format!(
                        "subsystem `{}`: the GHV model has no state `{n}` (it has {})",
                        s.name,
                        state::NAMES.join(", ")
                    ))
                })
            };
            let inner = s
                .inner_states
                .iter()
                .map(find)
                .collect::<Result<Vec<_>, _>>()?;
            let outer = s
                .outer_states
                .iter()
                .map(find)
                .collect::<Result<Vec<_>, _>>()?;
            for i in &s.inputs {
                let k = INPUT_NAMES.iter().position(|n| n == i).ok_or_else(|| {
                    PlantError(format!(
                        "subsystem `{}`: the GHV model has no input `{i}` (it has {})",
                        s.name,
                        INPUT_NAMES.join(", ")
                    ))
                })?;
                if input_map.contains(&k) {
                    return Err(PlantError(format!(
                        "subsystem `{}`: input `{i}` is already driven by another subsystem",
                        s.name
                    )));
                }
                input_map.push(k);
            }
            subs.push(SubMap { inner, outer });
        }
        let m = &model.data.allocation;
        let allocation = SMatrix::<f64, 4, 5>::from_fn(|i, j| m[i][j]);
        let mmt = allocation * allocation.transpose();
        let inv = mmt
            .try_inverse()
            .ok_or_else(|| PlantError("vehicle `allocation`: M M' is singular".into()))?;
        let right_inverse = allocation.transpose() * inv;
        let mut plant = GhvPlant {
            model,
            subs,
            input_map,
            allocation,
            right_inverse,
            initial: Vec::new(),
        };
        let mut x0 = vec![0.0; STATE_LEN];
        x0[..state::N].copy_from_slice(&plant.model.trim_state);
        let u5 = plant.right_inverse * nalgebra::Vector4::from(plant.model.trim_input);
        x0[SURFACE_POS..SURFACE_POS + 4].copy_from_slice(&u5.as_slice()[1..]);
        x0[THROTTLE] = u5[0];
        plant.initial = x0;
        Ok(plant)
    }

    /// The underlying model (trim, data, uncertainty in effect).
    pub fn model(&self) -> &GhvModel {
        &self.model
    }

    /// Allocation M (4 x 5) and its right inverse M'(MM')^-1 (5 x 4), as the plant applies them
    /// (read-only, for code generators that fold them).
    pub fn allocation_matrices(&self) -> (&SMatrix<f64, 4, 5>, &SMatrix<f64, 5, 4>) {
        (&self.allocation, &self.right_inverse)
    }

    /// Plant input k drives `U[input_map()[k]]`.
    pub fn input_map(&self) -> &[usize] {
        &self.input_map
    }

    /// Rigid-body state indices of subsystem `sub`'s inner and outer design states.
    pub fn design_state_indices(&self, sub: usize) -> Option<(&[usize], &[usize])> {
        self.subs
            .get(sub)
            .map(|s| (s.inner.as_slice(), s.outer.as_slice()))
    }

    /// The commanded U (trim plus the plant inputs).
    pub fn commanded_u(&self, u: &[f64]) -> [f64; 4] {
        let mut uc = self.model.trim_input;
        for (k, &idx) in self.input_map.iter().enumerate() {
            uc[idx] += u.get(k).copied().unwrap_or(0.0);
        }
        uc
    }

    /// The U the aerodynamics sees: allocation of the actuator outputs.
    pub fn effective_u(&self, x: &[f64]) -> [f64; 4] {
        let a = &self.model.data.actuators;
        let mut u5 = nalgebra::Vector5::zeros();
        u5[0] = x[THROTTLE];
        for i in 0..4 {
            u5[1 + i] = surface_output(a, x[SURFACE_POS + i]);
        }
        let u = self.allocation * u5;
        [u[0], u[1], u[2], u[3]]
    }

    /// The linearisation of the whole plant (rigid body, actuators, allocation) in its own
    /// coordinates, for analyses that include the actuators.
    pub fn linearise_full(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = STATE_LEN;
        let m = self.input_len();
        let x0 = self.initial.clone();
        let u0 = vec![0.0; m];
        let f = |x: &[f64], u: &[f64]| {
            let mut dx = vec![0.0; n];
            self.derivative(x, u, &mut dx);
            dx
        };
        let mut a = DMatrix::zeros(n, n);
        for j in 0..n {
            let h = 1e-6 * x0[j].abs().max(1.0);
            let (mut xp, mut xm) = (x0.clone(), x0.clone());
            xp[j] += h;
            xm[j] -= h;
            let (fp, fm) = (f(&xp, &u0), f(&xm, &u0));
            for i in 0..n {
                a[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        let mut b = DMatrix::zeros(n, m);
        for j in 0..m {
            let (mut up, mut um) = (u0.clone(), u0.clone());
            up[j] += 1e-6;
            um[j] -= 1e-6;
            let (fp, fm) = (f(&x0, &up), f(&x0, &um));
            for i in 0..n {
                b[(i, j)] = (fp[i] - fm[i]) / 2e-6;
            }
        }
        (a, b)
    }
}

fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a - t * (a / t).round();
    if w <= -std::f64::consts::PI {
        w + t
    } else {
        w
    }
}

impl Plant for GhvPlant {
    fn state_len(&self) -> usize {
        STATE_LEN
    }

    fn state_names(&self) -> Vec<String> {
        let mut v: Vec<String> = state::NAMES.iter().map(|s| s.to_string()).collect();
        v.extend(SURFACE_NAMES.iter().map(|s| format!("surface.{s}")));
        v.extend(SURFACE_NAMES.iter().map(|s| format!("surface_rate.{s}")));
        v.push("throttle".into());
        v
    }

    fn initial_state(&self) -> Vec<f64> {
        self.initial.clone()
    }

    /// The surfaces' deflections and rates (radians inside) in degrees, as Table 4.4 gives
    /// their limits.
    fn state_unit(&self, i: usize) -> Option<(String, f64)> {
        let deg = 180.0 / std::f64::consts::PI;
        if (SURFACE_POS..SURFACE_POS + 4).contains(&i) {
            Some(("deg".into(), deg))
        } else if (SURFACE_RATE..SURFACE_RATE + 4).contains(&i) {
            Some(("deg/s".into(), deg))
        } else {
            None
        }
    }

    fn input_len(&self) -> usize {
        self.input_map.len()
    }

    fn derivative(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let d = &self.model.data;
        let uc = self.commanded_u(u);
        let u5 = self.right_inverse * nalgebra::Vector4::from(uc);
        dx[THROTTLE] = throttle_derivative(d.throttle_omega, x[THROTTLE], u5[0]);
        for i in 0..4 {
            let [dp, dr] = surface_derivative(
                &d.actuators,
                x[SURFACE_POS + i],
                x[SURFACE_RATE + i],
                u5[1 + i],
            );
            dx[SURFACE_POS + i] = dp;
            dx[SURFACE_RATE + i] = dr;
        }
        let ue = self.effective_u(x);
        let rigid = self.model.derivative(&x[..state::N], &ue);
        dx[..state::N].copy_from_slice(&rigid);
    }

    fn design_states(&self, x: &[f64], sub: usize, x_p: &mut [f64], x_g: &mut [f64]) {
        let Some(s) = self.subs.get(sub) else {
            return;
        };
        let pert = |i: usize| {
            let d = x[i] - self.model.trim_state[i];
            if i == state::PSI {
                wrap_pi(d)
            } else {
                d
            }
        };
        for (o, &i) in x_p.iter_mut().zip(&s.inner) {
            *o = pert(i);
        }
        for (o, &i) in x_g.iter_mut().zip(&s.outer) {
            *o = pert(i);
        }
    }

    fn apply(&mut self, event: &PlantEvent) -> Result<(), PlantError> {
        match event {
            PlantEvent::LinearUncertainty { .. } => Err(PlantError(
                "the nonlinear GHV model takes physical uncertainty cases (surface_effectiveness, \
                 cg_shift_aft, roll_moment_scale, cl_beta_scale), not a linear Lambda / Psi_p"
                    .into(),
            )),
            PlantEvent::Physical(changes) => {
                let mut u: Uncertainty = self.model.uncertainty;
                for (name, v) in changes {
                    u.set(name, *v).map_err(PlantError)?;
                }
                self.model.uncertainty = u;
                Ok(())
            }
        }
    }
}
