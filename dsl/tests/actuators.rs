//! Issue 16 in the spec language: `actuator` blocks (position and rate limits about the trim, the
//! actuator model), `Lambda_min`/`Lambda_max` in `uncertainty`, and the robust-law knobs
//! `projection`, `projection_tolerance` and `saturation` of `inner`. Each construct lowers to the
//! spec types, and each bad input is one located error: its code, its message, and the text its
//! span points at.

use hac_dsl::spec::{ActuatorModel, AntiWindupChoice, ProjectionChoice, Saturation, Spec};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// A valid spec with three inputs (an angle, one without a unit, one without a unit that is
/// dimensionless by meaning). `ACT` is replaced by subsystem items (actuator blocks), `UNC` by
/// extra `uncertainty` settings, `INNER` by extra `inner` settings and `VEH` by top-level items.
const BASE: &str = "units si
subsystem s {
  states inner [q, w, v]
  inputs [elevator: deg, F, throttle]
  A_p = -eye(3)  B_p = eye(3)
  measure q, w
  regulate v
  ACT
  design {
    rate = 100 Hz
    uncertainty { sign_Lambda = [1, 1, 1]  Psi_max = 10  UNC }
    inner { Q = eye(4)  R = 1  Gamma = 1  INNER }
  }
}
VEH
";

fn src(act: &str, unc: &str, inner: &str, veh: &str) -> String {
    BASE.replace("ACT", act)
        .replace("UNC", unc)
        .replace("INNER", inner)
        .replace("VEH", veh)
}

fn ok(src: &str) -> Spec {
    hac_dsl::compile("t.spec", src).unwrap_or_else(|e| panic!("{}\n{src}", e.plain()))
}

/// One error as `(code, the text its span covers, message, help)`.
struct Err1 {
    code: &'static str,
    at: String,
    message: String,
    help: String,
}

/// The single error of `src`.
fn only_error(src: &str) -> Err1 {
    let e = hac_dsl::compile("t.spec", src).expect_err("accepted");
    assert_eq!(e.errors.len(), 1, "{}", e.plain());
    let err = &e.errors[0];
    Err1 {
        code: err.code,
        at: src[err.span.start..err.span.end].to_string(),
        message: err.message.clone(),
        help: err.help.clone().unwrap_or_default(),
    }
}

