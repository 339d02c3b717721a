use super::*;
use crate::outer::fixture::{self, m, Example};
use crate::outer::{design_outer, OuterDesign};

fn limits_of(ex: &Example, d: &OuterDesign, which: Option<&str>) -> (Vec<Limit>, Mat, Mat) {
    let sub = ex.sub.as_ref().unwrap();
    let lim = match which {
        Some(name) => sub.limiter(name).unwrap(),
        None => &sub.limiters[0],
    };
    let nb = d.dims.n_bar();
    let limits = lim
        .limits
        .iter()
        .map(|l| {
            let idx = match l.index {
                hac_dsl::spec::StateRef::Inner(i) => i,
                hac_dsl::spec::StateRef::Outer(i) => d.dims.n + i,
            };
            Limit::state(l.state.clone(), idx, nb, l.inside, l.outside).unwrap()
        })
        .collect();
    (limits, lim.k_r.clone(), lim.r_lim.clone())
}

fn limiter_for(
    file: &str,
    sub: &str,
    which: Option<&str>,
) -> (Example, OuterDesign, LimiterDesign) {
    let ex = fixture::from_spec(file, sub);
    let d = design_outer(&ex.input()).unwrap();
    let (limits, k_r, r_lim) = limits_of(&ex, &d, which);
    let l = design_limiter_for(
        &d,
        &ex.inner.l,
        &ex.plant.c,
        &ex.inner.p_x,
        None,
        &k_r,
        &r_lim,
        &limits,
    )
    .unwrap_or_else(|e| panic!("{file}/{sub}: {e}"));
    eprintln!(
        "== {file}/{sub}{}: K_lim = {:?}\n   limited abscissa {:e}, ||h_m||_1 = {:e}, per limit {:?}, z'_max {:?} -> {:e}\n   accuracy {:?}",
        which.map(|w| format!(" ({w})")).unwrap_or_default(),
        l.k_lim.as_slice(),
        l.limited_abscissa,
        l.h_m_l1,
        l.limit_l1,
        l.zg_cmd_max_by_limit,
        l.zg_cmd_max,
        l.l1_accuracy
    );
    for c in &l.checks {
        eprintln!(
            "   [{}{}] {} = {:e} {} {:e}",
            if c.holds { "ok" } else { "FAIL" },
            if c.hard { "" } else { ", soft" },
            c.name,
            c.value,
            c.relation,
            c.bound
        );
    }
    (ex, d, l)
}

#[test]
fn modulation_function() {
    let a = Limit::state("a", 0, 3, 1.0, 2.0).unwrap();
    let b = Limit::output("b", vec![0.0, 1.0, 1.0], 0.5, 1.5).unwrap();
    assert_eq!(a.gamma(&[0.5, 0.0, 0.0]), 0.0);
    assert_eq!(a.gamma(&[-1.0, 0.0, 0.0]), 0.0);
    assert!((a.gamma(&[1.25, 0.0, 0.0]) - 0.25).abs() < 1e-15);
    assert!((a.gamma(&[-1.75, 0.0, 0.0]) - 0.75).abs() < 1e-15);
    assert_eq!(a.gamma(&[2.0, 0.0, 0.0]), 1.0);
    assert_eq!(a.gamma(&[1e300, 0.0, 0.0]), 1.0);
    let ls = [a.clone(), b];
    assert_eq!(modulation(&ls, &[0.0, 0.0, 0.0]), 0.0);
    // max of the two: a gives 0.5, b gives 0.25.
    assert!((modulation(&ls, &[1.5, 0.3, 0.45]) - 0.5).abs() < 1e-15);
    assert!((modulation(&ls, &[0.0, 0.5, 0.5]) - 0.5).abs() < 1e-15);
    // Non-finite or mis-sized: fully limited.
    assert_eq!(modulation(&ls, &[f64::NAN, 0.0, 0.0]), 1.0);
    assert_eq!(modulation(&ls, &[0.0, 0.0]), 1.0);
    assert_eq!(modulation(&[], &[1e9]), 0.0);
    // Continuity at the edges.
    let eps = 1e-12;
    assert!(a.gamma(&[1.0 + eps, 0.0, 0.0]) < 1e-11);
    assert!(a.gamma(&[2.0 - eps, 0.0, 0.0]) > 1.0 - 1e-11);
}

