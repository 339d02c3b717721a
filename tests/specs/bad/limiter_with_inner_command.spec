# a limiter selected while an inner command opens the outer loop it needs
# expect: 22:41 limiter `default` needs the outer loop of subsystem `s`, but `v` commands its inner loop
units si
subsystem s {
  states inner [v] outer [x]
  inputs [u]
  A_p = -1  B_p = 1
  A_g = 0  B_gp = 1  B_gd = 0
  measure v, x
  regulate v, x
  design {
    rate = 100 Hz
    uncertainty { sign_Lambda = [1]  Psi_max = 1 }
    inner { Q = diag(1, 1)  R = 1  Gamma = 1 }
    outer { Q = eye(4)  R = 1 }
  }
  limiter {
    Q_bar = auto  k_r = 1  R_lim = 1
    limit v: inside 1, outside 2
  }
}
scenario a { duration = 10 s  limiter = on  command v = step(1) }
