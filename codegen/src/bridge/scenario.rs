//! A spec's scenario as the runtime's scenario engine flies it: one-way bridge from the spec and
//! its certified designs to `hac_runtime::sim` (the runtime knows nothing of specs).
//!
//! Which loops are closed follows the spec language: commanding an inner regulated output of a
//! subsystem that has an outer loop runs it with the outer loop open; otherwise the outer loop is
//! closed and its regulated outputs are the command slots. Uncommanded slots hold zero (trim).

use std::collections::HashMap;

use hac_dsl::spec::{EventAction, Loop as SpecLoop, Model, Scenario, Spec, StateRef, Subsystem};
use hac_runtime::controller::Controller;
use hac_runtime::sim::{
    Action, Actuator, ActuatorModel, Band, Bound, Event, LinearPlant, LinearSubsystem, Loop,
    LoopNames, PlantError, PlantEvent, Scenario as SimScenario,
};
use nalgebra::DMatrix;

use crate::bridge::controller::{controller_data, BridgeError};
use hac_synth::SubsystemDesign;

/// Why a scenario cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The controller data of a subsystem was refused.
    #[error("scenario `{scenario}`, subsystem `{subsystem}`: {source}")]
    Controller {
        /// Scenario.
        scenario: String,
        /// Subsystem.
        subsystem: String,
        /// Cause.
        source: BridgeError,
    },
    /// A limiter event names a subsystem whose limiter is ambiguous.
    #[error("scenario `{scenario}`: `limiter on` for subsystem `{subsystem}`, which has {count} limiters: name one with `limiter = NAME`")]
    AmbiguousLimiter {
        /// Scenario.
        scenario: String,
        /// Subsystem.
        subsystem: String,
        /// How many it has.
        count: usize,
    },
    /// The plant could not be built.
    #[error("{0}")]
    Plant(#[from] PlantError),
}

/// The linear design model (1.6) of every subsystem; `coupled = false` drops B_gd x_g.
pub fn linear_plant(spec: &Spec, coupled: bool) -> Result<LinearPlant, PlantError> {
    let subs = spec
        .subsystems
        .iter()
        .map(|s| {
            let np = s.plant.b_p.nrows();
            let names = |v: &[hac_dsl::spec::Signal]| v.iter().map(|x| x.name.clone()).collect();
            let (a_g, b_gp, b_gd) = match &s.plant.outer {
                Some(o) if coupled => (o.a_g.clone(), o.b_gp.clone(), o.b_gd.clone()),
                Some(o) => (
                    o.a_g.clone(),
                    o.b_gp.clone(),
                    DMatrix::zeros(np, o.a_g.nrows()),
                ),
                None => (
                    DMatrix::zeros(0, 0),
                    DMatrix::zeros(0, np),
                    DMatrix::zeros(np, 0),
                ),
            };
            LinearSubsystem {
                name: s.name.clone(),
                inner_states: names(&s.inner_states),
                outer_states: names(&s.outer_states),
                a_p: s.plant.a_p.clone(),
                b_p: s.plant.b_p.clone(),
                a_g,
                b_gp,
                b_gd,
                inputs: names(&s.inputs),
                actuators: s.actuators.iter().map(actuator).collect(),
            }
        })
        .collect();
    LinearPlant::new(subs)
}

/// A spec's actuator as the linear plant flies it (the runtime knows nothing of specs).
pub fn actuator(a: &hac_dsl::spec::Actuator) -> Actuator {
    use hac_dsl::spec::ActuatorModel as M;
    Actuator {
        min: a.min,
        max: a.max,
        rate: a.rate,
        model: match a.model {
            M::Ideal => ActuatorModel::Ideal,
            M::FirstOrder { bandwidth } => ActuatorModel::FirstOrder { bandwidth },
            M::SecondOrder { bandwidth, damping } => {
                ActuatorModel::SecondOrder { bandwidth, damping }
            }
        },
    }
}

