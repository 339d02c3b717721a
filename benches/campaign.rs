//! Campaign throughput: samples flown per second by `hac campaign`'s own path (draw, build the
//! scenario, fly it with metrics and figure data, judge it), on the GHV's `climb_adaptive` (60 s
//! at 1 kHz, nonlinear) and the 747's `outer` (200 s at 1 kHz, linear), with one thread and with
//! two. Samples per second = samples per iteration / measured time. Run with
//! `cargo bench --bench campaign`.

use criterion::{criterion_group, criterion_main, Criterion};

fn campaigns(c: &mut Criterion) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/specs");
    for (spec, name, n) in [
        ("ghv", "climb_robustness", 8usize),
        ("b747", "outer_robustness", 8),
    ] {
        let s = hac::dsl::load(format!("{root}/{spec}.spec")).expect("shipped spec");
        let d = hac::synth::synthesize(&s).expect("certified");
        let camp = hac::campaign::find(&s, name).expect("campaign");
        let indices: Vec<usize> = (0..n).collect();
        let mut g = c.benchmark_group(format!("campaign/{spec}/{name} ({n} samples)"));
        g.sample_size(10);
        for threads in [1, 2] {
            g.bench_function(format!("{threads} thread(s)"), |b| {
                b.iter(|| {
                    hac::campaign::fly_samples(&s, &d, camp, &indices, threads).expect("flies")
                })
            });
        }
        g.finish();
    }
}

criterion_group!(benches, campaigns);
criterion_main!(benches);
