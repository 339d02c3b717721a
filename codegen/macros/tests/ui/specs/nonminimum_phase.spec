# Parses and lowers, but fails synthesis: G(s) = (s - 1) / ((s + 1)(s + 2)) has a transmission
# zero at +1 (Assumption 1'D), so no certified controller exists.
subsystem s {
  states inner [x1, x2]  inputs [u]
  A_p = [0, 1; -2, -3]  B_p = [0; 1]  C_p = [-1, 1]  C_pz = [-1, 1]
  design { rate = 100 Hz  uncertainty { sign_Lambda = [1]  Psi_max = 1 }
    inner { Q = 1  R = 1  Gamma = 1 } }
}
