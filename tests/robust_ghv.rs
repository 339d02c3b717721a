//! The robust law on the GHV (issue 16): the Gamma window of the adaptive runs with it (as
//! shipped: `projection = auto`, `saturation = freeze`, Table 4.4's limits as the output limiter)
//! and without it (`robust = off`: the thesis's law on the same limited actuators).
//!
//! Measured with `gamma_window` (Gamma of the longitudinal and lateral loops together, the
//! Sec. 4.6 uncertainty at 5 s), on climb_adaptive and turn_adaptive, on a grid of 14 values from
//! 2e8 to 1e11 and on two builds whose outer-loop SDP answers differ by 1e-5 relative (the nalgebra
//! and the faer numerics):
//!
//! | Gamma        | 2e8    | 3e8 ... 7e9 | 1e10 ... 1e11                                         |
//! | thesis's law | depart | fly         | the turn departs every time (35 s at 1e10, 14 s at 1e11) |
//! | robust law   | depart | fly         | the turn departs or flies by chance                    |
//!
//! ("depart": both depart at 11.0 s, at the same time with either law: the adaptation is too slow
//! for the +8.3 1/s short period, which no saturation handling changes.) Below 1e10 the two laws
//! fly the same trajectories (projection and freezing never act). Above it the robust law's turn
//! is chaotic in the design: which of 1e10, 1.5e10, 2e10, 3e10 and 1e11 fly changes between the
//! two builds, so no single Gamma there is a claim. The window in which every run flies is
//! 3e8-7e9 with either law, 1.4 decades; the robust law does not widen it reliably, short of the
//! two decades issue 16 hoped for. Surfaces ten times as fast as Table 4.4's (rate limit
//! 1000 deg/s, bandwidth 1500 rad/s) do not change that: the robust turn flew at all five of
//! 1e10 ... 5e10 on one build and at two of them on the other; the thesis's law departed at each.

mod common;

use common::root;
use hac::dsl::spec::Spec;
use hac::synth;

/// The shipped GHV spec with Gamma of the longitudinal and lateral loops set to `gamma`.
fn ghv(gamma: f64) -> Spec {
    let path = root().join("specs/ghv.spec");
    let src = std::fs::read_to_string(&path).unwrap();
    with_gamma(
        hac::dsl::compile(&path.to_string_lossy(), &src).unwrap(),
        gamma,
    )
}

fn with_gamma(mut spec: Spec, gamma: f64) -> Spec {
    for sub in &mut spec.subsystems {
        if sub.name != "velocity" {
            let n = sub.design.inner.gamma.nrows();
            sub.design.inner.gamma = nalgebra::DMatrix::identity(n, n) * gamma;
        }
    }
    spec
}

fn fly(spec: &Spec, design: &synth::Design, name: &str, robust: bool) -> hac::sim::Flight {
    let mut sc = spec.scenario(name).unwrap().clone();
    sc.robust = robust;
    hac::sim::fly(spec, design, &sc, 100).unwrap()
}

/// The window's edges, asserted with margin on both sides of each: at 3e8 and 7e9 (the ends of
/// the window, 2.3 and 0.7 times the shipped Gamma) both adaptive runs complete with either law;
/// at 2e8 both depart (at 11.0 s); at 1e10 the thesis's law departs in the turn (35.3 s measured).
/// The robust law above 1e10 is not asserted: it flies or departs by chance (see the top).
#[test]
fn the_gamma_window_of_the_adaptive_runs_is_3e8_to_7e9() {
    for gamma in [3e8, 7e9] {
        let spec = ghv(gamma);
        let design = synth::synthesize(&spec).unwrap();
        for robust in [true, false] {
            for name in ["climb_adaptive", "turn_adaptive"] {
                let f = fly(&spec, &design, name, robust);
                eprintln!("Gamma {gamma:.0e} robust {robust} {name}: {}", f.verdict());
                assert!(
                    f.outcome.completed,
                    "Gamma {gamma:e} {name}: {}",
                    f.verdict()
                );
            }
        }
    }
    let spec = ghv(2e8);
    let design = synth::synthesize(&spec).unwrap();
    for robust in [true, false] {
        let f = fly(&spec, &design, "climb_adaptive", robust);
        assert!(!f.outcome.completed, "Gamma 2e8 climb: {}", f.verdict());
    }
    let spec = ghv(1e10);
    let design = synth::synthesize(&spec).unwrap();
    let f = fly(&spec, &design, "turn_adaptive", false);
    assert!(
        !f.outcome.completed,
        "Gamma 1e10 turn, thesis's law: {}",
        f.verdict()
    );
}

#[test]
#[ignore = "measurement: about 40 s in release; run with --ignored --nocapture"]
fn gamma_window() {
    let gammas: Vec<f64> = std::env::var("HAC_GAMMAS")
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| {
            vec![
                2e8, 3e8, 5e8, 1e9, 2e9, 3e9, 5e9, 7e9, 1e10, 1.5e10, 2e10, 3e10, 5e10, 1e11,
            ]
        });
    for &g in &gammas {
        let spec = ghv(g);
        let design = synth::synthesize(&spec).unwrap();
        for robust in [false, true] {
            for name in ["climb_adaptive", "turn_adaptive"] {
                let f = fly(&spec, &design, name, robust);
                eprintln!("Gamma {g:.0e} robust {robust} {name}: {}", f.verdict());
            }
        }
    }
}
