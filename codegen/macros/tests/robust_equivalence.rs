//! Generated controllers with the robust law (output limiter, hedging, freezing, projection;
//! docs/robust-adaptation.md) against the generic runtime, over whole simulated runs of the
//! plants of `tests/robust.spec`: every output (u, u_cmd, r, z_p,cmd, z_g,cmd, gamma, e_y), the
//! state, Theta and the limiter's last output are compared at every sample, with the robust
//! additions on and off. Expected difference zero (the same operations on the same constants,
//! `hac_runtime::fixed`'s shared helpers); asserted: exact equality. Each run also asserts that
//! what it claims to exercise happened (the limiter acted, Theta reached the projection's
//! radius, freezing held Theta). The C target (tests/c_driver) flies alongside, fed the same
//! inputs, and is held to the same exact equality.

mod c_driver;

use hac_codegen::bridge::controller;
use hac_codegen::bridge::partition::{measure, rk4_sample};
use hac_runtime::controller::Controller;
use hac_synth as synth;
use nalgebra::{DMatrix, DVector};

mod gen {
    hac_macros::controller!("tests/robust.spec");
}

mod gen_sensors {
    hac_macros::controller!("tests/sensors.spec");
}

/// The signals of one step and the state after it, as plain vectors.
#[derive(Debug, PartialEq)]
struct Snapshot {
    signals: Vec<Vec<f64>>,
    state: Vec<f64>,
    theta: Vec<f64>,
    u_prev: Vec<f64>,
}

/// What a run exercised.
#[derive(Debug, Default)]
struct Seen {
    limited: usize,
    theta_peak: f64,
    frozen: usize,
    samples: usize,
    /// When both controllers refused to go on, if they did.
    stopped: Option<f64>,
}