fn act_error(act: &str) -> Err1 {
    only_error(&src(act, "", "", ""))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

// ------------------------------------------------------------------ actuators: accepted

#[test]
fn actuator_blocks_lower_to_one_actuator_per_input_in_input_order() {
    let text = src(
        "actuator throttle { min = -0.25  max = 0.75  rate = 0.5 s^-1  bandwidth = 10 rad/s }
  actuator elevator { min = -30 deg  max = 30 deg  rate = 100 deg/s  bandwidth = 150 rad/s  damping = 0.7 }",
        "",
        "",
        "",
    );
    let spec = ok(&text);
    let a = &spec.subsystems[0].actuators;
    assert_eq!(a.len(), 3);
    assert_eq!(
        a.iter().map(|x| x.input.as_str()).collect::<Vec<_>>(),
        ["elevator", "F", "throttle"]
    );
    let el = &a[0];
    assert!(
        close(el.min, -30.0 * DEG) && close(el.max, 30.0 * DEG),
        "{el:?}"
    );
    assert!(close(el.rate, 100.0 * DEG), "{el:?}");
    assert_eq!(
        el.model,
        ActuatorModel::SecondOrder {
            bandwidth: 150.0,
            damping: 0.7
        }
    );
    assert!(text[el.span.start..el.span.end].starts_with("actuator elevator {"));
    assert!(text[el.span.start..el.span.end].ends_with("damping = 0.7 }"));
    // No block: unlimited, ideal, located at the input's declaration.
    let f = &a[1];
    assert!(!f.is_limited() && f.model == ActuatorModel::Ideal, "{f:?}");
    assert_eq!(&text[f.span.start..f.span.end], "F");
    let th = &a[2];
    assert_eq!((th.min, th.max, th.rate), (-0.25, 0.75, 0.5));
    assert_eq!(th.model, ActuatorModel::FirstOrder { bandwidth: 10.0 });
}

#[test]
fn limits_may_be_one_sided_and_a_force_takes_newtons() {
    let spec = ok(&src(
        "actuator F { min = -20 N  max = 20 N }  actuator elevator { max = 10 deg }",
        "",
        "",
        "",
    ));
    let a = &spec.subsystems[0].actuators;
    assert_eq!(
        (a[1].min, a[1].max, a[1].rate),
        (-20.0, 20.0, f64::INFINITY)
    );
    assert_eq!(a[1].model, ActuatorModel::Ideal);
    assert_eq!(a[0].min, f64::NEG_INFINITY);
    assert!(close(a[0].max, 10.0 * DEG));
    // A rate alone limits too; a force's rate is in N/s.
    let spec = ok(&src("actuator F { rate = 100 N/s }", "", "", ""));
    let f = &spec.subsystems[0].actuators[1];
    assert!(f.is_limited() && f.rate == 100.0 && f.min == f64::NEG_INFINITY);
}

#[test]
fn absolute_limits_have_the_vehicles_trim_subtracted() {
    // The vehicle may come after the subsystem.
    let spec = ok(&src(
        "actuator throttle { min = 0  max = 1  absolute = true  rate = 0.5 s^-1  bandwidth = 10 rad/s }
  actuator elevator { min = -30 deg  max = 30 deg  absolute = true }",
        "",
        "",
        "vehicle v { trim { throttle = 0.25  elevator = 2 deg } }",
    ));
    let a = &spec.subsystems[0].actuators;
    assert_eq!((a[2].min, a[2].max), (-0.25, 0.75));
    assert!(
        close(a[0].min, -32.0 * DEG) && close(a[0].max, 28.0 * DEG),
        "{:?}",
        a[0]
    );
    // `absolute = false` is the default: no vehicle needed.
    let spec = ok(&src(
        "actuator throttle { min = -0.5  max = 0.5  absolute = false }",
        "",
        "",
        "",
    ));
    assert_eq!(spec.subsystems[0].actuators[2].min, -0.5);
}

// ------------------------------------------------------------------ actuators: refused

#[test]
fn an_actuator_for_an_unknown_input_suggests_the_input() {
    let e = act_error("actuator elevtor { min = -1  max = 1 }");
    assert_eq!(e.code, "hac::unknown-name");
    assert_eq!(e.at, "elevtor");
    assert_eq!(e.message, "`elevtor` is not an input of subsystem `s`");
    assert_eq!(e.help, "did you mean `elevator`?");
    let e = act_error("actuator zzz { min = -1  max = 1 }");
    assert_eq!(e.help, "inputs are: `elevator`, `F`, `throttle`");
}

#[test]
fn two_actuator_blocks_for_one_input_are_a_duplicate() {
    let e = act_error("actuator F { min = -1  max = 1 }\n  actuator F { rate = 2 }");
    assert_eq!(e.code, "hac::duplicate");
    assert_eq!(e.at, "F");
    assert_eq!(e.message, "input `F` has two `actuator` blocks");
    let text = src(
        "actuator F { min = -1  max = 1 }\n  actuator F { rate = 2 }",
        "",
        "",
        "",
    );
    let err = hac_dsl::compile("t.spec", &text).unwrap_err();
    // The second block's name, on the line after the first.
    assert!(err.location(&err.errors[0]).starts_with("t.spec:9:"));
}

#[test]
fn min_must_be_below_max() {
    let e = act_error("actuator elevator { min = 30 deg  max = -30 deg }");
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "min = 30 deg  max = -30 deg");
    assert_eq!(
        e.message,
        "actuator `elevator`: `min` (30 deg) must be smaller than `max` (-30 deg)"
    );
    let e = act_error("actuator F { min = 2  max = 2 }");
    assert_eq!(
        e.message,
        "actuator `F`: `min` (2) must be smaller than `max` (2)"
    );
}

