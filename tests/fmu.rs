//! The FMU target (issue 18 item 4) in FMPy, the FMI tool the Python world uses: every
//! subsystem of the three shipped specs is built by `hac gen --target fmu`, validated by FMPy's
//! own `validate_fmu` (the FMI 2.0 schema, the variables, the model structure), and simulated by
//! `fmpy.simulate_fmu` with the inputs the generic runtime controller saw flying the subsystem's
//! linear plant in closed loop (a square-wave command, an uncertainty event: Lambda = 0.6 I and
//! a Psi a quarter into the run, adaptation on, a limiter where there is one). The FMU's `u`
//! after each communication step must equal the runtime's `u` of that sample within 1e-12
//! relative to the signal's peak (expected 0: the C target is bit-identical to the runtime, and
//! the numbers cross to Python and back as round-tripping decimals). A NaN input makes
//! `fmi2DoStep` fail with `status` 1 and leaves the controller untouched.
//!
//! FMPy comes from the venv `./hac.sh setup` makes (`.venv/python`, `fmpy==0.3.32`).

mod common;

use std::path::{Path, PathBuf};

use hac::dsl::spec::Subsystem;
use hac_codegen::bridge::controller;
use hac_codegen::bridge::partition::{measure, rk4_sample};
use hac_runtime::controller::Controller;
use nalgebra::{DMatrix, DVector};

fn python() -> PathBuf {
    common::installed(".venv/python/bin/python", "FMPy in .venv/python")
}

/// One recorded closed-loop flight: inputs per sample (y_p, z_p, y_g, command) and `u`.
struct Recording {
    inputs: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    dt: f64,
}

/// The runtime controller of `sub` (limiter `limiter`, adaptation on) flying the linear plant
/// (1.6) with B_gd and the kinematics, RK4 with u held over each sample.
fn record(sub: &Subsystem, limiter: Option<&str>, seconds: f64, amplitude: f64) -> Recording {
    let d = hac::synth::synthesize_subsystem(sub).unwrap();
    let mut rt = Controller::new(controller::controller_data(sub, &d, limiter).unwrap()).unwrap();
    let pl = &sub.plant;
    let (np, m) = (pl.b_p.nrows(), pl.b_p.ncols());
    let ng = pl.outer.as_ref().map_or(0, |o| o.a_g.nrows());
    let dt = 1.0 / sub.design.rate_hz;
    let nc = rt.command_len();
    let mut x = DVector::<f64>::zeros(np + ng);
    let (mut lam, mut psi) = (DMatrix::<f64>::identity(m, m), DMatrix::<f64>::zeros(np, m));
    let steps = (seconds / dt).round() as usize;
    let mut rec = Recording {
        inputs: Vec::new(),
        u: Vec::new(),
        dt,
    };
    for k in 0..steps {
        let t = k as f64 * dt;
        if k == steps / 4 {
            lam *= 0.6;
            psi = DMatrix::from_fn(np, m, |i, j| if i == j { 0.1 } else { 0.0 });
        }
        let (y, z, yg) = measure(sub, &x);
        let c = if t < 0.5 {
            0.0
        } else if (t / 4.0).fract() < 0.5 {
            amplitude
        } else {
            -amplitude
        };
        let cmd = vec![c; nc];
        let out = rt
            .step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd)
            .unwrap();
        let mut row: Vec<f64> = y.iter().chain(z.iter()).chain(yg.iter()).copied().collect();
        row.extend(&cmd);
        rec.inputs.push(row);
        rec.u.push(out.u.as_slice().to_vec());
        rk4_sample(&mut x, sub, &lam, &psi, &out.u, dt, true);
        assert!(x.iter().all(|v| v.is_finite()), "plant diverged at {t}");
    }
    rec
}

