//! Generated controllers against the generic runtime controller over whole simulated runs.
//!
//! For every subsystem of the three shipped specs, in every mode it has (outer loop closed with
//! no limiter and with each limiter, outer loop open), the runtime controller closes the loop on
//! the linear partitioned plant (1.6) (with B_gd, the kinematics and an uncertainty event), and
//! the generated controller is fed the very same measurement and command sequence. Adaptation is
//! off at first and switched on partway, after the uncertainty has struck, so that Theta moves.
//! Every output signal (u, r, z_p,cmd, z_g,cmd, gamma, e_y) and the whole state (z and Theta)
//! are compared at every sample.
//!
//! Tolerance, f64: the generated code performs the runtime's operations in the runtime's order
//! on bit-identical constants, so the expected difference is zero; the test asserts a relative
//! difference (to the peak of each signal over the run) of at most 1e-12 and reports the measured
//! maximum (0 on this machine: bit-identical).
//!

mod c_driver;

use hac_codegen::bridge::controller;
use hac_codegen::bridge::partition::{measure, rk4_sample};
use hac_runtime::controller::Controller;
use hac_synth as synth;
use nalgebra::{DMatrix, DVector};

mod f64_pendulum {
    hac_macros::controller!("../../specs/pendulum.spec");
}
mod f64_b747 {
    hac_macros::controller!("../../specs/b747.spec");
}
mod f64_ghv {
    hac_macros::controller!("../../specs/ghv.spec");
}
mod f32_pendulum {
    hac_macros::controller_f32!("../../specs/pendulum.spec");
}
mod f32_b747 {
    hac_macros::controller_f32!("../../specs/b747.spec");
}
mod f32_ghv {
    hac_macros::controller_f32!("../../specs/ghv.spec");
}

