//! Laws executed in another precision standing in for the engine's controllers
//! ([`hac_runtime::sim::LoopLaw`]): a scenario flown with them goes through the very engine,
//! plant, events and switches that `hac sim` uses, so that a single-precision flight can be
//! compared with the `f64` one on every shipped scenario, nonlinear vehicles included (issue 18
//! item 3), not only on the design-model check flight of `emit::precision`.
//!
//! [`Eval`] computes the generated controllers' numbers bit for bit in `T`, so a flight with
//! `StandIn<f32>` is the flight of the generated `f32` controllers (Rust or C).

use hac_dsl::spec::{Scenario, Spec};
use hac_runtime::controller::{Controller, Output, StepError};
use hac_runtime::fixed::Real;
use hac_runtime::sim::{LoopLaw, StepInput};
use hac_synth::SubsystemDesign;
use nalgebra::DVector;

use super::eval::{Eval, Refused};
use super::Law;
use crate::bridge::scenario::limiter_of;
use crate::emit::EmitError;

/// Every subsystem's law of `spec` in its single-precision realisation (the delta form, as the
/// `f32` targets write it), in the spec's order.
pub fn f32_laws(spec: &Spec, designs: &[SubsystemDesign]) -> Result<Vec<Law>, EmitError> {
    spec.subsystems
        .iter()
        .zip(designs)
        .map(|(sub, d)| {
            super::read(sub, d)?
                .delta_form()
                .map_err(|message| EmitError::Internal {
                    message: format!("subsystem `{}`: delta form: {message}", sub.name),
                })
        })
        .collect()
}

/// One law per loop, in `T`, each with the limiter its scenario selects.
pub struct StandIn<'a, T: Real> {
    loops: Vec<(Eval<'a, T>, Option<usize>)>,
}

impl<'a, T: Real + Into<f64>> StandIn<'a, T> {
    /// The laws (one per subsystem of `spec`, in its order) standing in for scenario `sc`'s
    /// loops, each with the limiter the engine's loop gets (the one `sc` names, or the only one
    /// an event switches on).
    pub fn new(laws: &'a [Law], spec: &Spec, sc: &Scenario) -> Result<Self, EmitError> {
        let loops = laws
            .iter()
            .zip(&spec.subsystems)
            .enumerate()
            .map(|(i, (law, sub))| {
                let name = limiter_of(sc, i, sub).map_err(|e| EmitError::Internal {
                    message: e.to_string(),
                })?;
                let limiter = match name {
                    None => None,
                    Some(n) => Some(law.limiters.iter().position(|l| l.name == n).ok_or_else(
                        || EmitError::Internal {
                            message: format!(
                                "subsystem `{}`: the law has no limiter `{n}`",
                                sub.name
                            ),
                        },
                    )?),
                };
                Ok((Eval::new(law), limiter))
            })
            .collect::<Result<_, _>>()?;
        Ok(StandIn { loops })
    }

    /// The law standing in for loop `index`, whose state (`z`, `theta`) a caller may inspect
    /// or perturb between steps (a sensitivity study, `tests/f32_flights.rs`).
    pub fn law_mut(&mut self, index: usize) -> &mut Eval<'a, T> {
        &mut self.loops[index].0
    }
}

impl<T: Real + Into<f64>> LoopLaw for StandIn<'_, T> {
    fn start(&mut self, index: usize, _: &Controller) {
        let (e, _) = &mut self.loops[index];
        *e = Eval::new(e.law());
    }

    fn step(
        &mut self,
        index: usize,
        controller: &mut Controller,
        input: &StepInput,
    ) -> Result<Output, StepError> {
        let (e, limiter) = &mut self.loops[index];
        e.adaptation = controller.adaptation();
        e.robust = controller.robust();
        e.outer_on = controller.outer_loop_closed();
        e.limiter = limiter.filter(|_| controller.limiter_on());
        let t = |v: &[f64]| v.iter().map(|x| T::from_f64(*x)).collect::<Vec<T>>();
        let mut cmd = t(input.command);
        cmd.resize(cmd.len().max(e.law().sizes.nc), T::ZERO);
        let (y_p, z_p, y_g) = (t(input.y_p), t(input.z_p), t(input.y_g));
        let s = match e.step(&y_p, &z_p, &y_g, &cmd) {
            Ok(s) => s,
            Err(Refused::StateNonFinite) => return Err(StepError::StateNonFinite),
            Err(why) => return Err(located(why, e.refused_at([&y_p, &z_p, &y_g, &cmd]))),
        };
        let f = |v: Vec<T>| DVector::from_iterator(v.len(), v.into_iter().map(Into::into));
        Ok(Output {
            u: f(s.u),
            u_cmd: f(s.u_cmd),
            r: f(s.r),
            z_p_cmd: f(s.z_p_cmd),
            z_g_cmd: s.z_g_cmd.map_or_else(|| DVector::zeros(0), f),
            gamma: s.gamma.into(),
            e_y: f(s.e_y),
        })
    }

    fn reference(&self, index: usize, controller: &Controller, out: &mut Vec<f64>) {
        let n_bar = controller.data().dims().n_bar();
        out.extend(self.loops[index].0.z[..n_bar].iter().map(|v| (*v).into()));
    }
}

/// A refused input as the engine's error, at the entry [`Eval::refused_at`] found.
fn located(why: Refused, at: Option<(usize, usize)>) -> StepError {
    const NAMES: [&str; 4] = ["y_p", "z_p", "y_g", "command"];
    // `refused_at` repeats the step's own checks, so it finds the entry whenever the step
    // refused an input; the first entry of `y_p` is only a fallback that is never taken.
    let (i, index) = at.unwrap_or((0, 0));
    let name = NAMES[i];
    match why {
        Refused::NonFinite => StepError::NonFinite { name, index },
        Refused::OutOfRange => StepError::OutOfRange { name, index },
        Refused::Sensor => StepError::Sensor { name, index },
        Refused::StateNonFinite => StepError::StateNonFinite,
    }
}
