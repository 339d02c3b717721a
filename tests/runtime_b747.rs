//! The certified 747 inner loop (thesis Sec. 2.4.2, Fig. 2-7) flown by the generic runtime
//! controller on the linear design model (1.6): B_gd = 0 for the 747, so the design model is the
//! whole plant. This is the scenario `inner` of specs/b747.spec: q commanded, uncertainty
//! Lambda = 0.5, Psi_p = [4; -4] at 10 s, adaptation at 30 s. The thesis says the uncertainty
//! degrades the baseline and adaptation restores tracking; asserted on the tracking error of the
//! plant against the reference model.

use hac_codegen::{runtime_data, synth};
use hac_runtime::controller::Controller;
use nalgebra::{DMatrix, DVector};

struct Run {
    /// rms of the pitch-rate tracking error q - q_cmd over [0, 10), [20, 30) and [40, 60) s.
    nominal: f64,
    uncertain: f64,
    late: f64,
}

fn fly(adapt_at: Option<f64>) -> Run {
    let spec = hac_dsl::load(format!("{}/specs/b747.spec", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let sub = &spec.subsystems[0];
    let d = synth::synthesize_subsystem(sub).unwrap();
    let mut ctl = Controller::new(runtime_data::controller_data(sub, &d, None).unwrap()).unwrap();
    ctl.set_outer_loop(false); // the inner-loop test of Fig. 2-7
    let sc = spec.scenario("inner").unwrap();
    // The scenario starts with the baseline controller (`adaptation = off`, the default).
    ctl.set_adaptation(sc.adaptation);
    let cmd = &sc.commands[0].signal;
    let pl = &sub.plant;
    let o = pl.outer.as_ref().unwrap();
    let dt = 1.0 / sub.design.rate_hz;
    // Whole plant (1.6): [x_p; x_g] = [alpha, q; theta, h].
    let mut x = DVector::zeros(4);
    let (mut lambda, mut psi) = (DMatrix::identity(1, 1), DMatrix::zeros(2, 1));
    let mut sums = [(0.0, 0usize); 3];
    let steps = (sc.duration / dt).round() as usize;
    for k in 0..steps {
        let t = k as f64 * dt;
        if (t - 10.0).abs() < dt / 2.0 {
            lambda = DMatrix::from_element(1, 1, 0.5);
            psi = DMatrix::from_column_slice(2, 1, &[4.0, -4.0]);
        }
        if adapt_at.is_some_and(|ta| (t - ta).abs() < dt / 2.0) {
            ctl.set_adaptation(true);
        }
        let xp = x.rows(0, 2).into_owned();
        let y = &pl.c_p * &xp;
        let z = &pl.c_pz * &xp;
        let yg = &o.c_g * x.rows(2, 2).into_owned();
        let out = ctl
            .step(y.as_slice(), z.as_slice(), yg.as_slice(), &[cmd.value(t)])
            .unwrap();
        let e = z[0] - cmd.value(t);
        let window = if t < 10.0 {
            Some(0)
        } else if (20.0..30.0).contains(&t) {
            Some(1)
        } else if t >= 40.0 {
            Some(2)
        } else {
            None
        };
        if let Some(w) = window {
            sums[w].0 += e * e;
            sums[w].1 += 1;
        }
        rk4_sample(&mut x, sub, &lambda, &psi, &out.u, dt);
        assert!(
            x.rows(0, 2).iter().all(|v| v.is_finite() && v.abs() < 1e3),
            "diverged at t = {t}"
        );
    }
    let rms = |(s, n): (f64, usize)| (s / n as f64).sqrt();
    Run {
        nominal: rms(sums[0]),
        uncertain: rms(sums[1]),
        late: rms(sums[2]),
    }
}

/// RK4 over one sample with u held on the uncertain plant (1.6):
/// x_p' = A_p x_p + B_p (Lambda u + Psi^T x_p) + B_gd x_g, x_g' = A_g x_g + B_gp x_p.
fn rk4_sample(
    x: &mut DVector<f64>,
    sub: &hac_dsl::spec::Subsystem,
    lam: &DMatrix<f64>,
    psi: &DMatrix<f64>,
    u: &DVector<f64>,
    dt: f64,
) {
    let pl = &sub.plant;
    let o = pl.outer.as_ref().unwrap();
    let f = |x: &DVector<f64>| {
        let (xp, xg) = (x.rows(0, 2).into_owned(), x.rows(2, 2).into_owned());
        let dp = &pl.a_p * &xp + &pl.b_p * (lam * u + psi.transpose() * &xp) + &o.b_gd * &xg;
        let dg = &o.a_g * &xg + &o.b_gp * &xp;
        DVector::from_iterator(4, dp.iter().chain(dg.iter()).copied())
    };
    let subs = 4;
    let h = dt / subs as f64;
    for _ in 0..subs {
        let k1 = f(x);
        let k2 = f(&(&*x + &k1 * (h / 2.0)));
        let k3 = f(&(&*x + &k2 * (h / 2.0)));
        let k4 = f(&(&*x + &k3 * h));
        *x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
}

#[test]
fn adaptation_restores_tracking_of_the_747_inner_loop() {
    let adaptive = fly(Some(30.0));
    let baseline = fly(None);
    // Measured: nominal 4.6e-3, uncertain 0.19, adaptive late 0.012, baseline late 1.8 rad/s.
    eprintln!(
        "nominal {:.3e}, uncertain {:.3e}, adaptive late {:.3e}, baseline late {:.3e}",
        adaptive.nominal, adaptive.uncertain, adaptive.late, baseline.late
    );
    // The uncertainty degrades the baseline (Fig. 2-7, 10-30 s) ...
    assert!(
        adaptive.uncertain > 10.0 * adaptive.nominal,
        "uncertainty had no effect"
    );
    // ... adaptation brings the error back down, where the baseline stays degraded.
    assert!(
        adaptive.late < 0.2 * baseline.late,
        "adaptation did not help"
    );
    assert!(adaptive.late < 0.5 * adaptive.uncertain);
}