/// Signals of one step in f64, whatever the controller's scalar.
#[derive(Debug, Clone)]
struct Out {
    signals: Vec<(&'static str, Vec<f64>)>,
}

/// A generated controller seen through dynamic slices (test-side adapter only).
trait Generated {
    fn step(&mut self, yp: &[f64], zp: &[f64], yg: &[f64], cmd: &[f64]) -> Result<Out, String>;
    fn set_adaptation(&mut self, on: bool);
    fn set_outer_loop(&mut self, on: bool);
    fn set_limiter(&mut self, name: Option<&str>);
    fn state(&self) -> Vec<f64>;
    fn theta(&self) -> Vec<f64>;
}

macro_rules! adapter {
    ($ty:ident, $a:ident :: $b:ident, $real:ty, { $($lname:literal => $var:ident),* }) => {
        struct $ty($a::$b::Controller);
        impl Generated for $ty {
            fn step(&mut self, yp: &[f64], zp: &[f64], yg: &[f64], cmd: &[f64]) -> Result<Out, String> {
                use $a::$b as g;
                let arr = |v: &[f64]| v.iter().map(|&x| x as $real).collect::<Vec<$real>>();
                let yp: [$real; g::L] = arr(yp).try_into().unwrap();
                let zp: [$real; g::NE] = arr(zp).try_into().unwrap();
                let yg: [$real; g::PG] = arr(yg).try_into().unwrap();
                let mut c = [0.0 as $real; g::NC];
                for (ci, x) in c.iter_mut().zip(cmd) {
                    *ci = *x as $real;
                }
                let o = self.0.step(&yp, &zp, &yg, &c).map_err(|e| e.to_string())?;
                fn f(v: &[$real]) -> Vec<f64> {
                    v.iter().map(|&x| x as f64).collect()
                }
                Ok(Out {
                    signals: vec![
                        ("u", f(&o.u)),
                        ("r", f(&o.r)),
                        ("z_p_cmd", f(&o.z_p_cmd)),
                        ("z_g_cmd", o.z_g_cmd.map(|z| f(&z[..])).unwrap_or_default()),
                        ("gamma", vec![o.gamma as f64]),
                        ("e_y", f(&o.e_y)),
                    ],
                })
            }
            fn set_adaptation(&mut self, on: bool) {
                self.0.set_adaptation(on)
            }
            fn set_outer_loop(&mut self, on: bool) {
                self.0.set_outer_loop(on)
            }
            fn set_limiter(&mut self, name: Option<&str>) {
                #[allow(unreachable_code, unused_variables)]
                let l = match name {
                    None => None,
                    $(Some($lname) => Some($a::$b::Limiter::$var),)*
                    Some(other) => panic!("no limiter {other}"),
                };
                self.0.set_limiter(l)
            }
            fn state(&self) -> Vec<f64> {
                self.0.state().iter().map(|&x| x as f64).collect()
            }
            fn theta(&self) -> Vec<f64> {
                self.0.theta().iter().flatten().map(|&x| x as f64).collect()
            }
        }
    };
}

adapter!(PendCart, f64_pendulum::cart, f64, { "default" => Default });
adapter!(B747Long, f64_b747::longitudinal, f64, { "default" => Default });
adapter!(GhvVel, f64_ghv::velocity, f64, {});
adapter!(GhvLong, f64_ghv::longitudinal, f64, {});
adapter!(GhvLat, f64_ghv::lateral, f64, { "beta" => Beta, "roll" => Roll });
adapter!(PendCart32, f32_pendulum::cart, f32, { "default" => Default });
adapter!(B747Long32, f32_b747::longitudinal, f32, { "default" => Default });
adapter!(GhvVel32, f32_ghv::velocity, f32, {});
adapter!(GhvLong32, f32_ghv::longitudinal, f32, {});
adapter!(GhvLat32, f32_ghv::lateral, f32, { "beta" => Beta, "roll" => Roll });

/// A C99 controller (the C target, compiled and driven over a pipe; tests/c_driver) as a
/// `Generated`.
struct C99 {
    c: c_driver::CController,
    limiters: Vec<String>,
}

impl Generated for C99 {
    fn step(&mut self, yp: &[f64], zp: &[f64], yg: &[f64], cmd: &[f64]) -> Result<Out, String> {
        let r = self.c.step(yp, zp, yg, cmd);
        let Some(s) = r.signals else {
            return Err(c_driver::message(&r));
        };
        Ok(Out {
            signals: vec![
                ("u", s.u),
                ("r", s.r),
                ("z_p_cmd", s.z_p_cmd),
                ("z_g_cmd", s.z_g_cmd.unwrap_or_default()),
                ("gamma", vec![s.gamma]),
                ("e_y", s.e_y),
            ],
        })
    }
    fn set_adaptation(&mut self, on: bool) {
        self.c.set_adaptation(on)
    }
    fn set_outer_loop(&mut self, on: bool) {
        self.c.set_outer_loop(on)
    }
    fn set_limiter(&mut self, name: Option<&str>) {
        let index = name.map_or(-1, |n| {
            self.limiters
                .iter()
                .position(|l| l == n)
                .unwrap_or_else(|| panic!("no limiter {n}")) as i32
        });
        assert_eq!(self.c.set_limiter(index), 0, "set_limiter({index})");
    }
    fn state(&self) -> Vec<f64> {
        self.c.last.z.clone()
    }
    fn theta(&self) -> Vec<f64> {
        self.c.last.theta.clone()
    }
}

/// The law executed directly (`hac_codegen::law::eval`), in `T`, as a `Generated`.
struct Evaluated<T: hac_runtime::fixed::Real> {
    e: hac_codegen::law::eval::Eval<'static, T>,
    limiters: Vec<String>,
}

impl<T: hac_runtime::fixed::Real + Into<f64>> Generated for Evaluated<T> {
    fn step(&mut self, yp: &[f64], zp: &[f64], yg: &[f64], cmd: &[f64]) -> Result<Out, String> {
        let t = |v: &[f64]| v.iter().map(|x| T::from_f64(*x)).collect::<Vec<T>>();
        let c = t(cmd);
        let s = self
            .e
            .step(&t(yp), &t(zp), &t(yg), &c)
            .map_err(|e| format!("{e:?}"))?;
        let f = |v: Vec<T>| v.into_iter().map(Into::into).collect::<Vec<f64>>();
        Ok(Out {
            signals: vec![
                ("u", f(s.u)),
                ("r", f(s.r)),
                ("z_p_cmd", f(s.z_p_cmd)),
                ("z_g_cmd", s.z_g_cmd.map(f).unwrap_or_default()),
                ("gamma", vec![s.gamma.into()]),
                ("e_y", f(s.e_y)),
            ],
        })
    }
    fn set_adaptation(&mut self, on: bool) {
        self.e.adaptation = on;
    }
    fn set_outer_loop(&mut self, on: bool) {
        self.e.outer_on = on;
    }
    fn set_limiter(&mut self, name: Option<&str>) {
        self.e.limiter = name.map(|n| self.limiters.iter().position(|l| l == n).unwrap());
    }
    fn state(&self) -> Vec<f64> {
        self.e.z.iter().map(|x| (*x).into()).collect()
    }
    fn theta(&self) -> Vec<f64> {
        self.e.theta.iter().map(|x| (*x).into()).collect()
    }
}

/// The law of a case's subsystem executed in `T` (the delta form when `delta`).
fn evaluated<T: hac_runtime::fixed::Real>(case: &Case, delta: bool) -> Evaluated<T> {
    let path = format!("{}/../../specs/{}", env!("CARGO_MANIFEST_DIR"), case.spec);
    let spec = hac_dsl::load(&path).unwrap();
    let sub = spec.subsystem(case.subsystem).unwrap();
    let d = synth::synthesize_subsystem(sub).unwrap();
    let mut law = hac_codegen::law::read(sub, &d).unwrap();
    if delta {
        law = law.delta_form().unwrap();
    }
    let law: &'static hac_codegen::law::Law = Box::leak(Box::new(law));
    Evaluated {
        e: hac_codegen::law::eval::Eval::new(law),
        limiters: sub.limiters.iter().map(|l| l.name.clone()).collect(),
    }
}

/// The law executed directly in `f64` flies every case of the generated controllers at the
/// same 1e-12 (expected 0): the interpreter `hac gen` checks `f32` designs with does the
/// renderers' operations.
#[test]
fn the_evaluated_law_equals_the_runtime() {
    let all = all_cases()
        .into_iter()
        .map(|c| {
            let g: Box<dyn Generated> = Box::new(evaluated::<f64>(&c, false));
            (c, g)
        })
        .collect();
    check(all, 1e-12, "eval");
}

/// The C controller of a case's subsystem, its names prefixed with the spec's stem.
fn c99(spec: &str, subsystem: &str) -> C99 {
    c99_at(spec, subsystem, "-O2")
}

/// As [`c99`], compiled at `opt`.
fn c99_at(spec: &str, subsystem: &str, opt: &str) -> C99 {
    let path = format!("../../specs/{spec}");
    let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
    let parsed = hac_dsl::load(&full).unwrap();
    let limiters = parsed
        .subsystem(subsystem)
        .unwrap()
        .limiters
        .iter()
        .map(|l| l.name.clone())
        .collect();
    let prefix = spec.trim_end_matches(".spec");
    C99 {
        c: c_driver::CController::with_opt(&path, prefix, subsystem, opt),
        limiters,
    }
}

/// One run's setting.
#[derive(Clone, Copy, Debug)]
struct Case {
    spec: &'static str,
    subsystem: &'static str,
    outer_closed: bool,
    limiter: Option<&'static str>,
    /// Square-wave amplitude of the command (base units), period 8 s.
    amplitude: f64,
    /// Length of the run (uncertainty at a quarter, adaptation on at half of it).
    seconds: f64,
    /// Diagonal of Psi_p in the uncertainty event (Lambda = 0.6 I).
    psi: f64,
    /// Samples before the end at which adaptation is switched on (None: at half the run).
    adapt_last: Option<usize>,
}

/// Largest relative difference per signal name over a run, and the peak of the limiter's gamma.
#[derive(Debug, Default)]
struct Diff {
    worst: Vec<(String, f64)>,
    gamma_peak: f64,
    theta_peak: f64,
}

/// The runtime's outputs as the `Generated` adapters name them, in their order.
fn signals(a: &hac_runtime::controller::Output) -> Vec<(&'static str, Vec<f64>)> {
    vec![
        ("u", a.u.as_slice().to_vec()),
        ("r", a.r.as_slice().to_vec()),
        ("z_p_cmd", a.z_p_cmd.as_slice().to_vec()),
        ("z_g_cmd", a.z_g_cmd.as_slice().to_vec()),
        ("gamma", vec![a.gamma]),
        ("e_y", a.e_y.as_slice().to_vec()),
    ]
}

/// A case's schedule at sample `k` of `steps`: the uncertainty event at a quarter (control
/// effectiveness 60 %, a state-dependent disturbance `Psi = psi I`), adaptation on in both
/// controllers at `adapt_last`, and the command: a square wave of the case's amplitude and
/// period 8 s from 1 s.
fn schedule(
    case: &Case,
    k: usize,
    steps: usize,
    dt: f64,
    (lambda, psi): (&mut DMatrix<f64>, &mut DMatrix<f64>),
    rt: &mut Controller,
    gen: &mut dyn Generated,
) -> Vec<f64> {
    let (np, m) = (psi.nrows(), psi.ncols());
    if k == steps / 4 {
        *lambda = DMatrix::identity(m, m) * 0.6;
        *psi = DMatrix::from_fn(np, m, |i, j| if i == j { case.psi } else { 0.0 });
    }
    if k == case.adapt_last.map_or(steps / 2, |n| steps - n) {
        rt.set_adaptation(true);
        gen.set_adaptation(true);
    }
    let t = k as f64 * dt;
    let c = if t < 1.0 {
        0.0
    } else if (t / 8.0).fract() < 0.5 {
        case.amplitude
    } else {
        -case.amplitude
    };
    vec![c; rt.command_len()]
}

/// The runtime controller of a case's subsystem, and the generated one set up alike: the
/// outer loop as the case says, its limiter, adaptation off.
fn start(case: Case, gen: &mut dyn Generated) -> (hac_dsl::Spec, Controller) {
    let path = format!("{}/../../specs/{}", env!("CARGO_MANIFEST_DIR"), case.spec);
    let spec = hac_dsl::load(&path).unwrap();
    let sub = spec.subsystem(case.subsystem).unwrap();
    let d = synth::synthesize_subsystem(sub).unwrap();
    let data = controller::controller_data(sub, &d, case.limiter).unwrap();
    let mut rt = Controller::new(data).unwrap();
    rt.set_outer_loop(case.outer_closed);
    gen.set_outer_loop(case.outer_closed);
    gen.set_limiter(case.limiter);
    rt.set_adaptation(false);
    gen.set_adaptation(false);
    (spec, rt)
}

/// Flies the runtime controller on the plant and feeds the generated controller the same
/// measurements and commands; both must accept every step.
fn fly(case: Case, gen: &mut dyn Generated) -> Diff {
    let (spec, mut rt) = start(case, gen);
    let sub = spec.subsystem(case.subsystem).unwrap();

    let pl = &sub.plant;
    let (np, m) = (pl.b_p.nrows(), pl.b_p.ncols());
    let ng = pl.outer.as_ref().map_or(0, |o| o.a_g.nrows());
    let dt = 1.0 / sub.design.rate_hz;
    let mut x = DVector::<f64>::zeros(np + ng);
    let mut lambda = DMatrix::<f64>::identity(m, m);
    let mut psi = DMatrix::<f64>::zeros(np, m);
    let steps = (case.seconds / dt).round() as usize;
    // Peaks and worst absolute differences per signal (the state as "z" and "theta").
    let mut peak: Vec<(String, f64, f64)> = Vec::new();
    let mut note = |name: &str, a: &[f64], b: &[f64]| {
        assert_eq!(a.len(), b.len(), "{name}: lengths differ");
        let (mut dmax, mut pmax) = (0.0f64, 0.0f64);
        for (x, y) in a.iter().zip(b) {
            dmax = dmax.max((x - y).abs());
            pmax = pmax.max(y.abs());
        }
        match peak.iter_mut().find(|(n, _, _)| n == name) {
            Some(e) => {
                e.1 = e.1.max(dmax);
                e.2 = e.2.max(pmax);
            }
            None => peak.push((name.to_string(), dmax, pmax)),
        }
    };
    let mut gamma_peak = 0.0f64;
    let mut theta_peak = 0.0f64;
    for k in 0..steps {
        let t = k as f64 * dt;
        let cmd = schedule(&case, k, steps, dt, (&mut lambda, &mut psi), &mut rt, gen);
        let (y, z, yg) = measure(sub, &x);
        let a = rt.step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd);
        let b = gen.step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd);
        let (a, b) = match (a, b) {
            (Ok(a), Ok(b)) => (a, b),
            (a, b) => panic!(
                "{case:?}: t = {t}: runtime {:?}, generated {:?}, |x| = {:e}",
                a.err(),
                b.err(),
                x.amax()
            ),
        };
        let ra = signals(&a);
        for ((na, va), (nb, vb)) in ra.iter().zip(&b.signals) {
            assert_eq!(na, nb);
            note(na, vb, va);
        }
        let th_rt: Vec<f64> = (0..rt.theta().nrows())
            .flat_map(|i| (0..rt.theta().ncols()).map(move |j| (i, j)))
            .map(|(i, j)| rt.theta()[(i, j)])
            .collect();
        note("z", &gen.state(), rt.state().as_slice());
        note("theta", &gen.theta(), &th_rt);
        gamma_peak = gamma_peak.max(a.gamma);
        theta_peak = theta_peak.max(th_rt.iter().fold(0.0, |s, v| s.max(v.abs())));
        rk4_sample(&mut x, sub, &lambda, &psi, &a.u, dt, case.outer_closed);
        assert!(
            x.iter().all(|v| v.is_finite()),
            "{case:?}: plant diverged at t = {t}"
        );
    }
    Diff {
        worst: peak
            .into_iter()
            .map(|(n, dmax, pmax)| (n, if pmax > 0.0 { dmax / pmax } else { dmax }))
            .collect(),
        gamma_peak,
        theta_peak,
    }
}

