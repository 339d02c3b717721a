//! The vehicle seam: the spec's `vehicle KIND { ... }` block names which nonlinear evaluation
//! model a `model = nonlinear` scenario flies, and this module is the one place that knows the
//! kinds. Everything else (the flights, `hac check`, `hac analyze`, the report) asks here.
//!
//! A vehicle kind provides: a check of its block without running it (for `hac check`, with the
//! offending key to locate the error), the [`Plant`] the scenario engine flies (which names its
//! states, starts at its trim, advances or is integrated, maps the design states, and applies
//! the uncertainty events it can represent), and a text report of its trim: a [`VehicleKind`].
//! Adding a kind is one implementation of it and one entry in [`KINDS`] (docs/vehicles.md).

use hac_dsl::ast::Span;
use hac_dsl::spec::{EventAction, Model, PhysicalParameter, Scenario, Spec, Vehicle};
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
    /// The block checked as the model reads it, without running the model: `hac check`. The
    /// scenarios' uncertainty events are checked here, against [`Self::physical`] and
    /// [`Self::takes_linear`], not by each kind.
    fn check(&self, spec: &Spec) -> Result<(), VehicleError>;
    /// The physical parameters a scenario's `uncertainty { NAME = VALUE }` may change, which its
    /// plant's [`Plant::apply`] takes as `PlantEvent::Physical`.
    fn physical(&self) -> &'static [PhysicalParameter];
    /// Whether it takes the matched uncertainty (1.6) at its command input (`uncertainty {
    /// Lambda = ...  Psi_p = ... }`).
    fn takes_linear(&self) -> bool;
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
    /// A scenario asks the vehicle for what it cannot represent: `span` is where.
    #[error("scenario `{scenario}`: {why}")]
    Scenario {
        scenario: String,
        why: String,
        span: Span,
    },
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
    fn physical(&self) -> &'static [PhysicalParameter] {
        &hac_ghv::model::Uncertainty::PARAMETERS
    }
    fn takes_linear(&self) -> bool {
        false
    }
    fn plant(&self, spec: &Spec, _: &Scenario, _: f64) -> Result<Box<dyn Plant>, VehicleError> {
        Ok(Box::new(hac_ghv::spec::ghv_plant(spec)?))
    }
    fn report(&self, spec: &Spec, _: f64) -> Result<String, VehicleError> {
        Ok(hac_ghv::analyze::report(spec)?)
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
        Ok(())
    }
    fn physical(&self) -> &'static [PhysicalParameter] {
        &jsbsim::PHYSICAL
    }
    fn takes_linear(&self) -> bool {
        true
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
    let span = match (&e, &spec.vehicle) {
        (VehicleError::Scenario { span, .. }, _) => *span,
        (_, Some(v)) => e.key().map_or(v.span, |k| v.span_of(k)),
        (_, None) => Span::new(0, 0),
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

/// The block checked as its model reads it, without running the model, and every nonlinear
/// scenario's uncertainty against what the kind can represent (`hac check`).
pub fn check(spec: &Spec) -> Result<(), VehicleError> {
    let Some(v) = &spec.vehicle else {
        return Ok(());
    };
    let k = kind(v)?;
    k.check(spec)?;
    for sc in spec
        .scenarios
        .iter()
        .filter(|s| s.model == Model::Nonlinear)
    {
        for e in &sc.events {
            let refuse = |why: String, span: Span| VehicleError::Scenario {
                scenario: sc.name.clone(),
                why,
                span,
            };
            match &e.action {
                EventAction::LinearUncertainty { .. } if !k.takes_linear() => {
                    return Err(refuse(
                        format!(
                            "vehicle {} takes physical uncertainty ({}), not the matched \
                             uncertainty `Lambda`, `Psi_p`",
                            k.name(),
                            names(k.physical())
                        ),
                        e.span,
                    ))
                }
                EventAction::PhysicalUncertainty(settings) => {
                    for s in settings {
                        let Some(p) = k.physical().iter().find(|p| p.name == s.key) else {
                            let near =
                                hac_dsl::diag::suggest(&s.key, k.physical().iter().map(|p| p.name));
                            let linear = if k.takes_linear() {
                                ", or the matched uncertainty `Lambda`, `Psi_p`"
                            } else {
                                ""
                            };
                            return Err(refuse(
                                format!(
                                    "vehicle {} has no physical parameter `{}`{}; it has {}{linear}",
                                    k.name(),
                                    s.key,
                                    near.map(|n| format!(" ({n})")).unwrap_or_default(),
                                    described(k.physical())
                                ),
                                s.key_span,
                            ));
                        };
                        if let Some(why) = p.refuse(s) {
                            return Err(refuse(why, s.value_span));
                        }
                    }
                }
                _ => {}
            }
        }
    }
    // A campaign's physical parameters, as its samples will set them.
    for c in &spec.campaigns {
        for v in &c.vary {
            let hac_dsl::spec::VaryTarget::Physical(key) = &v.target else {
                continue;
            };
            let refuse = |why: String| VehicleError::Scenario {
                scenario: spec.scenarios[c.scenario].name.clone(),
                why: format!("campaign `{}`: {why}", c.name),
                span: v.span,
            };
            let Some(p) = k.physical().iter().find(|p| p.name == key) else {
                return Err(refuse(format!(
                    "vehicle {} has no physical parameter `{key}`; it has {}",
                    k.name(),
                    described(k.physical())
                )));
            };
            let (lo, hi) = v.dist.range();
            for x in [lo, hi] {
                let s = hac_dsl::spec::PhysicalSetting {
                    key: key.clone(),
                    value: x,
                    dim: v.dim,
                    key_span: v.span,
                    value_span: v.span,
                };
                if let Some(why) = p.refuse(&s) {
                    return Err(refuse(format!("`{}` ranges to {x}: {why}", v.name)));
                }
            }
        }
    }
    Ok(())
}

fn names(ps: &[PhysicalParameter]) -> String {
    ps.iter()
        .map(|p| format!("`{}`", p.name))
        .collect::<Vec<_>>()
        .join(", ")
}

fn described(ps: &[PhysicalParameter]) -> String {
    ps.iter()
        .map(|p| format!("`{}` ({})", p.name, p.about))
        .collect::<Vec<_>>()
        .join(", ")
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

    /// The GHV spec with its first physical uncertainty's text `from` replaced by `to`: `hac
    /// check`'s vehicle errors for it, as `file:line:col message`, and the `line:col` where
    /// `token` (in `to`) is.
    fn ghv_check(from: &str, to: &str, token: &str) -> (Vec<String>, String) {
        let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/ghv.spec"))
            .unwrap();
        let at = src.find(from).expect(from) + to.find(token).expect(token);
        let src = src.replacen(from, to, 1);
        let line = src[..at].lines().count();
        let col = at - src[..at].rfind('\n').unwrap();
        let spec = hac_dsl::compile("ghv.spec", &src).unwrap_or_else(|e| panic!("{}", e.plain()));
        let errs = match check_located(&spec, "ghv.spec", &src) {
            Ok(()) => Vec::new(),
            Err(e) => e
                .errors
                .iter()
                .map(|x| format!("{} {}", e.location(x), x.message))
                .collect(),
        };
        (errs, format!("{line}:{col}"))
    }

    /// A scenario's physical uncertainty is checked against the parameters the vehicle
    /// declares, each mistake located where it is written: an unknown name (with the nearest
    /// and every name the vehicle has), a value of the wrong dimension or out of range, and the
    /// matched uncertainty on a vehicle that takes only physical changes. The shipped spec has
    /// none.
    #[test]
    fn physical_uncertainty_is_checked_against_the_vehicles_parameters() {
        let line = "uncertainty { surface_effectiveness = 0.2  cg_shift_aft = 0.7 ft  \
                    roll_moment_scale = 0.1 }";
        assert!(ghv_check(line, line, "u").0.is_empty());
        let cases = [
            (
                "uncertainty { surface_efectiveness = 0.2 }",
                "surface_efectiveness",
                "vehicle ghv has no physical parameter `surface_efectiveness` (did you mean \
                 `surface_effectiveness`?); it has `surface_effectiveness` (factor",
            ),
            (
                "uncertainty { cg_shift_aft = 0.7 s }",
                "0.7 s",
                "`cg_shift_aft` must be a length, found a quantity of dimension",
            ),
            (
                "uncertainty { surface_effectiveness = -0.2 }",
                "-0.2",
                "`surface_effectiveness` must be positive",
            ),
            (
                "uncertainty velocity { Lambda = [0.5] }",
                "uncertainty",
                "vehicle ghv takes physical uncertainty (`surface_effectiveness`, `cg_shift_aft`",
            ),
        ];
        for (to, token, msg) in cases {
            let (errs, at) = ghv_check(line, to, token);
            assert!(
                errs.iter()
                    .any(|e| e.starts_with(&format!("ghv.spec:{at} ")) && e.contains(msg)),
                "{to}: expected at {at}: {errs:?}"
            );
        }
        // A campaign's physical parameter, checked as its samples will set it.
        let vary = "vary uncertainty.roll_moment_scale = uniform(0.1, 1)";
        let campaign = [
            (
                "vary uncertainty.roll_moment_scale = uniform(-0.1, 1)",
                "campaign `climb_robustness`: `uncertainty.roll_moment_scale` ranges to -0.1: \
                 `roll_moment_scale` must be positive",
            ),
            (
                "vary uncertainty.roll_moment = uniform(0.1, 1)",
                "campaign `climb_robustness`: vehicle ghv has no physical parameter \
                 `roll_moment`",
            ),
        ];
        for (to, msg) in campaign {
            let (errs, at) = ghv_check(vary, to, "vary");
            assert!(
                errs.iter()
                    .any(|e| e.starts_with(&format!("ghv.spec:{at} ")) && e.contains(msg)),
                "{to}: expected at {at}: {errs:?}"
            );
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
