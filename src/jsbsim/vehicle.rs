//! `vehicle jsbsim { ... }`: a JSBSim aircraft as the plant a `model = nonlinear` scenario flies,
//! in lockstep ([`super::lockstep`]).
//!
//! The block names the aircraft, the flight condition to trim at, how many JSBSim steps make one
//! controller sample, and which JSBSim property each design state and each input is. The plant's
//! states are the design states read from their properties (absolute, in the spec's base units,
//! like the GHV's physical states) and any `log.NAME` property (as JSBSim gives it); the design
//! states a controller sees are their perturbations about the trim JSBSim found. Each input is
//! written to its property as the trim value plus the command, so a command of zero flies the
//! trim.
//!
//! A property's unit is read from its name, as JSBSim names them (`-rad`, `-deg`, `-ft`,
//! `-fps`, `-kts`, `-rad_sec`, `-deg_sec`, `-norm`, ...): JSBSim has no unit metadata, and a
//! property read in the wrong unit would fly a silently wrong loop, so a design state or input
//! whose property has no recognisable unit is refused, and one whose unit has another dimension
//! than the state's declared unit too.
//!
//! Uncertainty: a scenario's `uncertainty { Lambda = ...  Psi_p = ... }` acts at the command
//! input, `u_JSBSim = Lambda u + Psi_p^T x_p` with `x_p` read from JSBSim: exactly the matched
//! uncertainty (1.6) the theorems cover, on the nonlinear aircraft. A physical one,
//! `uncertainty { surface_effectiveness = E  cg_shift_aft = D }`, acts on the aircraft itself: a
//! scenario that has one flies a generated copy of the aircraft's XML (`session.py`) with a gain
//! between every surface's FCS component and the position the aerodynamics reads, and a point
//! mass that moves aft to shift the CG by `D` with the weight unchanged (docs/jsbsim.md).

use hac_dsl::spec::{Mat, PhysicalParameter, Spec, Vehicle};
use hac_dsl::units::{lookup, Dim, Unit, UnitSystem};
use hac_runtime::sim::{Integration, Plant, PlantError, PlantEvent};

use super::lockstep::{Lockstep, Request};
use super::{Condition, JsbsimError, Speed};

/// The vehicle kind's name in a spec.
pub const KIND: &str = "jsbsim";

/// Most JSBSim steps per controller sample.
pub const MAX_STEPS: usize = 1000;

/// Why a `vehicle jsbsim` block is refused (before JSBSim runs).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("vehicle jsbsim: `{key}` is missing ({what})")]
    Missing { key: String, what: String },
    #[error("vehicle jsbsim: unknown key `{key}` ({hint})")]
    Unknown { key: String, hint: String },
    #[error("vehicle jsbsim: `{key}` {why}")]
    Value { key: String, why: String },
}

impl ConfigError {
    /// The dotted key the error is about, to locate it in the spec.
    pub fn key(&self) -> &str {
        match self {
            ConfigError::Missing { key, .. }
            | ConfigError::Unknown { key, .. }
            | ConfigError::Value { key, .. } => key,
        }
    }
}

/// One signal bound to a JSBSim property.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    /// Design state, input or log name.
    pub name: String,
    pub property: String,
    /// Base value = property value times this (1 for a logged property: kept as JSBSim gives it).
    pub to_base: f64,
    /// An angle (a `-rad` or `-deg` property): its perturbation about the trim is taken
    /// modulo a turn, into (-pi, pi], because JSBSim gives headings in [0, 2 pi) (a heading of
    /// zero reads 2 pi at one sample and 0.001 the next).
    pub angle: bool,
}

impl Binding {
    /// A property's value in base units; an angle within (-pi, pi], so that a heading of zero
    /// reads 0 rather than JSBSim's 2 pi (exactly the value wherever it is within already).
    pub fn read(&self, raw: f64) -> f64 {
        let v = raw * self.to_base;
        if self.angle && v > std::f64::consts::PI {
            v - std::f64::consts::TAU
        } else {
            v
        }
    }
}

