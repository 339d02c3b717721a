//! The robust law on the GHV (issue 16): the Gamma window of the adaptive runs with and without
//! it.

mod common;

use common::root;
use hac::dsl::spec::{Actuator, ProjectionChoice, Saturation, Spec};
use hac::codegen::synth;

/// The shipped GHV spec with Gamma of the longitudinal and lateral loops set to `gamma`, and the
/// robust law on or off.
fn ghv(gamma: f64, robust: bool) -> Spec {
    let mut spec = hac::dsl::load(root().join("specs/ghv.spec")).unwrap();
    let deg = 1f64.to_radians();
    for sub in &mut spec.subsystems {
        if sub.name == "velocity" {
            continue;
        }
        let n = sub.design.inner.gamma.nrows();
        sub.design.inner.gamma = nalgebra::DMatrix::identity(n, n) * gamma;
        sub.actuators = sub
            .inputs
            .iter()
            .map(|i| Actuator {
                min: -30.0 * deg,
                max: 30.0 * deg,
                rate: 100.0 * deg,
                ..Actuator::unlimited(&i.name, sub.span)
            })
            .collect();
        if robust {
            sub.design.lambda_range = Some((0.2, 1.0));
            sub.design.inner.projection = ProjectionChoice::Auto;
            sub.design.inner.saturation = match std::env::var("HAC_SATURATION").as_deref() {
                Ok("freeze") => Saturation::Freeze,
                Ok("none") => Saturation::Ignore,
                _ => Saturation::Hedge,
            };
        }
    }
    spec
}

#[test]
#[ignore = "measurement: about a minute per Gamma; run with --ignored --nocapture"]
fn gamma_window() {
    let gammas: Vec<f64> = std::env::var("HAC_GAMMAS")
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| (3..=10).map(|k| 10f64.powi(k)).collect());
    let scenarios: Vec<String> = std::env::var("HAC_SCENARIOS")
        .map(|s| s.split(',').map(String::from).collect())
        .unwrap_or_else(|_| vec!["climb_adaptive".into(), "turn_adaptive".into()]);
    let laws: Vec<bool> = match std::env::var("HAC_LAWS").as_deref() {
        Ok("robust") => vec![true],
        Ok("thesis") => vec![false],
        _ => vec![false, true],
    };
    for &robust in &laws {
        for &g in &gammas {
            let spec = ghv(g, robust);
            let design = match synth::synthesize(&spec) {
                Ok(d) => d,
                Err(e) => {
                    eprintln!("Gamma {g:e} robust {robust}: synthesis {e:?}");
                    continue;
                }
            };
            for name in &scenarios {
                let sc = spec.scenario(name).unwrap();
                let f = hac::sim::fly(&spec, &design, sc, 100).unwrap();
                eprintln!(
                    "Gamma {g:.0e} robust {robust} {name}: {}",
                    f.verdict()
                );
            }
        }
    }
}
