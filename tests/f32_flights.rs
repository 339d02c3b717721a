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
use hac::codegen::law::Op;
use hac::dsl::spec::Model;
use hac::runtime::controller::{Controller, Output, StepError};
use hac::runtime::sim::{LoopLaw, StepInput};
use hac::sim::{fly, fly_with};
use hac::single::{deviation, judge, laws, LIMIT};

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
/// smallest-range input): four adaptive GHV flights, climb_adaptive 4.9e-3, turn_adaptive
/// 6.3e-2, turn_beta_limited 6.1e-2 and turn_roll_limited 0.43; [`MISS_BOUND`] holds them.
/// Every other shipped scenario is within 8.7e-4 (the GHV's climb_nominal; all but it within
/// 1.6e-4).
const MISSES: [(&str, &str); 4] = [
    ("ghv.spec", "climb_adaptive"),
    ("ghv.spec", "turn_adaptive"),
    ("ghv.spec", "turn_beta_limited"),
    ("ghv.spec", "turn_roll_limited"),
];
const MISS_BOUND: f64 = 0.5;

/// Every shipped scenario (without a co-simulated vehicle) in `f32`: the same verdict as in
/// `f64` everywhere; `u` within 1e-3 of its range everywhere but the four scenarios in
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
            let c = judge(&a, &b);
            let line = format!(
                "{name} {}: u within {:.2e} ({}); f64 {} / f32 {}",
                sc.name, c.worst, c.column, c.f64_verdict, c.f32_verdict
            );
            let ok = if MISSES.contains(&(name, sc.name.as_str())) {
                c.worst > LIMIT && c.worst <= MISS_BOUND
            } else {
                c.worst <= LIMIT
            };
            table.push((c.same_verdict && ok, line));
        }
    }
    let text: Vec<String> = table
        .iter()
        .map(|(ok, l)| format!("{} {l}", if *ok { "  " } else { "X " }))
        .collect();
    eprintln!("{}", text.join("\n"));
    assert!(table.iter().all(|(ok, _)| *ok), "{}", text.join("\n"));
}

/// Why the state increment is accumulated in `f64` (`Law::delta_form`, `wide`): with `f32`
/// sums the GHV's 60 s climb (adaptation off) strays by 1.4e-2 of the elevator's range and the
/// JSBSim 747's altitude step on its linear model by 2.5e-3; with the shipped realisation both
/// are within 1e-3 (measured 8.7e-4 and 8.1e-5).
#[test]
fn the_state_increment_needs_f64_sums() {
    for (name, scenario) in [("ghv.spec", "climb_nominal"), ("b747-jsbsim.spec", "outer")] {
        let (spec, design) = load(name);
        let shipped = laws(&spec, &design).unwrap();
        let mut narrow = shipped.clone();
        for law in &mut narrow {
            for op in &mut law.step {
                if let Op::MatVec2 { wide, .. } = op {
                    *wide = false;
                }
            }
        }
        let sc = spec.scenario(scenario).unwrap();
        let a = fly(&spec, &design, sc, 1).unwrap();
        let dev = |laws| {
            let mut s = StandIn::<f32>::new(laws, &spec, sc).unwrap();
            deviation(&a, &fly_with(&spec, &design, sc, 1, &mut s).unwrap()).0
        };
        let (with, without) = (dev(&shipped), dev(&narrow));
        assert!(
            with <= LIMIT && without > 2.0 * LIMIT,
            "{name} {scenario}: {with:.2e} with f64 sums, {without:.2e} without"
        );
    }
}

/// The runtime controller fed its inputs rounded to `f32`, computing in `f64`.
struct RoundedInputs;

impl LoopLaw for RoundedInputs {
    fn step(&mut self, _: usize, c: &mut Controller, i: &StepInput) -> Result<Output, StepError> {
        let r = |v: &[f64]| v.iter().map(|x| f64::from(*x as f32)).collect::<Vec<_>>();
        c.step(&r(i.y_p), &r(i.z_p), &r(i.y_g), &r(i.command))
    }
}

/// Where the adaptive GHV misses come from: not from the measurements' rounding to `f32` (the
/// `f64` law fed `f32`-rounded inputs strays by 2.8e-6 on turn_roll_limited, against 0.43 for
/// the `f32` law), so from the law's own arithmetic in `f32`; accumulating any one product in
/// `f64` does not change it (measured), so it is not identified yet (docs/c-target.md).
#[test]
fn the_adaptive_misses_are_the_laws_arithmetic_not_the_inputs_rounding() {
    let (spec, design) = load("ghv.spec");
    let laws32 = laws(&spec, &design).unwrap();
    let sc = spec.scenario("turn_roll_limited").unwrap();
    let a = fly(&spec, &design, sc, 1).unwrap();
    let r = fly_with(&spec, &design, sc, 1, &mut RoundedInputs).unwrap();
    let mut s32 = StandIn::<f32>::new(&laws32, &spec, sc).unwrap();
    let b = fly_with(&spec, &design, sc, 1, &mut s32).unwrap();
    let (rounded, _) = deviation(&a, &r);
    let (single, _) = deviation(&a, &b);
    assert!(
        rounded <= LIMIT && single > 100.0 * rounded,
        "rounded inputs {rounded:.2e}, f32 law {single:.2e}"
    );
}
