//! Unit tests of the GHV-like model on a test vehicle (round numbers of the GHV's size; the
//! GHV's own data live in `specs/ghv.spec` and are tested in `tests/ghv_model.rs`).

use super::data::{col, row};
use super::*;
use hac_runtime::sim::{Plant, PlantEvent};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// A test vehicle in US units: statically unstable in pitch, weathercock stable.
pub(crate) fn test_vehicle() -> VehicleData {
    let v = 5000.0;
    let mut coef = [[0.0; 9]; 6];
    coef[row::X][col::ZERO] = -15.0;
    coef[row::Z][col::ALPHA] = -0.25 * v;
    coef[row::Z][col::SURFACE0] = -1.0;
    coef[row::Y][col::BETA] = -0.07 * v;
    coef[row::Y][col::SURFACE0 + 2] = 1.0;
    coef[row::M][col::ALPHA] = 4.0;
    coef[row::M][col::Q] = -0.1;
    coef[row::M][col::SURFACE0] = -2.0;
    coef[row::L][col::BETA] = -1000.0;
    coef[row::L][col::P] = -2.0;
    coef[row::L][col::SURFACE0 + 1] = -8.0;
    coef[row::L][col::SURFACE0 + 2] = 10.0;
    coef[row::N][col::BETA] = 2.0;
    coef[row::N][col::R] = -0.05;
    coef[row::N][col::SURFACE0 + 1] = 0.03;
    coef[row::N][col::SURFACE0 + 2] = -0.3;
    VehicleData {
        units: Units::US,
        earth: Earth {
            radius: 20_925_646.0,
            rotation_rate: 7.292_115e-5,
            gravity: 32.174,
        },
        mass: 40.0,
        inertia: Inertia {
            ixx: 20.0,
            iyy: 500.0,
            izz: 520.0,
            ixz: 0.0,
        },
        trim: TrimData {
            v,
            alpha: -0.5 * DEG,
            beta: 0.0,
            theta: -0.5 * DEG,
            phi: 0.0,
            psi: 0.0,
            h: 80_000.0,
            latitude: 0.0,
            longitude: 0.0,
            surfaces: [0.0; 3],
        },
        actuators: ActuatorData {
            deflection_limit: 30.0 * DEG,
            rate_limit: 100.0 * DEG,
            zeta: 0.7,
            omega_n: 150.0,
        },
        throttle_omega: 10.0,
        allocation: [
            [1.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.5, 0.5, 0.0, 0.0],
            [0.0, 0.5, -0.5, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.5, 0.5],
        ],
        deck: Deck {
            coef,
            x_throttle: 20.0,
        },
    }
}

fn signals() -> Vec<SubsystemSignals> {
    let s = |n: &str, i: &[&str], o: &[&str], u: &[&str]| SubsystemSignals {
        name: n.into(),
        inner_states: i.iter().map(|x| x.to_string()).collect(),
        outer_states: o.iter().map(|x| x.to_string()).collect(),
        inputs: u.iter().map(|x| x.to_string()).collect(),
    };
    vec![
        s("velocity", &["V"], &[], &["throttle"]),
        s(
            "longitudinal",
            &["alpha", "q"],
            &["theta", "h"],
            &["elevator"],
        ),
        s(
            "lateral",
            &["beta", "p", "r"],
            &["phi", "psi"],
            &["aileron", "rudder"],
        ),
    ]
}

/// Every rigid-body derivative except the navigation ones (cruise moves north) vanishes to 1e-10
/// of its terms: the Newton tolerance is 1e-11 and this leaves a decade for the rate
/// recomputation.
fn assert_equilibrium(m: &GhvModel, dx: &[f64]) {
    let sc = scales(m);
    for i in 0..10 {
        assert!(
            (dx[i] / sc[i]).abs() < 1e-10,
            "{}' = {}",
            state::NAMES[i],
            dx[i]
        );
    }
}