#[test]
fn invalid_limits_are_errors() {
    assert!(Limit::state("x", 3, 3, 1.0, 2.0).is_err());
    assert!(Limit::state("x", 0, 3, 2.0, 1.0).is_err());
    assert!(Limit::state("x", 0, 3, 1.0, 1.0).is_err());
    assert!(Limit::state("x", 0, 3, -1.0, 1.0).is_err());
    assert!(Limit::state("x", 0, 3, 0.0, f64::INFINITY).is_err());
    assert!(Limit::output("x", vec![0.0, 0.0], 1.0, 2.0).is_err());
    assert!(Limit::output("x", vec![f64::NAN, 1.0], 1.0, 2.0).is_err());
}

fn norms(a: Mat, b: Mat, rows: &[Mat]) -> L1Norms {
    let n = a.nrows();
    let p = sym(&numeric::lyapunov(&a, &Mat::identity(n, n)).unwrap().p);
    let (lo, hi) = numeric::symmetric_min_max(&p).unwrap();
    impulse_l1(&a, &b, rows, 1.0 / hi, hi / lo).unwrap()
}

#[test]
fn l1_norm_of_a_first_order_lag() {
    let r = norms(m(1, 1, &[-3.0]), m(1, 1, &[2.0]), &[m(1, 1, &[1.0])]);
    assert!((r.full - 2.0 / 3.0).abs() < 1e-9 * 2.0 / 3.0, "{}", r.full);
    assert!((r.per_row[0] - 2.0 / 3.0).abs() < 1e-9, "{}", r.per_row[0]);
    assert!(r.accuracy.converged);
    assert!(r.accuracy.tail <= 1e-7);
}

#[test]
fn l1_norm_of_a_damped_oscillation_matches_the_closed_form() {
    // e^{At} B = e^{-s t} [sin(w t); cos(w t)]: the full norm is int e^{-s t} = 1/s and the
    // first component's is w / (s^2 + w^2) coth(pi s / (2 w)) (sum over the half periods).
    for &(s, w) in &[(0.5, 3.0), (0.05, 2.0), (2.0, 0.5)] {
        let r = norms(
            m(2, 2, &[-s, w, -w, -s]),
            m(2, 1, &[0.0, 1.0]),
            &[m(1, 2, &[1.0, 0.0])],
        );
        let want = w / (s * s + w * w) / (std::f64::consts::PI * s / (2.0 * w)).tanh();
        let rel_full = (r.full - 1.0 / s).abs() * s;
        let rel = (r.per_row[0] - want).abs() / want;
        eprintln!(
            "s {s} w {w}: full {:e}, |sin| {rel:e} ({:?})",
            rel_full, r.accuracy
        );
        assert!(rel_full < 1e-7, "{rel_full:e}");
        assert!(rel < 1e-7, "{rel:e}");
        assert!(r.accuracy.converged);
        // The reported estimate bounds the actual error.
        assert!(rel <= r.accuracy.discretisation + r.accuracy.tail + 1e-12);
    }
}

#[test]
fn l1_norm_of_a_stiff_system() {
    // Rates 1e3 and 1e-2: the step grows by doubling once the fast mode has decayed.
    let r = norms(
        m(2, 2, &[-1000.0, 0.0, 0.0, -0.01]),
        m(2, 1, &[1.0, 1.0]),
        &[m(1, 2, &[1.0, 0.0]), m(1, 2, &[0.0, 1.0])],
    );
    assert!((r.per_row[0] - 1e-3).abs() < 1e-10, "{}", r.per_row[0]);
    assert!((r.per_row[1] - 100.0).abs() < 1e-5, "{}", r.per_row[1]);
    assert!(r.accuracy.panels < 20_000, "{:?}", r.accuracy);
    assert!(r.accuracy.max_step > 1e3 * r.accuracy.min_step);
}

