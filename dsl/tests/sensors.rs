//! Issue 14 item 7 in the spec language: `sensor OUTPUT { min max }`, the range a measurement the
//! controller reads must lie in. Each construct lowers to the spec types in base units, and each
//! bad input is one located error: its code, its message and the text its span points at.

const DEG: f64 = std::f64::consts::PI / 180.0;

/// A valid spec with a measured state in deg/s, one without a unit, a regulated one and an
/// outer measured output. `SENSORS` is replaced by subsystem items.
const BASE: &str = "units si
subsystem s {
  states inner [q: deg/s, w] outer [theta: deg]
  inputs [elevator: deg]
  A_p = [-1, 0; 0, -2]  B_p = [1; 1]
  A_g = zeros(1, 1)  B_gp = [1, 0]  B_gd = zeros(2, 1)
  measure q, w, theta
  regulate w, theta
  SENSORS
  design {
    rate = 100 Hz
    uncertainty { sign_Lambda = [1]  Psi_max = 10 }
    inner { Q = eye(3)  R = 1  Gamma = 1 }
    outer { Q = eye(5)  R = 1 }
  }
}
";

fn with(sensors: &str) -> String {
    BASE.replace("SENSORS", sensors)
}

/// `(code, text at the span, message, help)` of the one error of `src`.
fn only_error(src: &str) -> (&'static str, String, String, String) {
    let e = hac_dsl::compile("t.spec", src).expect_err("accepted");
    assert_eq!(e.errors.len(), 1, "{}", e.plain());
    let err = &e.errors[0];
    (
        err.code,
        src[err.span.start..err.span.end].to_string(),
        err.message.clone(),
        err.help.clone().unwrap_or_default(),
    )
}

#[test]
fn ranges_lower_in_base_units_for_every_input_the_step_reads() {
    let src = with(
        "sensor q { min = -100 deg/s  max = 100 deg/s }\n  sensor w { max = 3 }\n  \
         sensor theta { min = -30 deg  max = 45 deg }",
    );
    let spec = hac_dsl::compile("t.spec", &src).unwrap_or_else(|e| panic!("{}", e.plain()));
    let s = &spec.subsystems[0];
    assert_eq!(s.sensors.len(), 3);
    let q = s.ranges(&["q".to_string()])[0];
    assert!((q.0 + 100.0 * DEG).abs() < 1e-15 && (q.1 - 100.0 * DEG).abs() < 1e-15);
    // w is both measured and regulated: one range for both.
    assert_eq!(s.ranges(&s.regulated)[0], (f64::NEG_INFINITY, 3.0));
    assert_eq!(s.ranges(&["w".to_string()])[0], (f64::NEG_INFINITY, 3.0));
    let th = s.ranges(&s.outer_measured)[0];
    assert!((th.0 + 30.0 * DEG).abs() < 1e-15 && (th.1 - 45.0 * DEG).abs() < 1e-15);
    // Without a sensor block, no range.
    let plain = hac_dsl::compile("t.spec", &with("")).unwrap();
    assert_eq!(
        plain.subsystems[0].ranges(&plain.subsystems[0].measured),
        vec![(f64::NEG_INFINITY, f64::INFINITY); 2]
    );
}

#[test]
fn a_sensor_for_something_the_controller_does_not_read_is_refused_with_a_suggestion() {
    let (code, at, msg, help) = only_error(&with("sensor qq { max = 1 }"));
    assert_eq!((code, at.as_str()), ("hac::unknown-name", "qq"));
    assert!(msg.contains("not a measured or regulated output"), "{msg}");
    assert!(help.contains("`q`"), "{help}");
    let (_, _, _, help) = only_error(&with("sensor elevator { max = 1 }"));
    assert!(help.contains("q, w") || help.contains("`q`"), "{help}");
}

#[test]
fn bad_ranges_are_located() {
    let (code, at, msg, help) = only_error(&with("sensor q { min = 10 deg/s  max = 100 deg/s }"));
    assert_eq!((code, at.as_str()), ("hac::range", "min = 10 deg/s"));
    assert!(
        msg.contains("[10 deg/s, 100 deg/s]") && msg.contains("trim value 0"),
        "{msg}"
    );
    assert!(help.contains("deviations from the trim"), "{help}");

    let (code, at, msg, _) = only_error(&with("sensor q { max = 100 m }"));
    assert_eq!((code, at.as_str()), ("hac::unit", "100 m"));
    assert!(msg.contains("in deg/s, the unit of `q`"), "{msg}");

    let (code, at, _, _) = only_error(&with("sensor q { }"));
    assert_eq!((code, at.as_str()), ("hac::missing", "q"));

    let (code, at, _, _) = only_error(&with("sensor q { maximum = 1 }"));
    assert_eq!((code, at.as_str()), ("hac::unknown-key", "maximum"));

    let (code, at, msg, _) = only_error(&with(
        "sensor q { max = 1 deg/s }\n  sensor q { min = -1 deg/s }",
    ));
    assert_eq!((code, at.as_str()), ("hac::duplicate", "q"));
    assert!(msg.contains("two `sensor` blocks"), "{msg}");
}

#[test]
fn sensor_is_a_reserved_word() {
    let e = hac_dsl::compile("t.spec", &with("").replace("w]", "sensor]")).unwrap_err();
    assert!(e.plain().contains("t.spec:3:"), "{}", e.plain());
}
