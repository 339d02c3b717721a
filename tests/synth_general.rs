//! Synthesis beyond the thesis's three examples: plants of our own, each built for one class of
//! problem, with the physics that makes it a plant someone would design for.
//!
//! - every assumption's message on a plant that fails only that one (1D no longer shadowed by
//!   1'A);
//! - a square plant (p = m): what its route is, in the report's words, and that it flies;
//! - pure kinematic chains (a defective zero eigenvalue) no longer reported as unstable;
//! - every tolerance the certificate prints reads as a number a person can use;
//! - every documented design knob reaches the design.

use hac::dsl::spec::Spec;
use hac::synth::{self, assumptions, inner, SynthError};

fn compile(src: &str) -> Spec {
    hac::dsl::compile("plant.spec", src).unwrap_or_else(|e| panic!("{e}\n{src}"))
}

/// A one-subsystem spec around a plant body, with an inner design only.
fn inner_only(body: &str, signs: &str, q: &str) -> String {
    format!(
        "subsystem s {{\n{body}\n  design {{ rate = 100 Hz  uncertainty {{ sign_Lambda = {signs}  Psi_max = 1 }}\n    inner {{ Q = {q}  R = 1  Gamma = 1 }} }}\n}}\n"
    )
}

fn rejected(src: &str) -> SynthError {
    let spec = compile(src);
    match synth::synthesize_subsystem(&spec.subsystems[0]) {
        Ok(_) => panic!("accepted:\n{src}"),
        Err(e) => e,
    }
}

fn assumption_id(e: &SynthError) -> &'static str {
    match e {
        SynthError::Assumption { id, .. } => id,
        other => panic!("not an assumption failure: {other}"),
    }
}

// ------------------------------------------------------------------ one assumption at a time

/// A mass on a spring (k = 2, c = 3, m = 1) pushed by a force, its velocity regulated: at steady
/// state a force only displaces the mass, so a constant nonzero velocity cannot be held
/// (G(s) = s / ((s + 1)(s + 2)), a zero at s = 0). That is Assumption 1D, and only 1D: the plant
/// is controllable and observable and its CB has full rank. It used to be reported as "1'A,
/// mode at +0.000000", because the integrator's mode is then uncontrollable too.
#[test]
fn zero_at_the_origin_is_reported_as_1d_with_its_cause() {
    let e = rejected(&inner_only(
        "  states inner [pos, vel]  inputs [force]\n  A_p = [0, 1; -2, -3]  B_p = [0; 1]\n  measure pos, vel  regulate vel",
        "[1]",
        "1",
    ));
    assert_eq!(assumption_id(&e), "1D", "{e}");
    let msg = e.to_string();
    assert!(msg.contains("transmission zero at s = 0"), "{msg}");
    assert!(
        msg.contains("rank [A_p B_p; C_pz D_pz] = 2 < n_p + n_e = 3"),
        "{msg}"
    );
}

/// Two elevator halves driven by one mixer are one input twice: B has rank 1 < m = 2.
#[test]
fn redundant_actuators_are_reported_as_1c_rank_of_b() {
    let e = rejected(&inner_only(
        "  states inner [alpha, q]  inputs [left, right]\n  A_p = [-0.4, 1; -1.6, -0.4]  B_p = [-0.02, -0.02; -1.2, -1.2]\n  measure alpha, q  regulate q",
        "[1, 1]",
        "1",
    ));
    assert_eq!(assumption_id(&e), "1'C", "{e}");
    assert!(e.to_string().contains("B has rank 1 < m = 2"), "{e}");
}

/// Two rate gyros on the same axis are one measurement twice: C has rank 2 < p = 3.
#[test]
fn duplicate_sensors_are_reported_as_1c_rank_of_c() {
    let e = rejected(&inner_only(
        "  states inner [alpha, q]  inputs [elevator]\n  A_p = [-0.4, 1; -1.6, -0.4]  B_p = [-0.02; -1.2]\n  C_p = [0, 1; 0, 1]  C_pz = [0, 1]",
        "[1]",
        "1",
    ));
    assert_eq!(assumption_id(&e), "1'C", "{e}");
    assert!(e.to_string().contains("C has rank 2 < p = 3"), "{e}");
}

// ------------------------------------------------------------------------------ square plants

/// A heat exchanger with a bypass: the exchanger's temperature T follows the heating power
/// (T' = -T + heat), and the outlet mixes exchanger flow with bypass flow, so the regulated
/// outlet temperature is T + bypass (direct feedthrough). One measurement (T) and one integrator
/// for two inputs: p = m = 2, square.
const HEAT_EXCHANGER: &str = "subsystem hx {
  states inner [T]
  inputs [heat, bypass]
  A_p = -1  B_p = [1, 0]
  measure T
  C_pz = 1  D_pz = [0, 1]
  design {
    rate = 100 Hz
    uncertainty { sign_Lambda = [1, 1]  Psi_max = 1 }
    inner { Q = diag(0, 10)  R = 1  Gamma = 10 }
  }
}
scenario step \"outlet temperature step\" {
  duration = 20 s
  model = linear
  command T = step(1, at = 1 s)
  at 8 s: uncertainty { Lambda = diag(0.5, 0.7) }
  at 10 s: adaptation on
}
";

