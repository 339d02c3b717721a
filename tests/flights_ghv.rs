//! The GHV-like nonlinear model (thesis Ch. 4, not the AFRL model) flown by the three certified
//! subsystem controllers of specs/ghv.spec: the claims of Sec. 4.6 that reproduce on our model as
//! numeric assertions, the ones that do not stated as such, and golden traces.
//!
//! Golden files (tests/golden/ghv/*.csv, 5 rows per second) were produced by this code and
//! checked by eye against the thesis's descriptions (each test says what was checked). Tolerance
//! 1e-6 of each column's largest magnitude, as for the linear examples: deterministic on one
//! machine; across machines libm's last-bit differences (atmosphere, trigonometry) and the
//! synthesis' SDP enter at ~1e-12 and the diverging runs amplify them.

mod common;

use common::{fly_with, golden, load, window, Variant};
use hac::sim::Flight;

const GOLDEN_EVERY: usize = 200; // 1 kHz: 5 rows per second
const GOLDEN_REL: f64 = 1e-6;

fn peak(f: &Flight, col: &str, a: f64, b: f64) -> f64 {
    window(f, a, b, |g| g(col)).1
}

/// Largest |change| of a column from its value at t = 0 (states are absolute).
fn excursion(f: &Flight, col: &str) -> f64 {
    let c = f.trace.column(col).unwrap();
    c.iter().map(|v| (v - c[0]).abs()).fold(0.0, f64::max)
}

