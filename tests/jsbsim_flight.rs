//! `vehicle jsbsim` (issue 17 item 2): the shipped imports' `model = nonlinear` scenarios fly
//! the aircraft in JSBSim itself (the official Python package, 1.3.3, from the venv
//! `./hac.sh setup` makes), in lockstep with the controller.
//!
//! What is asserted, and why it could fail:
//! - the same flight twice gives the same trace bit for bit (a fresh FDM per flight, no pacing);
//! - the trim holds: with no command the design states stay at their trim (a wrong trim value
//!   written back, or a property read in the wrong unit, moves them at once);
//! - the sign and size of the elevator's effect on pitch rate in the first 50 ms match the
//!   linearisation in the spec (B_p, per unit of command): wrong scaling or sign of the command
//!   fails it;
//! - the designed loops track in JSBSim as the linear model predicts (rms pitch-rate error within
//!   15 % of the linear model's; measured 0.271 vs 0.254 deg/s for the B747, 0.122 vs 0.121 for
//!   the c172p), and under the uncertainty at the command input the adaptive law tracks better
//!   than the baseline (B747: 0.263 vs 0.360 deg/s);
//! - the physical copy of the aircraft (for `surface_effectiveness` and `cg_shift_aft`) flies
//!   like the stock one until the event, then moves the CG by exactly the shift asked;
//! - a 500 ft altitude step that saturates the B747's elevator flies with the robust law and the
//!   whole loop `X_D = auto` now takes (6 dB), and departs with the fragile smallest-`P_g` one;
//! - mistakes in the block are located spec errors before JSBSim runs, and JSBSim's own refusals
//!   (no such aircraft, no such property) name the cause.

mod common;

use common::{hac, load, root, window};
use hac::dsl::spec::Spec;
use hac::jsbsim::vehicle::{Config, JsbsimPlant};
use hac::runtime::sim::Plant;

fn rms_q_error(fl: &hac::sim::Flight) -> f64 {
    window(fl, 10.0, 60.0, |g| g("q") - g("cmd_q")).0
}

#[test]
fn the_same_flight_twice_is_identical_bit_for_bit() {
    let (spec, design) = load("b747-jsbsim.spec");
    let mut sc = spec.scenario("jsbsim_uncertain_adaptive").unwrap().clone();
    sc.duration = 15.0;
    let a = hac::sim::fly(&spec, &design, &sc, 1).unwrap();
    let b = hac::sim::fly(&spec, &design, &sc, 1).unwrap();
    assert!(a.outcome.completed, "{:?}", a.outcome);
    assert_eq!(a.trace.columns.len(), b.trace.columns.len());
    let same = a
        .trace
        .data
        .iter()
        .zip(&b.trace.data)
        .all(|(x, y)| x.to_bits() == y.to_bits());
    assert!(same && a.trace.data.len() == b.trace.data.len());
}

fn plant(spec: &Spec) -> JsbsimPlant {
    let dt = hac::vehicle::sample(spec);
    JsbsimPlant::new(spec, Config::of(spec).unwrap(), dt, false).unwrap()
}

/// The B747 spec with the CG and the elevator's position logged.
fn logging_cg() -> Spec {
    let text = std::fs::read_to_string(root().join("specs/b747-jsbsim.spec")).unwrap();
    let text = text.replace(
        "log { vc = \"velocities/vc-kts\"",
        "log { cg = \"inertia/cg-x-in\"  weight = \"inertia/weight-lbs\"  vc = \"velocities/vc-kts\"",
    );
    hac::dsl::compile("b747-cg.spec", &text).unwrap()
}

