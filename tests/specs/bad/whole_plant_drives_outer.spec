# an input that drives an outer state
# expect: 7:30 `B_w` drives outer state `x` from input `u` (0.5)
units si
subsystem s {
  states inner [v] outer [x]
  inputs [u]
  A_w = [-1, 0; 1, 0]  B_w = [1; 0.5]
  measure v, x
  regulate v, x
  design {
    rate = 100 Hz
    uncertainty { sign_Lambda = [1]  Psi_max = 1 }
    inner { Q = diag(1, 1)  R = 1  Gamma = 1 }
    outer { Q = eye(4)  R = 1 }
  }
}
scenario a { duration = 10 s  command x = step(1 m) }