/// A `vehicle jsbsim` block, checked against the spec's subsystems.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub aircraft: String,
    pub condition: Condition,
    /// JSBSim steps per controller sample.
    pub steps: usize,
    /// Every design state once (spec order, inner then outer per subsystem), then every logged
    /// property: the plant's states.
    pub states: Vec<Binding>,
    /// How many of `states` are design states.
    pub design: usize,
    /// Every subsystem's inputs in spec order.
    pub inputs: Vec<Binding>,
    /// Per subsystem: the indices in `states` of its inner and its outer states.
    pub layout: Vec<(Vec<usize>, Vec<usize>)>,
}

/// The unit JSBSim's name of a property gives it, from its suffix.
pub fn property_unit(property: &str) -> Option<Unit> {
    let leaf = property.rsplit('/').next().unwrap_or(property);
    // Indexed properties (`fcs/throttle-cmd-norm[1]`) carry the unit before the index.
    let leaf = leaf.split('[').next().unwrap_or(leaf);
    let one = Unit {
        to_si: 1.0,
        dim: Dim::NONE,
    };
    if leaf == "mach" {
        return Some(one);
    }
    let suffix = leaf.rsplit_once('-')?.1;
    let per_s = |u: &str| Some(lookup(u)?.times(lookup("s")?.powi(-1)));
    match suffix {
        "rad" | "deg" | "ft" | "in" | "m" | "psf" => lookup(suffix),
        "rad_sec" => per_s("rad"),
        "deg_sec" => per_s("deg"),
        "fps" => per_s("ft"),
        "mps" => per_s("m"),
        "kts" => lookup("kt"),
        "lbs" => lookup("lbf"),
        "norm" => Some(one),
        _ => None,
    }
}

const TOP: [&str; 5] = ["aircraft", "altitude", "speed", "mach", "steps"];

impl Config {
    /// Read and check the block against the spec (names, units, ranges); JSBSim does not run.
    pub fn of(spec: &Spec) -> Result<Config, ConfigError> {
        let v = spec
            .vehicle
            .as_ref()
            .filter(|v| v.name == KIND)
            .ok_or_else(|| ConfigError::Missing {
                key: "vehicle".into(),
                what: "a `vehicle jsbsim { ... }` block".into(),
            })?;
        let mut names: Vec<(&str, Option<Dim>, bool)> = Vec::new();
        for s in &spec.subsystems {
            for x in s.inner_states.iter().chain(&s.outer_states) {
                if !names.iter().any(|(n, ..)| *n == x.name) {
                    names.push((&x.name, x.display.as_ref().map(|d| d.dim), false));
                }
            }
        }
        for s in &spec.subsystems {
            for u in &s.inputs {
                names.push((&u.name, u.display.as_ref().map(|d| d.dim), true));
            }
        }
        unknown_keys(v, &names)?;
        let aircraft = text(v, "aircraft", "the JSBSim aircraft, e.g. \"B747\"")?.to_string();
        let condition = condition(v, spec.units)?;
        let steps = match v.get("steps") {
            None => 1,
            Some(m) => {
                let k = scalar(m, "steps")?;
                if k.fract() != 0.0 || !(1.0..=MAX_STEPS as f64).contains(&k) {
                    return Err(value(
                        "steps",
                        format!("= {k}: a whole number from 1 to {MAX_STEPS}"),
                    ));
                }
                k as usize
            }
        };
        let bind = |name: &str, dim: Option<Dim>| -> Result<Binding, ConfigError> {
            let key = format!("properties.{name}");
            let property = text(v, &key, "the JSBSim property it is read from or written to")?;
            let unit = property_unit(property).ok_or_else(|| {
                value(
                    &key,
                    format!(
                        "= \"{property}\": its unit cannot be told from its name (JSBSim names \
                         units by suffix: -rad, -deg, -ft, -fps, -kts, -rad_sec, -deg_sec, -norm)"
                    ),
                )
            })?;
            if let Some(d) = dim.filter(|d| *d != unit.dim) {
                return Err(value(
                    &key,
                    format!(
                        "= \"{property}\": its unit has dimension {:?}, `{name}` is declared with \
                         {d:?}",
                        unit.dim
                    ),
                ));
            }
            let leaf = property.rsplit('-').next().unwrap_or("");
            Ok(Binding {
                name: name.to_string(),
                property: property.to_string(),
                to_base: unit.to_base(spec.units),
                angle: matches!(leaf, "rad" | "deg"),
            })
        };
        let mut states = Vec::new();
        let mut inputs: Vec<Binding> = Vec::new();
        for (n, dim, input) in &names {
            let b = bind(n, *dim)?;
            if *input {
                if let Some(o) = inputs.iter().find(|o| o.property == b.property) {
                    return Err(value(
                        &format!("properties.{n}"),
                        format!("= \"{}\": the input `{}` writes it too", b.property, o.name),
                    ));
                }
                inputs.push(b);
            } else {
                states.push(b);
            }
        }
        let design = states.len();
        for (k, t, _) in &v.texts {
            if let Some(name) = k.strip_prefix("log.") {
                states.push(Binding {
                    name: name.to_string(),
                    property: t.clone(),
                    to_base: 1.0,
                    angle: false,
                });
            }
        }
        let at = |n: &str| {
            states
                .iter()
                .position(|b| b.name == n)
                .expect("bound above")
        };
        let layout = spec
            .subsystems
            .iter()
            .map(|s| {
                (
                    s.inner_states.iter().map(|x| at(&x.name)).collect(),
                    s.outer_states.iter().map(|x| at(&x.name)).collect(),
                )
            })
            .collect();
        Ok(Config {
            aircraft,
            condition,
            steps,
            states,
            design,
            inputs,
            layout,
        })
    }

