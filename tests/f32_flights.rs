//! The single-precision controllers on every shipped scenario (issue 18 item 3): each scenario
//! flown through the very engine `hac sim` uses (same plant, events, switches, bounds) with the
//! `f64` runtime controllers, and again with the `f32` law standing in for them
//! (`hac_codegen::law::stand_in`, which computes the generated `f32` controllers' numbers bit for
//! bit: `codegen/macros/tests/equivalence.rs`). Measured per scenario: the largest deviation of
//! the `f32` flight's `u` from the `f64` flight's, relative to the `f64` flight's range of that
//! input (`hac::single::deviation`), and the verdicts. The JSBSim specs' nonlinear scenarios
//! are flown in JSBSim, not here (`hac gen` does not fly them either); their linear ones are.

mod common;

use common::load;
use hac::codegen::law::stand_in::StandIn;
use hac::dsl::spec::Model;
use hac::runtime::controller::{Controller, Output, StepError};
use hac::runtime::sim::{LoopLaw, StepInput};
use hac::sim::{fly, fly_with};
use hac::single::{deviation, laws, LIMIT};

const SHIPPED: [&str; 8] = [
    "pendulum.spec",
    "pendulum-as-printed.spec",
    "b747.spec",
    "b747-actuators.spec",
    "ghv.spec",
    "b747-jsbsim.spec",
    "b747-jsbsim-lateral.spec",
    "c172p-jsbsim.spec",
];

/// The scenarios whose `f32` flight misses [`LIMIT`] (measured, this build, each on its
/// smallest-range input): the GHV's climb_nominal 1.4e-2, climb_adaptive 7.5e-3, turn_nominal
/// 1.05e-3, turn_adaptive 6.3e-2, turn_beta_limited 6.1e-2, turn_roll_limited 0.43, and the
/// JSBSim 747's altitude step on its linear model 2.5e-3; [`MISS_BOUND`] holds them. Every other
/// shipped scenario is within 1.8e-4.
const MISSES: [(&str, &str); 7] = [
    ("ghv.spec", "climb_nominal"),
    ("ghv.spec", "climb_adaptive"),
    ("ghv.spec", "turn_nominal"),
    ("ghv.spec", "turn_adaptive"),
    ("ghv.spec", "turn_beta_limited"),
    ("ghv.spec", "turn_roll_limited"),
    ("b747-jsbsim.spec", "outer"),
];
const MISS_BOUND: f64 = 0.5;

/// Every shipped scenario (without a co-simulated vehicle) in `f32`: the same verdict as in
/// `f64` everywhere; `u` within 1e-3 of its range everywhere but the seven scenarios in
/// [`MISSES`], which stay within [`MISS_BOUND`] and are asserted to miss 1e-3, so that the
/// README's statement fails here the day it stops being true. The stand-in mechanism itself is
/// checked first: the `f64` law standing in for the runtime flies every scenario bit for bit.
#[test]
fn f32_controllers_fly_every_shipped_scenario() {
    let mut table = Vec::new();
    for name in SHIPPED {
        let (spec, design) = load(name);
        let laws32 = laws(&spec, &design).unwrap();
        let laws64: Vec<_> = spec
            .subsystems
            .iter()
            .zip(&design.subsystems)
            .map(|(s, d)| hac::codegen::law::read(s, d).unwrap())
            .collect();
        for sc in &spec.scenarios {
            if sc.model == Model::Nonlinear && name.contains("jsbsim") {
                continue;
            }
            let a = fly(&spec, &design, sc, 1).unwrap();
            let mut s64 = StandIn::<f64>::new(&laws64, &spec, sc).unwrap();
            let c = fly_with(&spec, &design, sc, 1, &mut s64).unwrap();
            assert!(
                a.trace.data == c.trace.data && a.outcome.completed == c.outcome.completed,
                "{name} {}: the f64 law standing in differs from the runtime",
                sc.name
            );
            let mut s32 = StandIn::<f32>::new(&laws32, &spec, sc).unwrap();
            let b = fly_with(&spec, &design, sc, 1, &mut s32).unwrap();
            let (worst, column) = deviation(&a, &b);
            let line = format!(
                "{name} {}: u within {worst:.2e} ({column}); f64 {} / f32 {}",
                sc.name,
                a.verdict(),
                b.verdict()
            );
            let same =
                a.outcome.completed == b.outcome.completed && a.as_expected() == b.as_expected();
            let ok = if MISSES.contains(&(name, sc.name.as_str())) {
                worst > LIMIT && worst <= MISS_BOUND
            } else {
                worst <= LIMIT
            };
            table.push((same && ok, line));
        }
    }
    let text: Vec<String> = table
        .iter()
        .map(|(ok, l)| format!("{} {l}", if *ok { "  " } else { "X " }))
        .collect();
    eprintln!("{}", text.join("\n"));
    assert!(table.iter().all(|(ok, _)| *ok), "{}", text.join("\n"));
}

/// The runtime controller fed its inputs rounded to `f32`, computing in `f64`.
struct RoundedInputs;

impl LoopLaw for RoundedInputs {
    fn step(&mut self, _: usize, c: &mut Controller, i: &StepInput) -> Result<Output, StepError> {
        let r = |v: &[f64]| v.iter().map(|x| f64::from(*x as f32)).collect::<Vec<_>>();
        c.step(&r(i.y_p), &r(i.z_p), &r(i.y_g), &r(i.command))
    }
}

/// Where the GHV's misses come from: not from the measurements' rounding to `f32` alone (the
/// `f64` law fed `f32`-rounded inputs stays within 1e-3: measured 7.9e-4 on climb_nominal,
/// 2.8e-6 on turn_roll_limited, against 1.4e-2 and 0.43 for the `f32` law), so from the law's
/// own rounding in `f32`, which the closed loop amplifies over the flight (on climb_nominal,
/// adaptation off, the elevator's deviation is 3e-5 of its range at 10 s and 1.4e-2 at 50 s;
/// that range is 0.28 deg, so 0.004 deg). Not identified further (docs/c-target.md).
#[test]
fn the_ghv_misses_are_the_laws_arithmetic_not_the_inputs_rounding() {
    let (spec, design) = load("ghv.spec");
    let laws32 = laws(&spec, &design).unwrap();
    for name in ["climb_nominal", "turn_roll_limited"] {
        let sc = spec.scenario(name).unwrap();
        let a = fly(&spec, &design, sc, 1).unwrap();
        let r = fly_with(&spec, &design, sc, 1, &mut RoundedInputs).unwrap();
        let mut s32 = StandIn::<f32>::new(&laws32, &spec, sc).unwrap();
        let b = fly_with(&spec, &design, sc, 1, &mut s32).unwrap();
        let (rounded, _) = deviation(&a, &r);
        let (single, _) = deviation(&a, &b);
        assert!(
            rounded <= LIMIT && single > 10.0 * rounded,
            "{name}: rounded inputs {rounded:.2e}, f32 law {single:.2e}"
        );
    }
}