/// Does the linear plant of this scenario make anything of subsystem `sub`'s inputs but the
/// commands themselves? (Only then does its trace log the achieved inputs.) The nonlinear model
/// has actuators of its own, logged as its states.
fn logs_achieved(sc: &Scenario, sub: &Subsystem) -> bool {
    is_linear(sc) && sub.actuators.iter().any(|a| actuator(a).acts())
}

/// Does the controller of `sub` limit its output (an `actuator` block with a position or rate
/// limit)? Only then can `u_cmd` differ from `u`, and the trace logs it.
fn limits_output(sub: &Subsystem) -> bool {
    sub.actuators
        .iter()
        .any(|a| a.min.is_finite() || a.max.is_finite() || a.rate.is_finite())
}

/// Display units of every named state and input of the spec: name -> (unit text, per base).
pub fn display_units(spec: &Spec) -> HashMap<String, (String, f64)> {
    let mut out = HashMap::new();
    for s in &spec.subsystems {
        for sig in s
            .inner_states
            .iter()
            .chain(&s.outer_states)
            .chain(&s.inputs)
        {
            if let Some(d) = &sig.display {
                out.insert(sig.name.clone(), (d.text.clone(), d.per_base));
            }
        }
        // The linear plant's actuator states and the traces' achieved inputs, in the unit of
        // their input.
        for sig in &s.inputs {
            if let Some(d) = &sig.display {
                let name = format!("{}.{}", s.name, sig.name);
                for what in ["position", "actual"] {
                    out.insert(format!("{name}.{what}"), (d.text.clone(), d.per_base));
                }
                out.insert(
                    format!("{name}.rate"),
                    (format!("{}/s", d.text), d.per_base),
                );
            }
        }
    }
    out
}

/// Does a limiter event switch a limiter on for subsystem `i`?
fn limiter_switched_on(sc: &Scenario, i: usize) -> bool {
    sc.events.iter().any(|e| {
        matches!(e.action, EventAction::Limiter { on: true, subsystem } if subsystem.is_none_or(|s| s == i))
    })
}

/// The limiter whose data loop `i` of `sc` carries: the one the scenario names, or the
/// subsystem's only limiter when an event switches a limiter on later.
pub fn limiter_of(
    sc: &Scenario,
    i: usize,
    sub: &Subsystem,
) -> Result<Option<String>, ScenarioError> {
    let named = sc
        .limiter
        .as_ref()
        .filter(|(s, _)| *s == i)
        .map(|(_, n)| n.clone());
    Ok(match named {
        Some(n) => Some(n),
        None if limiter_switched_on(sc, i) => match sub.limiters.as_slice() {
            [] => None,
            [one] => Some(one.name.clone()),
            many => {
                return Err(ScenarioError::AmbiguousLimiter {
                    scenario: sc.name.clone(),
                    subsystem: sub.name.clone(),
                    count: many.len(),
                })
            }
        },
        None => None,
    })
}

