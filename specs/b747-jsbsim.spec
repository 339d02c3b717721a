# B747 longitudinal, imported from JSBSim 1.3.3 by
#   hac import jsbsim --aircraft B747 --altitude 20000ft --speed 300kt
# Trimmed by JSBSim (FGFDMExec::DoTrim, full trim, engines running, wings level, gamma 0) at
# 20000 ft, 300 kt calibrated: V = 675.10 ft/s, Mach 0.6511, qbar 288.8 psf, alpha = 1.954 deg,
# theta = 1.954 deg, fcs/pitch-trim-cmd-norm = -0.1896, fcs/elevator-pos-rad = -0.0664,
# fcs/throttle-cmd-norm = 0.7059, weight 551098 lb, CG x 1327.0 in.
#
# Matrices: jsbsim.FGLinearization about that trim (central differences of JSBSim's own
# equations, the FCS run statically):
#   states Vt, Alpha, Theta, Q, Beta, Phi, P, Psi, R, Latitude, Longitude, Alt
#   inputs ThtlCmd, DaCmd, DeCmd, DrCmd
# The partition takes x_p = [Alpha, Q], x_g = [Theta, Alt] and the input DeCmd: A_p, B_gd,
# A_g, B_gp are blocks of its A, B_p of its B (alpha-dot effects are folded into A, as in
# the thesis's (2.68)). Vt is left out of the design model (the thesis's 747 leaves
# airspeed out too); `hac import` closes the designed inner loop on the whole model and
# prints its modes.
#
# The input `elevator` is JSBSim's DeCmd, `fcs/elevator-cmd-norm` (normalised, -1 to 1),
# which the FCS adds to the pitch trim (fcs/pitch-trim-cmd-norm) before mapping it to the
# surface; about this trim one unit is 0.3500 rad (20.05 deg) of elevator
# (fcs/elevator-pos-rad over the summed command). FGLinearization runs the FCS statically:
# its filters, integrators and rate limits are not in A and B.
# The aircraft's pitch channel has no component with dynamics (no actuator, filter,
# integrator or rate limit): the relative degree from command to pitch rate is one, as
# the method assumes.
#
# Short period here against the thesis's 747 (Sec. 2.4.2, (2.68): 40,000 ft, Mach 0.9):
#   A_p = [-0.6187062310095982, 0.9999999999995833; -1.77581665350801, -0.680252848003671]   thesis [-0.40069, 1; -1.5943, -0.54]
#   B_p = [-0.009873527662933755; -0.4759961919576685] per unit = [-0.028210; -1.3600] per rad   thesis [-0.021355; -1.22]
#   B_g (elevator into theta, h; not in the form (1.1), left out) = [0.0; 0.0]

title "JSBSim B747 longitudinal at 20000 ft, 300 kt calibrated (imported)"
units us

subsystem longitudinal {
  states inner [alpha: deg, q: deg/s] outer [theta: deg, h: ft]
  inputs [elevator]                    # DeCmd: fcs/elevator-cmd-norm
  actuator elevator { min = -0.8103  max = 1.1896 }   # the FCS's clip of fcs/elevator-cmd-norm plus its trim (`Pitch Trim Sum`), about trim

  A_p  = [-0.6187062310095982, 0.9999999999995833; -1.77581665350801, -0.680252848003671]
  B_p  = [-0.009873527662933755; -0.4759961919576685]
  B_gd = [0.0, 1.60023501280954e-6; 5.064771260219688e-9, -1.894465299806677e-7]
  A_g  = [0.0, 0.0; 675.0950566380383, 0.0]
  B_gp = [0.0, 1.0; -675.0950566377866, 1.746750892076913e-10]

  measure  q, h
  regulate q, h

  design {
    rate = 1000 Hz
    uncertainty { sign_Lambda = [1]  Psi_max = 20 }   # the scenarios' Psi with room (import)
    inner {
      Q = diag(0, 0, 1000)  R = 0.12249999999999998   # the thesis's 747 weights (R = 1 per rad^2 of elevator)
      X = auto
      Gamma = 1e6                      # ours: measured on the 747 import (docs/jsbsim.md)
      saturation = hedge  anti_windup = auto   # the robust law at the FCS's clip (docs/robust-adaptation.md)
    }
    outer {
      Q = diag(0, 10, 0, 0, 10, 10)  R = 12249999.999999998   # Sec. 3.7.2's weights (R = 1e8 per rad^2)
      X_D = auto  P_Lambda = eye(2)  Q_g = auto
    }
  }
}