#[test]
fn limits_about_trim_must_contain_zero() {
    let e = act_error("actuator elevator { min = 5 deg  max = 30 deg }");
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "min = 5 deg");
    assert_eq!(
        e.message,
        "the limits [5 deg, 30 deg] of `elevator` do not contain the trim value 0 deg"
    );
    assert!(e.help.contains("deviations from the trim"), "{}", e.help);
    let e = act_error("actuator F { max = 0 }");
    assert_eq!(e.at, "max = 0");
    assert_eq!(
        e.message,
        "the limits [-inf, 0] of `F` do not contain the trim value 0"
    );
    let e = act_error("actuator throttle { min = 0 }");
    assert_eq!(e.at, "min = 0");
    assert_eq!(
        e.message,
        "the limits [0, inf] of `throttle` do not contain the trim value 0"
    );
}

#[test]
fn absolute_limits_must_contain_the_trim() {
    let e = only_error(&src(
        "actuator throttle { min = 0.5  max = 1  absolute = true }",
        "",
        "",
        "vehicle v { trim { throttle = 0.25 } }",
    ));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "min = 0.5");
    assert_eq!(
        e.message,
        "the limits [0.5, 1] of `throttle` do not contain the trim value 0.25"
    );
    assert!(
        e.help.contains("`trim.throttle` of vehicle `v`"),
        "{}",
        e.help
    );
    let e = only_error(&src(
        "actuator elevator { min = -30 deg  max = 30 deg  absolute = true }",
        "",
        "",
        "vehicle v { trim { elevator = 30 deg } }",
    ));
    assert_eq!(e.at, "max = 30 deg");
    assert_eq!(
        e.message,
        "the limits [-30 deg, 30 deg] of `elevator` do not contain the trim value 30 deg"
    );
}

#[test]
fn absolute_limits_need_a_vehicle_with_the_trim_of_the_input() {
    let act = "actuator throttle { min = 0  max = 1  absolute = true }";
    let e = only_error(&src(act, "", "", ""));
    assert_eq!(e.code, "hac::missing");
    assert_eq!(e.at, "absolute = true");
    assert_eq!(
        e.message,
        "`absolute = true` needs the trim value of `throttle` (`trim.throttle` of a `vehicle` \
         block), but the spec has no `vehicle` block"
    );
    let e = only_error(&src(act, "", "", "vehicle v { trim { elevator = 0 } }"));
    assert_eq!(e.code, "hac::missing");
    assert_eq!(e.at, "absolute = true");
    assert_eq!(
        e.message,
        "`absolute = true` needs the trim value of `throttle`, but vehicle `v` has no \
         `trim.throttle`"
    );
    assert!(e.help.contains("add `throttle = ...`"), "{}", e.help);
    let e = only_error(&src(
        act,
        "",
        "",
        "vehicle v { trim { throttle = [0, 1] } }",
    ));
    assert_eq!(e.code, "hac::shape");
    assert_eq!(e.at, "throttle");
    assert!(
        e.message.starts_with("`trim.throttle` must be a scalar"),
        "{}",
        e.message
    );
    let e = act_error("actuator throttle { min = 0  max = 1  absolute = yes }");
    assert_eq!(e.code, "hac::word");
    assert_eq!(e.at, "yes");
}

#[test]
fn a_rate_limit_must_be_positive() {
    let e = act_error("actuator elevator { rate = 0 deg/s }");
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "0 deg/s");
    assert_eq!(
        e.message,
        "a rate limit of zero or less would hold `elevator` still: `rate` must be positive, \
         found 0 deg/s"
    );
    let e = act_error("actuator elevator { rate = -100 deg/s }");
    assert!(e.message.ends_with("found -100 deg/s"), "{}", e.message);
    let e = act_error("actuator F { rate = -5 }");
    assert_eq!(e.at, "-5");
    assert!(
        e.message.starts_with("a rate limit of zero"),
        "{}",
        e.message
    );
    assert!(e.message.ends_with("found -5"), "{}", e.message);
}

