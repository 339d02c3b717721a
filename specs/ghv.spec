# Generic Hypersonic Vehicle: thesis Ch. 4 (Sec. 4.2-4.6) and Appendix A.
#
# Three subsystems, designed independently on the linear design model of Appendix A (Sec. 4.4.2):
# velocity (A.1, inner loop only, state feedback), longitudinal (A.2, given as the whole plant
# (1.1)) and lateral-directional (A.3, given as the partition (1.2)). The matrices of Appendix A
# are copied as printed (in base units: rad, rad/s, ft, s). The scenarios fly the "GHV-like"
# nonlinear evaluation model of `hac-runtime` with the vehicle data at the end of this file
# (DESIGN.md 4): the AFRL tables are not public, so that model is our own.
#
# Flight condition: V = 5866 ft/s at 80,000 ft, q_bar = 1474 psf. Table 4.5's caption and
# Sec. 4.1 say Mach 5; this is Mach 6.0 (Sec. 4.3 says M = 6; THESIS-NOTES D).
#
# The printed controller data of A.2.2 and A.3.2 (K_x, S_1, L, S_g, P_g, L_g, L_y) do not
# reproduce from the printed plant data (THESIS-NOTES D): they were probably designed at another
# flight condition. We design from the printed plant with the printed knobs; only the velocity
# K_x is expected to match.

title "Generic Hypersonic Vehicle (Wiese 2016, Ch. 4 and Appendix A)"
units us

# Appendix A's input columns (B_w, B_p, and so the control derivatives of the vehicle deck) are
# read as PER DEGREE of surface deflection, with the states in rad (the A matrices' kinematic
# entries, e.g. -5866 and g cos(gamma)/V, fix the states to rad). Per rad, the elevator could
# pitch the vehicle at most 0.1856 * 0.52 = 0.097 rad/s^2 at its 30 deg limit, and the printed
# x_e gain (-412.31, reproduced) would ask ~230 deg of elevator for the 2 deg/s doublet of
# Fig. 4-11; per degree it asks ~4 deg, and full deflection gives 5.6 rad/s^2. The thesis does
# not state the unit (THESIS-NOTES D lists the data as printed): this reading is ours.
const per_deg = 180/pi                 # per degree of deflection, in per rad

# ------------------------------------------------------------------------------------ velocity
subsystem velocity {
  # A.1 and Sec. 4.4.2: x_p = V_T, u = throttle, y_p = z_p = V_T; (1.8), no outer loop.
  states inner [V: ft/s]
  inputs [throttle]                    # u_th of (4.9), dimensionless (its physical meaning is not given)

  A_p = -0.0058                        # A.1.1 (X_V)
  B_p = 16.7465                        # A.1.1 (X_uth cos(alpha_eq)), ft/s^2 per unit throttle
  measure  V                           # A.1.1: C_p = 1
  regulate V                           # A.1.1: C_pz = 1, D_pz = 0

  design {
    rate = 1 kHz                                       # ours
    uncertainty { sign_Lambda = [1]  Psi_max = 10 }    # not printed: ours (the Sec. 4.6 cases do not touch the throttle)
    inner {
      # A.1.2. On [V, x_e] with x_e' = V_cmd - V (2.1) these give K_x = [-1.0184, 0.3162]^T
      # (checked: reproduces, THESIS-NOTES D).
      Q = diag(10, 1)  R = 10
      X = auto                                         # state feedback (p = n): no X22 block; X11 (1x1) left to synthesis
      objective = min_norm
      Gamma = 0.1                                      # not printed (THESIS-NOTES C): ours, for a regressor in ft/s and ft
    }
  }
}

