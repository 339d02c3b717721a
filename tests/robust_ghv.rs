//! The robust law on the GHV (issue 16): the Gamma window of the adaptive runs with it (as
//! shipped: `projection = auto`, `saturation = freeze`, `anti_windup = auto`, Table 4.4's limits
//! as the output limiter) and without it (`robust = off`: the thesis's law on the same limited
//! actuators).
//!
//! Measured with `gamma_window` (Gamma of the longitudinal and lateral loops together, the
//! Sec. 4.6 uncertainty at 5 s), on climb_adaptive and turn_adaptive, this build:
//!
//! | Gamma        | 2e8    | 3e8 ... 7e9 | 8e9           | 1e10         | 1.2e10 ... 3e10 |
//! | thesis's law | depart | fly         | turn departs  | turn departs | turn departs    |
//! | robust law   | depart | fly         | turn departs  | flies        | turn departs    |
//!
//! ("depart": both depart at 11.0 s, at the same time with either law: the adaptation is too slow
//! for the +8.3 1/s short period, which no saturation handling changes.) Above 7e9 the turn's
//! outcome hangs on the last bits: the turn flies near the alpha and beta bounds (a departure is
//! |alpha| or |beta| beyond 20 deg by 0.01 to 1 %), and the error integral's fused map (a
//! rounding-level change of the f64 law) turned the robust law's 1.2e10, 1.5e10 and 2e10 from
//! flying into departing (at 34.3 s, 59.5 s and 35.4 s), and 8e9 departs while 1e10 flies. The window that holds is
//! therefore 3e8-7e9 (1.4 decades) with either law; the 3e8-2e10 (1.8 decades) the anti-windup
//! seemed to give was one rounding's luck, and the two decades issue 16 asks for are not met.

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

/// The window's edges: inside it, at 3e8, 1e9 and 5e9, both adaptive runs complete with either
/// law; below, at 2e8, both depart (at 11.0 s). 7e9 flies on this build but sits next to the
/// chaotic band above (8e9 departs), so it is measured, not asserted; nothing above is asserted.
#[test]
fn the_gamma_window_holds_3e8_to_5e9_with_either_law() {
    for gamma in [3e8, 1e9, 5e9] {
        let spec = ghv(gamma);
        let design = synth::synthesize(&spec).unwrap();
        for robust in [true, false] {
            for name in ["climb_adaptive", "turn_adaptive"] {
                let f = fly(&spec, &design, name, robust);
                eprintln!("Gamma {gamma:.1e} robust {robust} {name}: {}", f.verdict());
                assert!(
                    f.outcome.completed,
                    "Gamma {gamma:e} robust {robust} {name}: {}",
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
                eprintln!("Gamma {g:.2e} robust {robust} {name}: {}", f.verdict());
            }
        }
    }
}
