//! The robust law on the GHV (issue 16): the Gamma window of the adaptive runs with it (as
//! shipped: `projection = auto`, `saturation = freeze`, `anti_windup = auto`, Table 4.4's limits
//! as the output limiter) and without it (`robust = off`: the thesis's law on the same limited
//! actuators).
//!
//! Measured with `gamma_window` (Gamma of the longitudinal and lateral loops together, the
//! Sec. 4.6 uncertainty at 5 s), on climb_adaptive and turn_adaptive:
//!
//! | Gamma        | 2e8    | 3e8 ... 7e9 | 1e10 ... 2e10 | 2.5e10 ... 1e11                     |
//! | thesis's law | depart | fly         | the turn departs (35 s at 1e10) | the turn departs  |
//! | robust law   | depart | fly         | fly           | the turn departs or flies by chance |
//!
//! ("depart": both depart at 11.0 s, at the same time with either law: the adaptation is too slow
//! for the +8.3 1/s short period, which no saturation handling changes.) The robust law flies
//! every point of 1e10, 1.01e10, 1.2e10, 1.5e10, 1.52e10, 2e10; above, 2.5e10, 2.55e10, 3.03e10,
//! 3.5e10, 4e10, 5e10 and 1e11 depart in the turn and 3e10 flies: chaotic, no claim. Before the
//! anti-windup (projection and freezing only) the robust law's window was the thesis's law's,
//! 3e8-7e9 (1.4 decades; its turn departed at 1e10 and 2e10 on this build and flew at 3e10 by
//! chance), since below 1e10 projection and freezing never act. With the integrators driven back
//! while the surfaces are limited it is 3e8-2e10, 1.8 decades: wider, still short of the two
//! decades issue 16 asks for. The edge does not hang on the tracking time constant: with `T` a
//! quarter or four times the automatic one (0.24 s lateral, 4.1 s longitudinal) 1e10 and 2e10
//! fly and 2.5e10, 3.03e10 and 4e10 depart alike. (Surfaces ten times as fast as Table 4.4's did
//! not change the window before the anti-windup.)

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

/// The window's edges, asserted with margin on both sides of each: at 3e8 and 7e9 both adaptive
/// runs complete with either law; at 1e10, 1.5e10 and 2e10 they complete with the robust law
/// (the anti-windup's doing: without it the robust turn departed at 1e10 and 2e10) while the
/// thesis's law departs in the turn at 1e10; at 2e8 both depart (at 11.0 s). Above 2e10 the
/// robust law's turn flies or departs by chance (see the top), and is not asserted.
#[test]
fn the_gamma_window_is_3e8_to_2e10_with_the_robust_law_and_3e8_to_7e9_without() {
    for gamma in [3e8, 7e9, 1e10, 1.5e10, 2e10] {
        let spec = ghv(gamma);
        let design = synth::synthesize(&spec).unwrap();
        let laws: &[bool] = if gamma < 1e10 {
            &[true, false]
        } else {
            &[true]
        };
        for &robust in laws {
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