/// Scale of each derivative at trim: the size of the terms that cancel in it (see
/// `trim::residual_scales`), plus h' ~ V, and the navigation rates ~ V / R.
fn scales(m: &GhvModel) -> [f64; 12] {
    let g = m.data.earth.gravity;
    let v = m.data.trim.v;
    let w = g / v;
    let nav = v / m.data.earth.radius;
    [g, w, w, w, v, w, w, w, w, w, nav, nav]
}

#[test]
fn anchored_trim_is_an_equilibrium_at_the_spec_state() {
    let m = GhvModel::new(test_vehicle()).unwrap();
    let dx = m.derivative(&m.trim_state, &m.trim_input);
    assert_equilibrium(&m, &dx);
    // Heading north on the equator: latitude' = V cos(gamma) / (R + h), longitude' = 0.
    let lat_rate = m.data.trim.v / (m.data.earth.radius + m.data.trim.h);
    assert!((dx[state::LAT] / lat_rate - 1.0).abs() < 1e-9);
    assert!(dx[state::LON].abs() < 1e-9 * lat_rate);
    // The trim is the spec's (the anchor makes it so); the lateral trim is ~0.
    assert!((m.trim_state[state::ALPHA] - m.data.trim.alpha).abs() < 1e-9);
    assert!(m.trim_state[state::BETA].abs() < 1e-9);
    // The Earth's rotation leaves a gyroscopic yawing moment (Ixx - Iyy) p q ~ 1e-8 rad/s^2 to
    // trim (p ~ w_E, q ~ V / R): surfaces of order 1e-7 rad, none at the 1e-6 level.
    assert!(
        m.trim_input[1..].iter().all(|s| s.abs() < 1e-6),
        "{:?}",
        m.trim_input
    );
    // The absolute pitch rate is the transport rate: nose down at V / (R + h) to follow the
    // curvature (the Earth's rotation is along the velocity, heading north on the equator).
    let qt = -m.data.trim.v / (m.data.earth.radius + m.data.trim.h);
    assert!((m.trim_state[state::Q] / qt - 1.0).abs() < 1e-3);
    // Along body x (u' = 0): thrust = drag X_0 + gravity's component g sin(theta) + the transport
    // term q w (q = -V / (R + h), w = V sin(alpha)).
    let th = m.trim_input[0];
    let e = &m.data.earth;
    let rh = e.radius + m.data.trim.h;
    let g = e.gravity * (e.radius / rh).powi(2);
    let (v, a) = (m.data.trim.v, m.data.trim.alpha);
    let t_want = 15.0 + g * m.data.trim.theta.sin() + (-v / rh) * v * a.sin();
    assert!((th * 20.0 / t_want - 1.0).abs() < 1e-9, "throttle {th}");
}

#[test]
fn trim_solver_converges_from_a_perturbed_guess() {
    let m = GhvModel::new(test_vehicle()).unwrap();
    let mut g = TrimGuess::from_data(&m.data, 0.5);
    g.state[state::ALPHA] += 2.0 * DEG;
    g.state[state::THETA] -= 1.0 * DEG;
    g.state[state::BETA] = 1.0 * DEG;
    g.input[1] = 5.0 * DEG;
    g.input[3] = -3.0 * DEG;
    let s = trim::solve(&m, &g).unwrap();
    assert!(s.residual <= trim::TOLERANCE);
    assert!(s.iterations < 20, "{} iterations", s.iterations);
    for i in 0..state::N {
        assert!(
            (s.state[i] - m.trim_state[i]).abs() < 1e-8 * m.trim_state[i].abs().max(1.0),
            "{}: {} vs {}",
            state::NAMES[i],
            s.state[i],
            m.trim_state[i]
        );
    }
    // At another speed the solver finds another trim: slower needs more alpha.
    let mut g2 = TrimGuess::from_data(&m.data, 0.5);
    g2.state[state::V] = 4500.0;
    let s2 = trim::solve(&m, &g2).unwrap();
    assert!(s2.state[state::ALPHA] > m.trim_state[state::ALPHA] + 0.1 * DEG);
}