#[test]
fn bandwidth_and_damping_must_be_positive_and_damping_needs_a_bandwidth() {
    let e = act_error("actuator elevator { bandwidth = 0 rad/s }");
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "0 rad/s");
    assert_eq!(
        e.message,
        "`bandwidth` of actuator `elevator` must be positive, found 0"
    );
    let e = act_error("actuator elevator { bandwidth = 150 rad/s  damping = -0.7 }");
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "-0.7");
    assert_eq!(
        e.message,
        "`damping` of actuator `elevator` must be positive, found -0.7"
    );
    let e = act_error("actuator elevator { damping = 0.7 }");
    assert_eq!(e.code, "hac::missing");
    assert_eq!(e.at, "damping");
    assert_eq!(
        e.message,
        "`damping` of actuator `elevator` is given without `bandwidth`"
    );
}

#[test]
fn unknown_actuator_settings_suggest_the_setting() {
    let e = act_error("actuator elevator { rat = 100 deg/s }");
    assert_eq!(e.code, "hac::unknown-key");
    assert_eq!(e.at, "rat");
    assert_eq!(e.message, "unknown setting `rat` in actuator `elevator`");
    assert_eq!(e.help, "did you mean `rate`?");
    let e = act_error("actuator elevator { rate = 1  rate = 2 }");
    assert_eq!(e.code, "hac::duplicate");
    let e = act_error("actuator elevator { min = auto }");
    assert_eq!(e.code, "hac::auto");
}

#[test]
fn units_follow_the_inputs_dimension() {
    let e = act_error("actuator elevator { rate = 100 deg }");
    assert_eq!(e.code, "hac::unit");
    assert_eq!(e.at, "100 deg");
    assert_eq!(
        e.message,
        "`rate` of actuator `elevator` must be in deg/s, the unit of input `elevator` per \
         second, found a quantity of dimension dimensionless"
    );
    let e = act_error("actuator elevator { min = -3 m  max = 3 deg }");
    assert_eq!(e.code, "hac::unit");
    assert_eq!(e.at, "-3 m");
    assert_eq!(
        e.message,
        "`min` of actuator `elevator` must be in deg, the unit of input `elevator`, found a \
         quantity of dimension L"
    );
    // An input declared without a unit takes the dimension of its limits.
    let e = act_error("actuator F { min = -20 N  max = 20 m }");
    assert_eq!(e.at, "20 m");
    assert_eq!(
        e.message,
        "`max` of actuator `F` must be of the dimension of `min` (L M T^-2), found a quantity \
         of dimension L"
    );
    let e = act_error("actuator F { min = -20 N  rate = 5 N }");
    assert_eq!(e.at, "5 N");
    assert_eq!(
        e.message,
        "`rate` of actuator `F` must be of dimension L M T^-3 (that of `min` per second), found \
         a quantity of dimension L M T^-2"
    );
    let e = act_error("actuator elevator { bandwidth = 150 deg }");
    assert_eq!(e.code, "hac::unit");
    assert!(
        e.message.contains("must be a frequency (rad/s)"),
        "{}",
        e.message
    );
    let e = act_error("actuator elevator { min = [-1, -2]  max = 1 }");
    assert_eq!(e.code, "hac::shape");
    assert_eq!(e.at, "[-1, -2]");
}

#[test]
fn a_per_second_rate_without_a_number_unit_says_how_to_write_it() {
    let e = act_error("actuator throttle { rate = 0.5 /s }");
    assert_eq!(e.code, "hac::unknown-name");
    assert_eq!(e.at, "s");
    assert!(e.help.contains("`0.5 s^-1`"), "{}", e.help);
}

#[test]
fn actuator_is_a_reserved_word() {
    let e = hac_dsl::compile("t.spec", "param actuator = 1").unwrap_err();
    assert_eq!(e.errors[0].code, "hac::syntax");
    assert!(
        e.errors[0]
            .help
            .as_deref()
            .is_some_and(|h| h.contains("`actuator` is a reserved word")),
        "{}",
        e.plain()
    );
    // Names that start with it are names, and vehicle blocks named `actuators` are still blocks.
    ok(&src(
        "param actuator_gain = 2",
        "",
        "",
        "vehicle v { actuators { rate_limit = 1 } }",
    ));
}

// ------------------------------------------------------------------ uncertainty: Lambda range

