//! The generated GHV simulation (`hac_macros::simulation!`) against the generic engine
//! (`hac_runtime::sim::Scenario::run` on `hac_ghv::GhvPlant`, set up by
//! `hac_codegen::bridge::scenario` and `vehicle_data` exactly as `hac sim` sets it up), over whole
//! scenarios of `specs/ghv.spec` as it reads at build time (the expansion `include_bytes!`s the
//! spec, so a re-tuned spec rebuilds this test; no number of the spec is written here).
//!
//! Compared at every controller sample: time, the 21 plant states, the 4 inputs and, per loop,
//! the commands, u, r, z_p,cmd, z_g,cmd, gamma, e_y, the regulated outputs and the reference
//! model's state: everything the engine hands its logger, a superset of what `hac sim` writes to
//! its CSV trace. The outcome (completed, divergence time, reason, samples) must be equal.
//!
//! Tolerance: the generated code repeats the runtime's operations in the runtime's order on the
//! runtime's constants, so the expected difference is zero (up to the sign of a zero, which
//! `==` ignores). The assertion allows 1e-12 of each signal entry's peak over the run (the brief
//! allows 1e-9); the measured maximum is printed (`--nocapture`).

use hac_codegen::bridge::scenario;
use hac_dsl::spec::Expect;
use hac_ghv::spec as vehicle;
use hac_runtime::sim::{Outcome, Plant, PlantEvent};
use hac_synth as synth;

#[allow(clippy::all)]
mod ghv_sim {
    hac_macros::simulation!("../../specs/ghv.spec");
}

const TOL: f64 = 1e-12;

fn spec() -> hac_dsl::spec::Spec {
    let path = format!("{}/../../specs/ghv.spec", env!("CARGO_MANIFEST_DIR"));
    hac_dsl::load(&path).expect("specs/ghv.spec loads")
}

/// Names and lengths of the signals of one sample, then the flat values of every sample.
#[derive(Default)]
struct Recorded {
    layout: Vec<(String, usize)>,
    data: Vec<f64>,
    rows: usize,
}

impl Recorded {
    fn push(&mut self, name: &str, v: &[f64]) {
        if self.rows == 0 {
            self.layout.push((name.to_string(), v.len()));
        }
        self.data.extend_from_slice(v);
    }
    fn width(&self) -> usize {
        self.layout.iter().map(|(_, n)| n).sum()
    }
}

/// The generic engine's run, recorded in the generated `visit` order.
fn generic(name: &str) -> (Recorded, Outcome, Expect) {
    let spec = spec();
    let design = synth::synthesize(&spec).expect("the GHV spec synthesises");
    let sc = spec
        .scenarios
        .iter()
        .find(|s| s.name == name)
        .expect("scenario in spec");
    let (mut sim, _) = scenario::scenario(&spec, &design.subsystems, sc).unwrap();
    let mut plant = vehicle::ghv_plant(&spec).unwrap();
    let loop_names: Vec<String> = sim.loops.iter().map(|l| l.name.clone()).collect();
    let mut rec = Recorded::default();
    let outcome = sim
        .run(&mut plant, &mut |s| {
            rec.push("t", &[s.t]);
            rec.push("x", s.x);
            rec.push("u", s.u);
            for (li, ln) in loop_names.iter().enumerate() {
                let o = &s.outputs[li];
                rec.push(&format!("{ln}.command"), &s.commands[li]);
                rec.push(&format!("{ln}.u"), o.u.as_slice());
                rec.push(&format!("{ln}.u_cmd"), o.u_cmd.as_slice());
                rec.push(&format!("{ln}.r"), o.r.as_slice());
                rec.push(&format!("{ln}.z_p_cmd"), o.z_p_cmd.as_slice());
                rec.push(&format!("{ln}.z_g_cmd"), o.z_g_cmd.as_slice());
                rec.push(&format!("{ln}.gamma"), &[o.gamma]);
                rec.push(&format!("{ln}.e_y"), o.e_y.as_slice());
                rec.push(&format!("{ln}.regulated"), &s.regulated[li]);
                rec.push(&format!("{ln}.reference"), &s.references[li]);
            }
            rec.rows += 1;
        })
        .unwrap();
    (rec, outcome, sc.expect)
}

