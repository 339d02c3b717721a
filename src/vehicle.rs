//! The vehicle seam: the spec's `vehicle KIND { ... }` block names which nonlinear evaluation
//! model a `model = nonlinear` scenario flies, and this module is the one place that knows the
//! kinds. Everything else (the flights, `hac check`, `hac analyze`, the report) asks here.
//!
//! A vehicle kind provides: a check of its block without running it (for `hac check`, with the
//! offending key to locate the error), the [`Plant`] the scenario engine flies (which names its
//! states, starts at its trim, advances or is integrated, maps the design states, and applies
//! the uncertainty events it can represent), and a text report of its trim. Adding a kind is one
//! module behind these three functions and one arm in each (docs/vehicles.md).

use hac_dsl::spec::{EventAction, Scenario, Spec, Vehicle};
use hac_ghv::spec as ghv;
use hac_runtime::sim::Plant;

use crate::jsbsim::vehicle::{self as jsbsim, ConfigError, JsbsimPlant};
use crate::jsbsim::JsbsimError;

/// The vehicle kinds, by the name a spec gives its `vehicle` block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Our GHV-like 6-DOF model with actuators (the `hac-ghv` crate), data in the block.
    Ghv,
    /// A JSBSim aircraft flown in JSBSim itself, in lockstep (`src/jsbsim`).
    Jsbsim,
}

/// Every kind, with what it is (for the error about an unknown kind).
pub const KINDS: [(&str, Kind, &str); 2] = [
    (
        "ghv",
        Kind::Ghv,
        "the GHV-like hypersonic model, its data in the block",
    ),
    (
        jsbsim::KIND,
        Kind::Jsbsim,
        "a JSBSim aircraft, flown in JSBSim in lockstep",
    ),
];

