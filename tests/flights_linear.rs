//! The pendulum cart and the 747 flown by the generic runtime on the linear model: the thesis's
//! claims for Figs. 2-5, 2-7, 3-9, 3-10, 3-12 and 3-13 as numeric assertions, each shown to
//! depend on what it claims (adaptation, the corrected outer-loop formula, the limiter), plus
//! golden traces.
//!
//! Golden files (tests/golden/{pendulum,b747}/*.csv, 10 rows per second) were produced by this
//! code and checked by eye against the thesis's figures and text: see each test for what was
//! checked. Tolerance 1e-6 of each column's range (`common::golden`): the runs are
//! deterministic on one machine; across machines the synthesis (an SDP solved by clarabel over OpenBLAS, re-verified
//! to ~1e-9) may move gains in the last digits, which the closed loops carry into the trace at
//! about that level (the uncertain-baseline windows amplify it, hence not tighter).

mod common;

use common::{deviation, fly_with, golden, load, peak, window, Variant};
use hac::sim::Flight;
use hac::synth::{self, Design};

const GOLDEN_EVERY: usize = 100; // 1 kHz controller: 10 rows per second
const GOLDEN_REL: f64 = 1e-6;

fn peak_deg(f: &Flight, col: &str, a: f64, b: f64) -> f64 {
    peak(f, col, a, b).to_degrees()
}

// ------------------------------------------------------------------------------ pendulum

#[test]
fn pendulum_inner_tracks_the_cart_velocity() {
    // Fig. 2-5, flown on the inner-loop design model (2.1) (specs/pendulum.spec says why).
    // Checked by eye: x_dot follows the 0.5 m/s square wave, settling within ~2 s of each edge.
    let (spec, design) = load("pendulum.spec");
    let fl = fly_with(&spec, &design, "inner", Variant::AsShipped, 1);
    let nominal = fly_with(&spec, &design, "inner", Variant::Nominal, 1);
    assert!(fl.outcome.completed, "{}", fl.verdict());
    // Settled tracking before the uncertainty. Measured 3.7e-9 m/s: the integral action is exact.
    let (settled, _) = window(&fl, 5.0, 10.0, |g| g("x_dot") - g("cmd_x_dot"));
    assert!(settled < 1e-4, "settled rms error {settled:e} m/s");
    // The uncertainty (Lambda = 0.65, Psi_p = [0; 1]) moves the response away from nominal.
    // Measured: 0.021 m/s rms over [10, 30), 0.026 with adaptation over [30, 50).
    // NOT reproduced: the thesis's growing oscillations (10-30 s) and the recovery by adaptation.
    // They come from the B_gd coupling, which our certified design cannot fly with the inner
    // loop alone (test below); on (2.1) the baseline is robust to this uncertainty and the
    // adaptive law has nothing to recover.
    let dev = deviation(&fl, &nominal, "x_dot", 10.0, 30.0);
    assert!(dev > 1e-2, "the uncertainty had no effect: {dev:e}");
    eprintln!(
        "pendulum inner: settled {settled:.2e}, deviation [10,30) {dev:.3e}, [30,50) {:.3e}",
        deviation(&fl, &nominal, "x_dot", 30.0, 50.0)
    );
    golden("pendulum", &fl, GOLDEN_EVERY, GOLDEN_REL);
}

/// rms of the cart-velocity tracking error over [a, b).
fn x_dot_error(fl: &Flight, a: f64, b: f64) -> f64 {
    window(fl, a, b, |g| g("x_dot") - g("cmd_x_dot")).0
}

