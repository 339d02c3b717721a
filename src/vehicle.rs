//! The vehicle seam: the spec's `vehicle KIND { ... }` block names which nonlinear evaluation
//! model a `model = nonlinear` scenario flies, and this module is the one place that knows the
//! kinds. Everything else (the flights, `hac check`, `hac analyze`, the report) asks here.
//!
//! A vehicle kind provides: a check of its block without running it (for `hac check`, with the
//! offending key to locate the error), the [`Plant`] the scenario engine flies (which names its
//! states, starts at its trim, advances or is integrated, maps the design states, and applies
//! the uncertainty events it can represent), and a text report of its trim: a [`VehicleKind`].
//! Adding a kind is one implementation of it and one entry in [`KINDS`] (docs/vehicles.md).

use hac_dsl::spec::{EventAction, Scenario, Spec, Vehicle};
use hac_runtime::sim::Plant;

use crate::jsbsim::vehicle::{self as jsbsim, JsbsimPlant};
use crate::jsbsim::JsbsimError;

/// A vehicle kind: what `vehicle NAME { ... }` with its name flies. Adding a kind is an
/// implementation of this trait (in a crate or module of its own) and one entry in [`KINDS`].
pub trait VehicleKind: Sync {
    /// The block's name that selects it (`vehicle ghv { ... }`).
    fn name(&self) -> &'static str;
    /// What it is, for the error about an unknown kind.
    fn about(&self) -> &'static str;
    /// The block (and the scenarios' uncertainty events) checked as the model reads them,
    /// without running the model: `hac check`.
    fn check(&self, spec: &Spec) -> Result<(), VehicleError>;
    /// The plant a `model = nonlinear` scenario `sc` flies, for controller samples of `dt`.
    fn plant(&self, spec: &Spec, sc: &Scenario, dt: f64) -> Result<Box<dyn Plant>, VehicleError>;
    /// Its trim (and, where the model offers them, linearisation and modes) as text.
    fn report(&self, spec: &Spec, dt: f64) -> Result<String, VehicleError>;
}

/// The registered kinds.
pub static KINDS: &[&dyn VehicleKind] = &[&Ghv, &Jsbsim];

/// Why a vehicle cannot be checked or flown.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    #[error(
        "unknown vehicle kind `{name}`: the block's name says which model flies ({})",
        KINDS.iter().map(|k| format!("`{}`: {}", k.name(), k.about())).collect::<Vec<_>>().join("; ")
    )]
    UnknownKind { name: String },
    /// The spec has no `vehicle` block.
    #[error("the spec has no `vehicle` block: the nonlinear model needs one")]
    NoVehicle,
    /// The kind's own error: `key` is the dotted key of the block it is about, if any (to
    /// locate it in the spec).
    #[error("{error}")]
    Model {
        error: Box<dyn std::error::Error + Send + Sync>,
        key: Option<String>,
    },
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
            VehicleError::Model { key, .. } => key.as_deref(),
            _ => None,
        }
    }
}

impl From<hac_ghv::spec::VehicleError> for VehicleError {
    fn from(e: hac_ghv::spec::VehicleError) -> Self {
        let key = e.key().map(str::to_string);
        VehicleError::Model {
            error: Box::new(e),
            key,
        }
    }
}

impl From<jsbsim::ConfigError> for VehicleError {
    fn from(e: jsbsim::ConfigError) -> Self {
        let key = Some(e.key().to_string()).filter(|k| k != "vehicle");
        VehicleError::Model {
            error: Box::new(e),
            key,
        }
    }
}

impl From<JsbsimError> for VehicleError {
    fn from(e: JsbsimError) -> Self {
        VehicleError::Model {
            error: Box::new(e),
            key: None,
        }
    }
}

/// The kind of a vehicle block.
pub fn kind(v: &Vehicle) -> Result<&'static dyn VehicleKind, VehicleError> {
    KINDS
        .iter()
        .copied()
        .find(|k| k.name() == v.name)
        .ok_or_else(|| VehicleError::UnknownKind {
            name: v.name.clone(),
        })
}