/// Why a vehicle cannot be checked or flown.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    #[error(
        "unknown vehicle kind `{name}`: the block's name says which model flies ({})",
        KINDS.map(|(n, _, w)| format!("`{n}`: {w}")).join("; ")
    )]
    UnknownKind { name: String },
    #[error(transparent)]
    Ghv(#[from] ghv::VehicleError),
    #[error(transparent)]
    JsbsimConfig(#[from] ConfigError),
    #[error(transparent)]
    Jsbsim(#[from] JsbsimError),
    /// A scenario asks the vehicle for what it cannot represent.
    #[error("scenario `{scenario}`: {why}")]
    Scenario { scenario: String, why: String },
    /// JSBSim refused a property of the block: where it is written, and JSBSim's reason.
    #[error("vehicle jsbsim: `{key}` (line {line}, column {col}): {reason}")]
    Property {
        key: String,
        line: usize,
        col: usize,
        reason: String,
    },
}

impl VehicleError {
    /// The dotted key the error is about, when it is about one (to locate it in the spec).
    pub fn key(&self) -> Option<&str> {
        match self {
            VehicleError::Ghv(e) => e.key(),
            VehicleError::JsbsimConfig(e) => Some(e.key()).filter(|k| *k != "vehicle"),
            _ => None,
        }
    }
}

/// The kind of a vehicle block.
pub fn kind(v: &Vehicle) -> Result<Kind, VehicleError> {
    KINDS
        .iter()
        .find(|(n, ..)| *n == v.name)
        .map(|(_, k, _)| *k)
        .ok_or_else(|| VehicleError::UnknownKind {
            name: v.name.clone(),
        })
}

/// [`check`] as a spec error located at the key (or the vehicle's name for a missing key), so
/// that a vehicle mistake reads like any other mistake in the spec. `path` and `src` are the
/// spec's name and text, for the location.
pub fn check_located(spec: &Spec, path: &str, src: &str) -> Result<(), hac_dsl::SpecErrors> {
    let Err(e) = check(spec) else {
        return Ok(());
    };
    let span = match (&spec.vehicle, e.key()) {
        (Some(v), Some(k)) => v.span_of(k),
        (Some(v), None) => v.span,
        (None, _) => hac_dsl::ast::Span::new(0, 0),
    };
    let err = hac_dsl::SpecError::new("hac::vehicle", span, e.to_string()).label("here");
    Err(hac_dsl::SpecErrors::new(path, src, vec![err]))
}

/// The controller sample of a spec (its first subsystem's; the engine refuses specs whose
/// subsystems differ), which a co-simulated vehicle is trimmed and stepped for.
pub fn sample(spec: &Spec) -> f64 {
    spec.subsystems
        .first()
        .map_or(1e-3, |s| 1.0 / s.design.rate_hz)
}

/// The block checked as its model reads it, without running the model (`hac check`).
pub fn check(spec: &Spec) -> Result<(), VehicleError> {
    let Some(v) = &spec.vehicle else {
        return Ok(());
    };
    match kind(v)? {
        Kind::Ghv => Ok(ghv::check_vehicle(spec)?),
        Kind::Jsbsim => {
            jsbsim::Config::of(spec)?;
            for sc in &spec.scenarios {
                for e in &sc.events {
                    if let EventAction::PhysicalUncertainty(p) = &e.action {
                        if p.roll_moment_scale.is_some() || p.cl_beta_scale.is_some() {
                            return Err(VehicleError::Scenario {
                                scenario: sc.name.clone(),
                                why: jsbsim::UNSUPPORTED.into(),
                            });
                        }
                    }
                }
            }
            Ok(())
        }
    }
}

/// The plant a `model = nonlinear` scenario `sc` flies, for controller samples of `dt` (a
/// co-simulated vehicle steps at an integer fraction of it).
pub fn plant(spec: &Spec, sc: &Scenario, dt: f64) -> Result<Box<dyn Plant>, VehicleError> {
    let v = spec.vehicle.as_ref().ok_or(ghv::VehicleError::NoVehicle)?;
    Ok(match kind(v)? {
        Kind::Ghv => Box::new(ghv::ghv_plant(spec)?),
        Kind::Jsbsim => {
            let config = jsbsim::Config::of(spec)?;
            let physical = sc
                .events
                .iter()
                .any(|e| matches!(e.action, EventAction::PhysicalUncertainty(_)));
            Box::new(
                JsbsimPlant::new(spec, config.clone(), dt, physical)
                    .map_err(|e| locate(v, &config, e))?,
            )
        }
    })
}

/// A property JSBSim refused, located at the key that names it.
fn locate(v: &Vehicle, c: &jsbsim::Config, e: JsbsimError) -> VehicleError {
    let JsbsimError::Property(reason) = &e else {
        return e.into();
    };
    let bound = c.states.iter().chain(&c.inputs);
    let found = bound
        .filter(|b| reason.contains(&b.property))
        .find_map(|b| {
            let key = [format!("properties.{}", b.name), format!("log.{}", b.name)]
                .into_iter()
                .find(|k| v.text(k) == Some(b.property.as_str()))?;
            let (line, col) = v.line_col(&key)?;
            Some((key, line, col))
        });
    match found {
        Some((key, line, col)) => VehicleError::Property {
            key,
            line,
            col,
            reason: reason.clone(),
        },
        None => e.into(),
    }
}

/// The vehicle's trim (and, where the model offers it, its linearisation and modes) as text:
/// `hac analyze` and the report's vehicle section. `dt` is the controller sample a co-simulated
/// vehicle would be trimmed for.
pub fn report(spec: &Spec, dt: f64) -> Result<String, VehicleError> {
    let v = spec.vehicle.as_ref().ok_or(ghv::VehicleError::NoVehicle)?;
    match kind(v)? {
        Kind::Ghv => Ok(crate::analyze::report(spec)?),
        Kind::Jsbsim => {
            let config = jsbsim::Config::of(spec)?;
            let plant = JsbsimPlant::new(spec, config.clone(), dt, false)?;
            Ok(jsbsim_report(&config, &plant, dt))
        }
    }
}

fn jsbsim_report(c: &jsbsim::Config, p: &JsbsimPlant, dt: f64) -> String {
    use std::fmt::Write;
    let t = p.trimmed();
    let mut o = String::new();
    let _ = writeln!(
        o,
        "vehicle jsbsim: {} in JSBSim {}, trimmed at {} (FGFDMExec::DoTrim, full trim, engines \
         running, wings level)",
        c.aircraft,
        t.jsbsim,
        crate::jsbsim::describe(c.condition)
    );
    let _ = writeln!(
        o,
        "lockstep: {} JSBSim step(s) of {:.6e} s per controller sample of {dt:.6e} s",
        c.steps,
        dt / c.steps as f64
    );
    let _ = writeln!(o, "\ntrim:");
    for (k, v) in &t.properties {
        let _ = writeln!(o, "  {k:<28} {v:.10}");
    }
    let _ = writeln!(
        o,
        "\nstates read (value at the trim, in the property's unit):"
    );
    for (b, v) in c.states.iter().zip(&t.outputs) {
        let _ = writeln!(o, "  {:<12} {:<28} {v:.10}", b.name, b.property);
    }
    let _ = writeln!(o, "\ninputs written as trim + command:");
    for (b, v) in c.inputs.iter().zip(&t.inputs) {
        let _ = writeln!(
            o,
            "  {:<12} {:<28} trim {v:.10}, {} property unit(s) per base unit",
            b.name,
            b.property,
            1.0 / b.to_base
        );
    }
    o
}