/// Fig. 2-5 as printed (`specs/pendulum-as-printed.spec`: B_gd with the printed 96.04): the
/// cart-velocity loop alone on the coupled plant. Checked by eye against the figure: x_dot
/// tracks the 0.5 m/s square wave until 10 s; after the uncertainty the pendulum and cart
/// oscillate at about 10 rad/s (the lightly damped coupled pair -0.62 +- 10.0j of `hac synth`),
/// growing until 30 s; adaptation from 30 s gives a large transient (to 13 m/s, 30-33 s) and
/// then tracking as before the uncertainty, through the 40 s command edge.
#[test]
fn pendulum_as_printed_reproduces_fig_2_5() {
    let (spec, design) = load("pendulum-as-printed.spec");
    let fl = fly_with(&spec, &design, "inner", Variant::AsShipped, 1);
    let frozen = fly_with(&spec, &design, "inner", Variant::NoAdaptation, 1);
    assert!(fl.outcome.completed, "{}", fl.verdict());
    assert!(frozen.outcome.completed, "{}", frozen.verdict());
    // Measured: 2.0e-3 m/s rms over [5, 10) (the coupled loop's 10 rad/s pair is still ringing
    // from the start), 0.62 over [10, 20), 1.07 over [20, 30), 0.057 over [45, 50) with
    // adaptation, 0.86 without.
    let nominal = x_dot_error(&fl, 5.0, 10.0);
    let (early, late) = (x_dot_error(&fl, 10.0, 20.0), x_dot_error(&fl, 20.0, 30.0));
    assert!(nominal < 1e-2, "nominal tracking {nominal:e}");
    // Degradation that grows: the oscillations of Fig. 2-5 between 10 and 30 s.
    assert!(
        early > 30.0 * nominal,
        "no degradation: {early:e} vs {nominal:e}"
    );
    assert!(late > 1.3 * early, "not growing: {late:e} vs {early:e}");
    // Recovery after adaptation, and none without it.
    let recovered = x_dot_error(&fl, 45.0, 50.0);
    let unrecovered = x_dot_error(&frozen, 45.0, 50.0);
    assert!(
        recovered < 0.1 * late,
        "no recovery: {recovered:e} vs {late:e}"
    );
    assert!(
        unrecovered > 0.5 * late,
        "recovers without adaptation: {unrecovered:e} vs {late:e}"
    );
    eprintln!(
        "pendulum-as-printed inner: {nominal:.2e}, {early:.3}, {late:.3}, adaptive {recovered:.3}, frozen {unrecovered:.3}"
    );
    // The adaptive transient amplifies differences in the last digits of the gains more than the
    // nominal runs do: 1e-5 of each column's range.
    golden("pendulum-as-printed", &fl, GOLDEN_EVERY, 1e-5);
}

