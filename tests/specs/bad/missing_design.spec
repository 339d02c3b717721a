# a subsystem without design knobs
# expect: 4:11 subsystem `s` has no `design` block
units si
subsystem s {
  states inner [v] outer [x]
  inputs [u]
  A_p = -1  B_p = 1
  A_g = 0  B_gp = 1  B_gd = 0
  measure v, x
  regulate v, x
}
scenario a { duration = 10 s  command x = step(1 m) }
