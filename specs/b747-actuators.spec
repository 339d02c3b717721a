# Boeing 747-100 pitch-rate loop (thesis Sec. 2.4.2) flown through a real elevator: the robust
# adaptive law of docs/robust-adaptation.md against the thesis's law (issue 16).
#
# The plant and the inner-loop knobs are those of specs/b747.spec (Q, R as printed; X chosen by
# the synthesis, as there is no outer loop here). The thesis flies its 747 on the linear model with
# an unlimited elevator (its altitude square wave asks up to 2,180 deg); here the elevator has
# +-20 deg about trim and 40 deg/s, and the uncertainty (elevator at 50 %, a moment change) makes
# the 2 deg/s pitch-rate square wave saturate it at every edge. With Gamma = 1e6, as on JSBSim's
# 747 where the thesis's law wound up (issue 16), the thesis's law winds Theta up and the
# elevator bangs between its rate limits; hedging and projection keep it tracking
# (tests/robust_law.rs asserts the numbers).

title "Boeing 747-100 pitch rate through a limited elevator (issue 16)"
units us

param v_eq       = 871 ft/s         # Sec. 2.4.2
param Z_alpha    = -349 ft/s^2      # Sec. 2.4.2
param M_alpha    = -1.65 rad/s^2    # Sec. 2.4.2
param M_alphadot = -0.139 rad/s     # Sec. 2.4.2
param M_q        = -0.401 rad/s     # Sec. 2.4.2
param M_de       = -1.22 rad/s^2    # Sec. 2.4.2
param Z_de       = -18.6 ft/s^2     # Sec. 2.4.2

subsystem pitch {
  states inner [alpha: deg, q: deg/s]
  inputs [elevator: deg]
  actuator elevator { min = -20 deg  max = 20 deg  rate = 40 deg/s }   # ours: a transport's elevator

  A_p  = [Z_alpha/v_eq,                     1;
          M_alpha + M_alphadot*Z_alpha/v_eq, M_q + M_alphadot]   # (2.68)
  B_p  = [Z_de/v_eq; M_de]                                       # (2.68)
  measure  q
  regulate q

  design {
    rate = 1 kHz
    # Lambda_min: the elevator at 50 % (Sec. 2.4.2), for the projection's bound on ||Theta*||.
    uncertainty { sign_Lambda = [1]  Psi_max = 1000  Lambda_min = 0.5 }
    inner {
      Q = diag(0, 0, 1000)  R = 1                      # Sec. 2.4.2
      X = auto
      Gamma = 1e6                                      # ours: the gain at which the thesis's law wound up on JSBSim
      projection = auto
      saturation = hedge
    }
  }
}

# The uncertainty at 10 s (elevator at 50 % and a pitching-moment change of ours, milder than
# Sec. 2.4.2's Psi_p = [4; -4], which with a 20 deg elevator no law can hold), adaptation at 30 s.
scenario saturating "2 deg/s pitch-rate square wave, elevator saturating, robust law" {
  duration = 60 s
  model = linear
  command q = square(2 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [1; -0.3] }
  at 30 s: adaptation on
}

# The same with the thesis's law on the same elevator.
scenario saturating_thesis_law "as saturating, the thesis's law (robust = off)" {
  duration = 60 s
  model = linear
  robust = off
  command q = square(2 deg/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.5  Psi_p = [1; -0.3] }
  at 30 s: adaptation on
}
