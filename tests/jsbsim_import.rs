//! `hac import jsbsim` (issue 17 item 3) against JSBSim itself: the official `jsbsim` Python
//! package, version 1.3.3, in the venv `./hac.sh` makes (`.venv/jsbsim`). JSBSim's trim and
//! linearisation are deterministic for a given version (bitwise, measured), so the shipped
//! imports are golden files: re-importing must give them byte for byte.
//!
//! Checked by hand against the JSBSim spike (issue 17's numbers, re-measured with the Python API
//! directly, not through hac): the B747 at 20,000 ft / 300 kt has A_p = [-0.6187, 1; -1.7758,
//! -0.6803], B_q = -0.4760 per unit of DeCmd and 0.350 rad of elevator per unit; at 40,000 ft /
//! Mach 0.9 (the thesis's condition) A_p(1,1) = -0.3713 (Z_alpha/V), A_p(2,1) = -1.4002, A_p(2,2)
//! = -0.4068 and B_q / 0.35 = -0.9248 per rad, as JSBSim's A and B hold them (alpha-dot folded in).

mod common;

use common::{hac, root};

fn import(args: &[&str], out: &std::path::Path) -> (i32, String, String) {
    let mut all = vec!["import", "jsbsim"];
    all.extend_from_slice(args);
    let out = out.to_str().unwrap();
    all.extend_from_slice(&["--out", out]);
    hac(&all)
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hac-jsbsim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A matrix entry of the spec text: `key  = [..]`, row-major.
fn matrix(spec: &str, key: &str) -> Vec<f64> {
    let line = spec
        .lines()
        .find(|l| l.trim_start().starts_with(&format!("{key} ")))
        .unwrap_or_else(|| panic!("no {key} in the spec"));
    let body = line.split_once('[').unwrap().1.split_once(']').unwrap().0;
    body.split([',', ';'])
        .map(|x| x.trim().parse().unwrap())
        .collect()
}

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

/// The shipped imports are what the importer writes today, byte for byte (JSBSim 1.3.3 is
/// pinned by the setup, and its trim and linearisation are deterministic).
#[test]
fn the_shipped_imports_are_current() {
    for (spec, args) in [
        (
            "b747-jsbsim.spec",
            [
                "--aircraft",
                "B747",
                "--altitude",
                "20000ft",
                "--speed",
                "300kt",
            ]
            .as_slice(),
        ),
        (
            "c172p-jsbsim.spec",
            [
                "--aircraft",
                "c172p",
                "--altitude",
                "5000ft",
                "--speed",
                "100kt",
            ]
            .as_slice(),
        ),
        (
            "b747-jsbsim-lateral.spec",
            [
                "--aircraft",
                "B747",
                "--altitude",
                "20000ft",
                "--speed",
                "300kt",
                "--axis",
                "lateral",
            ]
            .as_slice(),
        ),
    ] {
        let out = scratch(spec);
        let (_, stdout, err) = import(args, &out);
        let got = std::fs::read_to_string(&out).unwrap_or_else(|e| panic!("{spec}: {e} {err}"));
        let want = std::fs::read_to_string(root().join("specs").join(spec)).unwrap();
        assert!(
            got == want,
            "{spec} is stale: remake it with `hac import jsbsim {} --out specs/{spec}`\n{stdout}",
            args.join(" ")
        );
    }
}

/// The 747's numbers, at the condition and at the thesis's, and its verdicts: the
/// design certifies, and the designed inner loop and the closed outer loop are stable on
/// JSBSim's whole 12-state model.
#[test]
fn the_747_imports_with_jsbsims_short_period_and_certifies() {
    let text = std::fs::read_to_string(root().join("specs/b747-jsbsim.spec")).unwrap();
    let a = matrix(&text, "A_p");
    let b = matrix(&text, "B_p");
    for (got, want) in a.iter().zip([-0.6187, 1.0, -1.7758, -0.6803]) {
        assert!(close(*got, want, 1e-3), "A_p {a:?}");
    }
    assert!(close(b[1], -0.4760, 1e-3), "B_p {b:?}");
    assert!(text.contains("one unit is 0.3500 rad"), "elevator map");

    let out = scratch("b747-40k.spec");
    let (code, stdout, err) = import(
        &["--aircraft", "B747", "--altitude", "40000", "--mach", "0.9"],
        &out,
    );
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("design certified"), "{stdout}");
    assert!(
        stdout.contains("inner loop closed (outer open) is stable on the whole model"),
        "{stdout}"
    );
    assert!(
        stdout.contains("outer loop closed is stable on the whole model"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let a = matrix(&text, "A_p");
    let b = matrix(&text, "B_p");
    for (got, want) in [(a[0], -0.3713), (a[2], -1.4002), (a[3], -0.4068)] {
        assert!(close(got, want, 1e-3), "A_p {a:?}");
    }
    assert!(close(b[1] / 0.35, -0.9248, 1e-3), "B_p {b:?}");
}

/// What the whole-model check finds on the c172p: closing the pitch-rate loop designed without
/// airspeed destabilises a slow mode (+0.0012 1/s, doubling in about 570 s; +0.0002 1/s, about
/// 3000 s, with the outer loop closed too): reported with its numbers and exit 1, the spec
/// written anyway. On the f16, whose pitch channel is a g-command
/// SAS, the importer warns that DeCmd is not a surface command.
#[test]
fn modes_the_partition_leaves_out_and_fcs_dynamics_are_reported() {
    let out = scratch("c172p.spec");
    let (code, stdout, _) = import(
        &[
            "--aircraft",
            "c172p",
            "--altitude",
            "5000ft",
            "--speed",
            "100kt",
        ],
        &out,
    );
    assert_eq!(code, 1, "{stdout}");
    assert!(out.is_file());
    let line = stdout
        .lines()
        .find(|l| l.contains("inner loop closed (outer open) is UNSTABLE"))
        .unwrap();
    assert!(line.contains("0.0012+0.0000i (doubling in 57"), "{line}");
    // With the outer loop closed too, the slow mode remains, slower (+0.0002 1/s).
    let line = stdout
        .lines()
        .find(|l| l.contains("outer loop closed is UNSTABLE"))
        .unwrap();
    assert!(line.contains("0.0002+0.0000i (doubling in 30"), "{line}");

    let out = scratch("f16.spec");
    let (_, stdout, _) = import(
        &["--aircraft", "f16", "--altitude", "20000", "--mach", "0.6"],
        &out,
    );
    assert!(
        stdout
            .contains("pid `fcs/g-load-pid` (Pitch), kinematic `fcs/elevator-position-normalized`"),
        "{stdout}"
    );
    assert!(std::fs::read_to_string(&out)
        .unwrap()
        .contains("# WARNING: the aircraft's pitch channel"));
    // The 747's pitch channel is a static map: no warning.
    let b747 = std::fs::read_to_string(root().join("specs/b747-jsbsim.spec")).unwrap();
    assert!(b747.contains("has no component with dynamics"));
}

/// At 5 Hz the 747's inner loop (a mode at 42 rad/s) is beyond the Nyquist frequency
/// (15.7 rad/s): every continuous condition holds, the sampled loop does not, and the
/// certificate refuses it by name with the numbers. At JSBSim's usual 120 Hz the design used to
/// be refused the same way (closed outer-loop modes at 478 rad/s, from the smallest `P_g` of the
/// automatic `X_D`, which also left the whole loop 0.09 dB of gain margin); the automatic `X_D`
/// now scales up to a whole loop with 6 dB, which samples stably there, so 120 Hz certifies.
#[test]
fn a_rate_too_low_for_the_design_fails_the_sampled_check() {
    let args = |rate: &'static str| {
        [
            "--aircraft",
            "B747",
            "--altitude",
            "20000ft",
            "--speed",
            "300kt",
            "--rate",
            rate,
        ]
    };
    let (code, stdout, _) = import(&args("5"), &scratch("b747-5.spec"));
    assert_eq!(code, 1, "{stdout}");
    assert!(
        stdout.contains("nominal inner loop sampled at the spec's rate"),
        "{stdout}"
    );
    assert!(
        stdout.contains("Nyquist frequency 15.7080 rad/s at 5 Hz"),
        "{stdout}"
    );
    let out = scratch("b747-120.spec");
    let (code, stdout, _) = import(&args("120"), &out);
    assert_eq!(code, 0, "{stdout}");
    assert!(stdout.contains("design certified"), "{stdout}");
    let spec = hac::dsl::load(&out).unwrap();
    let d = hac::synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    let o = d.outer.as_ref().unwrap();
    assert!(
        o.notes
            .iter()
            .any(|n| n.contains("X_D = auto") && n.contains("scaled by")),
        "{:?}",
        o.notes
    );
}

/// Bad input: an unknown aircraft lists JSBSim's; a condition JSBSim cannot trim gives JSBSim's
/// reason; no JSBSim gives one line with the install command. Each is exit 1 and writes nothing.
#[test]
fn bad_imports_say_what_is_wrong() {
    let out = scratch("none.spec");
    let (code, _, err) = import(
        &[
            "--aircraft",
            "B474",
            "--altitude",
            "20000",
            "--speed",
            "300",
        ],
        &out,
    );
    assert_eq!(code, 1);
    assert!(
        err.contains("JSBSim has no aircraft `B474`; it has: 737, 787-8"),
        "{err}"
    );
    assert!(err.contains("c172p") && err.contains("f16"), "{err}");

    let (code, _, err) = import(
        &["--aircraft", "B747", "--altitude", "40000", "--speed", "80"],
        &out,
    );
    assert_eq!(code, 1);
    assert!(
        err.contains("could not trim B747 at 40000 ft, 80 kt calibrated: Sorry, wdot doesn't appear to be trimmable"),
        "{err}"
    );

    let run = std::process::Command::new(env!("CARGO_BIN_EXE_hac"))
        .args([
            "import",
            "jsbsim",
            "--aircraft",
            "B747",
            "--altitude",
            "20000",
        ])
        .args(["--speed", "300", "--out", out.to_str().unwrap()])
        .env("HAC_JSBSIM_PYTHON", "/nonexistent/python")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1));
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("JSBSim is not available") && err.contains("./hac.sh setup"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written on failure");
}