/// The scenario's loops, events, bounds and initial values, and the trace names of each loop.
/// `designs` are the certified designs of `spec.subsystems`, in order.
pub fn scenario(
    spec: &Spec,
    designs: &[SubsystemDesign],
    sc: &Scenario,
) -> Result<(SimScenario, Vec<LoopNames>), ScenarioError> {
    let mut loops = Vec::new();
    let mut names = Vec::new();
    for (i, (sub, d)) in spec.subsystems.iter().zip(designs).enumerate() {
        let (lp, ln) = one_loop(sc, i, sub, d)?;
        loops.push(lp);
        names.push(ln);
    }
    let events = sc
        .events
        .iter()
        .map(|e| {
            let (action, label) = match &e.action {
                EventAction::LinearUncertainty {
                    subsystem,
                    lambda,
                    psi_p,
                } => (
                    Action::Plant(PlantEvent::LinearUncertainty {
                        subsystem: *subsystem,
                        lambda: lambda.clone(),
                        psi_p: psi_p.clone(),
                    }),
                    "uncertainty".to_string(),
                ),
                EventAction::PhysicalUncertainty(p) => (
                    Action::Plant(PlantEvent::Physical(
                        p.iter().map(|s| (s.key.clone(), s.value)).collect(),
                    )),
                    "uncertainty".to_string(),
                ),
                EventAction::Adaptation { on, subsystem } => (
                    Action::Adaptation {
                        target: *subsystem,
                        on: *on,
                    },
                    label_switch("adaptation", *on, *subsystem, spec),
                ),
                EventAction::Limiter { on, subsystem } => (
                    Action::Limiter {
                        target: *subsystem,
                        on: *on,
                    },
                    label_switch("limiter", *on, *subsystem, spec),
                ),
            };
            Event {
                time: e.time,
                action,
                label,
            }
        })
        .collect();
    let target = |t: &hac_dsl::spec::Target| match t.index {
        StateRef::Inner(k) => (t.subsystem, false, k),
        StateRef::Outer(k) => (t.subsystem, true, k),
    };
    let mut bounds: Vec<Bound> = sc
        .bounds
        .iter()
        .map(|(t, limit)| {
            let (subsystem, outer, index) = target(t);
            Bound {
                subsystem,
                outer,
                index,
                limit: *limit,
                name: t.name.clone(),
            }
        })
        .collect();
    // Every other design state gets the default bound explicitly, with its name, so that a
    // divergence names the state (`theta`) rather than its position ("inner state 0").
    for (li, sub) in spec.subsystems.iter().enumerate() {
        for (outer, states) in [(false, &sub.inner_states), (true, &sub.outer_states)] {
            for (index, st) in states.iter().enumerate() {
                let given = bounds
                    .iter()
                    .any(|b| b.subsystem == li && b.outer == outer && b.index == index);
                if !given {
                    bounds.push(Bound {
                        subsystem: li,
                        outer,
                        index,
                        limit: hac_runtime::sim::scenario::DEFAULT_BOUND,
                        name: st.name.clone(),
                    });
                }
            }
        }
    }
    let initial = sc
        .initial
        .iter()
        .map(|(t, v)| {
            let (s, o, k) = target(t);
            (s, o, k, *v)
        })
        .collect();
    Ok((
        SimScenario {
            name: sc.name.clone(),
            duration: sc.duration,
            substeps: sc.substeps,
            loops,
            events,
            bounds,
            initial,
        },
        names,
    ))
}

fn label_switch(what: &str, on: bool, sub: Option<usize>, spec: &Spec) -> String {
    let state = if on { "on" } else { "off" };
    match sub.and_then(|i| spec.subsystems.get(i)) {
        Some(s) if spec.subsystems.len() > 1 => format!("{what} {state} ({})", s.name),
        _ => format!("{what} {state}"),
    }
}

