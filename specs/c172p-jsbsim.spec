# c172p longitudinal, imported from JSBSim 1.3.3 by
#   hac import jsbsim --aircraft c172p --altitude 5000ft --speed 100kt
# Trimmed by JSBSim (FGFDMExec::DoTrim, full trim, engines running, wings level, gamma 0) at
# 5000 ft, 100 kt calibrated: V = 181.72 ft/s, Mach 0.1656, qbar 33.8 psf, alpha = 0.386 deg,
# theta = 0.386 deg, fcs/pitch-trim-cmd-norm = 0.1872, fcs/elevator-pos-rad = 0.0751,
# fcs/throttle-cmd-norm = 0.7410, weight 1880 lb, CG x 42.1 in.
#
# Matrices: jsbsim.FGLinearization about that trim (central differences of JSBSim's own
# equations, the FCS run statically):
#   states Vt, Alpha, Theta, Q, Rpm0, Beta, Phi, P, Psi, R, Latitude, Longitude, Alt
#   inputs ThtlCmd, DaCmd, DeCmd, DrCmd
# The partition takes x_p = [Alpha, Q], x_g = [Theta, Alt] and the input DeCmd: A_p, B_gd,
# A_g, B_gp are blocks of its A, B_p of its B (alpha-dot effects are folded into A, as in
# the thesis's (2.68)). Vt is left out of the design model (the thesis's 747 leaves
# airspeed out too); `hac import` closes the designed inner loop on the whole model and
# prints its modes.
#
# The input `elevator` is JSBSim's DeCmd, `fcs/elevator-cmd-norm` (normalised, -1 to 1),
# which the FCS adds to the pitch trim (fcs/pitch-trim-cmd-norm) before mapping it to the
# surface; about this trim one unit is 0.4013 rad (23.00 deg) of elevator
# (fcs/elevator-pos-rad over the summed command). FGLinearization runs the FCS statically:
# its filters, integrators and rate limits are not in A and B.
# The aircraft's pitch channel has no component with dynamics (no actuator, filter,
# integrator or rate limit): the relative degree from command to pitch rate is one, as
# the method assumes.
#
# Short period here against the thesis's 747 (Sec. 2.4.2, (2.68): 40,000 ft, Mach 0.9):
#   A_p = [-2.9395622766861855, 0.9586873764274818; -34.152567510313446, -5.468214302552335]   thesis [-0.40069, 1; -1.5943, -0.54]
#   B_p = [-0.0944381406647397; -11.12474306973359] per unit = [-0.235301; -27.7183] per rad   thesis [-0.021355; -1.22]
#   B_g (elevator into theta, h; not in the form (1.1), left out) = [0.0; 0.0]

title "JSBSim c172p longitudinal at 5000 ft, 100 kt calibrated (imported)"
units us

subsystem longitudinal {
  states inner [alpha: deg, q: deg/s] outer [theta: deg, h: ft]
  inputs [elevator]                    # DeCmd: fcs/elevator-cmd-norm
  actuator elevator { min = -1.1871  max = 0.8128 }   # the FCS's clip of fcs/elevator-cmd-norm plus its trim (`Pitch Trim Sum`), about trim

  A_p  = [-2.9395622766861855, 0.9586873764274818; -34.152567510313446, -5.468214302552335]
  B_p  = [-0.0944381406647397; -11.12474306973359]
  B_gd = [8.94723265671338e-8, 5.270231356630924e-6; 2.103311695084096e-5, 2.2025210688307194e-6]
  A_g  = [0.0, 0.0; 181.71751424115254, 0.0]
  B_gp = [0.0, 0.9999998102121272; -181.71747972208328, 0.0]

  measure  q, h
  regulate q, h

  design {
    rate = 1000 Hz
    uncertainty { sign_Lambda = [1]  Psi_max = 20 }   # the scenarios' Psi with room (import)
    inner {
      Q = diag(0, 0, 1000)  R = 0.1610818225   # the thesis's 747 weights (R = 1 per rad^2 of elevator)
      X = auto
      Gamma = 1e6                      # ours: measured on the 747 import (docs/jsbsim.md)
      saturation = hedge  anti_windup = auto   # the robust law at the FCS's clip (docs/robust-adaptation.md)
    }
    outer {
      Q = diag(0, 10, 0, 0, 10, 10)  R = 16108182.25   # Sec. 3.7.2's weights (R = 1e8 per rad^2)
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
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.0699646091809756; 0.0] }
}

scenario inner_uncertain_adaptive "pitch-rate tracking, uncertainty at 10 s, adaptive" {
  duration = 60 s
  model = linear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.0699646091809756; 0.0] }
}

# The aircraft itself: `model = nonlinear` scenarios fly it in JSBSim 1.3.3 (the official
# Python package) in lockstep with the controller: one JSBSim step per controller sample, the
# trim above, the design states read from these properties, the elevator written as its trim
# value plus the command (docs/jsbsim.md).
vehicle jsbsim {
  aircraft = "c172p"
  altitude = 5000.0 ft
  speed = 100.0 kt              # calibrated (ic/vc-kts)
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
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.0699646091809756; 0.0] }
  bound alpha = 10 deg
}

scenario jsbsim_uncertain_adaptive "pitch-rate tracking in JSBSim, uncertainty at 10 s, adaptive" {
  duration = 60 s
  model = nonlinear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [-3.0699646091809756; 0.0] }
  bound alpha = 10 deg
}

# The aircraft itself changed at 10 s: every surface at half its effectiveness, and the CG 5 % of
# the mean aerodynamic chord (58.8 in) aft, the weight unchanged. JSBSim flies a generated copy of
# the aircraft for these (a gain after each surface, a point mass that moves: docs/jsbsim.md).
scenario jsbsim_physical_baseline "pitch-rate tracking in JSBSim, half elevator and CG aft at 10 s, baseline" {
  duration = 60 s
  model = nonlinear
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { surface_effectiveness = 0.5  cg_shift_aft = 2.9 in }
  bound alpha = 10 deg
}

scenario jsbsim_physical_adaptive "pitch-rate tracking in JSBSim, half elevator and CG aft at 10 s, adaptive" {
  duration = 60 s
  model = nonlinear
  adaptation = on
  command q = square(1 deg/s, period = 20 s)
  at 10 s: uncertainty { surface_effectiveness = 0.5  cg_shift_aft = 2.9 in }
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
  vary uncertainty.cg_shift_aft = uniform(0 in, 2.9 in)
  vary uncertainty.at = uniform(5 s, 20 s)
}