#[test]
fn lambda_min_and_max_give_the_lambda_range() {
    let spec = ok(&src("", "Lambda_min = 0.2  Lambda_max = 1.5", "", ""));
    let s = &spec.subsystems[0];
    assert_eq!(s.design.lambda_range, Some((0.2, 1.5)));
    assert!(
        s.given.iter().any(|g| g == "uncertainty.Lambda_min"),
        "{:?}",
        s.given
    );
    assert!(
        s.given.iter().any(|g| g == "uncertainty.Lambda_max"),
        "{:?}",
        s.given
    );
    let spec = ok(&src("", "Lambda_min = 0.2", "", ""));
    assert_eq!(spec.subsystems[0].design.lambda_range, Some((0.2, 1.0)));
    let spec = ok(&src("", "Lambda_min = 1", "", ""));
    assert_eq!(spec.subsystems[0].design.lambda_range, Some((1.0, 1.0)));
    let spec = ok(&src("", "", "", ""));
    assert_eq!(spec.subsystems[0].design.lambda_range, None);
}

#[test]
fn lambda_range_errors() {
    let e = only_error(&src("", "Lambda_max = 1.5", "", ""));
    assert_eq!(e.code, "hac::missing");
    assert_eq!(e.at, "Lambda_max");
    assert_eq!(e.message, "`Lambda_max` is given without `Lambda_min`");
    let e = only_error(&src("", "Lambda_min = 0", "", ""));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "0");
    assert_eq!(e.message, "`Lambda_min` must be positive, found 0");
    let e = only_error(&src("", "Lambda_min = 2", "", ""));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "Lambda_min = 2");
    assert_eq!(
        e.message,
        "`Lambda_min` (2) must not exceed `Lambda_max` (1, the default)"
    );
    let e = only_error(&src("", "Lambda_min = 1.2  Lambda_max = 1.1", "", ""));
    assert_eq!(e.at, "Lambda_min = 1.2  Lambda_max = 1.1");
    assert_eq!(
        e.message,
        "`Lambda_min` (1.2) must not exceed `Lambda_max` (1.1)"
    );
    let e = only_error(&src("", "Lambda_min = 0.5 s", "", ""));
    assert_eq!(e.code, "hac::unit");
    let e = only_error(&src("", "Lambda_mn = 0.5", "", ""));
    assert_eq!(e.code, "hac::unknown-key");
    assert_eq!(e.help, "did you mean `Lambda_min`?");
}

// ------------------------------------------------------------------ inner: robust-law knobs

#[test]
fn robust_law_knobs_default_to_the_thesis_law() {
    let spec = ok(&src("", "", "", ""));
    let i = &spec.subsystems[0].design.inner;
    assert_eq!(i.projection, ProjectionChoice::Off);
    assert_eq!(i.projection_tolerance, 0.1);
    assert_eq!(i.saturation, Saturation::Ignore);
}

#[test]
fn projection_off_auto_scalar_and_per_input() {
    let inner = |s: &str, unc: &str| ok(&src("", unc, s, "")).subsystems[0].design.clone();
    assert_eq!(
        inner("projection = off", "").inner.projection,
        ProjectionChoice::Off
    );
    let d = inner("projection = auto", "Lambda_min = 0.5");
    assert_eq!(d.inner.projection, ProjectionChoice::Auto);
    assert_eq!(
        inner("projection = 10", "").inner.projection,
        ProjectionChoice::Given(vec![10.0; 3])
    );
    assert_eq!(
        inner("projection = [1, 2, 3]", "").inner.projection,
        ProjectionChoice::Given(vec![1.0, 2.0, 3.0])
    );
    assert_eq!(
        inner("projection = [1; 2; 3]", "").inner.projection,
        ProjectionChoice::Given(vec![1.0, 2.0, 3.0])
    );
    let spec = ok(&src("param P = 4", "", "projection = P", ""));
    assert_eq!(
        spec.subsystems[0].design.inner.projection,
        ProjectionChoice::Given(vec![4.0; 3])
    );
    let spec = ok(&src(
        "",
        "Lambda_min = 0.5",
        "projection = auto  projection_tolerance = 0.5",
        "",
    ));
    let s = &spec.subsystems[0];
    assert_eq!(s.design.inner.projection_tolerance, 0.5);
    assert!(
        s.given.iter().any(|g| g == "inner.projection (auto)"),
        "{:?}",
        s.given
    );
    assert!(
        s.given.iter().any(|g| g == "inner.projection_tolerance"),
        "{:?}",
        s.given
    );
    // A tolerance with projection off is accepted.
    assert_eq!(
        inner("projection_tolerance = 10", "")
            .inner
            .projection_tolerance,
        10.0
    );
}