    /// The lockstep request for a controller sample `dt` (`physical`: the aircraft's copy that
    /// takes physical uncertainty).
    pub fn request(&self, dt: f64, physical: bool) -> Request {
        Request {
            aircraft: self.aircraft.clone(),
            condition: self.condition,
            dt: dt / self.steps as f64,
            steps: self.steps,
            inputs: self.inputs.iter().map(|b| b.property.clone()).collect(),
            outputs: self.states.iter().map(|b| b.property.clone()).collect(),
            physical,
        }
    }
}

fn value(key: &str, why: String) -> ConfigError {
    ConfigError::Value {
        key: key.into(),
        why,
    }
}

fn scalar(m: &Mat, key: &str) -> Result<f64, ConfigError> {
    if m.nrows() == 1 && m.ncols() == 1 && m[(0, 0)].is_finite() {
        Ok(m[(0, 0)])
    } else {
        Err(value(key, "must be one finite number".into()))
    }
}

fn text<'v>(v: &'v Vehicle, key: &str, what: &str) -> Result<&'v str, ConfigError> {
    match v.text(key) {
        Some(t) if !t.trim().is_empty() => Ok(t),
        Some(_) => Err(value(key, "is empty".into())),
        None if v.get(key).is_some() => Err(value(key, format!("must be a string: {what}"))),
        None => Err(ConfigError::Missing {
            key: key.into(),
            what: what.into(),
        }),
    }
}