#[test]
fn linearisation_returns_the_deck_derivatives() {
    let m = GhvModel::new(test_vehicle()).unwrap();
    let l = m.linearise_at_trim();
    let (q, al, be, p, r) = (state::Q, state::ALPHA, state::BETA, state::P, state::R);
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * b.abs();
    // Moment derivatives are per unit inertia: exact up to small kinematic terms (1e-3).
    assert!(close(l.a[(q, al)], 4.0, 1e-3), "M_alpha {}", l.a[(q, al)]);
    assert!(close(l.a[(q, q)], -0.1, 1e-3), "M_q {}", l.a[(q, q)]);
    assert!(close(l.a[(p, be)], -1000.0, 1e-3));
    assert!(close(l.a[(r, be)], 2.0, 1e-3));
    assert!(close(l.b[(q, 1)], -2.0, 1e-6));
    assert!(close(l.b[(p, 2)], -8.0, 1e-6));
    // alpha' = Z_alpha / V + ..., beta' = Y_beta / V, beta' per r = -cos(alpha).
    assert!(close(l.a[(al, al)], -0.25, 1e-3), "{}", l.a[(al, al)]);
    assert!(close(l.a[(al, q)], 1.0, 1e-6));
    assert!(close(l.a[(be, be)], -0.07, 1e-3));
    assert!(close(l.a[(be, r)], -(0.5 * DEG).cos(), 1e-6));
    assert!(close(l.a[(be, p)], (-0.5 * DEG).sin(), 1e-4));
    // Throttle: V' per unit throttle = X_th cos(alpha).
    assert!(close(l.b[(state::V, 0)], 20.0 * (0.5 * DEG).cos(), 1e-6));
    // Velocity: aero ~ V^2 with thrust independent of V gives X_V = 2 (aero force along V) / (m V)
    // = 2 (cos(alpha) X_0 + sin(alpha) Z_0) / V (Z_0 anchored: lift balancing weight).
    let (sa, ca) = m.data.trim.alpha.sin_cos();
    let z0 = m.data.deck.coef[row::Z][col::ZERO];
    assert!(z0 < -30.0 && z0 > -32.174, "Z_0 = {z0}");
    let xv = 2.0 * (ca * -15.0 + sa * z0) / 5000.0;
    assert!(
        close(l.a[(state::V, state::V)], xv, 1e-6),
        "{}",
        l.a[(state::V, state::V)]
    );
}

