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
use hac::codegen::law::{Law, Op};
use hac::dsl::spec::{Model, Spec};
use hac::runtime::controller::{Controller, Output, StepError};
use hac::runtime::sim::{LoopLaw, StepInput};
use hac::sim::{fly, fly_with};
use hac::single::{deviation, judge, laws, LIMIT};
use hac::synth::Design;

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

/// Every subsystem's law as the `f64` targets render it (the runtime's operations).
fn laws_f64(spec: &Spec, design: &Design) -> Vec<Law> {
    spec.subsystems
        .iter()
        .zip(&design.subsystems)
        .map(|(s, d)| hac::codegen::law::read(s, d).unwrap())
        .collect()
}

/// Every shipped scenario (without a co-simulated vehicle) in `f32`: the same verdict as in
/// `f64` and `u` within 1e-3 of its range everywhere (measured, this build: the GHV's
/// climb_nominal 7.9e-4, every other within 1.8e-4; the four adaptive GHV flights, which missed
/// by up to 0.43 before the wide error integral and Theta's carry, within 7.0e-5). The
/// stand-in mechanism itself is checked first: the `f64` law standing in for the runtime flies
/// every scenario bit for bit.
#[test]
fn f32_controllers_fly_every_shipped_scenario() {
    let mut table = Vec::new();
    for name in SHIPPED {
        let (spec, design) = load(name);
        let laws32 = laws(&spec, &design).unwrap();
        let laws64 = laws_f64(&spec, &design);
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
            table.push((c.within(), line));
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
/// are within 1e-3 (measured 7.9e-4 and 4.3e-5).
#[test]
fn the_state_increment_needs_f64_sums() {
    for (name, scenario) in [("ghv.spec", "climb_nominal"), ("b747-jsbsim.spec", "outer")] {
        let (spec, design) = load(name);
        let shipped = laws(&spec, &design).unwrap();
        let mut narrow = shipped.clone();
        for law in &mut narrow {
            for op in &mut law.step {
                if let Op::MatVec2 {
                    dst: "z_delta",
                    wide,
                    ..
                } = op
                {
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

/// The `f64` law with its Theta rounded to `f32` after every step: what storing Theta in
/// `float` without its carry costs, the rest of the law exact.
struct RoundedTheta<'a>(StandIn<'a, f64>);

impl LoopLaw for RoundedTheta<'_> {
    fn start(&mut self, i: usize, c: &Controller) {
        self.0.start(i, c)
    }
    fn step(&mut self, i: usize, c: &mut Controller, x: &StepInput) -> Result<Output, StepError> {
        let out = self.0.step(i, c, x);
        for v in self.0.law_mut(i).theta.iter_mut() {
            *v = f64::from(*v as f32);
        }
        out
    }
    fn reference(&self, i: usize, c: &Controller, out: &mut Vec<f64>) {
        self.0.reference(i, c, out)
    }
}

/// Why the adaptation's error integral is one map kept and summed in `f64`, and Theta carries
/// its rounding error (`Law::delta_form`): the GHV's adaptive turn (Gamma 1e9-1e10) with the
/// shipped realisation is within 1e-3 (measured 3.6e-5); with the error integral in `float`
/// (its map rounded, `f32` sums) the rudder strays by 2.4e-3 of its range, and with Theta
/// rounded to `float` after every step (everything else exact) by 1.0e-3, 28 times the shipped
/// law's deviation (the assertion asks 10 times; the measured 1.04e-3 is too close to the limit
/// itself to assert that it exceeds it).
#[test]
fn the_adaptation_needs_its_error_integral_wide_and_theta_carried() {
    let (spec, design) = load("ghv.spec");
    let shipped = laws(&spec, &design).unwrap();
    let mut narrow = shipped.clone();
    for law in &mut narrow {
        for op in &mut law.step {
            if let Op::Adaptation(inner) = op {
                for o in inner {
                    if let Op::MatVec2 { wide, .. } = o {
                        *wide = false;
                    }
                }
            }
        }
    }
    let laws64 = laws_f64(&spec, &design);
    let sc = spec.scenario("turn_adaptive").unwrap();
    let a = fly(&spec, &design, sc, 1).unwrap();
    let dev = |laws| {
        let mut s = StandIn::<f32>::new(laws, &spec, sc).unwrap();
        deviation(&a, &fly_with(&spec, &design, sc, 1, &mut s).unwrap()).0
    };
    let (with, without) = (dev(&shipped), dev(&narrow));
    let mut rounded = RoundedTheta(StandIn::<f64>::new(&laws64, &spec, sc).unwrap());
    let theta = deviation(&a, &fly_with(&spec, &design, sc, 1, &mut rounded).unwrap()).0;
    assert!(
        with <= LIMIT && without > 2.0 * LIMIT && theta > 10.0 * with,
        "turn_adaptive: shipped {with:.2e}, error integral in f32 {without:.2e}, Theta rounded \
         every step {theta:.2e}"
    );
}

/// What is left is of the order of the measurements' own rounding: on the GHV's roll-limited
/// turn (the worst before, 0.43) the `f32` law strays by 7.1e-6, the `f64` law fed
/// `f32`-rounded inputs by 2.8e-6.
#[test]
fn the_f32_law_strays_about_as_much_as_rounding_its_inputs() {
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
        rounded > 0.0 && single <= 10.0 * rounded,
        "rounded inputs {rounded:.2e}, f32 law {single:.2e}"
    );
}
