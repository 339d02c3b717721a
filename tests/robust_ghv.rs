//! The robust law on the GHV (issue 16): the Gamma window of the adaptive runs with it (as
//! shipped: `projection = auto`, `saturation = freeze`, Table 4.4's limits as the output limiter)
//! and without it (`robust = off`: the thesis's law on the same limited actuators).
//!
//! Measured with `gamma_window` (Gamma of the longitudinal and lateral loops together, the
//! Sec. 4.6 uncertainty at 5 s), on climb_adaptive and turn_adaptive ("turn" = turn_adaptive
//! departs, the climb flies):
//!
//! | Gamma        | 1e8, 2e8 | 3e8 | 1e9 | 3e9 | 1e10              | 3e10              | 1e11             |
//! | thesis's law | depart   | fly | fly | fly | turn departs 35 s | turn departs 17 s | turn departs 14 s |
//! | robust law   | depart   | fly | fly | fly | fly               | turn departs 18 s | fly              |
//!
//! ("depart": both depart 4 to 6 s after the uncertainty, at the same time with either law: the
//! adaptation is too slow for the +8.3 1/s short period, which no saturation handling changes.)
//! The window in which every run flies grows from 3e8-3e9 to 3e8-1e10: half a decade, not the two
//! decades issue 16 hoped for. Above it the runs are sensitive (3e10 departs, 1e11 flies).

mod common;

use common::root;
use hac::dsl::spec::Spec;
use hac::synth;

/// The shipped GHV spec with Gamma of the longitudinal and lateral loops set to `gamma`.
fn ghv(gamma: f64) -> Spec {
    let mut spec = hac::dsl::load(root().join("specs/ghv.spec")).unwrap();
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

/// Gamma = 1e10, ten times the shipped value: the adaptive turn departs with the thesis's law
/// and completes with the robust law (measured: departs at 35.3 s; completes).
#[test]
fn the_robust_law_flies_the_adaptive_turn_at_ten_times_the_shipped_gamma() {
    let spec = ghv(1e10);
    let design = synth::synthesize(&spec).unwrap();
    let with = fly(&spec, &design, "turn_adaptive", true);
    let without = fly(&spec, &design, "turn_adaptive", false);
    eprintln!(
        "Gamma 1e10 turn_adaptive: robust {}; thesis's law {}",
        with.verdict(),
        without.verdict()
    );
    assert!(with.outcome.completed, "{}", with.verdict());
    assert!(!without.outcome.completed, "{}", without.verdict());
}

#[test]
#[ignore = "measurement: about a minute per run; run with --ignored --nocapture"]
fn gamma_window() {
    let gammas: Vec<f64> = std::env::var("HAC_GAMMAS")
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| vec![1e8, 2e8, 3e8, 1e9, 3e9, 1e10, 3e10, 1e11]);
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
