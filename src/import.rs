//! `hac import jsbsim`: a spec from a JSBSim aircraft. JSBSim trims the aircraft and linearises
//! it (`crate::jsbsim`); this module cuts the thesis's partition out of the full linearisation,
//! writes the spec with its sources in the header, and checks what the partition leaves out: the
//! inner loop designed on the partition is closed on JSBSim's whole linear model (every state
//! `FGLinearization` has) and the modes of that loop are reported beside the design model's.
//!
//! Two axes. Longitudinal: x_p = [alpha, q] (short period), x_g = [theta, h], the elevator
//! command; airspeed (`Vt`) is left out of the design model, as in the thesis's 747 (Sec. 2.4.2).
//! Lateral: x_p = [beta, p, r], x_g = [phi, psi], the aileron and rudder commands, as the thesis's
//! GHV lateral subsystem (Appendix A.3). The whole-model check shows what each leaves out.

use std::fmt::Write as _;

use nalgebra::{Complex, DMatrix};

use crate::jsbsim::{self, Condition, Linearisation, Speed};

/// What `hac import jsbsim` was asked for.
#[derive(Debug, Clone)]
pub struct Request {
    pub aircraft: String,
    pub condition: Condition,
    /// The controller's sample rate.
    pub rate_hz: f64,
    pub axis: Axis,
}

/// Which partition of the aircraft the spec is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    Longitudinal,
    Lateral,
}

impl Axis {
    /// By its name on the command line.
    pub fn parse(name: &str) -> Option<Axis> {
        match name {
            "longitudinal" => Some(Axis::Longitudinal),
            "lateral" => Some(Axis::Lateral),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Axis::Longitudinal => "longitudinal",
            Axis::Lateral => "lateral",
        }
    }

    /// JSBSim's state names of x_p, in the order of the spec.
    pub fn inner(self) -> &'static [&'static str] {
        match self {
            Axis::Longitudinal => &["Alpha", "Q"],
            Axis::Lateral => &["Beta", "P", "R"],
        }
    }

    /// JSBSim's state names of x_g.
    pub fn outer(self) -> &'static [&'static str] {
        match self {
            Axis::Longitudinal => &["Theta", "Alt"],
            Axis::Lateral => &["Phi", "Psi"],
        }
    }

    /// JSBSim's input names of u.
    pub fn inputs(self) -> &'static [&'static str] {
        match self {
            Axis::Longitudinal => &["DeCmd"],
            Axis::Lateral => &["DaCmd", "DrCmd"],
        }
    }
}

/// The spec and what was found on the way.
#[derive(Debug, Clone)]
pub struct Imported {
    pub spec: String,
    pub linearisation: Linearisation,
    /// The short-period numbers, for the header and the CLI.
    pub partition: Partition,
}

/// The thesis's partition of the longitudinal linearisation, in base units (ft, s, rad) and per
/// unit of JSBSim's normalised elevator command.
#[derive(Debug, Clone)]
pub struct Partition {
    pub axis: Axis,
    pub a_p: DMatrix<f64>,
    pub b_p: DMatrix<f64>,
    /// Outer states into the short period (the thesis's B_gd).
    pub b_gd: DMatrix<f64>,
    pub a_g: DMatrix<f64>,
    /// Short period into the kinematics (B_gp).
    pub b_gp: DMatrix<f64>,
    /// The elevator command straight into the kinematics: left out of (1.1), so reported.
    pub b_g: DMatrix<f64>,
    /// Radians of elevator per unit of command about this trim (`fcs/elevator-pos-rad` over
    /// the summed command `fcs/elevator-cmd-norm + fcs/pitch-trim-cmd-norm`); NaN for the
    /// lateral axis.
    pub elevator_rad_per_unit: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    Jsbsim(#[from] jsbsim::JsbsimError),
    #[error("the imported spec does not compile (a bug in the importer): {0}")]
    Spec(String),
}

/// Trim, linearise and write the spec.
pub fn jsbsim(req: &Request) -> Result<Imported, ImportError> {
    let lin = jsbsim::linearise(&req.aircraft, req.condition)?;
    let partition = partition(&lin, req.axis)?;
    let spec = render(req, &lin, &partition);
    hac_dsl::compile("imported.spec", &spec).map_err(|e| ImportError::Spec(e.plain()))?;
    Ok(Imported {
        spec,
        linearisation: lin,
        partition,
    })
}

/// The sub-blocks of A and B for the partition.
pub fn partition(lin: &Linearisation, axis: Axis) -> Result<Partition, jsbsim::JsbsimError> {
    let idx = |names: &[&str]| -> Result<Vec<usize>, jsbsim::JsbsimError> {
        names.iter().map(|n| lin.state(n)).collect()
    };
    let (p, g) = (idx(axis.inner())?, idx(axis.outer())?);
    let us: Vec<usize> = axis
        .inputs()
        .iter()
        .map(|n| lin.input(n))
        .collect::<Result<_, _>>()?;
    let a = |rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| lin.a[rows[i]][cols[j]])
    };
    let b = |rows: &[usize]| DMatrix::from_fn(rows.len(), us.len(), |i, j| lin.b[rows[i]][us[j]]);
    let elevator_rad_per_unit = match axis {
        Axis::Longitudinal => {
            let summed =
                lin.property("fcs/elevator-cmd-norm")? + lin.property("fcs/pitch-trim-cmd-norm")?;
            let surface = lin.property("fcs/elevator-pos-rad")?;
            if summed.abs() > 1e-9 {
                (surface / summed).abs()
            } else {
                f64::NAN
            }
        }
        Axis::Lateral => f64::NAN,
    };
    Ok(Partition {
        axis,
        a_p: a(&p, &p),
        b_p: b(&p),
        b_gd: a(&p, &g),
        a_g: a(&g, &g),
        b_gp: a(&g, &p),
        b_g: b(&g),
        elevator_rad_per_unit,
    })
}