/// Corollary 3, checked by simulation: a constant command at the bound keeps every limited
/// quantity inside its inner level, and the worst-case (bang-bang) command reaches the L1 bound.
fn check_corollary_3(d: &OuterDesign, l: &LimiterDesign) {
    let a = &d.forward.a_bar_m;
    let b = &d.forward.b_bar_m;
    let rho = numeric::eigenvalues(a)
        .unwrap()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let slow = -d.forward.spectral_abscissa;
    let dt = 0.02 / rho;
    let horizon = 30.0 / slow;
    let steps = ((horizon / dt) as usize).min(400_000);
    let (ad, bd) = numeric::zoh(a, b, dt).unwrap();
    for (i, lim) in l.limits.iter().enumerate() {
        let z = l.zg_cmd_max_by_limit[i];
        let c = Mat::from_row_slice(1, a.nrows(), &lim.c);
        let mut x = nalgebra::DVector::zeros(a.nrows());
        let u = nalgebra::DVector::from_element(b.ncols(), z);
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            x = &ad * &x + &bd * &u;
            worst = worst.max((&c * &x)[0].abs());
        }
        eprintln!(
            "   limit {}: step at z'_max = {z:e} peaks at {worst:e} (inside {:e})",
            lim.name, lim.inside
        );
        assert!(worst <= lim.inside * (1.0 + 1e-6));
        // Bang-bang input u(t) = sign(c h(T - t)) z for one input channel (n_eg = 1 here):
        // c x(T) = z ||c h||_1 up to the time discretisation and the truncation at T.
        if b.ncols() == 1 {
            let mut hs = Vec::with_capacity(steps);
            let mut h = b.clone();
            let phi = numeric::expm(&(a * dt)).unwrap();
            for _ in 0..steps {
                hs.push((&c * &h)[(0, 0)]);
                h = &phi * h;
            }
            let mut x = nalgebra::DVector::zeros(a.nrows());
            for k in 0..steps {
                let s = hs[steps - 1 - k].signum();
                x = &ad * &x + &bd * (nalgebra::DVector::from_element(1, s * z));
            }
            let reach = (&c * &x)[0].abs();
            eprintln!("   limit {}: bang-bang reaches {reach:e}", lim.name);
            assert!(reach <= lim.inside * (1.0 + 1e-3));
            // Tightness depends on the design: measured 0.92 of the bound for the GHV lateral
            // loop with the spec's current knobs (0.98 or more with A.3.2's printed weights).
            assert!(reach >= lim.inside * 0.9, "{reach:e} vs {:e}", lim.inside);
        }
    }
}

#[test]
fn pendulum_limiter_certifies_and_corollary_3_holds() {
    let (_ex, d, l) = limiter_for("pendulum.spec", "cart", None);
    assert!(l.checks.iter().all(|c| c.holds || !c.hard));
    assert!(l.limited_abscissa < 0.0);
    assert!(l.q_bar_auto);
    let (_, pmax) = numeric::symmetric_min_max(&l.p_bar).unwrap();
    assert!((pmax - 1.0).abs() < 1e-12);
    // K_lim = -R_lim G^T Pbar with G = Bbar_m + Bbar k_r.
    let g = &d.forward.b_bar_m + &d.forward.b_bar * &l.k_r;
    assert!((&l.k_lim + &l.r_lim * g.transpose() * &l.p_bar).norm() < 1e-14);
    assert!(l.l1_accuracy.converged && l.l1_accuracy.discretisation < 1e-6);
    assert!(l.zg_cmd_max > 0.0 && l.zg_cmd_max.is_finite());
    check_corollary_3(&d, &l);
    // Radius (3.107) shrinks as gamma grows (Remark 18).
    // Qbar_lim >= 0 has rank n_eg, so lambda_min does not decrease (equal here up to rounding).
    assert!(l.bound.lambda_min_q1 >= l.bound.lambda_min_q0 * (1.0 - 1e-12));
    let r0 = l.bound.radius(0.0, 1.0, 1.0);
    let r1 = l.bound.radius(1.0, 1.0, 1.0);
    assert!(r1 < r0, "{r1} vs {r0}");
}

#[test]
fn b747_limiter_certifies() {
    let (_ex, d, l) = limiter_for("b747.spec", "longitudinal", None);
    assert!(l.limited_abscissa < 0.0);
    check_corollary_3(&d, &l);
}