# Default scenarios of `hac import`, on the linear model of this spec: the inner loop
# tracks a pitch-rate square wave; the outer loop a 500 ft altitude step; the same
# pitch-rate command under the uncertainty (elevator at half its effectiveness, the static
# stability removed: A_p(2,1) to zero) with the baseline alone and with adaptation.
scenario inner "pitch-rate tracking, inner loop" {
  duration = 60 s
  model = linear
  command q = square(1 deg/s, period = 20 s)
}

scenario outer "500 ft altitude step through the outer loop" {
  duration = 120 s
  model = linear
  command h = step(500 ft, at = 10 s)
}

scenario inner_uncertain_baseline "pitch-rate tracking, uncertainty at 10 s, baseline" {
  duration = 60 s
  model = linear
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.7307371014975215; 0.0] }
}

scenario inner_uncertain_adaptive "pitch-rate tracking, uncertainty at 10 s, adaptive" {
  duration = 60 s
  model = linear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.7307371014975215; 0.0] }
}

# The aircraft itself: `model = nonlinear` scenarios fly it in JSBSim 1.3.3 (the official
# Python package) in lockstep with the controller: one JSBSim step per controller sample, the
# trim above, the design states read from these properties, the elevator written as its trim
# value plus the command (docs/jsbsim.md).
vehicle jsbsim {
  aircraft = "B747"
  altitude = 20000.0 ft
  speed = 300.0 kt              # calibrated (ic/vc-kts)
  steps = 1                          # JSBSim steps per controller sample
  properties {
    alpha = "aero/alpha-rad"
    q = "velocities/q-rad_sec"
    theta = "attitude/theta-rad"
    h = "position/h-sl-ft"
    elevator = "fcs/elevator-cmd-norm"
  }
  log { vc = "velocities/vc-kts"  elevator_rad = "fcs/elevator-pos-rad" }
}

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
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.7307371014975215; 0.0] }
  bound alpha = 10 deg
}

scenario jsbsim_uncertain_adaptive "pitch-rate tracking in JSBSim, uncertainty at 10 s, adaptive" {
  duration = 60 s
  model = nonlinear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.7307371014975215; 0.0] }
  bound alpha = 10 deg
}

# The aircraft itself changed at 10 s: every surface at half its effectiveness, and the CG 5 % of
# the mean aerodynamic chord (327.7 in) aft, the weight unchanged. JSBSim flies a generated copy of
# the aircraft for these (a gain after each surface, a point mass that moves: docs/jsbsim.md).
scenario jsbsim_physical_baseline "pitch-rate tracking in JSBSim, half elevator and CG aft at 10 s, baseline" {
  duration = 60 s
  model = nonlinear
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { surface_effectiveness = 0.5  cg_shift_aft = 16.4 in }
  bound alpha = 10 deg
}

scenario jsbsim_physical_adaptive "pitch-rate tracking in JSBSim, half elevator and CG aft at 10 s, adaptive" {
  duration = 60 s
  model = nonlinear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { surface_effectiveness = 0.5  cg_shift_aft = 16.4 in }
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
  vary uncertainty.cg_shift_aft = uniform(0 in, 16.4 in)
  vary uncertainty.at = uniform(5 s, 20 s)
}
