//! Issue 14: no input may crash, hang, exhaust memory or silently mislead hac. Each test is one
//! attack that once aborted, hung or misled, now a located error or a bounded, stated behaviour.
//! The front-end tests run on the test harness's thread (2 MB of stack), smaller than the main
//! thread's, so a recursion that would overflow there fails here first.

/// `hac` with extra environment variables: (exit code, stdout, stderr).
fn hac_env(args: &[&str], env: &[(&str, &str)]) -> (i32, Vec<u8>, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hac"))
        .args(args)
        .envs(env.iter().copied())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        out.stdout,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A small valid spec with `A_p` replaced by `a_p` (line 5 is the `A_p` line, column 9 its
/// value) and `Psi_max` by `psi`.
fn spec_with(a_p: &str, psi: &str) -> String {
    format!(
        "units si
subsystem s {{
  states inner [v] outer [x]
  inputs [u]
  A_p = {a_p}  B_p = 1
  A_g = 0  B_gp = 1  B_gd = 0
  measure v, x
  regulate v, x
  design {{
    rate = 100 Hz
    uncertainty {{ sign_Lambda = [1]  Psi_max = {psi} }}
    inner {{ Q = diag(1, 1)  R = 1  Gamma = 1 }}
    outer {{ Q = eye(4)  R = 1 }}
  }}
}}
scenario a {{ duration = 10 s  command x = step(1 m) }}
"
    )
}

fn compile(src: &str) -> Result<hac_dsl::Spec, hac_dsl::SpecErrors> {
    hac_dsl::compile("hostile.spec", src)
}

/// The single error of `src`, as `(code, "line:col", message)`.
fn only_error(src: &str) -> (&'static str, String, String) {
    let e = compile(src).expect_err("accepted");
    assert_eq!(e.errors.len(), 1, "{}", e.plain());
    let err = &e.errors[0];
    let loc = e.location(err);
    let loc = loc.strip_prefix("hostile.spec:").unwrap().to_string();
    (err.code, loc, err.message.clone())
}

/// Without an inner regulated output the outer `R` is 0x0: the missing output is the error, and
/// checking the empty weight's definiteness no longer panics in nalgebra (found by no_panic).
#[test]
fn a_weight_of_dimension_zero_is_not_a_panic() {
    let src = spec_with("-1", "1").replacen("regulate v, x", "regulate x", 1);
    let e = compile(&src).expect_err("accepted");
    assert!(
        e.errors.iter().any(
            |x| x.code == "hac::missing" && x.message.contains("has no inner regulated output")
        ),
        "{}",
        e.plain()
    );
}

#[test]
fn deep_parentheses_brackets_and_calls_are_located_errors() {
    for (open, close) in [("(", ")"), ("[", "]"), ("abs(", ")")] {
        for depth in [65, 5_000, 10_000] {
            let src = spec_with(
                &format!("{}-1{}", open.repeat(depth), close.repeat(depth)),
                "1",
            );
            let (code, loc, msg) = only_error(&src);
            assert_eq!(code, "hac::nesting", "{open} x {depth}: {msg}");
            // The 65th bracket is the one too deep.
            let col = 9 + 64 * open.len() + open.len() - 1;
            assert_eq!(loc, format!("5:{col}"), "{open} x {depth}");
            assert!(msg.contains("deeper than 64"), "{msg}");
        }
        // At the limit it is accepted and evaluates.
        let src = spec_with(&format!("{}-1{}", open.repeat(64), close.repeat(64)), "1");
        let spec = compile(&src).unwrap_or_else(|e| panic!("{open} x 64: {}", e.plain()));
        let want = if open == "abs(" { 1.0 } else { -1.0 };
        assert_eq!(spec.subsystems[0].plant.a_p[(0, 0)], want);
    }
}

#[test]
fn long_chains_of_signs_and_powers_are_located_errors() {
    let (code, loc, _) = only_error(&spec_with(&format!("{}1", "-".repeat(100_000)), "1"));
    assert_eq!((code, loc.as_str()), ("hac::nesting", "5:73"));
    let (code, loc, _) = only_error(&spec_with(&format!("1{}", "^1".repeat(100_000)), "1"));
    assert_eq!((code, loc.as_str()), ("hac::nesting", "5:138"));
    // 64 in a row are fine: -(-(...(1))) with an even count is 1, so A_p = -1.
    let src = spec_with(&format!("-{}1", "-".repeat(63)), "1");
    assert_eq!(compile(&src).unwrap().subsystems[0].plant.a_p[(0, 0)], 1.0);
}

#[test]
fn a_hundred_thousand_term_sum_is_parsed_evaluated_and_dropped() {
    // Left-associative operators build a spine as deep as the sum is long: parsing, evaluation
    // and dropping the tree are iterative along it.
    let sum = format!("0{}", " - 0.00001".repeat(100_000));
    let spec = compile(&spec_with(&sum, "1")).unwrap_or_else(|e| panic!("{}", e.plain()));
    assert!((spec.subsystems[0].plant.a_p[(0, 0)] + 1.0).abs() < 1e-9);
    let transposes = format!("-1{}", "'".repeat(100_000));
    let spec = compile(&spec_with(&transposes, "1")).unwrap();
    assert_eq!(spec.subsystems[0].plant.a_p[(0, 0)], -1.0);
}

#[test]
fn numbers_whose_squares_overflow_are_located_errors() {
    // Given, and derived: both once hung the eigenvalue balancing without end.
    for (a_p, psi, col) in [
        ("-1e155", "1", "5:9"),
        ("-1e100 * 1e100", "1", "5:9"),
        ("-1", "1e300", "11:48"),
        ("-1", "1e200 * 1e100", "11:48"),
    ] {
        let (code, loc, msg) = only_error(&spec_with(a_p, psi));
        assert_eq!(code, "hac::expr", "{a_p} {psi}: {msg}");
        assert_eq!(loc, col, "{a_p} {psi}: {msg}");
        assert!(msg.contains("beyond the limit of 1e150"), "{msg}");
    }
    // 1e150 itself is accepted.
    assert!(compile(&spec_with("-1e150", "1")).is_ok());
}

/// Item 11: `hac synth --json` held the LMI solve's wall-clock time, and the GHV gains depended
/// on OpenBLAS's thread count (1 vs 2 threads: 334 lines of `hac gen` differed). Both artefacts
/// must now be byte-identical across runs and thread counts.
#[test]
fn synth_json_and_gen_are_byte_identical_across_runs_and_thread_counts() {
    for args in [
        &["synth", "--json", "specs/ghv.spec"][..],
        &["gen", "specs/ghv.spec"][..],
    ] {
        let runs: Vec<Vec<u8>> = ["1", "1", "2", "4"]
            .iter()
            .map(|threads| {
                let (code, out, err) = hac_env(args, &[("OPENBLAS_NUM_THREADS", threads)]);
                assert_eq!(code, 0, "{args:?}: {err}");
                out
            })
            .collect();
        for (k, r) in runs.iter().enumerate().skip(1) {
            assert!(r == &runs[0], "{args:?}: run {k} differs from run 0");
        }
    }
}

/// The shipped GHV spec with one text replacement (which must apply).
fn ghv_with(from: &str, to: &str) -> hac::dsl::Spec {
    let path = format!("{}/specs/ghv.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    assert!(src.contains(from), "{from}");
    hac::dsl::compile("ghv.spec", &src.replacen(from, to, 1)).unwrap()
}

/// Item 8: a misspelt `dynamic_presure` in `condition` silently turned the consistency check off.
/// `condition` is closed now, and unknown vehicle keys name the key meant.
#[test]
fn unknown_vehicle_keys_are_errors_with_a_did_you_mean() {
    use hac_ghv::spec::ghv_model;
    let spec = ghv_with("dynamic_pressure = 1474 psf", "dynamic_presure = 1474 psf");
    let err = ghv_model(&spec).unwrap_err().to_string();
    assert!(
        err.contains("unknown key `condition.dynamic_presure`")
            && err.contains("did you mean `condition.dynamic_pressure`?"),
        "{err}"
    );
    // And the check it guards still runs when spelt right: a wrong value is refused.
    let spec = ghv_with("dynamic_pressure = 1474 psf", "dynamic_pressure = 2000 psf");
    let err = ghv_model(&spec).unwrap_err().to_string();
    assert!(err.contains("more than 1 % away"), "{err}");
    let spec = ghv_with("X_throttle =", "X_throtle =");
    let err = ghv_model(&spec).unwrap_err().to_string();
    assert!(
        err.contains("did you mean `propulsion.X_throttle`?"),
        "{err}"
    );
    assert!(ghv_model(&ghv_with("mach = 6.0", "mach = 6.0")).is_ok());
}

/// `hac check` runs the vehicle's key checks too, and locates the key: a misspelt vehicle key is a
/// spec error at its file:line:col, found before any flight.
#[test]
fn hac_check_locates_an_unknown_vehicle_key() {
    let path = format!("{}/specs/ghv.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    let bad = src.replacen(
        "dynamic_pressure = 1474 psf",
        "dynamic_presure = 1474 psf",
        1,
    );
    let (line, col) = bad
        .lines()
        .enumerate()
        .find_map(|(i, l)| l.find("dynamic_presure").map(|c| (i + 1, c + 1)))
        .unwrap();
    let dir = std::env::temp_dir().join(format!("hac-vehicle-key-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ghv.spec");
    std::fs::write(&file, &bad).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hac"))
        .arg("check")
        .arg(&file)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let want = format!(
        "{}:{line}:{col}: error: vehicle `ghv`: unknown key",
        file.display()
    );
    assert!(stderr.contains(&want), "want `{want}` in:\n{stderr}");
    assert!(
        stderr.contains("did you mean `condition.dynamic_pressure`?"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Item 9: a trim with `theta = 90 deg` was re-trimmed to theta = 178 deg and reported as steady
/// level flight. A trim attitude that is not level is refused, naming the flight-path angle.
#[test]
fn a_trim_that_is_not_level_flight_is_refused() {
    use hac_ghv::spec::ghv_model;
    let spec = ghv_with("theta = theta_eq", "theta = 90 deg");
    let err = ghv_model(&spec).unwrap_err().to_string();
    assert!(
        err.contains("must be steady level flight")
            && err.contains("flight-path angle of 89.4100 deg"),
        "{err}"
    );
    // A small climb angle is not level either.
    let spec = ghv_with("theta = theta_eq", "theta = theta_eq + 1 deg");
    assert!(ghv_model(&spec).is_err());
}

/// A scratch directory under the target directory, emptied.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Item 10: a run that fails part-way used to leave a new design.json next to a stale
/// report.html. Now the old report is gone before anything is written, the error names the
/// file that failed and lists what this run wrote.
#[test]
fn a_run_that_fails_part_way_leaves_no_stale_report_and_says_what_it_wrote() {
    let dir = scratch("failing_run");
    std::fs::write(dir.join("report.html"), "an earlier run's report").unwrap();
    std::fs::write(dir.join("inner.csv"), "t\n0\n").unwrap();
    // The second scenario's CSV cannot be written: a non-empty directory holds its name.
    std::fs::create_dir_all(dir.join("inner_coupled.csv/blocker")).unwrap();
    let out = dir.to_str().unwrap();
    let (code, _, err) = hac_env(&["run", "specs/pendulum.spec", "--out", out], &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("inner_coupled.csv:"), "names the file: {err}");
    assert!(
        err.contains("this run wrote design.json, inner.csv in"),
        "lists what it wrote: {err}"
    );
    assert!(!dir.join("report.html").exists(), "stale report removed");
    // Whole files only: the CSV written is this run's, complete (more than the 2 rows planted,
    // its last row as wide as its header, ending in a newline), and no temporary file is left.
    let csv = std::fs::read_to_string(dir.join("inner.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines.len() > 1000 && csv.ends_with('\n'));
    let width = |l: &str| l.split(',').count();
    assert_eq!(width(lines[0]), width(lines[lines.len() - 1]));
    for e in std::fs::read_dir(&dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".partial"), "{name} left behind");
    }
}

/// Item 12: a spec named `...spec` made `out/..` (the current directory) the output directory,
/// and a newline in the spec path injected code into the header of `hac gen` output.
#[test]
fn paths_are_sanitised_before_they_name_directories_or_enter_code() {
    use std::path::Path;
    assert_eq!(
        hac::sim::out_dir(Path::new("x/...spec"), None),
        Path::new("out/spec")
    );
    assert_eq!(
        hac::sim::out_dir(Path::new("a b\\n.spec"), None),
        Path::new("out/a_b_n")
    );
    assert_eq!(
        hac::sim::out_dir(Path::new("specs/ghv.spec"), None),
        Path::new("out/ghv")
    );
    let dir = scratch("newline_path");
    let evil = dir.join("x\nfn injected() {}\n.spec");
    std::fs::copy(
        format!("{}/specs/pendulum.spec", env!("CARGO_MANIFEST_DIR")),
        &evil,
    )
    .unwrap();
    let text = hac::codegen::emit::formatted(&evil).unwrap();
    assert!(
        !text.contains("\nfn injected"),
        "code injected:\n{}",
        &text[..400]
    );
    assert!(
        text.contains("x\\nfn injected() {}\\n.spec"),
        "{}",
        &text[..400]
    );
    let err = hac::codegen::Builder::new()
        .spec(&evil)
        .out_dir(&dir)
        .generate()
        .unwrap_err()
        .to_string();
    assert!(err.contains("control character"), "{err}");
}

/// Item 3: `duration = 1e9 s` or `rate = 1e7 Hz` ran for good with memory growing by 14 MB/s.
/// The plant steps of a scenario are known before it starts and capped at 1e8 (located error),
/// and a trace of more than 2 GB is refused before the run. (`hac run` and `hac sim` stream
/// their rows, so their memory is bounded whatever the length, `tests/streaming.rs`; the 2 GB
/// limit is then on the samples the CSV would hold.)
#[test]
fn the_cost_of_a_run_is_bounded_before_it_starts() {
    let long = spec_with("-1", "1").replace("duration = 10 s", "duration = 1e9 s");
    let (code, loc, msg) = only_error(&long);
    assert_eq!((code, loc.as_str()), ("hac::cost", "16:25"), "{msg}");
    assert!(msg.contains("1.000e11 plant steps"), "{msg}");
    let fast = spec_with("-1", "1").replace("rate = 100 Hz", "rate = 1e7 Hz");
    let (code, _, msg) = only_error(&fast.replace("duration = 10 s", "duration = 60 s"));
    assert_eq!(code, "hac::cost", "{msg}");
    // 1e7 s at 10 Hz is 1e8 steps, within the cap, but `hac run --every 1` would write every
    // sample to its CSV: the trace is sized first and refused, without flying.
    let dir = scratch("costly_run");
    let path = dir.join("long.spec");
    std::fs::write(
        &path,
        spec_with("-1", "1")
            .replace("duration = 10 s", "duration = 1e7 s")
            .replace("rate = 100 Hz", "rate = 10 Hz"),
    )
    .unwrap();
    let started = std::time::Instant::now();
    let (code, _, err) = hac_env(
        &[
            "run",
            path.to_str().unwrap(),
            "--every",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("GB limit") && err.contains("--every K"),
        "{err}"
    );
    assert!(started.elapsed().as_secs() < 60, "it flew");
}

/// Item 6: a 3000 rad/s surface actuator at 1 kHz made RK4 unstable; the elevator rate reached
/// twice its limit and the run reported "completed; as expected". The substeps now follow the
/// plant's fastest mode, and a trace whose surface rates exceed their limit is not a completed
/// flight.
#[test]
fn stiff_actuators_get_substeps_and_rate_limits_are_checked_in_the_trace() {
    let spec = ghv_with("omega_n = 150 rad/s", "omega_n = 3000 rad/s");
    let design = hac::synth::synthesize(&spec).unwrap();
    let sc = spec.scenario("pitch_doublet").unwrap();
    let flight = hac::sim::fly(&spec, &design, sc, 1).unwrap();
    assert!(flight.as_expected(), "{}", flight.verdict());
    assert!(hac::sim::rate_limit_exceeded(&spec, &flight.trace).is_none());
    let plant = hac_ghv::spec::ghv_plant(&spec).unwrap();
    use hac::runtime::sim::Plant;
    let s = hac::runtime::sim::stiffness::substeps_for(
        &plant,
        &plant.initial_state(),
        &vec![0.0; plant.input_len()],
        1e-3,
    )
    .unwrap();
    assert!(
        s.substeps >= 2 && (s.fastest - 3000.0).abs() < 30.0,
        "{s:?}"
    );
    // The generated simulation takes the same substeps as the engine (it used to keep the spec's
    // one and so to differ from `hac sim` on a stiff plant).
    let path = format!("{}/specs/ghv.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap().replacen(
        "omega_n = 150 rad/s",
        "omega_n = 3000 rad/s",
        1,
    );
    let emitted = hac::codegen::emit::simulation_tokens("ghv.spec", &src).unwrap();
    let text = emitted.tokens.to_string();
    let want = format!("RK4 with {} substeps", s.substeps);
    assert!(
        text.contains(&want),
        "generated simulation does not say `{want}`"
    );
    // The shipped actuators (150 rad/s) need no more than one substep: the goldens stand.
    let shipped = ghv_with("omega_n = 150 rad/s", "omega_n = 150 rad/s");
    let plant = hac_ghv::spec::ghv_plant(&shipped).unwrap();
    let s1 = hac::runtime::sim::stiffness::substeps_for(
        &plant,
        &plant.initial_state(),
        &vec![0.0; plant.input_len()],
        1e-3,
    )
    .unwrap();
    assert_eq!(s1.substeps, 1);
    // A trace with a right-elevator rate at twice its limit is caught.
    let mut trace = flight.trace;
    let w = trace.columns.len();
    let j = trace
        .columns
        .iter()
        .position(|c| c.name == "surface_rate.r_elv")
        .unwrap();
    let limit = spec
        .vehicle
        .as_ref()
        .unwrap()
        .get("actuators.rate_limit")
        .unwrap()[(0, 0)];
    trace.data[5 * w + j] = 2.0 * limit;
    let (t, why) = hac::sim::rate_limit_exceeded(&spec, &trace).unwrap();
    assert_eq!(t, trace.data[5 * w]);
    assert!(why.contains("surface_rate.r_elv"), "{why}");
}

/// Item 13: a UTF-8 byte-order mark gave a confusing syntax error; a 44 MB matrix literal took a
/// minute and 2.8 GB; huge numbers printed as 300-digit decimals; divergences named "inner
/// state 0".
#[test]
fn cosmetic_cases_read_well() {
    let plain = spec_with("-1", "1");
    assert!(compile(&format!("\u{feff}{plain}")).is_ok());
    // Too large: refused at once, pointing past the limit.
    let big = format!(
        "{plain}param big = [{}]\n",
        "1.2345678, ".repeat(hac::dsl::parse::MAX_SOURCE_BYTES / 11 + 1)
    );
    let started = std::time::Instant::now();
    let (code, _, msg) = only_error(&big);
    assert_eq!(code, "hac::size", "{msg}");
    assert!(started.elapsed().as_secs_f64() < 1.0);
    // Numbers in messages and summaries.
    assert_eq!(hac::dsl::diag::num(1e150), "1e150");
    assert_eq!(hac::dsl::diag::num(-2.5e-7), "-2.5e-7");
    assert_eq!(hac::dsl::diag::num(60.0), "60");
    let (_, _, msg) = only_error(&spec_with("-1", "-1e140"));
    assert!(msg.ends_with("found -1e140"), "{msg}");
}

/// Item 13: a divergence names the state that left its bound ("|v| = ..."), not its position
/// ("inner state 0").
#[test]
fn divergence_messages_name_the_state() {
    let spec =
        compile(&spec_with("-1", "1").replace("scenario a {", "scenario a {\n  initial v = 2e6\n"))
            .unwrap_or_else(|e| panic!("{}", e.plain()));
    let design = hac::synth::synthesize(&spec).unwrap();
    let flight = hac::sim::fly(&spec, &design, &spec.scenarios[0], 1).unwrap();
    let verdict = flight.verdict();
    assert!(verdict.contains("|v| = 2.000000e6 exceeds"), "{verdict}");
}

/// Item 4: a 200-state plant spent ten minutes in controllability checks before it was refused
/// for size; the size limits now come first. The plant is also uncontrollable (`B_p = 0`), so a
/// check that ran before the size limit would answer with its own error instead (after minutes):
/// the order is asserted by the error, not by a clock (speed is the synth bench's).
#[test]
fn size_limits_are_checked_before_any_work() {
    let n = 200;
    let names: Vec<String> = (0..n).map(|i| format!("s{i}")).collect();
    let src = format!(
        "units si
subsystem big {{
  states inner [{}]
  inputs [u]
  A_p = -eye({n})  B_p = zeros({n}, 1)
  measure s0
  regulate s0
  design {{
    rate = 100 Hz
    uncertainty {{ sign_Lambda = [1]  Psi_max = 1 }}
    inner {{ Q = eye({})  R = 1  Gamma = 1 }}
  }}
}}
",
        names.join(", "),
        n + 1
    );
    let spec = compile(&src).unwrap_or_else(|e| panic!("{}", e.plain()));
    let err = hac::synth::synthesize(&spec).unwrap_err();
    let text = format!("{err:?}");
    assert!(text.contains("more than the 24 hac designs for"), "{text}");
}