#[test]
fn uncertainty_changes_the_right_derivatives() {
    let m0 = GhvModel::new(test_vehicle()).unwrap();
    let l0 = m0.linearise_at_trim();
    let d = 0.7;
    let fly = |u: Uncertainty| {
        let mut m = m0.clone();
        m.uncertainty = u;
        m.linearise(&m0.trim_state, &m0.trim_input)
    };
    let nominal = Uncertainty::default();
    let (q, al, be, p, r) = (state::Q, state::ALPHA, state::BETA, state::P, state::R);
    // CG aft: M_alpha' = M_alpha - d m Z_alpha / Iyy, N_beta' = N_beta + d m Y_beta / Izz.
    let l = fly(Uncertainty {
        cg_shift_aft: d,
        ..nominal
    });
    let dma = -d * 40.0 * (-0.25 * 5000.0) / 500.0;
    assert!((l.a[(q, al)] - l0.a[(q, al)] - dma).abs() < 1e-3 * dma.abs());
    let dnb = d * 40.0 * (-0.07 * 5000.0) / 520.0;
    assert!((l.a[(r, be)] - l0.a[(r, be)] - dnb).abs() < 1e-3 * dnb.abs());
    assert_eq!(l.a[(p, be)], l0.a[(p, be)]);
    // It moves only the change of the force from trim (Sec. 4.6: the cases act as Lambda and
    // Psi of (1.8)): at trim, q' stays zero; a force change dZ adds -d dZ / Iyy.
    let mut m = m0.clone();
    m.uncertainty.cg_shift_aft = d;
    let qd = m.derivative(&m0.trim_state, &m0.trim_input)[q];
    assert!(qd.abs() < 1e-9, "q' at trim {qd}");
    // Surfaces at 20 %: every control column of the moments and forces scales, nothing else.
    let l = fly(Uncertainty {
        surface_effectiveness: 0.2,
        ..nominal
    });
    for (i, j) in [(q, 1), (p, 2), (p, 3), (r, 2), (r, 3)] {
        assert!((l.b[(i, j)] - 0.2 * l0.b[(i, j)]).abs() < 1e-6 * l0.b[(i, j)].abs());
    }
    assert_eq!(l.a[(q, al)], l0.a[(q, al)]);
    assert!((l.b[(state::V, 0)] - l0.b[(state::V, 0)]).abs() < 1e-9);
    // Whole rolling moment to 10 %: the p row (L_beta, L_p, L_ail, L_rud) scales.
    let l = fly(Uncertainty {
        roll_moment_scale: 0.1,
        ..nominal
    });
    assert!((l.a[(p, be)] - 0.1 * l0.a[(p, be)]).abs() < 1e-3 * l0.a[(p, be)].abs());
    assert!((l.a[(p, p)] - 0.1 * l0.a[(p, p)]).abs() < 1e-3 * l0.a[(p, p)].abs());
    assert!((l.b[(p, 2)] - 0.1 * l0.b[(p, 2)]).abs() < 1e-6 * l0.b[(p, 2)].abs());
    assert_eq!(l.a[(r, be)], l0.a[(r, be)]);
    // C_l_beta only: L_beta scales, L_p and the controls do not.
    let l = fly(Uncertainty {
        cl_beta_scale: 0.1,
        ..nominal
    });
    assert!((l.a[(p, be)] - 0.1 * l0.a[(p, be)]).abs() < 1e-3 * l0.a[(p, be)].abs());
    assert!((l.a[(p, p)] - l0.a[(p, p)]).abs() < 1e-9);
    assert!((l.b[(p, 2)] - l0.b[(p, 2)]).abs() < 1e-9);
}

#[test]
fn plant_starts_in_equilibrium_and_reports_perturbations() {
    let m = GhvModel::new(test_vehicle()).unwrap();
    let p = GhvPlant::new(m.clone(), &signals()).unwrap();
    assert_eq!(p.state_len(), 21);
    assert_eq!(p.state_names().len(), 21);
    assert_eq!(p.input_len(), 4);
    let x0 = p.initial_state();
    let mut dx = vec![0.0; 21];
    p.derivative(&x0, &[0.0; 4], &mut dx);
    assert_equilibrium(&m, &dx);
    assert!(dx[12..].iter().all(|v| v.abs() < 1e-12), "{:?}", &dx[12..]);
    let (mut xp, mut xg) = ([1.0; 3], [1.0; 2]);
    p.design_states(&x0, 2, &mut xp, &mut xg);
    assert!(xp.iter().chain(&xg).all(|v| *v == 0.0));
    // A perturbation shows in the right slot, in base units.
    let mut x = x0.clone();
    x[state::H] += 100.0;
    x[state::PSI] += 2.0 * std::f64::consts::PI + 0.01;
    let (mut xp, mut xg) = ([0.0; 2], [0.0; 2]);
    p.design_states(&x, 1, &mut xp, &mut xg);
    assert!((xg[1] - 100.0).abs() < 1e-9);
    let (mut xp3, mut xg3) = ([0.0; 3], [0.0; 2]);
    p.design_states(&x, 2, &mut xp3, &mut xg3);
    assert!((xg3[1] - 0.01).abs() < 1e-9, "wrapped heading {}", xg3[1]);
    // Aileron input is differential on the elevons: right up by u, left down by u.
    p.derivative(&x0, &[0.0, 0.0, 0.1, 0.0], &mut dx);
    let w2 = 150.0_f64.powi(2);
    assert!((dx[plant::SURFACE_RATE] - w2 * 0.1).abs() < 1e-6);
    assert!((dx[plant::SURFACE_RATE + 1] + w2 * 0.1).abs() < 1e-6);
    assert!(dx[plant::SURFACE_RATE + 2].abs() < 1e-9);
    // Throttle input moves only the throttle.
    p.derivative(&x0, &[0.1, 0.0, 0.0, 0.0], &mut dx);
    assert!((dx[plant::THROTTLE] - 1.0).abs() < 1e-9);
}