/// The physical copy of the aircraft (a gain and an offset after each surface, a point mass
/// taken from the empty weight) flies like the stock aircraft until an event changes it; then
/// the CG moves aft by exactly the shift asked, the weight stays, and the elevator's deflection
/// halves; a jammed elevator holds its angle, and released follows its effectiveness.
#[test]
fn the_physical_copy_flies_as_the_aircraft_until_the_event_changes_it() {
    use hac::runtime::sim::PlantEvent;
    let spec = logging_cg();
    let dt = hac::vehicle::sample(&spec);
    let config = Config::of(&spec).unwrap();
    let at = |n: &str| config.states.iter().position(|b| b.name == n).unwrap();
    let (cg, weight, epos) = (at("cg"), at("weight"), at("elevator_rad"));
    let mut stock = JsbsimPlant::new(&spec, config.clone(), dt, false).unwrap();
    let mut copy = JsbsimPlant::new(&spec, config.clone(), dt, true).unwrap();
    let (mut xs, mut xc) = (stock.initial_state(), copy.initial_state());
    let mut worst = 0.0_f64;
    for k in 0..2000 {
        let u = [0.05 * (k as f64 * 0.005).sin()];
        stock.advance(&mut xs, &u, dt).unwrap();
        copy.advance(&mut xc, &u, dt).unwrap();
        let q = at("q");
        worst = worst.max((xs[q] - xc[q]).abs());
    }
    // Measured 1e-14 deg/s over 2 s: the point mass changes the inertia by W r^2 about a CG it
    // does not move, which is rounding here.
    assert!(worst < 1e-9, "q differs by {worst:e} rad/s");
    let (w0, cg0, e0) = (xc[weight], xc[cg], xc[epos]);
    copy.apply(&PlantEvent::Physical(vec![
        ("surface_effectiveness".into(), 0.5),
        ("cg_shift_aft".into(), 20.0 / 12.0), // ft: the spec's base length
    ]))
    .unwrap();
    copy.advance(&mut xc, &[0.0], dt).unwrap();
    assert!((xc[cg] - cg0 - 20.0).abs() < 1e-6, "CG {cg0} -> {}", xc[cg]);
    assert!(
        (xc[weight] - w0).abs() < 1e-6 * w0,
        "weight {w0} -> {}",
        xc[weight]
    );
    // With no command, the deflection is half the trim deflection (the summed command is the
    // trim's; the gain acts after the surface's map).
    let e_trim = copy.initial_state()[epos];
    assert!(
        (xc[epos] - 0.5 * e_trim).abs() < 1e-12,
        "elevator {e0} -> {}, trim {e_trim}",
        xc[epos]
    );
    let err = copy
        .apply(&PlantEvent::Physical(vec![(
            "roll_moment_scale".into(),
            0.5,
        )]))
        .unwrap_err();
    assert!(err.0.contains("roll_moment_scale"), "{err}");
    // A jammed elevator holds its angle whatever the command, and the effectiveness set while
    // it is jammed leaves it there; released, it follows the command through that
    // effectiveness (here 0.25 of the trim deflection, with no command).
    let stuck = e_trim + 0.01;
    copy.apply(&PlantEvent::Physical(vec![("elevator_jam".into(), stuck)]))
        .unwrap();
    for u in [0.0, 0.1, -0.1] {
        copy.advance(&mut xc, &[u], dt).unwrap();
        assert_eq!(xc[epos], stuck, "jammed elevator moved under u = {u}");
    }
    copy.apply(&PlantEvent::Physical(vec![(
        "elevator_effectiveness".into(),
        0.25,
    )]))
    .unwrap();
    copy.advance(&mut xc, &[0.1], dt).unwrap();
    assert_eq!(xc[epos], stuck);
    copy.apply(&PlantEvent::Physical(vec![("surface_release".into(), 1.0)]))
        .unwrap();
    copy.advance(&mut xc, &[0.0], dt).unwrap();
    assert!(
        (xc[epos] - 0.25 * e_trim).abs() < 1e-12,
        "released elevator {} against {}",
        xc[epos],
        0.25 * e_trim
    );
}

