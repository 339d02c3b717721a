//! The robust law's bad inputs and its data (issue 16): a projection bound that does not cover
//! the uncertainty set fails the certificate with both numbers, saturation handling without an
//! actuator is refused by name (and so is an anti-windup), and design.json carries the law as
//! data.

use hac::synth::{self, error::SynthError};

/// The pendulum's inner loop (Sec. 2.4.1) with the given actuator line and robust knobs.
fn pendulum(actuator: &str, uncertainty: &str, knobs: &str) -> String {
    format!(
        "subsystem cart {{
  states inner [theta_dot, x_dot]
  inputs [F]
  {actuator}
  A_p = [-2, -1; -1, -1]
  B_p = [1; 1]
  measure x_dot
  regulate x_dot
  design {{
    rate = 1 kHz
    uncertainty {{ sign_Lambda = [1]  Psi_max = 10 {uncertainty} }}
    inner {{ Q = diag(0, 0, 1)  R = 1e-6  X = [1.1, 1; 1, 10]  Gamma = 100 {knobs} }}
  }}
}}
"
    )
}

fn synth(src: &str) -> Result<synth::Design, Vec<SynthError>> {
    let spec = hac::dsl::compile("robust.spec", src).unwrap_or_else(|e| panic!("{e}\n{src}"));
    synth::synthesize(&spec)
}

#[test]
fn a_projection_bound_below_theta_star_fails_the_certificate_with_the_numbers() {
    // |theta*| <= |K_x| (1 / 0.5 - 1) + Psi_max / 0.5: far above 1 for this high-gain design.
    let src = pendulum("", "Lambda_min = 0.5", "projection = 1");
    let errs = synth(&src).unwrap_err();
    let SynthError::Certificate { failed, .. } = &errs[0] else {
        panic!("{errs:?}")
    };
    let c = failed
        .iter()
        .find(|c| c.name.contains("projection bound of `F` covers"))
        .unwrap_or_else(|| panic!("{failed:?}"));
    assert_eq!(c.value, 1.0);
    assert!(c.bound > 20.0, "theta* bound {}", c.bound);
    // auto takes that bound and holds; the radius is bound sqrt(1 + eps).
    let d = synth(&pendulum("", "Lambda_min = 0.5", "projection = auto")).unwrap();
    let p = d.subsystems[0].robust.projection.as_ref().unwrap();
    assert_eq!(p.bound, p.theta_star.clone().unwrap());
    assert!((p.radius[0] / p.bound[0] - 1.1f64.sqrt()).abs() < 1e-15);
    assert!((p.bound[0] - c.bound).abs() <= 1e-12 * c.bound);
}

#[test]
fn saturation_handling_without_an_actuator_is_refused_by_name() {
    let errs = synth(&pendulum("", "", "saturation = hedge")).unwrap_err();
    let text = format!("{errs:?}");
    assert!(
        text.contains("`saturation = hedge`") && text.contains("actuator"),
        "{text}"
    );
    assert_eq!(errs[0].code(), "hac::knob");
    synth(&pendulum(
        "actuator F { min = -5 N  max = 5 N }",
        "",
        "saturation = hedge",
    ))
    .unwrap();
}

#[test]
fn anti_windup_without_an_actuator_is_refused_by_name_and_its_gains_follow_k_x() {
    let errs = synth(&pendulum("", "", "anti_windup = 0.5 s")).unwrap_err();
    let text = format!("{errs:?}");
    assert!(
        text.contains("`anti_windup`") && text.contains("actuator"),
        "{text}"
    );
    assert_eq!(errs[0].code(), "hac::knob");
    // W_e = pinv(K_e^T) / T: for one input and one integrator, 1 / (k_e T).
    let d = synth(&pendulum(
        "actuator F { min = -5 N  max = 5 N }",
        "",
        "saturation = hedge  anti_windup = 0.5 s",
    ))
    .unwrap();
    let sd = &d.subsystems[0];
    let aw = sd.robust.anti_windup.as_ref().unwrap();
    let k_e = sd.inner.k_x[(2, 0)];
    assert!((aw.inner[(0, 0)] * k_e * 0.5 - 1.0).abs() < 1e-12, "{aw:?}");
    assert_eq!(aw.outer.shape(), (0, 1));
    assert!(!aw.derived);
    // auto: the slowest time constant of A_m (never below two samples).
    let d = synth(&pendulum(
        "actuator F { min = -5 N  max = 5 N }",
        "",
        "anti_windup = auto",
    ))
    .unwrap();
    let sd = &d.subsystems[0];
    let aw = sd.robust.anti_windup.as_ref().unwrap();
    let slowest = sd
        .modes
        .reference_model
        .iter()
        .map(|l| -l.re)
        .fold(f64::INFINITY, f64::min);
    assert!(aw.derived && (aw.time - (1.0 / slowest).max(2e-3)).abs() < 1e-12);
}

