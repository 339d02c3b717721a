//! Actuators between a controller's command and the input a linear plant sees.
//!
//! A certified design assumes `u` reaches the plant as commanded. A real actuator does not:
//! its position is bounded, its rate is bounded and it lags. Flying the design model with an
//! actuator shows how much of the certified behaviour survives that.
//!
//! Positions are perturbations about the trim value of the input (the linear model's
//! coordinates), so the limits need not be symmetric (`[-0.5, 2]` for a throttle trimmed near
//! idle) and may be infinite on either side. The run starts at trim: every actuator state is 0.
//!
//! The structure follows the GHV surfaces (`hac_ghv::actuators`, which tests the two agree
//! bit for bit): the command is limited to
//! the position range first, then the dynamics follow it with each integrator held at its limit,
//! so that nothing winds up past a limit, and the output is the clamped position, so that an RK4
//! stage which overshoots a limit never reaches the plant:
//!
//! - [`ActuatorModel::Ideal`]: no state; the plant sees `clamp(u, min, max)`. The rate limit is
//!   *not* applied: `u` is held over a controller sample, so the position would have to jump at
//!   each sample, and a bound on the rate of a jump means nothing without dynamics to spread it.
//!   A controller that must respect a rate applies it to its own output, per sample.
//! - [`ActuatorModel::FirstOrder`]: one state `delta`,
//!   `delta' = clamp(bandwidth (clamp(u, min, max) - delta), -rate, rate)`, not moving past a
//!   position limit.
//! - [`ActuatorModel::SecondOrder`]: position and rate states, exactly as
//!   `hac_ghv::actuators::surface_derivative` with the deflection range generalised to
//!   `[min, max]`.
//!
//! Infinite limits are exact: `clamp(v, -inf, inf) == v` and every hold test against an infinite
//! limit is false, so an unlimited actuator adds no operation that could round or produce NaN
//! (no `inf - inf` is ever formed: only finite states and commands are subtracted).

use super::plant::PlantError;

/// The dynamics from the (position-limited) command to the position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ActuatorModel {
    /// The position is the limited command at once.
    Ideal,
    /// `bandwidth / (s + bandwidth)`, bandwidth in rad/s.
    FirstOrder {
        /// rad/s, finite and > 0.
        bandwidth: f64,
    },
    /// `bandwidth^2 / (s^2 + 2 damping bandwidth s + bandwidth^2)`.
    SecondOrder {
        /// Natural frequency (rad/s), finite and > 0.
        bandwidth: f64,
        /// Damping ratio, finite and >= 0.
        damping: f64,
    },
}

/// One input's actuator, in the plant's deviation coordinates (about trim, base units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuator {
    /// Lower position limit (`-inf`: none); `min <= 0`, the trim is a reachable position.
    pub min: f64,
    /// Upper position limit (`+inf`: none); `max >= 0`.
    pub max: f64,
    /// Rate limit (per second, > 0; `+inf`: none). Ignored by [`ActuatorModel::Ideal`].
    pub rate: f64,
    /// Dynamics.
    pub model: ActuatorModel,
}

impl Default for Actuator {
    fn default() -> Self {
        Self::UNLIMITED
    }
}

impl Actuator {
    /// The input as the design assumes it: no limit, no lag.
    pub const UNLIMITED: Actuator = Actuator {
        min: f64::NEG_INFINITY,
        max: f64::INFINITY,
        rate: f64::INFINITY,
        model: ActuatorModel::Ideal,
    };

    /// Number of integrated states (0, 1 or 2).
    pub fn state_len(&self) -> usize {
        match self.model {
            ActuatorModel::Ideal => 0,
            ActuatorModel::FirstOrder { .. } => 1,
            ActuatorModel::SecondOrder { .. } => 2,
        }
    }

    /// Names of the states after `prefix` (`<subsystem>.<input>`): `.position`, then `.rate`.
    pub fn state_names(&self, prefix: &str) -> Vec<String> {
        ["position", "rate"]
            .iter()
            .take(self.state_len())
            .map(|s| format!("{prefix}.{s}"))
            .collect()
    }