/// Trim hold and the elevator's first effect, against the spec's own linearisation.
#[test]
fn the_trim_holds_and_the_elevator_acts_as_linearised() {
    for name in ["b747-jsbsim.spec", "c172p-jsbsim.spec"] {
        let (spec, _) = load(name);
        let dt = hac::vehicle::sample(&spec);
        let b_q = spec.subsystems[0].plant.b_p[(1, 0)];
        let mut p = plant(&spec);
        let mut x = p.initial_state();
        let (mut xp, mut xg) = ([0.0; 2], [0.0; 2]);
        p.design_states(&x, 0, &mut xp, &mut xg);
        assert_eq!(xp, [0.0; 2], "{name}: the run starts at the trim");
        for _ in 0..1000 {
            p.advance(&mut x, &[0.0], dt).unwrap();
        }
        p.design_states(&x, 0, &mut xp, &mut xg);
        // One second at trim: alpha and q stay within 1e-3 deg(/s), h within 0.01 ft (JSBSim's
        // trim is to 1e-9 or so; the Earth's curvature pitches the path by V/R, 2e-3 deg/s, and
        // a straight path rises above the ground by V^2 t^2 / 2R: 0.011 ft for the 747).
        assert!(
            xp.iter().all(|v| v.abs() < 1e-3_f64.to_radians()),
            "{name}: {xp:?}"
        );
        assert!(xg[1].abs() < 0.05, "{name}: h moved {} ft", xg[1]);
        // A step of 0.05 units: after 50 ms, q has moved by about B_q * 0.05 * t (the short
        // period has barely responded; within 20 %).
        let q0 = xp[1];
        let u = 0.05;
        for _ in 0..50 {
            p.advance(&mut x, &[u], dt).unwrap();
        }
        p.design_states(&x, 0, &mut xp, &mut xg);
        let want = b_q * u * 0.05;
        let got = xp[1] - q0;
        assert!(
            (got - want).abs() < 0.2 * want.abs(),
            "{name}: q moved {got:e} rad/s, the linearisation says {want:e}"
        );
    }
}

#[test]
fn the_designed_loops_track_in_jsbsim_as_on_the_linear_model() {
    for (name, ratio_max) in [("b747-jsbsim.spec", 1.15), ("c172p-jsbsim.spec", 1.15)] {
        let (spec, design) = load(name);
        let fly = |s: &str| {
            let f = hac::sim::fly(&spec, &design, spec.scenario(s).unwrap(), 10).unwrap();
            assert!(f.outcome.completed, "{name} {s}: {:?}", f.outcome);
            f
        };
        let linear = rms_q_error(&fly("inner"));
        let jsbsim = rms_q_error(&fly("jsbsim_inner"));
        assert!(
            jsbsim < ratio_max * linear,
            "{name}: rms q error {jsbsim} in JSBSim, {linear} on the linear model"
        );
        if name.starts_with("b747") {
            let base = rms_q_error(&fly("jsbsim_uncertain_baseline"));
            let adaptive = rms_q_error(&fly("jsbsim_uncertain_adaptive"));
            assert!(
                adaptive < 0.8 * base,
                "{name}: adaptive {adaptive}, baseline {base}"
            );
            // The aircraft itself changed (half elevator, CG 5 % MAC aft): measured 0.326
            // baseline, 0.279 adaptive.
            let base = rms_q_error(&fly("jsbsim_physical_baseline"));
            let adaptive = rms_q_error(&fly("jsbsim_physical_adaptive"));
            assert!(
                adaptive < 0.9 * base,
                "{name} physical: adaptive {adaptive}, baseline {base}"
            );
        }
    }
}

/// The lateral import's heading step in JSBSim: as on the linear model (rms heading error 1.506
/// against 1.506 deg over 10-120 s, measured), the heading reaches 5 deg, and the trace starts at
/// a heading of 0, not JSBSim's 2 pi (angles are read within half a turn).
#[test]
fn the_heading_step_flies_in_jsbsim_as_on_the_linear_model() {
    let (spec, design) = load("b747-jsbsim-lateral.spec");
    let rms = |name: &str| {
        let f = hac::sim::fly(&spec, &design, spec.scenario(name).unwrap(), 10).unwrap();
        assert!(f.outcome.completed, "{name}: {:?}", f.outcome);
        let psi = f.trace.column("psi").unwrap();
        assert_eq!(psi[0], 0.0, "{name}");
        assert!(
            (psi.last().unwrap().to_degrees() - 5.0).abs() < 0.05,
            "{name}: heading {}",
            psi.last().unwrap().to_degrees()
        );
        window(&f, 10.0, 120.0, |g| g("psi") - g("cmd_psi")).0
    };
    let (linear, jsbsim) = (rms("outer"), rms("jsbsim_outer"));
    assert!(
        (jsbsim - linear).abs() < 0.02 * linear,
        "{jsbsim} vs {linear}"
    );
}