#[test]
fn pitch_doublet_is_tracked_nominally() {
    // Fig. 4-11/4-12. Checked by eye: q follows the 2 deg/s doublet with a short lag, alpha and
    // theta rise and return, the elevator moves by under 2 deg, the lateral states stay at trim.
    let (spec, design) = load("ghv.spec");
    let f = fly_with(&spec, &design, "pitch_doublet", Variant::AsShipped, 1);
    assert!(f.outcome.completed, "{}", f.verdict());
    let deg = 1f64.to_radians();
    let q0 = f.trace.column("q").unwrap()[0];
    let (err, _) = window(&f, 1.0, 20.0, |g| g("q") - q0 - (g("cmd_q") - q0));
    let elevator = peak(&f, "u_elevator", 0.0, 20.0).to_degrees();
    eprintln!(
        "pitch doublet: rms q error {:.3} deg/s, peak elevator command {elevator:.2} deg",
        err.to_degrees()
    );
    // Measured 0.46 deg/s rms against a 2 deg/s doublet (the lag at each edge).
    assert!(
        err < 0.25 * 2.0 * deg,
        "rms error {:.3} deg/s",
        err.to_degrees()
    );
    // Measured 1.68 deg: far inside the 30 deg limit (Fig. 4-12's small inputs).
    assert!(elevator < 2.0, "elevator {elevator} deg");
    assert!(excursion(&f, "phi") < 0.1 * deg);
    golden("ghv", &f, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn lateral_doublet_is_tracked_nominally() {
    // Fig. 4-13/4-14, on r (the printed C_pz regulates r: THESIS-NOTES D), 0.5 deg/s (the spec
    // says why). Checked by eye: r follows the doublet; the vehicle banks (to ~37 deg: a yaw
    // rate at Mach 6 needs bank) and rolls back.
    let (spec, design) = load("ghv.spec");
    let f = fly_with(&spec, &design, "lateral_doublet", Variant::AsShipped, 1);
    assert!(f.outcome.completed, "{}", f.verdict());
    let r0 = f.trace.column("r").unwrap()[0];
    let (err, _) = window(&f, 1.0, 20.0, |g| g("r") - g("cmd_r"));
    eprintln!(
        "lateral doublet: rms r error {:.3} deg/s (r at trim {r0:e})",
        err.to_degrees()
    );
    // Measured 0.109 deg/s rms against the 0.5 deg/s doublet.
    assert!(
        err < 0.25 * 0.5f64.to_radians(),
        "rms error {:.3} deg/s",
        err.to_degrees()
    );
    golden("ghv", &f, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn climb_is_smooth_and_reaches_1000_ft() {
    // Fig. 4-15/4-16. Checked by eye: h rises smoothly to +1000 ft with a ~10 % overshoot, alpha
    // and theta by a few degrees, surfaces and throttle move gently; heading held.
    let (spec, design) = load("ghv.spec");
    let f = fly_with(&spec, &design, "climb_nominal", Variant::AsShipped, 1);
    assert!(f.outcome.completed, "{}", f.verdict());
    let h = f.trace.column("h").unwrap();
    let dh_end = h.last().unwrap() - h[0];
    let rate = [
        "surface_rate.r_elv",
        "surface_rate.l_elv",
        "surface_rate.r_rud",
        "surface_rate.l_rud",
    ]
    .iter()
    .map(|c| peak(&f, c, 0.0, 60.0).to_degrees())
    .fold(0.0, f64::max);
    let alpha = excursion(&f, "alpha").to_degrees();
    eprintln!("climb: final dh {dh_end:.1} ft, peak surface rate {rate:.2} deg/s, alpha excursion {alpha:.2} deg");
    assert!((dh_end - 1000.0).abs() < 50.0, "final climb {dh_end} ft");
    // "Without large surface rates": measured 0.47 deg/s against the 100 deg/s limit.
    assert!(rate < 0.6, "surface rate {rate} deg/s");
    assert!(alpha < 5.0);
    assert!(excursion(&f, "psi").to_degrees() < 0.1);
    golden("ghv", &f, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn turn_reaches_the_heading_smoothly() {
    // Fig. 4-21/4-22. Checked by eye: the vehicle banks (to ~28 deg: at Mach 6 the turn rate is
    // only g tan(phi)/V) and turns to +5 deg; altitude held; beta stays tiny.
    let (spec, design) = load("ghv.spec");
    let f = fly_with(&spec, &design, "turn_nominal", Variant::AsShipped, 1);
    assert!(f.outcome.completed, "{}", f.verdict());
    let psi = f.trace.column("psi").unwrap();
    let end = psi.last().unwrap().to_degrees();
    let bank = excursion(&f, "phi").to_degrees();
    let dh = excursion(&f, "h");
    eprintln!(
        "turn: final heading {end:.3} deg, peak bank {bank:.1} deg, altitude excursion {dh:.2} ft"
    );
    assert!((end - 5.0).abs() < 0.5, "final heading {end}");
    // Measured 27.7 deg: what g tan(phi) / V needs to turn 5 deg in about 45 s.
    assert!(bank > 20.0 && bank < 35.0, "bank {bank}");
    assert!(dh < 50.0);
    golden("ghv", &f, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn the_uncertainty_destabilises_the_baseline_within_seconds() {
    // Figs. 4-17 and 4-23: "destabilize the GHV within a matter of seconds". Checked by eye: the
    // roll mode departs first (p, phi growing from ~2 s after the uncertainty), then alpha.
    let (spec, design) = load("ghv.spec");
    for name in ["climb_uncertain_baseline", "turn_uncertain_baseline"] {
        let f = fly_with(&spec, &design, name, Variant::AsShipped, 1);
        let t = f.outcome.diverged_at.unwrap_or(f64::INFINITY);
        eprintln!("{name}: {}", f.verdict());
        // Uncertainty at 5 s; measured divergence at 8.70 s (for the turn, before its command at
        // 10 s: the uncertainty alone destabilises the trimmed vehicle).
        assert!(t > 8.0 && t < 9.5, "{}", f.verdict());
        assert!(f.as_expected(), "{}", f.verdict());
        // The nominal plant flies the same commands to the end: the uncertainty is the cause.
        let n = fly_with(&spec, &design, name, Variant::Nominal, 1);
        assert!(n.outcome.completed, "nominal {name}: {}", n.verdict());
        if name == "climb_uncertain_baseline" {
            golden("ghv", &f, GOLDEN_EVERY, GOLDEN_REL);
        }
    }
}

#[test]
fn adaptation_does_not_rescue_our_ghv_like_model() {
    // NOT the thesis's result (Figs. 4-19, 4-25): there the adaptive controller keeps the GHV
    // stable. Here it diverges when the baseline does. Asserted so that a change that fixes it
    // (or makes it worse) is noticed, and so that the spec's `expect diverges` stays honest.
    let (spec, design) = load("ghv.spec");
    let adaptive = fly_with(&spec, &design, "climb_adaptive", Variant::AsShipped, 1);
    let baseline = fly_with(&spec, &design, "climb_adaptive", Variant::NoAdaptation, 1);
    let (ta, tb) = (
        adaptive.outcome.diverged_at.unwrap_or(f64::INFINITY),
        baseline.outcome.diverged_at.unwrap_or(f64::INFINITY),
    );
    eprintln!("climb_adaptive: adaptive diverges at {ta:.3} s, baseline at {tb:.3} s");
    assert!(
        ta.is_finite() && (ta - tb).abs() < 1.0,
        "adaptive {ta}, baseline {tb}"
    );
}

#[test]
fn adaptation_restores_stability_under_each_group_of_cases() {
    // Ours (the Sec. 4.6 cases apart, see specs/ghv.spec): the baseline diverges, the adaptive
    // controller flies the command. Checked by eye: after the uncertainty the adaptive climb
    // shows a brief alpha/q transient and reaches +1000 ft; the turn banks, oscillates in beta
    // by a few tenths of a degree and reaches the heading.
    let (spec, design) = load("ghv.spec");
    let climb = fly_with(&spec, &design, "climb_cg_adaptive", Variant::AsShipped, 1);
    let climb_base = fly_with(
        &spec,
        &design,
        "climb_cg_adaptive",
        Variant::NoAdaptation,
        1,
    );
    let turn = fly_with(
        &spec,
        &design,
        "turn_surfaces_adaptive",
        Variant::AsShipped,
        1,
    );
    let turn_base = fly_with(
        &spec,
        &design,
        "turn_surfaces_adaptive",
        Variant::NoAdaptation,
        1,
    );
    eprintln!(
        "CG case: adaptive {}, baseline {}; surfaces and C_l: adaptive {}, baseline {}",
        climb.verdict(),
        climb_base.verdict(),
        turn.verdict(),
        turn_base.verdict()
    );
    // Measured: baselines diverge at 12.5 s and 23.1 s.
    assert!(climb_base.outcome.diverged_at.is_some() && turn_base.outcome.diverged_at.is_some());
    assert!(climb.outcome.completed && turn.outcome.completed);
    let h = climb.trace.column("h").unwrap();
    let dh = h.last().unwrap() - h[0];
    let psi = turn
        .trace
        .column("psi")
        .unwrap()
        .last()
        .unwrap()
        .to_degrees();
    eprintln!("adaptive: climb {dh:.1} ft, heading {psi:.2} deg");
    // Measured 1000.0 ft and 4.46 deg.
    assert!((dh - 1000.0).abs() < 50.0, "climb {dh}");
    assert!((psi - 5.0).abs() < 1.0, "heading {psi}");
    golden("ghv", &climb, GOLDEN_EVERY, GOLDEN_REL);
    golden("ghv", &turn, GOLDEN_EVERY, GOLDEN_REL);
}

#[test]
fn roll_limiter_keeps_a_large_turn_flyable() {
    // Sec. 4.6.3 (Figs. 4-30/4-31) on the nominal plant: a 10 deg heading command. Without the
    // limiter the bank grows past 50 deg and our lateral loop departs; with it the bank stays
    // near the 20 deg set and the turn continues, more slowly. Checked by eye: gamma saturates
    // while phi is held, the heading creeps towards 10 deg.
    let (spec, design) = load("ghv.spec");
    let lim = fly_with(
        &spec,
        &design,
        "turn_roll_limited_nominal",
        Variant::AsShipped,
        1,
    );
    let free = fly_with(&spec, &design, "turn_10_nominal", Variant::AsShipped, 1);
    assert!(lim.outcome.completed, "{}", lim.verdict());
    assert!(free.outcome.diverged_at.is_some(), "{}", free.verdict());
    let bank = excursion(&lim, "phi").to_degrees();
    let (_, g) = window(&lim, 0.0, 90.0, |g| g("gamma"));
    let end = lim
        .trace
        .column("psi")
        .unwrap()
        .last()
        .unwrap()
        .to_degrees();
    eprintln!("roll limited: peak bank {bank:.1} deg, max gamma {g:.2}, final heading {end:.2} deg; unlimited: {}", free.verdict());
    // The limiter shapes the reference model; the plant's bank overshoots it. Measured 30.3 deg
    // against the 20 deg set: tolerance 12 deg (the unlimited run passes 90 deg).
    assert!(bank < 20.0 + 12.0, "bank {bank}");
    assert!(g > 0.99);
    // The heading moves towards the command but, with the bank limited, has not reached it.
    assert!(end > 2.0 && end < 10.0, "final heading {end}");
    golden("ghv", &lim, GOLDEN_EVERY, GOLDEN_REL);
}