/// The FMU's input names, as `modelDescription.xml` has them.
fn input_names(sub: &Subsystem, nc: usize) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    v.extend(sub.measured.iter().map(|s| format!("y_p.{s}")));
    v.extend(sub.regulated.iter().map(|s| format!("z_p.{s}")));
    v.extend(sub.outer_measured.iter().map(|s| format!("y_g.{s}")));
    v.extend((1..=nc).map(|i| format!("command.{i}")));
    v
}

#[test]
fn fmus_validate_in_fmpy_and_reproduce_the_runtime() {
    let dir = std::env::temp_dir().join(format!("hac-fmu-test-{}", std::process::id()));
    let deg = std::f64::consts::PI / 180.0;
    // (spec, subsystem, limiter, seconds, command amplitude)
    let cases = [
        ("pendulum", "cart", Some("default"), 10.0, 1.0),
        ("b747", "longitudinal", Some("default"), 10.0, 100.0),
        ("ghv", "velocity", None, 5.0, 10.0),
        ("ghv", "longitudinal", None, 5.0, 100.0),
        ("ghv", "lateral", Some("roll"), 2.0, 5.0 * deg),
    ];
    let mut built: Vec<(String, Vec<PathBuf>)> = Vec::new();
    let mut worst_all = 0.0f64;
    for (spec_name, sub_name, limiter, seconds, amplitude) in cases {
        let spec_path = format!("specs/{spec_name}.spec");
        let out = dir.join(spec_name);
        if !built.iter().any(|(s, _)| s == spec_name) {
            let (code, stdout, err) = common::hac(&[
                "gen",
                "--target",
                "fmu",
                &spec_path,
                "--out",
                out.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{err}");
            let files: Vec<PathBuf> = stdout
                .lines()
                .filter_map(|l| l.strip_prefix("wrote "))
                .map(PathBuf::from)
                .collect();
            built.push((spec_name.to_string(), files));
        }
        let spec = hac::dsl::load(common::root().join(&spec_path)).unwrap();
        let sub = spec.subsystem(sub_name).unwrap();
        let fmu = out.join(format!("{spec_name}_{sub_name}.fmu"));
        assert!(fmu.exists(), "{}", fmu.display());
        let rec = record(sub, limiter, seconds, amplitude);
        let nc = rec.inputs[0].len()
            - sub.measured.len()
            - sub.regulated.len()
            - sub.outer_measured.len();
        let names = input_names(sub, nc);
        let outputs: Vec<String> = sub
            .inputs
            .iter()
            .map(|s| format!("u.{}", s.name))
            .chain(["status".to_string()])
            .collect();
        let limiter_index = limiter.map_or(-1, |l| {
            sub.limiters.iter().position(|x| x.name == l).unwrap() as i64
        });
        let nan_at = rec.inputs.len() / 2;
        let case = serde_json::json!({
            "names": names,
            "time": (0..rec.inputs.len()).map(|k| k as f64 * rec.dt).collect::<Vec<_>>(),
            "rows": rec.inputs,
            "start": {"limiter": limiter_index, "adaptation": true},
            "outputs": outputs,
            "nan_at": nan_at,
        });
        let case_path = dir.join(format!("{spec_name}_{sub_name}.case.json"));
        let out_path = dir.join(format!("{spec_name}_{sub_name}.out.json"));
        std::fs::write(&case_path, case.to_string()).unwrap();
        let run = std::process::Command::new(python())
            .arg(common::root().join("tests/fmu/fmpy_run.py"))
            .arg(&fmu)
            .arg(&case_path)
            .arg(&out_path)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{spec_name}/{sub_name}: FMPy failed:\n{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let res: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
        assert_eq!(
            res["problems"],
            serde_json::json!([]),
            "{spec_name}/{sub_name}: FMPy's validation"
        );
        let n = rec.u.len();
        let m = sub.inputs.len();
        let mut worst = 0.0f64;
        for (j, name) in outputs.iter().take(m).enumerate() {
            let got: Vec<f64> = res["outputs"][name]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert!(got.len() > n, "{name}: {} rows for {n} samples", got.len());
            let peak = rec.u.iter().fold(0.0f64, |p, u| p.max(u[j].abs()));
            assert!(peak > 0.0, "{name} never moved");
            for k in 0..n {
                // Row k + 1 holds the output after the k-th communication step: sample k's u.
                worst = worst.max((got[k + 1] - rec.u[k][j]).abs() / peak);
            }
        }
        let status = res["outputs"]["status"].as_array().unwrap();
        assert!(
            status.iter().all(|s| s.as_f64() == Some(0.0)),
            "a step was refused"
        );
        eprintln!(
            "fmu {spec_name}/{sub_name}: {n} samples, largest difference {worst:.3e} of the peak"
        );
        assert!(worst <= 1e-12, "{spec_name}/{sub_name}: {worst:e}");
        worst_all = worst_all.max(worst);

        // The NaN sample: refused with status 1, u held, and the run goes on exactly.
        let nan = &res["nan"];
        assert_eq!(nan["refused"]["raised"], true, "{nan}");
        assert_eq!(nan["refused"]["status"], 1, "{nan}");
        let held: Vec<f64> = nan["refused"]["u"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(held, rec.u[nan_at - 1], "u is held over a refused sample");
        let after = nan["u"].as_array().unwrap();
        for k in [nan_at, nan_at + 1, n - 1] {
            let got: Vec<f64> = after[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(got, rec.u[k], "sample {k} after the refused one");
        }
    }
    eprintln!("fmu: largest difference over all subsystems {worst_all:.3e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The FMU's step must be a whole number of controller samples; FMPy's simulate_fmu with
/// another output interval fails with the FMU's message instead of silently resampling.
#[test]
fn a_step_that_is_not_a_whole_number_of_samples_is_refused() {
    let dir = std::env::temp_dir().join(format!("hac-fmu-step-{}", std::process::id()));
    let (code, _, err) = common::hac(&[
        "gen",
        "--target",
        "fmu",
        "specs/b747.spec",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let fmu = dir.join("b747_longitudinal.fmu");
    let script = format!(
        "import fmpy\ntry:\n    fmpy.simulate_fmu({:?}, stop_time=0.01, output_interval=0.0015)\n    \
         print('ran')\nexcept Exception as e:\n    print('refused', e)\n",
        fmu.display().to_string()
    );
    let out = std::process::Command::new(python())
        .args(["-c", &script])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let all = format!("{text}{}", String::from_utf8_lossy(&out.stderr));
    // FMPy's logger prints the FMU's message; the script says how the run ended.
    assert!(
        text.lines().any(|l| l.starts_with("refused"))
            && all.contains("whole number of the controller's samples"),
        "{all}"
    );
    std::fs::remove_dir_all(Path::new(&dir)).unwrap();
}

/// The FMU's sources (the C target and the fmi2 wrapper) compile at the C target's strictest
/// flags, so a user rebuilding the FMU from its `sources/` for another platform gets no warning.
#[test]
fn the_fmu_sources_are_strict_c99() {
    let dir = std::env::temp_dir().join(format!("hac-fmu-src-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for spec in ["pendulum", "b747", "ghv"] {
        let s =
            hac_codegen::emit::fmu_sources(common::root().join(format!("specs/{spec}.spec")), None)
                .unwrap();
        let (h, c) = s.c.file_names();
        std::fs::write(dir.join(&h), &s.c.header).unwrap();
        std::fs::write(dir.join(&c), &s.c.source).unwrap();
        for f in &s.fmus {
            std::fs::write(dir.join(&f.wrapper_name), &f.wrapper).unwrap();
            let out = std::process::Command::new(hac_codegen::emit::c_compiler())
                .args(hac_codegen::emit::STRICT_CFLAGS)
                .arg("-fsyntax-only")
                .arg(dir.join(&f.wrapper_name))
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}: {}",
                f.wrapper_name,
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(f.model_description.contains(&f.guid) && f.wrapper.contains(&f.guid));
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
