//! The shipped specs lower, with the dimensions of thesis (1.2)/(2.4) and the matrices the thesis
//! prints (or, where it misprints, the ones THESIS-NOTES says are right).

use hac_dsl::spec::{Dims, Spec};

fn load(name: &str) -> Spec {
    let path = format!("{}/specs/{name}.spec", env!("CARGO_MANIFEST_DIR"));
    hac_dsl::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn dims(n_p: usize, m: usize, l: usize, n_e: usize, outer: Option<(usize, usize)>) -> Dims {
    Dims {
        n_p,
        m,
        l,
        n_e,
        n: n_p + n_e,
        p: l + n_e,
        n_g: outer.map(|o| o.0),
        p_g: outer.map(|o| o.1),
        n_eg: outer.map(|_| 1),
    }
}

/// Entries agree to a relative 1e-12: they are computed by the same few flops as by hand.
fn assert_mat(got: &hac_dsl::spec::Mat, want: &[&[f64]]) {
    assert_eq!(got.nrows(), want.len(), "{got}");
    for (i, row) in want.iter().enumerate() {
        assert_eq!(got.ncols(), row.len(), "{got}");
        for (j, w) in row.iter().enumerate() {
            let g = got[(i, j)];
            assert!(
                (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                "entry ({i},{j}): {g} vs {w}\n{got}"
            );
        }
    }
}

#[test]
fn pendulum() {
    let s = load("pendulum");
    let c = &s.subsystems[0];
    assert_eq!(c.dims(), dims(2, 1, 1, 1, Some((2, 1))));
    let names: Vec<&str> = c
        .inner_states
        .iter()
        .chain(&c.outer_states)
        .map(|s| s.name.as_str())
        .collect();
    assert_eq!(names, ["theta_dot", "x_dot", "theta", "x"]);
    // (2.66) with the values of (2.65): computed from m, M, l, J = 0, gamma, c, g.
    assert_mat(&c.plant.a_p, &[&[-2.0, -1.0], &[-1.0, -1.0]]);
    assert_mat(&c.plant.b_p, &[&[1.0], &[1.0]]);
    let o = c.plant.outer.as_ref().unwrap();
    // THESIS-NOTES D: m^2 g l^2 / mu = 9.8, not the printed 96.04.
    assert_mat(&o.b_gd, &[&[19.6, 0.0], &[9.8, 0.0]]);
    assert_mat(&o.c_g, &[&[1.0, 1.0]]);
    assert_eq!(c.design.rate_hz, 1000.0);
    assert_eq!(c.limiters[0].limits[0].state, "theta_dot");
    assert!((c.limiters[0].limits[0].outside - 80f64.to_radians()).abs() < 1e-12);
    let names: Vec<&str> = s.scenarios.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["inner", "inner_coupled", "outer", "outer_limited"]);
}

#[test]
fn b747() {
    let s = load("b747");
    let c = &s.subsystems[0];
    assert_eq!(c.dims(), dims(2, 1, 1, 1, Some((2, 1))));
    let names: Vec<&str> = c
        .inner_states
        .iter()
        .chain(&c.outer_states)
        .map(|s| s.name.as_str())
        .collect();
    assert_eq!(names, ["alpha", "q", "theta", "h"]);
    // (2.68) with v_eq = 871, Z_alpha = -349, M_alpha = -1.65, M_alphadot = -0.139, M_q = -0.401.
    let (v, za, ma, mad, mq, mde, zde) = (871.0, -349.0, -1.65, -0.139, -0.401, -1.22, -18.6);
    assert_mat(
        &c.plant.a_p,
        &[&[za / v, 1.0], &[ma + mad * za / v, mq + mad]],
    );
    assert_mat(&c.plant.b_p, &[&[zde / v], &[mde]]);
    let o = c.plant.outer.as_ref().unwrap();
    assert_mat(&o.a_g, &[&[0.0, 0.0], &[v, 0.0]]); // (3.110)
    assert_mat(&o.b_gp, &[&[0.0, 1.0], &[-v, 0.0]]);
    assert_mat(&o.b_gd, &[&[0.0, 0.0], &[0.0, 0.0]]);
    let names: Vec<&str> = s.scenarios.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["inner", "outer", "outer_limited"]);
}

#[test]
fn ghv() {
    let s = load("ghv");
    let names: Vec<&str> = s.subsystems.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["velocity", "longitudinal", "lateral"]);
    assert_eq!(s.subsystems[0].dims(), dims(1, 1, 1, 1, None));
    assert_eq!(s.subsystems[1].dims(), dims(2, 1, 1, 1, Some((2, 1))));
    assert_eq!(s.subsystems[2].dims(), dims(3, 2, 2, 1, Some((2, 1))));
    let all: Vec<&str> = s
        .subsystems
        .iter()
        .flat_map(|s| s.inner_states.iter().chain(&s.outer_states))
        .map(|s| s.name.as_str())
        .collect();
    assert_eq!(
        all,
        ["V", "alpha", "q", "theta", "h", "beta", "p", "r", "phi", "psi"]
    );
    // Appendix A.1 and A.2.1, as printed.
    assert_mat(&s.subsystems[0].plant.a_p, &[&[-0.0058]]);
    assert_mat(&s.subsystems[0].plant.b_p, &[&[16.7465]]);
    let lon = &s.subsystems[1];
    assert_mat(&lon.plant.a_p, &[&[-0.2398, 1.0], &[4.5689, -0.1189]]);
    // B as printed, read per degree of elevator (specs/ghv.spec explains), in per rad.
    let per_deg = 180.0 / std::f64::consts::PI;
    assert_mat(
        &lon.plant.b_p,
        &[&[-0.0001 * per_deg], &[-0.1856 * per_deg]],
    );
    assert_mat(
        &lon.plant.outer.as_ref().unwrap().b_gp,
        &[&[0.0, 1.0], &[-5866.0, 0.0]],
    );
    // Appendix A.3.1: the lateral regulated output is r (C_pz = [0 0 1]), THESIS-NOTES D.
    let lat = &s.subsystems[2];
    assert_mat(&lat.plant.c_pz, &[&[0.0, 0.0, 1.0]]);
    assert_mat(&lat.plant.c_p, &[&[0.0, 1.0, 0.0], &[0.0, 0.0, 1.0]]);
    assert_eq!(lat.limiters.len(), 2);
    let names: Vec<&str> = s.scenarios.iter().map(|s| s.name.as_str()).collect();
    for want in [
        "pitch_doublet",
        "lateral_doublet",
        "climb_nominal",
        "climb_uncertain_baseline",
        "climb_adaptive",
        "turn_nominal",
        "turn_uncertain_baseline",
        "turn_adaptive",
        "turn_beta_limited",
        "turn_roll_limited",
    ] {
        assert!(names.contains(&want), "missing scenario {want}: {names:?}");
    }
    assert!(s.vehicle.is_some());
}
