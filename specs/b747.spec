# Boeing 747-100 longitudinal dynamics: thesis Sec. 2.4.2 (inner loop, (2.67)-(2.68)) and
# Sec. 3.7.2 (outer loop, (3.110)).
#
# The matrices are computed from the physical parameters printed in Sec. 2.4.2 with the
# linearised equations (2.67), not copied. The derivatives are per radian, as the thesis prints
# them (angles are dimensionless, so `rad/s^2` is 1/s^2 in the base system).

title "Boeing 747-100 longitudinal (Wiese 2016, Sec. 2.4.2 and 3.7.2)"
units us

param v_eq       = 871 ft/s         # equilibrium airspeed (Sec. 2.4.2)
param Z_alpha    = -349 ft/s^2      # (Sec. 2.4.2)
param M_alpha    = -1.65 rad/s^2    # (Sec. 2.4.2)
param M_alphadot = -0.139 rad/s     # (Sec. 2.4.2)
param M_q        = -0.401 rad/s     # (Sec. 2.4.2)
param M_de       = -1.22 rad/s^2    # (Sec. 2.4.2)
param Z_de       = -18.6 ft/s^2     # (Sec. 2.4.2)

subsystem longitudinal {
  # x_p = [alpha, q] (short-period dynamics), x_g = [theta, h] (kinematics): the partition of (2.67)
  # into (2.68) and (3.110).
  states inner [alpha: deg, q: deg/s] outer [theta: deg, h: ft]
  inputs [elevator: deg]

  A_p  = [Z_alpha/v_eq,                     1;
          M_alpha + M_alphadot*Z_alpha/v_eq, M_q + M_alphadot]   # (2.68) = [-0.40069 1; -1.5943 -0.54]
  B_p  = [Z_de/v_eq; M_de]                                       # (2.68) = [-0.021355; -1.22]
  B_gd = zeros(2, 2)                   # Sec. 2.4.2 and 3.7.2: theta and h do not enter the short period, identically zero
  A_g  = [0, 0; v_eq, 0]               # (3.110) = [0 0; 871 0]
  B_gp = [0, 1; -v_eq, 0]              # (3.110) = [0 1; -871 0]

  # Inner loop: pitch rate measured and regulated (2.68). Outer loop: altitude measured and
  # regulated (3.110); pitch angle is not measured.
  measure  q, h
  regulate q, h

  design {
    rate = 1 kHz                                       # ours (as the pendulum)
    uncertainty { sign_Lambda = [1]  Psi_max = 1000 }  # Assumption 1E; Lambda = 0.5 > 0, Psi_max from Sec. 2.4.2
    inner {
      Q = diag(0, 0, 1000)  R = 1                      # Sec. 2.4.2, on [alpha, q, x_e]
      # Sec. 2.4.2. The rule of THESIS-NOTES B (X22 = M'Q_x M/(2|A32|), A32 = -0.37278, X12 = 1,
      # X11 = 1 + 1/X22) gives [1.00045 1; 1 2198.8]: the printed X is that, rounded, and lies on
      # the boundary of (2.43) to within rounding, so the synthesis's back-off applies.
      X = [1.0005, 1; 1, 2199]
      objective = min_norm
      Gamma = 1e4                                      # not printed (THESIS-NOTES C): a knob of ours
    }
    outer {
      # Forward-loop state [x_m (alpha, q, x_e); x_gm (theta, h); x_fm (1)]: 6 weights as printed.
      Q = diag(0, 10, 0, 0, 10, 10)  R = 1e8           # Sec. 3.7.2
      X_D = [100, 0; 0, 100]                           # Sec. 3.7.2; B_d = 0, so the user's X_D is kept (THESIS-NOTES A)
      P_Lambda = eye(2)                                # Sec. 3.7.2
      Q_g = auto                                       # not printed (THESIS-NOTES C)
      objective = min_norm
    }
  }
  limiter {
    Q_bar = auto   k_r = 1   R_lim = 1                 # not printed: knobs of ours
    limit q: inside 12 deg/s, outside 15 deg/s         # Fig. 3-13: pitch rate kept within 15 deg/s
  }
}

# Fig. 2-7: inner loop (outer loop open) tracks a pitch-rate command. The command of the figure is
# not given in the text: a +-2 deg/s square wave is ours. Uncertainty of Sec. 2.4.2 (moment
# coefficients, elevator at 50 %) on at 10 s, adaptation on at 30 s.
scenario inner "Fig. 2-7: pitch-rate tracking, uncertainty at 10 s, adaptation at 30 s" {
  duration = 60 s
  model = linear
  command q = square(2 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [4; -4] }    # Sec. 2.4.2
  at 30 s: adaptation on
}

# Fig. 3-12: the outer loop tracks altitude; baseline on the nominal plant until 90 s, the same
# uncertainty at 90 s, adaptation on at 110 s. The square wave (1000 ft, 60 s period) is ours: the
# text gives no amplitude; with 1000 ft the nominal pitch-rate transients (~19 deg/s) exceed the
# 15 deg/s of Fig. 3-13, so the limiter has something to do.
scenario outer "Fig. 3-12: altitude tracking with the outer loop" {
  duration = 200 s
  model = linear
  command h = square(1000 ft, period = 60 s)
  at 90 s: uncertainty { Lambda = 0.5  Psi_p = [4; -4] }
  at 110 s: adaptation on
}

# Fig. 3-13: as Fig. 3-12 with the state limiter keeping the pitch rate within 15 deg/s (the
# unlimited run sees about 30 deg/s during the transients, Sec. 3.7.2).
scenario outer_limited "Fig. 3-13: as outer, pitch rate limited to 15 deg/s" {
  duration = 200 s
  model = linear
  limiter = on
  command h = square(1000 ft, period = 60 s)
  at 90 s: uncertainty { Lambda = 0.5  Psi_p = [4; -4] }
  at 110 s: adaptation on
  compare = [outer]                    # the report overlays Fig. 3-12's run on this one
}

# Robustness of the altitude loop (Fig. 3-12) over the uncertainty set: the elevator from a
# quarter to fully effective, Psi_p within a box of +-8 per entry (well inside Psi_max = 1000),
# the onset anywhere from 30 to 150 s (adaptation comes on at 110 s), and the step's size.
# `hac campaign specs/b747.spec outer_robustness`.
campaign outer_robustness "Fig. 3-12 over Lambda, Psi, onset and amplitude" {
  scenario = outer
  samples = 100
  sampling = latin
  seed = 1
  search = 24                        # evaluations of the worst-case search after the sampling
  vary uncertainty.Lambda[1] = uniform(0.25, 1)
  vary uncertainty.Psi_p[1, 1] = uniform(-8, 8)
  vary uncertainty.Psi_p[2, 1] = uniform(-8, 8)
  vary uncertainty.at = uniform(30 s, 150 s)
  vary command.h = uniform(0.5, 1.5)
  fail rms h > 1000 ft
}