/// Keys outside the known ones, with a did-you-mean among them.
fn unknown_keys(v: &Vehicle, names: &[(&str, Option<Dim>, bool)]) -> Result<(), ConfigError> {
    let props: Vec<String> = names
        .iter()
        .map(|(n, ..)| format!("properties.{n}"))
        .collect();
    for (k, _) in v.keys() {
        let known = TOP.contains(&k) || props.iter().any(|p| p == k) || k.starts_with("log.");
        if known {
            if k.starts_with("log.") && v.text(k).is_none() {
                return Err(value(
                    k,
                    "must be a string: the JSBSim property to log".into(),
                ));
            }
            continue;
        }
        let candidates = TOP.iter().copied().chain(props.iter().map(|p| p.as_str()));
        let hint = hac_dsl::diag::suggest(k, candidates).unwrap_or_else(|| {
            format!(
                "a jsbsim vehicle takes {}, `properties.NAME` for each design state and input \
                 (NAME one of {}) and `log.NAME`",
                TOP.map(|t| format!("`{t}`")).join(", "),
                names
                    .iter()
                    .map(|(n, ..)| *n)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        });
        return Err(ConfigError::Unknown {
            key: k.to_string(),
            hint,
        });
    }
    Ok(())
}

/// `altitude` and `speed` (calibrated) or `mach`.
fn condition(v: &Vehicle, units: UnitSystem) -> Result<Condition, ConfigError> {
    let per = |u: &str| lookup(u).expect("known unit").to_base(units);
    let alt = v.get("altitude").ok_or_else(|| ConfigError::Missing {
        key: "altitude".into(),
        what: "the altitude to trim at, e.g. 20000 ft".into(),
    })?;
    let altitude_ft = scalar(alt, "altitude")? / per("ft");
    if !(-1500.0..=400_000.0).contains(&altitude_ft) {
        return Err(value(
            "altitude",
            format!("= {altitude_ft} ft is outside -1500 to 400000 ft"),
        ));
    }
    let speed = match (v.get("speed"), v.get("mach")) {
        (Some(_), Some(_)) => {
            return Err(value("mach", "and `speed` are both given: give one".into()));
        }
        (Some(s), None) => Speed::CalibratedKts(scalar(s, "speed")? / per("kt")),
        (None, Some(m)) => Speed::Mach(scalar(m, "mach")?),
        (None, None) => {
            return Err(ConfigError::Missing {
                key: "speed".into(),
                what: "the calibrated airspeed to trim at (e.g. 300 kt), or `mach`".into(),
            })
        }
    };
    let (key, s) = match speed {
        Speed::CalibratedKts(s) => ("speed", s),
        Speed::Mach(m) => ("mach", m),
    };
    if s <= 0.0 {
        return Err(value(key, format!("= {s} must be positive")));
    }
    Ok(Condition { altitude_ft, speed })
}

/// The physical parameters a scenario may change on a JSBSim aircraft (its generated physical
/// copy, `session.py`: docs/jsbsim.md). A surface's position there is `gain * FCS output +
/// offset`: the effectiveness is the gain, a jam sets the gain to 0 and the offset to the angle.
pub const PHYSICAL: [PhysicalParameter; 10] = [
    factor(
        "surface_effectiveness",
        "factor on every surface: between its FCS output and the position the aerodynamics \
         reads, 1 nominal",
    ),
    factor(
        "elevator_effectiveness",
        "factor on the elevator, 1 nominal",
    ),
    factor(
        "aileron_effectiveness",
        "factor on both ailerons, 1 nominal",
    ),
    factor("rudder_effectiveness", "factor on the rudder, 1 nominal"),
    angle(
        "elevator_jam",
        "the elevator held at this angle (absolute), whatever its command",
    ),
    angle(
        "left_aileron_jam",
        "the left aileron held at this angle (absolute)",
    ),
    angle(
        "right_aileron_jam",
        "the right aileron held at this angle (absolute)",
    ),
    angle("rudder_jam", "the rudder held at this angle (absolute)"),
    PhysicalParameter {
        name: "cg_shift_aft",
        dim: Dim::LENGTH,
        positive: false,
        about: "the centre of gravity moved aft by this length, a point mass moved, the weight \
                unchanged",
    },
    factor(
        "surface_release",
        "any value frees every jammed surface (its effectiveness as set)",
    ),
];

const fn factor(name: &'static str, about: &'static str) -> PhysicalParameter {
    PhysicalParameter {
        name,
        dim: Dim::NONE,
        positive: true,
        about,
    }
}

const fn angle(name: &'static str, about: &'static str) -> PhysicalParameter {
    PhysicalParameter {
        name,
        dim: Dim::NONE,
        positive: false,
        about,
    }
}

/// The physical copy's surfaces and CG as a scenario has set them.
#[derive(Clone, Debug, PartialEq)]
struct Physical {
    /// Per surface of [`super::lockstep::SURFACES`]: its effectiveness, and the angle it is
    /// jammed at.
    gain: [f64; 4],
    jammed: [Option<f64>; 4],
    /// CG shift aft (in).
    cg_in: f64,
}

impl Physical {
    const NOMINAL: Physical = Physical {
        gain: [1.0; 4],
        jammed: [None; 4],
        cg_in: 0.0,
    };

    /// The surfaces (indices of `SURFACES`) a parameter names.
    fn surfaces(name: &str) -> &'static [usize] {
        match name {
            "surface_effectiveness" | "surface_release" => &[0, 1, 2, 3],
            "elevator_effectiveness" | "elevator_jam" => &[0],
            "aileron_effectiveness" => &[1, 2],
            "left_aileron_jam" => &[1],
            "right_aileron_jam" => &[2],
            "rudder_effectiveness" | "rudder_jam" => &[3],
            _ => &[],
        }
    }
}

