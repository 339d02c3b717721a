//! `hac import jsbsim --axis lateral`: the spec text of the lateral-directional partition, as the
//! thesis's GHV lateral subsystem (Appendix A.3): x_p = [beta, p, r], x_g = [phi, psi], the
//! aileron and rudder commands; yaw rate regulated by the inner loop and heading by the outer,
//! roll rate, yaw rate, bank and heading measured. Bank is measured because the kinematic
//! coupling of bank into sideslip (g cos(theta) / V, in B_gd) reaches a direction of the outer
//! state that an unmeasured bank leaves out of reach of (3.41): the outer-loop synthesis refuses
//! the design with heading alone.

use std::fmt::Write as _;

use crate::import::{literal, speed_arg, vehicle_block, Partition, Request};
use crate::jsbsim::{self, Linearisation};

/// The whole spec of the lateral partition.
pub fn render(s: &mut String, req: &Request, lin: &Linearisation, p: &Partition) {
    let prop = |n: &str| lin.property(n).unwrap_or(f64::NAN);
    let block = vehicle_block(
        &lin.aircraft,
        req.condition,
        &[
            ("beta", "aero/beta-rad"),
            ("p", "velocities/p-rad_sec"),
            ("r", "velocities/r-rad_sec"),
            ("phi", "attitude/phi-rad"),
            ("psi", "attitude/psi-rad"),
            ("aileron", "fcs/aileron-cmd-norm"),
            ("rudder", "fcs/rudder-cmd-norm"),
        ],
        &[("h", "position/h-sl-ft"), ("vc", "velocities/vc-kts")],
    );
    let (actuators, robust) = crate::import::clipped_actuators(
        lin,
        &[
            ("aileron", "fcs/aileron-cmd-norm"),
            ("rudder", "fcs/rudder-cmd-norm"),
        ],
    );
    let text = TEMPLATE
        .replace("{actuators}", &actuators)
        .replace("{robust}", &robust)
        .replace("{aircraft}", &lin.aircraft)
        .replace("{version}", &lin.jsbsim)
        .replace("{alt}", &format!("{}", req.condition.altitude_ft))
        .replace("{speed_arg}", &speed_arg(req.condition))
        .replace("{vehicle}", &block)
        .replace("{cond}", &jsbsim::describe(req.condition))
        .replace("{v}", &format!("{:.2}", prop("velocities/vtrue-fps")))
        .replace("{mach}", &format!("{:.4}", prop("velocities/mach")))
        .replace("{qbar}", &format!("{:.1}", prop("aero/qbar-psf")))
        .replace(
            "{alpha}",
            &format!("{:.3}", prop("aero/alpha-rad").to_degrees()),
        )
        .replace("{states}", &lin.x_names.join(", "))
        .replace("{inputs}", &lin.u_names.join(", "))
        .replace(
            "{dynamics}",
            &crate::import::fcs_dynamics_text(lin, crate::import::Axis::Lateral)
                .replace('\n', "\n# "),
        )
        .replace("{bg}", &literal(&p.b_g))
        .replace("{ap}", &literal(&p.a_p))
        .replace("{bp}", &literal(&p.b_p))
        .replace("{bgd}", &literal(&p.b_gd))
        .replace("{ag}", &literal(&p.a_g))
        .replace("{bgp}", &literal(&p.b_gp))
        .replace("{rate}", &format!("{}", req.rate_hz));
    let _ = write!(s, "{text}");
}

/// The spec, with `{...}` filled in by [`render`].
const TEMPLATE: &str = r#"# {aircraft} lateral-directional, imported from JSBSim {version} by
#   hac import jsbsim --aircraft {aircraft} --altitude {alt}ft {speed_arg} --axis lateral
# Trimmed by JSBSim (FGFDMExec::DoTrim, full trim, engines running, wings level, gamma 0) at
# {cond}: V = {v} ft/s, Mach {mach}, qbar {qbar} psf, alpha = {alpha} deg.
#
# Matrices: jsbsim.FGLinearization about that trim (central differences of JSBSim's own
# equations, the FCS run statically):
#   states {states}
#   inputs {inputs}
# The partition takes x_p = [Beta, P, R], x_g = [Phi, Psi] and the inputs DaCmd, DrCmd: A_p,
# B_gd, A_g, B_gp are blocks of its A, B_p of its B, as the thesis's GHV lateral subsystem
# (Appendix A.3). The longitudinal states are left out: in a `model = nonlinear` flight the
# elevator stays at its trim. Inputs are JSBSim's normalised commands (fcs/aileron-cmd-norm,
# fcs/rudder-cmd-norm, -1 to 1).
# {dynamics}
#   B_g (aileron and rudder into phi, psi; not in the form (1.1), left out) = {bg}