#[test]
fn square_plant_says_what_its_route_is_and_flies() {
    let spec = compile(HEAT_EXCHANGER);
    let design = synth::synthesize(&spec).unwrap_or_else(|e| panic!("{e:?}"));
    let d = &design.subsystems[0];
    assert!(d.assumptions.square);
    assert!(d.certificate.holds(), "{:?}", d.certificate.failed_hard());
    let f = d.assumptions.items.iter().find(|a| a.id == "1'F").unwrap();
    // The report says "square" and what follows from it, not "tall".
    assert!(f.detail.starts_with("p = m = 2: square."), "{}", f.detail);
    assert!(f.detail.contains("X is X22 alone"), "{}", f.detail);
    assert!(!f.detail.contains(": tall"), "{}", f.detail);
    assert_eq!(d.inner.x.nrows(), d.dims.n - d.dims.m);
    let sc = spec.scenario("step").unwrap();
    let fl = hac::sim::fly(&spec, &design, sc, 1).unwrap();
    assert!(fl.outcome.completed, "{}", fl.verdict());
    // Before the uncertainty the outlet temperature T + bypass holds the command: the integral
    // action is exact (measured 1e-9 K over [6, 8)).
    let (t, temp, bypass) = (
        fl.trace.column("t").unwrap(),
        fl.trace.column("T").unwrap(),
        fl.trace.column("u_bypass").unwrap(),
    );
    let worst = (0..t.len())
        .filter(|&i| (6.0..8.0).contains(&t[i]))
        .map(|i| (temp[i] + bypass[i] - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "outlet temperature off by {worst:e}");
}

// ----------------------------------------------------------- defective kinematics (item 4)

/// A quadrotor's longitudinal axis at hover: pitch rate q is the inner loop (torque input,
/// rotor damping -0.5 1/s), and the kinematics are a chain theta' = q, u' = -g theta, x' = u:
/// A_g is nilpotent of index 3, B_gd = 0. The nominal loop with the outer loop open has these
/// three integrators at s = 0 as one Jordan block, which the eigenvalue solver returns split by
/// up to eps^(1/3) ||A||. That is marginal, not unstable: the certificate must not warn.
#[test]
fn a_chain_of_kinematic_integrators_is_not_reported_as_unstable() {
    let src = "subsystem quad {
  states inner [q] outer [theta, u, x]
  inputs [torque]
  A_p = -0.5  B_p = 5  B_gd = zeros(1, 3)
  A_g = [0, 0, 0; -9.81, 0, 0; 0, 1, 0]  B_gp = [1; 0; 0]
  measure q  regulate q
  measure x  regulate x
  design {
    rate = 500 Hz
    uncertainty { sign_Lambda = [1]  Psi_max = 1 }
    inner { Q = diag(0, 100)  R = 1  Gamma = 1 }
    outer { Q = diag(0, 0, 0, 0, 0, 1)  R = 1 }
  }
}
";
    let spec = compile(src);
    let sub = &spec.subsystems[0];
    let plant = assumptions::augment(sub);
    assumptions::check(sub, &plant).unwrap();
    let design = inner::design(sub, &plant).unwrap();
    let (cert, modes) = synth::certify_inner(sub, &plant, &design);
    let check = cert
        .checks
        .iter()
        .find(|c| c.name.starts_with("nominal loop with B_gd and kinematics"))
        .expect("the coupled-loop check is made");
    assert!(check.holds, "{check:?}");
    // With the tolerance of a semisimple eigenvalue (1e-9 of the norm) the split alone would
    // be reported as an unstable loop.
    let old_tol = check.bound / (16.0 * 7.0 * f64::EPSILON).cbrt() * 1e-9;
    eprintln!(
        "chain: abscissa {:e}, tolerance {:e}, semisimple tolerance {old_tol:e}",
        check.value, check.bound
    );
    // Measured: 1.7e-6 against 7.4e-8.
    assert!(
        check.value > old_tol,
        "the split no longer shows: {check:?}"
    );
    // Three eigenvalues at s = 0 (the chain), the rest stable.
    let coupled = modes.coupled.expect("has kinematics");
    let near_zero = coupled.iter().filter(|z| z.norm() < 1e-3).count();
    assert_eq!(near_zero, 3, "{coupled:?}");
    // The tolerance widened because of the Jordan block, not for every matrix: a stable
    // semisimple loop keeps 1e-9 of its norm.
    let m = nalgebra::DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -2.0]);
    let tol = hac::synth::numeric::marginal_tolerance(&m, 1e-9).unwrap();
    assert!((tol - 1e-9 * m.norm().max(1.0)).abs() < 1e-24, "{tol}");
}

