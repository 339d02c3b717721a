//! Actuators of Sec. 4.5.1: second-order control surfaces with deflection and rate limits
//! (Table 4.4, Fig. 4-10) and the first-order throttle.
//!
//! Fig. 4-10 is a picture in the thesis; the structure used here is the usual one it depicts:
//! `u_cmd` limited to the deflection range, then `delta'' = omega_n^2 (u_cmd - delta) - 2 zeta
//! omega_n delta'`, with the rate integrator held at the rate limit and the position integrator
//! held at the deflection limit (no wind-up past either). The outputs are the clamped position
//! and rate, so an integrator step that overshoots a limit never reaches the aerodynamics.

use super::data::ActuatorData;

/// One control surface's state derivative `[position', rate']` for command `cmd` (rad).
pub fn surface_derivative(a: &ActuatorData, pos: f64, rate: f64, cmd: f64) -> [f64; 2] {
    let p_lim = a.deflection_limit;
    let r_lim = a.rate_limit;
    let c = cmd.clamp(-p_lim, p_lim);
    let w = a.omega_n;
    let r_out = rate.clamp(-r_lim, r_lim);
    let mut accel = w * w * (c - pos) - 2.0 * a.zeta * w * r_out;
    if (rate >= r_lim && accel > 0.0) || (rate <= -r_lim && accel < 0.0) {
        accel = 0.0;
    }
    let mut pos_dot = r_out;
    if (pos >= p_lim && pos_dot > 0.0) || (pos <= -p_lim && pos_dot < 0.0) {
        pos_dot = 0.0;
    }
    [pos_dot, accel]
}

/// The deflection the aerodynamics sees for a surface position state.
pub fn surface_output(a: &ActuatorData, pos: f64) -> f64 {
    pos.clamp(-a.deflection_limit, a.deflection_limit)
}