/// A sample's `visit`, as the logger receives it.
type Visit<'a> = &'a dyn Fn(&mut dyn FnMut(&str, &[f64]));

/// The generated run; `visit` feeds `rec`.
fn generated(name: &str) -> (Recorded, ghv_sim::scenarios::Outcome) {
    use ghv_sim::scenarios as s;
    let mut rec = Recorded::default();
    let mut log = |visit: Visit| {
        visit(&mut |n, v| rec.push(n, v));
        rec.rows += 1;
    };
    let outcome = match name {
        "pitch_doublet" => s::pitch_doublet::run(&mut |x| log(&|f| x.visit(f))),
        "lateral_doublet" => s::lateral_doublet::run(&mut |x| log(&|f| x.visit(f))),
        "climb_nominal" => s::climb_nominal::run(&mut |x| log(&|f| x.visit(f))),
        "turn_nominal" => s::turn_nominal::run(&mut |x| log(&|f| x.visit(f))),
        "climb_uncertain_baseline" => {
            s::climb_uncertain_baseline::run(&mut |x| log(&|f| x.visit(f)))
        }
        "climb_adaptive" => s::climb_adaptive::run(&mut |x| log(&|f| x.visit(f))),
        "turn_adaptive" => s::turn_adaptive::run(&mut |x| log(&|f| x.visit(f))),
        "turn_roll_limited" => s::turn_roll_limited::run(&mut |x| log(&|f| x.visit(f))),
        other => panic!("no runner for {other} in this test"),
    };
    (rec, outcome)
}

/// Flies both and compares; returns the largest relative difference found.
fn compare(name: &str) -> f64 {
    let (g, go, expect) = generic(name);
    let (s, so) = generated(name);
    assert_eq!(
        (so.completed, so.diverged_at, &so.reason, so.samples),
        (go.completed, go.diverged_at, &go.reason, go.samples),
        "{name}: outcome"
    );
    if let Expect::Diverges { .. } = expect {
        assert!(
            go.diverged_at.is_some(),
            "{name}: the spec expects divergence"
        );
    }
    assert_eq!(s.layout, g.layout, "{name}: signal layout");
    assert_eq!(s.rows, g.rows, "{name}: samples logged");
    assert_eq!(g.rows, go.samples, "{name}: one log per sample");
    let w = g.width();
    let mut peak = vec![0.0f64; w];
    for row in g.data.chunks_exact(w) {
        for (p, v) in peak.iter_mut().zip(row) {
            *p = p.max(v.abs());
        }
    }
    let mut labels = Vec::new();
    for (n, len) in &g.layout {
        for k in 0..*len {
            labels.push(format!("{n}[{k}]"));
        }
    }
    let (mut worst, mut worst_at, mut identical) = (0.0f64, String::new(), true);
    for (r, (a, b)) in s
        .data
        .chunks_exact(w)
        .zip(g.data.chunks_exact(w))
        .enumerate()
    {
        for j in 0..w {
            if a[j] != b[j] {
                identical = false;
            }
            let rel = (a[j] - b[j]).abs() / peak[j].max(f64::MIN_POSITIVE);
            if a[j] != b[j] && rel > worst {
                worst = rel;
                worst_at = format!("{} at sample {r}", labels[j]);
            }
        }
    }
    println!(
        "{name}: {} samples x {w} signals, {}; max relative difference {worst:.3e} {worst_at}; \
         outcome {:?}",
        g.rows,
        if identical {
            "bit-identical"
        } else {
            "not bit-identical"
        },
        go
    );
    assert!(
        worst <= TOL,
        "{name}: {worst_at}: relative difference {worst:e} > {TOL:e}"
    );
    worst
}