/// The consistent pendulum's coupled loop is genuinely unstable (+2.67): still reported.
#[test]
fn a_genuinely_unstable_coupled_loop_is_still_reported() {
    let spec = hac::dsl::load(format!(
        "{}/specs/pendulum.spec",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let d = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    let check = d
        .certificate
        .checks
        .iter()
        .find(|c| c.name.starts_with("nominal loop with B_gd and kinematics"))
        .unwrap();
    assert!(!check.holds && !check.hard, "{check:?}");
    assert!(check.value > 2.0 && check.bound < 1e-3, "{check:?}");
}

// --------------------------------------------------------- tolerances that mean something

/// Every bound the certificate prints is zero or a number of sensible size: a relative
/// tolerance of a quantity whose scale is zero used to print as 2.225074e-317.
#[test]
fn every_printed_tolerance_is_a_usable_number() {
    let mut specs: Vec<(String, Spec)> = ["pendulum", "pendulum-as-printed", "b747", "ghv"]
        .iter()
        .map(|n| {
            (
                n.to_string(),
                hac::dsl::load(format!("{}/specs/{n}.spec", env!("CARGO_MANIFEST_DIR"))).unwrap(),
            )
        })
        .collect();
    specs.push(("heat exchanger".into(), compile(HEAT_EXCHANGER)));
    specs.push(("lateral".into(), compile(LATERAL_ALL_OUTER_MEASURED)));
    specs.push(("path".into(), compile(&path_plant(false))));
    specs.push(("remark6".into(), compile(&with_remark6("pendulum", "on"))));
    let mut seen = 0;
    for (name, spec) in &specs {
        let design = synth::synthesize(spec).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        for d in &design.subsystems {
            for c in &d.certificate.checks {
                seen += 1;
                assert!(
                    c.bound == 0.0 || (c.bound.is_finite() && c.bound.abs() > 1e-100),
                    "{name}/{}: `{}` bound {:e}",
                    d.name,
                    c.name,
                    c.bound
                );
            }
            if let Some(o) = &d.outer {
                for tol in [o.theorem5.tol_376, o.theorem5.tol_381] {
                    assert!(
                        tol == 0.0 || tol.abs() > 1e-100,
                        "{name}/{}: Theorem 5 tolerance {tol:e}",
                        d.name
                    );
                }
            }
        }
    }
    assert!(seen > 100, "{seen} checks");
}

// ------------------------------------------------------------- every knob reaches the design

/// A spec matrix literal of `m` (full precision).
fn literal(m: &nalgebra::DMatrix<f64>) -> String {
    let rows: Vec<String> = m
        .row_iter()
        .map(|r| {
            r.iter()
                .map(|v| format!("{v:e}"))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .collect();
    format!("[{}]", rows.join("; "))
}

/// Everything a design hands on: design.json and the runtime's controller data (sample rate,
/// discretisation, limiter) for every limiter.
fn fingerprint(src: &str) -> Result<String, String> {
    let spec = hac::dsl::compile("b747.spec", src).map_err(|e| e.to_string())?;
    let design = synth::synthesize(&spec).map_err(|e| format!("{e:?}"))?;
    let mut out = hac::synth_report::design_json("b747.spec", &spec, &design).to_string();
    for (sub, d) in spec.subsystems.iter().zip(&design.subsystems) {
        for lim in std::iter::once(None).chain(sub.limiters.iter().map(|l| Some(l.name.as_str()))) {
            let data = hac::codegen::bridge::controller::controller_data(sub, d, lim)
                .map_err(|e| e.to_string())?;
            out.push_str(&format!("{data:?}"));
        }
    }
    Ok(without_timings(&out))
}

/// The solver reports carry wall-clock solve times, which differ from run to run.
fn without_timings(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find("solve_time: ") {
        let (head, tail) = rest.split_at(i + "solve_time: ".len());
        out.push_str(head);
        let end = tail
            .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | 'e' | '-' | '+')))
            .unwrap_or(tail.len());
        rest = &tail[end..];
    }
    out.push_str(rest);
    out
}

/// Keys documented in a fenced block of docs/spec-language.md that follows `heading`.
fn documented_keys(heading: &str) -> Vec<String> {
    let doc = std::fs::read_to_string(format!(
        "{}/docs/spec-language.md",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let start = doc
        .find(heading)
        .unwrap_or_else(|| panic!("no `{heading}`"));
    let block = doc[start..].split("```").nth(1).unwrap();
    let mut keys = Vec::new();
    let mut section: Vec<&str> = Vec::new();
    for line in block.lines() {
        let code = line.split('#').next().unwrap_or("");
        let comment = line.split_once('#').map_or("", |(_, c)| c);
        // Keys in the code part, and in comments of the form "or by blocks: X11 = ...".
        for part in [code, comment] {
            let words: Vec<&str> = part.split_whitespace().collect();
            for w in words.windows(2) {
                if w[1] == "=" && w[0].chars().all(|c| c.is_alphanumeric() || c == '_') {
                    let prefix = section.last().map_or(String::new(), |s| format!("{s}."));
                    keys.push(format!("{prefix}{}", w[0]));
                }
            }
        }
        for w in code.split_whitespace().collect::<Vec<_>>().windows(2) {
            if w[1] == "{" {
                section.push(w[0]);
            }
        }
        if code.contains('}') {
            for _ in 0..code.matches('}').count() {
                section.pop();
            }
        }
        if code.trim_start().starts_with("limit ") {
            keys.push("limiter.limit".into());
        }
    }
    keys.sort();
    keys.dedup();
    keys
}

/// Every design knob the spec language documents changes what the design hands on, on the 747
/// (the shipped spec that has an outer loop, a given X_D and a limiter): a knob that is parsed
/// and documented but never reaches synthesis (as `outer { objective }` once did) fails here, and
/// a newly documented knob without a row in the table fails too.
#[test]
fn every_documented_design_knob_changes_the_design() {
    let base_src =
        std::fs::read_to_string(format!("{}/specs/b747.spec", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let spec = compile(&base_src);
    let base_design = synth::synthesize(&spec).unwrap();
    let d = &base_design.subsystems[0];
    let o = d.outer.as_ref().unwrap();
    let lim = &d.limiters[0].1;
    let kbar = literal(&(&o.forward.k_bar * 1.05));
    let q_g = literal(&(&o.q_g * 0.5));
    let q_bar = literal(&(&lim.q_bar * 2.0));
    let outer_q = "Q = diag(0, 10, 0, 0, 10, 10)  R = 1e8";
    // (documented key, text in specs/b747.spec, replacement)
    let table: Vec<(&str, &str, String)> = vec![
        ("design.rate", "rate = 1 kHz", "rate = 500 Hz".into()),
        (
            "design.sign_Lambda",
            "sign_Lambda = [1]",
            "sign_Lambda = [-1]".into(),
        ),
        (
            "design.Psi_max",
            "Psi_max = 1000 }",
            "Psi_max = 500 }".into(),
        ),
        (
            "inner.Q",
            "Q = diag(0, 0, 1000)",
            "Q = diag(0, 0, 2000)".into(),
        ),
        (
            "inner.R",
            "Q = diag(0, 0, 1000)  R = 1",
            "Q = diag(0, 0, 1000)  R = 2".into(),
        ),
        ("inner.X", "X = [1.0005, 1; 1, 2199]", "X = auto".into()),
        (
            "inner.X11",
            "X = [1.0005, 1; 1, 2199]",
            "X11 = 1.002  X12 = 1  X22 = 2199".into(),
        ),
        (
            "inner.X12",
            "X = [1.0005, 1; 1, 2199]",
            "X11 = 1.0005  X12 = 0.9  X22 = 2199".into(),
        ),
        (
            "inner.X22",
            "X = [1.0005, 1; 1, 2199]",
            "X11 = 1.0005  X12 = 1  X22 = auto".into(),
        ),
        (
            "inner.objective",
            "      objective = min_norm\n      Gamma",
            "      objective = min_spectral_norm\n      Gamma".into(),
        ),
        (
            "inner.remark6",
            "      objective = min_norm\n      Gamma",
            "      objective = min_norm\n      remark6 = 0.3\n      Gamma".into(),
        ),
        ("inner.Gamma", "Gamma = 1e4", "Gamma = 2e4".into()),
        (
            "outer.Q",
            outer_q,
            "Q = diag(0, 20, 0, 0, 10, 10)  R = 1e8".into(),
        ),
        (
            "outer.R",
            outer_q,
            "Q = diag(0, 10, 0, 0, 10, 10)  R = 2e8".into(),
        ),
        ("outer.Kbar", outer_q, format!("Kbar = {kbar}")),
        (
            "outer.X_D",
            "X_D = [100, 0; 0, 100]",
            "X_D = [200, 0; 0, 100]".into(),
        ),
        (
            "outer.P_Lambda",
            "P_Lambda = eye(2)",
            "P_Lambda = diag(2, 1)".into(),
        ),
        ("outer.Q_g", "Q_g = auto", format!("Q_g = {q_g}")),
        (
            "outer.objective",
            "      objective = min_norm\n    }\n  }",
            "      objective = min_spectral_norm\n    }\n  }".into(),
        ),
        ("limiter.Q_bar", "Q_bar = auto", format!("Q_bar = {q_bar}")),
        ("limiter.k_r", "k_r = 1", "k_r = 0.5".into()),
        ("limiter.R_lim", "R_lim = 1 ", "R_lim = 2 ".into()),
        ("limiter.limit", "inside 12 deg/s", "inside 10 deg/s".into()),
    ];
    let mut documented = documented_keys("### Design knobs");
    documented.extend(documented_keys("### State limiters"));
    for key in &documented {
        // `design` and `limiter` open blocks; the knobs are what is inside them.
        assert!(
            table.iter().any(|(k, _, _)| k == key),
            "documented knob `{key}` has no row in this test (documented: {documented:?})"
        );
    }
    let base = fingerprint(&base_src).unwrap();
    assert_eq!(
        base,
        fingerprint(&base_src).unwrap(),
        "the fingerprint is not deterministic"
    );
    for (key, from, to) in &table {
        assert_eq!(
            base_src.matches(from).count(),
            1,
            "`{from}` is not unique in b747.spec"
        );
        let src = base_src.replacen(from, to, 1);
        let changed = fingerprint(&src).unwrap_or_else(|e| panic!("{key}: {e}"));
        assert_ne!(
            changed, base,
            "knob `{key}` ({to}) does not change the design"
        );
    }
}

/// The settings named in the first column of the markdown table after `heading` in
/// docs/spec-language.md (`| \`min\`, \`max\` | ...` gives `min` and `max`).
fn documented_table_keys(heading: &str) -> Vec<String> {
    let doc = std::fs::read_to_string(format!(
        "{}/docs/spec-language.md",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let start = doc
        .find(heading)
        .unwrap_or_else(|| panic!("no `{heading}`"));
    let mut keys = Vec::new();
    let mut in_table = false;
    for line in doc[start..].lines() {
        if line.starts_with('|') {
            in_table = true;
            let first = line.split('|').nth(1).unwrap_or("");
            keys.extend(first.split('`').skip(1).step_by(2).map(str::to_string));
        } else if in_table {
            break;
        }
    }
    keys
}

/// Everything a spec with actuators hands on: the design and controller data (as
/// [`fingerprint`]) and the linear plant the scenarios fly, which carries the actuator models.
fn fingerprint_with_plant(src: &str) -> Result<String, String> {
    let mut out = fingerprint(src)?;
    let spec = hac::dsl::compile("b747-actuators.spec", src).map_err(|e| e.to_string())?;
    let plant =
        hac::codegen::bridge::scenario::linear_plant(&spec, true).map_err(|e| e.to_string())?;
    out.push_str(&format!("{plant:?}"));
    Ok(out)
}

/// The knobs of the robust law and the actuator settings (docs/spec-language.md, "Robust
/// adaptation knobs" and "Actuators") each change what the design hands on or the plant the
/// scenarios fly, on specs/b747-actuators.spec (limited elevator, projection, hedging): a knob
/// that is parsed and documented but reaches neither fails here, and so does a newly documented
/// one without a row. `absolute` is not in the table: it needs a vehicle's trim, which this spec
/// has not (dsl/tests/actuators.rs tests it against the GHV).
#[test]
fn every_robust_knob_and_actuator_setting_changes_the_design_or_the_plant() {
    let base_src = std::fs::read_to_string(format!(
        "{}/specs/b747-actuators.spec",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let act = "rate = 40 deg/s }";
    // (documented key, text in specs/b747-actuators.spec, replacement)
    let table: Vec<(&str, &str, &str)> = vec![
        (
            "uncertainty.sign_Lambda",
            "sign_Lambda = [1]",
            "sign_Lambda = [-1]",
        ),
        ("uncertainty.Psi_max", "Psi_max = 1000", "Psi_max = 800"),
        (
            "uncertainty.Lambda_min",
            "Lambda_min = 0.5",
            "Lambda_min = 0.4",
        ),
        (
            "uncertainty.Lambda_max",
            "Lambda_min = 0.5",
            "Lambda_min = 0.5  Lambda_max = 1.5",
        ),
        ("inner.Q", "Q = diag(0, 0, 1000)", "Q = diag(0, 0, 2000)"),
        (
            "inner.R",
            "Q = diag(0, 0, 1000)  R = 1",
            "Q = diag(0, 0, 1000)  R = 2",
        ),
        ("inner.Gamma", "Gamma = 1e6   ", "Gamma = 2e6   "),
        ("inner.projection", "projection = auto", "projection = 5000"),
        (
            "inner.projection_tolerance",
            "projection = auto",
            "projection = auto  projection_tolerance = 0.5",
        ),
        (
            "inner.saturation",
            "saturation = hedge",
            "saturation = freeze",
        ),
        (
            "inner.anti_windup",
            "saturation = hedge",
            "saturation = hedge  anti_windup = 0.5 s",
        ),
        ("min", "min = -20 deg", "min = -15 deg"),
        ("max", "max = 20 deg", "max = 15 deg"),
        ("rate", "rate = 40 deg/s", "rate = 30 deg/s"),
        ("bandwidth", act, "rate = 40 deg/s  bandwidth = 50 rad/s }"),
    ];
    let mut documented = documented_keys("### Robust adaptation knobs");
    documented.extend(documented_table_keys("### Actuators"));
    for key in &documented {
        assert!(
            key == "absolute" || key == "damping" || table.iter().any(|(k, _, _)| k == key),
            "documented setting `{key}` has no row in this test (documented: {documented:?})"
        );
    }
    let base = fingerprint_with_plant(&base_src).unwrap();
    for (key, from, to) in &table {
        assert_eq!(
            base_src.matches(from).count(),
            1,
            "`{from}` is not unique in b747-actuators.spec"
        );
        let src = base_src.replacen(from, to, 1);
        let changed = fingerprint_with_plant(&src).unwrap_or_else(|e| panic!("{key}: {e}"));
        assert_ne!(changed, base, "`{key}` ({to}) changes nothing");
    }
    // `damping` needs a bandwidth: it must change a second-order actuator from a first-order one.
    let first = base_src.replacen(act, "rate = 40 deg/s  bandwidth = 50 rad/s }", 1);
    let second = base_src.replacen(
        act,
        "rate = 40 deg/s  bandwidth = 50 rad/s  damping = 0.7 }",
        1,
    );
    assert_ne!(
        fingerprint_with_plant(&first).unwrap(),
        fingerprint_with_plant(&second).unwrap(),
        "`damping` changes nothing"
    );
}

/// design.json carries the bases a given X is written in, and the recipe of
/// docs/spec-language.md ("How to compute a valid X") applied to the JSON's own matrices
/// reproduces hac's verdict on the pendulum's printed X: on the boundary of (2.43), inside it
/// once Q_x is backed off as reported.
#[test]
fn design_json_carries_the_bases_of_x_and_the_recipe_works_from_it() {
    let path = format!("{}/specs/pendulum.spec", env!("CARGO_MANIFEST_DIR"));
    let spec = hac::dsl::load(&path).unwrap();
    let design = synth::synthesize(&spec).unwrap();
    let json = hac::synth_report::design_json("pendulum.spec", &spec, &design);
    let inner = &json["subsystems"][0]["inner"];
    let bases = inner["steps"]["bases"].as_str().unwrap();
    assert!(
        bases.contains("ker C") && bases.contains("Xi^-1"),
        "{bases}"
    );
    // A 1x1 matrix is written as a number.
    let mat = |v: &serde_json::Value| {
        let rows: Vec<Vec<f64>> = match v.as_f64() {
            Some(x) => vec![vec![x]],
            None => serde_json::from_value(v.clone()).unwrap(),
        };
        let (r, c) = (rows.len(), rows.first().map_or(0, |x| x.len()));
        nalgebra::DMatrix::from_fn(r, c, |i, j| rows[i][j])
    };
    let (a22, a32, x, m, qx) = (
        mat(&inner["steps"]["A22"]),
        mat(&inner["steps"]["A32"]),
        mat(&inner["X"]),
        mat(&inner["steps"]["M"]),
        mat(&inner["Qx"]),
    );
    let pm = x.nrows() - a32.nrows();
    let (x12, x22) = (
        x.view((0, pm), (pm, a32.nrows())).into_owned(),
        x.view((pm, pm), (a32.nrows(), a32.nrows())).into_owned(),
    );
    let lhs = |scale: f64| {
        let z = a32.transpose() * &x22
            + &x22 * &a32
            + a22.transpose() * &x12
            + x12.transpose() * &a22
            + m.transpose() * &qx * &m * scale;
        z.symmetric_eigenvalues().max()
    };
    let scale = inner["Qx_scale"].as_f64().unwrap();
    let q = (m.transpose() * &qx * &m).norm();
    assert!(
        lhs(1.0).abs() <= 1e-12 * q,
        "the printed X is on the boundary: {}",
        lhs(1.0)
    );
    assert!(
        lhs(scale) < 0.0,
        "inside with the reported back-off {scale}: {}",
        lhs(scale)
    );
}

// ----------------------------------------- outer loops where (3.44) is rank deficient (item 1)

/// A transport's lateral-directional axis (stability derivatives of a large jet at cruise, V =
/// 250 m/s): roll and yaw rate measured and regulated, sideslip unmeasured, bank and heading
/// both measured, gravity coupling g/V phi into the sideslip equation (B_gd != 0). Every outer
/// state is measured (Pi_B empty) and the unmeasured sideslip does not enter the kinematics
/// (phi' = p, psi' = r: Pi_A = 0), so (3.44) has rank 0: there is no P (3.48), but nothing
/// needs it. It used to be refused with a hint to measure more.
const LATERAL_ALL_OUTER_MEASURED: &str = "units si
param V = 250
param g = 9.81
subsystem lateral {
  states inner [beta, p, r] outer [phi, psi]
  inputs [aileron, rudder]
  A_p = [-0.12, 0, -1; -2.5, -1.2, 0.4; 1.1, -0.06, -0.25]
  B_p = [0, 0; 0.6, 0.12; 0.02, -0.45]
  B_gd = [g/V, 0; 0, 0; 0, 0]
  A_g = zeros(2, 2)
  B_gp = [0, 1, 0; 0, 0, 1]
  measure p, r   regulate p, r
  measure phi, psi   regulate psi
  design {
    rate = 100 Hz
    uncertainty { sign_Lambda = [1, 1]  Psi_max = 0.5 }
    inner { Q = diag(0, 0, 0, 10, 10)  R = 1  Gamma = 1 }
    outer { Q = diag(0, 0, 0, 0, 0, 1, 1, 1)  R = 1  X_D = auto }
  }
}
scenario heading \"heading step\" {
  duration = 60 s
  model = linear
  command psi = step(0.1, at = 1 s)
}
";

#[test]
fn rank_deficient_344_that_nothing_needs_is_certified_and_flies() {
    let spec = compile(LATERAL_ALL_OUTER_MEASURED);
    let design = synth::synthesize(&spec).unwrap_or_else(|e| panic!("{e:?}"));
    let d = &design.subsystems[0];
    let o = d.outer.as_ref().unwrap();
    assert_eq!(o.theorem5.rank_344, 0);
    assert_eq!(o.theorem5.route, synth::outer::Theorem5Route::Direct);
    assert!(d.certificate.holds(), "{:?}", d.certificate.failed_hard());
    // The rank check is reported, but as what it is: not needed.
    let rank = d
        .certificate
        .checks
        .iter()
        .find(|c| c.name.contains("rank (3.44)"))
        .unwrap();
    assert!(!rank.holds && !rank.hard, "{rank:?}");
    assert!(o.cross_term_residual < 1e-12, "{}", o.cross_term_residual);
    let fl = hac::sim::fly(&spec, &design, spec.scenario("heading").unwrap(), 1).unwrap();
    assert!(fl.outcome.completed, "{}", fl.verdict());
    // Measured: heading within 1.1e-6 rad of the 0.1 rad command over [30, 60) s.
    let (t, psi) = (
        fl.trace.column("t").unwrap(),
        fl.trace.column("psi").unwrap(),
    );
    let worst = (0..t.len())
        .filter(|&i| t[i] >= 30.0)
        .map(|i| (psi[i] - 0.1).abs())
        .fold(0.0, f64::max);
    eprintln!("lateral heading error over [30, 60) s: {worst:e} rad");
    assert!(worst < 1e-3, "heading error {worst:e} rad");
}

/// The 747 of Sec. 3.7.2 with only the pitch attitude measured in the outer loop: the altitude
/// integrates V (theta - alpha) with alpha unmeasured, so it is unobservable, (3.41) forces
/// P_g = 0 on it and no P_g > 0 exists. Refused by the condition that fails, not by (3.44).
#[test]
fn an_unobservable_outer_state_fails_by_the_condition_the_proof_needs() {
    let path = format!("{}/specs/b747.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    let cut = src.find("\nscenario").unwrap();
    let body = src[..cut]
        .replacen("X_D = [100, 0; 0, 100]", "X_D = auto", 1)
        .replacen("measure  q, h", "measure  q, theta", 1);
    assert!(
        body.contains("measure  q, theta"),
        "b747.spec changed its outputs"
    );
    let spec = compile(&body);
    let e = synth::synthesize_subsystem(&spec.subsystems[0]).expect_err("altitude unobservable");
    let msg = e.to_string();
    assert!(msg.contains("(3.41)"), "{msg}");
    assert!(!msg.contains("rank condition (3.44) fails"), "{msg}");
}

/// The pendulum cart turned into a gantry crane (the load hangs below the cart: B_gd's gravity
/// terms change sign) with only the cart measured, velocity and position, the load angle not.
/// (3.44) is rank deficient (x integrates x_dot) but (3.41) has a positive solution (Pi_C != 0
/// anchors P_g) and the design certifies; the upright pendulum with the same sensors is refused
/// by (3.41)-(3.42), the thesis's reason for measuring the pendulum's position (Sec. 3.7.1).
#[test]
fn rank_deficient_344_with_the_coupling_anchoring_p_g() {
    let path = format!("{}/specs/pendulum.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    let cut = src.find("\nscenario").unwrap();
    let cart_only = src[..cut]
        .replacen("measure  x_dot, x_pend", "measure  x_dot, x", 1)
        .replacen("regulate x_dot, x_pend", "regulate x_dot, x", 1);
    assert!(
        cart_only.contains("measure  x_dot, x\n"),
        "pendulum.spec changed its outputs"
    );
    let crane = cart_only
        .replacen("B_gd = [M_t*m*g*l/mu, 0;", "B_gd = [-M_t*m*g*l/mu, 0;", 1)
        .replacen("m^2*g*l^2/mu, 0]", "-m^2*g*l^2/mu, 0]", 1);
    let spec = compile(&crane);
    let d = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap_or_else(|e| panic!("{e}"));
    let o = d.outer.as_ref().unwrap();
    assert_eq!(o.theorem5.route, synth::outer::Theorem5Route::Direct);
    assert!(d.certificate.holds(), "{:?}", d.certificate.failed_hard());
    assert!(o.closed_loop.spectral_abscissa < 0.0);
    assert!(o.pi_c.norm() > 0.0, "Pi_C anchors P_g here");
    let upright = compile(&cart_only);
    let e = synth::synthesize_subsystem(&upright.subsystems[0]).expect_err("upright: refused");
    assert!(e.to_string().contains("(3.41)-(3.42)"), "{e}");
}

// ------------------------------------------------------ scale-aware automatic P_g (item 6)

/// A ship's (or skid-to-turn vehicle's) horizontal path: inner sway-yaw dynamics [beta, r]
/// with the rudder as input, heading psi' = r and cross-track y' = V (psi + beta),
/// B_gd = 0. Designed twice, with the cross-track in m and in ft (and its LQR weight converted),
/// the automatic P_g must give the same physical controller: S_g per ft is S_g per m times
/// 0.3048. The old automatic choice (P_g = I in whatever units) does not have this property.
fn path_plant(ft: bool) -> String {
    let (v, unit) = if ft {
        (10.0 / 0.3048, 0.3048)
    } else {
        (10.0, 1.0)
    };
    let wy = 0.01 * unit * unit;
    format!(
        "units si
subsystem path {{
  states inner [beta, r] outer [psi, y]
  inputs [rudder]
  A_p = [-0.8, -1; 0.3, -0.6]
  B_p = [0.05; -0.4]
  B_gd = zeros(2, 2)
  A_g = [0, 0; {v}, 0]
  B_gp = [0, 1; {v}, 0]
  measure r   regulate r
  measure y   regulate y
  design {{
    rate = 100 Hz
    uncertainty {{ sign_Lambda = [1]  Psi_max = 0.2 }}
    inner {{ Q = diag(0, 0, 10)  R = 1  Gamma = 1 }}
    outer {{ Q = diag(0, 0, 0, 1, {wy}, {wy})  R = 1  X_D = auto }}
  }}
}}
"
    )
}

#[test]
fn automatic_p_g_does_not_depend_on_the_units_of_the_outer_states() {
    let design = |ft: bool| {
        let src = path_plant(ft);
        let spec = compile(&src);
        synth::synthesize_subsystem(&spec.subsystems[0]).unwrap_or_else(|e| panic!("{e}\n{src}"))
    };
    let (m, f) = (design(false), design(true));
    for d in [&m, &f] {
        assert!(d.certificate.holds(), "{:?}", d.certificate.failed_hard());
    }
    let (om, of) = (m.outer.as_ref().unwrap(), f.outer.as_ref().unwrap());
    assert!(matches!(
        om.x_d_source,
        synth::outer::XdSource::Direct { .. }
    ));
    // S_g maps the measured cross-track error (one column) to the inner command.
    let (sm, sf) = (&om.s_g, &of.s_g);
    let rel = (sf - sm * 0.3048).norm() / (sm * 0.3048).norm();
    assert!(
        rel < 1e-6,
        "S_g per ft {sf} vs per m {sm} * 0.3048 (relative {rel:e})"
    );
    // Measured: -0.806 per m, against the forward loop's own -0.465 per m on y (and -10.3 per
    // rad on psi): the same size, as the rule intends.
    let (_, d_f2, _) = om.forward.blocks(&om.dims);
    assert!(
        sm[(0, 0)].abs() < 10.0 * d_f2.abs().max(),
        "S_g {sm} out of proportion to D_f2 {d_f2}"
    );
}

// ------------------------------------------------------------------ Remark 6 as a knob (item 7)

fn with_remark6(spec: &str, value: &str) -> String {
    let src = std::fs::read_to_string(format!("{}/specs/{spec}.spec", env!("CARGO_MANIFEST_DIR")))
        .unwrap();
    let out = src.replacen(
        "      objective = min_norm\n      Gamma",
        &format!("      objective = min_norm\n      remark6 = {value}\n      Gamma"),
        1,
    );
    assert_ne!(out, src, "{spec}.spec changed its inner block");
    out
}

fn remark6_check(d: &synth::SubsystemDesign) -> &synth::Check {
    d.certificate
        .checks
        .iter()
        .find(|c| c.source == "Remark 6" && c.name.contains("Hurwitz"))
        .expect("Remark 6 is checked")
}

/// The pendulum's minimum-norm L violates Remark 6 (+0.51, THESIS-NOTES B); `remark6 = on`
/// imposes it on the LMI, and the certificate then holds it as a hard condition.
#[test]
fn remark6_on_enforces_it_where_min_norm_violates_it() {
    let base = hac::dsl::load(format!(
        "{}/specs/pendulum.spec",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let d0 = synth::synthesize_subsystem(&base.subsystems[0]).unwrap();
    let c0 = remark6_check(&d0);
    assert!(!c0.holds && !c0.hard && c0.value > 0.5, "{c0:?}");
    let spec = compile(&with_remark6("pendulum", "on"));
    let d = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    assert!(d.certificate.holds(), "{:?}", d.certificate.failed_hard());
    let c = remark6_check(&d);
    assert!(c.holds && c.hard && c.value < 0.0, "{c:?}");
    // A decay rate is honoured as a margin: the abscissa is below -rate.
    let spec = compile(&with_remark6("pendulum", "0.1"));
    let d = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    let c = remark6_check(&d);
    assert!(c.holds && c.value < -0.1, "{c:?}");
}

/// A decay the LMI cannot give is a failure that says what to change.
#[test]
fn remark6_that_cannot_hold_is_a_named_failure() {
    let spec = compile(&with_remark6("pendulum", "1000"));
    let e = synth::synthesize_subsystem(&spec.subsystems[0]).expect_err("cannot hold");
    let msg = e.to_string();
    assert!(msg.contains("Remark 6 cannot be enforced"), "{msg}");
    assert!(msg.contains("remark6 = off"), "{msg}");
}

/// Seeded random admissible plants (stable, minimum-phase, one input, one regulated output, the
/// last state unmeasured): with the minimum-norm L some violate Remark 6; with `remark6 = on`
/// every one that certifies satisfies it, and every one that does not is refused naming it.
#[test]
fn remark6_on_random_admissible_plants() {
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut tried, mut violated, mut enforced, mut refused) = (0, 0, 0, 0);
    while tried < 40 {
        let a: Vec<f64> = (0..9).map(|_| next() * 3.0).collect();
        let b: Vec<f64> = (0..3).map(|_| next()).collect();
        let body = format!(
            "  states inner [x1, x2, x3]  inputs [u]\n  A_p = [{}, {}, {}; {}, {}, {}; {}, {}, {}]\n  B_p = [{}; {}; {}]\n  measure x1, x2  regulate x1",
            a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], b[0], b[1], b[2]
        );
        let plain = inner_only(&body, "[1]", "diag(1, 1, 1, 10)");
        let spec = compile(&plain);
        let Ok(d) = synth::synthesize_subsystem(&spec.subsystems[0]) else {
            continue; // not admissible (an assumption fails): not a sample
        };
        tried += 1;
        if !remark6_check(&d).holds {
            violated += 1;
        }
        let forced = plain.replacen("Gamma = 1", "remark6 = on  Gamma = 1", 1);
        match synth::synthesize_subsystem(&compile(&forced).subsystems[0]) {
            Ok(d) => {
                let c = remark6_check(&d);
                assert!(c.holds && c.hard, "{forced}\n{c:?}");
                enforced += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("Remark 6"), "{forced}\n{e}");
                refused += 1;
            }
        }
    }
    eprintln!(
        "remark6: {tried} admissible plants, {violated} violate it with min-norm L; enforced on {enforced}, refused on {refused}"
    );
    // Measured: 7 of 40 violate it with the minimum-norm L; all 40 certify with it enforced
    // (the 7 through the joint SDP of synth::remark6).
    assert!(violated > 0, "the sample never exercises Remark 6");
    assert_eq!(enforced, tried, "refused on {refused} of {tried}");
}