# -------------------------------------------------------------------------------- longitudinal
subsystem longitudinal {
  # A.2 and Sec. 4.4.2: x_p = [alpha, q] (short period), x_g = [theta, h] (phugoid kinematics).
  # Given whole, in the form (1.1), in the order of A.2.1: [alpha, q, theta, h].
  states inner [alpha: deg, q: deg/s] outer [theta: deg, h: ft]
  inputs [elevator: deg]
  # Table 4.4's surface limits as the controller's output limiter (docs/robust-adaptation.md),
  # absolute (the trim deflection is taken from the vehicle block). The vehicle's own actuators
  # (second order, Table 4.4) stay in the evaluation model.
  actuator elevator { min = -30 deg  max = 30 deg  absolute = true  rate = 100 deg/s }

  A_w = [ -0.2398,  1,       0,    0;
           4.5689, -0.1189,  0,    0;
           0,       1,       0,    0;
       -5866,       0,    5866,    0]                  # A.2.1 as printed; B_gd (inner rows, outer columns) is zero
  B_w = [-0.0001; -0.1856; 0; 0] * per_deg             # A.2.1, per deg (see the top) (Z_de/V printed to one significant digit: THESIS-NOTES D)
  # A.2.1 prints C_w = [0 1 0 0] (q only). Rows of C_w are the measured outputs, and the outer
  # loop needs h measured (Sec. 4.4.2: y_g = h, "the altitude is measurable but the pitch angle is
  # not"), so the h row is added: row 1 measures q (inner loop), row 2 h (outer loop).
  C_w = [0, 1, 0, 0;
         0, 0, 0, 1]
  regulate q, h                                        # A.2.1: C_pz = [0 1], C_gz = [0 1]; D_pz = 0

  design {
    rate = 1 kHz                                       # ours
    # Not printed: ours. Psi_max = 1000 covers a rough estimate of the Sec. 4.6 cases (the 0.7 ft
    # CG shift alone changes M_alpha by ~ 0.7 m Z_alpha / Iyy ~ 68 1/s^2 with the assumed Iyy,
    # i.e. ||Psi|| of a few hundred per rad against B_q = -0.1856). By the rule of THESIS-NOTES B,
    # (2.43) holds for X22 >= Psi_max ||S_1 C|| / |A32| = Psi_max * 5.388 / 0.24226, so the
    # printed X22 = 318660 is admissible (strictly) for Psi_max up to about 1.4e4.
    # Lambda_min: the Sec. 4.6 surfaces at 20 % (for the projection's bound on ||Theta*||).
    uncertainty { sign_Lambda = [1]  Psi_max = 1000  Lambda_min = 0.2 }
    inner {
      Q = diag(0, 10, 170)  R = 0.001 * per_deg^2       # A.2.2, on [alpha, q, x_e]; R per deg^2 of elevator (see the top)
      X = [1, 1; 1, 318660]                            # A.2.2
      objective = min_norm
      # Not printed (THESIS-NOTES C): ours. With the three Sec. 4.6 cases the short period is
      # +8.3 1/s and the elevator at 20 %: the adaptation must catch up before the elevators
      # saturate (at 20 % they hold at most ~0.9 deg of alpha against the CG case's M_alpha).
      # Measured with the uncertainty coming on at 3, 5 or 7 s: 1e7 and 1e8 depart 2 to 4 s after
      # it, 3e8 in one of the three climbs, 5e8 to 5e9 fly every adaptive run.
      Gamma = 1e9
      # The robust law (docs/robust-adaptation.md): Theta projected onto the set that holds every
      # Theta* of the uncertainty set; its columns held while the limiter acts; the integrators
      # driven back by the withheld command. With it or without it, 3e8 to 7e9 fly both adaptive
      # runs; above, the turn's outcome hangs on the last bits (README, "Robust adaptation").
      projection = auto
      saturation = freeze
      anti_windup = auto
      # A.2.2 prints K_x = [-3.3559 118.5 -412.31], S_1 = [-5.0525 0] and L; from the printed
      # plant K_x comes out [25.276 120.67 -412.31] and S_1 = [-5.388 0] (THESIS-NOTES D).
    }
    outer {
      # Forward-loop state [x_m (alpha, q, x_e); x_gm (theta, h); x_fm (1)]: 6 weights as printed.
      # A.2.2 prints Q = diag(1, 1, 1, 1, 1, 1000), R = 1e6. With them our design climbs 1000 ft
      # at alpha 51 deg and q 129 deg/s on the linear model (the printed gains do not reproduce,
      # THESIS-NOTES D, so there is no printed loop to match). Ours, for the smooth climb of
      # Fig. 4-15 and an altitude held within ~40 ft in the 5 deg turn (nonlinear model):
      Q = diag(1, 1, 1, 1, 1, 10)  R = 1e10
      X_D = [1, 3.6957e-13; 3.6957e-13, 10]            # A.2.2; B_d = 0, so the user's X_D is kept (THESIS-NOTES A)
      P_Lambda = diag(0.01, 1)                         # A.2.2
      Q_g = auto                                       # not printed (THESIS-NOTES C)
      objective = min_norm
      # A.2.2 prints S_g = 2.0319, P_g, L_g, L_y: not reproducible from the printed plant either
      # (THESIS-NOTES D: S_g's ratio is exactly 5866/4921.4, another sign of a different condition).
    }
  }
}