#[test]
fn projection_auto_needs_lambda_min() {
    let e = only_error(&src("", "", "projection = auto", ""));
    assert_eq!(e.code, "hac::missing");
    assert_eq!(e.at, "auto");
    assert_eq!(
        e.message,
        "`projection = auto` bounds ||Theta*|| with Psi_max and Lambda_min: add \
         `Lambda_min = ...` to `uncertainty`"
    );
}

#[test]
fn projection_errors() {
    let e = only_error(&src("", "", "projection = [1, 2]", ""));
    assert_eq!(e.code, "hac::shape");
    assert_eq!(e.at, "[1, 2]");
    assert_eq!(
        e.message,
        "`projection` needs one bound or 3 (one per input), found 1x2"
    );
    let e = only_error(&src("", "", "projection = [1, 0, 2]", ""));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.message, "`projection` bounds must be positive, found 0");
    let e = only_error(&src("", "", "projection = -1", ""));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "-1");
    let e = only_error(&src("", "", "projection = of", ""));
    assert_eq!(e.code, "hac::word");
    assert_eq!(e.at, "of");
    assert_eq!(
        e.message,
        "`projection` must be `off`, `auto`, a positive bound or one bound per input, found `of`"
    );
    assert_eq!(e.help, "did you mean `off`?");
    let e = only_error(&src("", "", "projection = 3 m", ""));
    assert_eq!(e.code, "hac::unit");
}

#[test]
fn projection_tolerance_lies_in_0_to_10() {
    let e = only_error(&src("", "", "projection_tolerance = 0", ""));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "0");
    assert_eq!(
        e.message,
        "`projection_tolerance` must be positive, found 0"
    );
    let e = only_error(&src("", "", "projection_tolerance = 11", ""));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "11");
    assert_eq!(
        e.message,
        "`projection_tolerance` must be at most 10, found 11"
    );
}

#[test]
fn saturation_words() {
    for (w, s) in [
        ("none", Saturation::Ignore),
        ("freeze", Saturation::Freeze),
        ("hedge", Saturation::Hedge),
    ] {
        let spec = ok(&src("", "", &format!("saturation = {w}"), ""));
        assert_eq!(spec.subsystems[0].design.inner.saturation, s);
        assert!(spec.subsystems[0]
            .given
            .iter()
            .any(|g| g == "inner.saturation"));
    }
    let e = only_error(&src("", "", "saturation = frezee", ""));
    assert_eq!(e.code, "hac::word");
    assert_eq!(e.at, "frezee");
    assert_eq!(
        e.message,
        "`saturation` must be one of `none`, `freeze`, `hedge`, found `frezee`"
    );
    assert_eq!(e.help, "did you mean `freeze`?");
}

#[test]
fn anti_windup_is_off_auto_or_a_time() {
    let aw = |v: &str| {
        ok(&src("", "", &format!("anti_windup = {v}"), "")).subsystems[0]
            .design
            .inner
            .anti_windup
    };
    assert_eq!(
        ok(&src("", "", "", "")).subsystems[0]
            .design
            .inner
            .anti_windup,
        AntiWindupChoice::Off
    );
    assert_eq!(aw("off"), AntiWindupChoice::Off);
    assert_eq!(aw("auto"), AntiWindupChoice::Auto);
    assert_eq!(aw("0.5 s"), AntiWindupChoice::Time(0.5));
    assert_eq!(aw("200 ms"), AntiWindupChoice::Time(0.2));
    let e = only_error(&src("", "", "anti_windup = of", ""));
    assert_eq!(e.code, "hac::word");
    assert_eq!(e.at, "of");
    assert!(
        e.message
            .contains("`anti_windup` must be `off`, `auto` or a tracking time constant"),
        "{}",
        e.message
    );
    assert_eq!(e.help, "did you mean `off`?");
    let e = only_error(&src("", "", "anti_windup = 0 s", ""));
    assert_eq!(e.code, "hac::range");
    assert_eq!(e.at, "0 s");
    assert!(e.message.contains("must be positive"), "{}", e.message);
    let e = only_error(&src("", "", "anti_windup = 3 Hz", ""));
    assert_eq!(e.at, "3 Hz");
    assert!(e.message.contains("anti_windup"), "{}", e.message);
}