/// A JSBSim aircraft flown in lockstep.
pub struct JsbsimPlant {
    config: Config,
    session: Lockstep,
    /// Controller sample the session was started for.
    dt: f64,
    x0: Vec<f64>,
    /// Per subsystem: (offset in u, m, n_p).
    subs: Vec<(usize, usize, usize)>,
    /// Per subsystem: the matched uncertainty in force, `(Lambda, Psi_p)`.
    uncertainty: Vec<Option<(Mat, Mat)>>,
    /// Flying the physical copy: its surfaces and CG as set.
    physical: Option<Physical>,
    /// Inches per base length unit.
    per_inch: f64,
    raw: Vec<f64>,
    cmd: Vec<f64>,
    applied: Vec<f64>,
}

impl JsbsimPlant {
    /// Start JSBSim and trim it for controller samples of `dt`; `physical`: fly the copy of the
    /// aircraft that takes physical uncertainty (a scenario with a physical `uncertainty`).
    pub fn new(
        spec: &Spec,
        config: Config,
        dt: f64,
        physical: bool,
    ) -> Result<JsbsimPlant, JsbsimError> {
        let session = Lockstep::start(&config.request(dt, physical))?;
        let x0 = session
            .trimmed
            .outputs
            .iter()
            .zip(&config.states)
            .map(|(v, b)| b.read(*v))
            .collect();
        let mut subs = Vec::new();
        let mut off = 0;
        for s in &spec.subsystems {
            subs.push((off, s.inputs.len(), s.inner_states.len()));
            off += s.inputs.len();
        }
        Ok(JsbsimPlant {
            raw: vec![0.0; config.states.len()],
            cmd: vec![
                0.0;
                config.inputs.len()
                    + if physical {
                        super::lockstep::PHYSICAL_VALUES
                    } else {
                        0
                    }
            ],
            applied: vec![0.0; config.inputs.len()],
            uncertainty: vec![None; spec.subsystems.len()],
            physical: physical.then_some(Physical::NOMINAL),
            per_inch: lookup("in").expect("known unit").to_base(spec.units),
            config,
            session,
            dt,
            x0,
            subs,
        })
    }

    /// What JSBSim reported at its trim.
    pub fn trimmed(&self) -> &super::lockstep::Trimmed {
        &self.session.trimmed
    }

    /// State `i`'s perturbation about the trim; an angle's within half a turn (exactly the
    /// difference whenever that is within half a turn already).
    fn perturbation(&self, x: &[f64], i: usize) -> f64 {
        let d = x[i] - self.x0[i];
        if !self.config.states[i].angle {
            return d;
        }
        // States are in base units, and angles are always radians there.
        use std::f64::consts::{PI, TAU};
        if d > PI {
            d - TAU
        } else if d < -PI {
            d + TAU
        } else {
            d
        }
    }

    /// The input JSBSim gets for the command `u` at `x`: `Lambda u + Psi_p^T x_p` where an
    /// uncertainty is in force (1.6), `u` elsewhere.
    fn applied(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        out.copy_from_slice(u);
        for (k, unc) in self.uncertainty.iter().enumerate() {
            let Some((lambda, psi)) = unc else { continue };
            let (off, m, n_p) = self.subs[k];
            let inner = &self.config.layout[k].0;
            for r in 0..m {
                let mut acc = 0.0;
                for c in 0..m {
                    acc += lambda[(r, c)] * u[off + c];
                }
                for (i, &xi) in inner.iter().enumerate().take(n_p) {
                    acc += psi[(i, r)] * self.perturbation(x, xi);
                }
                out[off + r] = acc;
            }
        }
    }
}

impl Plant for JsbsimPlant {
    fn state_len(&self) -> usize {
        self.config.states.len()
    }

    fn state_names(&self) -> Vec<String> {
        self.config.states.iter().map(|b| b.name.clone()).collect()
    }

    fn initial_state(&self) -> Vec<f64> {
        self.x0.clone()
    }

    fn input_len(&self) -> usize {
        self.config.inputs.len()
    }

    /// Never asked: JSBSim integrates itself ([`Integration::Own`]). NaN, so that a caller that
    /// asks anyway gets nothing it could mistake for a derivative.
    fn derivative(&self, _x: &[f64], _u: &[f64], dx: &mut [f64]) {
        dx.fill(f64::NAN);
    }

    fn integration(&self) -> Integration {
        Integration::Own
    }

