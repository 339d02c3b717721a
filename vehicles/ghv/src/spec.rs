//! The spec's `vehicle` block as the GHV-like model's data: the one-way bridge from a lowered spec
//! to this crate's model (GHV-like, not the AFRL model).
//!
//! Keys are the block's dotted names, already in the spec's base units (the lowering converted
//! every unit). The blocks the model reads (`inertia`, `trim`, `earth`, `actuators`, `throttle`,
//! `propulsion`, `aero`) are closed: a key the model does not know there is an error (a misspelt
//! derivative must not silently read as zero). Other blocks (`geometry`, ...) are free text for
//! people. `condition` is closed too: `condition.mach` and `condition.dynamic_pressure`, if given,
//! are checked against the atmosphere at the trim (1 %). Unknown keys come with a did-you-mean.

use crate::data::{DECK_OUTPUTS, DECK_VARIABLES};
use crate::{
    ActuatorData, Deck, Earth, GhvModel, GhvPlant, Inertia, ModelError, SubsystemSignals, TrimData,
    Units, VehicleData,
};
use hac_dsl::spec::{Mat, Spec, Subsystem, Vehicle};
use hac_dsl::units::UnitSystem;
use hac_runtime::sim::PlantError;

/// Why the vehicle data could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
    /// The spec has no `vehicle` block.
    #[error("the spec has no `vehicle` block: the nonlinear model needs one")]
    NoVehicle,
    /// The block is another kind of vehicle (its name is its kind).
    #[error(
        "vehicle `{0}` is not the GHV-like model (`vehicle ghv {{ ... }}`): the GHV's evaluation \
         model, its analysis and its generated simulation need one; `{0}` flies through \
         `hac sim` and `hac run`"
    )]
    NotGhv(String),
    /// A key the model needs is absent.
    #[error("vehicle `{vehicle}`: `{key}` is missing ({what})")]
    Missing {
        /// Vehicle name.
        vehicle: String,
        /// Dotted key.
        key: String,
        /// What it is.
        what: &'static str,
    },
    /// A key has the wrong shape.
    #[error("vehicle `{vehicle}`: `{key}` is {rows}x{cols}, expected {want}")]
    Shape {
        /// Vehicle name.
        vehicle: String,
        /// Dotted key.
        key: String,
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
        /// Expected shape.
        want: &'static str,
    },
    /// A key in a block the model reads that the model does not know.
    #[error("vehicle `{vehicle}`: unknown key `{key}` ({hint})")]
    Unknown {
        /// Vehicle name.
        vehicle: String,
        /// Dotted key.
        key: String,
        /// What is accepted there.
        hint: String,
    },
    /// A value is out of its meaningful range.
    #[error("vehicle `{vehicle}`: `{key}` = {value}: {why}")]
    Value {
        /// Vehicle name.
        vehicle: String,
        /// Dotted key.
        key: String,
        /// The value.
        value: f64,
        /// Why it is refused.
        why: String,
    },
    /// The model refused the data (checks, atmosphere, anchoring, trim).
    #[error("vehicle model: {0}")]
    Model(#[from] ModelError),
    /// The plant refused the subsystems' names.
    #[error("vehicle plant: {0}")]
    Plant(#[from] PlantError),
}

impl VehicleError {
    /// The dotted key the error is about, when it is about one (to locate it in the spec).
    pub fn key(&self) -> Option<&str> {
        match self {
            VehicleError::Missing { key, .. }
            | VehicleError::Shape { key, .. }
            | VehicleError::Unknown { key, .. }
            | VehicleError::Value { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// The vehicle block's keys, shapes and values checked as the model reads them, without building
/// the model (no trim): what `hac check` runs, so that a misspelt key is found before a flight.
pub fn check_vehicle(spec: &Spec) -> Result<(), VehicleError> {
    match &spec.vehicle {
        Some(v) => vehicle_data(v, spec.units).map(|_| ()),
        None => Ok(()),
    }
}

/// The unit system as the runtime's conversion factors.
pub fn units(u: UnitSystem) -> Units {
    match u {
        UnitSystem::Si => Units::SI,
        UnitSystem::Us => Units::US,
    }
}

const SCALARS: &[(&str, &str)] = &[
    ("inertia.Ixx", "roll inertia"),
    ("inertia.Iyy", "pitch inertia"),
    ("inertia.Izz", "yaw inertia"),
    ("inertia.Ixz", "product of inertia"),
    ("trim.V", "trim airspeed"),
    ("trim.alpha", "trim angle of attack"),
    ("trim.beta", "trim sideslip"),
    ("trim.theta", "trim pitch angle"),
    ("trim.phi", "trim bank angle"),
    ("trim.psi", "trim heading"),
    ("trim.h", "trim altitude"),
    ("trim.latitude", "trim latitude"),
    ("trim.longitude", "trim longitude"),
    (
        "trim.p",
        "trim roll rate relative to the vehicle-carried frame (0)",
    ),
    (
        "trim.q",
        "trim pitch rate relative to the vehicle-carried frame (0)",
    ),
    (
        "trim.r",
        "trim yaw rate relative to the vehicle-carried frame (0)",
    ),
    ("trim.elevator", "trim elevator"),
    ("trim.aileron", "trim aileron"),
    ("trim.rudder", "trim rudder"),
    ("earth.radius", "Earth radius"),
    ("earth.rotation_rate", "Earth rotation rate"),
    ("earth.gravity", "surface gravity"),
    ("actuators.deflection_limit", "surface deflection limit"),
    ("actuators.rate_limit", "surface rate limit"),
    ("actuators.zeta", "actuator damping ratio"),
    ("actuators.omega_n", "actuator natural frequency"),
    ("throttle.omega", "throttle bandwidth"),
    (
        "propulsion.X_throttle",
        "thrust per unit mass per unit throttle",
    ),
];

/// Blocks whose keys the model owns (everything in them must be known).
const CLOSED: &[&str] = &[
    "inertia",
    "trim",
    "earth",
    "actuators",
    "throttle",
    "propulsion",
    "aero",
    "condition",
];

/// Keys the model reads when they are given (closed blocks, so a misspelling is an error: a
/// misspelt `condition.dynamic_presure` used to switch the consistency check off in silence).
const OPTIONAL: &[&str] = &["condition.mach", "condition.dynamic_pressure"];

/// `did you mean ...?` for `key` among `known`, then what is accepted.
fn hint_for<'a>(
    key: &str,
    known: impl IntoIterator<Item = &'a str> + Clone,
    what: String,
) -> String {
    match hac_dsl::diag::suggest(key, known) {
        Some(h) => format!("{h} {what}"),
        None => what,
    }
}

/// Top-level keys the model reads or tolerates.
const TOP: &[&str] = &["mass", "allocation", "empty_mass"];

struct Reader<'a> {
    v: &'a Vehicle,
}

impl Reader<'_> {
    fn get(&self, key: &str, what: &'static str) -> Result<&Mat, VehicleError> {
        self.v.get(key).ok_or_else(|| VehicleError::Missing {
            vehicle: self.v.name.clone(),
            key: key.to_string(),
            what,
        })
    }
    fn scalar(&self, key: &str, what: &'static str) -> Result<f64, VehicleError> {
        let m = self.get(key, what)?;
        if m.nrows() != 1 || m.ncols() != 1 {
            return Err(self.shape(key, m, "a scalar"));
        }
        Ok(m[(0, 0)])
    }
    /// A scalar of [`SCALARS`], described as it is there when missing.
    fn known_scalar(&self, key: &str) -> Result<f64, VehicleError> {
        let what = SCALARS
            .iter()
            .find(|(n, _)| *n == key)
            .map(|(_, w)| *w)
            .unwrap_or("");
        self.scalar(key, what)
    }
    fn shape(&self, key: &str, m: &Mat, want: &'static str) -> VehicleError {
        VehicleError::Shape {
            vehicle: self.v.name.clone(),
            key: key.to_string(),
            rows: m.nrows(),
            cols: m.ncols(),
            want,
        }
    }
}

fn deck_key(key: &str) -> Option<(usize, usize)> {
    let rest = key.strip_prefix("aero.")?;
    let (out, var) = rest.split_once('_')?;
    let r = DECK_OUTPUTS.iter().position(|o| *o == out)?;
    let c = DECK_VARIABLES.iter().position(|v| *v == var)?;
    Some((r, c))
}

/// The GHV-like model's data from a `vehicle` block in the unit system `units` (the spec's).
///
/// The keys are checked first (every key of a closed block known), then the steady trim, the
/// allocation and the deck, then the scalars in the order of [`VehicleData`]'s fields: the
/// first error found is the one reported.
pub fn vehicle_data(v: &Vehicle, unit_system: UnitSystem) -> Result<VehicleData, VehicleError> {
    let rd = Reader { v };
    for (key, _) in &v.values {
        check_key(v, key)?;
    }
    let s = |k: &str| rd.known_scalar(k);
    check_steady_trim(&rd)?;
    let allocation = allocation(&rd)?;
    let coef = deck_coefficients(&rd)?;
    Ok(VehicleData {
        units: units(unit_system),
        earth: Earth {
            radius: s("earth.radius")?,
            rotation_rate: s("earth.rotation_rate")?,
            gravity: s("earth.gravity")?,
        },
        mass: rd.scalar("mass", "vehicle mass")?,
        inertia: Inertia {
            ixx: s("inertia.Ixx")?,
            iyy: s("inertia.Iyy")?,
            izz: s("inertia.Izz")?,
            ixz: s("inertia.Ixz")?,
        },
        trim: TrimData {
            v: s("trim.V")?,
            alpha: s("trim.alpha")?,
            beta: s("trim.beta")?,
            theta: s("trim.theta")?,
            phi: s("trim.phi")?,
            psi: s("trim.psi")?,
            h: s("trim.h")?,
            latitude: s("trim.latitude")?,
            longitude: s("trim.longitude")?,
            surfaces: [s("trim.elevator")?, s("trim.aileron")?, s("trim.rudder")?],
        },
        actuators: ActuatorData {
            deflection_limit: s("actuators.deflection_limit")?,
            rate_limit: s("actuators.rate_limit")?,
            zeta: s("actuators.zeta")?,
            omega_n: s("actuators.omega_n")?,
        },
        throttle_omega: s("throttle.omega")?,
        allocation,
        deck: Deck {
            coef,
            x_throttle: s("propulsion.X_throttle")?,
        },
    })
}

/// One key of the block against what the model reads: in a closed block (`aero`, `trim`, ...)
/// and at the top level it must be known, since a misspelt derivative must not silently read
/// as zero; other blocks are free text. The error carries a did-you-mean.
fn check_key(v: &Vehicle, key: &str) -> Result<(), VehicleError> {
    let name = || v.name.clone();
    let block = key.split_once('.').map(|(b, _)| b);
    match block {
        Some("aero") => {
            if deck_key(key).is_none() {
                let deck: Vec<String> = DECK_OUTPUTS
                    .iter()
                    .flat_map(|o| DECK_VARIABLES.iter().map(move |v| format!("aero.{o}_{v}")))
                    .collect();
                return Err(VehicleError::Unknown {
                    vehicle: name(),
                    key: key.to_string(),
                    hint: hint_for(
                        key,
                        deck.iter().map(|k| k.as_str()),
                        format!(
                            "deck keys are <{}>_<{}>",
                            DECK_OUTPUTS.join("|"),
                            DECK_VARIABLES.join("|")
                        ),
                    ),
                });
            }
            if key == "aero.Z_0" || key == "aero.M_0" {
                return Err(VehicleError::Unknown {
                    vehicle: name(),
                    key: key.to_string(),
                    hint: "the zero-order lift and pitching moment are anchored to the trim \
                           by the model, not given"
                        .into(),
                });
            }
        }
        Some(b) if CLOSED.contains(&b) => {
            let known: Vec<&str> = SCALARS
                .iter()
                .map(|(k, _)| *k)
                .chain(OPTIONAL.iter().copied())
                .filter(|k| k.starts_with(&format!("{b}.")))
                .collect();
            if !known.contains(&key) {
                return Err(VehicleError::Unknown {
                    vehicle: name(),
                    key: key.to_string(),
                    hint: hint_for(
                        key,
                        known.iter().copied(),
                        format!("`{b}` takes {}", known.join(", ")),
                    ),
                });
            }
        }
        Some(_) => {}
        None => {
            if !TOP.contains(&key) {
                return Err(VehicleError::Unknown {
                    vehicle: name(),
                    key: key.to_string(),
                    hint: hint_for(
                        key,
                        TOP.iter().copied(),
                        format!("top-level keys are {}", TOP.join(", ")),
                    ),
                });
            }
        }
    }
    Ok(())
}

/// `trim.p`, `trim.q`, `trim.r` are zero: the model trims in steady level flight, so rates
/// relative to the vehicle-carried frame other than zero would be a trim it cannot hold.
fn check_steady_trim(rd: &Reader) -> Result<(), VehicleError> {
    for k in ["trim.p", "trim.q", "trim.r"] {
        let val = rd.known_scalar(k)?;
        if val != 0.0 {
            return Err(VehicleError::Value {
                vehicle: rd.v.name.clone(),
                key: k.into(),
                value: val,
                why: "the trim is steady level flight: rates relative to the vehicle-carried \
                      frame are zero"
                    .into(),
            });
        }
    }
    Ok(())
}

/// The control allocation `U = M U_5` (4x5): the thrust and three surfaces from the five
/// effectors, the one matrix-valued key of the block.
fn allocation(rd: &Reader) -> Result<[[f64; 5]; 4], VehicleError> {
    let alloc_m = rd.get("allocation", "control allocation U = M U_5 (4x5)")?;
    if alloc_m.nrows() != 4 || alloc_m.ncols() != 5 {
        return Err(rd.shape(
            "allocation",
            alloc_m,
            "4x5 (U = [th, elv, ail, rud] from U_5)",
        ));
    }
    let mut allocation = [[0.0; 5]; 4];
    for (i, r) in allocation.iter_mut().enumerate() {
        for (j, e) in r.iter_mut().enumerate() {
            *e = alloc_m[(i, j)];
        }
    }
    Ok(allocation)
}

/// The aerodynamic deck (6 outputs x 9 variables) from the `aero.<out>_<var>` keys, in the
/// block's order; a coefficient not given is zero (the keys were checked known, so that is a
/// choice, not a misspelling).
fn deck_coefficients(rd: &Reader) -> Result<[[f64; 9]; 6], VehicleError> {
    let mut coef = [[0.0; 9]; 6];
    for (key, m) in &rd.v.values {
        if let Some((r, c)) = deck_key(key) {
            if m.nrows() != 1 || m.ncols() != 1 {
                return Err(rd.shape(key, m, "a scalar"));
            }
            coef[r][c] = m[(0, 0)];
        }
    }
    Ok(coef)
}

/// The GHV-like model of a spec (anchored and trimmed), with the flight condition checked.
pub fn ghv_model(spec: &Spec) -> Result<GhvModel, VehicleError> {
    let v = spec.vehicle.as_ref().ok_or(VehicleError::NoVehicle)?;
    if v.name != "ghv" {
        return Err(VehicleError::NotGhv(v.name.clone()));
    }
    let model = GhvModel::new(vehicle_data(v, spec.units)?)?;
    let x = &model.trim_state;
    let checks = [
        ("condition.mach", model.mach(x)),
        ("condition.dynamic_pressure", model.dynamic_pressure(x)),
    ];
    for (key, got) in checks {
        if let Some(m) = v.get(key) {
            let want = m[(0, 0)];
            if (got - want).abs() > 0.01 * want.abs() {
                return Err(VehicleError::Value {
                    vehicle: v.name.clone(),
                    key: key.into(),
                    value: want,
                    why: format!("the atmosphere at the trim gives {got:.6}, more than 1 % away"),
                });
            }
        }
    }
    Ok(model)
}

/// The subsystems' design-state and input names, in spec order, as the plant maps them.
pub fn subsystem_signals(subs: &[Subsystem]) -> Vec<SubsystemSignals> {
    subs.iter()
        .map(|s| SubsystemSignals {
            name: s.name.clone(),
            inner_states: s.inner_states.iter().map(|x| x.name.clone()).collect(),
            outer_states: s.outer_states.iter().map(|x| x.name.clone()).collect(),
            inputs: s.inputs.iter().map(|x| x.name.clone()).collect(),
        })
        .collect()
}

/// The plant the scenario engine flies for `model = nonlinear`: the spec's vehicle, trimmed, with
/// the spec's subsystems' inputs and design states mapped by name.
pub fn ghv_plant(spec: &Spec) -> Result<GhvPlant, VehicleError> {
    let model = ghv_model(spec)?;
    Ok(GhvPlant::new(model, &subsystem_signals(&spec.subsystems))?)
}