macro_rules! fly {
    ($name:literal, $module:ident, $outer:expr, $robust:expr, $seconds:expr $(, $lim:ident)?) => {{
        use gen::$module as g;
        let path = format!("{}/tests/robust.spec", env!("CARGO_MANIFEST_DIR"));
        let spec = hac_dsl::load(&path).unwrap();
        let sub = spec.subsystem($name).unwrap();
        let d = synth::synthesize_subsystem(sub).unwrap();
        let limiter = sub.limiters.first().map(|l| l.name.as_str());
        let data = controller::controller_data(sub, &d, limiter).unwrap();
        let mut rt = Controller::new(data).unwrap();
        let mut gc = g::Controller::new();
        rt.set_outer_loop($outer);
        gc.set_outer_loop($outer);
        rt.set_robust($robust);
        gc.set_robust($robust);
        $(gc.set_limiter(Some(g::Limiter::$lim));)?
        let mut cc = c_driver::CController::new("tests/robust.spec", "robust", $name);
        cc.set_outer_loop($outer);
        cc.set_robust($robust);
        $(assert_eq!(cc.set_limiter(0), 0, stringify!($lim));)?
        let pl = &sub.plant;
        let (np, m) = (pl.b_p.nrows(), pl.b_p.ncols());
        let ng = pl.outer.as_ref().map_or(0, |o| o.a_g.nrows());
        let dt = 1.0 / sub.design.rate_hz;
        let mut x = DVector::<f64>::zeros(np + ng);
        let (mut lambda, mut psi) = (DMatrix::<f64>::identity(m, m), DMatrix::<f64>::zeros(np, m));
        let mut seen = Seen::default();
        let steps = ($seconds / dt) as usize;
        for k in 0..steps {
            let t = k as f64 * dt;
            if k == steps / 5 {
                lambda *= 0.6;
                psi[(1, 0)] = 1.0;
            }
            let (y, z, yg) = measure(sub, &x);
            let c = if (t / 6.0).fract() < 0.5 { 0.5 } else { -0.5 };
            let cmd = vec![c; rt.command_len()];
            let before = rt.theta().clone();
            let a = rt.step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd);
            let mut gcmd = [0.0; g::NC];
            gcmd[..cmd.len()].copy_from_slice(&cmd);
            let b = gc.step(
                &y.as_slice().try_into().unwrap(),
                &z.as_slice().try_into().unwrap(),
                &yg.as_slice().try_into().unwrap(),
                &gcmd,
            );
            let cr = cc.step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd);
            let (a, b) = match (a, b) {
                (Ok(a), Ok(b)) => (a, b),
                (Err(ea), Err(eb)) => {
                    // Both refuse alike (the thesis's law winding up until the state overflows).
                    assert_eq!(ea.to_string(), eb.to_string());
                    assert_eq!(ea.to_string(), c_driver::message(&cr), "C at t = {t}");
                    seen.stopped = Some(t);
                    break;
                }
                (a, b) => panic!("{} at t = {t}: runtime {a:?}, generated {b:?}", $name),
            };
            let snap_rt = Snapshot {
                signals: vec![
                    a.u.as_slice().to_vec(),
                    a.u_cmd.as_slice().to_vec(),
                    a.r.as_slice().to_vec(),
                    a.z_p_cmd.as_slice().to_vec(),
                    a.z_g_cmd.as_slice().to_vec(),
                    vec![a.gamma],
                    a.e_y.as_slice().to_vec(),
                ],
                state: rt.state().as_slice().to_vec(),
                theta: (0..rt.theta().nrows())
                    .flat_map(|i| (0..m).map(move |j| (i, j)))
                    .map(|(i, j)| rt.theta()[(i, j)])
                    .collect(),
                u_prev: rt.u_prev().as_slice().to_vec(),
            };
            let snap_gen = Snapshot {
                signals: vec![
                    b.u.to_vec(),
                    b.u_cmd.to_vec(),
                    b.r.to_vec(),
                    b.z_p_cmd.to_vec(),
                    b.z_g_cmd.map(|v| v.to_vec()).unwrap_or_default(),
                    vec![b.gamma],
                    b.e_y.to_vec(),
                ],
                state: gc.state().to_vec(),
                theta: gc.theta().iter().flatten().copied().collect(),
                u_prev: gc.u_prev().to_vec(),
            };
            assert_eq!(snap_rt, snap_gen, "{} robust {}: differ at t = {t}", $name, $robust);
            let cs = cr.signals.clone().unwrap_or_else(|| {
                panic!("{} at t = {t}: C refused: {}", $name, c_driver::message(&cr))
            });
            let snap_c = Snapshot {
                signals: vec![
                    cs.u,
                    cs.u_cmd,
                    cs.r,
                    cs.z_p_cmd,
                    cs.z_g_cmd.unwrap_or_default(),
                    vec![cs.gamma],
                    cs.e_y,
                ],
                state: cr.z,
                theta: cr.theta,
                u_prev: cr.u_prev,
            };
            assert_eq!(snap_rt, snap_c, "{} robust {}: C differs at t = {t}", $name, $robust);
            seen.samples += 1;
            if a.u != a.u_cmd {
                seen.limited += 1;
                if rt.theta() == &before && k > steps / 2 {
                    seen.frozen += 1;
                }
            }
            for j in 0..m {
                seen.theta_peak = seen.theta_peak.max(rt.theta().column(j).norm());
            }
            // RK4 over the sample with the limited u held, on (1.6).
            rk4_sample(&mut x, sub, &lambda, &psi, &a.u, dt, true);
        }
        eprintln!("{} robust {}: {seen:?}", $name, $robust);
        seen
    }};
}

#[test]
fn hedged_and_projected_controller_equals_the_runtime() {
    let on = fly!("hedged", hedged, true, true, 20.0, Default);
    assert!(on.stopped.is_none());
    assert!(
        on.limited > 100,
        "the output limiter acted on {} samples",
        on.limited
    );
    // The projection's radius is 2 sqrt(1.2) = 2.19: reached, never exceeded.
    let radius = 2.0 * 1.2f64.sqrt();
    assert!(on.theta_peak > 0.9 * radius && on.theta_peak <= radius * (1.0 + 1e-12));
    let open = fly!("hedged", hedged, false, true, 5.0, Default);
    assert!(open.limited > 10);
    // The thesis's law on the same actuator: Theta winds up until the state would overflow,
    // refused alike by both.
    let off = fly!("hedged", hedged, true, false, 20.0, Default);
    assert!(off.limited > 100);
    assert!(off.theta_peak > 1e3 * on.theta_peak, "{off:?}");
}