/// A matrix literal of the spec language, every entry in shortest round-trip form.
pub(crate) fn literal(m: &DMatrix<f64>) -> String {
    let rows: Vec<String> = (0..m.nrows())
        .map(|i| {
            (0..m.ncols())
                .map(|j| format!("{:?}", clean(m[(i, j)])))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .collect();
    format!("[{}]", rows.join("; "))
}

/// Central differences leave 1e-12-level noise where an entry is structurally zero (theta into
/// alpha-dot at level flight, say): flush it so the spec says zero.
fn clean(v: f64) -> f64 {
    if v.abs() < 1e-10 {
        0.0
    } else {
        v
    }
}

fn render(req: &Request, lin: &Linearisation, p: &Partition) -> String {
    let mut s = String::new();
    match p.axis {
        Axis::Longitudinal => {
            header(&mut s, req, lin, p);
            plant(&mut s, req, lin, p);
            scenarios(&mut s, p);
            vehicle(&mut s, req, lin, p);
        }
        Axis::Lateral => crate::import_lateral::render(&mut s, req, lin, p),
    }
    s
}

/// The aircraft itself as the spec's vehicle, and the scenarios that fly it in JSBSim.
fn vehicle(s: &mut String, req: &Request, lin: &Linearisation, p: &Partition) {
    let (psi, _) = uncertainty(p);
    let unc = format!("uncertainty {{ Lambda = 0.5  Psi_p = {} }}", literal(&psi));
    let block = vehicle_block(
        &req.aircraft,
        req.condition,
        &[
            ("alpha", "aero/alpha-rad"),
            ("q", "velocities/q-rad_sec"),
            ("theta", "attitude/theta-rad"),
            ("h", "position/h-sl-ft"),
            ("elevator", "fcs/elevator-cmd-norm"),
        ],
        &[
            ("vc", "velocities/vc-kts"),
            ("elevator_rad", "fcs/elevator-pos-rad"),
        ],
    );
    let text = VEHICLE
        .replace("{version}", jsbsim::JSBSIM_VERSION)
        .replace("{vehicle}", &block)
        .replace("{unc}", &unc)
        .replace("{cg}", &format!("{:.1}", 0.05 * mac_in(lin)))
        .replace("{mac}", &format!("{:.1}", mac_in(lin)));
    s.push_str(&text);
}

/// The mean aerodynamic chord in inches (the physical scenarios shift the CG by 5 % of it).
fn mac_in(lin: &Linearisation) -> f64 {
    12.0 * lin.property("metrics/cbarw-ft").unwrap_or(f64::NAN)
}

/// The condition as `hac import`'s arguments: `--speed 300kt` or `--mach 0.9`.
pub(crate) fn speed_arg(c: Condition) -> String {
    match c.speed {
        Speed::CalibratedKts(v) => format!("--speed {v}kt"),
        Speed::Mach(m) => format!("--mach {m}"),
    }
}

/// An import's `vehicle jsbsim` block: the aircraft trimmed at the condition, one JSBSim step
/// per controller sample, the property of each design state and input, and the logged ones.
pub(crate) fn vehicle_block(
    aircraft: &str,
    c: Condition,
    properties: &[(&str, &str)],
    log: &[(&str, &str)],
) -> String {
    let speed = match c.speed {
        Speed::CalibratedKts(v) => {
            format!("speed = {v:?} kt              # calibrated (ic/vc-kts)")
        }
        Speed::Mach(m) => format!("mach = {m:?}"),
    };
    let mut b = format!(
        "vehicle jsbsim {{\n  aircraft = \"{aircraft}\"\n  altitude = {:?} ft\n  {speed}\n  \
         steps = 1                          # JSBSim steps per controller sample\n  properties {{\n",
        c.altitude_ft
    );
    for (name, prop) in properties {
        let _ = writeln!(b, "    {name} = \"{prop}\"");
    }
    let logged: Vec<String> = log.iter().map(|(n, p)| format!("{n} = \"{p}\"")).collect();
    let _ = write!(b, "  }}\n  log {{ {} }}\n}}", logged.join("  "));
    b
}

/// The `vehicle jsbsim` block and its scenarios, with `{...}` filled in by [`vehicle`].
const VEHICLE: &str = r#"
# The aircraft itself: `model = nonlinear` scenarios fly it in JSBSim {version} (the official
# Python package) in lockstep with the controller: one JSBSim step per controller sample, the
# trim above, the design states read from these properties, the elevator written as its trim
# value plus the command (docs/jsbsim.md).
{vehicle}

# The scenarios above, flown in JSBSim. The altitude step is 100 ft, not 500: on the B747 the
# 500 ft step asks for more elevator than the aircraft has (docs/jsbsim.md). A flight whose
# alpha leaves 10 deg from the trim has departed (and one whose theta leaves 20 deg, where the
# altitude is held; a pitch-rate command lets theta wander by design).
scenario jsbsim_inner "pitch-rate tracking in JSBSim" {
  duration = 60 s
  model = nonlinear
  command q = square(1 deg/s, period = 20 s)
  bound alpha = 10 deg
}

scenario jsbsim_outer "100 ft altitude step in JSBSim" {
  duration = 120 s
  model = nonlinear
  command h = step(100 ft, at = 10 s)
  bound alpha = 10 deg  bound theta = 20 deg
}

scenario jsbsim_uncertain_baseline "pitch-rate tracking in JSBSim, uncertainty at 10 s, baseline" {
  duration = 60 s
  model = nonlinear
  command q = square(1 deg/s, period = 20 s)
  at 10 s: {unc}
  bound alpha = 10 deg
}

scenario jsbsim_uncertain_adaptive "pitch-rate tracking in JSBSim, uncertainty at 10 s, adaptive" {
  duration = 60 s
  model = nonlinear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: {unc}
  bound alpha = 10 deg
}

# The aircraft itself changed at 10 s: every surface at half its effectiveness, and the CG 5 % of
# the mean aerodynamic chord ({mac} in) aft, the weight unchanged. JSBSim flies a generated copy of
# the aircraft for these (a gain after each surface, a point mass that moves: docs/jsbsim.md).
scenario jsbsim_physical_baseline "pitch-rate tracking in JSBSim, half elevator and CG aft at 10 s, baseline" {
  duration = 60 s
  model = nonlinear
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { surface_effectiveness = 0.5  cg_shift_aft = {cg} in }
  bound alpha = 10 deg
}

scenario jsbsim_physical_adaptive "pitch-rate tracking in JSBSim, half elevator and CG aft at 10 s, adaptive" {
  duration = 60 s
  model = nonlinear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { surface_effectiveness = 0.5  cg_shift_aft = {cg} in }
  bound alpha = 10 deg
}

# The adaptive loop over the aircraft's own physical uncertainty: the elevator from a quarter to
# fully effective (the other surfaces at half, as in the scenario), the CG from nominal to 5 % of
# the MAC aft, the onset from 5 to 20 s; a sample fails when it departs (the scenario's bound).
# Each sample is a JSBSim flight in lockstep: `hac campaign SPEC jsbsim_physical_robustness`
# (docs/campaigns.md).
campaign jsbsim_physical_robustness "elevator effectiveness, CG shift and onset in JSBSim" {
  scenario = jsbsim_physical_adaptive
  samples = 16
  sampling = latin
  seed = 1
  vary uncertainty.elevator_effectiveness = uniform(0.25, 1)
  vary uncertainty.cg_shift_aft = uniform(0 in, {cg} in)
  vary uncertainty.at = uniform(5 s, 20 s)
}
"#;

fn header(s: &mut String, req: &Request, lin: &Linearisation, p: &Partition) {
    let prop = |n: &str| lin.property(n).unwrap_or(f64::NAN);
    let cond = jsbsim::describe(req.condition);
    let speed_arg = speed_arg(req.condition);
    let _ = writeln!(
        s,
        "# {aircraft} longitudinal, imported from JSBSim {ver} by\n\
         #   hac import jsbsim --aircraft {aircraft} --altitude {alt}ft {speed_arg}\n\
         # Trimmed by JSBSim (FGFDMExec::DoTrim, full trim, engines running, wings level, gamma 0) at\n\
         # {cond}: V = {v:.2} ft/s, Mach {mach:.4}, qbar {qbar:.1} psf, alpha = {alpha:.3} deg,\n\
         # theta = {theta:.3} deg, fcs/pitch-trim-cmd-norm = {trim:.4}, fcs/elevator-pos-rad = {epos:.4},\n\
         # fcs/throttle-cmd-norm = {thr:.4}, weight {w:.0} lb, CG x {cg:.1} in.",
        aircraft = lin.aircraft,
        ver = lin.jsbsim,
        alt = req.condition.altitude_ft,
        v = prop("velocities/vtrue-fps"),
        mach = prop("velocities/mach"),
        qbar = prop("aero/qbar-psf"),
        alpha = prop("aero/alpha-rad").to_degrees(),
        theta = prop("attitude/theta-rad").to_degrees(),
        trim = prop("fcs/pitch-trim-cmd-norm"),
        epos = prop("fcs/elevator-pos-rad"),
        thr = prop("fcs/throttle-cmd-norm"),
        w = prop("inertia/weight-lbs"),
        cg = prop("inertia/cg-x-in"),
    );
    let _ = writeln!(
        s,
        "#\n\
         # Matrices: jsbsim.FGLinearization about that trim (central differences of JSBSim's own\n\
         # equations, the FCS run statically):\n\
         #   states {states}\n\
         #   inputs {inputs}\n\
         # The partition takes x_p = [Alpha, Q], x_g = [Theta, Alt] and the input DeCmd: A_p, B_gd,\n\
         # A_g, B_gp are blocks of its A, B_p of its B (alpha-dot effects are folded into A, as in\n\
         # the thesis's (2.68)). Vt is left out of the design model (the thesis's 747 leaves\n\
         # airspeed out too); `hac import` closes the designed inner loop on the whole model and\n\
         # prints its modes.\n\
         #\n\
         # The input `elevator` is JSBSim's DeCmd, `fcs/elevator-cmd-norm` (normalised, -1 to 1),\n\
         # which the FCS adds to the pitch trim (fcs/pitch-trim-cmd-norm) before mapping it to the\n\
         # surface; about this trim one unit is {rad:.4} rad ({deg:.2} deg) of elevator\n\
         # (fcs/elevator-pos-rad over the summed command). FGLinearization runs the FCS statically:\n\
         # its filters, integrators and rate limits are not in A and B.\n\
         # {dynamics}",
        states = lin.x_names.join(", "),
        inputs = lin.u_names.join(", "),
        dynamics = fcs_dynamics_text(lin, Axis::Longitudinal).replace('\n', "\n# "),
        rad = p.elevator_rad_per_unit,
        deg = p.elevator_rad_per_unit.to_degrees(),
    );
    let per_rad = p.elevator_rad_per_unit;
    let _ = writeln!(
        s,
        "#\n\
         # Short period here against the thesis's 747 (Sec. 2.4.2, (2.68): 40,000 ft, Mach 0.9):\n\
         #   A_p = {ap}   thesis [-0.40069, 1; -1.5943, -0.54]\n\
         #   B_p = {bp} per unit = [{ba:.6}; {bq:.4}] per rad   thesis [-0.021355; -1.22]\n\
         #   B_g (elevator into theta, h; not in the form (1.1), left out) = {bg}",
        ap = literal(&p.a_p),
        bp = literal(&p.b_p),
        ba = p.b_p[(0, 0)] / per_rad,
        bq = p.b_p[(1, 0)] / per_rad,
        bg = literal(&p.b_g),
    );
}

/// What the method assumes of the FCS and whether this aircraft's channels of `axis` meet it.
pub fn fcs_dynamics_text(lin: &Linearisation, axis: Axis) -> String {
    let (channels, command, rate) = match axis {
        Axis::Longitudinal => ("pitch channel", "DeCmd", "pitch rate"),
        Axis::Lateral => (
            "roll and yaw channels",
            "DaCmd and DrCmd",
            "roll and yaw rate",
        ),
    };
    let mine: Vec<&jsbsim::FcsComponent> = lin
        .fcs_dynamics
        .iter()
        .filter(|c| c.axis == axis.name() || (c.axis.is_empty() && axis == Axis::Longitudinal))
        .collect();
    if mine.is_empty() {
        format!(
            "The aircraft's {channels} has no component with dynamics (no actuator, filter,\n\
             integrator or rate limit): the relative degree from command to {rate} is one, as\n\
             the method assumes."
        )
    } else {
        let list: Vec<String> = mine
            .iter()
            .map(|c| format!("{} `{}` ({})", c.kind, c.name, c.channel))
            .collect();
        format!(
            "WARNING: the aircraft's {channels} has components with dynamics: {}.\n\
             They lie between {command} and the surface, outside this design model: the command\n\
             is not a surface command, the relative degree may exceed one, and a design\n\
             certified here says nothing about them.",
            list.join(", ")
        )
    }
}

/// The uncertainty the scenarios fly: the elevator at half its effectiveness (Lambda = 0.5) and
/// `Psi` that removes the static stability: in (1.6), `x_p' = A_p x_p + B_p (Lambda u + Psi_p^T
/// x_p)`, so `A_p(2,1) + B_p(2) psi_alpha = 0`. Returns (Psi_p, Psi_max for the design).
fn uncertainty(p: &Partition) -> (DMatrix<f64>, f64) {
    let psi_alpha = -p.a_p[(1, 0)] / p.b_p[(1, 0)];
    let psi = DMatrix::from_column_slice(2, 1, &[psi_alpha, 0.0]);
    // A bound with room: four times the flown ||Psi||, up to 1, 2 or 5 times a power of ten.
    // The physical scenarios' uncertainty is not of the form (1.6) and is larger in effect;
    // with less room (8 or 10 for the 747) its altitude loop in JSBSim departs (docs/jsbsim.md).
    let bound = 4.0 * psi.norm();
    let mag = 10f64.powf(bound.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .find(|k| k * mag >= bound)
        .unwrap_or(10.0);
    (psi, step * mag)
}

/// `actuator` blocks for the inputs whose command the FCS clips (with their trim), the limits
/// rounded inwards to four decimals so that the controller's own output limit never asks for
/// more than the clip lets through; and the robust knobs that go with them (empty when nothing is
/// clipped).
pub(crate) fn clipped_actuators(lin: &Linearisation, inputs: &[(&str, &str)]) -> (String, String) {
    let mut blocks = String::new();
    let mut limited = false;
    for (name, property) in inputs {
        let Some(c) = lin.clip(property) else {
            continue;
        };
        let (lo, hi) = ((c.min * 1e4).ceil() / 1e4, (c.max * 1e4).floor() / 1e4);
        if lo < 0.0 && 0.0 < hi {
            limited = true;
            let _ = writeln!(
                blocks,
                "  actuator {name} {{ min = {lo:.4}  max = {hi:.4} }}   # the FCS's clip of {property} plus its trim (`{}`), about trim",
                c.component
            );
        } else {
            // The trim sits at (or beyond) the clip: no range about it to limit the command to.
            let _ = writeln!(
                blocks,
                "  # no actuator for {name}: the trim is at the FCS's clip of {property} (`{}`, {:.4} .. {:.4} about trim)",
                c.component, c.min, c.max
            );
        }
    }
    let knobs = if !limited {
        String::new()
    } else {
        "      saturation = hedge  anti_windup = auto   # the robust law at the FCS's clip (docs/robust-adaptation.md)\n"
            .to_string()
    };
    (blocks, knobs)
}

fn plant(s: &mut String, req: &Request, lin: &Linearisation, p: &Partition) {
    let r_per_unit = |r_per_rad2: f64| r_per_rad2 * p.elevator_rad_per_unit.powi(2);
    let (_, psi_max) = uncertainty(p);
    let (actuators, robust) = clipped_actuators(lin, &[("elevator", "fcs/elevator-cmd-norm")]);
    let _ = writeln!(
        s,
        "\ntitle \"JSBSim {aircraft} longitudinal at {condition} (imported)\"\nunits us\n\n\
         subsystem longitudinal {{\n  \
           states inner [alpha: deg, q: deg/s] outer [theta: deg, h: ft]\n  \
           inputs [elevator]                    # DeCmd: fcs/elevator-cmd-norm\n\
         {actuators}\n  \
           A_p  = {ap}\n  \
           B_p  = {bp}\n  \
           B_gd = {bgd}\n  \
           A_g  = {ag}\n  \
           B_gp = {bgp}\n\n  \
           measure  q, h\n  \
           regulate q, h\n\n  \
           design {{\n    \
             rate = {rate} Hz\n    \
             uncertainty {{ sign_Lambda = [1]  Psi_max = {psi_max} }}   # the scenarios' Psi with room (import)\n    \
             inner {{\n      \
               Q = diag(0, 0, 1000)  R = {r_in:?}   # the thesis's 747 weights (R = 1 per rad^2 of elevator)\n      \
               X = auto\n      \
               Gamma = 1e6                      # ours: measured on the 747 import (docs/jsbsim.md)\n\
         {robust}    \
             }}\n    \
             outer {{\n      \
               Q = diag(0, 10, 0, 0, 10, 10)  R = {r_out:?}   # Sec. 3.7.2's weights (R = 1e8 per rad^2)\n      \
               X_D = auto  P_Lambda = eye(2)  Q_g = auto\n    \
             }}\n  \
           }}\n}}",
        aircraft = req.aircraft,
        condition = jsbsim::describe(req.condition),
        ap = literal(&p.a_p),
        bp = literal(&p.b_p),
        bgd = literal(&p.b_gd),
        ag = literal(&p.a_g),
        bgp = literal(&p.b_gp),
        rate = req.rate_hz,
        r_in = r_per_unit(1.0),
        r_out = r_per_unit(1e8),
    );
}

fn scenarios(s: &mut String, p: &Partition) {
    let (psi, _) = uncertainty(p);
    let unc = format!("uncertainty {{ Lambda = 0.5  Psi_p = {} }}", literal(&psi));
    let _ = writeln!(
        s,
        "\n# Default scenarios of `hac import`, on the linear model of this spec: the inner loop\n\
         # tracks a pitch-rate square wave; the outer loop a 500 ft altitude step; the same\n\
         # pitch-rate command under the uncertainty (elevator at half its effectiveness, the static\n\
         # stability removed: A_p(2,1) to zero) with the baseline alone and with adaptation.\n\
         scenario inner \"pitch-rate tracking, inner loop\" {{\n  \
           duration = 60 s\n  model = linear\n  \
           command q = square(1 deg/s, period = 20 s)\n}}\n\n\
         scenario outer \"500 ft altitude step through the outer loop\" {{\n  \
           duration = 120 s\n  model = linear\n  \
           command h = step(500 ft, at = 10 s)\n}}\n\n\
         scenario inner_uncertain_baseline \"pitch-rate tracking, uncertainty at 10 s, baseline\" {{\n  \
           duration = 60 s\n  model = linear\n  \
           command q = square(1 deg/s, period = 20 s)\n  \
           at 10 s: {unc}\n}}\n\n\
         scenario inner_uncertain_adaptive \"pitch-rate tracking, uncertainty at 10 s, adaptive\" {{\n  \
           duration = 60 s\n  model = linear\n  adaptation = on\n  \
           command q = square(1 deg/s, period = 20 s)\n  \
           at 10 s: {unc}\n}}"
    );
}

/// The designed inner loop (baseline, adaptation off, outer loop open) closed on JSBSim's whole
/// linear model: the certificate's coupled loop (`[x; x_g; x_m]`, [`hac_synth::sampled::inner_loop`])
/// with its plant states read off the whole state ([`rewired`]). The design model's own
/// spectrum of this loop is `Modes::coupled`.
pub fn whole_model_loop(
    lin: &Linearisation,
    axis: Axis,
    d: &hac_synth::SubsystemDesign,
) -> Result<DMatrix<f64>, jsbsim::JsbsimError> {
    let pl = &d.plant;
    let ng = pl.outer.as_ref().map_or(0, |o| o.a_g.nrows());
    let m = hac_synth::sampled::inner_loop(pl, &d.inner, true);
    rewired(lin, axis, d, &m, pl.a.nrows(), ng)
}

/// The designed closed outer loop (Theorem 5's nominal loop, `[x; x_g; x_m; x_gm; x_fm]`) on
/// JSBSim's whole linear model ([`rewired`]). `None` without an outer loop.
pub fn whole_model_outer_loop(
    lin: &Linearisation,
    axis: Axis,
    d: &hac_synth::SubsystemDesign,
) -> Option<Result<DMatrix<f64>, jsbsim::JsbsimError>> {
    let cl = &d.outer.as_ref()?.closed_loop;
    Some(rewired(lin, axis, d, &cl.a, cl.layout[0].1, cl.layout[1].1))
}

/// A designed loop `m` in a state that starts `[x (n: x_p, x_e); x_g (ng); x_m (n); ...]`, with
/// its plant states `x_p`, `x_g` replaced by JSBSim's whole state: the plant rows become
/// `x_full' = A x_full + B u` with `u = K_x^T x_m` (the law, no adaptation), and every
/// controller row reads `x_p`, `x_g` off the whole state.
fn rewired(
    lin: &Linearisation,
    axis: Axis,
    d: &hac_synth::SubsystemDesign,
    m: &DMatrix<f64>,
    n: usize,
    ng: usize,
) -> Result<DMatrix<f64>, jsbsim::JsbsimError> {
    let (inner, outer) = (axis.inner(), axis.outer());
    let n_p = inner.len();
    let full: Vec<usize> = inner
        .iter()
        .chain(outer[..ng].iter())
        .map(|s| lin.state(s))
        .collect::<Result<_, _>>()?;
    // The design's plant states, in the order of `full`, and the controller's.
    let plant: Vec<usize> = (0..n_p).chain(n..n + ng).collect();
    let ctrl: Vec<usize> = (0..m.nrows()).filter(|i| !plant.contains(i)).collect();
    let us: Vec<usize> = axis
        .inputs()
        .iter()
        .map(|n| lin.input(n))
        .collect::<Result<_, _>>()?;
    let (nf, nc) = (lin.x_names.len(), ctrl.len());
    let sel = DMatrix::from_fn(plant.len(), nf, |i, j| f64::from(u8::from(full[i] == j)));
    // u = K_x^T x_m: x_m starts at n + ng in the loop's state.
    let k_t = d.inner.k_x.transpose();
    let mut u = DMatrix::zeros(k_t.nrows(), nc);
    for (c, &i) in ctrl.iter().enumerate() {
        if (n + ng..2 * n + ng).contains(&i) {
            u.column_mut(c).copy_from(&k_t.column(i - n - ng));
        }
    }
    let a_f = DMatrix::from_fn(nf, nf, |i, j| lin.a[i][j]);
    let b_f = DMatrix::from_fn(nf, us.len(), |i, j| lin.b[i][us[j]]);
    let m_cp = DMatrix::from_fn(nc, plant.len(), |i, j| m[(ctrl[i], plant[j])]);
    let m_cc = DMatrix::from_fn(nc, nc, |i, j| m[(ctrl[i], ctrl[j])]);
    let mut out = DMatrix::zeros(nf + nc, nf + nc);
    out.view_mut((0, 0), (nf, nf)).copy_from(&a_f);
    out.view_mut((0, nf), (nf, nc)).copy_from(&(&b_f * &u));
    out.view_mut((nf, 0), (nc, nf)).copy_from(&(&m_cp * &sel));
    out.view_mut((nf, nf), (nc, nc)).copy_from(&m_cc);
    Ok(out)
}

/// One loop's verdict on the whole model: its modes, and the eigenvalues right of `1e-6` with
/// their doubling times. Returns whether it is stable.
fn verdict(s: &mut String, what: &str, zeros: &str, e: &[Complex<f64>]) -> bool {
    modes_table(s, &format!("JSBSim's whole model, {what}"), e);
    let tol = 1e-6;
    let unstable: Vec<_> = e.iter().filter(|z| z.re > tol && z.im >= 0.0).collect();
    if unstable.is_empty() {
        let _ = writeln!(
            s,
            "the designed {what} is stable on the whole model (no eigenvalue right of {tol:e}{zeros})"
        );
        true
    } else {
        let _ = writeln!(
            s,
            "the designed {what} is UNSTABLE on the whole model: {} (modes the partition \
             leaves out couple back; see docs/jsbsim.md)",
            unstable
                .iter()
                .map(|z| format!(
                    "{:.4}{:+.4}i (doubling in {:.0} s)",
                    z.re,
                    z.im,
                    std::f64::consts::LN_2 / z.re
                ))
                .collect::<Vec<_>>()
                .join(", ")
        );
        false
    }
}

/// Natural frequency and damping of an eigenvalue, for a mode table.
pub fn mode(z: Complex<f64>) -> (f64, f64) {
    let w = z.norm();
    (w, if w > 0.0 { -z.re / w } else { f64::NAN })
}

/// Design the imported spec and close its inner loop on the whole model: the text `hac import`
/// prints, and whether the design certified and that loop is stable.
pub fn assess(imported: &Imported, path: &std::path::Path) -> (String, bool) {
    let mut s = String::new();
    let shown = path.display().to_string();
    let spec = match hac_dsl::compile(&shown, &imported.spec) {
        Ok(spec) => spec,
        Err(e) => return (format!("{}\n", e.plain()), false),
    };
    let lin = &imported.linearisation;
    let open = hac_synth::numeric::eigenvalues(&DMatrix::from_fn(
        lin.x_names.len(),
        lin.x_names.len(),
        |i, j| lin.a[i][j],
    ))
    .unwrap_or_default();
    modes_table(&mut s, "JSBSim's whole linear model, open loop", &open);
    let axis = imported.partition.axis;
    let text = fcs_dynamics_text(lin, axis);
    if text.starts_with("WARNING") {
        let _ = writeln!(s, "{}", text.replace('\n', " "));
    }
    let design = match hac_synth::synthesize(&spec) {
        Ok(d) => d,
        Err(errors) => {
            let _ = writeln!(s, "the imported design does not certify:");
            for e in errors {
                let _ = writeln!(s, "  {e}");
            }
            let _ = writeln!(s, "tune the knobs in {shown} (docs/jsbsim.md)");
            return (s, false);
        }
    };
    let sub = &design.subsystems[0];
    let _ = writeln!(
        s,
        "design certified ({} checks)",
        sub.certificate.checks.len()
    );
    if let Some(coupled) = &sub.modes.coupled {
        modes_table(
            &mut s,
            "design model, inner loop closed (outer open)",
            coupled,
        );
    }
    let (inner_zeros, outer_zeros) = match axis {
        Axis::Longitudinal => (
            "; the zeros are the kinematics the inner loop does not close: heading, position, altitude",
            "; the zeros are heading and position, which the longitudinal loops do not close",
        ),
        Axis::Lateral => (
            "; the zeros are the kinematics the inner loop does not close: heading, position, altitude",
            "; the zeros are position and altitude, which the lateral loops do not close",
        ),
    };
    let whole = match whole_model_loop(lin, axis, sub) {
        Ok(m) => hac_synth::numeric::eigenvalues(&m).unwrap_or_default(),
        Err(e) => return (format!("{s}{e}\n"), false),
    };
    let inner_ok = verdict(
        &mut s,
        "inner loop closed (outer open)",
        inner_zeros,
        &whole,
    );
    let outer_ok = match whole_model_outer_loop(lin, axis, sub) {
        None => true,
        Some(Err(e)) => return (format!("{s}{e}\n"), false),
        Some(Ok(m)) => {
            let e = hac_synth::numeric::eigenvalues(&m).unwrap_or_default();
            verdict(&mut s, "outer loop closed", outer_zeros, &e)
        }
    };
    (s, inner_ok && outer_ok)
}

/// Eigenvalues with frequency and damping, one per line, conjugate pairs once.
fn modes_table(s: &mut String, title: &str, e: &[Complex<f64>]) {
    let mut e: Vec<_> = e.iter().filter(|z| z.im >= 0.0).copied().collect();
    e.sort_by(|a, b| b.re.total_cmp(&a.re));
    let _ = writeln!(s, "{title}:");
    for z in e {
        let (w, zeta) = mode(z);
        let pair = if z.im > 0.0 { " (pair)" } else { "" };
        let _ = writeln!(
            s,
            "  {:>11.5} {:+.5}i   wn {:>9.5} rad/s   zeta {:>8.4}{pair}",
            z.re, z.im, w, zeta
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole-model loops, given a "whole model" that is the partition itself (states Alpha,
    /// Q, Theta, Alt; no Vt, nothing lateral), must be the design's own loops: the same
    /// eigenvalues as `Modes::coupled` (inner loop closed, outer open) and as the outer design's
    /// closed loop. This checks the re-wiring (which rows read which states, `u = K_x^T x_m`)
    /// without JSBSim.
    #[test]
    fn on_the_partition_itself_the_whole_model_loops_are_the_designs() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/b747-jsbsim.spec");
        let spec = hac_dsl::load(path).unwrap();
        let design = hac_synth::synthesize(&spec).unwrap();
        let d = &design.subsystems[0];
        let pl = &spec.subsystems[0].plant;
        let mut a = DMatrix::zeros(4, 4);
        a.view_mut((0, 0), (2, 2)).copy_from(&pl.a_p);
        let og = pl.outer.as_ref().unwrap();
        a.view_mut((0, 2), (2, 2)).copy_from(&og.b_gd);
        a.view_mut((2, 0), (2, 2)).copy_from(&og.b_gp);
        a.view_mut((2, 2), (2, 2)).copy_from(&og.a_g);
        let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|i| m.row(i).iter().copied().collect())
                .collect()
        };
        let mut b = DMatrix::zeros(4, 1);
        b.view_mut((0, 0), (2, 1)).copy_from(&pl.b_p);
        let lin: Linearisation = serde_json::from_value(serde_json::json!({
            "jsbsim": "none", "aircraft": "partition", "properties": {},
            "x_names": ["Alpha", "Q", "Theta", "Alt"], "x_units": ["rad", "rad/s", "rad", "ft"],
            "u_names": ["DeCmd"], "u_units": ["norm"], "x0": [0.0, 0.0, 0.0, 0.0], "u0": [0.0],
            "A": rows(&a), "B": rows(&b),
        }))
        .unwrap();
        let sorted = |mut e: Vec<Complex<f64>>| {
            e.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
            e
        };
        let same = |got: Vec<Complex<f64>>, want: Vec<Complex<f64>>| {
            let (got, want) = (sorted(got), sorted(want));
            assert_eq!(got.len(), want.len());
            let scale = want.iter().map(|z| z.norm()).fold(1.0, f64::max);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).norm() <= 1e-9 * scale, "{g} vs {w}");
            }
        };
        let inner = whole_model_loop(&lin, Axis::Longitudinal, d).unwrap();
        same(
            hac_synth::numeric::eigenvalues(&inner).unwrap(),
            d.modes.coupled.clone().unwrap(),
        );
        let outer = whole_model_outer_loop(&lin, Axis::Longitudinal, d)
            .unwrap()
            .unwrap();
        same(
            hac_synth::numeric::eigenvalues(&outer).unwrap(),
            d.outer.as_ref().unwrap().closed_loop.eigenvalues.clone(),
        );
    }

    /// The FCS's clip becomes the actuator (rounded inwards) and brings the robust law; a trim at
    /// the clip gives a comment and no limit (a spec whose limits do not contain the trim would
    /// be refused by `hac check`); no clip gives nothing.
    #[test]
    fn clips_become_actuators_only_when_the_trim_lies_inside() {
        let lin = |clips: serde_json::Value| -> Linearisation {
            serde_json::from_value(serde_json::json!({
                "jsbsim": "none", "aircraft": "t", "properties": {}, "fcs_clips": clips,
                "x_names": [], "x_units": [], "u_names": [], "u_units": [], "x0": [], "u0": [],
                "A": [], "B": [],
            }))
            .unwrap()
        };
        let inputs = [("elevator", "fcs/elevator-cmd-norm")];
        let clip = |lo: f64, hi: f64| {
            serde_json::json!([{"property": "fcs/elevator-cmd-norm", "min": lo, "max": hi,
                                "component": "Pitch Trim Sum", "channel": "Pitch"}])
        };
        let (blocks, knobs) = clipped_actuators(&lin(clip(-0.810_36, 1.189_64)), &inputs);
        assert!(
            blocks.starts_with("  actuator elevator { min = -0.8103  max = 1.1896 }"),
            "{blocks}"
        );
        assert!(knobs.contains("saturation = hedge  anti_windup = auto"));
        let (blocks, knobs) = clipped_actuators(&lin(clip(0.0, 2.0)), &inputs);
        assert!(
            blocks.starts_with("  # no actuator for elevator"),
            "{blocks}"
        );
        assert!(knobs.is_empty());
        let (blocks, knobs) = clipped_actuators(&lin(serde_json::json!([])), &inputs);
        assert!(blocks.is_empty() && knobs.is_empty());
    }
}
