//! Step time of each generated controller against the generic runtime controller on the same
//! design: outer loop closed where present, adaptation on, a limiter selected where the
//! subsystem has one. Zero inputs keep the states at zero, so every sample does the full work
//! (all products are dense) without the run drifting; the two controllers do the same
//! operations on the same data.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hac_codegen::bridge::controller;
use hac_runtime::controller::Controller;
use hac_synth as synth;

mod pendulum {
    hac_macros::controller!("../../specs/pendulum.spec");
}
mod b747 {
    hac_macros::controller!("../../specs/b747.spec");
}
mod ghv {
    hac_macros::controller!("../../specs/ghv.spec");
}

fn runtime(spec: &str, sub: &str, limiter: Option<&str>) -> Controller {
    let path = format!("{}/../../specs/{spec}", env!("CARGO_MANIFEST_DIR"));
    let spec = hac_dsl::load(path).unwrap();
    let s = spec.subsystem(sub).unwrap();
    let d = synth::synthesize_subsystem(s).unwrap();
    Controller::new(controller::controller_data(s, &d, limiter).unwrap()).unwrap()
}

macro_rules! bench_pair {
    ($c:expr, $name:literal, $spec:literal, $sub:literal, $m:path, $lim:expr, $glim:expr) => {{
        use $m as g;
        let mut group = $c.benchmark_group($name);
        let mut rt = runtime($spec, $sub, $lim);
        let (yp, zp, yg) = (vec![0.0; g::L], vec![0.0; g::NE], vec![0.0; g::PG]);
        let cmd = vec![0.0; rt.command_len()];
        group.bench_function("runtime", |b| {
            b.iter(|| {
                rt.step(
                    black_box(&yp),
                    black_box(&zp),
                    black_box(&yg),
                    black_box(&cmd),
                )
            })
        });
        let mut gc = g::Controller::new();
        gc.set_limiter($glim);
        let (ayp, azp, ayg, acmd) = ([0.0; g::L], [0.0; g::NE], [0.0; g::PG], [0.0; g::NC]);
        group.bench_function("generated", |b| {
            b.iter(|| {
                gc.step(
                    black_box(&ayp),
                    black_box(&azp),
                    black_box(&ayg),
                    black_box(&acmd),
                )
            })
        });
        group.finish();
    }};
}

fn steps(c: &mut Criterion) {
    bench_pair!(
        c,
        "step/pendulum-cart",
        "pendulum.spec",
        "cart",
        pendulum::cart,
        Some("default"),
        Some(pendulum::cart::Limiter::Default)
    );
    bench_pair!(
        c,
        "step/b747-longitudinal",
        "b747.spec",
        "longitudinal",
        b747::longitudinal,
        Some("default"),
        Some(b747::longitudinal::Limiter::Default)
    );
    bench_pair!(
        c,
        "step/ghv-velocity",
        "ghv.spec",
        "velocity",
        ghv::velocity,
        None,
        None
    );
    bench_pair!(
        c,
        "step/ghv-longitudinal",
        "ghv.spec",
        "longitudinal",
        ghv::longitudinal,
        None,
        None
    );
    bench_pair!(
        c,
        "step/ghv-lateral",
        "ghv.spec",
        "lateral",
        ghv::lateral,
        Some("roll"),
        Some(ghv::lateral::Limiter::Roll)
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(1));
    targets = steps
}
criterion_main!(benches);
