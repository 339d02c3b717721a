//! The GHV-like nonlinear model (thesis Ch. 4, not the AFRL model) flown by the three certified
//! subsystem controllers of specs/ghv.spec: the claims of Sec. 4.6 that reproduce on our model as
//! numeric assertions, the ones that do not stated as such, and golden traces.
//!
//! Golden files (tests/golden/ghv/*.csv, 5 rows per second) were produced by this code and
//! checked by eye against the thesis's descriptions (each test says what was checked). Tolerance
//! relative to each column's range over the run (`common::golden`). How much the runs amplify a
//! last-bit difference (another machine's libm in the atmosphere and trigonometry, the SDP) was
//! measured by moving the trim speed by 2e-15 (relative): nominal runs move by at most 1e-7 of a
//! column's range, the adaptive runs under the uncertainty by 2.2e-5 (the adaptation at
//! Gamma = 1e9 with saturating elevators; the difference stays bounded), the diverging baseline
//! by 4.4e-4 (in its last samples). The tolerances are those with a margin of 4 or more.

mod common;

use common::{fly_with, golden, load, peak, window, Variant};
use hac::sim::Flight;

const GOLDEN_EVERY: usize = 200; // 1 kHz: 5 rows per second
const GOLDEN_REL: f64 = 1e-6;
/// The adaptive runs under the uncertainty (measured 2.2e-5, see the top).
const GOLDEN_REL_ADAPTIVE: f64 = 1e-4;
/// The diverging baseline (measured 4.4e-4, see the top); its divergence time is asserted apart.
const GOLDEN_REL_DIVERGING: f64 = 2e-3;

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
    // Fig. 4-15/4-16, on the 50 ft/s climb command of specs/ghv.spec. Checked by eye: h follows
    // the ramp smoothly to +1000 ft (2 % overshoot), alpha and theta rise by a fraction of a
    // degree while climbing, surfaces and throttle move gently; heading held.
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
    // "Without large surface rates": measured 0.04 deg/s against the 100 deg/s limit, and an
    // alpha excursion of 0.34 deg.
    assert!(rate < 0.1, "surface rate {rate} deg/s");
    assert!(alpha < 0.5, "alpha excursion {alpha} deg");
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
            golden("ghv", &f, GOLDEN_EVERY, GOLDEN_REL_DIVERGING);
        }
    }
}

/// Largest |deflection| of the four surfaces (deg).
fn surface_peak(f: &Flight) -> f64 {
    [
        "surface.r_elv",
        "surface.l_elv",
        "surface.r_rud",
        "surface.l_rud",
    ]
    .iter()
    .map(|c| peak(f, c, 0.0, f64::INFINITY).to_degrees())
    .fold(0.0, f64::max)
}

fn last(f: &Flight, col: &str) -> f64 {
    *f.trace.column(col).unwrap().last().unwrap()
}

/// Corollary 3's z'_g,cmd,max (3.108) of a lateral limiter, in deg of heading.
fn corollary_3_bound(design: &hac::synth::Design, limiter: &str) -> f64 {
    let lat = design
        .subsystems
        .iter()
        .find(|d| d.name == "lateral")
        .unwrap();
    let (_, l) = lat.limiters.iter().find(|(n, _)| n == limiter).unwrap();
    l.zg_cmd_max.to_degrees()
}

