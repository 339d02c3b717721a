//! Macro expansion time per shipped spec: `emit::spec_tokens` is what `controller!` does (parse,
//! lower, synthesise and certify every subsystem, build the runtime controllers for both modes
//! and every limiter, emit tokens); `emit::formatted` adds parsing the tokens back and
//! prettyplease, what `hac gen` and the builder do.

use criterion::{criterion_group, criterion_main, Criterion};
use hac_codegen::emit;

fn expansion(c: &mut Criterion) {
    for name in ["pendulum", "b747", "ghv"] {
        let path = format!("{}/../specs/{name}.spec", env!("CARGO_MANIFEST_DIR"));
        let src = std::fs::read_to_string(&path).unwrap();
        c.bench_function(&format!("emit/tokens/{name}"), |b| {
            b.iter(|| emit::spec_tokens(&path, &src).unwrap())
        });
        c.bench_function(&format!("emit/formatted/{name}"), |b| {
            b.iter(|| emit::formatted(&path).unwrap())
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = expansion
}
criterion_main!(benches);
