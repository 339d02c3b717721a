//! A subsystem's design model (1.6) flown directly: its measurements and one sample of RK4 with
//! `u` held, under a control-effectiveness and state-dependent uncertainty. The one home of the
//! linear flight that the single-precision check (`emit::precision`) and the equivalence tests
//! of every target fly (the scenario engine's `LinearPlant` adds actuators, sensors and events,
//! which those comparisons do not want).

use hac_dsl::spec::Subsystem;
use nalgebra::{DMatrix, DVector};

/// `y_p = C_p x_p`, `z_p = C_pz x_p`, `y_g = C_g x_g` of the state `x = [x_p; x_g]`.
pub fn measure(sub: &Subsystem, x: &DVector<f64>) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
    let pl = &sub.plant;
    let np = pl.b_p.nrows();
    let xp = x.rows(0, np).into_owned();
    let yg = match &pl.outer {
        Some(o) => &o.c_g * x.rows(np, x.len() - np).into_owned(),
        None => DVector::zeros(0),
    };
    (&pl.c_p * &xp, &pl.c_pz * &xp, yg)
}

/// RK4 over one sample `dt` (4 substeps) with `u` held on the uncertain plant (1.6):
/// `x_p' = A_p x_p + B_p (Lambda u + Psi^T x_p) + B_gd x_g`, `x_g' = A_g x_g + B_gp x_p`, the
/// coupling `B_gd` only when `coupled` (with the outer loop open the inner loop alone flies the
/// inner design model).
pub fn rk4_sample(
    x: &mut DVector<f64>,
    sub: &Subsystem,
    lambda: &DMatrix<f64>,
    psi: &DMatrix<f64>,
    u: &DVector<f64>,
    dt: f64,
    coupled: bool,
) {
    let pl = &sub.plant;
    let np = pl.b_p.nrows();
    let ng = x.len() - np;
    let f = |x: &DVector<f64>| {
        let xp = x.rows(0, np).into_owned();
        let mut dp = &pl.a_p * &xp + &pl.b_p * (lambda * u + psi.transpose() * &xp);
        let mut out = DVector::zeros(np + ng);
        if let Some(o) = &pl.outer {
            let xg = x.rows(np, ng).into_owned();
            if coupled {
                dp += &o.b_gd * &xg;
            }
            out.rows_mut(np, ng)
                .copy_from(&(&o.a_g * &xg + &o.b_gp * &xp));
        }
        out.rows_mut(0, np).copy_from(&dp);
        out
    };
    let h = dt / 4.0;
    for _ in 0..4 {
        let k1 = f(x);
        let k2 = f(&(&*x + &k1 * (h / 2.0)));
        let k3 = f(&(&*x + &k2 * (h / 2.0)));
        let k4 = f(&(&*x + &k3 * h));
        *x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
}