#[test]
fn adaptation_keeps_the_uncertain_ghv_stable_and_tracking() {
    // Figs. 4-19/4-20 and 4-25/4-26: with all three Sec. 4.6 cases the adaptive controller
    // keeps the GHV stable and tracks, "during the course of adaptation some large undesirable
    // oscillations are observed". Checked by eye: after the uncertainty (5 s) the elevators
    // swing while the adaptation catches up, p oscillates by a few deg/s and dies out; h climbs
    // to +1000 ft; the turn banks to ~23 deg and creeps to the heading.
    let (spec, design) = load("ghv.spec");
    let climb = fly_with(&spec, &design, "climb_adaptive", Variant::AsShipped, 1);
    let turn = fly_with(&spec, &design, "turn_adaptive", Variant::AsShipped, 1);
    let climb_nominal = fly_with(&spec, &design, "climb_adaptive", Variant::Nominal, 1);
    assert!(climb.outcome.completed, "{}", climb.verdict());
    assert!(turn.outcome.completed, "{}", turn.verdict());
    let dh = last(&climb, "h") - climb.trace.column("h").unwrap()[0];
    let psi = last(&turn, "psi").to_degrees();
    let (sc, sn, st) = (
        surface_peak(&climb),
        surface_peak(&climb_nominal),
        surface_peak(&turn),
    );
    eprintln!(
        "adaptive, uncertain: climb {dh:.1} ft (surfaces to {sc:.1} deg, nominal plant {sn:.2}), \
         heading {psi:.2} deg (surfaces to {st:.1} deg)"
    );
    // Measured 998.8 ft and 4.71 deg (the uncertain turn is slower than the nominal one).
    assert!((dh - 1000.0).abs() < 50.0, "climb {dh}");
    assert!((psi - 5.0).abs() < 1.0, "heading {psi}");
    // The oscillations: measured 18.4 deg (climb) and 18.3 deg (turn) of surface against
    // 0.15 deg for the same climb on the nominal plant, inside the 30 deg limit.
    assert!(sc > 10.0 * sn && sc < 30.0 && st > 5.0, "{sc} {sn} {st}");
    // Adaptation is what keeps it flying: without it both depart within seconds.
    for name in ["climb_adaptive", "turn_adaptive"] {
        let b = fly_with(&spec, &design, name, Variant::NoAdaptation, 1);
        let t = b.outcome.diverged_at.unwrap_or(f64::INFINITY);
        assert!(t < 10.0, "{name} without adaptation: {}", b.verdict());
    }
    // Not a lucky timing: the uncertainty coming on at 3 s or 7 s (the climb command stays at
    // 10 s) is flown too.
    for at in [3.0, 7.0] {
        let f = fly_with(
            &spec,
            &design,
            "climb_adaptive",
            Variant::UncertaintyAt(at),
            1,
        );
        let dh = last(&f, "h") - f.trace.column("h").unwrap()[0];
        assert!(
            f.outcome.completed && (dh - 1000.0).abs() < 50.0,
            "uncertainty at {at} s: {} (climb {dh})",
            f.verdict()
        );
    }
    golden("ghv", &climb, GOLDEN_EVERY, GOLDEN_REL_ADAPTIVE);
    golden("ghv", &turn, GOLDEN_EVERY, GOLDEN_REL_ADAPTIVE);
}

#[test]
fn sideslip_stays_in_the_set_but_the_limiter_does_not_reduce_the_oscillations() {
    // Figs. 4-27 to 4-29. Corollary 3 holds for the 5 deg command, as the thesis says, and
    // |beta| stays inside the 0.2 deg outer edge, but with or without the limiter. The thesis's
    // "drastically reduced oscillations" do NOT reproduce: on our model the reference model's
    // sideslip, which the limiter acts on, hardly passes the 0.1 deg inner edge, the limiter
    // barely acts, and the run matches turn_adaptive. Asserted so that a change that makes the
    // limiter matter is noticed.
    let (spec, design) = load("ghv.spec");
    let bound = corollary_3_bound(&design, "beta");
    let lim = fly_with(&spec, &design, "turn_beta_limited", Variant::AsShipped, 1);
    let free = fly_with(&spec, &design, "turn_adaptive", Variant::AsShipped, 1);
    assert!(lim.outcome.completed, "{}", lim.verdict());
    let beta = peak(&lim, "beta", 0.0, 90.0).to_degrees();
    let beta_free = peak(&free, "beta", 0.0, 90.0).to_degrees();
    let ref_beta = peak(&lim, "ref_beta", 0.0, 90.0).to_degrees();
    let (_, g) = window(&lim, 0.0, 90.0, |g| g("gamma"));
    let (rl, _) = window(&lim, 10.0, 90.0, |g| g("beta"));
    let (rf, _) = window(&free, 10.0, 90.0, |g| g("beta"));
    eprintln!(
        "beta limited: z'_g,cmd,max {bound:.2} deg, peak |beta| {beta:.3} deg (without the \
         limiter {beta_free:.3}, reference model {ref_beta:.3}), max gamma {g:.3}, rms beta \
         {:.4} deg (without the limiter {:.4})",
        rl.to_degrees(),
        rf.to_degrees()
    );
    // Measured 6.91 deg > the 5 deg command.
    assert!(bound > 5.0, "z'_g,cmd,max {bound} deg");
    // Measured 0.148 and 0.146 deg against the 0.2 deg outer edge (tolerance 10 % of the edge).
    assert!(beta < 0.2 * 1.1, "peak beta {beta} deg");
    assert!(
        beta_free < 0.2 * 1.1,
        "peak beta without the limiter {beta_free} deg"
    );
    // Why the limiter hardly acts: the reference model's sideslip peaks at 0.114 deg, just past
    // the 0.1 deg inner edge (gamma at most 0.14; the ramp reaches 1 at 0.2 deg, so 0.15 and
    // 0.3 are the bounds that still mean "barely"). The rms sideslip differs by 0.1 %
    // (tolerance 1 %).
    assert!(ref_beta < 0.15, "reference beta {ref_beta}");
    assert!(g < 0.3, "gamma {g}");
    assert!((rl - rf).abs() < 0.01 * rf, "rms beta {rl} vs {rf}");
}

