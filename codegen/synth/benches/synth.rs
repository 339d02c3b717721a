//! Synthesis time per subsystem of the shipped specs, `synthesize_subsystem` end to end:
//! assumptions, LQR, the 10-step procedure and its LMI, margins, and where the subsystem has them
//! the outer loop (forward-loop LQR, X_D SDPs, L_g LMI) and the limiters, and the certificate.
//! Run with `cargo bench -p hac-synth --bench synth`; set OPENBLAS_NUM_THREADS=1 (hac.sh does)
//! so that the tiny SDPs are not timed against OpenBLAS's thread start-up.

use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn inner_synthesis(c: &mut Criterion) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../specs");
    for spec in ["pendulum", "b747", "ghv"] {
        let s = hac_dsl::load(format!("{root}/{spec}.spec")).expect("shipped spec");
        for sub in &s.subsystems {
            c.bench_function(&format!("synthesize_subsystem/{spec}/{}", sub.name), |b| {
                b.iter(|| hac_synth::synthesize_subsystem(black_box(sub)).expect("certified"))
            });
        }
    }
}

criterion_group!(benches, inner_synthesis);
criterion_main!(benches);