#[test]
fn pitch_doublet_matches_the_generic_engine() {
    compare("pitch_doublet");
}

#[test]
fn lateral_doublet_matches_the_generic_engine() {
    compare("lateral_doublet");
}

#[test]
fn climb_nominal_matches_the_generic_engine() {
    compare("climb_nominal");
}

#[test]
fn turn_nominal_matches_the_generic_engine() {
    compare("turn_nominal");
}

#[test]
fn diverging_climb_diverges_at_the_same_sample() {
    compare("climb_uncertain_baseline");
}

/// Adaptation on (Theta integrated) and a physical uncertainty event: the adaptive law and the
/// event handling of the generated runner.
#[test]
fn adaptive_runs_match_the_generic_engine() {
    compare("climb_adaptive");
    compare("turn_adaptive");
}

/// A limiter selected (with adaptation and the uncertainty): gamma and the limiter's command
/// paths.
#[test]
fn roll_limited_turn_matches_the_generic_engine() {
    compare("turn_roll_limited");
}

/// The generated plant derivative against `GhvPlant::derivative`, bit for bit, at states from
/// trim to far outside the flight envelope (above the atmosphere model, through the actuator
/// limits, non-finite), nominal and with every uncertainty case: the piece the runs above
/// exercise only along their trajectories.
#[test]
fn plant_derivative_is_the_runtimes() {
    use ghv_sim::plant as pl;
    let spec = spec();
    let mut plant = vehicle::ghv_plant(&spec).unwrap();
    let x0 = plant.initial_state();
    assert_eq!(x0.as_slice(), pl::INITIAL.as_slice());
    // A small deterministic generator (xorshift): no dependency, reproducible.
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let cases = [
        pl::Uncertainty::NOMINAL,
        pl::Uncertainty {
            surface_effectiveness: 0.2,
            cg_shift_aft: 0.7,
            roll_moment_scale: 0.1,
            cl_beta_scale: 0.3,
        },
    ];
    let mut checked = 0;
    for unc in cases {
        plant
            .apply(&PlantEvent::Physical(vec![
                ("surface_effectiveness".into(), unc.surface_effectiveness),
                ("cg_shift_aft".into(), unc.cg_shift_aft),
                ("roll_moment_scale".into(), unc.roll_moment_scale),
                ("cl_beta_scale".into(), unc.cl_beta_scale),
            ]))
            .unwrap();
        for scale in [1e-4, 1e-2, 0.3, 3.0] {
            for _ in 0..200 {
                let mut x = pl::INITIAL;
                for v in x.iter_mut() {
                    *v += scale * rnd() * v.abs().max(1.0);
                }
                let u: [f64; pl::NU] = std::array::from_fn(|_| scale * rnd());
                let mut want = vec![0.0; pl::NX];
                plant.derivative(&x, &u, &mut want);
                let got = pl::derivative(&x, &u, &unc);
                for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                    assert!(
                        a == b || (a.is_nan() && b.is_nan()),
                        "state {i} ({}) at scale {scale}: {a:e} vs {b:e}",
                        pl::STATE_NAMES[i]
                    );
                }
                checked += 1;
            }
        }
        // Altitudes across the atmosphere model, its upper part and beyond; a NaN state.
        for h in [0.0, 3.6e4, 2.9e5, 3.3e5, 1e7, -5.0, f64::NAN] {
            let mut x = pl::INITIAL;
            x[4] = h;
            let mut want = vec![0.0; pl::NX];
            plant.derivative(&x, &[0.0; pl::NU], &mut want);
            let got = pl::derivative(&x, &[0.0; pl::NU], &unc);
            for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                assert!(
                    a == b || (a.is_nan() && b.is_nan()),
                    "h = {h}: state {i}: {a:e} vs {b:e}"
                );
            }
            checked += 1;
        }
    }
    println!("plant derivative: {checked} states, bit-identical");
}