#[test]
fn roll_limiter_keeps_the_uncertain_turn_flyable_short_of_the_command() {
    // Figs. 4-30/4-31 and Corollary 3: the 10 deg heading command exceeds z'_g,cmd,max for the
    // roll limiter, so asymptotic tracking is not guaranteed: with the bank held (the plant's
    // near 23 deg) the turn rate g tan(phi) / V stays near 0.13 deg/s at most, and the heading
    // falls short in the run.
    // Without the limiter the command banks the uncertain vehicle past 75 deg and it departs.
    // Checked by eye: the reference model's phi (dashed) rises to the 18-20 deg annulus and rides
    // it, with one excursion while the adaptation rings (31-39 s, gamma = 1 brings it back); the
    // plant's phi follows 17 % above it; psi creeps towards 10 deg and is short of it at 90 s.
    let (spec, design) = load("ghv.spec");
    let bound = corollary_3_bound(&design, "roll");
    let lim = fly_with(&spec, &design, "turn_roll_limited", Variant::AsShipped, 1);
    let free = fly_with(&spec, &design, "turn_roll_limited", Variant::NoLimiter, 1);
    assert!(lim.outcome.completed, "{}", lim.verdict());
    assert!(free.outcome.diverged_at.is_some(), "{}", free.verdict());
    let deg = |c: &str, a: f64| peak(&lim, c, a, 90.0).to_degrees();
    let (bank, late) = (deg("phi", 0.0), deg("phi", 40.0));
    let (ref_bank, ref_late) = (deg("ref_phi", 0.0), deg("ref_phi", 40.0));
    let (_, g) = window(&lim, 0.0, 90.0, |g| g("gamma"));
    let end = last(&lim, "psi").to_degrees();
    eprintln!(
        "roll limited: z'_g,cmd,max {bound:.2} deg; reference model's bank peak {ref_bank:.2} deg \
         ({ref_late:.2} after 40 s), the plant's {bank:.2} ({late:.2}); max gamma {g:.2}; final \
         heading {end:.2} deg; unlimited: {}",
        free.verdict()
    );
    // Measured 1.36 deg, below the 10 deg command.
    assert!(bound < 10.0, "z'_g,cmd,max {bound} deg");
    assert!(g > 0.99);
    // The limiter acts on the reference model (Sec. 3.6): measured 19.75 deg after 40 s against
    // the 20 deg outer edge (tolerance 2 %). Its peak, 25.4 deg, is the excursion at 31-39 s:
    // the closed-loop reference model is driven by the tracking error (L e_y), which the
    // limiter's gain does not bound (Remark 17; tolerance 30 %).
    assert!(
        ref_late < 20.0 * 1.02,
        "reference bank after 40 s {ref_late}"
    );
    assert!(ref_bank < 20.0 * 1.3, "reference bank {ref_bank}");
    // The plant banks more than the reference model by Appendix A's roll kinematics: the
    // design model has phi' = 0.8535 p, the vehicle phi' = p (specs/ghv.spec). Measured 23.15
    // deg after 40 s (20 / 0.8535 = 23.43) and 29.75 at the peak (25.4 / 0.8535 = 29.75);
    // tolerance 5 % on the ratio.
    assert!(late < 1.05 * 20.0 / 0.8535, "bank after 40 s {late}");
    assert!(bank < 1.05 * ref_bank / 0.8535, "bank {bank}");
    // Measured 7.38 deg: moving towards the command, short of it at the end of the run (a mean
    // turn rate of 0.092 deg/s from the step; 10 deg would need 0.125). Asserted below 9 deg, a
    // 1.6 deg margin over the measurement and 1 deg short of the command.
    assert!(end > 5.0 && end < 9.0, "final heading {end}");
    golden("ghv", &lim, GOLDEN_EVERY, GOLDEN_REL_ADAPTIVE);
}
