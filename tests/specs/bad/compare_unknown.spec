# compare names a scenario that does not exist (a misspelling of `inner`)
# expect: 19:17 no scenario named `iner` to compare with
units si
subsystem s {
  states inner [v] outer [x]
  inputs [u]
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
scenario inner { duration = 10 s  adaptation = on  command x = step(1 m)
  compare = [a, iner] }