/// Throttle (first order, `omega / (s + omega)`): derivative of its state for command `cmd`.
pub fn throttle_derivative(omega: f64, state: f64, cmd: f64) -> f64 {
    omega * (cmd - state)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    fn table_4_4() -> ActuatorData {
        ActuatorData {
            deflection_limit: 30.0 * DEG,
            rate_limit: 100.0 * DEG,
            zeta: 0.7,
            omega_n: 150.0,
        }
    }

    /// RK4 of one surface for `t_end` seconds at 1e-4 s; returns (time, position, rate) samples.
    fn fly(cmd: f64, t_end: f64) -> Vec<(f64, f64, f64)> {
        let a = table_4_4();
        let dt = 1e-4;
        let (mut p, mut r) = (0.0, 0.0);
        let mut out = vec![(0.0, 0.0, 0.0)];
        let n = (t_end / dt).round() as usize;
        for k in 1..=n {
            let f = |p: f64, r: f64| surface_derivative(&a, p, r, cmd);
            let k1 = f(p, r);
            let k2 = f(p + 0.5 * dt * k1[0], r + 0.5 * dt * k1[1]);
            let k3 = f(p + 0.5 * dt * k2[0], r + 0.5 * dt * k2[1]);
            let k4 = f(p + dt * k3[0], r + dt * k3[1]);
            p += dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
            r += dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
            out.push((
                k as f64 * dt,
                surface_output(&a, p),
                r.clamp(-a.rate_limit, a.rate_limit),
            ));
        }
        out
    }

    /// A 0.1 deg step stays below the rate limit (peak rate ~ 0.1 deg * omega_n * 0.46 ~ 7 deg/s),
    /// so it is the linear second-order response: overshoot exp(-zeta pi / sqrt(1 - zeta^2)) =
    /// 4.6 % for zeta = 0.7, reached at t_p = pi / (omega_n sqrt(1 - zeta^2)) = 29.3 ms.
    #[test]
    fn small_step_is_second_order() {
        let s = 0.1 * DEG;
        let tr = fly(s, 0.2);
        let (tp, peak, _) =
            tr.iter()
                .copied()
                .fold((0.0, f64::MIN, 0.0), |m, x| if x.1 > m.1 { x } else { m });
        let overshoot = peak / s - 1.0;
        let z: f64 = 0.7;
        let want = (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
        assert!(
            (overshoot - want).abs() < 1e-3,
            "overshoot {overshoot} vs {want}"
        );
        let tp_want = std::f64::consts::PI / (150.0 * (1.0 - z * z).sqrt());
        assert!((tp - tp_want).abs() < 2e-4, "t_peak {tp} vs {tp_want}");
        assert!((tr.last().unwrap().1 - s).abs() < 1e-6 * s);
    }

    /// A 20 deg step is rate limited: the surface moves at 100 deg/s (takes ~0.2 s), never faster.
    #[test]
    fn large_step_is_rate_limited() {
        let tr = fly(20.0 * DEG, 0.5);
        let max_rate = tr.iter().map(|x| x.2).fold(0.0, f64::max);
        assert!((max_rate - 100.0 * DEG).abs() < 1e-9, "max rate {max_rate}");
        // Position at 0.1 s: about 100 deg/s * (0.1 s - the short acceleration phase).
        let p01 = tr[1000].1 / DEG;
        assert!(p01 > 9.0 && p01 < 10.0, "position at 0.1 s = {p01} deg");
        assert!((tr.last().unwrap().1 - 20.0 * DEG).abs() < 1e-4);
    }

    /// A 40 deg command is held at 30 deg: the command is limited and the position never exceeds
    /// the limit.
    #[test]
    fn deflection_is_limited() {
        let tr = fly(40.0 * DEG, 1.0);
        let max_pos = tr.iter().map(|x| x.1).fold(0.0, f64::max);
        assert!(max_pos <= 30.0 * DEG + 1e-12, "max position {max_pos}");
        assert!((tr.last().unwrap().1 - 30.0 * DEG).abs() < 1e-6);
        let tr = fly(-40.0 * DEG, 1.0);
        assert!((tr.last().unwrap().1 + 30.0 * DEG).abs() < 1e-6);
    }

    /// The throttle is first order: after one time constant, 1 - 1/e of the step.
    #[test]
    fn throttle_first_order() {
        let (w, dt) = (10.0, 1e-4);
        let mut x = 0.0;
        for _ in 0..1000 {
            let f = |x: f64| throttle_derivative(w, x, 1.0);
            let k1 = f(x);
            let k2 = f(x + 0.5 * dt * k1);
            let k3 = f(x + 0.5 * dt * k2);
            let k4 = f(x + dt * k3);
            x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        assert!((x - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "x(0.1 s) = {x}");
    }

    mod generalised {
        use super::super::*;
        use hac_runtime::sim::{Actuator, ActuatorModel};

        const DEG: f64 = std::f64::consts::PI / 180.0;

        /// With symmetric finite limits the runtime's generalised actuator
        /// (`hac_runtime::sim::Actuator`, for the linear model's inputs) is the GHV surface operation
        /// for operation: the same bits, inside the limits, at them and past them.
        #[test]
        fn second_order_with_symmetric_limits_is_the_ghv_surface() {
            let d = ActuatorData {
                deflection_limit: 30.0 * DEG,
                rate_limit: 100.0 * DEG,
                zeta: 0.7,
                omega_n: 150.0,
            };
            let a = Actuator {
                min: -30.0 * DEG,
                max: 30.0 * DEG,
                rate: 100.0 * DEG,
                model: ActuatorModel::SecondOrder {
                    bandwidth: 150.0,
                    damping: 0.7,
                },
            };
            let lim = 30.0 * DEG;
            let vals = [-1.0, -0.6, -lim, -0.1, 0.0, 0.05, lim, 0.6, 2.0];
            for &p in &vals {
                for &r in &vals {
                    for &c in &vals {
                        let mut ds = [0.0; 2];
                        a.derivative(&[p, r * 4.0], c, &mut ds);
                        let want = surface_derivative(&d, p, r * 4.0, c);
                        assert_eq!(ds.map(f64::to_bits), want.map(f64::to_bits), "{p} {r} {c}");
                        assert_eq!(a.position(&[p, r], c), surface_output(&d, p));
                    }
                }
            }
        }
    }
}
