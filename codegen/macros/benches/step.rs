//! Step time of each generated controller against the generic runtime controller on the same
//! design: outer loop closed where present, adaptation on, a limiter selected where the
//! subsystem has one. Zero inputs keep the states at zero, so every sample does the full work
//! (all products are dense) without the run drifting; the two controllers do the same
//! operations on the same data. The C target (`hac gen --target c`) of the same spec is compiled
//! with the system compiler at `-O2` and at `-O3` (ISO C99, as a shared library) and timed beside them
//! through its `PREFIX_SUB_step`, with the same zero inputs and the same limiter.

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
mod pendulum32 {
    hac_macros::controller_f32!("../../specs/pendulum.spec");
}
mod b747_32 {
    hac_macros::controller_f32!("../../specs/b747.spec");
}
mod ghv32 {
    hac_macros::controller_f32!("../../specs/ghv.spec");
}

/// A C controller: its step and its state, in buffers large enough for the C structs (they are
/// only passed by pointer).
struct CStep {
    step: libloading::Symbol<'static, CStepFn>,
    ctl: Vec<u64>,
    out: Vec<u64>,
}

type CStepFn =
    unsafe extern "C" fn(*mut u64, *const f64, *const f64, *const f64, *const f64, *mut u64) -> i32;

/// The shared library of a spec's C target, built once per spec and kept loaded.
fn c_library(spec: &str, opt: &str, real: hac_codegen::emit::Real) -> &'static libloading::Library {
    use std::collections::HashMap;
    use std::sync::Mutex;
    static LIBS: Mutex<Option<HashMap<String, &'static libloading::Library>>> = Mutex::new(None);
    let mut libs = LIBS.lock().unwrap();
    let libs = libs.get_or_insert_with(HashMap::new);
    let key = format!("{spec}{opt}{real:?}");
    if let Some(l) = libs.get(&key) {
        return l;
    }
    let path = format!("{}/../../specs/{spec}", env!("CARGO_MANIFEST_DIR"));
    let files = hac_codegen::emit::c_files_in(&path, None, real).unwrap();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("bench-c")
        .join(format!("{real:?}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (h, c) = files.file_names();
    std::fs::write(dir.join(h), &files.header).unwrap();
    std::fs::write(dir.join(&c), &files.source).unwrap();
    let so = dir.join(format!("lib{}{opt}{real:?}.so", files.prefix));
    let c_src = dir.join(format!("{}{real:?}.c", files.prefix));
    std::fs::write(&c_src, &files.source).unwrap();
    let cc = hac_codegen::emit::c_compiler();
    let status = std::process::Command::new(cc)
        .args(["-std=c99", opt, "-fPIC", "-shared", "-o"])
        .arg(&so)
        .arg(&c_src)
        .arg(format!("-I{}", dir.display()))
        .arg("-lm")
        .status()
        .unwrap();
    assert!(status.success(), "{c} does not compile");
    // SAFETY: the library is the generated C, which runs no code on load.
    let lib: &'static libloading::Library =
        Box::leak(Box::new(unsafe { libloading::Library::new(&so) }.unwrap()));
    libs.insert(key, lib);
    lib
}

impl CStep {
    fn new(spec: &str, sub: &str, limiter: i32, opt: &str, real: hac_codegen::emit::Real) -> CStep {
        let lib = c_library(spec, opt, real);
        let stem = format!("{}_{sub}", spec.trim_end_matches(".spec"));
        // SAFETY: the symbols have these C signatures (the generated header).
        unsafe {
            let init: libloading::Symbol<unsafe extern "C" fn(*mut u64)> =
                lib.get(format!("{stem}_init").as_bytes()).unwrap();
            let set_limiter: libloading::Symbol<unsafe extern "C" fn(*mut u64, i32) -> i32> =
                lib.get(format!("{stem}_set_limiter").as_bytes()).unwrap();
            let step: libloading::Symbol<CStepFn> =
                lib.get(format!("{stem}_step").as_bytes()).unwrap();
            let mut ctl = vec![0u64; 8192];
            init(ctl.as_mut_ptr());
            assert_eq!(set_limiter(ctl.as_mut_ptr(), limiter), 0);
            CStep {
                step,
                ctl,
                out: vec![0u64; 8192],
            }
        }
    }

    fn step<T>(&mut self, yp: &[T], zp: &[T], yg: &[T], cmd: &[T]) -> i32 {
        // SAFETY: the buffers are larger than the structs and the inputs have their lengths.
        unsafe {
            (self.step)(
                self.ctl.as_mut_ptr(),
                yp.as_ptr().cast(),
                zp.as_ptr().cast(),
                yg.as_ptr().cast(),
                cmd.as_ptr().cast(),
                self.out.as_mut_ptr(),
            )
        }
    }
}

fn runtime(spec: &str, sub: &str, limiter: Option<&str>) -> Controller {
    let path = format!("{}/../../specs/{spec}", env!("CARGO_MANIFEST_DIR"));
    let spec = hac_dsl::load(path).unwrap();
    let s = spec.subsystem(sub).unwrap();
    let d = synth::synthesize_subsystem(s).unwrap();
    Controller::new(controller::controller_data(s, &d, limiter).unwrap()).unwrap()
}

macro_rules! bench_pair {
    ($c:expr, $name:literal, $spec:literal, $sub:literal, $m:path, $m32:path, $lim:expr, $glim:expr, $glim32:expr) => {{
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
        {
            use $m32 as g32;
            let mut gc = g32::Controller::new();
            gc.set_limiter($glim32);
            let (ayp, azp, ayg, acmd) = (
                [0f32; g32::L],
                [0f32; g32::NE],
                [0f32; g32::PG],
                [0f32; g32::NC],
            );
            group.bench_function("generated-f32", |b| {
                b.iter(|| {
                    gc.step(
                        black_box(&ayp),
                        black_box(&azp),
                        black_box(&ayg),
                        black_box(&acmd),
                    )
                })
            });
        }
        let limiter = $lim.map_or(-1, |n: &str| {
            let path = format!("{}/../../specs/{}", env!("CARGO_MANIFEST_DIR"), $spec);
            let spec = hac_dsl::load(path).unwrap();
            let s = spec.subsystem($sub).unwrap();
            s.limiters.iter().position(|l| l.name == n).unwrap() as i32
        });
        for opt in ["-O2", "-O3"] {
            let mut cs = CStep::new($spec, $sub, limiter, opt, hac_codegen::emit::Real::F64);
            assert_eq!(cs.step(&ayp, &azp, &ayg, &acmd), 0);
            group.bench_function(format!("c99{opt}"), |b| {
                b.iter(|| {
                    cs.step(
                        black_box(&ayp),
                        black_box(&azp),
                        black_box(&ayg),
                        black_box(&acmd),
                    )
                })
            });
            // The single-precision C target, on the same zero inputs.
            let mut cs = CStep::new($spec, $sub, limiter, opt, hac_codegen::emit::Real::F32);
            let (fyp, fzp, fyg, fcmd) = ([0f32; g::L], [0f32; g::NE], [0f32; g::PG], [0f32; g::NC]);
            assert_eq!(cs.step(&fyp, &fzp, &fyg, &fcmd), 0);
            group.bench_function(format!("c99-f32{opt}"), |b| {
                b.iter(|| {
                    cs.step(
                        black_box(&fyp),
                        black_box(&fzp),
                        black_box(&fyg),
                        black_box(&fcmd),
                    )
                })
            });
        }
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
        pendulum32::cart,
        Some("default"),
        Some(pendulum::cart::Limiter::Default),
        Some(pendulum32::cart::Limiter::Default)
    );
    bench_pair!(
        c,
        "step/b747-longitudinal",
        "b747.spec",
        "longitudinal",
        b747::longitudinal,
        b747_32::longitudinal,
        Some("default"),
        Some(b747::longitudinal::Limiter::Default),
        Some(b747_32::longitudinal::Limiter::Default)
    );
    bench_pair!(
        c,
        "step/ghv-velocity",
        "ghv.spec",
        "velocity",
        ghv::velocity,
        ghv32::velocity,
        None,
        None,
        None
    );
    bench_pair!(
        c,
        "step/ghv-longitudinal",
        "ghv.spec",
        "longitudinal",
        ghv::longitudinal,
        ghv32::longitudinal,
        None,
        None,
        None
    );
    bench_pair!(
        c,
        "step/ghv-lateral",
        "ghv.spec",
        "lateral",
        ghv::lateral,
        ghv32::lateral,
        Some("roll"),
        Some(ghv::lateral::Limiter::Roll),
        Some(ghv32::lateral::Limiter::Roll)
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