#[test]
fn plant_refuses_bad_names_and_linear_events() {
    let m = GhvModel::new(test_vehicle()).unwrap();
    let mut bad = signals();
    bad[1].inner_states[0] = "gamma".into();
    let e = GhvPlant::new(m.clone(), &bad).unwrap_err();
    assert!(e.0.contains("gamma") && e.0.contains("longitudinal"), "{e}");
    let mut bad = signals();
    bad[2].inputs[0] = "elevator".into();
    let e = GhvPlant::new(m.clone(), &bad).unwrap_err();
    assert!(e.0.contains("already driven"), "{e}");
    let mut bad = signals();
    bad[0].inputs[0] = "canard".into();
    assert!(GhvPlant::new(m.clone(), &bad)
        .unwrap_err()
        .0
        .contains("canard"));
    let mut p = GhvPlant::new(m, &signals()).unwrap();
    let lin = PlantEvent::LinearUncertainty {
        subsystem: 0,
        lambda: nalgebra::DMatrix::identity(1, 1),
        psi_p: nalgebra::DMatrix::zeros(1, 1),
    };
    assert!(p.apply(&lin).is_err());
    let ev = PlantEvent::Physical(vec![
        ("surface_effectiveness".into(), 0.2),
        ("roll_moment_scale".into(), 0.1),
    ]);
    p.apply(&ev).unwrap();
    let u = p.model().uncertainty;
    assert_eq!(
        (u.surface_effectiveness, u.cg_shift_aft, u.roll_moment_scale),
        (0.2, 0.0, 0.1)
    );
    let nan = PlantEvent::Physical(vec![("cg_shift_aft".into(), f64::NAN)]);
    assert!(p.apply(&nan).is_err());
    // A name the model does not have is refused with the ones it has, the state untouched.
    let unknown = PlantEvent::Physical(vec![
        ("surface_effectiveness".into(), 0.5),
        ("flap_effectiveness".into(), 0.5),
    ]);
    let err = p.apply(&unknown).unwrap_err().0;
    assert!(
        err.contains("`flap_effectiveness`") && err.contains("`cl_beta_scale`"),
        "{err}"
    );
    assert_eq!(p.model().uncertainty.surface_effectiveness, 0.2);
}

#[test]
fn bad_data_is_an_error() {
    let mut d = test_vehicle();
    d.inertia.iyy = 0.0;
    assert!(matches!(GhvModel::new(d), Err(ModelError::Data(_))));
    let mut d = test_vehicle();
    d.trim.h = 400_000.0;
    assert!(matches!(GhvModel::new(d), Err(ModelError::Atmosphere(_))));
    // A weak elevator cannot trim a slower flight (more alpha, more pitching moment): the
    // solver reports the deflection limit instead of returning an unflyable trim.
    let mut d = test_vehicle();
    d.deck.coef[row::M][col::SURFACE0] = -0.05;
    let m = GhvModel::new(d).unwrap();
    let mut g = TrimGuess::from_data(&m.data, 0.5);
    g.state[state::V] = 3000.0;
    let e = trim::solve(&m, &g).unwrap_err();
    assert!(matches!(e, TrimError::Infeasible(_)), "{e}");
}