#[test]
fn design_json_carries_the_law_as_data() {
    let src = pendulum(
        "actuator F { min = -5 N  max = 6 N  rate = 80 N/s  bandwidth = 40 rad/s }",
        "Lambda_min = 0.5  Lambda_max = 1.2",
        "projection = auto  projection_tolerance = 0.2  saturation = freeze  anti_windup = 0.5 s",
    );
    let spec = hac::dsl::compile("robust.spec", &src).unwrap();
    let design = synth::synthesize(&spec).unwrap();
    let j = hac::synth_report::design_json("robust.spec", &spec, &design);
    let law = &j["subsystems"][0]["law"];
    assert_eq!(law["rate_hz"], 1000.0);
    assert_eq!(law["sign_Lambda"][0], 1.0);
    assert_eq!(law["Lambda_range"][1], 1.2);
    let r = &law["robust"];
    assert_eq!(r["saturation"], "freeze");
    assert_eq!(r["limits"][0]["input"], "F");
    assert_eq!(r["limits"][0]["min"], -5.0);
    assert_eq!(r["limits"][0]["rate"], 80.0);
    assert_eq!(r["limits"][0]["model"]["kind"], "first_order");
    assert_eq!(r["projection"]["tolerance"], 0.2);
    assert_eq!(r["projection"]["derived"], true);
    assert_eq!(r["anti_windup"]["time"], 0.5);
    assert_eq!(r["anti_windup"]["derived"], false);
    assert!(
        r["anti_windup"]["inner"].is_number(),
        "{}",
        r["anti_windup"]
    );
    // Lambda_max = 1.2 widens nothing here (|1/1.2 - 1| < |1/0.5 - 1|): the bound is 0.5's.
    let b = r["projection"]["bound"][0].as_f64().unwrap();
    let kx = design.subsystems[0].inner.k_x.column(0).norm();
    assert!(
        (b - (kx * 1.0 + 10.0 / 0.5)).abs() <= 1e-12 * b,
        "{b} vs {kx}"
    );
}

/// rms of `q - cmd_q` over t >= 30 s, samples at which the output moved by its whole rate step
/// (bang-bang chatter), and the largest |Theta| column at the end.
fn saturating_run(name: &str) -> (f64, usize, f64) {
    let path = format!("{}/specs/b747-actuators.spec", env!("CARGO_MANIFEST_DIR"));
    let spec = hac::dsl::load(&path).unwrap();
    let design = synth::synthesize(&spec).unwrap();
    let sc = spec.scenario(name).unwrap();
    let (mut sim, _) =
        hac::codegen::bridge::scenario::scenario(&spec, &design.subsystems, sc).unwrap();
    let mut plant = hac::codegen::bridge::scenario::linear_plant(&spec, true).unwrap();
    let step = 40f64.to_radians() * 1e-3;
    let (mut ss, mut n, mut chatter, mut last) = (0.0, 0usize, 0usize, 0.0f64);
    let outcome = sim
        .run(&mut plant, &mut |s| {
            let u = s.u[0];
            if (u - last).abs() >= step * (1.0 - 1e-9) {
                chatter += 1;
            }
            last = u;
            if s.t >= 30.0 {
                ss += (s.regulated[0][0] - s.commands[0][0]).powi(2);
                n += 1;
            }
        })
        .unwrap();
    assert!(outcome.completed, "{name}: {outcome:?}");
    let th = sim.loops[0].controller.theta();
    let theta = (0..th.ncols())
        .map(|j| th.column(j).norm())
        .fold(0.0, f64::max);
    ((ss / n as f64).sqrt(), chatter, theta)
}

