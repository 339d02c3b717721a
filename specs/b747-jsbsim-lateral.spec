# B747 lateral-directional, imported from JSBSim 1.3.3 by
#   hac import jsbsim --aircraft B747 --altitude 20000ft --speed 300kt --axis lateral
# Trimmed by JSBSim (FGFDMExec::DoTrim, full trim, engines running, wings level, gamma 0) at
# 20000 ft, 300 kt calibrated: V = 675.10 ft/s, Mach 0.6511, qbar 288.8 psf, alpha = 1.954 deg.
#
# Matrices: jsbsim.FGLinearization about that trim (central differences of JSBSim's own
# equations, the FCS run statically):
#   states Vt, Alpha, Theta, Q, Beta, Phi, P, Psi, R, Latitude, Longitude, Alt
#   inputs ThtlCmd, DaCmd, DeCmd, DrCmd
# The partition takes x_p = [Beta, P, R], x_g = [Phi, Psi] and the inputs DaCmd, DrCmd: A_p,
# B_gd, A_g, B_gp are blocks of its A, B_p of its B, as the thesis's GHV lateral subsystem
# (Appendix A.3). The longitudinal states are left out: in a `model = nonlinear` flight the
# elevator stays at its trim. Inputs are JSBSim's normalised commands (fcs/aileron-cmd-norm,
# fcs/rudder-cmd-norm, -1 to 1).
# The aircraft's roll and yaw channels has no component with dynamics (no actuator, filter,
# integrator or rate limit): the relative degree from command to roll and yaw rate is one, as
# the method assumes.
#   B_g (aileron and rudder into phi, psi; not in the form (1.1), left out) = [0.0, 0.0; 0.0, 0.0]

title "JSBSim B747 lateral-directional at 20000 ft, 300 kt calibrated (imported)"
units us

subsystem lateral {
  states inner [beta: deg, p: deg/s, r: deg/s] outer [phi: deg, psi: deg]
  inputs [aileron, rudder]             # DaCmd, DrCmd: fcs/aileron-cmd-norm, fcs/rudder-cmd-norm
  actuator aileron { min = -0.9999  max = 1.0000 }   # the FCS's clip of fcs/aileron-cmd-norm plus its trim (`Roll Trim Sum`), about trim
  actuator rudder { min = -0.9999  max = 1.0000 }   # the FCS's clip of fcs/rudder-cmd-norm plus its trim (`Rudder Command Sum`), about trim

  A_p  = [-0.1464940384345593, 0.03409874637784281, -0.9994184686585461; -1.8616871229313907, -1.1880951167449785, 0.5436662133756827; 0.9385931629139771, -0.023188174310682395, -0.6383412108719859]
  B_p  = [0.0, 0.0; 0.5189117103461557, 0.05341305498138323; 0.010127653099311289, -0.24188933775809157]
  B_gd = [0.047411467071323835, 0.0; 0.0, 0.0; 0.0, 1.5970416519744303e-9]
  A_g  = [0.0, 0.0; 0.0, 0.0]
  B_gp = [0.0, 1.0, 0.03411858740574598; 0.0, 0.0, 1.0005818697170978]

  # Yaw rate regulated by the inner loop, heading by the outer. Bank is measured: its coupling
  # into sideslip (B_gd) is out of reach of the outer loop with heading alone.
  measure  p, r, phi, psi
  regulate r, psi

  design {
    rate = 1000 Hz
    uncertainty { sign_Lambda = [1, 1]  Psi_max = 20 }
    inner {
      # The GHV lateral weights' structure (A.3.2: sideslip and the yaw-rate integrator), with
      # R = 1 per unit^2 of command: ours, measured on the 747 import (docs/jsbsim.md).
      Q = diag(1000, 0, 0, 1000)  R = diag(1, 1)
      X = auto
      Gamma = 1e6
      saturation = hedge  anti_windup = auto   # the robust law at the FCS's clip (docs/robust-adaptation.md)
    }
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

# The aircraft itself: `model = nonlinear` scenarios fly it in JSBSim 1.3.3 in lockstep with
# the controller (docs/jsbsim.md). The elevator, throttle and pitch trim stay as trimmed.
vehicle jsbsim {
  aircraft = "B747"
  altitude = 20000.0 ft
  speed = 300.0 kt              # calibrated (ic/vc-kts)
  steps = 1                          # JSBSim steps per controller sample
  properties {
    beta = "aero/beta-rad"
    p = "velocities/p-rad_sec"
    r = "velocities/r-rad_sec"
    phi = "attitude/phi-rad"
    psi = "attitude/psi-rad"
    aileron = "fcs/aileron-cmd-norm"
    rudder = "fcs/rudder-cmd-norm"
  }
  log { h = "position/h-sl-ft"  vc = "velocities/vc-kts" }
}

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