/// Largest deviation per signal of a generated controller flying its own copy of the plant
/// from the runtime flying its own, relative to the range (max - min) of the runtime's signal
/// over the run: what a lower-precision controller is judged by (its rounding changes the
/// plant it flies, so the runtime's measurements cannot be replayed into it). `Err` names the
/// time and the refusal when the generated controller stops.
fn fly_own(case: Case, gen: &mut dyn Generated) -> Result<Vec<(String, f64)>, String> {
    let (spec, mut rt) = start(case, gen);
    let sub = spec.subsystem(case.subsystem).unwrap();
    let pl = &sub.plant;
    let (np, m) = (pl.b_p.nrows(), pl.b_p.ncols());
    let ng = pl.outer.as_ref().map_or(0, |o| o.a_g.nrows());
    let dt = 1.0 / sub.design.rate_hz;
    let (mut xa, mut xb) = (
        DVector::<f64>::zeros(np + ng),
        DVector::<f64>::zeros(np + ng),
    );
    let mut lambda = DMatrix::<f64>::identity(m, m);
    let mut psi = DMatrix::<f64>::zeros(np, m);
    let steps = (case.seconds / dt).round() as usize;
    // Per signal: largest |difference|, min and max of the runtime's.
    let mut stats: Vec<(String, f64, f64, f64)> = Vec::new();
    for k in 0..steps {
        let t = k as f64 * dt;
        let cmd = schedule(&case, k, steps, dt, (&mut lambda, &mut psi), &mut rt, gen);
        let (y, z, yg) = measure(sub, &xa);
        let a = rt
            .step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd)
            .map_err(|e| format!("runtime at t = {t}: {e}"))?;
        let (y, z, yg) = measure(sub, &xb);
        let b = gen
            .step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd)
            .map_err(|e| format!("t = {t}: {e}"))?;
        let ra = signals(&a);
        for ((name, va), (_, vb)) in ra.iter().zip(&b.signals) {
            for (i, (x, y)) in va.iter().zip(vb).enumerate() {
                let key = format!("{name}[{i}]");
                let e = match stats.iter_mut().find(|s| s.0 == key) {
                    Some(e) => e,
                    None => {
                        stats.push((key, 0.0, *x, *x));
                        stats.last_mut().unwrap()
                    }
                };
                e.1 = e.1.max((x - y).abs());
                e.2 = e.2.min(*x);
                e.3 = e.3.max(*x);
            }
        }
        // The scale of e_y = [y_p - C x_m; x_e - x_em]: the signal it compares (y_p, and x_e,
        // the controller's integrator, which the state holds after NBAR entries).
        let xe0 = rt.state().len() - sub.plant.c_pz.nrows();
        let compared: Vec<f64> = y
            .iter()
            .copied()
            .chain(rt.state().rows(xe0, rt.state().len() - xe0).iter().copied())
            .collect();
        for (i, v) in compared.iter().enumerate() {
            let key = format!("scale e_y[{i}]");
            let e = match stats.iter_mut().find(|s| s.0 == key) {
                Some(e) => e,
                None => {
                    stats.push((key, 0.0, *v, *v));
                    stats.last_mut().unwrap()
                }
            };
            e.2 = e.2.min(*v);
            e.3 = e.3.max(*v);
        }
        let ub = DVector::from_vec(b.signals[0].1.clone());
        rk4_sample(&mut xa, sub, &lambda, &psi, &a.u, dt, case.outer_closed);
        rk4_sample(&mut xb, sub, &lambda, &psi, &ub, dt, case.outer_closed);
        if !xb.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "the plant flown by the generated controller diverged at {t}"
            ));
        }
    }
    let range = |key: &str| {
        stats
            .iter()
            .find(|s| s.0 == key)
            .map_or(0.0, |(_, _, lo, hi)| hi - lo)
    };
    Ok(stats
        .iter()
        .filter(|s| !s.0.starts_with("scale "))
        .map(|(n, d, lo, hi)| {
            // e_y is near zero when tracking is good: judged against what it compares.
            let r = (hi - lo).max(range(&format!("scale {n}")));
            (n.clone(), if r > 0.0 { d / r } else { *d })
        })
        .collect())
}