title "JSBSim {aircraft} lateral-directional at {cond} (imported)"
units us

subsystem lateral {
  states inner [beta: deg, p: deg/s, r: deg/s] outer [phi: deg, psi: deg]
  inputs [aileron, rudder]             # DaCmd, DrCmd: fcs/aileron-cmd-norm, fcs/rudder-cmd-norm
{actuators}
  A_p  = {ap}
  B_p  = {bp}
  B_gd = {bgd}
  A_g  = {ag}
  B_gp = {bgp}

  # Yaw rate regulated by the inner loop, heading by the outer. Bank is measured: its coupling
  # into sideslip (B_gd) is out of reach of the outer loop with heading alone.
  measure  p, r, phi, psi
  regulate r, psi

  design {
    rate = {rate} Hz
    uncertainty { sign_Lambda = [1, 1]  Psi_max = 20 }
    inner {
      # The GHV lateral weights' structure (A.3.2: sideslip and the yaw-rate integrator), with
      # R = 1 per unit^2 of command: ours, measured on the 747 import (docs/jsbsim.md).
      Q = diag(1000, 0, 0, 1000)  R = diag(1, 1)
      X = auto
      Gamma = 1e6
{robust}    }
    outer {
      Q = diag(20, 1, 0, 0, 0, 0, 0.01)  R = 0.1      # the GHV lateral outer weights' structure
      X_D = auto  P_Lambda = diag(1000, 1)  Q_g = auto
    }
  }
}

# Default scenarios of `hac import`, on the linear model of this spec: the inner loop tracks a
# yaw-rate square wave; the outer loop a 5 deg heading step; the same step with both surfaces at
# half their effectiveness from 10 s (Lambda = 0.5), with the baseline alone and with adaptation.
scenario inner "yaw-rate tracking, inner loop" {
  duration = 60 s
  model = linear
  command r = square(0.5 deg/s, period = 20 s)
}

scenario outer "5 deg heading step through the outer loop" {
  duration = 120 s
  model = linear
  command psi = step(5 deg, at = 10 s)
}

scenario outer_uncertain_baseline "heading step, half surface effectiveness at 10 s, baseline" {
  duration = 120 s
  model = linear
  command psi = step(5 deg, at = 10 s)
  at 10 s: uncertainty { Lambda = [0.5, 0.5] }
}

scenario outer_uncertain_adaptive "heading step, half surface effectiveness at 10 s, adaptive" {
  duration = 120 s
  model = linear
  adaptation = on
  command psi = step(5 deg, at = 10 s)
  at 10 s: uncertainty { Lambda = [0.5, 0.5] }
}

# The aircraft itself: `model = nonlinear` scenarios fly it in JSBSim {version} in lockstep with
# the controller (docs/jsbsim.md). The elevator, throttle and pitch trim stay as trimmed.
{vehicle}

# The heading scenarios above, flown in JSBSim (the yaw-rate loop alone leaves bank to itself:
# the spiral mode takes the aircraft past 45 deg of bank in 8 s). A flight whose sideslip
# leaves 10 deg or bank 45 deg from the trim has departed.
scenario jsbsim_outer "5 deg heading step in JSBSim" {
  duration = 120 s
  model = nonlinear
  command psi = step(5 deg, at = 10 s)
  bound beta = 10 deg  bound phi = 45 deg
}

scenario jsbsim_uncertain_baseline "heading step in JSBSim, half the commands at 10 s, baseline" {
  duration = 120 s
  model = nonlinear
  command psi = step(5 deg, at = 10 s)
  at 10 s: uncertainty { Lambda = [0.5, 0.5] }
  bound beta = 10 deg  bound phi = 45 deg
}

scenario jsbsim_uncertain_adaptive "heading step in JSBSim, half the commands at 10 s, adaptive" {
  duration = 120 s
  model = nonlinear
  adaptation = on
  command psi = step(5 deg, at = 10 s)
  at 10 s: uncertainty { Lambda = [0.5, 0.5] }
  bound beta = 10 deg  bound phi = 45 deg
}

scenario jsbsim_physical_adaptive "heading step in JSBSim, every surface at half its effectiveness at 10 s, adaptive" {
  duration = 120 s
  model = nonlinear
  adaptation = on
  command psi = step(5 deg, at = 10 s)
  at 10 s: uncertainty { surface_effectiveness = 0.5 }
  bound beta = 10 deg  bound phi = 45 deg
}
"#;
