# The robust law (docs/robust-adaptation.md) in every combination the emitter renders, for the
# equivalence of generated controllers with the runtime (tests/robust_equivalence.rs). The plants
# are the thesis pendulum's (Sec. 2.4.1, 3.7.1); the actuators are tight so that the limiter,
# hedging, freezing, the anti-windup and the projection all act within a few seconds.

title "Robust-law equivalence plants"
units si

param g = 9.8 m/s^2

# Outer loop, limiter, hedging with anti-windup (x_e, x_em and x_fm), projection with a matrix
# Gamma (its eigenbasis is not the identity).
subsystem hedged {
  states inner [theta_dot: deg/s, x_dot] outer [theta: deg, x]
  inputs [F]
  actuator F { min = -1 N  max = 1.2 N  rate = 50 N/s }
  A_p  = [-2, -1; -1, -1]
  B_p  = [1; 1]
  B_gd = [19.6, 0; 9.8, 0]
  A_g  = zeros(2, 2)
  B_gp = eye(2)
  output x_pend = theta + x
  measure  x_dot, x_pend
  regulate x_dot, x_pend
  design {
    rate = 1 kHz
    uncertainty { sign_Lambda = [1]  Psi_max = 10 }
    inner {
      Q = diag(0, 0, 1)  R = 0.01
      X = [1.1, 1; 1, 10]
      Gamma = [300, 50, 0; 50, 200, 20; 0, 20, 100]
      projection = 2
      projection_tolerance = 0.2
      saturation = hedge
      anti_windup = 0.2 s
    }
    outer {
      Q = diag(0, 0, 0, 0, 0, 1)  R = 0.01
      X_D = auto
      P_Lambda = diag(0.025, 0.025)
      Q_g = auto
    }
  }
  limiter {
    Q_bar = auto   k_r = 1   R_lim = 1
    limit theta_dot: inside 60 deg/s, outside 80 deg/s
  }
}

# Inner loop only, freezing with anti-windup (auto), projection from the uncertainty set.
subsystem frozen {
  states inner [w_dot: deg/s, v]
  inputs [G]
  actuator G { min = -0.8 N  max = 0.8 N  rate = 40 N/s }
  A_p  = [-2, -1; -1, -1]
  B_p  = [1; 1]
  measure  v
  regulate v
  design {
    rate = 1 kHz
    uncertainty { sign_Lambda = [1]  Psi_max = 10  Lambda_min = 0.5 }
    inner {
      Q = diag(0, 0, 1)  R = 0.01
      X = [1.1, 1; 1, 10]
      Gamma = 100
      projection = auto
      saturation = freeze
      anti_windup = auto
    }
  }
}
