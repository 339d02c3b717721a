# a misspelt scenario
# expect: 20:25 `scenario` must be one of `outer`, found `outr`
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
scenario outer { duration = 10 s  command x = step(1 m)
  at 2 s: uncertainty { Lambda = 0.5  Psi_p = 0.5 }
  at 4 s: adaptation on }
campaign c { scenario = outr  samples = 10
  vary uncertainty.at = uniform(1 s, 2 s) }
