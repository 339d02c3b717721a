# Inverted pendulum on a cart: thesis Sec. 2.4.1 (inner loop) and Sec. 3.7.1 (outer loop).
#
# The matrices are computed from the physical parameters of (2.65) with the linearised equations
# (2.64), not copied, so that the printed typo in B_gd (96.04 = g^2 where m^2 g l / mu = 9.8 is
# meant; THESIS-NOTES D) is not reproduced. With J = 0 they give the printed A_p, B_p exactly.

title "Inverted pendulum cart (Wiese 2016, Sec. 2.4.1 and 3.7.1)"
units si

param m     = 1 kg          # pendulum mass (2.65)
param M     = 1 kg          # cart mass (2.65)
param l     = 1 m           # pendulum length (2.65)
param J     = 0             # pendulum moment of inertia about its centre, kg m^2 (J = 0 reproduces (2.66))
param gamma = 1 N*s/m       # viscous friction on the pendulum (2.65)
param c     = 1 N*s/m       # viscous friction on the cart (2.65)
param g     = 9.8 m/s^2     # gravity (2.65)

const M_t = M + m                     # total mass, below (2.64)
const J_t = J + m*l^2                 # total inertia, below (2.64)
const mu  = M_t*J_t - m^2*l^2         # below (2.64)

subsystem cart {
  # x_p = [theta_dot, x_dot] (dynamics), x_g = [theta, x] (kinematics): the partition of (2.64).
  states inner [theta_dot: deg/s, x_dot] outer [theta: deg, x]
  inputs [F]

  A_p  = [-gamma*M_t/mu,       -c*l*m/mu;
          -gamma*J_t*l*m/mu,   -c*J_t/mu]              # (2.64) upper-left block = [-2 -1; -1 -1]
  B_p  = [l*m/mu; J_t/mu]                              # (2.64) = [1; 1]
  B_gd = [M_t*m*g*l/mu, 0;
          m^2*g*l^2/mu, 0]                             # (2.64): [19.6 0; 9.8 0], not the printed 96.04
  A_g  = zeros(2, 2)                                   # (3.109)
  B_gp = eye(2)                                        # (3.109)

  # Inner loop: cart velocity measured and regulated (2.66). Outer loop: the pendulum's position
  # x_pendulum = l theta + x (3.109), measured and regulated.
  output x_pend = l*theta + x
  measure  x_dot, x_pend
  regulate x_dot, x_pend

  design {
    rate = 1 kHz
    uncertainty { sign_Lambda = [1]  Psi_max = 10 }    # Assumption 1E; Psi_max from Sec. 2.4.1
    inner {
      Q = diag(0, 0, 1)  R = 1e-6                      # Sec. 2.4.1
      X = [1.1, 1; 1, 10]                              # Sec. 2.4.1 (lies on the boundary of (2.43): THESIS-NOTES B)
      objective = min_norm
      Gamma = 100                                      # not printed (THESIS-NOTES C): ours; 1e3 and more excite the pendulum after adaptation starts (1e5 diverges at 30.2 s)
    }
    outer {
      # Sec. 3.7.1 prints 5 weights for the 6-dim forward-loop state [x_m (3); x_gm (2); x_fm (1)];
      # read as a zero lost before the integrator weight (THESIS-NOTES D).
      Q = diag(0, 0, 0, 0, 0, 1)  R = 0.01
      X_D = auto                                       # printed X_D12 = 0.0086621 follows the uncorrected formula (THESIS-NOTES A)
      P_Lambda = diag(0.025, 0.025)                    # Sec. 3.7.1
      Q_g = auto
    }
  }
  limiter {
    Q_bar = auto   k_r = 1   R_lim = 1                 # not printed: knobs of ours
    limit theta_dot: inside 60 deg/s, outside 80 deg/s # Fig. 3-10: pendulum rate kept within 80 deg/s
  }
}

# Fig. 2-5: inner loop tracks a piecewise-constant cart-velocity command; uncertainty (c = 0 and 65 %
# force) on at 10 s, adaptation on at 30 s.
# Fig. 2-5 is flown here on the inner-loop design model (2.1), i.e. (1.6) without B_gd x_g
# (`model = uncoupled`): with this consistent B_gd the coupled loop with only the cart-velocity
# loop closed has an eigenvalue at +2.67 (the pendulum falls: `hac synth` warns, scenario
# `inner_coupled` shows it). The thesis flew its printed B_gd (96.04), with which the same design
# is stable on the coupled plant and the figure reproduces: specs/pendulum-as-printed.spec.
scenario inner "Fig. 2-5: cart-velocity tracking, uncertainty at 10 s, adaptation at 30 s" {
  duration = 50 s
  model = uncoupled
  command x_dot = square(0.5 m/s, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.65  Psi_p = [0; 1] }    # Sec. 2.4.1
  at 30 s: adaptation on
}

# The same run on the coupled plant (1.6): the pendulum angle, which the cart-velocity loop does
# not see, feeds back through B_gd and the loop diverges (nominal closed-loop eigenvalue +2.67).
scenario inner_coupled "Fig. 2-5 on the coupled plant: the pendulum falls without the outer loop" {
  duration = 50 s
  model = linear
  command x_dot = square(0.5 m/s, period = 20 s)
  bound theta = 90 deg                 # the linearisation means nothing beyond this
  expect diverges before 5 s
}

# Fig. 3-9: the outer loop tracks pendulum position; same uncertainty and timing.
scenario outer "Fig. 3-9: pendulum-position tracking with the outer loop" {
  duration = 60 s
  model = linear
  command x_pend = square(1 m, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.65  Psi_p = [0; 1] }
  at 30 s: adaptation on
}

# Fig. 3-10: as Fig. 3-9 with the state limiter keeping the pendulum rate within 80 deg/s.
scenario outer_limited "Fig. 3-10: as outer, pendulum rate limited to 80 deg/s" {
  duration = 60 s
  model = linear
  limiter = on
  command x_pend = square(1 m, period = 20 s)
  at 10 s: uncertainty { Lambda = 0.65  Psi_p = [0; 1] }
  at 30 s: adaptation on
  compare = [outer]                    # the report overlays Fig. 3-9's run on this one
}

# Robustness of Fig. 3-9's design over the uncertainty set and beyond it: the effectiveness from
# a third to more than nominal, the matched term up to 1.2 Psi_max (samples beyond Psi_max are
# reported as outside the certificate), the uncertainty's onset and the command's amplitude.
# `hac campaign specs/pendulum.spec outer_robustness` (docs/campaigns.md).
campaign outer_robustness "Fig. 3-9 over Lambda, Psi, onset and amplitude" {
  scenario = outer
  samples = 200
  sampling = latin
  seed = 1
  search = 24                        # evaluations of the worst-case search after the sampling
  vary uncertainty.Lambda[1] = uniform(0.3, 1.2)
  vary uncertainty.Psi_p[2, 1] = uniform(-12, 12)
  vary uncertainty.at = uniform(5 s, 25 s)
  vary command.x_pend = uniform(0.5, 1.5)
  fail rms x_pend > 1 m
}