/// The 747 import's default scenarios on its linear model: under the uncertainty (elevator at
/// half its effectiveness, static stability removed: (1.6) with Psi_p = [-A_p(2,1)/B_p(2); 0])
/// the baseline's pitch-rate error over 40-60 s grows from 0.254 deg/s rms (nominal, the
/// reference model's lag on the square wave) to 0.324; with adaptation it is 0.258 (measured).
/// Asserted with room: baseline at least 1.2 times the nominal, adaptive within 1.05 times it.
#[test]
fn the_747_import_flies_its_scenarios_and_adaptation_restores_tracking() {
    let (spec, design) = common::load("b747-jsbsim.spec");
    let rms = |name: &str| {
        let f = hac::sim::fly(&spec, &design, spec.scenario(name).unwrap(), 1).unwrap();
        assert!(f.as_expected(), "{name}: {}", f.verdict());
        let (t, q, c) = (
            f.trace.column("t").unwrap(),
            f.trace.column("q").unwrap(),
            f.trace.column("cmd_q").unwrap(),
        );
        let e: Vec<f64> = (0..t.len())
            .filter(|&i| t[i] >= 40.0)
            .map(|i| (q[i] - c[i]).to_degrees())
            .collect();
        (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()
    };
    let nominal = rms("inner");
    let baseline = rms("inner_uncertain_baseline");
    let adaptive = rms("inner_uncertain_adaptive");
    eprintln!("rms 40-60 s: nominal {nominal:.4}, baseline {baseline:.4}, adaptive {adaptive:.4}");
    assert!(baseline > 1.2 * nominal, "{baseline} vs {nominal}");
    assert!(adaptive < 1.05 * nominal, "{adaptive} vs {nominal}");
    let f = hac::sim::fly(&spec, &design, spec.scenario("outer").unwrap(), 10).unwrap();
    assert!(f.as_expected(), "outer: {}", f.verdict());
}

/// The lateral-directional import (x_p = [beta, p, r], x_g = [phi, psi], aileron and rudder): the
/// B747's design certifies and both whole-model loops are stable; the c172p's certifies but its
/// yaw-rate loop alone leaves a mode the partition does not see unstable (measured +0.12 1/s: the
/// spiral, with bank uncontrolled), which the import reports with exit 1, while the heading loop
/// closed is stable.
#[test]
fn the_lateral_axis_imports_and_its_whole_model_loops_are_checked() {
    let lateral = |aircraft: &str, alt: &str, speed: &str| {
        let out = scratch(&format!("{aircraft}-lateral.spec"));
        let args = ["--aircraft", aircraft, "--altitude", alt, "--speed", speed];
        let mut all = args.to_vec();
        all.extend(["--axis", "lateral"]);
        let (code, stdout, err) = import(&all, &out);
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        (code, format!("{stdout}{err}"), text)
    };
    let outer_stable = "outer loop closed is stable on the whole model";
    let (code, out, text) = lateral("B747", "20000ft", "300kt");
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("design certified") && out.contains(outer_stable),
        "{out}"
    );
    assert!(
        text.contains("states inner [beta: deg, p: deg/s, r: deg/s] outer [phi: deg, psi: deg]")
    );
    assert_eq!(matrix(&text, "B_p").len(), 6, "three states by two inputs");
    let (code, out, _) = lateral("c172p", "5000ft", "100kt");
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains("inner loop closed (outer open) is UNSTABLE"),
        "{out}"
    );
    assert!(out.contains(outer_stable), "{out}");
}