/// specs/b747-actuators.spec: the thesis's 747 pitch-rate loop at Gamma = 1e6 through a +-20 deg,
/// 40 deg/s elevator that the uncertainty saturates. Measured: rms pitch-rate error after
/// adaptation 2.3 deg/s (robust) against 7.4 (thesis's law); largest |theta_j| at the end 3.3
/// (within its projection radius) against 6.8e3 (wound up); the elevator moved by its full rate
/// step on 11,349 samples against 18,724 (bang-bang between the limits).
#[test]
fn the_robust_law_tracks_through_a_saturating_elevator_where_the_thesis_law_winds_up() {
    let (e_rob, ch_rob, th_rob) = saturating_run("saturating");
    let (e_th, ch_th, th_th) = saturating_run("saturating_thesis_law");
    eprintln!(
        "747 saturating: rms q error {:.3} vs {:.3} deg/s, full-rate steps {ch_rob} vs {ch_th}, \
         max |theta_j| {th_rob:.4e} vs {th_th:.4e}",
        e_rob.to_degrees(),
        e_th.to_degrees()
    );
    assert!(e_rob < 0.5 * e_th, "tracking: {e_rob} vs {e_th}");
    assert!(
        e_rob.to_degrees() < 3.0,
        "robust rms {} deg/s",
        e_rob.to_degrees()
    );
    assert!(ch_th > ch_rob, "chatter {ch_th} vs {ch_rob}");
    let spec = hac::dsl::load(format!(
        "{}/specs/b747-actuators.spec",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let d = synth::synthesize(&spec).unwrap();
    let radius = d.subsystems[0].robust.projection.as_ref().unwrap().radius[0];
    assert!(th_rob <= radius * (1.0 + 1e-12), "{th_rob} > {radius}");
    assert!(
        th_th > 100.0 * th_rob,
        "Theta: thesis's law {th_th}, robust {th_rob}"
    );
}

/// Issue 16: the trace shows the law's command beside what the output limiter let through.
/// On the saturating 747 run, `ucmd_elevator` leaves the +-20 deg limits while `u_elevator`
/// stays inside them; where the two differ the elevator is at a limit or moving at its full rate
/// step (40 deg/s over a 1 ms sample), and elsewhere they are equal to the bit (measured: the
/// command beyond the limits on 26,525 samples, the output limited on 32,986 of 60,001). A spec
/// without actuators has no `ucmd_` column.
#[test]
fn the_trace_logs_the_law_command_beside_the_limited_output() {
    let path = format!("{}/specs/b747-actuators.spec", env!("CARGO_MANIFEST_DIR"));
    let spec = hac::dsl::load(&path).unwrap();
    let design = synth::synthesize(&spec).unwrap();
    let f = hac::sim::fly(&spec, &design, spec.scenario("saturating").unwrap(), 1).unwrap();
    let u_cmd = f.trace.column("ucmd_elevator").unwrap();
    let u = f.trace.column("u_elevator").unwrap();
    let limit = 20f64.to_radians();
    let step = 40f64.to_radians() * 1e-3;
    let mut limited = 0;
    for k in 1..u.len() {
        assert!(u[k].abs() <= limit * (1.0 + 1e-12), "u {} at {k}", u[k]);
        if u[k] != u_cmd[k] {
            limited += 1;
            let at_limit = (u[k].abs() - limit).abs() <= 1e-12 * limit;
            let full_step = ((u[k] - u[k - 1]).abs() - step).abs() <= 1e-9 * step;
            assert!(
                at_limit || full_step,
                "sample {k}: u {} u_cmd {}",
                u[k],
                u_cmd[k]
            );
        }
    }
    let beyond = u_cmd.iter().filter(|v| v.abs() > limit).count();
    eprintln!("747 saturating: {limited} limited samples, u_cmd beyond the limits on {beyond}");
    assert!(beyond > 100 && limited >= beyond, "{limited} {beyond}");

    let plain = hac::dsl::load(format!("{}/specs/b747.spec", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let d = synth::synthesize(&plain).unwrap();
    let f = hac::sim::fly(&plain, &d, plain.scenario("inner").unwrap(), 100).unwrap();
    assert!(f.trace.columns.iter().all(|c| !c.name.starts_with("ucmd_")));
}