    /// Can the plant see anything but the command itself? (A trace logs the achieved position
    /// only then, so that the outputs of unlimited designs do not change.) The rate limit of an
    /// ideal actuator does not count: it is not applied.
    pub fn acts(&self) -> bool {
        self.min.is_finite() || self.max.is_finite() || self.model != ActuatorModel::Ideal
    }

    /// Refuse what would make `clamp` panic, NaN reach the plant or the run start off trim.
    pub fn check(&self) -> Result<(), PlantError> {
        let bad = |why: String| Err(PlantError(why));
        if self.min.is_nan() || self.max.is_nan() || self.min > 0.0 || self.max < 0.0 {
            return bad(format!(
                "position limits [{}, {}] must hold the trim (0)",
                self.min, self.max
            ));
        }
        if self.rate.is_nan() || self.rate <= 0.0 {
            return bad(format!("rate limit {} must be > 0", self.rate));
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        match self.model {
            ActuatorModel::Ideal => Ok(()),
            ActuatorModel::FirstOrder { bandwidth } if positive(bandwidth) => Ok(()),
            ActuatorModel::SecondOrder { bandwidth, damping }
                if positive(bandwidth) && damping.is_finite() && damping >= 0.0 =>
            {
                Ok(())
            }
            m => bad(format!(
                "actuator dynamics {m:?} need a finite bandwidth > 0 (and damping >= 0)"
            )),
        }
    }

    /// The position the plant sees, from the actuator's states `s` (`state_len()` of them) and
    /// the command `cmd`.
    #[inline]
    pub fn position(&self, s: &[f64], cmd: f64) -> f64 {
        match self.model {
            ActuatorModel::Ideal => cmd.clamp(self.min, self.max),
            _ => s[0].clamp(self.min, self.max),
        }
    }

    /// Derivative `ds` of the states `s` for command `cmd`.
    pub fn derivative(&self, s: &[f64], cmd: f64, ds: &mut [f64]) {
        let c = cmd.clamp(self.min, self.max);
        match self.model {
            ActuatorModel::Ideal => {}
            ActuatorModel::FirstOrder { bandwidth } => {
                let pos = s[0];
                ds[0] =
                    self.hold_position(pos, (bandwidth * (c - pos)).clamp(-self.rate, self.rate));
            }
            ActuatorModel::SecondOrder { bandwidth, damping } => {
                let (pos, rate) = (s[0], s[1]);
                let w = bandwidth;
                let r_lim = self.rate;
                let r_out = rate.clamp(-r_lim, r_lim);
                let mut accel = w * w * (c - pos) - 2.0 * damping * w * r_out;
                if (rate >= r_lim && accel > 0.0) || (rate <= -r_lim && accel < 0.0) {
                    accel = 0.0;
                }
                ds[0] = self.hold_position(pos, r_out);
                ds[1] = accel;
            }
        }
    }

    /// No motion past a position limit (the position integrator's no-windup rule).
    #[inline]
    fn hold_position(&self, pos: f64, pos_dot: f64) -> f64 {
        if (pos >= self.max && pos_dot > 0.0) || (pos <= self.min && pos_dot < 0.0) {
            0.0
        } else {
            pos_dot
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    pub(crate) fn first(bandwidth: f64, min: f64, max: f64, rate: f64) -> Actuator {
        Actuator {
            min,
            max,
            rate,
            model: ActuatorModel::FirstOrder { bandwidth },
        }
    }

    fn second(bandwidth: f64, damping: f64, min: f64, max: f64, rate: f64) -> Actuator {
        Actuator {
            min,
            max,
            rate,
            model: ActuatorModel::SecondOrder { bandwidth, damping },
        }
    }

    /// RK4 of one actuator from trim, command `cmd(t)` held over each step of `dt`; returns
    /// (time, position the plant sees, raw states) after every step.
    fn fly(
        a: &Actuator,
        cmd: impl Fn(f64) -> f64,
        dt: f64,
        t_end: f64,
    ) -> Vec<(f64, f64, Vec<f64>)> {
        let n = a.state_len();
        let mut s = vec![0.0; n];
        let mut out = vec![(0.0, a.position(&s, cmd(0.0)), s.clone())];
        let steps = (t_end / dt).round() as usize;
        let f = |s: &[f64], c: f64| {
            let mut d = vec![0.0; n];
            a.derivative(s, c, &mut d);
            d
        };
        let axpy = |s: &[f64], h: f64, k: &[f64]| -> Vec<f64> {
            s.iter().zip(k).map(|(x, k)| x + h * k).collect()
        };
        for k in 0..steps {
            let c = cmd(k as f64 * dt);
            let k1 = f(&s, c);
            let k2 = f(&axpy(&s, 0.5 * dt, &k1), c);
            let k3 = f(&axpy(&s, 0.5 * dt, &k2), c);
            let k4 = f(&axpy(&s, dt, &k3), c);
            for i in 0..n {
                s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            let t = (k + 1) as f64 * dt;
            out.push((t, a.position(&s, cmd(t)), s.clone()));
        }
        out
    }

    /// Unlimited first order: after one time constant 1/bandwidth, 1 - 1/e of the step.
    #[test]
    fn first_order_step_has_its_time_constant() {
        let a = first(10.0, f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY);
        let tr = fly(&a, |_| 1.0, 1e-4, 0.1);
        let x = tr.last().unwrap().1;
        assert!((x - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "x(0.1 s) = {x}");
    }

    /// bandwidth 100, rate 2/s, step 1: `100 (1 - delta) > 2` until delta = 0.98, so the position
    /// is the ramp 2 t up to t = 0.49 s (RK4 of a constant slope is exact), then the exponential.
    #[test]
    fn first_order_rate_limited_step_is_a_ramp() {
        let a = first(100.0, f64::NEG_INFINITY, f64::INFINITY, 2.0);
        let tr = fly(&a, |_| 1.0, 1e-3, 1.0);
        for &(t, x, _) in tr.iter().filter(|r| r.0 <= 0.485) {
            assert!(
                (x - 2.0 * t).abs() < 1e-12,
                "x({t}) = {x}, ramp {}",
                2.0 * t
            );
        }
        let max_slope = tr
            .windows(2)
            .map(|w| (w[1].1 - w[0].1) / 1e-3)
            .fold(0.0, f64::max);
        assert!(max_slope <= 2.0 + 1e-9, "slope {max_slope}");
        assert!((tr.last().unwrap().1 - 1.0).abs() < 1e-9);
    }

    /// Table 4.4's surface with the generalised limits [-30 deg, 30 deg]: a 0.1 deg step stays
    /// below the rate limit, so the overshoot and peak time are the linear second order's
    /// (exp(-zeta pi / sqrt(1 - zeta^2)) = 4.6 % at pi / (omega_n sqrt(1 - zeta^2)) = 29.3 ms).
    #[test]
    fn second_order_small_step_overshoots_like_the_ghv_surface() {
        let z: f64 = 0.7;
        let a = second(150.0, z, -30.0 * DEG, 30.0 * DEG, 100.0 * DEG);
        let s = 0.1 * DEG;
        let tr = fly(&a, |_| s, 1e-4, 0.2);
        let (tp, peak) =
            tr.iter()
                .map(|r| (r.0, r.1))
                .fold((0.0, f64::MIN), |m, x| if x.1 > m.1 { x } else { m });
        let want = (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
        assert!(
            (peak / s - 1.0 - want).abs() < 1e-3,
            "overshoot {}",
            peak / s - 1.0
        );
        let tp_want = std::f64::consts::PI / (150.0 * (1.0 - z * z).sqrt());
        assert!((tp - tp_want).abs() < 2e-4, "t_peak {tp} vs {tp_want}");
        assert!((tr.last().unwrap().1 - s).abs() < 1e-6 * s);
    }

    /// Asymmetric limits [-0.5, 2]: a lightly damped second order and a first order driven far
    /// past both limits and back never put the plant outside them, reach them, and do not wind
    /// up (they leave a limit as soon as the command comes back inside).
    #[test]
    fn asymmetric_position_limits_are_never_exceeded() {
        let cmd = |t: f64| match t {
            t if t < 1.0 => 5.0,
            t if t < 2.0 => -5.0,
            _ => 1.0,
        };
        for a in [
            second(40.0, 0.3, -0.5, 2.0, f64::INFINITY),
            second(40.0, 0.3, -0.5, 2.0, 30.0),
            first(40.0, -0.5, 2.0, f64::INFINITY),
            first(40.0, -0.5, 2.0, 10.0),
        ] {
            let tr = fly(&a, cmd, 1e-3, 3.0);
            let (lo, hi) = tr
                .iter()
                .fold((f64::MAX, f64::MIN), |m, r| (m.0.min(r.1), m.1.max(r.1)));
            assert!(lo >= -0.5 && hi <= 2.0, "{a:?}: position in [{lo}, {hi}]");
            let at = |t: f64| tr[(t / 1e-3).round() as usize].1;
            // (A second order that bounced off a limit settles back onto it from inside.)
            assert!(
                (at(0.99) - 2.0).abs() < 1e-6,
                "{a:?} short of the upper limit"
            );
            assert!(
                (at(1.99) + 0.5).abs() < 1e-6,
                "{a:?} short of the lower limit"
            );
            assert!((at(3.0) - 1.0).abs() < 1e-3, "{a:?} wound up: {}", at(3.0));
        }
        let ideal = Actuator {
            min: -0.5,
            max: 2.0,
            rate: 1.0,
            model: ActuatorModel::Ideal,
        };
        assert_eq!(ideal.state_len(), 0);
        assert_eq!(
            [5.0, -5.0, 1.0].map(|c| ideal.position(&[], c)),
            [2.0, -0.5, 1.0]
        );
    }

    /// Infinite limits: no NaN anywhere, the unlimited position is the state, the command the
    /// ideal one.
    #[test]
    fn infinite_limits_produce_no_nan() {
        let inf = f64::INFINITY;
        for a in [
            second(10.0, 0.5, -inf, inf, inf),
            second(10.0, 0.5, -inf, 1.0, inf),
            second(10.0, 0.5, -1.0, inf, 3.0),
            first(10.0, -inf, inf, inf),
            first(10.0, -inf, 0.0, 2.0),
        ] {
            a.check().unwrap();
            for &(p, r, c) in &[(0.0, 0.0, 1e300), (1e10, -1e10, -1e300), (-3.0, 5.0, 0.0)] {
                let s = [p, r];
                let mut ds = [0.0; 2];
                a.derivative(&s[..a.state_len()], c, &mut ds);
                assert!(
                    ds.iter().all(|v| !v.is_nan()),
                    "{a:?} at {s:?}, {c}: {ds:?}"
                );
                assert!(!a.position(&s, c).is_nan());
            }
        }
        assert_eq!(Actuator::UNLIMITED.position(&[], 1e300), 1e300);
        assert!(!Actuator::UNLIMITED.acts());
    }

    #[test]
    fn bad_actuators_are_refused() {
        let ok = first(10.0, -1.0, 1.0, 1.0);
        for bad in [
            Actuator { min: 0.5, ..ok },
            Actuator { max: -0.1, ..ok },
            Actuator {
                min: f64::NAN,
                ..ok
            },
            Actuator { rate: 0.0, ..ok },
            Actuator {
                rate: f64::NAN,
                ..ok
            },
            first(0.0, -1.0, 1.0, 1.0),
            first(f64::INFINITY, -1.0, 1.0, 1.0),
            second(10.0, -0.1, -1.0, 1.0, 1.0),
            second(f64::NAN, 0.5, -1.0, 1.0, 1.0),
        ] {
            assert!(bad.check().is_err(), "{bad:?} accepted");
        }
        ok.check().unwrap();
    }
}
