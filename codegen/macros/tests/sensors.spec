# Sensor ranges (issue 14 item 7) for the equivalence of generated controllers with the runtime
# (tests/robust_equivalence.rs, sensor_ranges_refuse_the_same_steps_and_keep_the_state): the
# thesis pendulum's plants (Sec. 2.4.1, 3.7.1) with a range on an inner measured and regulated
# output and an upper bound only on the outer measured one.

title "Sensor-range equivalence plant"
units si

subsystem cart {
  states inner [theta_dot: deg/s, x_dot] outer [theta: deg, x]
  inputs [F]
  sensor x_dot { min = -50  max = 50 }
  sensor x_pend { max = 100 }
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
      Gamma = 100
    }
    outer {
      Q = diag(0, 0, 0, 0, 0, 1)  R = 0.01
      X_D = auto
      P_Lambda = diag(0.025, 0.025)
      Q_g = auto
    }
  }
}