/// Every mode of every shipped subsystem: outer loop open (inner loop alone), closed without a
/// limiter, closed with each limiter. Amplitudes follow the thesis figures where there is one,
/// larger where a limiter must engage.
fn all_cases() -> Vec<Case> {
    let deg = std::f64::consts::PI / 180.0;
    let c = |spec, subsystem, outer_closed, limiter, amplitude, seconds| Case {
        spec,
        subsystem,
        outer_closed,
        limiter,
        amplitude,
        seconds,
        psi: if spec == "ghv.spec" { 0.0 } else { 0.2 },
        // The GHV lateral adaptive loop (Gamma = 1e5, "to be tuned" in the spec) diverges on
        // the linear model within ~10 samples of adaptation on, in the runtime as in the
        // generated code: adaptation runs for the last 4 samples only, where Theta moves and
        // stays finite.
        adapt_last: if subsystem == "lateral" {
            Some(4)
        } else {
            None
        },
    };
    vec![
        // Pendulum: cart velocity 0.5 m/s (Fig. 2-5). With the outer loop open the reference
        // model keeps the pendulum's coupling B_d and diverges (the outer loop is what holds the
        // pendulum): 2 s.
        c("pendulum.spec", "cart", false, None, 0.5, 2.0),
        // Pendulum position 1 m (Fig. 3-9, 3-10).
        c("pendulum.spec", "cart", true, None, 1.0, 20.0),
        c("pendulum.spec", "cart", true, Some("default"), 1.0, 20.0),
        // 747: pitch rate 2 deg/s (Fig. 2-7), altitude 100 ft (Fig. 3-12); 1000 ft to drive the
        // pitch rate past the 12 deg/s of the limiter.
        c("b747.spec", "longitudinal", false, None, 2.0 * deg, 20.0),
        c("b747.spec", "longitudinal", true, None, 100.0, 20.0),
        c(
            "b747.spec",
            "longitudinal",
            true,
            Some("default"),
            1000.0,
            20.0,
        ),
        // GHV: velocity 10 ft/s; pitch rate 2 deg/s, altitude 100 ft; yaw rate 2 deg/s, heading
        // 30 deg (enough to roll past the 18 deg of the roll limiter).
        c("ghv.spec", "velocity", false, None, 10.0, 20.0),
        c("ghv.spec", "longitudinal", false, None, 2.0 * deg, 20.0),
        c("ghv.spec", "longitudinal", true, None, 100.0, 20.0),
        c("ghv.spec", "lateral", false, None, 2.0 * deg, 20.0),
        c("ghv.spec", "lateral", true, None, 30.0 * deg, 20.0),
        // The linear lateral loop turns gently (beta 0.03 deg, bank 29 deg for a 5 deg turn in
        // 45 s): a heading square wave this large (a linear model does not care) takes beta and
        // phi past the limiters' inner edges within the 8 s half-periods.
        c("ghv.spec", "lateral", true, Some("beta"), 600.0 * deg, 20.0),
        c("ghv.spec", "lateral", true, Some("roll"), 600.0 * deg, 20.0),
    ]
}