# ------------------------------------------------------------------------------------- lateral
subsystem lateral {
  # A.3 and Sec. 4.4.2: x_p = [beta, p, r], x_g = [phi, psi], u = [aileron, rudder].
  states inner [beta: deg, p: deg/s, r: deg/s] outer [phi: deg, psi: deg]
  inputs [aileron: deg, rudder: deg]
  actuator aileron { min = -30 deg  max = 30 deg  absolute = true  rate = 100 deg/s }   # Table 4.4, as the elevator
  actuator rudder { min = -30 deg  max = 30 deg  absolute = true  rate = 100 deg/s }

  A_p  = [  -0.0697,  -0.0104, -1.0000;
          -1336.7,    -2.026,  -0.0075;
              2.0689, -0.0015, -0.0531]                # A.3.1
  B_p  = [ 0,       0.0002;
          -8.0424, 10.325;
           0.0317, -0.2848] * per_deg                  # A.3.1, per deg (see the top) (Y_dr/V printed to one significant digit: THESIS-NOTES D)
  # A.3.1 prints no B_gd: read off the printed A_w (inner rows, outer columns). The 0.0053512 is
  # g cos(gamma_eq)/V of (4.18); L_phi = N_phi = 0; the 1e-12 is kept as printed.
  B_gd = [0.0053512, 1e-12;
          0,         0;
          0,         0]
  A_g  = [-3.0021e-06, 6.2245e-05;
           2.9365e-08, -8.6563e-07]                    # A.3.1
  # A.3.1 (its "B_g"). The phi row [-0.0002 0.8535 -0.0088] is as printed, where body-axis
  # kinematics give [0 1 tan(theta)] (THESIS-NOTES D); the nonlinear model uses first principles.
  B_gp = [-0.0002,    0.8535, -0.0088;
           2.8915e-06, 0,      1.0001]

  # A.3.1: C_p = [0 1 0; 0 0 1] (p and r measured; beta is not), C_g = [0 1] (psi measured; phi is
  # not), C_pz = [0 0 1], C_gz = [0 1], D_pz = 0. Sec. 4.4.2 lists y_p = [p r phi] and says the
  # inner loop tracks roll rate, but the printed C_pz selects the yaw rate r: we follow the
  # matrices and regulate r (THESIS-NOTES D, DESIGN.md 4). The printed C_w's last row is garbled
  # (four entries); read as psi, consistent with C_g.
  measure  p, r, psi
  regulate r, psi

  design {
    rate = 1 kHz                                       # ours
    # Not printed: ours. Both control effectivenesses stay positive (Sec. 4.6: reduced to 20 %).
    # Psi_max = 1000 as for the longitudinal loop (C_l to 10 % changes L_beta by ~1200 1/s^2, i.e.
    # ||Psi|| of order 100 per rad). By the rule of THESIS-NOTES B the printed X22 = 2.5426e5 is
    # admissible for Psi_max up to about X22 |A32| / ||S_1 C|| = 2.5426e5 * 0.07232 / 6.67 ~ 2.8e3.
    uncertainty { sign_Lambda = [1, 1]  Psi_max = 1000  Lambda_min = 0.2 }
    inner {
      Q = diag(1000, 0, 0, 1000)  R = diag(0.01, 0.01) * per_deg^2  # A.3.2, on [beta, p, r, x_e]; per deg^2 (see the top)
      X = [1, 1; 1, 2.5426e5]                          # A.3.2
      objective = min_norm
      # Not printed (THESIS-NOTES C): ours. Measured under the three Sec. 4.6 cases coming on at
      # 3, 5 or 7 s: 3e8 to 2e9 fly every adaptive turn; 1e8 departs after 40 to 60 s, 3e9 in the
      # roll-limited turn after ~19 s.
      Gamma = 1e9
      projection = auto                                # as the longitudinal loop
      saturation = freeze
      anti_windup = auto
      # A.3.2 prints K_x, S_1, L; they do not reproduce from the printed plant (THESIS-NOTES D).
    }
    outer {
      # Forward-loop state [x_m (beta, p, r, x_e); x_gm (phi, psi); x_fm (1)] is 7-dim; A.3.2
      # prints 6 weights [20 1 0 0 0 1000]: read as a zero lost before the integrator weight
      # (THESIS-NOTES D).
      # A.3.2's [20 1 0 0 0 1000], R = 0.1 turn 5 deg at 168 deg of bank on the linear model.
      # Ours: the integrator weight lowered to 0.01 (bank peak 29 deg; the heading is within
      # 0.5 deg 45 s after the step: at Mach 6 the turn rate is only g tan(phi) / V).
      Q = diag(20, 1, 0, 0, 0, 0, 0.01)  R = 0.1
      # A.3.2 prints X_D = [10.408 -6.3861; -6.3861 100]; with B_d != 0 and the corrected formula
      # it gives cond(P_g) ~ 1e22 (THESIS-NOTES A), so the synthesis chooses X_D.
      X_D = auto
      P_Lambda = diag(1000, 1)                         # A.3.2
      Q_g = auto                                       # not printed (THESIS-NOTES C)
      objective = min_norm
    }
  }

  # Sec. 4.6.3, Figs. 4-27 to 4-29: coordinated flight, gamma = 0 for |beta| <= 0.1 deg and
  # gamma = 1 for |beta| > 0.2 deg.
  limiter beta {
    Q_bar = auto   k_r = 1   R_lim = 1                 # not printed: knobs of ours
    limit beta: inside 0.1 deg, outside 0.2 deg
  }
  # Sec. 4.6.3, Figs. 4-30 and 4-31: bank angle kept within 20 deg (to limit the load factor in a
  # turn); the inner edge of the annulus (18 deg) is ours.
  limiter roll {
    Q_bar = auto   k_r = 1   R_lim = 1                 # not printed: knobs of ours
    limit phi: inside 18 deg, outside 20 deg
  }
}

