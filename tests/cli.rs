//! `hac check` as a user runs it: exit codes, JSON, and located errors after breaking edits of the
//! shipped specs (a deleted bracket, an unknown name, a matrix with a row removed).

mod common;

use common::hac;

#[test]
fn check_json_reports_the_ghv_dimensions() {
    let (code, out, err) = hac(&["check", "--json", "specs/ghv.spec"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let subs = v["subsystems"].as_array().unwrap();
    let dims = |name: &str| subs.iter().find(|s| s["name"] == name).unwrap()["dims"].clone();
    assert_eq!(
        dims("velocity"),
        serde_json::json!({"n_p": 1, "m": 1, "l": 1, "n_e": 1, "n": 2, "p": 2, "n_g": null, "p_g": null, "n_eg": null})
    );
    assert_eq!(
        dims("longitudinal"),
        serde_json::json!({"n_p": 2, "m": 1, "l": 1, "n_e": 1, "n": 3, "p": 2, "n_g": 2, "p_g": 1, "n_eg": 1})
    );
    assert_eq!(
        dims("lateral"),
        serde_json::json!({"n_p": 3, "m": 2, "l": 2, "n_e": 1, "n": 4, "p": 3, "n_g": 2, "p_g": 1, "n_eg": 1})
    );
}

#[test]
fn check_text_for_all_shipped_specs() {
    let (code, out, err) = hac(&[
        "check",
        "specs/pendulum.spec",
        "specs/b747.spec",
        "specs/ghv.spec",
    ]);
    assert_eq!(code, 0, "{err}");
    for s in ["pendulum", "b747", "ghv"] {
        assert!(out.contains(&format!("specs/{s}.spec: ok")), "{out}");
    }
    assert!(
        out.contains("n_p 2  m 1  l 1  n_e 1  n 3  p 2  n_g 2  p_g 1"),
        "{out}"
    );
}

/// Breaks a copy of a shipped spec by replacing the first `needle` with `with`; returns the
/// 1-based line of the edit and hac's exit code and stderr.
fn broken(spec: &str, needle: &str, with: &str) -> (usize, i32, String) {
    let src = std::fs::read_to_string(format!("{}/specs/{spec}.spec", env!("CARGO_MANIFEST_DIR")))
        .unwrap();
    let at = src
        .find(needle)
        .unwrap_or_else(|| panic!("`{needle}` not in {spec}"));
    let line = src[..at].matches('\n').count() + 1;
    let dir = std::env::temp_dir().join(format!("hac-cli-{}-{spec}-{}", std::process::id(), line));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{spec}.spec"));
    std::fs::write(&path, src.replacen(needle, with, 1)).unwrap();
    let (code, _, err) = hac(&["check", path.to_str().unwrap()]);
    (line, code, err)
}

#[test]
fn broken_edits_give_exit_1_and_a_location() {
    let cases = [
        // A deleted closing bracket: reported where the matrix runs into the next statement, one
        // line further down (the help names the unclosed `[`).
        (
            "pendulum",
            "B_p  = [l*m/mu; J_t/mu]",
            "B_p  = [l*m/mu; J_t/mu",
            1,
        ),
        // An unknown name: reported on its own line.
        ("b747", "Z_alpha/v_eq", "Z_alfa/v_eq", 0),
        // A row removed from a matrix: the shape error points at the matrix.
        (
            "pendulum",
            "B_gd = [M_t*m*g*l/mu, 0;\n          m^2*g*l^2/mu, 0]",
            "B_gd = [M_t*m*g*l/mu, 0]",
            0,
        ),
    ];
    for (spec, needle, with, line_offset) in cases {
        let (line, code, err) = broken(spec, needle, with);
        assert_eq!(code, 1, "{spec}: {needle} -> {with}: {err}");
        let want = format!("{spec}.spec:{}:", line + line_offset);
        assert!(
            err.contains(&want),
            "expected a location `{want}` in:\n{err}"
        );
        if line_offset == 1 {
            assert!(
                err.contains(&format!("line {line}, column")),
                "no pointer to the open bracket:\n{err}"
            );
        }
    }
}

/// `hac check` shows each limited actuator (in the input's unit, about trim) and the robust-law
/// knobs; absolute limits are moved by the vehicle's trim (`trim.elevator` of the GHV).
#[test]
fn check_text_shows_actuators_and_robust_knobs() {
    // The shipped GHV has Table 4.4's limits on its three surfaces and the robust law in both
    // adaptive loops; the elevator's block is given dynamics here to show the model.
    let shipped =
        "actuator elevator { min = -30 deg  max = 30 deg  absolute = true  rate = 100 deg/s }";
    let src =
        std::fs::read_to_string(format!("{}/specs/ghv.spec", env!("CARGO_MANIFEST_DIR"))).unwrap();
    assert!(src.contains(shipped));
    let src = src.replacen(
        shipped,
        "actuator elevator { min = -30 deg  max = 30 deg  absolute = true  \
         rate = 100 deg/s  bandwidth = 150 rad/s  damping = 0.7 }",
        1,
    );
    let dir = std::env::temp_dir().join(format!("hac-cli-{}-actuators", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ghv.spec");
    std::fs::write(&path, src).unwrap();
    let (code, out, err) = hac(&["check", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    for line in [
        "    robust    projection off, saturation none\n",
        "    robust    projection auto (tolerance 0.1), saturation freeze, anti-windup auto, |Lambda_ii| in [0.2, 1]\n",
        "    actuator  elevator [-30, 30] deg about trim, rate 100 deg/s, second order 150 rad/s damping 0.7\n",
    ] {
        assert!(out.contains(line), "no `{line}` in:\n{out}");
    }
    assert!(
        out.contains("    actuator  rudder [-30, 30] deg about trim, rate 100 deg/s, ideal\n"),
        "{out}"
    );
    assert_eq!(out.matches("    actuator  ").count(), 3, "{out}");
    let (code, out, err) = hac(&["check", "--json", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let lon = v["subsystems"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "longitudinal")
        .unwrap();
    assert_eq!(lon["actuators"][0]["model"], "second_order");
    assert!((lon["actuators"][0]["max"].as_f64().unwrap() - 30f64.to_radians()).abs() < 1e-12);
    assert_eq!(lon["projection"], "auto");
    assert_eq!(lon["saturation"], "freeze");
    assert_eq!(lon["lambda_range"], serde_json::json!([0.2, 1.0]));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn missing_file_is_an_error_not_a_panic() {
    let (code, _, err) = hac(&["check", "specs/does-not-exist.spec"]);
    assert_eq!(code, 1);
    assert!(err.contains("cannot read spec"), "{err}");
}

#[test]
fn synth_json_gives_the_ghv_velocity_gain_and_holding_certificates() {
    let (code, out, err) = hac(&["synth", "--json", "specs/ghv.spec"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let subs = v["subsystems"].as_array().unwrap();
    assert_eq!(subs.len(), 3);
    let vel = subs.iter().find(|s| s["name"] == "velocity").unwrap();
    // Appendix A.1.2: K_x = [-1.0184, 0.3162]^T (printed to 4-5 digits).
    let kx = &vel["inner"]["Kx"];
    assert!(
        (kx[0][0].as_f64().unwrap() + 1.0184).abs() < 1e-3 * 1.0184,
        "{kx}"
    );
    assert!(
        (kx[1][0].as_f64().unwrap() - 0.3162).abs() < 1e-3 * 0.3162,
        "{kx}"
    );
    for s in subs {
        assert_eq!(s["certificate"]["holds"], true, "{}", s["name"]);
        assert!(s["certificate"]["checks"].as_array().unwrap().len() > 10);
        assert!(
            s["margins"]["state_feedback"][0]["pm_deg"]
                .as_f64()
                .unwrap()
                > 30.0
        );
    }
}

#[test]
fn synth_rejects_an_unstable_zero_by_name_at_the_subsystem() {
    let dir = std::env::temp_dir().join(format!("hac-cli-synth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("nmp.spec");
    std::fs::write(
        &path,
        "# G(s) = (s - 1)/((s + 1)(s + 2))\nsubsystem nmp {\n  states inner [x1, x2]  inputs [u]\n  A_p = [0, 1; -2, -3]  B_p = [0; 1]  C_p = [-1, 1]  C_pz = [-1, 1]\n  design { rate = 100 Hz  uncertainty { sign_Lambda = [1]  Psi_max = 1 }  inner { Q = 1  R = 1  Gamma = 1 } }\n}\n",
    )
    .unwrap();
    let (code, _, err) = hac(&["synth", path.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("nmp.spec:2:11"), "{err}");
    assert!(
        err.contains("Assumption 1'D: transmission zero at +1.0"),
        "{err}"
    );
}

/// An `f32` target is followed by the spec's own scenarios flown in `f32` (`hac::single`): a
/// note per scenario, a co-simulated vehicle's scenarios named as not flown (the JSBSim 747),
/// and no warning where every scenario is within 1e-3 (both specs here; the GHV's adaptive
/// flights missed until the wide error integral and Theta's carry, tests/f32_flights.rs; the
/// warning itself is checked in `hac::single`'s tests).
#[test]
fn f32_targets_report_the_scenarios_in_single_precision() {
    let dir = std::env::temp_dir().join(format!("hac-cli-gen-f32-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, _, err) = hac(&[
        "gen",
        "--target",
        "c-f32",
        "specs/b747-jsbsim.spec",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("note: single precision, scenario `outer`: u within")
            && err.contains("scenario `jsbsim_inner` not flown (vehicle jsbsim is co-simulated)")
            && !err.contains("warning"),
        "{err}"
    );
    let (code, out, err) = hac(&["gen", "--target", "rust-f32", "specs/ghv.spec"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("pub mod lateral"), "{out}");
    assert!(
        err.matches("note: single precision, scenario `").count() == 10
            && err.contains("note: single precision, scenario `turn_roll_limited`: u within")
            && !err.contains("warning"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `hac gen --target c` writes the two files the library emits; an unknown target lists the
/// targets; flags that do not apply to the target are refused by name.
#[test]
fn gen_targets() {
    let dir = std::env::temp_dir().join(format!("hac-cli-gen-c-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, out, err) = hac(&["gen", "--target", "c", "specs/b747.spec", "--out", d]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("b747.h") && out.contains("b747.c"), "{out}");
    let files = hac_codegen::emit::c_files(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/b747.spec"),
        None,
    )
    .unwrap();
    // The header names the spec as the user wrote it; the data and the code are the same.
    let strip = |s: &str| s.lines().skip(1).collect::<Vec<_>>().join("\n");
    let written = std::fs::read_to_string(dir.join("b747.c")).unwrap();
    assert_eq!(strip(&written), strip(&files.source));
    let with_prefix = |p: &str| {
        hac(&[
            "gen",
            "--target",
            "c",
            "specs/b747.spec",
            "--out",
            d,
            "--prefix",
            p,
        ])
    };
    let (code, _, err) = with_prefix("fc");
    assert_eq!(code, 0, "{err}");
    assert!(std::fs::read_to_string(dir.join("fc.h"))
        .unwrap()
        .contains("fc_longitudinal_step("));
    let (code, _, err) = hac(&["gen", "--target", "fortran", "specs/b747.spec"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("possible values: rust, rust-f32, c, c-f32, fmu"),
        "{err}"
    );
    let (code, _, err) = hac(&["gen", "--target", "c", "--simulation", "specs/ghv.spec"]);
    assert_ne!(code, 0);
    assert!(err.contains("`--simulation` is Rust only"), "{err}");
    let (code, _, err) = hac(&["gen", "--prefix", "x", "specs/b747.spec"]);
    assert_ne!(code, 0);
    assert!(err.contains("needs `--target c` or `fmu`"), "{err}");
    let (code, _, err) = with_prefix("9x");
    assert_ne!(code, 0);
    assert!(err.contains("C prefix `9x`"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