fn one_loop(
    sc: &Scenario,
    i: usize,
    sub: &Subsystem,
    d: &SubsystemDesign,
) -> Result<(Loop, LoopNames), ScenarioError> {
    let mine: Vec<_> = sc.commands.iter().filter(|c| c.subsystem == i).collect();
    let has_outer = d.outer.is_some();
    let outer_closed = has_outer && !mine.iter().any(|c| c.loop_ == SpecLoop::Inner);
    let limiter_name = limiter_of(sc, i, sub)?;
    let limiter_at_start = sc.limiter.as_ref().is_some_and(|(s, _)| *s == i);
    let err = |source| ScenarioError::Controller {
        scenario: sc.name.clone(),
        subsystem: sub.name.clone(),
        source,
    };
    // A scenario commanding an inner output flies the Sec. 2 law alone: the engine opens the
    // outer loop from `Loop::outer_closed` (see `Controller::set_outer_loop`).
    let data = controller_data(sub, d, limiter_name.as_deref()).map_err(err)?;
    // The limited states: the runtime limiter's indices into xbar_m, in the spec's order.
    let limited = match (
        limiter_name.as_deref().and_then(|n| sub.limiter(n)),
        data.limiter(),
    ) {
        (Some(ls), Some(l)) => l
            .limits
            .iter()
            .zip(&ls.limits)
            .map(|(lm, s)| (lm.index, s.state.clone()))
            .collect(),
        _ => Vec::new(),
    };
    let controller = Controller::new(data).map_err(|e| err(BridgeError::Data(e)))?;
    let (slot_loop, n_slots) = if outer_closed {
        (SpecLoop::Outer, sub.outer_regulated.len())
    } else {
        (SpecLoop::Inner, sub.regulated.len())
    };
    let mut commands = vec![None; n_slots];
    let mut command_names = vec![None; n_slots];
    for c in mine.iter().filter(|c| c.loop_ == slot_loop) {
        commands[c.output] = Some(c.signal.clone());
        command_names[c.output] = Some(c.name.clone());
    }
    // Without an outer-loop design nothing is measured or regulated of x_g (0 rows), but x_g is
    // still the plant's and bounded like any state (n_g columns). With one, y_g is measured
    // whether the loop is closed or open (open, the controller does not use it).
    let outer_rows = |pick: fn(&hac_dsl::spec::OuterPlant) -> &DMatrix<f64>| match &sub.plant.outer
    {
        Some(o) if has_outer => pick(o).clone(),
        Some(o) => DMatrix::zeros(0, o.a_g.nrows()),
        None => DMatrix::zeros(0, 0),
    };
    let (c_g, c_gz) = (outer_rows(|o| &o.c_g), outer_rows(|o| &o.c_gz));
    let lp = Loop {
        name: sub.name.clone(),
        controller,
        c_p: sub.plant.c_p.clone(),
        c_pz: sub.plant.c_pz.clone(),
        d_pz: sub.plant.d_pz.clone(),
        c_g,
        c_gz,
        outer_closed,
        commands,
        adaptation: sc.adaptation,
        robust: sc.robust,
        limiter: limiter_at_start && outer_closed,
    };
    let ln = LoopNames {
        subsystem: sub.name.clone(),
        inputs: sub.inputs.iter().map(|s| s.name.clone()).collect(),
        achieved: logs_achieved(sc, sub),
        commanded: limits_output(sub),
        regulated: sub.regulated.clone(),
        commands: command_names,
        slot_offset: if outer_closed { sub.regulated.len() } else { 0 },
        limiter: limiter_name.is_some() && outer_closed,
        limited,
    };
    Ok((lp, ln))
}

/// Is the scenario flown on the linear design model?
pub fn is_linear(sc: &Scenario) -> bool {
    matches!(sc.model, Model::Linear | Model::Uncoupled)
}

/// The limiter sets to shade in this scenario's plots: those of the limiter it flies with from
/// the start and of a subsystem's only limiter that an event switches on (as [`scenario`]
/// decides), about the operating point `x0` of each state (`states` names `x0`'s entries).
pub fn bands(spec: &Spec, sc: &Scenario, states: &[String], x0: &[f64]) -> Vec<Band> {
    let mut out = Vec::new();
    for (i, sub) in spec.subsystems.iter().enumerate() {
        let named = sc
            .limiter
            .as_ref()
            .filter(|(s, _)| *s == i)
            .and_then(|(_, n)| sub.limiter(n));
        let lim = match (named, sub.limiters.as_slice()) {
            (Some(l), _) => Some(l),
            (None, [only]) if limiter_switched_on(sc, i) => Some(only),
            _ => None,
        };
        for ls in lim.iter().flat_map(|l| &l.limits) {
            let centre = states
                .iter()
                .position(|s| *s == ls.state)
                .and_then(|k| x0.get(k).copied())
                .unwrap_or(0.0);
            out.push(Band {
                column: ls.state.clone(),
                centre,
                inside: ls.inside,
                outside: ls.outside,
            });
        }
    }
    out
}