/// The thesis's pendulum and 747 ship without actuators and with the thesis's law; the GHV ships
/// Table 4.4's limits (absolute, about a zero trim deflection) and the robust law.
#[test]
fn the_shipped_specs_lower_with_their_actuators_and_laws() {
    for name in ["pendulum", "b747", "ghv"] {
        let path = format!("{}/../specs/{name}.spec", env!("CARGO_MANIFEST_DIR"));
        let spec = hac_dsl::load(&path).unwrap_or_else(|e| panic!("{e}"));
        for s in &spec.subsystems {
            assert_eq!(s.actuators.len(), s.inputs.len());
            if name != "ghv" || s.name == "velocity" {
                assert!(s.actuators.iter().all(|a| !a.is_limited()));
                assert_eq!(s.design.inner.projection, ProjectionChoice::Off);
                assert_eq!(s.design.lambda_range, None);
                continue;
            }
            let deg = 1f64.to_radians();
            for a in &s.actuators {
                assert!((a.max - 30.0 * deg).abs() < 1e-15 && (a.min + 30.0 * deg).abs() < 1e-15);
                assert!((a.rate - 100.0 * deg).abs() < 1e-13);
            }
            assert_eq!(s.design.inner.projection, ProjectionChoice::Auto);
            assert_eq!(s.design.lambda_range, Some((0.2, 1.0)));
        }
    }
}

/// The fenced block that follows `heading` in docs/spec-language.md.
fn documented_block(heading: &str) -> String {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/spec-language.md"
    ))
    .unwrap();
    let start = doc
        .find(heading)
        .unwrap_or_else(|| panic!("no `{heading}`"));
    doc[start..].split("```").nth(1).unwrap().to_string()
}

/// The examples of the documentation are valid: the `actuator` lines of "Actuators" (whose
/// `inputs` line is this file's), and the new settings of "Robust adaptation knobs".
#[test]
fn the_documented_examples_lower() {
    let block = documented_block("### Actuators");
    assert!(
        block.contains("inputs [elevator: deg, F, throttle]"),
        "{block}"
    );
    let acts: Vec<&str> = block
        .lines()
        .filter(|l| l.starts_with("actuator "))
        .collect();
    assert_eq!(acts.len(), 3, "{block}");
    let spec = ok(&src(
        &acts.join("\n  "),
        "",
        "",
        "vehicle v { trim { elevator = 1 deg } }",
    ));
    let a = &spec.subsystems[0].actuators;
    assert!(close(a[0].max, 29.0 * DEG), "{:?}", a[0]);
    assert!(a.iter().all(|x| x.is_limited()));

    let block = documented_block("### Robust adaptation knobs");
    let knob = |prefixes: &[&str]| -> String {
        block
            .lines()
            .map(|l| l.split('#').next().unwrap().trim())
            .filter(|l| prefixes.iter().any(|p| l.starts_with(p)))
            .collect::<Vec<_>>()
            .join("  ")
    };
    let unc = knob(&["Lambda_"]);
    let inner = knob(&["projection", "saturation", "anti_windup"]);
    assert_eq!(unc.matches('=').count(), 2, "{unc}");
    assert_eq!(inner.matches('=').count(), 4, "{inner}");
    let spec = ok(&src("", &unc, &inner, ""));
    let d = &spec.subsystems[0].design;
    assert_eq!(d.lambda_range, Some((0.2, 1.5)));
    assert_eq!(d.inner.projection, ProjectionChoice::Auto);
    assert_eq!(d.inner.saturation, Saturation::Freeze);
    assert_eq!(d.inner.anti_windup, AntiWindupChoice::Auto);
}