# ------------------------------------------------------------------------------------ scenarios
# All fly the nonlinear evaluation model from the Table 4.5 trim. Regulated outputs without a
# command hold their trim value. The uncertainty of Sec. 4.6 is introduced in flight from the
# nominal trim (THESIS-NOTES D: re-trimming with 20 % elevator may exceed the 30 deg limit):
#   surface_effectiveness = 0.2     all four surfaces to 20 %
#   cg_shift_aft = 0.7 ft           M' = M - 0.7 Z, N' = N + 0.7 Y (body axes)
#   roll_moment_scale = 0.1         "C_l to 10 %" read as the whole rolling moment scaled
#                                   (not only C_l_beta: the other reading, THESIS-NOTES D)
# Command amplitudes and the 5 s / 10 s timing are the thesis's where it gives them (amplitudes)
# and ours otherwise (the text gives no times). The thresholds used by `bound` and the `before`
# times of `expect diverges` are ours (tests/flights_ghv.rs asserts the divergence times).

# Fig. 4-11/4-12: baseline, nominal plant, 2 deg/s pitch-rate doublet (Sec. 4.6.1). Commanding the
# inner regulated output q runs the longitudinal subsystem with its outer loop open.
scenario pitch_doublet "Fig. 4-11: 2 deg/s pitch-rate doublet, baseline, nominal" {
  duration = 20 s
  model = nonlinear
  command q = doublet(2 deg/s, at = 1 s, width = 1 s)
}

# Fig. 4-13/4-14: baseline, nominal plant, 5 deg/s doublet on the lateral inner regulated rate. The
# thesis says a roll-rate doublet; the printed C_pz regulates r, so the doublet is on r (THESIS-NOTES
# D). A 5 deg/s yaw rate is a harsh command at Mach 6 (beta' ~ -r: a few deg of sideslip per second
# of doublet); reduce it if it leaves the evaluation model's validity.
scenario lateral_doublet "Fig. 4-13: 0.5 deg/s doublet on the lateral inner rate r, baseline, nominal" {
  duration = 20 s
  model = nonlinear
  # Ours: 0.5 deg/s. In coordinated flight a yaw rate needs tan(phi) = r V / g (58 deg of bank for
  # 0.5 deg/s at Mach 6); the thesis's 5 deg/s on r rolls our vehicle over (phi to -440 deg).
  command r = doublet(0.5 deg/s, at = 1 s, width = 1 s)
}

