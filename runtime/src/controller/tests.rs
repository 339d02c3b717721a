use super::*;

fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, v)
}

/// Thesis pendulum inner loop (Sec. 2.4): A_p = [-2 -1; -1 -1], B_p = [1; 1], C_p = C_pz = [0 1],
/// augmented with the integrator of z_p,cmd - z_p.
fn pendulum_plant() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let a = m(3, 3, &[-2.0, -1.0, 0.0, -1.0, -1.0, 0.0, 0.0, -1.0, 0.0]);
    let b = m(3, 1, &[1.0, 1.0, 0.0]);
    let c = m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    let b_cmd = m(3, 1, &[0.0, 0.0, 1.0]);
    (a, b, c, b_cmd)
}

/// K_x by Ackermann's formula for poles -2, -3, -4 (u = K_x^T x, K_x = -K_ack^T).
fn ackermann_kx(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let mut ctrb = DMatrix::<f64>::zeros(n, n);
    let mut col = b.clone();
    for j in 0..n {
        ctrb.set_column(j, &col.column(0));
        col = a * col;
    }
    let phi = (a + &id * 2.0) * (a + &id * 3.0) * (a + &id * 4.0);
    let mut en = DMatrix::<f64>::zeros(1, n);
    en[(0, n - 1)] = 1.0;
    let k_ack = en * ctrb.try_inverse().unwrap() * phi;
    -k_ack.transpose()
}

/// Inner-loop design: P = [1 -1 0; -1 2 0; 0 0 1] gives P B = C^T [1; 0], so S_1 = [1 0], and
/// P L = [0 0; 0 0; 0.5 -l33] makes sym(P(A + LC)) negative definite for l33 >= 1 (SPR error
/// dynamics), i.e. L = [0 0; 0 0; 0.5 -l33].
fn pendulum_inner(l33: f64, gamma: f64) -> InnerLoop {
    let (a, b, c, b_cmd) = pendulum_plant();
    let k_x = ackermann_kx(&a, &b);
    InnerLoop {
        k_x,
        l: m(3, 2, &[0.0, 0.0, 0.0, 0.0, 0.5, -l33]),
        s1: m(1, 2, &[1.0, 0.0]),
        gamma: DMatrix::identity(3, 3) * gamma,
        sign_lambda: DVector::from_vec(vec![1.0]),
        a,
        b,
        c,
        b_cmd,
    }
}

