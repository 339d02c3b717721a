//! The GHV-like nonlinear evaluation model (the hac-ghv crate; GHV-like, NOT the AFRL model) built
//! from `specs/ghv.spec`: trim, linearisation against Appendix A, uncertainty cases, modal
//! analysis against Tables 4.2/4.3.

use hac_ghv::spec::{self as vehicle, VehicleError};
use hac_ghv::{state, GhvModel, Linearisation, ModeKind};
use hac_runtime::sim::{Plant, PlantEvent};
use nalgebra::DMatrix;

fn spec() -> hac_dsl::Spec {
    hac_dsl::load(format!("{}/specs/ghv.spec", env!("CARGO_MANIFEST_DIR")))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn model() -> GhvModel {
    vehicle::ghv_model(&spec()).unwrap()
}

/// Indices of a subsystem's named states in the model's state vector.
fn idx(names: &[String]) -> Vec<usize> {
    names
        .iter()
        .map(|n| state::NAMES.iter().position(|m| m == n).unwrap())
        .collect()
}

/// Input columns of B (U of (4.9)) for a subsystem's inputs.
fn input_idx(names: &[String]) -> Vec<usize> {
    names
        .iter()
        .map(|n| hac_ghv::INPUT_NAMES.iter().position(|m| m == n).unwrap())
        .collect()
}

/// Worst relative error over the entries of `want` of magnitude >= 1e-3 (the issue's rule: the
/// smaller entries are below the printed precision's meaning), with its position.
fn worst(got: &DMatrix<f64>, want: &DMatrix<f64>, skip: &[(usize, usize)]) -> (f64, usize, usize) {
    let mut w = (0.0, 0, 0);
    for i in 0..want.nrows() {
        for j in 0..want.ncols() {
            if want[(i, j)].abs() < 1e-3 || skip.contains(&(i, j)) {
                continue;
            }
            let e = (got[(i, j)] - want[(i, j)]).abs() / want[(i, j)].abs();
            if e > w.0 {
                w = (e, i, j);
            }
        }
    }
    w
}

struct Blocks {
    lin: Linearisation,
    spec: hac_dsl::Spec,
}

fn blocks() -> Blocks {
    let spec = spec();
    let m = vehicle::ghv_model(&spec).unwrap();
    Blocks {
        lin: m.linearise_at_trim(),
        spec,
    }
}

fn names(sigs: &[hac_dsl::spec::Signal]) -> Vec<String> {
    sigs.iter().map(|s| s.name.clone()).collect()
}

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Scale of each derivative at trim: the size of the terms that cancel in it. V': gravity (thrust
/// and drag are ~ g/2); alpha', beta', the rates' derivatives and the Euler rates: g / V (the
/// lift over m V, ~5e-3 1/s); h': V. "~0" is then 1e-10 of those terms: the trim's Newton
/// tolerance is 1e-11 and the rates are recomputed from the attitude afterwards.
fn scales(m: &GhvModel) -> [f64; 10] {
    let g = m.data.earth.gravity;
    let v = m.data.trim.v;
    let w = g / v;
    [g, w, w, w, v, w, w, w, w, w]
}

#[test]
fn trim_is_table_4_5_and_an_equilibrium() {
    let m = model();
    let x = &m.trim_state;
    let dx = m.derivative(x, &m.trim_input);
    let sc = scales(&m);
    for i in 0..10 {
        assert!(
            (dx[i] / sc[i]).abs() < 1e-10,
            "{}' = {:e}",
            state::NAMES[i],
            dx[i]
        );
    }
    // Table 4.5 (the anchor makes it the trim): V, alpha = theta = -0.59 deg, h, beta = phi = 0.
    assert_eq!(x[state::V], 5866.0);
    assert_eq!(x[state::H], 80_000.0);
    assert!((x[state::ALPHA] / DEG + 0.59).abs() < 1e-9);
    assert!((x[state::THETA] / DEG + 0.59).abs() < 1e-9);
    assert!(x[state::BETA].abs() < 1e-8 && x[state::PHI] == 0.0);
    // Sec. 4.3: Mach 6 and q_bar = 1474 psf from the 1976 atmosphere (0.1 %: the atmosphere is
    // exact to the tables' digits there, the thesis rounds to 4 digits).
    assert!((m.mach(x) / 6.0 - 1.0).abs() < 1e-3, "Mach {}", m.mach(x));
    assert!((m.dynamic_pressure(x) / 1474.0 - 1.0).abs() < 1e-3);
    // Elevator trim 0 (spec), throttle ~1 (the drag that gives X_V, over X_uth).
    assert!(m.trim_input[1].abs() < 1e-9);
    assert!(
        (m.trim_input[0] - 1.016).abs() < 1e-3,
        "throttle {}",
        m.trim_input[0]
    );
}

#[test]
fn trim_solver_converges_from_a_poor_guess() {
    let m = model();
    let mut g = hac_ghv::TrimGuess::from_data(&m.data, 0.3);
    g.state[state::ALPHA] = 2.0 * DEG;
    g.state[state::THETA] = 3.0 * DEG;
    g.state[state::BETA] = -DEG;
    g.input = [0.3, 2.0 * DEG, DEG, -DEG];
    let s = hac_ghv::trim::solve(&m, &g).unwrap();
    assert!(s.iterations <= 20, "{} iterations", s.iterations);
    for i in 0..state::N {
        let tol = 1e-8 * m.trim_state[i].abs().max(1.0);
        assert!(
            (s.state[i] - m.trim_state[i]).abs() < tol,
            "{}",
            state::NAMES[i]
        );
    }
    for k in 0..4 {
        assert!((s.input[k] - m.trim_input[k]).abs() < 1e-8);
    }
}

/// The issue's acceptance: every Appendix A inner-loop entry of magnitude >= 1e-3 within 5 %.
/// What this model achieves is much tighter (the deck is derived from these entries with the
/// kinematic terms taken out): the worst is the lateral A_p(1,3) = -cos(alpha_eq) = -0.99995
/// against the printed -1.0000 (5.3e-5), so a 1e-4 bound is asserted as well to catch
/// regressions.
#[test]
fn linearisation_reproduces_appendix_a_inner_loops() {
    let b = blocks();
    for sub in &b.spec.subsystems {
        let xi = idx(&names(&sub.inner_states));
        let ui = input_idx(&names(&sub.inputs));
        let a = b.lin.a_block(&xi, &xi);
        let bb = b.lin.b_block(&xi, &ui);
        let (ea, ia, ja) = worst(&a, &sub.plant.a_p, &[]);
        let (eb, ib, jb) = worst(&bb, &sub.plant.b_p, &[]);
        println!(
            "{}: worst A_p {ea:.2e} at ({ia},{ja}), B_p {eb:.2e} at ({ib},{jb})",
            sub.name
        );
        assert!(ea < 0.05 && eb < 0.05, "{}: A_p\n{a}B_p\n{bb}", sub.name);
        assert!(
            ea < 1e-4 && eb < 1e-4,
            "{}: A_p {ea:e} B_p {eb:e}",
            sub.name
        );
        // The entries below 1e-3 are not compared but must not be large in the model either.
        for (g, w) in a
            .iter()
            .zip(sub.plant.a_p.iter())
            .chain(bb.iter().zip(sub.plant.b_p.iter()))
        {
            if w.abs() < 1e-3 {
                assert!(g.abs() < 1e-3, "{}: {g} where Appendix A has {w}", sub.name);
            }
        }
    }
}

/// Outer loops, where first principles allow. Longitudinal A_g, B_gp (the h' = V (theta -
/// alpha) kinematics) and B_gd (zero: gamma_eq = 0) match. Lateral: the psi row of B_gp matches;
/// B_gd's beta'/phi is g cos(theta)/V = 0.005443 from (4.1) with the inverse-square gravity at
/// 80,000 ft, vs the printed 0.0053512 (1.7 %, within 5 %; the printed value implies g = 31.39
/// ft/s^2). Exceptions, asserted as first principles instead: the printed phi row of B_gp
/// [-0.0002 0.8535 -0.0088] is not body-axis kinematics, which give phi' = p + tan(theta) r, i.e.
/// [~0, 1, tan(theta_eq) = -0.0103]; the printed A_g entries are all below 1e-3 (as are ours).
#[test]
fn linearisation_outer_loops_from_first_principles() {
    let b = blocks();
    let lon = b.spec.subsystem("longitudinal").unwrap();
    let lat = b.spec.subsystem("lateral").unwrap();
    for sub in [lon, lat] {
        let o = sub.plant.outer.as_ref().unwrap();
        let xi = idx(&names(&sub.inner_states));
        let xg = idx(&names(&sub.outer_states));
        let a_g = b.lin.a_block(&xg, &xg);
        let b_gp = b.lin.a_block(&xg, &xi);
        let b_gd = b.lin.a_block(&xi, &xg);
        let (e_ag, ..) = worst(&a_g, &o.a_g, &[]);
        let skip: &[(usize, usize)] = if sub.name == "lateral" {
            &[(0, 0), (0, 1), (0, 2)]
        } else {
            &[]
        };
        let (e_bgp, ..) = worst(&b_gp, &o.b_gp, skip);
        let (e_bgd, ..) = worst(&b_gd, &o.b_gd, &[]);
        println!(
            "{}: worst A_g {e_ag:.2e}, B_gp {e_bgp:.2e}, B_gd {e_bgd:.2e}",
            sub.name
        );
        assert!(
            e_ag < 1e-6 && e_bgp < 1e-4,
            "{}\nA_g {a_g}B_gp {b_gp}",
            sub.name
        );
        if sub.name == "longitudinal" {
            assert!(e_bgd == 0.0 && b_gd.amax() < 1e-6, "{b_gd}");
        } else {
            assert!(e_bgd < 0.02, "B_gd {b_gd}");
            let m = model();
            let e = &m.data.earth;
            let g = e.gravity * (e.radius / (e.radius + 80_000.0)).powi(2);
            let want = g * (-0.59 * DEG).cos() / 5866.0;
            assert!((b_gd[(0, 0)] / want - 1.0).abs() < 1e-6, "{}", b_gd[(0, 0)]);
            // phi row of B_gp: [0, 1, tan(theta)] up to the transport-rate term in beta (q_eq).
            let th = (-0.59 * DEG).tan();
            assert!((b_gp[(0, 1)] - 1.0).abs() < 1e-9 && (b_gp[(0, 2)] - th).abs() < 1e-9);
            assert!(b_gp[(0, 0)].abs() < 1e-3);
            assert!(a_g.amax() < 1e-3 && o.a_g.amax() < 1e-3);
        }
    }
}

fn plant() -> hac_ghv::GhvPlant {
    vehicle::ghv_plant(&spec()).unwrap()
}

fn physical(se: Option<f64>, cg: Option<f64>, roll: Option<f64>, clb: Option<f64>) -> PlantEvent {
    let named = [
        ("surface_effectiveness", se),
        ("cg_shift_aft", cg),
        ("roll_moment_scale", roll),
        ("cl_beta_scale", clb),
    ];
    PlantEvent::Physical(
        named
            .into_iter()
            .filter_map(|(k, v)| Some((k.to_string(), v?)))
            .collect(),
    )
}

/// The lateral inner-loop A_p (beta, p, r) of the plant's model at the nominal trim.
fn lateral_a(p: &hac_ghv::GhvPlant) -> DMatrix<f64> {
    let m = p.model();
    let l = m.linearise(&m.trim_state, &m.trim_input);
    let xi = [state::BETA, state::P, state::R];
    l.a_block(&xi, &xi)
}

fn sorted_eigs(a: &DMatrix<f64>) -> Vec<(f64, f64)> {
    let mut e: Vec<(f64, f64)> = a
        .complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect();
    e.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    e
}

/// The Sec. 4.6 cases switched on through the Plant interface change the derivatives they
/// should, by the amounts the physics gives, and nothing else.
#[test]
fn uncertainty_events_change_the_right_derivatives() {
    let p0 = plant();
    let m0 = p0.model().clone();
    let l0 = m0.linearise_at_trim();
    let at = |p: &hac_ghv::GhvPlant| p.model().linearise(&m0.trim_state, &m0.trim_input);
    let (q, al, be, pp, r) = (state::Q, state::ALPHA, state::BETA, state::P, state::R);
    let mass = m0.data.mass;
    // CG 0.7 ft aft: M_alpha += -0.7 m Z_alpha / Iyy (~ +68 1/s^2: the short period goes from
    // +-2 to about +-8.5 1/s), N_beta += 0.7 m Y_beta / Izz (~ -19: weathercock stability lost).
    let mut p = p0.clone();
    p.apply(&physical(None, Some(0.7), None, None)).unwrap();
    let l = at(&p);
    let z_alpha = -0.2398 * 5866.0 / (-0.59 * DEG).cos();
    let dma = -0.7 * mass * z_alpha / 550.0;
    let dnb = 0.7 * mass * (-0.0697 * 5866.0) / 570.0;
    assert!(
        (l.a[(q, al)] - l0.a[(q, al)] - dma).abs() < 1e-3 * dma.abs(),
        "{}",
        l.a[(q, al)]
    );
    assert!(
        (l.a[(r, be)] - l0.a[(r, be)] - dnb).abs() < 1e-3 * dnb.abs(),
        "{}",
        l.a[(r, be)]
    );
    assert!(
        dma > 60.0 && dma < 75.0 && dnb < -15.0 && dnb > -25.0,
        "{dma} {dnb}"
    );
    assert!((l.a[(pp, be)] / l0.a[(pp, be)] - 1.0).abs() < 1e-12);
    // Surfaces to 20 %: every surface column scales; the throttle column does not.
    let mut p = p0.clone();
    p.apply(&physical(Some(0.2), None, None, None)).unwrap();
    let l = at(&p);
    for (i, j) in [(q, 1), (pp, 2), (pp, 3), (r, 2), (r, 3)] {
        assert!((l.b[(i, j)] - 0.2 * l0.b[(i, j)]).abs() < 1e-9 * l0.b[(i, j)].abs());
    }
    // (Equal up to the rounding of a multiplication by 1.0 vs 0.2 in the finite differences.)
    assert!((l.b[(state::V, 0)] / l0.b[(state::V, 0)] - 1.0).abs() < 1e-12);
    assert!((&l.a - &l0.a).amax() < 1e-9 * l0.a.amax());
    // Whole rolling moment to 10 %: the p row scales. THESIS-NOTES D computed the lateral
    // inner-loop eigenvalues of this reading at about -0.62, 0.15 +- 0.93j (and of the C_l_beta
    // reading at about -2.48, 0.16 +- 1.31j) on the printed A_p: the model gives the same to the
    // notes' two digits.
    let mut p = p0.clone();
    p.apply(&physical(None, None, Some(0.1), None)).unwrap();
    let l = at(&p);
    assert!((l.a[(pp, be)] - 0.1 * l0.a[(pp, be)]).abs() < 1e-9 * l0.a[(pp, be)].abs());
    assert!((l.b[(pp, 2)] - 0.1 * l0.b[(pp, 2)]).abs() < 1e-9 * l0.b[(pp, 2)].abs());
    let e = sorted_eigs(&lateral_a(&p));
    assert!(
        (e[0].0 + 0.62).abs() < 0.01 && (e[1].0 - 0.15).abs() < 0.01,
        "{e:?}"
    );
    assert!((e[2].1 - 0.93).abs() < 0.01, "{e:?}");
    let mut p = p0.clone();
    p.apply(&physical(None, None, None, Some(0.1))).unwrap();
    let l = at(&p);
    assert!((l.a[(pp, pp)] - l0.a[(pp, pp)]).abs() < 1e-12);
    let e = sorted_eigs(&lateral_a(&p));
    assert!(
        (e[0].0 + 2.48).abs() < 0.01 && (e[1].0 - 0.16).abs() < 0.01,
        "{e:?}"
    );
    assert!((e[2].1 - 1.31).abs() < 0.01, "{e:?}");
    // The linear design model's uncertainty is not this plant's.
    let mut p = p0.clone();
    let lin = PlantEvent::LinearUncertainty {
        subsystem: 1,
        lambda: DMatrix::identity(1, 1),
        psi_p: DMatrix::zeros(2, 1),
    };
    assert!(p.apply(&lin).unwrap_err().0.contains("physical"));
}

/// The plant the scenario engine flies: 21 states, the spec's 4 inputs in spec order
/// (throttle, elevator, aileron, rudder), trim as the initial state, perturbations as design
/// states.
#[test]
fn plant_maps_the_spec_subsystems_by_name() {
    let p = plant();
    assert_eq!((p.state_len(), p.input_len()), (21, 4));
    let x0 = p.initial_state();
    let mut dx = vec![0.0; 21];
    p.derivative(&x0, &[0.0; 4], &mut dx);
    let sc = scales(p.model());
    for i in 0..10 {
        assert!(
            (dx[i] / sc[i]).abs() < 1e-10,
            "{}' = {:e}",
            state::NAMES[i],
            dx[i]
        );
    }
    let mut x = x0.clone();
    x[state::ALPHA] += 0.01;
    x[state::H] += 50.0;
    x[state::R] += 0.02;
    let (mut xp, mut xg) = (vec![0.0; 2], vec![0.0; 2]);
    p.design_states(&x, 1, &mut xp, &mut xg);
    assert!((xp[0] - 0.01).abs() < 1e-15 && xp[1] == 0.0 && (xg[1] - 50.0).abs() < 1e-9);
    let (mut xp, mut xg) = (vec![0.0; 3], vec![0.0; 2]);
    p.design_states(&x, 2, &mut xp, &mut xg);
    assert!((xp[2] - 0.02).abs() < 1e-15 && xp[0] == 0.0);
    // Elevator input (plant input 1) drives both elevons collectively; rudder (3) both rudders.
    p.derivative(&x0, &[0.0, 0.01, 0.0, 0.0], &mut dx);
    let pos_rate = hac_ghv::plant::SURFACE_RATE;
    assert!(dx[pos_rate] > 0.0 && (dx[pos_rate] - dx[pos_rate + 1]).abs() < 1e-9);
    p.derivative(&x0, &[0.0, 0.0, 0.0, 0.01], &mut dx);
    assert!(dx[pos_rate + 2] > 0.0 && (dx[pos_rate + 2] - dx[pos_rate + 3]).abs() < 1e-9);
    // Full-plant linearisation: elevator through the actuator reaches q' only via the surfaces.
    let (a, bm) = p.linearise_full();
    assert_eq!(bm[(state::Q, 1)], 0.0);
    assert!(a[(state::Q, hac_ghv::plant::SURFACE_POS)] < 0.0);
}

/// Tables 4.2/4.3: eigenvalues and dominant states of the truncated linearisation (4.10).
/// Compared: the mode set and classification, stability, dominant states, and the eigenvalues
/// where the GHV-like model's anchor is the same data (Appendix A): short period, roll, dutch
/// roll, spiral within 10 % (measured: 3.5 % / 3.7 %, 2.3 %, 4.5 % / 0.1 %, 8.8 %). Differences,
/// documented rather than asserted equal: the velocity mode is -0.0056 here (the Appendix's own
/// X_V = -0.0058) vs Table 4.2's -0.0039 (the thesis's table and Appendix disagree); the phugoid
/// is -0.0002 +- 0.039j vs 0 +- 0.12j, and theta and h dominate it without Table 4.2's alpha
/// share (0.16): the deck has no speed or altitude dependence of the pitching moment, which the
/// AFRL tables have.
#[test]
fn modal_analysis_matches_tables_4_2_and_4_3() {
    let m = model();
    let ma = m.modal_analysis().unwrap();
    println!("{}", ma.report());
    assert_eq!(ma.eigenvalues.len(), 9);
    let one = |k: ModeKind, n: usize| {
        let v = ma.of_kind(k);
        assert_eq!(v.len(), n, "{k:?}: {}", ma.report());
        v
    };
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let sp = one(ModeKind::ShortPeriod, 2);
    let (lo, hi) = (sp[0].eigenvalue.re, sp[1].eigenvalue.re);
    assert!(sp.iter().all(|x| x.eigenvalue.im == 0.0));
    assert!(rel(lo, -2.24) < 0.1 && rel(hi, 1.89) < 0.1, "{lo} {hi}");
    for x in &sp {
        assert_eq!(x.dominant.len(), 2);
        assert!(x.dominant.contains(&"alpha".into()) && x.dominant.contains(&"q".into()));
    }
    let roll = one(ModeKind::Roll, 1)[0];
    assert!(rel(roll.eigenvalue.re, -4.87) < 0.1 && roll.eigenvalue.im == 0.0);
    assert_eq!(roll.dominant, vec!["p".to_string(), "beta".to_string()]);
    let dr = one(ModeKind::DutchRoll, 1)[0];
    assert!(rel(dr.eigenvalue.re, 1.37) < 0.1 && rel(dr.eigenvalue.im, 0.76) < 0.1);
    for s in ["beta", "p", "r", "phi"] {
        assert!(dr.dominant.contains(&s.to_string()), "{:?}", dr.dominant);
    }
    let sp_ = one(ModeKind::Spiral, 1)[0];
    assert!(rel(sp_.eigenvalue.re, -0.0272) < 0.1, "{}", sp_.eigenvalue);
    assert_eq!(sp_.dominant, vec!["r".to_string(), "phi".to_string()]);
    let ph = one(ModeKind::Phugoid, 1)[0];
    assert!(
        ph.pair && ph.eigenvalue.re.abs() < 1e-3,
        "{}",
        ph.eigenvalue
    );
    assert!(ph.dominant.contains(&"theta".into()) && ph.dominant.contains(&"h".into()));
    let ve = one(ModeKind::Velocity, 1)[0];
    assert!(ve.eigenvalue.im == 0.0 && ve.eigenvalue.re < 0.0 && ve.eigenvalue.re > -0.01);
    assert_eq!(ve.dominant, vec!["V".to_string()]);
    // Table 4.3's decoupling: no lateral state in a longitudinal mode and vice versa (1e-3 of
    // the column's largest entry; the thesis's cut is about the same).
    let lon = ["V", "alpha", "q", "theta", "h"];
    for md in &ma.modes {
        let is_lon = matches!(
            md.kind,
            ModeKind::Velocity | ModeKind::ShortPeriod | ModeKind::Phugoid
        );
        let max = md.participation.iter().copied().fold(0.0, f64::max);
        for (s, v) in ma.states.iter().zip(&md.participation) {
            if lon.contains(&s.as_str()) != is_lon {
                assert!(*v < 1e-3 * max, "{:?}: {s} = {v}", md.kind);
            }
        }
    }
}

/// The bridge names what is wrong with a vehicle block.
#[test]
fn vehicle_errors_name_the_key() {
    let sp = spec();
    let v = sp.vehicle.clone().unwrap();
    let drop = |key: &str| {
        let mut w = v.clone();
        w.values.retain(|(k, _)| k != key);
        vehicle::vehicle_data(&w, sp.units)
    };
    let set = |key: &str, m: DMatrix<f64>| {
        let mut w = v.clone();
        w.values.retain(|(k, _)| k != key);
        w.values.push((key.to_string(), m));
        vehicle::vehicle_data(&w, sp.units)
    };
    assert!(vehicle::vehicle_data(&v, sp.units).is_ok());
    let e = drop("inertia.Iyy").unwrap_err();
    assert!(
        matches!(&e, VehicleError::Missing { key, .. } if key == "inertia.Iyy"),
        "{e}"
    );
    let e = set("allocation", DMatrix::zeros(4, 4)).unwrap_err();
    assert!(
        e.to_string().contains("allocation") && e.to_string().contains("4x5"),
        "{e}"
    );
    let e = set("aero.M_alfa", DMatrix::zeros(1, 1)).unwrap_err();
    assert!(e.to_string().contains("aero.M_alfa"), "{e}");
    let e = set("aero.Z_0", DMatrix::zeros(1, 1)).unwrap_err();
    assert!(e.to_string().contains("anchored"), "{e}");
    let e = set("inertia.Iyz", DMatrix::zeros(1, 1)).unwrap_err();
    assert!(e.to_string().contains("inertia.Iyz"), "{e}");
    let e = set("trim.q", DMatrix::from_element(1, 1, 0.01)).unwrap_err();
    assert!(e.to_string().contains("trim.q"), "{e}");
    let e = set("mass", DMatrix::zeros(2, 1)).unwrap_err();
    assert!(
        e.to_string().contains("mass") && e.to_string().contains("scalar"),
        "{e}"
    );
    // A flight condition the atmosphere contradicts.
    let mut s2 = sp.clone();
    let w = s2.vehicle.as_mut().unwrap();
    w.values.retain(|(k, _)| k != "condition.mach");
    w.values
        .push(("condition.mach".into(), DMatrix::from_element(1, 1, 5.0)));
    let e = vehicle::ghv_model(&s2).unwrap_err();
    assert!(e.to_string().contains("condition.mach"), "{e}");
    let mut s3 = sp.clone();
    s3.vehicle = None;
    assert!(matches!(
        vehicle::ghv_plant(&s3),
        Err(VehicleError::NoVehicle)
    ));
}

/// RK4 at the engine's hold (1 ms), inputs held: what the scenario engine will do.
fn fly_open_loop(p: &hac_ghv::GhvPlant, u: &[f64], t_end: f64) -> Vec<Vec<f64>> {
    let n = p.state_len();
    let dt = 1e-3;
    let mut x = p.initial_state();
    let mut out = vec![x.clone()];
    let f = |x: &[f64]| {
        let mut d = vec![0.0; n];
        p.derivative(x, u, &mut d);
        d
    };
    let add = |x: &[f64], k: &[f64], h: f64| -> Vec<f64> {
        x.iter().zip(k).map(|(a, b)| a + h * b).collect()
    };
    for _ in 0..(t_end / dt).round() as usize {
        let k1 = f(&x);
        let k2 = f(&add(&x, &k1, dt / 2.0));
        let k3 = f(&add(&x, &k2, dt / 2.0));
        let k4 = f(&add(&x, &k3, dt));
        for i in 0..n {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out.push(x.clone());
    }
    out
}

/// Flown open loop from trim the model stays at trim (the unstable short period, +1.96 1/s,
/// grows the 1e-10-level trim residual by e^4 in 2 s: still far below 1e-6 rad). The CG case
/// moves the moment of the force's change from trim only (Sec. 4.6: the cases act as Lambda and
/// Psi of (1.8)), so it leaves the trim an equilibrium but makes the short period much faster
/// (+8.3 1/s): a 0.01 deg alpha perturbation grows far more in 0.5 s than nominally.
#[test]
fn open_loop_flight_holds_trim_and_the_cg_case_destabilises_the_short_period() {
    let p = plant();
    let tr = fly_open_loop(&p, &[0.0; 4], 2.0);
    let x0 = &tr[0];
    for x in &tr {
        assert!((x[state::ALPHA] - x0[state::ALPHA]).abs() < 1e-6);
        assert!((x[state::BETA] - x0[state::BETA]).abs() < 1e-6);
        assert!((x[state::V] - x0[state::V]).abs() < 1e-3);
    }
    let mut pc = p.clone();
    pc.apply(&physical(None, Some(0.7), None, None)).unwrap();
    let tr = fly_open_loop(&pc, &[0.0; 4], 0.5);
    assert!(
        tr.iter()
            .all(|x| (x[state::ALPHA] - x0[state::ALPHA]).abs() < 1e-6),
        "the CG case moved the trim"
    );
    // Explicit midpoint steps of 1 ms: accurate enough for a growth ratio of ~24.
    let kick = |pl: &hac_ghv::GhvPlant| {
        let x0 = pl.initial_state();
        let mut y = x0.clone();
        y[state::ALPHA] += 0.01 * DEG;
        let n = pl.state_len();
        let dt = 1e-3;
        let f = |x: &[f64]| {
            let mut d = vec![0.0; n];
            pl.derivative(x, &[0.0; 4], &mut d);
            d
        };
        for _ in 0..500 {
            let k1 = f(&y);
            let mid: Vec<f64> = y.iter().zip(&k1).map(|(a, b)| a + dt / 2.0 * b).collect();
            let k2 = f(&mid);
            for (yi, ki) in y.iter_mut().zip(&k2) {
                *yi += dt * ki;
            }
        }
        (y[state::ALPHA] - x0[state::ALPHA]).abs()
    };
    let (grow_nominal, grow_cg) = (kick(&p), kick(&pc));
    // e^{8.3 * 0.5} / e^{1.96 * 0.5} ~ 24: ask for 5.
    assert!(
        grow_cg > 5.0 * grow_nominal,
        "nominal {grow_nominal:e}, CG {grow_cg:e}"
    );
    // Full elevator (command beyond the limit): the aerodynamics sees at most 30 deg. The
    // position state itself may overshoot within one RK4 step (the integrator is held only where
    // a stage finds it at the limit): by at most rate limit x step = 0.1 deg.
    let tr = fly_open_loop(&p, &[0.0, 1.0, 0.0, 0.0], 0.5);
    let pos = hac_ghv::plant::SURFACE_POS;
    let lim = 30.0 * DEG;
    assert!(tr.iter().all(|x| p.effective_u(x)[1] <= lim + 1e-12));
    assert!(tr
        .iter()
        .all(|x| x[pos] <= lim + 0.1 * DEG && x[pos + 1] <= lim + 0.1 * DEG));
    assert!((p.effective_u(tr.last().unwrap())[1] - lim).abs() < 1e-12);
}
