//! Synthesis time per subsystem of the shipped specs, `synthesize_subsystem` end to end:
//! assumptions, LQR, the 10-step procedure and its LMI, margins, and where the subsystem has them
//! the outer loop (forward-loop LQR, X_D SDPs, L_g LMI) and the limiters, and the certificate.
//! Run with `cargo bench -p hac-synth --bench synth`; set OPENBLAS_NUM_THREADS=1 (hac.sh does)
//! so that the tiny SDPs are not timed against OpenBLAS's thread start-up.
//!
//! `synthesize_subsystem/order/N` times the same procedure against the order of the augmented
//! inner loop, N = n_p + 1 from 2 to 24 (the intended range; larger is refused), on one family of
//! well-conditioned plants so that the growth is the method's and not a plant's (README,
//! Benchmarks). `HAC_BENCH_ORDERS=2,4,8` picks the orders.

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

/// The order family of the README: `n_p` states and as many inputs, `B_p = I`, `A_p` upper
/// bidiagonal with poles spread over -1 to -2 and couplings 0.5, every state measured, the first
/// regulated, `Q = I`, `R = 1`. Distinct real poles with one input per state keep every check
/// (controllability, the LMI) well conditioned at every order.
fn order_family(n_p: usize) -> hac_dsl::spec::Spec {
    let names: Vec<String> = (0..n_p).map(|i| format!("s{i}")).collect();
    let row = |i: usize| -> String {
        (0..n_p)
            .map(|j| {
                if i == j {
                    let pole = -1.0 - i as f64 / (n_p.max(2) - 1) as f64;
                    format!("{pole}")
                } else if j == i + 1 {
                    "0.5".to_string()
                } else {
                    "0".to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let a = (0..n_p).map(row).collect::<Vec<_>>().join("; ");
    let src = format!(
        "units si
subsystem order {{
  states inner [{states}]
  inputs [{inputs}]
  A_p = [{a}]  B_p = eye({n_p})
  measure {states}
  regulate s0
  design {{
    rate = 100 Hz
    uncertainty {{ sign_Lambda = ones({n_p}, 1)  Psi_max = 1 }}
    inner {{ Q = eye({n})  R = eye({n_p})  Gamma = 1 }}
  }}
}}
",
        states = names.join(", "),
        inputs = (0..n_p)
            .map(|i| format!("u{i}"))
            .collect::<Vec<_>>()
            .join(", "),
        n = n_p + 1,
    );
    hac_dsl::compile("order.spec", &src).unwrap_or_else(|e| panic!("{}", e.plain()))
}

fn synthesis_against_order(c: &mut Criterion) {
    let orders: Vec<usize> = std::env::var("HAC_BENCH_ORDERS")
        .map(|s| {
            s.split(',')
                .map(|x| x.trim().parse().expect("an order"))
                .collect()
        })
        .unwrap_or_else(|_| vec![2, 4, 8, 12, 16, 20, 24]);
    let mut group = c.benchmark_group("synthesize_subsystem/order");
    group.sample_size(10);
    for n in orders {
        let spec = order_family(n - 1);
        let sub = &spec.subsystems[0];
        group.bench_function(format!("{n}"), |b| {
            b.iter(|| hac_synth::synthesize_subsystem(black_box(sub)).expect("certified"))
        });
    }
    group.finish();
}

criterion_group!(benches, inner_synthesis, synthesis_against_order);
criterion_main!(benches);