#[test]
fn frozen_and_projected_controller_equals_the_runtime() {
    let on = fly!("frozen", frozen, false, true, 20.0);
    assert!(on.stopped.is_none());
    assert!(on.limited > 100 && on.frozen > 100, "{on:?}");
    assert!(
        on.limited < on.samples && on.theta_peak > 0.0,
        "Theta never moved: {on:?}"
    );
    let off = fly!("frozen", frozen, false, false, 20.0);
    assert!(off.frozen < on.frozen, "{off:?}");
}

/// The spec's sensor ranges (tests/sensors.spec) in both controllers: the same inputs are refused with the same error,
/// neither state moves, and the next good sample gives the same numbers again. `x_dot` is both
/// y_p and z_p; `x_pend` (y_g) has only an upper bound.
#[test]
fn sensor_ranges_refuse_the_same_steps_and_keep_the_state() {
    use gen_sensors::cart as g;
    let path = format!("{}/tests/sensors.spec", env!("CARGO_MANIFEST_DIR"));
    let spec = hac_dsl::load(&path).unwrap();
    let sub = spec.subsystem("cart").unwrap();
    let d = synth::synthesize_subsystem(sub).unwrap();
    let mut rt = Controller::new(controller::controller_data(sub, &d, None).unwrap()).unwrap();
    let mut gc = g::Controller::new();
    let mut cc = c_driver::CController::new("tests/sensors.spec", "sensors", "cart");
    assert_eq!((g::Y_P_MIN, g::Y_P_MAX), ([-50.0], [50.0]));
    assert_eq!((g::Y_G_MIN, g::Y_G_MAX), ([f64::NEG_INFINITY], [100.0]));
    let cmd = [0.3; g::NC];
    let good = |rt: &mut Controller,
                gc: &mut g::Controller,
                cc: &mut c_driver::CController,
                y: f64,
                yg: f64| {
        let a = rt
            .step(&[y], &[y], &[yg], &cmd[..rt.command_len()])
            .unwrap();
        let b = gc.step(&[y], &[y], &[yg], &cmd).unwrap();
        let c = cc.step(&[y], &[y], &[yg], &cmd);
        assert_eq!(a.u.as_slice(), b.u.as_slice());
        assert_eq!(a.u.as_slice(), c.signals.unwrap().u.as_slice());
        assert_eq!(rt.state().as_slice(), gc.state().as_slice());
        assert_eq!(rt.state().as_slice(), c.z.as_slice());
    };
    for k in 0..50 {
        good(&mut rt, &mut gc, &mut cc, 0.01 * k as f64, 0.02 * k as f64);
    }
    let before = (rt.state().clone(), gc.state().to_vec());
    for (y, z, yg, name, index) in [
        (50.5, 0.0, 0.0, "y_p", 0),
        (0.0, -51.0, 0.0, "z_p", 0),
        (0.0, 0.0, 100.1, "y_g", 0),
    ] {
        let a = rt
            .step(&[y], &[z], &[yg], &cmd[..rt.command_len()])
            .unwrap_err();
        let b = gc.step(&[y], &[z], &[yg], &cmd).unwrap_err();
        let c = cc.step(&[y], &[z], &[yg], &cmd);
        assert_eq!(a.to_string(), b.to_string());
        assert_eq!(a.to_string(), c_driver::message(&c), "C");
        assert_eq!(c.z, before.1, "C: a refused step moved the state");
        assert_eq!(b, hac_runtime::fixed::StepError::Sensor { name, index });
        assert_eq!(
            a.to_string(),
            format!("input `{name}`[{index}] is outside its sensor range")
        );
        assert_eq!(
            (rt.state().clone(), gc.state().to_vec()),
            before,
            "a refused step moved a state"
        );
    }
    // The bounds themselves are valid measurements; a very negative y_g has no lower bound.
    good(&mut rt, &mut gc, &mut cc, 50.0, -1e3);
    good(&mut rt, &mut gc, &mut cc, 0.0, 0.0);
}
