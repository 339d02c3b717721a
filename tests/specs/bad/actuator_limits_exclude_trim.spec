# actuator limits about trim that do not contain the trim
# expect: 7:16 the limits [5 deg, 30 deg] of `u` do not contain the trim value 0 deg
units si
subsystem s {
  states inner [v] outer [x]
  inputs [u: deg]
  actuator u { min = 5 deg  max = 30 deg }
  A_p = -1  B_p = 1
  A_g = 0  B_gp = 1  B_gd = 0
  measure v, x
  regulate v, x
  design {
    rate = 100 Hz  uncertainty { sign_Lambda = [1]  Psi_max = 1 }
    inner { Q = diag(1, 1)  R = 1  Gamma = 1 }
    outer { Q = eye(4)  R = 1 }
  }
}
scenario a { duration = 10 s  command x = step(1 m) }