# Fig. 4-15/4-16: baseline, nominal plant, 1000 ft climb (Sec. 4.6.2). The thesis says "an altitude
# command to climb 1000 ft" without its shape; ours is a 50 ft/s climb (flight-path angle 0.5 deg)
# for 20 s. A 1000 ft step through this loop asks ~1.9 deg of alpha; under the Sec. 4.6 cases the
# 20 %-effective elevators can hold only ~0.9 deg against the CG case's M_alpha, and the adaptive
# climb departs when they saturate (measured; the ramp asks 0.4 deg). All three climbs share it.
scenario climb_nominal "Fig. 4-15: 1000 ft climb, baseline, nominal" {
  duration = 60 s
  model = nonlinear
  command h = ramp(50 ft/s, at = 10 s, until = 30 s)
}

# Fig. 4-17/4-18: baseline with the uncertainty: "destabilizes the GHV within a matter of seconds".
scenario climb_uncertain_baseline "Fig. 4-17: 1000 ft climb, baseline, uncertain (diverges)" {
  duration = 30 s
  model = nonlinear
  adaptation = off
  command h = ramp(50 ft/s, at = 10 s, until = 30 s)
  at 5 s: uncertainty { surface_effectiveness = 0.2  cg_shift_aft = 0.7 ft  roll_moment_scale = 0.1 }
  bound alpha = 20 deg                 # ours: beyond these the run counts as diverged
  bound beta = 20 deg
  bound phi = 90 deg
  expect diverges before 20 s          # ours: measured 8.70 s
}

# Fig. 4-19/4-20: adaptive controller, uncertain plant: "closed-loop stability, and tracking of the
# altitude command. However, during the course of adaptation some large undesirable oscillations".
# On our model the elevators swing by up to ~18 deg while the adaptation catches up (they are 20 %
# effective against a +8.3 1/s short period) and the roll rate oscillates by a few deg/s; the
# climb completes (tests/flights_ghv.rs also flies it with the uncertainty at 3 s and 7 s).
scenario climb_adaptive "Fig. 4-19: 1000 ft climb, adaptive, uncertain" {
  duration = 60 s
  model = nonlinear
  adaptation = on
  command h = ramp(50 ft/s, at = 10 s, until = 30 s)
  at 5 s: uncertainty { surface_effectiveness = 0.2  cg_shift_aft = 0.7 ft  roll_moment_scale = 0.1 }
  bound alpha = 20 deg                 # ours: beyond these the run counts as diverged
  bound beta = 20 deg
  bound phi = 90 deg
}

# Fig. 4-21/4-22: baseline, nominal plant, 5 deg right turn (Sec. 4.6.2). At this speed a
# coordinated turn has r = (g/V) phi (A.3.1: beta' = -r + 0.0053512 phi), i.e. 0.107 deg/s per 20 deg
# of bank: heading changes are slow, hence the 90 s.
scenario turn_nominal "Fig. 4-21: 5 deg heading turn, baseline, nominal" {
  duration = 90 s
  model = nonlinear
  command psi = step(5 deg, at = 10 s)
}

# Fig. 4-23/4-24: baseline with the uncertainty: diverges within seconds.
scenario turn_uncertain_baseline "Fig. 4-23: 5 deg heading turn, baseline, uncertain (diverges)" {
  duration = 30 s
  model = nonlinear
  adaptation = off
  command psi = step(5 deg, at = 10 s)
  at 5 s: uncertainty { surface_effectiveness = 0.2  cg_shift_aft = 0.7 ft  roll_moment_scale = 0.1 }
  bound alpha = 20 deg                 # ours: beyond these the run counts as diverged
  bound beta = 20 deg
  bound phi = 90 deg
  expect diverges before 20 s          # ours: measured 8.70 s
}

# Fig. 4-25/4-26: adaptive controller, uncertain plant: stable, tracks, with large oscillations.
# The turn is slower than the nominal one (the bank builds up while the lateral adaptation
# catches up), hence the heading at 90 s short of 5 deg (tests/flights_ghv.rs).
scenario turn_adaptive "Fig. 4-25: 5 deg heading turn, adaptive, uncertain" {
  duration = 90 s
  model = nonlinear
  adaptation = on
  command psi = step(5 deg, at = 10 s)
  at 5 s: uncertainty { surface_effectiveness = 0.2  cg_shift_aft = 0.7 ft  roll_moment_scale = 0.1 }
  bound alpha = 20 deg                 # ours: beyond these the run counts as diverged
  bound beta = 20 deg
  bound phi = 90 deg
}