/// The altitude step reaches 100 ft in JSBSim (the outer loop closed on the aircraft).
#[test]
fn the_altitude_step_is_held_in_jsbsim() {
    let (spec, design) = load("b747-jsbsim.spec");
    let f = hac::sim::fly(&spec, &design, spec.scenario("jsbsim_outer").unwrap(), 10).unwrap();
    assert!(f.outcome.completed, "{:?}", f.outcome);
    let h = f.trace.column("h").unwrap();
    let dh = h.last().unwrap() - h[0];
    assert!((dh - 100.0).abs() < 2.0, "h moved {dh} ft");
}

fn with_vehicle(block: &str) -> String {
    let text = std::fs::read_to_string(root().join("specs/b747-jsbsim.spec")).unwrap();
    let at = text.find("vehicle jsbsim {").unwrap();
    let end = at + text[at..].find("\n}\n").unwrap() + 3;
    format!("{}{block}\n{}", &text[..at], &text[end..])
}

fn check_text(name: &str, text: &str) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("hac-jsbsim-flight-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let (code, out, err) = hac(&["check", path.to_str().unwrap()]);
    (code, format!("{out}{err}"))
}

const GOOD: &str = r#"vehicle jsbsim {
  aircraft = "B747"
  altitude = 20000 ft
  speed = 300 kt
  properties {
    alpha = "aero/alpha-rad"
    q = "velocities/q-rad_sec"
    theta = "attitude/theta-rad"
    h = "position/h-sl-ft"
    elevator = "fcs/elevator-cmd-norm"
  }
}"#;