#[test]
fn ghv_lateral_limiters_certify() {
    for which in ["beta", "roll"] {
        let (_ex, d, l) = limiter_for("ghv.spec", "lateral", Some(which));
        assert!(l.limited_abscissa < 0.0);
        assert!(l.l1_accuracy.converged, "{:?}", l.l1_accuracy);
        check_corollary_3(&d, &l);
    }
}

#[test]
fn limited_commands() {
    let (_ex, d, l) = limiter_for("pendulum.spec", "cart", None);
    let nb = d.dims.n_bar();
    let zero = vec![0.0; nb];
    let (g, r, z) = l.commands(&zero, &[0.7]);
    assert_eq!(g, 0.0);
    assert_eq!(r, vec![0.0]);
    assert_eq!(z, vec![0.7]);
    // theta_dot beyond the outer level: gamma = 1, z_g,cmd = K_lim x, r_lim = -k_r K_lim x.
    let mut x = vec![0.1; nb];
    x[0] = 10.0;
    let (g, r, z) = l.commands(&x, &[0.7]);
    assert_eq!(g, 1.0);
    let kx = (&l.k_lim * nalgebra::DVector::from_column_slice(&x))[0];
    assert!((z[0] - kx).abs() < 1e-12);
    assert!((r[0] + l.k_r[(0, 0)] * kx).abs() < 1e-12);
    let (g, _, _) = l.commands(&[f64::NAN; 6], &[0.0]);
    assert_eq!(g, 1.0);
}

#[test]
fn limiter_input_errors() {
    let ex = fixture::from_spec("pendulum.spec", "cart");
    let d = design_outer(&ex.input()).unwrap();
    let nb = d.dims.n_bar();
    let lim = [Limit::state("theta_dot", 0, nb, 1.0, 1.4).unwrap()];
    let run = |q: Option<&Mat>, k_r: &Mat, r_lim: &Mat, limits: &[Limit]| {
        design_limiter_for(
            &d,
            &ex.inner.l,
            &ex.plant.c,
            &ex.inner.p_x,
            q,
            k_r,
            r_lim,
            limits,
        )
    };
    let one = m(1, 1, &[1.0]);
    assert!(matches!(
        run(None, &one, &m(1, 1, &[-1.0]), &lim),
        Err(LimiterError::RLimNotPsd { .. })
    ));
    assert!(matches!(
        run(Some(&-Mat::identity(nb, nb)), &one, &one, &lim),
        Err(LimiterError::QBarNotPd { .. })
    ));
    assert!(matches!(
        run(None, &m(1, 2, &[1.0, 1.0]), &one, &lim),
        Err(LimiterError::Input(InputFault::DimensionMismatch { .. }))
    ));
    let short = [Limit::state("x", 0, 3, 1.0, 2.0).unwrap()];
    assert!(matches!(
        run(None, &one, &one, &short),
        Err(LimiterError::InvalidLimit { .. })
    ));
    // A given Qbar is used as is.
    let q = Mat::identity(nb, nb) * 3.0;
    let l = run(Some(&q), &one, &one, &lim).unwrap();
    assert!(!l.q_bar_auto);
    assert!(numeric::lyapunov_residual(&d.forward.a_bar_m, &q, &l.p_bar) < 1e-12);
    // k_r = 0, R_lim = 0: still stable, K_lim = 0 (Degrees of Freedom, Sec. 3.6.2).
    let l0 = run(None, &m(1, 1, &[0.0]), &m(1, 1, &[0.0]), &lim).unwrap();
    assert_eq!(l0.k_lim.norm(), 0.0);
    // An unstable Abar_m is refused.
    let bad = LimiterInput {
        a_bar_m: &Mat::identity(2, 2),
        b_bar: &m(2, 1, &[1.0, 0.0]),
        b_bar_m: &m(2, 1, &[0.0, 1.0]),
        l_bar_y: &Mat::zeros(2, 1),
        l_bar_g: &Mat::zeros(2, 1),
        c: &Mat::identity(1, 1),
        p_x: &Mat::identity(1, 1),
        c_g: &Mat::identity(1, 1),
        p_g: &Mat::identity(1, 1),
        q_bar: None,
        k_r: &one,
        r_lim: &one,
        limits: &[],
    };
    assert!(matches!(
        design_limiter(&bad),
        Err(LimiterError::NotHurwitz { .. })
    ));
}