# Fig. 4-27 to 4-29: as turn_adaptive with the sideslip limiter (Sec. 4.6.3). Corollary 3 holds:
# z'_g,cmd,max = 6.9 deg of heading for this limiter (`hac synth`), above the 5 deg command. The
# thesis's "drastically reduced oscillations" do NOT reproduce on our model: the reference
# model's sideslip peaks at 0.114 deg, just past the 0.1 deg inner edge, so the limiter hardly
# acts (gamma at most 0.14) and the run is nearly the same as turn_adaptive (README, "What
# reproduces, and what does not").
scenario turn_beta_limited "Fig. 4-27: 5 deg heading turn, adaptive, uncertain, sideslip limiter" {
  duration = 90 s
  model = nonlinear
  adaptation = on
  limiter = beta
  command psi = step(5 deg, at = 10 s)
  at 5 s: uncertainty { surface_effectiveness = 0.2  cg_shift_aft = 0.7 ft  roll_moment_scale = 0.1 }
  bound alpha = 20 deg                 # ours: beyond these the run counts as diverged
  bound beta = 20 deg
  bound phi = 90 deg
  compare = [turn_adaptive]            # the report overlays Fig. 4-25's run (no limiter) on this one
}

# Fig. 4-30/4-31: adaptive with the roll-angle limiter (Sec. 4.6.3). The thesis's caption says a
# 5 deg turn; we command 10 deg. For this limiter z'_g,cmd,max = 1.36 deg of heading (`hac synth`),
# so both exceed Corollary 3's bound (3.108) and asymptotic tracking is not guaranteed; but under
# the uncertainty the 5 deg turn banks to only ~23 deg without the limiter, little to limit. The
# 10 deg command banks past 75 deg without the limiter and departs (tests/flights_ghv.rs flies
# both). With the bank held (the reference model's at 20 deg, the plant's near 23) the turn rate
# g tan(phi) / V stays under ~0.13 deg/s, and the heading is short of the command at 90 s.
scenario turn_roll_limited "Fig. 4-30: 10 deg heading command, adaptive, uncertain, roll limiter" {
  duration = 90 s
  model = nonlinear
  adaptation = on
  limiter = roll
  command psi = step(10 deg, at = 10 s)
  at 5 s: uncertainty { surface_effectiveness = 0.2  cg_shift_aft = 0.7 ft  roll_moment_scale = 0.1 }
  bound alpha = 20 deg                 # ours: beyond these the run counts as diverged
  bound beta = 20 deg
  bound phi = 90 deg
}