fn check(all: Vec<(Case, Box<dyn Generated>)>, tol: f64, label: &str) {
    let mut failures = Vec::new();
    for (case, mut gen) in all {
        let diff = fly(case, gen.as_mut());
        let worst = diff.worst.iter().fold(0.0f64, |s, (_, v)| s.max(*v));
        eprintln!(
            "{label} {}/{} outer {} limiter {:?}: max relative difference {worst:.3e} \
             (gamma peak {:.3}, |Theta| peak {:.3e})",
            case.spec,
            case.subsystem,
            case.outer_closed,
            case.limiter,
            diff.gamma_peak,
            diff.theta_peak
        );
        // The runs exercise what they claim: adaptation moved Theta, the limiter engaged.
        assert!(diff.theta_peak > 0.0, "{case:?}: Theta never moved");
        if case.limiter.is_some() {
            assert!(diff.gamma_peak > 0.0, "{case:?}: the limiter never engaged");
        }
        for (name, v) in &diff.worst {
            if v.is_nan() || *v > tol {
                failures.push(format!("{case:?}: {name} differs by {v:.3e} relative"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn generated(case: &Case) -> Box<dyn Generated> {
    match (case.spec, case.subsystem) {
        ("pendulum.spec", _) => Box::new(PendCart(Default::default())),
        ("b747.spec", _) => Box::new(B747Long(Default::default())),
        ("ghv.spec", "velocity") => Box::new(GhvVel(Default::default())),
        ("ghv.spec", "longitudinal") => Box::new(GhvLong(Default::default())),
        _ => Box::new(GhvLat(Default::default())),
    }
}

#[test]
fn generated_f64_controllers_equal_the_runtime() {
    let all = all_cases()
        .into_iter()
        .map(|c| (c, generated(&c)))
        .collect();
    check(all, 1e-12, "f64");
}

/// Issue 18 item 2: the C target flies every case of the Rust target within the same 1e-12
/// (expected zero: the same operations in the same order on the same literals, no fused
/// multiply-add; the measured maximum is printed), compiled at -O2 and at -O3 (which the
/// benchmark shows as fast as the Rust target).
#[test]
fn c99_controllers_equal_the_runtime() {
    for opt in ["-O2", "-O3"] {
        let all = all_cases()
            .into_iter()
            .map(|c| {
                let g: Box<dyn Generated> = Box::new(c99_at(c.spec, c.subsystem, opt));
                (c, g)
            })
            .collect();
        check(all, 1e-12, &format!("c99{opt}"));
    }
}

/// Issue 18 item 3: the C and Rust targets in `float` (`Law::delta_form`: compensated state and
/// Theta, the two cancelling products in `double` on `double` matrices) flying its own closed
/// loop against the runtime in `f64` flying its own, every case of the equivalence runs (every
/// mode and limiter of the shipped subsystems, an uncertainty event, adaptation on for the
/// second half): every output stays within 1e-3 of the range of the runtime's signal (e_y, near
/// zero when tracking is good, against the range of the signal it compares) and every flight
/// completes. Measured on this machine: at most 6.8e-4 (GHV longitudinal z_p,cmd), u at most
/// 8.7e-6; the same operations in plain `float` (no delta form) reached 4.5e-3 in u (747 outer
/// loop), the delta form alone 1.6e-3. The Rust target, the C target and the law evaluated in
/// `f32` (`hac_codegen::law::eval`, what `hac gen` checks and `hac::single` flies) fly the same
/// flights bit for bit.
#[test]
fn f32_controllers_fly_within_1e_3_of_the_runtime() {
    let mut failures = Vec::new();
    for case in all_cases() {
        let path = format!("../../specs/{}", case.spec);
        let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
        let limiters = hac_dsl::load(&full)
            .unwrap()
            .subsystem(case.subsystem)
            .unwrap()
            .limiters
            .iter()
            .map(|l| l.name.clone())
            .collect();
        let prefix = format!("{}f", case.spec.trim_end_matches(".spec"));
        let mut g = C99 {
            c: c_driver::CController::with(
                &path,
                &prefix,
                case.subsystem,
                "-O2",
                c_driver::Real::F32,
            ),
            limiters,
        };
        let label = format!(
            "{}/{} outer {} limiter {:?}",
            case.spec, case.subsystem, case.outer_closed, case.limiter
        );
        // The Rust f32 target renders the same law in the same order: its flight is the C
        // one's, bit for bit (the stats compared exactly).
        let mut r: Box<dyn Generated> = match (case.spec, case.subsystem) {
            ("pendulum.spec", _) => Box::new(PendCart32(Default::default())),
            ("b747.spec", _) => Box::new(B747Long32(Default::default())),
            ("ghv.spec", "velocity") => Box::new(GhvVel32(Default::default())),
            ("ghv.spec", "longitudinal") => Box::new(GhvLong32(Default::default())),
            _ => Box::new(GhvLat32(Default::default())),
        };
        let rust = fly_own(case, r.as_mut());
        let c = fly_own(case, &mut g);
        if rust != c {
            failures.push(format!(
                "{label}: Rust f32 {rust:?} differs from C f32 {c:?}"
            ));
        }
        let evaluated = fly_own(case, &mut evaluated::<f32>(&case, true));
        if evaluated != rust {
            failures.push(format!(
                "{label}: the law evaluated in f32 {evaluated:?} differs from Rust f32 {rust:?}"
            ));
        }
        match c {
            Ok(stats) => {
                let (name, worst) =
                    stats
                        .iter()
                        .fold(("-".to_string(), 0.0f64), |(n, w), (k, v)| {
                            if *v > w {
                                (k.clone(), *v)
                            } else {
                                (n, w)
                            }
                        });
                let u = stats
                    .iter()
                    .filter(|(k, _)| k.starts_with("u["))
                    .fold(0.0f64, |w, (_, v)| w.max(*v));
                eprintln!("f32 {label}: largest {worst:.3e} of the range ({name}), u {u:.3e}");
                if worst.is_nan() || worst > 1e-3 {
                    failures.push(format!(
                        "{label}: {name} deviates by {worst:.3e} of its range"
                    ));
                }
            }
            Err(e) => failures.push(format!("{label}: stopped: {e}")),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Bad input in the C target: NaN, infinity or a magnitude beyond 1e150 in any input, and a
/// NULL array, each refused with its status and the input and entry named, the state and Theta
/// untouched; an unknown limiter is refused; afterwards the controller goes on exactly as the
/// runtime (GHV lateral, outer loop closed, adaptation on, the roll limiter selected).
#[test]
fn c99_refuses_bad_input_with_the_state_untouched() {
    let path = format!("{}/../../specs/ghv.spec", env!("CARGO_MANIFEST_DIR"));
    let spec = hac_dsl::load(&path).unwrap();
    let sub = spec.subsystem("lateral").unwrap();
    let d = synth::synthesize_subsystem(sub).unwrap();
    let data = controller::controller_data(sub, &d, Some("roll")).unwrap();
    let mut rt = Controller::new(data).unwrap();
    let mut gen = c99("ghv.spec", "lateral");
    let s = gen.c.sizes;
    assert_eq!(gen.c.set_limiter(2), 5, "limiter 2 of 2");
    assert_eq!(gen.c.set_limiter(-2), 5, "limiter -2");
    gen.set_limiter(Some("roll"));
    rt.set_adaptation(true);
    gen.set_adaptation(true);
    let signal = |k: usize, i: usize| 1e-3 * ((k + 3 * i) as f64 * 0.01).sin();
    let inputs = |k: usize| {
        let v = |n: usize, o: usize| (0..n).map(|i| signal(k, i + o)).collect::<Vec<f64>>();
        (v(s.l, 0), v(s.ne, 10), v(s.pg, 20), vec![0.1; s.nf])
    };
    let step_both = |rt: &mut Controller, gen: &mut C99, k: usize| {
        let (yp, zp, yg, cmd) = inputs(k);
        let a = rt.step(&yp, &zp, &yg, &cmd).unwrap();
        let b = gen.step(&yp, &zp, &yg, &cmd).unwrap();
        assert_eq!(a.u.as_slice(), b.signals[0].1.as_slice(), "u at step {k}");
        assert_eq!(rt.state().as_slice(), gen.state().as_slice(), "z at {k}");
    };
    for k in 0..200 {
        step_both(&mut rt, &mut gen, k);
    }
    let (z, theta) = (gen.state(), gen.theta());
    assert!(theta.iter().any(|t| *t != 0.0), "Theta moved");
    let names = ["y_p", "z_p", "y_g", "command"];
    let mut refused = 0;
    for (input, len) in [s.l, s.ne, s.pg, s.nf].into_iter().enumerate() {
        for index in [0, len - 1] {
            for (bad, status) in [
                (f64::NAN, 1),
                (f64::INFINITY, 1),
                (f64::NEG_INFINITY, 1),
                (1e200, 2),
                (-f64::MAX, 2),
            ] {
                let (mut yp, mut zp, mut yg, mut cmd) = inputs(200);
                [&mut yp, &mut zp, &mut yg, &mut cmd][input][index] = bad;
                let r = gen.c.step(&yp, &zp, &yg, &cmd);
                assert_eq!(
                    (r.status, r.error_input, r.error_index),
                    (status, input as i32, index as i32),
                    "{}[{index}] = {bad}",
                    names[input]
                );
                let e = rt.step(&yp, &zp, &yg, &cmd).unwrap_err();
                assert_eq!(e.to_string(), c_driver::message(&r), "same refusal");
                assert_eq!((&r.z, &r.theta), (&z, &theta), "the state moved");
                refused += 1;
            }
        }
    }
    assert_eq!(refused, 40);
    assert_eq!(gen.c.step_null(), 5, "NULL y_p");
    for k in 200..400 {
        step_both(&mut rt, &mut gen, k);
    }
}

/// The C header is usable from C++ (PX4 and ArduPilot are C++): `extern "C"` linkage, and the
/// C99 source links into a C++ program that steps a controller (`$CXX`, else `c++`).
#[test]
fn the_c_header_links_into_cpp() {
    let (dir, files) = c_driver::generate("../../specs/b747.spec", "b747");
    let h = files.file_names().0;
    let obj = c_driver::object(&dir, &files, "-O2");
    let main = dir.join("main.cpp");
    std::fs::write(
        &main,
        format!(
            "#include \"{h}\"\nint main() {{\n    b747_longitudinal_controller c;\n    \
             b747_longitudinal_output o;\n    double y[1] = {{0.01}}, z[1] = {{0.01}}, g[1] = {{1.0}}, \
             cmd[1] = {{2.0}};\n    b747_longitudinal_init(&c);\n    \
             for (int k = 0; k < 10; ++k) {{\n        if (b747_longitudinal_step(&c, y, z, g, cmd, &o) != \
             B747_OK) {{\n            return 1;\n        }}\n    }}\n    return o.u[0] != 0.0 ? 0 : 2;\n}}\n"
        ),
    )
    .unwrap();
    let bin = dir.join("main-cpp");
    let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".into());
    let out = std::process::Command::new(&cxx)
        .args(["-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic"])
        .arg(format!("-I{}", dir.display()))
        .arg(&main)
        .arg(&obj)
        .args(["-lm", "-o"])
        .arg(&bin)
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C++ compiler `{cxx}`: {e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = std::process::Command::new(&bin).status().unwrap();
    assert!(run.success(), "the C++ program's step failed: {run}");
}

/// Issue 14, item 7: one outlier (`f64::MAX` in `y_p` or `y_g`, finite) used to be accepted by
/// both controllers and leave a state on which every later step failed until `reset()`. Both now
/// refuse it with the same error, keep their state, and go on exactly as before (and equal to
/// each other): the 747 longitudinal loop with the outer loop closed and adaptation on.
#[test]
fn an_outlier_is_refused_alike_and_latches_neither_controller() {
    let path = format!("{}/../../specs/b747.spec", env!("CARGO_MANIFEST_DIR"));
    let spec = hac_dsl::load(&path).unwrap();
    let sub = spec.subsystem("longitudinal").unwrap();
    let d = synth::synthesize_subsystem(sub).unwrap();
    let data = controller::controller_data(sub, &d, None).unwrap();
    let mut rt = Controller::new(data).unwrap();
    let mut gen = B747Long(Default::default());
    rt.set_outer_loop(true);
    gen.set_outer_loop(true);
    rt.set_adaptation(true);
    gen.set_adaptation(true);
    let signal = |k: usize| 0.01 * (k as f64 * 0.01).sin();
    let step_both = |rt: &mut Controller, gen: &mut B747Long, k: usize| {
        let (yp, zp, yg, cmd) = ([signal(k)], [signal(k)], [10.0 * signal(k)], [1.0]);
        let a = rt.step(&yp, &zp, &yg, &cmd).unwrap();
        let b = gen.step(&yp, &zp, &yg, &cmd).unwrap();
        assert_eq!(a.u.as_slice(), b.signals[0].1.as_slice(), "u at step {k}");
    };
    for k in 0..100 {
        step_both(&mut rt, &mut gen, k);
    }
    let (z, theta) = (rt.state().clone(), rt.theta().clone());
    let (gz, gtheta) = (gen.state(), gen.theta());
    for (yp, yg) in [(f64::MAX, 0.0), (0.0, f64::MAX), (-1e200, 0.0)] {
        let a = rt.step(&[yp], &[0.0], &[yg], &[1.0]).unwrap_err();
        let b = gen.step(&[yp], &[0.0], &[yg], &[1.0]).unwrap_err();
        assert_eq!(a.to_string(), b, "same refusal");
        assert!(b.contains("exceeds 1e150"), "{b}");
        assert_eq!((rt.state(), rt.theta()), (&z, &theta));
        assert_eq!((gen.state(), gen.theta()), (gz.clone(), gtheta.clone()));
    }
    for k in 100..200 {
        step_both(&mut rt, &mut gen, k);
    }
}