#[test]
fn mistakes_in_the_block_are_located_errors() {
    let (code, out) = check_text("good.spec", &with_vehicle(GOOD));
    assert_eq!(code, 0, "{out}");
    let cases: [(&str, &str, &str); 8] = [
        ("kind", "vehicle jsbsm {", "unknown vehicle kind `jsbsm`"),
        (
            "missing",
            "    h = \"position/h-sl-ft\"\n",
            "`properties.h` is missing",
        ),
        (
            "suffix",
            "\"position/h-sl-ft\"",
            "its unit cannot be told from its name",
        ),
        ("dimension", "\"position/h-sl-ft\"", "has dimension"),
        ("both", "speed = 300 kt", "and `speed` are both given"),
        ("typo", "speed = 300 kt", "did you mean `speed`?"),
        (
            "number",
            "aircraft = \"B747\"",
            "`aircraft` must be a string",
        ),
        ("steps", "speed = 300 kt", "a whole number from 1 to 1000"),
    ];
    for (what, find, want) in cases {
        let replace = match what {
            "kind" => "vehicle jsbsm {".to_string(),
            "missing" => String::new(),
            "suffix" => "\"position/h-sl\"".into(),
            "dimension" => "\"aero/alpha-rad\"".into(),
            "both" => "speed = 300 kt  mach = 0.65".into(),
            "typo" => "sped = 300 kt".into(),
            "number" => "aircraft = 747".into(),
            _ => "speed = 300 kt  steps = 2.5".into(),
        };
        let block = if what == "kind" {
            GOOD.replace("vehicle jsbsim {", &replace)
        } else {
            GOOD.replacen(find, &replace, 1)
        };
        let (code, out) = check_text(&format!("{what}.spec"), &with_vehicle(&block));
        assert_ne!(code, 0, "{what}: accepted\n{out}");
        assert!(out.contains(want), "{what}: {out}");
        // Located: file:line:col of the key (or of the block's name).
        assert!(
            out.contains(&format!("{what}.spec:")),
            "{what}: not located: {out}"
        );
    }
    // A string where a number is meant, outside a vehicle block.
    let text = with_vehicle(GOOD).replace("rate = 1000 Hz", "rate = \"fast\"");
    let (code, out) = check_text("string.spec", &text);
    assert_ne!(code, 0);
    assert!(out.contains("`rate` takes a number, not a string"), "{out}");
    // The GHV's physical cases are not a JSBSim aircraft's.
    let text = with_vehicle(GOOD).replace(
        "at 10 s: uncertainty { Lambda = 0.5",
        "at 10 s: uncertainty { surface_effectiveness = 0.5  Lambda = 0.5",
    );
    let (code, out) = check_text("physical.spec", &text);
    assert_ne!(code, 0);
    assert!(out.contains("surface_effectiveness"), "{out}");
    // A physical case a JSBSim aircraft has no model of (the GHV's), located at its key, with
    // what the aircraft has.
    let text = with_vehicle(GOOD).replace(
        "uncertainty { surface_effectiveness = 0.5 ",
        "uncertainty { roll_moment_scale = 0.5 ",
    );
    let (code, out) = check_text("roll.spec", &text);
    assert_ne!(code, 0);
    let at = text.find("roll_moment_scale").unwrap();
    let line = text[..at].lines().count();
    assert!(
        out.contains("vehicle jsbsim has no physical parameter `roll_moment_scale`")
            && out.contains("`surface_effectiveness` (factor")
            && out.contains(&format!("roll.spec:{line}:")),
        "{out}"
    );
    // A physical change of the wrong dimension, located at its value.
    let text = with_vehicle(GOOD).replace(
        "uncertainty { surface_effectiveness = 0.5 ",
        "uncertainty { surface_effectiveness = 0.5 s ",
    );
    let (code, out) = check_text("dim.spec", &text);
    assert_ne!(code, 0);
    assert!(
        out.contains("`surface_effectiveness` must be dimensionless"),
        "{out}"
    );
    // A co-simulated kind has no generated simulation: a JSBSim spec says so and names the
    // kinds that have one, instead of misreading its block as another kind's data.
    let (code, _, err) = hac(&["gen", "--simulation", "specs/b747-jsbsim.spec"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("vehicle jsbsim has no generated simulation (kinds that have one: ghv)"),
        "{err}"
    );
}

#[test]
fn jsbsims_refusals_name_the_cause() {
    let fly = |block: &str, file: &str| {
        let dir = std::env::temp_dir().join(format!("hac-jsbsim-refusal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(file);
        std::fs::write(&path, with_vehicle(block)).unwrap();
        let out = dir.join("out");
        let (code, o, e) = hac(&[
            "sim",
            path.to_str().unwrap(),
            "-s",
            "jsbsim_inner",
            "--out",
            out.to_str().unwrap(),
        ]);
        (code, format!("{o}{e}"))
    };
    let (code, out) = fly(&GOOD.replace("\"B747\"", "\"B7470\""), "aircraft.spec");
    assert_ne!(code, 0);
    assert!(
        out.contains("JSBSim has no aircraft `B7470`") && out.contains("B747"),
        "{out}"
    );
    let (code, out) = fly(
        &GOOD.replace("velocities/q-rad_sec", "velocities/qq-rad_sec"),
        "property.spec",
    );
    assert_ne!(code, 0);
    assert!(
        out.contains("B747 has no property velocities/qq-rad_sec"),
        "{out}"
    );
    // Located at the key that names it.
    let text = with_vehicle(&GOOD.replace("velocities/q-rad_sec", "velocities/qq-rad_sec"));
    let line = 1 + text
        .lines()
        .position(|l| l.contains("velocities/qq-rad_sec"))
        .unwrap();
    assert!(
        out.contains(&format!("`properties.q` (line {line}, column 5)")),
        "{out}"
    );
}

/// NaN from JSBSim is not masked: a non-finite command makes JSBSim's state NaN within two
/// frames, and the plant hands it on (the engine then ends the run as a divergence, "plant state
/// ... is not finite"). And without JSBSim a JSBSim flight fails with one line naming the setup.
#[test]
fn nan_from_jsbsim_reaches_the_state_and_a_missing_jsbsim_names_the_setup() {
    let (spec, _) = load("b747-jsbsim.spec");
    let dt = hac::vehicle::sample(&spec);
    let mut p = plant(&spec);
    let mut x = p.initial_state();
    let q = Config::of(&spec)
        .unwrap()
        .states
        .iter()
        .position(|b| b.name == "q")
        .unwrap();
    for _ in 0..3 {
        p.advance(&mut x, &[f64::NAN], dt).unwrap();
    }
    assert!(x[q].is_nan(), "q = {}", x[q]);

    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hac"))
        .args([
            "sim",
            "specs/b747-jsbsim.spec",
            "-s",
            "jsbsim_inner",
            "--out",
        ])
        .arg(std::env::temp_dir().join(format!("hac-nojsbsim-{}", std::process::id())))
        .env("HAC_JSBSIM_PYTHON", "/nonexistent/python")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("JSBSim is not available") && err.contains("./hac.sh setup"),
        "{err}"
    );
}

/// The B747 import, which limits the elevator command at the FCS's clip (-0.81 .. 1.19 about
/// trim) with the robust law (hedging, anti-windup), with a rate limit of 2 units/s added (40
/// deg/s of elevator, the transport elevator of specs/b747-actuators.spec; JSBSim's B747 has
/// none), and a 500 ft altitude step, which takes the elevator to its limits.
fn saturating_500_ft(x_d: &str) -> (Spec, hac::synth::Design) {
    let text = std::fs::read_to_string(root().join("specs/b747-jsbsim.spec")).unwrap();
    assert!(text.contains("actuator elevator { min = -0.8103  max = 1.1896 }"));
    assert!(text.contains("saturation = hedge  anti_windup = auto"));
    let text = text
        .replacen(
            "actuator elevator { min = -0.8103  max = 1.1896 }",
            "actuator elevator { min = -0.8103  max = 1.1896  rate = 2 s^-1 }",
            1,
        )
        .replacen("X_D = auto", x_d, 1)
        + r#"
scenario js500 "500 ft in JSBSim, saturating" {
  duration = 60 s
  model = nonlinear
  command h = step(500 ft, at = 5 s)
  bound alpha = 15 deg  bound theta = 25 deg
}
"#;
    let spec =
        hac::dsl::compile("b747-500.spec", &text).unwrap_or_else(|e| panic!("{}", e.plain()));
    let design = hac::synth::synthesize(&spec).unwrap();
    (spec, design)
}

/// The 500 ft step used to loop the aircraft (theta -88 to +81 deg), limited elevator or not:
/// the whole loop of the design then had 0.09 dB of gain margin, and the nose-down side of the
/// B747's elevator map has about 60 % of the nose-up slope, an effective Lambda it cannot take
/// (docs/jsbsim.md). With `X_D = auto` scaled to a 6 dB whole loop it flies: the elevator
/// saturates (measured: 708 samples), the altitude settles at 500 ft (overshoot 50 ft, alpha at
/// most 11.1 deg). The same flight with the smallest-`P_g` X_D given by hand (0.09 dB) departs
/// (theta beyond 25 deg at 30 s): the margin, not the saturation handling, decides it.
#[test]
fn a_saturating_500_ft_step_flies_in_jsbsim_with_a_robust_whole_loop() {
    let (spec, design) = saturating_500_ft("X_D = auto");
    let gm = design.subsystems[0].margins.hierarchical[0].gm_db;
    assert!(-gm.0 >= 6.0 && gm.1 >= 6.0, "{gm:?}");
    let f = hac::sim::fly(&spec, &design, spec.scenario("js500").unwrap(), 1).unwrap();
    assert!(f.outcome.completed, "{:?}", f.outcome);
    let (u, ucmd) = (
        f.trace.column("u_elevator").unwrap(),
        f.trace.column("ucmd_elevator").unwrap(),
    );
    let limited = u.iter().zip(&ucmd).filter(|(a, b)| a != b).count();
    assert!(
        limited > 100,
        "the elevator saturated on {limited} samples only"
    );
    let h = f.trace.column("h").unwrap();
    let dh = h.last().unwrap() - h[0];
    assert!((dh - 500.0).abs() < 10.0, "h moved {dh} ft");
    // alpha is JSBSim's, trim included (1.95 deg).
    let alpha_peak = peak_abs(&f, "alpha");
    eprintln!(
        "500 ft in JSBSim: limited {limited} samples, h moved {dh:.2} ft, peak h {:.1} ft, alpha {:.2} deg",
        h.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v)) - h[0],
        alpha_peak.to_degrees()
    );
    assert!(alpha_peak < 12f64.to_radians(), "alpha {alpha_peak} rad");

    let (spec, fragile) = saturating_500_ft("X_D = [1.6901e-5, 0; 0, 3.7083e-11]");
    let gm = fragile.subsystems[0].margins.hierarchical[0].gm_db;
    assert!(gm.1 < 1.0, "{gm:?}");
    let f = hac::sim::fly(&spec, &fragile, spec.scenario("js500").unwrap(), 1).unwrap();
    assert!(
        !f.outcome.completed,
        "the fragile whole loop flew too: {:?}",
        f.outcome
    );
}

/// The largest |value| of a column.
fn peak_abs(f: &hac::sim::Flight, col: &str) -> f64 {
    f.trace
        .column(col)
        .unwrap()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
}
