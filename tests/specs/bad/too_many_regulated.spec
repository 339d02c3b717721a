# more regulated inner outputs than inputs
# expect: 4:11 subsystem `s` regulates 2 inner outputs with 1 inputs
units si
subsystem s {
  states inner [v, w] outer [x]
  inputs [u]
  A_p = -eye(2)  B_p = [1; 1]
  A_g = 0  B_gp = [1, 0]  B_gd = [0; 0]
  measure v, x
  regulate v, w, x
  design {
    rate = 100 Hz
    uncertainty { sign_Lambda = [1]  Psi_max = 1 }
    inner { Q = diag(1, 1)  R = 1  Gamma = 1 }
    outer { Q = eye(4)  R = 1 }
  }
}
scenario a { duration = 10 s  command x = step(1 m) }