# --------------------------------------------------------------------------------- vehicle data
# The GHV-LIKE nonlinear evaluation model of the `hac-ghv` crate (vehicles/ghv), NOT the AFRL model:
# the AFRL aerodynamic/propulsion tables and inertias are not public (DESIGN.md 4). The model reads
# every number below (docs/spec-language.md, "Vehicle data of the GHV-like model"). Its forces and
# moments come from the dimensional-derivative deck `aero`: body-axis forces per unit mass and
# moments per unit principal inertia, at the trim's dynamic pressure, scaled with q_bar / q_bar_trim
# away from it (rate terms also with V_trim / V, as p b / 2V in a coefficient). The deck's numbers
# are Appendix A's entries minus the kinematic terms that the full equations (4.1)-(4.6) add by
# themselves, so that the model's numerical linearisation at trim reproduces Appendix A
# (tests/ghv_model.rs). The zero-order lift Z_0 and pitching moment M_0 are not listed: the model
# anchors them so that the `trim` state below is an equilibrium.
vehicle ghv {
  # Trim and Earth, as parameters so that the deck's derivations below can use them.
  param V_eq = 5866 ft/s               # Table 4.5
  param alpha_eq = -0.59 deg           # Table 4.5
  param theta_eq = -0.59 deg           # Table 4.5 (level: gamma = theta - alpha = 0)
  param h_eq = 80000 ft                # Table 4.5
  param R_E = 20925646 ft              # WGS-84 equatorial radius (ours: the thesis's sphere is not sized)
  param g_0 = 32.174 ft/s^2            # standard gravity at the surface
  param I_xx = 20 slug*ft^2            # ASSUMED, see inertia below
  param I_yy = 550 slug*ft^2
  param I_zz = 570 slug*ft^2
  # Steady level flight north along the equator: the body pitches nose down at the transport rate
  # q_eq = -V / (R + h) and gravity at altitude is g_0 (R / (R + h))^2.
  param q_eq = -V_eq / (R_E + h_eq)
  param g_eq = g_0 * (R_E / (R_E + h_eq))^2

  mass = 1220.3 lbm                    # Table 4.1, gross weight (= 37.93 slug)
  empty_mass = 993.3 lbm               # Table 4.1, empty weight (not used by the model)
  geometry {                           # Table 4.1 (not used by the model: the deck is dimensional)
    length = 175.9 in
    span = 58.6 in
    nose_diameter = 11.0 in
    tail_diameter = 18.8 in
  }
  # Not public (THESIS-NOTES D): slender-body estimates, our ASSUMPTIONS (DESIGN.md 4). The CG case's
  # severity scales with 1/Iyy and 1/Izz. J_xy = J_yz = 0 by symmetry (Sec. 4.2.1).
  inertia {
    Ixx = I_xx
    Iyy = I_yy
    Izz = I_zz
    Ixz = 0 slug*ft^2
  }
  # Table 4.5: steady level cruise (gamma = theta - alpha = 0). Heading, latitude and longitude are
  # not given ("insignificant", Sec. 4.3): heading north on the equator is ours (the Earth's rotation
  # is then along the velocity: no Coriolis force at trim). p, q, r are the rates relative to the
  # vehicle-carried frame (zero: steady); the absolute rates follow from (4.5).
  trim {
    V = V_eq
    alpha = alpha_eq
    q = 0 deg/s
    theta = theta_eq
    h = h_eq
    beta = 0 deg
    p = 0 deg/s
    r = 0 deg/s
    phi = 0 deg
    psi = 0 deg
    latitude = 0 deg
    longitude = 0 deg
    elevator = 0 deg                   # ours: not given; Z_0 and M_0 are anchored to it
    aileron = 0 deg                    # symmetry
    rudder = 0 deg                     # symmetry
  }
  # Sec. 4.1 and 4.3: the flight condition; the model checks its atmosphere against it (1 %)
  # (Mach 6, not the caption's 5: THESIS-NOTES D).
  condition {
    mach = 6.0
    dynamic_pressure = 1474 psf
  }
  earth {
    radius = R_E
    rotation_rate = 7.2921159e-5 rad/s # sidereal rate
    gravity = g_0
  }
  # Table 4.4: second-order actuators with rate and deflection limits on all four surfaces
  # (Fig. 4-10): G_cs(s) = omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2).
  actuators {
    deflection_limit = 30 deg          # -30 to 30 deg
    rate_limit = 100 deg/s             # -100 to 100 deg/s
    zeta = 0.7
    omega_n = 150 rad/s
  }
  # Sec. 4.5.1: G_th(s) = omega_th / (s + omega_th).
  throttle {
    omega = 10 rad/s
  }
  # Sec. 4.2.2: U = M U_5, U = [u_th, u_elv, u_ail, u_rud], U_5 = [u_th, u_r_elv, u_l_elv, u_r_rud,
  # u_l_rud]. The surfaces are driven by the right inverse M'(MM')^-1: u_r_elv = u_elv + u_ail,
  # u_l_elv = u_elv - u_ail, u_r_rud = u_l_rud = u_rud.
  allocation = [1, 0,   0,    0,   0;
                0, 1/2, 1/2,  0,   0;
                0, 1/2, -1/2, 0,   0;
                0, 0,   0,    1/2, 1/2]
  # Thrust along body x, proportional to throttle and to rho / rho_trim (air-breathing mass flow;
  # ours), independent of speed.
  propulsion {
    X_throttle = 16.7465 / cos(alpha_eq)     # A.1.1: B_p = X_uth cos(alpha_eq), ft/s^2 per unit throttle
  }
  # Deck: <force or moment>_<variable>. Variables: alpha (as alpha - alpha_trim), beta, p, q, r
  # (rad/s, relative to the air), elevator, aileron, rudder (U of (4.9), rad); 0 = value at trim.
  # Derivatives not listed are zero.
  aero {
    # A.1.1 X_V = -0.0058: with the aerodynamic force ~ q_bar ~ V^2 and the thrust independent of
    # V, V' = (aero force along V)/m gives X_V = 2 (cos(alpha) X_0 + sin(alpha) Z_0) / V, with the
    # lift Z_0 = V^2 cos(alpha) / (R + h) - g cos(theta) that the anchor will find. So X_0 (the
    # body-axis drag at trim, ~ 657 lbf) is:
    X_0 = (-0.0058 / (1 s) * V_eq / 2 - sin(alpha_eq) * (V_eq^2 * cos(alpha_eq) / (R_E + h_eq) - g_eq * cos(theta_eq))) / cos(alpha_eq)
    # A.2.1 A_p(1,1) = -0.2398 = alpha'/alpha = cos(alpha) Z_alpha / V (Z_alpha_dot = 0).
    Z_alpha = -0.2398 * V_eq / cos(alpha_eq)
    # A.2.1 A_p(1,2) = 1.0000 = 1 + Z_q / V: Z_q = 0.
    # A.2.1 B_p(1) = -0.0001 (one significant digit, THESIS-NOTES D) = cos(alpha) Z_elv / V.
    Z_elevator = -0.0001 * per_deg * V_eq / cos(alpha_eq)
    M_alpha = 4.5689                   # A.2.1 A_p(2,1), 1/s^2 (M_alpha_dot = 0)
    M_q = -0.1189                      # A.2.1 A_p(2,2), 1/s
    M_elevator = -0.1856 * per_deg     # A.2.1 B_p(2), 1/s^2 per deg, in per rad
    # A.3.1 A_p(1,1) = -0.0697 = Y_beta / V.
    Y_beta = -0.0697 * V_eq
    # A.3.1 A_p(1,2) = -0.0104 = (w + Y_p) / V = sin(alpha) + Y_p / V: the printed entry is
    # almost all body-axis kinematics (sin(alpha_eq) = -0.0103).
    Y_p = (-0.0104 - sin(alpha_eq)) * V_eq
    # A.3.1 A_p(1,3) = -1.0000 = -cos(alpha) + Y_r / V = -0.99995 + Y_r / V: Y_r = 0 to the printed digits.
    # A.3.1 B_p(1,:) = [0, 0.0002] (the 0.0002 to one significant digit).
    Y_rudder = 0.0002 * per_deg * V_eq
    L_beta = -1336.7                   # A.3.1 A_p(2,1), 1/s^2
    L_p = -2.026                       # A.3.1 A_p(2,2), 1/s
    # A.3.1 A_p(2,3) = -0.0075 = L_r + (Iyy - Izz) q_eq / Ixx (inertia coupling of (4.3) at the
    # transport rate, +2.8e-4, 4 % of the entry).
    L_r = -0.0075 - (I_yy - I_zz) * q_eq / I_xx
    L_aileron = -8.0424 * per_deg      # A.3.1 B_p(2,1), per deg
    L_rudder = 10.325 * per_deg        # A.3.1 B_p(2,2), per deg
    N_beta = 2.0689                    # A.3.1 A_p(3,1) (Ixz = 0: no primed-derivative mixing)
    # A.3.1 A_p(3,2) = -0.0015 = N_p + (Ixx - Iyy) q_eq / Izz (inertia coupling, +2.6e-4: 17 % of
    # the entry, so it must be taken out).
    N_p = -0.0015 - (I_xx - I_yy) * q_eq / I_zz
    N_r = -0.0531                      # A.3.1 A_p(3,3)
    N_aileron = 0.0317 * per_deg       # A.3.1 B_p(3,1), per deg
    N_rudder = -0.2848 * per_deg       # A.3.1 B_p(3,2), per deg
  }
}

# Robustness of the adaptive climb (Fig. 4-19) over the Sec. 4.6 cases as continuous parameters:
# the surfaces from 20 % to fully effective, the CG from nominal to 0.7 ft aft, the rolling
# moment from 10 % to nominal, and the onset from 3 to 7 s. A sample that departs (alpha, beta
# or phi beyond its bound) or integrates inaccurately counts as a failure, as does a climb that
# ends more than 100 ft off the command. `hac campaign specs/ghv.spec climb_robustness`.
campaign climb_robustness "Fig. 4-19 over the Sec. 4.6 cases and their onset" {
  scenario = climb_adaptive
  samples = 100
  sampling = latin
  seed = 1
  search = 24                        # evaluations of the worst-case search after the sampling
  vary uncertainty.surface_effectiveness = uniform(0.2, 1)
  vary uncertainty.cg_shift_aft = uniform(0 ft, 0.7 ft)
  vary uncertainty.roll_moment_scale = uniform(0.1, 1)
  vary uncertainty.at = uniform(3 s, 7 s)
  fail late_rms h > 100 ft
}