/// The printed B_gd is what makes the inner loop alone stable on the coupled plant: with the
/// consistent 9.8 (specs/pendulum.spec) the same design's coupled loop is unstable (+2.67) and
/// with the printed 96.04 it is not (the cart position's integrator at 0, then -0.62 +- 10.0j).
#[test]
fn printed_b_gd_is_what_stabilises_the_coupled_inner_loop() {
    let coupled_abscissa = |name: &str| {
        let (_, design) = load(name);
        let modes = design.subsystems[0]
            .modes
            .coupled
            .clone()
            .expect("has B_gd");
        modes
            .iter()
            .filter(|z| z.norm() > 1e-9)
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let consistent = coupled_abscissa("pendulum.spec");
    let printed = coupled_abscissa("pendulum-as-printed.spec");
    assert!((consistent - 2.67).abs() < 0.01, "{consistent}");
    assert!((printed + 0.62).abs() < 0.01, "{printed}");
}

#[test]
fn pendulum_inner_loop_alone_lets_the_pendulum_fall_on_the_coupled_plant() {
    // The nominal loop with B_gd, outer loop open, has an eigenvalue at +2.67 (`hac synth`).
    let (spec, design) = load("pendulum.spec");
    let fl = fly_with(&spec, &design, "inner_coupled", Variant::AsShipped, 1);
    let t = fl.outcome.diverged_at.expect("diverges");
    assert!(fl.as_expected() && t > 0.5, "{}", fl.verdict());
    // e^{2.67 t}: from rest to the 90 deg bound in about a second.
    eprintln!("pendulum inner_coupled: {}", fl.verdict());
}

/// The printed outer-loop formulas (THESIS-NOTES A) in place of the corrected ones: the design
/// fails its cross-term certificate, and hac would never emit it; flown here only to show what
/// the correction is for.
fn with_printed_outer(spec: &hac::dsl::spec::Spec, design: &Design) -> Design {
    let mut d = Design {
        subsystems: design.subsystems.clone(),
    };
    for (sub, sd) in spec.subsystems.iter().zip(d.subsystems.iter_mut()) {
        let input = synth::outer_input(sub, &sd.plant, &sd.inner).expect("has an outer loop");
        let printed = match synth::outer::design_outer_printed(&input) {
            Ok(o) => o,
            Err(synth::outer::OuterError::CertificateFailed { design, .. }) => *design,
            Err(e) => panic!("{e}"),
        };
        sd.outer = Some(printed);
    }
    d
}

/// Fig. 3-9's claim as a predicate: the run completes and adaptation at least halves the
/// deviation from the nominal response (x over [40, 60) against the uncertain-baseline [10, 30)).
fn pendulum_outer_recovers(fl: &Flight, nominal: &Flight) -> (bool, f64) {
    if !fl.outcome.completed {
        return (false, f64::INFINITY);
    }
    let ratio = deviation(fl, nominal, "x", 40.0, 60.0) / deviation(fl, nominal, "x", 10.0, 30.0);
    (ratio < 0.5, ratio)
}

#[test]
fn pendulum_outer_loop_tracks_and_adaptation_recovers() {
    // Fig. 3-9. Checked by eye: x and theta follow the 1 m square wave of pendulum position with
    // oscillations after each edge, larger once the uncertainty is on at 10 s; after 30 s the
    // response returns towards the nominal one.
    let (spec, design) = load("pendulum.spec");
    let fl = fly_with(&spec, &design, "outer", Variant::AsShipped, 1);
    let nominal = fly_with(&spec, &design, "outer", Variant::Nominal, 1);
    let (ok, ratio) = pendulum_outer_recovers(&fl, &nominal);
    // Measured: deviation 0.069 m rms over [10, 30), 0.030 over [40, 60): ratio 0.44.
    assert!(ok, "adaptive: deviation ratio {ratio:.3}");
    // Without adaptation the deviation stays (measured ratio 1.00): the assertion fails.
    let baseline = fly_with(&spec, &design, "outer", Variant::NoAdaptation, 1);
    let (ok_b, ratio_b) = pendulum_outer_recovers(&baseline, &nominal);
    assert!(
        !ok_b,
        "baseline passes too (ratio {ratio_b:.3}): the assertion shows nothing"
    );
    // With the printed formulas of THESIS-NOTES A the assertion fails as well.
    let printed = with_printed_outer(&spec, &design);
    let fp = fly_with(&spec, &printed, "outer", Variant::AsShipped, 1);
    let fpn = fly_with(&spec, &printed, "outer", Variant::Nominal, 1);
    let (ok_p, ratio_p) = pendulum_outer_recovers(&fp, &fpn);
    eprintln!(
        "pendulum outer: ratio adaptive {ratio:.3}, baseline {ratio_b:.3}, printed formula {ratio_p:.3} ({})",
        fp.verdict()
    );
    assert!(!ok_p, "the printed formula passes too (ratio {ratio_p:.3})");
    // Measured: the printed-formula loop diverges at 13.5 s, 3.5 s after the uncertainty.
    let tp = fp.outcome.diverged_at.unwrap_or(f64::INFINITY);
    assert!(tp > 10.0 && tp < 20.0, "{}", fp.verdict());
    golden("pendulum", &fl, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn pendulum_limiter_keeps_the_pendulum_rate_near_80_deg_per_s() {
    // Fig. 3-10. Checked by eye: theta_dot flattens near 80 deg/s at the command edges where
    // `outer` peaks higher; gamma rises to 1 at those edges.
    let (spec, design) = load("pendulum.spec");
    let free = fly_with(&spec, &design, "outer", Variant::AsShipped, 1);
    let lim = fly_with(&spec, &design, "outer_limited", Variant::AsShipped, 1);
    assert!(lim.outcome.completed, "{}", lim.verdict());
    // Tolerance: 10 % over the 80 deg/s outer edge of the annulus. The limiter shapes the
    // reference model; the plant follows it only up to the tracking error, which the uncertainty
    // enlarges until adaptation has converged. Measured peak 84.8 deg/s (unlimited: 94.7).
    let bound = 80.0 * 1.1;
    let (p_free, p_lim) = (
        peak_deg(&free, "theta_dot", 0.0, 60.0),
        peak_deg(&lim, "theta_dot", 0.0, 60.0),
    );
    eprintln!("pendulum theta_dot peak: outer {p_free:.1}, outer_limited {p_lim:.1} deg/s");
    assert!(p_lim <= bound, "limited peak {p_lim:.1} deg/s");
    assert!(
        p_free > bound,
        "the unlimited run stays within {bound} too ({p_free:.1}): nothing shown"
    );
    let (_, g) = window(&lim, 0.0, 60.0, |g| g("gamma"));
    assert!(g > 0.99, "the limiter never saturated (max gamma {g})");
    // The reference model, which the limiter acts on, leaves the set too: by 5 % under the
    // uncertainty and 9 % while adapting (measured 84.4 and 87.5 deg/s), because the closed-loop
    // reference model is driven by the tracking error (L e_y) and Remark 17's argument needs that
    // error to have decayed. Asserted: it does leave the 80 deg/s set (the claim), and by less
    // than 15 % (a margin of 6 points over the measured 9 %, as the plant's 10 % over 6 %).
    let p_ref = peak_deg(&lim, "ref_theta_dot", 0.0, 60.0);
    for (a, b) in [(0.0, 10.0), (10.0, 30.0), (30.0, 60.0)] {
        eprintln!(
            "pendulum {a}-{b} s: theta_dot {:.1}, reference {:.1} deg/s",
            peak_deg(&lim, "theta_dot", a, b),
            peak_deg(&lim, "ref_theta_dot", a, b)
        );
    }
    assert!(
        p_ref > 80.0 && p_ref < 80.0 * 1.15,
        "reference peak {p_ref:.1} deg/s"
    );
    golden("pendulum", &lim, GOLDEN_EVERY, GOLDEN_REL);
}

/// Issue 16 item 1: the linear model flown with an actuator between the controller and the
/// plant. The cart force of Fig. 2-5's run (peaks of 15 to 18 N at the command edges) through a
/// first order (1000 rad/s, 1000 N/s) limited to [-10, 13] N about trim: the plant sees the
/// limited force (`cart.F.actual`) while the controller asks for more (`u_F`), and the tracking
/// survives. Without actuators the trace has no actuator column at all.
///
/// Measured, not asserted: this high-gain design (R = 1e-6) tolerates little more. A 30 rad/s
/// lag alone diverges at 16.9 s; limits of [-2, 5] N (ideal) or a rate of 200 N/s wind the
/// controller up (|u| to 1e33) and lose the tracking after the first edge that saturates,
/// because nothing in the certified design knows the limits yet (issue 16's saturation handling).
#[test]
fn pendulum_flies_through_a_saturating_actuator() {
    use hac::dsl::spec::ActuatorModel;
    let (mut spec, design) = load("pendulum.spec");
    let plain = fly_with(&spec, &design, "inner", Variant::Nominal, 1);
    assert!(plain
        .trace
        .columns
        .iter()
        .all(|c| !c.name.starts_with("cart.F.")));
    let a = &mut spec.subsystems[0].actuators[0];
    (a.min, a.max, a.rate) = (-10.0, 13.0, 1000.0);
    a.model = ActuatorModel::FirstOrder { bandwidth: 1000.0 };
    let fl = fly_with(&spec, &design, "inner", Variant::Nominal, 1);
    assert!(fl.outcome.completed, "{}", fl.verdict());
    assert!(fl.trace.index("cart.F.position").is_some());
    let extremes = |col: &str| {
        let c = fl.trace.column(col).unwrap();
        c.iter()
            .fold((f64::MAX, f64::MIN), |m, &v| (m.0.min(v), m.1.max(v)))
    };
    let (lo, hi) = extremes("cart.F.actual");
    let (u_lo, u_hi) = extremes("u_F");
    eprintln!("pendulum through an actuator: F achieved [{lo}, {hi}], commanded [{u_lo}, {u_hi}]");
    assert!(lo >= -10.0 && hi <= 13.0, "achieved force [{lo}, {hi}]");
    assert!(
        u_lo < -10.0 && u_hi > 13.0,
        "the command stays within the limits"
    );
    // Both limits are reached.
    assert!(
        lo < -10.0 + 1e-6 && hi > 13.0 - 1e-6,
        "achieved force [{lo}, {hi}]"
    );
    // Measured: 4.7e-9, 1.3e-7 and 7.4e-7 m/s rms over the last 5 s of three command levels.
    for (a, b) in [(5.0, 10.0), (15.0, 20.0), (45.0, 50.0)] {
        let e = x_dot_error(&fl, a, b);
        assert!(e < 1e-5, "x_dot rms error {e:e} over [{a}, {b})");
    }
}

// ----------------------------------------------------------------------------------- 747

#[test]
fn b747_inner_loop_adaptation_restores_pitch_rate_tracking() {
    // Fig. 2-7. Checked by eye: q follows the 2 deg/s square wave; from 10 s the uncertainty
    // (Lambda = 0.5, Psi_p = [4; -4]) makes it oscillate and grow; from 30 s it is back on the
    // command.
    let (spec, design) = load("b747.spec");
    let fl = fly_with(&spec, &design, "inner", Variant::AsShipped, 1);
    let baseline = fly_with(&spec, &design, "inner", Variant::NoAdaptation, 1);
    let err = |f: &Flight, a, b| window(f, a, b, |g| g("q") - g("cmd_q")).0;
    let (nominal, uncertain, late) = (
        err(&fl, 0.0, 10.0),
        err(&fl, 20.0, 30.0),
        err(&fl, 40.0, 60.0),
    );
    eprintln!(
        "747 inner: rms q error nominal {nominal:.3e}, uncertain {uncertain:.3e}, adaptive late \
         {late:.3e}; baseline: {}",
        baseline.verdict()
    );
    assert!(fl.outcome.completed, "{}", fl.verdict());
    // Measured: 4.6e-3, 0.19, 0.012 rad/s.
    assert!(uncertain > 10.0 * nominal, "the uncertainty had no effect");
    assert!(
        late < 0.1 * uncertain,
        "adaptation did not restore tracking"
    );
    // Without adaptation the loop stays degraded (or diverges): the assertion fails.
    let base_late = if baseline.outcome.completed {
        err(&baseline, 40.0, 60.0)
    } else {
        f64::INFINITY
    };
    assert!(
        base_late >= 0.1 * uncertain,
        "baseline late {base_late:e}: nothing shown"
    );
    golden("b747", &fl, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn b747_outer_loop_tracks_altitude_and_adaptation_keeps_it_stable() {
    // Fig. 3-12. Checked by eye: h follows the 1000 ft square wave with pitch-rate transients at
    // each edge; from 90 s the uncertainty makes q oscillate with growing amplitude (tens of
    // deg/s); after adaptation at 110 s the response settles back to the nominal shape.
    let (spec, design) = load("b747.spec");
    let fl = fly_with(&spec, &design, "outer", Variant::AsShipped, 1);
    let nominal = fly_with(&spec, &design, "outer", Variant::Nominal, 1);
    let baseline = fly_with(&spec, &design, "outer", Variant::NoAdaptation, 1);
    assert!(fl.outcome.completed, "{}", fl.verdict());
    let (q_nom, q_unc, q_late) = (
        peak_deg(&nominal, "q", 0.0, 200.0),
        peak_deg(&fl, "q", 90.0, 140.0),
        peak_deg(&fl, "q", 140.0, 200.0),
    );
    eprintln!(
        "747 outer: peak q nominal {q_nom:.1}, uncertain transients {q_unc:.1}, late {q_late:.1} \
         deg/s; baseline: {}",
        baseline.verdict()
    );
    // Large transients under uncertainty (measured 98 deg/s against 19 nominal), then back to
    // within 10 % of the nominal peak (measured 20.1).
    assert!(q_unc > 2.0 * q_nom);
    assert!(q_late < 1.1 * q_nom, "late peak {q_late:.1} deg/s");
    // Without adaptation the uncertain loop diverges (measured at 188.6 s).
    assert!(
        baseline.outcome.diverged_at.is_some(),
        "baseline: {}",
        baseline.verdict()
    );
    // B_d = 0 for the 747, so the printed and corrected formulas coincide (THESIS-NOTES A):
    // there is nothing for this scenario to show about them.
    golden("b747", &fl, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn b747_limiter_keeps_the_pitch_rate_near_15_deg_per_s() {
    // Fig. 3-13. Checked by eye: on the nominal plant (0-90 s) q flattens near 15 deg/s at each
    // edge, where `outer` peaks at 19 deg/s.
    let (spec, design) = load("b747.spec");
    let free = fly_with(&spec, &design, "outer", Variant::AsShipped, 1);
    let lim = fly_with(&spec, &design, "outer_limited", Variant::AsShipped, 1);
    assert!(lim.outcome.completed, "{}", lim.verdict());
    let bound = 15.0 * 1.1; // 10 %: as for the pendulum
    let (p_free, p_lim) = (
        peak_deg(&free, "q", 0.0, 90.0),
        peak_deg(&lim, "q", 0.0, 90.0),
    );
    let p_lim_late = peak_deg(&lim, "q", 140.0, 200.0);
    eprintln!(
        "747 q peak over the nominal phase: outer {p_free:.1}, limited {p_lim:.1} deg/s; \
         limited after adaptation {p_lim_late:.1}; under uncertainty before adaptation {:.1}",
        peak_deg(&lim, "q", 90.0, 140.0)
    );
    // Measured 16.2 (unlimited 19.0).
    assert!(p_lim <= bound, "limited peak {p_lim:.1} deg/s");
    assert!(
        p_free > bound,
        "unlimited stays within {bound} too: nothing shown"
    );
    // After adaptation the limited loop is back near its set (measured 18.0 deg/s; unlimited 20.1).
    assert!(
        p_lim_late < 20.0,
        "limited after adaptation {p_lim_late:.1} deg/s"
    );
    // NOT reproduced: the thesis keeps q within 15 deg/s throughout. Ours holds on the nominal
    // plant and (to 18 deg/s) after adaptation, but not while the uncertain baseline runs (up to
    // 240 deg/s over 90-110 s). The reference model leaves the set with the plant (measured
    // ref_q 238 deg/s): the closed-loop reference model is driven by the tracking error (L e_y),
    // which the limiter does not bound; Remark 17's argument needs that error to have decayed.
    let ref_uncertain = peak_deg(&lim, "ref_q", 90.0, 110.0);
    eprintln!("747 reference model's q over 90-110 s: {ref_uncertain:.1} deg/s");
    assert!(
        ref_uncertain > 10.0 * 15.0,
        "reference q {ref_uncertain:.1} deg/s"
    );
    golden("b747", &lim, GOLDEN_EVERY, GOLDEN_REL);
}

/// A sensor range (issue 14 item 7) in a flown scenario: the 747 pitch-rate loop of
/// specs/b747-actuators.spec with `sensor q` at +-1 deg/s while the command is a 2 deg/s square
/// wave. The controller refuses the first sample beyond the range and the run ends there, as a
/// divergence that names the measurement, not as a run that goes on with a faulty sample. The
/// same scenario without the sensor completes.
#[test]
fn a_measurement_beyond_its_sensor_range_ends_the_run_by_name() {
    let path = format!("{}/specs/b747-actuators.spec", env!("CARGO_MANIFEST_DIR"));
    let base = std::fs::read_to_string(&path).unwrap();
    let fly = |src: &str| {
        let spec = hac::dsl::compile("b747-actuators.spec", src).unwrap();
        let design = synth::synthesize(&spec).unwrap();
        hac::sim::fly(&spec, &design, spec.scenario("saturating").unwrap(), 100).unwrap()
    };
    let plain = fly(&base);
    assert!(plain.outcome.completed, "{:?}", plain.outcome);
    let anchor = "  measure  q\n";
    assert_eq!(base.matches(anchor).count(), 1);
    let sensed = base.replacen(
        anchor,
        "  sensor q { min = -1 deg/s  max = 1 deg/s }\n  measure  q\n",
        1,
    );
    let f = fly(&sensed);
    assert!(!f.outcome.completed);
    let t = f.outcome.diverged_at.unwrap();
    let why = f.outcome.reason.clone().unwrap();
    assert!(
        why.contains("y_p[0]") && why.contains("outside its sensor range"),
        "{why}"
    );
    // q follows the 2 deg/s command within a second or so of the start.
    assert!(t > 0.0 && t < 3.0, "refused at {t} s: {why}");
}