    fn advance(&mut self, x: &mut [f64], u: &[f64], dt: f64) -> Result<(), PlantError> {
        if (dt - self.dt).abs() > 1e-12 * self.dt {
            return Err(PlantError(format!(
                "JSBSim was started for controller samples of {} s, not {dt} s",
                self.dt
            )));
        }
        let mut applied = std::mem::take(&mut self.applied);
        self.applied(x, u, &mut applied);
        for ((c, b), (a, t)) in self
            .cmd
            .iter_mut()
            .zip(&self.config.inputs)
            .zip(applied.iter().zip(&self.session.trimmed.inputs))
        {
            *c = t + a / b.to_base;
        }
        self.applied = applied;
        if let Some(p) = &self.physical {
            let n = self.config.inputs.len();
            for k in 0..4 {
                (self.cmd[n + k], self.cmd[n + 4 + k]) = match p.jammed[k] {
                    Some(angle) => (0.0, angle),
                    None => (p.gain[k], 0.0),
                };
            }
            self.cmd[n + 8] = p.cg_in;
        }
        self.session
            .frame(&self.cmd, &mut self.raw)
            .map_err(|e| PlantError(e.to_string()))?;
        for ((xi, r), b) in x.iter_mut().zip(&self.raw).zip(&self.config.states) {
            *xi = b.read(*r);
        }
        Ok(())
    }

    fn achieved_inputs(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        self.applied(x, u, out);
    }

    fn design_states(&self, x: &[f64], sub: usize, x_p: &mut [f64], x_g: &mut [f64]) {
        let (inner, outer) = &self.config.layout[sub];
        for (o, &i) in x_p.iter_mut().zip(inner) {
            *o = self.perturbation(x, i);
        }
        for (o, &i) in x_g.iter_mut().zip(outer) {
            *o = self.perturbation(x, i);
        }
    }

    fn apply(&mut self, event: &PlantEvent) -> Result<(), PlantError> {
        match event {
            PlantEvent::LinearUncertainty {
                subsystem,
                lambda,
                psi_p,
            } => {
                let &(_, m, n_p) = self
                    .subs
                    .get(*subsystem)
                    .ok_or_else(|| PlantError(format!("no subsystem {subsystem}")))?;
                if lambda.shape() != (m, m) || psi_p.shape() != (n_p, m) {
                    return Err(PlantError(format!(
                        "uncertainty of subsystem {subsystem}: Lambda {:?}, Psi_p {:?}, expected \
                         ({m}, {m}) and ({n_p}, {m})",
                        lambda.shape(),
                        psi_p.shape()
                    )));
                }
                self.uncertainty[*subsystem] = Some((lambda.clone(), psi_p.clone()));
                Ok(())
            }
            PlantEvent::Physical(changes) => {
                let surfaces = self.session.trimmed.surfaces.clone();
                let per_inch = self.per_inch;
                let Some(state) = &mut self.physical else {
                    return Err(PlantError(
                        "JSBSim was started without the aircraft's physical copy (a scenario \
                         with a physical uncertainty starts it)"
                            .into(),
                    ));
                };
                let mut p = state.clone();
                for (name, v) in changes {
                    if !v.is_finite() {
                        return Err(PlantError(format!("{name} = {v} is not finite")));
                    }
                    let which = Physical::surfaces(name);
                    if name == "cg_shift_aft" {
                        p.cg_in = v / per_inch;
                        continue;
                    }
                    if which.is_empty() {
                        return Err(PlantError(format!(
                            "a JSBSim aircraft has no physical parameter `{name}` (it has {})",
                            PHYSICAL.map(|p| format!("`{}`", p.name)).join(", ")
                        )));
                    }
                    let absent: Vec<&str> = (which.iter())
                        .map(|&k| super::lockstep::SURFACES[k])
                        .filter(|s| !surfaces.iter().any(|f| f == s))
                        .collect();
                    if which.len() == 1 && !absent.is_empty() {
                        return Err(PlantError(format!(
                            "`{name}`: the aircraft's FCS does not write {} (it writes {})",
                            absent.join(", "),
                            surfaces.join(", ")
                        )));
                    }
                    for &k in which {
                        match name.as_str() {
                            "surface_release" => p.jammed[k] = None,
                            n if n.ends_with("_jam") => p.jammed[k] = Some(*v),
                            _ => p.gain[k] = *v,
                        }
                    }
                }
                *state = p;
                Ok(())
            }
        }
    }
}
