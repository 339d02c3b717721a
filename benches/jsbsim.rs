//! Where the time of a JSBSim flight goes (issue 17): hac's own share per controller sample
//! (engine, controller, trace), the crossing into JSBSim (the pipe, the Python child's frame
//! handling) and JSBSim's own step, for the B747 of `specs/b747-jsbsim.spec` at 1 kHz.
//!
//! Criterion measures two flights of the same 5 s pitch-rate scenario: on JSBSim (everything,
//! including the child's start) and on the spec's linear model (hac's share, with a 2-state RK4
//! plant instead of JSBSim), and the start alone (a fresh child per flight: spawn, import, load,
//! trim), so that (JSBSim flight - start) / samples is the cost of one lockstep sample.
//! JSBSim's own `FGFDMExec::Run` per step is timed inside the Python child (the same trim, 5,000
//! steps, `time.perf_counter`) and printed. Run with `cargo bench --bench jsbsim` after
//! `./hac.sh setup`.

use std::io::Write;
use std::process::{Command, Stdio};

use criterion::{black_box, criterion_group, criterion_main, Criterion};

const SECONDS: f64 = 5.0;

/// JSBSim's own step time (s), measured in the child with no frames.
fn jsbsim_alone(steps: usize) -> Option<f64> {
    let python = hac::jsbsim::python().ok()?;
    let script = format!(
        "{}\nimport time\nt0 = time.perf_counter()\nfor _ in range({steps}):\n    fdm.run()\n\
         say({{\"per_step\": (time.perf_counter() - t0) / {steps}}})\n",
        include_str!("../src/jsbsim/session.py")
    );
    let mut child = Command::new(python)
        .arg("-c")
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    let req = r#"{"aircraft": "B747", "altitude_ft": 20000, "vc_kts": 300, "dt": 0.001}"#;
    child.stdin.take()?.write_all(req.as_bytes()).ok()?;
    let out = child.wait_with_output().ok()?;
    let line = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(line.lines().last()?).ok()?;
    v["per_step"].as_f64()
}

fn shares(c: &mut Criterion) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/specs");
    let s = hac::dsl::load(format!("{root}/b747-jsbsim.spec")).expect("shipped spec");
    let d = hac::synth::synthesize(&s).expect("certified");
    let samples = (SECONDS * s.subsystems[0].design.rate_hz) as usize;
    let mut g = c.benchmark_group(format!(
        "jsbsim/b747 pitch-rate square wave, {SECONDS} s simulated at 1 kHz ({samples} samples)"
    ));
    g.sample_size(10);
    for (label, name) in [
        ("in JSBSim (hac + crossing + JSBSim)", "jsbsim_inner"),
        ("on the linear model (hac's share)", "inner"),
    ] {
        let mut sc = s.scenario(name).expect("scenario").clone();
        sc.duration = SECONDS;
        g.bench_function(label, |b| {
            b.iter(|| hac::sim::fly(black_box(&s), &d, &sc, 1).expect("flies"))
        });
    }
    let dt = hac::vehicle::sample(&s);
    g.bench_function("start only (spawn, import jsbsim, load, trim)", |b| {
        b.iter(|| {
            let config = hac::jsbsim::vehicle::Config::of(&s).expect("block");
            hac::jsbsim::vehicle::JsbsimPlant::new(&s, config, dt, false).expect("starts")
        })
    });
    g.finish();
    match jsbsim_alone(samples) {
        Some(t) => println!(
            "JSBSim's own step (FGFDMExec::Run, B747, dt 1 ms, timed in the child): {:.2} us; \
             per-sample costs above divided by {samples} give hac's share and the crossing",
            t * 1e6
        ),
        None => println!("JSBSim's own step: not measured (no JSBSim: ./hac.sh setup)"),
    }
}

criterion_group!(benches, shares);
criterion_main!(benches);