/// Our GHV-like 6-DOF model with actuators (the `hac-ghv` crate), its data in the block.
pub struct Ghv;

impl VehicleKind for Ghv {
    fn name(&self) -> &'static str {
        "ghv"
    }
    fn about(&self) -> &'static str {
        "the GHV-like hypersonic model, its data in the block"
    }
    fn check(&self, spec: &Spec) -> Result<(), VehicleError> {
        Ok(hac_ghv::spec::check_vehicle(spec)?)
    }
    fn plant(&self, spec: &Spec, _: &Scenario, _: f64) -> Result<Box<dyn Plant>, VehicleError> {
        Ok(Box::new(hac_ghv::spec::ghv_plant(spec)?))
    }
    fn report(&self, spec: &Spec, _: f64) -> Result<String, VehicleError> {
        Ok(crate::analyze::report(spec)?)
    }
}

/// A JSBSim aircraft, flown in JSBSim itself in lockstep (`src/jsbsim`).
pub struct Jsbsim;

impl VehicleKind for Jsbsim {
    fn name(&self) -> &'static str {
        jsbsim::KIND
    }
    fn about(&self) -> &'static str {
        "a JSBSim aircraft, flown in JSBSim in lockstep"
    }
    fn check(&self, spec: &Spec) -> Result<(), VehicleError> {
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
    fn plant(&self, spec: &Spec, sc: &Scenario, dt: f64) -> Result<Box<dyn Plant>, VehicleError> {
        let v = spec.vehicle.as_ref().ok_or(VehicleError::NoVehicle)?;
        let config = jsbsim::Config::of(spec)?;
        let physical = sc
            .events
            .iter()
            .any(|e| matches!(e.action, EventAction::PhysicalUncertainty(_)));
        Ok(Box::new(
            JsbsimPlant::new(spec, config.clone(), dt, physical)
                .map_err(|e| locate(v, &config, e))?,
        ))
    }
    fn report(&self, spec: &Spec, dt: f64) -> Result<String, VehicleError> {
        let config = jsbsim::Config::of(spec)?;
        let plant = JsbsimPlant::new(spec, config.clone(), dt, false)?;
        Ok(jsbsim_report(&config, &plant, dt))
    }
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
    match &spec.vehicle {
        Some(v) => kind(v)?.check(spec),
        None => Ok(()),
    }
}

/// The plant a `model = nonlinear` scenario `sc` flies, for controller samples of `dt` (a
/// co-simulated vehicle steps at an integer fraction of it).
pub fn plant(spec: &Spec, sc: &Scenario, dt: f64) -> Result<Box<dyn Plant>, VehicleError> {
    let v = spec.vehicle.as_ref().ok_or(VehicleError::NoVehicle)?;
    kind(v)?.plant(spec, sc, dt)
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
    let v = spec.vehicle.as_ref().ok_or(VehicleError::NoVehicle)?;
    kind(v)?.report(spec, dt)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn block(name: &str) -> Vehicle {
        Vehicle {
            name: name.to_string(),
            span: hac_dsl::ast::Span::new(0, 0),
            values: Vec::new(),
            key_spans: Vec::new(),
            texts: Vec::new(),
            line_cols: Vec::new(),
        }
    }

    /// Each registered kind is found by its name, names are unique, and an unknown name lists
    /// every kind with what it is.
    #[test]
    fn the_registry_finds_each_kind_and_names_them_all() {
        let mut names: Vec<&str> = KINDS.iter().map(|k| k.name()).collect();
        for &n in &names {
            assert_eq!(kind(&block(n)).unwrap().name(), n);
        }
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), KINDS.len(), "a kind registered twice");
        let msg = kind(&block("f16")).err().unwrap().to_string();
        for k in KINDS {
            assert!(
                msg.contains(&format!("`{}`: {}", k.name(), k.about())),
                "{msg}"
            );
        }
    }
}