/// The class of the B747 import's fragile outer loop, on aircraft of other makers and another
/// condition: with the smallest `P_g` of the automatic `X_D`, the whole loop of each import had a
/// gain margin of 0.02 to 0.1 dB (measured: 737 0.058, Global 5000 0.017, B747 at 35000 ft
/// 0.057, MD-11 0.10); `X_D = auto` now scales it to at least 6 dB (19.1, 21.9, 19.3, 6.5) and
/// says so in its note.
#[test]
fn transport_imports_get_a_whole_loop_with_6_db() {
    for (aircraft, alt, speed) in [
        ("737", "25000ft", "280kt"),
        ("global5000", "30000ft", "250kt"),
        ("B747", "35000ft", "260kt"),
    ] {
        let out = scratch(&format!("{aircraft}-{alt}.spec"));
        let (code, stdout, _) = import(
            &["--aircraft", aircraft, "--altitude", alt, "--speed", speed],
            &out,
        );
        assert_eq!(code, 0, "{aircraft}: {stdout}");
        let spec = hac::dsl::load(&out).unwrap();
        let d = hac::synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
        let gm = d.margins.hierarchical[0].gm_db;
        eprintln!("{aircraft} at {alt}: whole loop {gm:?} dB");
        assert!(-gm.0 >= 6.0 && gm.1 >= 6.0, "{aircraft}: {gm:?}");
        let note = d
            .outer
            .as_ref()
            .unwrap()
            .notes
            .iter()
            .find(|n| n.contains("X_D = auto"))
            .unwrap_or_else(|| panic!("{aircraft}: no X_D note"))
            .clone();
        let before: f64 = note
            .split("gain margin of ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|x| x.parse().ok())
            .unwrap_or_else(|| panic!("{note}"));
        assert!(before < 1.0, "{aircraft}: {note}");
    }
}