/// A pendulum-shaped outer loop with arbitrary (not designed) gains: only for structure tests.
fn some_outer() -> OuterLoop {
    OuterLoop {
        b_d: m(3, 2, &[19.6, 0.0, 9.8, 0.0, 0.0, 0.0]),
        b_g: m(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        a_g: DMatrix::zeros(2, 2),
        c_g: m(1, 2, &[1.0, 1.0]),
        c_gz: m(1, 2, &[1.0, 1.0]),
        l_g: m(2, 1, &[-3.0, -1.0]),
        l_y: m(2, 2, &[-1.0, 0.2, 0.3, -0.5]),
        s_g: m(1, 1, &[0.7]),
        k_bar: m(6, 1, &[-0.5, 0.2, 1.0, -2.0, 0.4, 1.5]),
    }
}

fn some_limiter() -> Limiter {
    Limiter {
        k_lim: m(1, 6, &[0.1, -0.2, 0.3, 0.05, -0.1, 0.2]),
        k_r: m(1, 1, &[2.0]),
        limits: vec![
            Limit {
                index: 0,
                inside: 0.2,
                outside: 0.4,
            },
            Limit {
                index: 3,
                inside: 1.0,
                outside: 2.0,
            },
        ],
    }
}

/// RK4 of zeta' = [A_ref | B_ref] [z; w] with w held, also integrating int z.
fn rk4_hold(
    cont: &DMatrix<f64>,
    z0: &DVector<f64>,
    w: &DVector<f64>,
    h: f64,
    k: usize,
) -> (DVector<f64>, DVector<f64>) {
    let nn = cont.nrows();
    let f = |z: &DVector<f64>| {
        let mut zeta = DVector::zeros(cont.ncols());
        zeta.rows_mut(0, nn).copy_from(z);
        zeta.rows_mut(nn, w.len()).copy_from(w);
        cont * zeta
    };
    let dt = h / k as f64;
    let mut z = z0.clone();
    let mut iz = DVector::zeros(nn);
    for _ in 0..k {
        // augmented state (z, iz): iz' = z
        let k1 = f(&z);
        let j1 = z.clone();
        let z2 = &z + &k1 * (dt / 2.0);
        let k2 = f(&z2);
        let z3 = &z + &k2 * (dt / 2.0);
        let k3 = f(&z3);
        let z4 = &z + &k3 * dt;
        let k4 = f(&z4);
        iz += (j1 + &z2 * 2.0 + &z3 * 2.0 + &z4) * (dt / 6.0);
        z += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    (z, iz)
}

fn rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

#[test]
fn discretisation_matches_fine_rk4_stiff() {
    let dt = 1e-3;
    for (outer, limiter) in [(false, false), (true, false), (true, true)] {
        let data = ControllerData::new(
            dt,
            pendulum_inner(5e4, 10.0),
            outer.then(some_outer),
            limiter.then(some_limiter),
        )
        .unwrap();
        let ctrl = Controller::new(data).unwrap();
        let modes: Vec<bool> = if outer {
            vec![true, false]
        } else {
            vec![false]
        };
        for closed in modes {
            let mut c = ctrl.clone();
            c.set_outer_loop(closed);
            let cont = c.continuous_model().clone();
            let nn = cont.nrows();
            let q = cont.ncols() - nn;
            // the CRM gain makes the model stiff: an eigenvalue near -5e4
            let eig = cont
                .view((0, 0), (nn, nn))
                .into_owned()
                .complex_eigenvalues();
            let most_neg = eig.iter().map(|e| e.re).fold(0.0, f64::min);
            assert!(most_neg < -4e4, "min Re eig {most_neg}");
            let z0 = DVector::from_fn(nn, |i, _| 0.3 * (i as f64 + 1.0).sin());
            let w = DVector::from_fn(q, |i, _| 0.7 * (2.0 * i as f64 + 0.5).cos());
            let (phi, g) = c.discrete_model();
            let z1 = phi * &z0 + g * &w;
            let (z_rk, iz_rk) = rk4_hold(&cont, &z0, &w, dt, 20_000);
            let md = c.mode();
            let iz = &md.wz * &z0 + &md.ww * &w;
            let e1 = rel(&z1, &z_rk);
            let e2 = rel(&iz, &iz_rk);
            // The fused error integral is E_Y [int z; w dt] of the fine integration.
            let nz = iz_rk.len();
            let mut izeta = DVector::<f64>::zeros(nz + q);
            izeta.rows_mut(0, nz).copy_from(&iz_rk);
            izeta.rows_mut(nz, q).copy_from(&(&w * dt));
            let (eyz, eyw) = c.error_integral_maps();
            let e3 = rel(&(eyz * &z0 + eyw * &w), &(c.error_map() * izeta));
            assert!(e3 < 1e-9, "int e_y rel err {e3}");
            eprintln!("outer={outer} limiter={limiter} closed={closed}: N={nn} q={q} min eig {most_neg:.4e}, rel err z {e1:.2e}, int z {e2:.2e}");
            assert!(e1 < 1e-9, "z rel err {e1}");
            assert!(e2 < 1e-9, "int z rel err {e2}");
        }
    }
}

/// Plant x_p' = A_p x_p + B_p (Lambda u + Psi_p^T x_p), RK4 with `sub` substeps, u held.
struct Run {
    rms_vs_cmd_late: f64,
    rms_vs_model_late: f64,
    final_err: f64,
    max_abs_x: f64,
}

/// The pendulum's inner loop `x = [theta_dot, x_dot]` with `Lambda`, `Psi_p` under `u` held for
/// `n` RK4 steps of `h`.
fn pendulum_hold(x: &mut [f64; 2], u: f64, lambda: f64, psi: [f64; 2], h: f64, n: usize) {
    let f = |x: [f64; 2]| {
        let v = lambda * u + psi[0] * x[0] + psi[1] * x[1];
        [-2.0 * x[0] - x[1] + v, -x[0] - x[1] + v]
    };
    let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
    for _ in 0..n {
        let k1 = f(*x);
        let k2 = f(add(*x, k1, h / 2.0));
        let k3 = f(add(*x, k2, h / 2.0));
        let k4 = f(add(*x, k3, h));
        for i in 0..2 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

fn simulate(
    ctrl: &mut Controller,
    lambda: f64,
    psi: [f64; 2],
    t_end: f64,
    cmd: impl Fn(f64) -> f64,
    late_from: f64,
) -> Run {
    let dt = ctrl.data().dt();
    let sub = 10;
    let h = dt / sub as f64;
    let mut x = [0.0f64; 2];
    let steps = (t_end / dt).round() as usize;
    let (mut s_cmd, mut s_mod, mut cnt) = (0.0, 0.0, 0usize);
    let mut max_abs_x = 0.0f64;
    let mut last_err = 0.0;
    for k in 0..steps {
        let t = k as f64 * dt;
        let c = cmd(t);
        let x_m = ctrl.x_m();
        let out = ctrl.step(&[x[1]], &[x[1]], &[], &[c]).unwrap();
        let u = out.u[0];
        if t >= late_from {
            s_cmd += (x[1] - c).powi(2);
            s_mod += (x[1] - x_m[1]).powi(2);
            cnt += 1;
        }
        last_err = x[1] - c;
        pendulum_hold(&mut x, u, lambda, psi, h, sub);
        max_abs_x = max_abs_x.max(x[0].abs()).max(x[1].abs());
    }
    Run {
        rms_vs_cmd_late: (s_cmd / cnt as f64).sqrt(),
        rms_vs_model_late: (s_mod / cnt as f64).sqrt(),
        final_err: last_err,
        max_abs_x,
    }
}

fn square(t: f64) -> f64 {
    if t < 1.0 {
        0.0
    } else if ((t - 1.0) / 10.0).floor() as i64 % 2 == 0 {
        1.0
    } else {
        -1.0
    }
}

fn pendulum_ctrl(gamma: f64) -> Controller {
    let data = ControllerData::new(1e-3, pendulum_inner(1.0, gamma), None, None).unwrap();
    Controller::new(data).unwrap()
}

#[test]
fn pendulum_inner_loop_closed_loop() {
    // nominal, baseline: step command tracked
    let mut c = pendulum_ctrl(10.0);
    c.set_adaptation(false);
    let nom = simulate(
        &mut c,
        1.0,
        [0.0, 0.0],
        15.0,
        |t| if t >= 1.0 { 1.0 } else { 0.0 },
        10.0,
    );
    eprintln!(
        "nominal step: final err {:.2e}, rms(z-cmd) 10-15 s {:.2e}",
        nom.final_err, nom.rms_vs_cmd_late
    );
    assert!(nom.final_err.abs() < 1e-3);
    assert!(nom.rms_vs_cmd_late < 1e-2);

    // square-wave command, matched uncertainty Lambda = 0.65, Psi_p = [0; 1]
    let t_end = 80.0;
    let late = 40.0;
    let mut c = pendulum_ctrl(10.0);
    c.set_adaptation(false);
    let nom_sq = simulate(&mut c, 1.0, [0.0, 0.0], t_end, square, late);
    let mut c = pendulum_ctrl(10.0);
    c.set_adaptation(false);
    let base = simulate(&mut c, 0.65, [0.0, 1.0], t_end, square, late);
    let mut c = pendulum_ctrl(100.0);
    let adapt = simulate(&mut c, 0.65, [0.0, 1.0], t_end, square, late);
    eprintln!(
        "square, rms over {late}-{t_end} s: nominal z-cmd {:.4} z-zm {:.4}; uncertain baseline z-cmd {:.4} z-zm {:.4} (max|x| {:.3}); uncertain adaptive z-cmd {:.4} z-zm {:.4} (max|x| {:.3}); Theta {:?}",
        nom_sq.rms_vs_cmd_late,
        nom_sq.rms_vs_model_late,
        base.rms_vs_cmd_late,
        base.rms_vs_model_late,
        base.max_abs_x,
        adapt.rms_vs_cmd_late,
        adapt.rms_vs_model_late,
        adapt.max_abs_x,
        c.theta().as_slice()
    );
    // measured (Gamma = 100 I): z-zm 0.039 adaptive vs 0.89 baseline; z-cmd 0.322 vs 0.454,
    // nominal 0.316 (the square wave's own transients dominate z-cmd)
    assert!(adapt.rms_vs_model_late < 0.1 * base.rms_vs_model_late);
    assert!(adapt.rms_vs_cmd_late < 0.8 * base.rms_vs_cmd_late);
    assert!(adapt.rms_vs_cmd_late < 1.05 * nom_sq.rms_vs_cmd_late);
}

#[test]
fn non_finite_input_is_rejected_and_state_untouched() {
    let mut c = pendulum_ctrl(10.0);
    for k in 0..500 {
        let y = 0.3 * (k as f64 * 1e-2).sin();
        c.step(&[y], &[y], &[], &[1.0]).unwrap();
    }
    let z = c.state().clone();
    let th = c.theta().clone();
    assert!(z.norm() > 0.0 && th.norm() > 0.0);
    for (yp, zp, cmd) in [
        (f64::NAN, 0.0, 1.0),
        (0.0, f64::INFINITY, 1.0),
        (0.0, 0.0, f64::NEG_INFINITY),
    ] {
        let e = c.step(&[yp], &[zp], &[], &[cmd]).unwrap_err();
        assert!(matches!(e, StepError::NonFinite { .. }), "{e}");
        assert_eq!(c.state(), &z);
        assert_eq!(c.theta(), &th);
    }
    let e = c.step(&[0.0, 1.0], &[0.0], &[], &[1.0]).unwrap_err();
    assert_eq!(
        e,
        StepError::Length {
            name: "y_p",
            got: 2,
            want: 1
        }
    );
    let e = c.step(&[0.0], &[0.0], &[1.0], &[1.0]).unwrap_err();
    assert!(matches!(e, StepError::Length { name: "y_g", .. }));
    assert_eq!(c.state(), &z);
    // a huge but finite input that would overflow the state is rejected too (issue 14: now
    // before it reaches the state, by the input range check)
    let e = c.step(&[1e308], &[1e308], &[], &[1.0]).unwrap_err();
    assert_eq!(
        e,
        StepError::OutOfRange {
            name: "y_p",
            index: 0
        }
    );
    assert_eq!(c.state(), &z);
    assert_eq!(c.theta(), &th);
}

/// Issue 14, item 7: `f64::MAX` in `y_p` or `y_g` (finite) was accepted, left a state beyond
/// range, and every later step failed with `StateNonFinite` until `reset()`. Now the outlier is
/// refused, the state is not touched, and the very next ordinary step succeeds and equals the
/// step of a controller that never saw the outlier.
#[test]
fn one_outlier_does_not_latch_the_controller() {
    let mut c = pendulum_ctrl(10.0);
    for k in 0..200 {
        let y = 0.3 * (k as f64 * 1e-2).sin();
        c.step(&[y], &[y], &[], &[1.0]).unwrap();
    }
    let mut twin = c.clone();
    for (yp, zp) in [(f64::MAX, 0.0), (0.0, -f64::MAX), (2e150, 0.0)] {
        assert!(c.step(&[yp], &[zp], &[], &[1.0]).is_err());
        assert_eq!(c.state(), twin.state());
        assert_eq!(c.theta(), twin.theta());
    }
    for k in 0..50 {
        let y = 0.3 * (k as f64 * 1e-2).cos();
        assert_eq!(
            c.step(&[y], &[y], &[], &[1.0]).unwrap(),
            twin.step(&[y], &[y], &[], &[1.0]).unwrap()
        );
    }
}

#[test]
fn shape_and_value_validation() {
    let ok = || pendulum_inner(1.0, 1.0);
    let mut i = ok();
    i.k_x = DMatrix::zeros(1, 3);
    assert_eq!(
        ControllerData::new(1e-3, i, None, None).unwrap_err(),
        DataError::Shape {
            name: "K_x",
            got_rows: 1,
            got_cols: 3,
            want_rows: 3,
            want_cols: 1
        }
    );
    let mut i = ok();
    i.l[(2, 1)] = f64::NAN;
    assert_eq!(
        ControllerData::new(1e-3, i, None, None).unwrap_err(),
        DataError::NonFinite {
            name: "L",
            row: 2,
            col: 1
        }
    );
    for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            ControllerData::new(dt, ok(), None, None),
            Err(DataError::SamplePeriod(_))
        ));
    }
    let mut i = ok();
    i.sign_lambda[0] = 0.5;
    assert!(matches!(
        ControllerData::new(1e-3, i, None, None),
        Err(DataError::Sign { index: 0, .. })
    ));
    let mut i = ok();
    i.sign_lambda = DVector::from_vec(vec![1.0, 1.0]);
    assert!(matches!(
        ControllerData::new(1e-3, i, None, None),
        Err(DataError::Shape {
            name: "sign_lambda",
            ..
        })
    ));
    let mut i = ok();
    i.c = m(2, 3, &[0.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
    assert!(matches!(
        ControllerData::new(1e-3, i, None, None),
        Err(DataError::Structure(_))
    ));
    let mut i = ok();
    i.b_cmd = m(3, 1, &[1.0, 0.0, 0.0]);
    assert!(matches!(
        ControllerData::new(1e-3, i, None, None),
        Err(DataError::Structure(_))
    ));
    let mut o = some_outer();
    o.k_bar = DMatrix::zeros(5, 1);
    assert!(matches!(
        ControllerData::new(1e-3, ok(), Some(o), None),
        Err(DataError::Shape { name: "Kbar", .. })
    ));
    let mut o = some_outer();
    o.l_y = DMatrix::zeros(2, 1);
    assert!(matches!(
        ControllerData::new(1e-3, ok(), Some(o), None),
        Err(DataError::Shape { name: "L_y", .. })
    ));
    assert!(matches!(
        ControllerData::new(1e-3, ok(), None, Some(some_limiter())),
        Err(DataError::Structure(_))
    ));
    let mut lim = some_limiter();
    lim.limits[1].inside = 3.0;
    assert!(matches!(
        ControllerData::new(1e-3, ok(), Some(some_outer()), Some(lim)),
        Err(DataError::Limit { which: 1, .. })
    ));
    let mut lim = some_limiter();
    lim.limits[0].index = 6;
    assert!(matches!(
        ControllerData::new(1e-3, ok(), Some(some_outer()), Some(lim)),
        Err(DataError::Limit { which: 0, .. })
    ));
    let mut lim = some_limiter();
    lim.k_lim = DMatrix::zeros(1, 5);
    assert!(matches!(
        ControllerData::new(1e-3, ok(), Some(some_outer()), Some(lim)),
        Err(DataError::Shape { name: "K_lim", .. })
    ));
    assert!(ControllerData::new(1e-3, ok(), Some(some_outer()), Some(some_limiter())).is_ok());
}

/// The pendulum's inner loop with `some_outer` and `some_limiter`.
fn outer_limited_ctrl() -> Controller {
    let data = ControllerData::new(
        1e-3,
        pendulum_inner(1.0, 1.0),
        Some(some_outer()),
        Some(some_limiter()),
    );
    Controller::new(data.unwrap()).unwrap()
}

#[test]
fn limiter_ramp_and_gamma() {
    let lm = Limit {
        index: 0,
        inside: 1.0,
        outside: 3.0,
    };
    assert_eq!(lm.ramp(0.5), 0.0);
    assert_eq!(lm.ramp(-1.0), 0.0);
    assert!((lm.ramp(2.0) - 0.5).abs() < 1e-15);
    assert!((lm.ramp(-2.5) - 0.75).abs() < 1e-15);
    assert_eq!(lm.ramp(10.0), 1.0);
    let c = outer_limited_ctrl();
    let mut xbar = vec![0.0; 6];
    assert_eq!(c.gamma_of(&xbar), 0.0);
    xbar[0] = -0.3; // 0.5 from limit 0
    xbar[3] = 1.25; // 0.25 from limit 1
    assert!((c.gamma_of(&xbar) - 0.5).abs() < 1e-15);
    xbar[3] = 5.0;
    assert_eq!(c.gamma_of(&xbar), 1.0);
}

#[test]
fn outer_loop_switch_and_limiter_signals() {
    let mut c = outer_limited_ctrl();
    assert!(c.outer_loop_closed());
    assert_eq!(c.command_len(), 1);
    // drive x_m[0] beyond the limiter's outside bound via the state, then check the signals
    c.z[0] = 0.5;
    let xbar: Vec<f64> = c.z.as_slice()[..6].to_vec();
    let out = c.step(&[0.0], &[0.0], &[0.0], &[2.0]).unwrap();
    assert_eq!(out.gamma, 1.0);
    let klim_x: f64 = (0..6)
        .map(|j| c.data().limiter().unwrap().k_lim[(0, j)] * xbar[j])
        .sum();
    // gamma = 1: z_g,cmd = K_lim xbar (command fully scaled away), r = Kbar^T xbar + k_r K_lim xbar
    assert!((out.z_g_cmd[0] - klim_x).abs() < 1e-15);
    let kbar_x: f64 = (0..6)
        .map(|j| c.data().outer().unwrap().k_bar[(j, 0)] * xbar[j])
        .sum();
    assert!((out.r[0] - (kbar_x + 2.0 * klim_x)).abs() < 1e-14);
    // limiter off: z_g,cmd = command
    c.reset();
    c.set_limiter(false);
    let out = c.step(&[0.0], &[0.0], &[0.0], &[2.0]).unwrap();
    assert_eq!(out.gamma, 0.0);
    assert_eq!(out.z_g_cmd[0], 2.0);
    // outer loop open: r = z_p,cmd = command, x_fm frozen
    c.set_outer_loop(false);
    let xfm = c.x_fm();
    let out = c.step(&[0.1], &[0.1], &[0.3], &[0.7]).unwrap();
    assert_eq!(out.r[0], 0.7);
    assert_eq!(out.z_p_cmd[0], 0.7);
    assert_eq!(out.z_g_cmd.len(), 0);
    assert_eq!(c.x_fm(), xfm);
    assert!(matches!(
        c.step(&[0.1], &[0.1], &[], &[0.7]),
        Err(StepError::Length { name: "y_g", .. })
    ));
}

#[test]
fn open_outer_loop_flies_the_inner_law_alone() {
    // With the outer loop open the controller is the Sec. 2 law: the same u, x_m and x_e as a
    // controller built without outer-loop data, whatever x_gm holds (B_d != 0 here: with the
    // outer reference model left in, B_d x_gm would drive x_m), and x_gm, x_fm frozen. Bit for
    // bit (measured): the frozen rows and columns are zero blocks, which the exponential of the
    // larger system keeps apart exactly.
    let full = ControllerData::new(1e-3, pendulum_inner(1.0, 10.0), Some(some_outer()), None);
    let mut c = Controller::new(full.unwrap()).unwrap();
    let mut inner = pendulum_ctrl(10.0);
    c.set_outer_loop(false);
    let (xgm, xfm) = (c.lay.xgm, c.lay.xfm);
    c.z[xgm] = 0.4;
    c.z[xgm + 1] = -0.2;
    c.z[xfm] = 0.1;
    let frozen = (c.x_gm(), c.x_fm());
    for k in 0..2000 {
        let y = 0.3 * (k as f64 * 1e-2).sin();
        let cmd = if k < 1000 { 1.0 } else { -0.5 };
        let a = c.step(&[y], &[y], &[0.1], &[cmd]).unwrap();
        let b = inner.step(&[y], &[y], &[], &[cmd]).unwrap();
        assert_eq!(a.u, b.u, "sample {k}");
    }
    assert_eq!(c.x_m(), inner.x_m());
    assert_eq!(c.x_e(), inner.x_e());
    assert_eq!(c.theta(), inner.theta());
    assert_eq!((c.x_gm(), c.x_fm()), frozen);
    // Closed again, the outer states resume from where they were frozen (not bumpless: the
    // plant's x_g has moved meanwhile, which e_gy then feeds in).
    c.set_outer_loop(true);
    assert_eq!((c.x_gm(), c.x_fm()), frozen);
    c.step(&[0.0], &[0.0], &[0.1], &[0.0]).unwrap();
    assert_ne!(c.x_gm(), frozen.0);
}

#[test]
fn adaptation_off_freezes_theta_and_x_e_integrates_exactly() {
    let mut c = pendulum_ctrl(10.0);
    c.set_adaptation(false);
    for _ in 0..100 {
        c.step(&[0.2], &[0.2], &[], &[1.0]).unwrap();
    }
    assert_eq!(c.theta().norm(), 0.0);
    // inner-only: x_e' = command - z_p exactly, held inputs: x_e = 100 dt (1 - 0.2)
    assert!((c.x_e()[0] - 100.0 * 1e-3 * 0.8).abs() < 1e-12);
}

#[test]
fn step_sequence_matches_continuous_model_with_held_inputs() {
    // 50 steps with constant inputs = the continuous model over 50 dt (RK4, fine steps):
    // checks that step() assembles w as documented and propagates with the exact ZOH.
    let dt = 1e-3;
    for outer in [false, true] {
        let data = ControllerData::new(dt, pendulum_inner(5e4, 1.0), outer.then(some_outer), None)
            .unwrap();
        let mut c = Controller::new(data).unwrap();
        c.set_adaptation(false);
        let y_g: Vec<f64> = if outer { vec![0.3] } else { vec![] };
        for _ in 0..50 {
            c.step(&[0.2], &[0.1], &y_g, &[1.0]).unwrap();
        }
        // w = [y_p; z_p; y_g; c_g; c_r]
        let w = if outer {
            DVector::from_vec(vec![0.2, 0.1, 0.3, 1.0, 0.0])
        } else {
            DVector::from_vec(vec![0.2, 0.1, 1.0])
        };
        let cont = c.continuous_model().clone();
        let z0 = DVector::zeros(cont.nrows());
        let (z_rk, _) = rk4_hold(&cont, &z0, &w, 50.0 * dt, 200_000);
        let e = rel(c.state(), &z_rk);
        eprintln!("outer={outer}: 50 steps vs RK4 rel err {e:.2e}");
        assert!(e < 1e-9, "{e}");
    }
}

// ------------------------------------------------------------------ the robust law (issue 16)

fn robust_pendulum(gamma: f64, robust: Robust) -> Controller {
    let data = ControllerData::new(1e-3, pendulum_inner(1.0, gamma), None, None)
        .unwrap()
        .with_robust(robust)
        .unwrap();
    Controller::new(data).unwrap()
}

fn limits(min: f64, max: f64, rate: f64) -> Vec<InputLimit> {
    vec![InputLimit { min, max, rate }]
}

/// What one saturating run shows.
struct SatRun {
    /// rms of the plant's regulated output against the reference model's.
    rms_model: f64,
    /// rms of the plant's regulated output against the command.
    rms_cmd: f64,
    theta_peak: f64,
    /// Largest |x_e|, the controller's integrator.
    x_e_peak: f64,
    /// Samples at which the limiter changed the law's command.
    limited: usize,
    /// When the controller refused to go on (its state would overflow), if it did.
    diverged_at: Option<f64>,
}

/// The pendulum inner loop (`simulate`'s plant) with `Lambda`, `Psi`, fed the controller's
/// (limited) output; checks on every sample that the output respects `lims`.
fn fly_limited(ctrl: &mut Controller, lambda: f64, psi: [f64; 2], t_end: f64, amp: f64) -> SatRun {
    let dt = ctrl.data().dt();
    let lims = ctrl.data().robust().limits.clone();
    let h = dt / 10.0;
    let mut x = [0.0f64; 2];
    let (mut sm, mut sc, mut theta_peak, mut limited) = (0.0, 0.0, 0.0f64, 0);
    let mut x_e_peak = 0.0f64;
    let mut diverged_at = None;
    let mut u_prev = 0.0;
    let steps = (t_end / dt).round() as usize;
    for k in 0..steps {
        let c = amp * square(k as f64 * dt);
        let x_m = ctrl.x_m();
        let Ok(out) = ctrl.step(&[x[1]], &[x[1]], &[], &[c]) else {
            diverged_at = Some(k as f64 * dt);
            break;
        };
        let u = out.u[0];
        if let Some(lm) = lims.first() {
            assert!(
                u >= lm.min && u <= lm.max,
                "u = {u} outside [{}, {}]",
                lm.min,
                lm.max
            );
            let step = (u - u_prev).abs();
            assert!(
                step <= lm.rate * dt * (1.0 + 1e-12) + 1e-15,
                "|du| = {step} > {}",
                lm.rate * dt
            );
        }
        if u != out.u_cmd[0] {
            limited += 1;
        }
        u_prev = u;
        sm += (x[1] - x_m[1]).powi(2);
        sc += (x[1] - c).powi(2);
        theta_peak = theta_peak.max(ctrl.theta().norm());
        x_e_peak = x_e_peak.max(ctrl.x_e()[0].abs());
        pendulum_hold(&mut x, u, lambda, psi, h, 10);
    }
    let n = steps as f64;
    SatRun {
        rms_model: (sm / n).sqrt(),
        rms_cmd: (sc / n).sqrt(),
        theta_peak,
        x_e_peak,
        limited,
        diverged_at,
    }
}

#[test]
fn output_limiter_holds_position_and_rate_and_reports_the_command() {
    // A 1 m/s square wave asks the cart for about 2.5 N at each edge (K_x for poles -2, -3,
    // -4); the limiter allows [-0.6, 0.9] N and 3 N/s. `fly_limited` asserts both on every
    // sample.
    let mut c = robust_pendulum(
        10.0,
        Robust {
            limits: limits(-0.6, 0.9, 3.0),
            saturation: Saturation::Ignore,
            projection: None,
            anti_windup: None,
        },
    );
    c.set_adaptation(false);
    let run = fly_limited(&mut c, 1.0, [0.0, 0.0], 30.0, 1.0);
    assert!(
        run.limited > 1000,
        "the limiter acted on {} samples",
        run.limited
    );
    // Without limits the output is the law's command itself, bit for bit.
    let mut free = robust_pendulum(10.0, Robust::none());
    let out = free.step(&[0.1], &[0.1], &[], &[1.0]).unwrap();
    assert_eq!(out.u, out.u_cmd);
}

#[test]
fn hedging_keeps_saturation_out_of_the_error_model_and_theta() {
    // Nominal plant (Lambda = 1, Psi = 0): with the achieved input in the reference model
    // (hedging) the error dynamics are unforced, so the plant follows the reference model and
    // Theta stays where it starts; without it the reference model runs ahead of a saturated
    // plant and the adaptation winds up on that error.
    let robust = |saturation| Robust {
        limits: limits(-0.8, 0.8, 50.0),
        saturation,
        projection: None,
        anti_windup: None,
    };
    let mut none = robust_pendulum(100.0, robust(Saturation::Ignore));
    let mut hedge = robust_pendulum(100.0, robust(Saturation::Hedge));
    let a = fly_limited(&mut none, 1.0, [0.0, 0.0], 40.0, 1.0);
    let b = fly_limited(&mut hedge, 1.0, [0.0, 0.0], 40.0, 1.0);
    eprintln!(
        "saturating square, nominal plant: none rms(z - z_m) {:.3e} |Theta| {:.3e} limited {}; \
         hedge rms(z - z_m) {:.3e} |Theta| {:.3e} limited {}",
        a.rms_model, a.theta_peak, a.limited, b.rms_model, b.theta_peak, b.limited
    );
    assert!(a.limited > 1000 && b.limited > 1000);
    assert!(a.diverged_at.is_none() && b.diverged_at.is_none());
    assert!(
        b.rms_model < 1e-3 * a.rms_model,
        "{} vs {}",
        b.rms_model,
        a.rms_model
    );
    assert!(
        b.theta_peak < 1e-3 * a.theta_peak,
        "{} vs {}",
        b.theta_peak,
        a.theta_peak
    );
}

/// The anti-windup of `with_robust` for the pendulum's one integrator: `pinv(K_e^T) / T`, as the
/// synthesis builds it (`hac_synth::robust::anti_windup`).
fn anti_windup(c: &Controller, time: f64) -> AntiWindup {
    let k_e = c.data().inner().k_x[(2, 0)];
    AntiWindup {
        inner: DMatrix::from_element(1, 1, 1.0 / (k_e * time)),
        outer: DMatrix::zeros(0, 1),
    }
}

#[test]
fn anti_windup_keeps_the_integrator_from_winding_up_and_the_error_model_clean() {
    // The 1 m/s square wave through a +-0.3 N actuator: the cart cannot follow, and with hedging
    // alone the integrator x_e integrates the whole shortfall of every half period. With the
    // back-calculation it stays within the size the limited input can support, the tracking
    // error against the command is smaller (measured: |x_e| 7.6 -> 0.52, rms 1.008 -> 0.814), and
    // the error model (z - z_m) is not driven: the same term on x_e and x_em leaves e_y alone.
    let lim = || limits(-0.3, 0.3, 50.0);
    let hedged = |aw: Option<AntiWindup>| Robust {
        limits: lim(),
        saturation: Saturation::Hedge,
        projection: None,
        anti_windup: aw,
    };
    let mut plain = robust_pendulum(100.0, hedged(None));
    let probe = robust_pendulum(100.0, hedged(None));
    let mut aw = robust_pendulum(100.0, hedged(Some(anti_windup(&probe, 0.5))));
    let a = fly_limited(&mut plain, 1.0, [0.0, 0.0], 40.0, 1.0);
    let b = fly_limited(&mut aw, 1.0, [0.0, 0.0], 40.0, 1.0);
    eprintln!(
        "saturating square: hedge |x_e| {:.3} rms(z - cmd) {:.4} rms(z - z_m) {:.3e} limited {}; \
         hedge + anti-windup |x_e| {:.3} rms(z - cmd) {:.4} rms(z - z_m) {:.3e} limited {}",
        a.x_e_peak,
        a.rms_cmd,
        a.rms_model,
        a.limited,
        b.x_e_peak,
        b.rms_cmd,
        b.rms_model,
        b.limited
    );
    assert!(a.limited > 5000 && b.limited > 1000);
    assert!(a.diverged_at.is_none() && b.diverged_at.is_none());
    assert!(
        b.x_e_peak < 0.5 * a.x_e_peak,
        "{} vs {}",
        b.x_e_peak,
        a.x_e_peak
    );
    assert!(b.rms_cmd < a.rms_cmd, "{} vs {}", b.rms_cmd, a.rms_cmd);
    // The error model stays at the test plant's own sampling mismatch (6e-4 with either law,
    // against a tracking error of 0.8): nothing of the back-calculation reaches e_y.
    assert!(
        a.rms_model < 1e-3 && b.rms_model < 1e-3,
        "{} vs {}",
        b.rms_model,
        a.rms_model
    );
    // Within the limits the law is untouched: the withheld command is zero, and so is the term.
    let wide = |aw: Option<AntiWindup>| Robust {
        limits: limits(-100.0, 100.0, 1e4),
        ..hedged(aw)
    };
    let mut free = robust_pendulum(100.0, wide(Some(anti_windup(&probe, 0.5))));
    let mut none = robust_pendulum(100.0, wide(None));
    for k in 0..2000 {
        let y = 1e-4 * k as f64;
        let p = free.step(&[y], &[y], &[], &[0.01]).unwrap();
        let q = none.step(&[y], &[y], &[], &[0.01]).unwrap();
        assert_eq!(p, q);
    }
}

#[test]
fn projection_keeps_every_column_of_theta_within_its_radius() {
    // Gamma = 1e4 on the uncertain pendulum (Lambda = 0.65, Psi_p = [0; 1]) winds Theta up
    // until the controller's state overflows without projection; with radius 3 it never leaves
    // the ball and the run completes.
    let radius = 3.0;
    let free = |c: &mut Controller| fly_limited(c, 0.65, [0.0, 1.0], 30.0, 1.0);
    let mut off = robust_pendulum(1e4, Robust::none());
    let unprojected = free(&mut off);
    let mut on = robust_pendulum(
        1e4,
        Robust {
            limits: Vec::new(),
            saturation: Saturation::Ignore,
            projection: Some(Projection {
                radius: DVector::from_vec(vec![radius]),
                tolerance: 0.1,
            }),
            anti_windup: None,
        },
    );
    let projected = free(&mut on);
    eprintln!(
        "|Theta| peak: unprojected {:.4e} (stopped at {:?} s), projected {:.6e} (radius \
         {radius}); rms(z - cmd) projected {:.4}",
        unprojected.theta_peak, unprojected.diverged_at, projected.theta_peak, projected.rms_cmd
    );
    assert!(unprojected.theta_peak > 1.5 * radius);
    assert!(projected.diverged_at.is_none());
    assert!(projected.theta_peak <= radius * (1.0 + 1e-12));
    assert!(
        projected.theta_peak > radius / 1.1f64.sqrt(),
        "the projection never acted"
    );
}

#[test]
fn freeze_holds_the_column_of_a_limited_input() {
    let mut c = robust_pendulum(
        100.0,
        Robust {
            limits: limits(-2.0, 2.0, 50.0),
            saturation: Saturation::Freeze,
            projection: None,
            anti_windup: None,
        },
    );
    let mut x = 0.0f64;
    let (mut held, mut moved) = (0, 0);
    for k in 0..20_000 {
        let before = c.theta().clone();
        let cmd = square(k as f64 * 1e-3);
        let out = c.step(&[x], &[x], &[], &[cmd]).unwrap();
        if out.u[0] != out.u_cmd[0] {
            assert_eq!(
                c.theta(),
                &before,
                "Theta moved while the input was limited"
            );
            held += 1;
        } else if c.theta() != &before {
            moved += 1;
        }
        // A crude first-order plant: enough to make the error and the limiter act.
        x += 1e-3 * (-x + 0.7 * out.u[0]);
    }
    assert!(held > 100 && moved > 100, "held {held}, moved {moved}");
}

#[test]
fn robust_data_is_validated() {
    let data = || ControllerData::new(1e-3, pendulum_inner(1.0, 10.0), None, None).unwrap();
    let err = |r: Robust| data().with_robust(r).unwrap_err().to_string();
    let base = Robust::none();
    let e = err(Robust {
        limits: limits(0.1, 1.0, 1.0),
        ..base.clone()
    });
    assert!(e.contains("do not contain the trim"), "{e}");
    let e = err(Robust {
        limits: limits(-1.0, 1.0, 0.0),
        ..base.clone()
    });
    assert!(e.contains("rate limit 0 must be positive"), "{e}");
    let e = err(Robust {
        saturation: Saturation::Hedge,
        ..base.clone()
    });
    assert!(e.contains("needs input limits"), "{e}");
    let e = err(Robust {
        anti_windup: Some(AntiWindup {
            inner: DMatrix::zeros(1, 1),
            outer: DMatrix::zeros(0, 1),
        }),
        ..base.clone()
    });
    assert!(
        e.contains("anti-windup acts on the withheld command"),
        "{e}"
    );
    let e = err(Robust {
        limits: limits(-1.0, 1.0, 1.0),
        anti_windup: Some(AntiWindup {
            inner: DMatrix::zeros(2, 1),
            outer: DMatrix::zeros(0, 1),
        }),
        ..base.clone()
    });
    assert!(e.contains("want (1, 1) and (0, 1)"), "{e}");
    let e = err(Robust {
        projection: Some(Projection {
            radius: DVector::from_vec(vec![-1.0]),
            tolerance: 0.1,
        }),
        ..base.clone()
    });
    assert!(e.contains("finite and positive"), "{e}");
    let e = err(Robust {
        projection: Some(Projection {
            radius: DVector::from_vec(vec![1.0, 1.0]),
            tolerance: 0.1,
        }),
        ..base.clone()
    });
    assert!(e.contains("2 projection radii for 1 inputs"), "{e}");
    let mut inner = pendulum_inner(1.0, 10.0);
    inner.gamma[(0, 0)] = -1.0;
    let e = ControllerData::new(1e-3, inner, None, None)
        .unwrap()
        .with_robust(Robust {
            projection: Some(Projection {
                radius: DVector::from_vec(vec![1.0]),
                tolerance: 0.1,
            }),
            ..base
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("positive definite Gamma"), "{e}");
}
