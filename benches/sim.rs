//! Throughput of the generic scenario engine (runtime controller + RK4 plant + trace): simulated
//! seconds per wall-clock second is `scenario duration / measured time`. Run with
//! `cargo bench --bench sim`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn scenarios(c: &mut Criterion) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/specs");
    for (spec, name) in [
        ("pendulum", "outer_limited"),
        ("b747", "outer"),
        ("ghv", "climb_nominal"),
    ] {
        let s = hac::dsl::load(format!("{root}/{spec}.spec")).expect("shipped spec");
        let d = hac::synth::synthesize(&s).expect("certified");
        let sc = s.scenario(name).expect("scenario");
        let mut g = c.benchmark_group(format!("fly/{spec}/{name} ({} s simulated)", sc.duration));
        g.sample_size(10);
        g.bench_function("generic runtime", |b| {
            b.iter(|| hac::sim::fly(black_box(&s), &d, sc, 1000).expect("flies"))
        });
        g.finish();
    }
}

criterion_group!(benches, scenarios);
criterion_main!(benches);
