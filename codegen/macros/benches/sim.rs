//! GHV simulation throughput, generated against generic: simulated seconds per wall-clock second
//! on `climb_nominal` of `specs/ghv.spec` (60 s simulated at 1 kHz, RK4 on the 21-state nonlinear
//! plant, three adaptive controllers). Criterion's throughput is set to the simulated duration,
//! so its `thrpt` figure (elem/s) reads directly as simulated s per wall s.
//!
//! Both runs log every sample to a sink that only `black_box`es it, so neither can skip work;
//! the generic run is set up once (as `hac sim` does) and each iteration flies a fresh clone of
//! the plant.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use hac_codegen::bridge::scenario;
use hac_ghv::spec as vehicle;
use hac_synth as synth;

#[allow(clippy::all)]
mod ghv_sim {
    hac_macros::simulation!("../../specs/ghv.spec");
}

fn throughput(c: &mut Criterion) {
    let path = format!("{}/../../specs/ghv.spec", env!("CARGO_MANIFEST_DIR"));
    let spec = hac_dsl::load(path).unwrap();
    let design = synth::synthesize(&spec).unwrap();
    let sc = spec
        .scenarios
        .iter()
        .find(|s| s.name == "climb_nominal")
        .unwrap();
    let (mut sim, _) = scenario::scenario(&spec, &design.subsystems, sc).unwrap();
    let plant = vehicle::ghv_plant(&spec).unwrap();
    let simulated = ghv_sim::scenarios::climb_nominal::DURATION;

    let mut group = c.benchmark_group("ghv_climb_nominal");
    group.sample_size(10);
    // Whole simulated seconds per iteration; thrpt = simulated s per wall s.
    group.throughput(Throughput::Elements(simulated.round() as u64));
    group.bench_function("generic", |b| {
        b.iter(|| {
            let mut p = plant.clone();
            let o = sim
                .run(&mut p, &mut |s| {
                    black_box(s);
                })
                .unwrap();
            assert!(o.completed);
            o
        })
    });
    group.bench_function("generated", |b| {
        b.iter(|| {
            let o = ghv_sim::scenarios::climb_nominal::run(&mut |s| {
                black_box(s);
            });
            assert!(o.completed);
            o
        })
    });
    group.finish();
}

criterion_group!(benches, throughput);
criterion_main!(benches);
