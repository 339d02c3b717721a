//! The check an `f32` target passes before it is written (issue 18 item 3: a design that cannot
//! reach the accuracy in `f32` is refused with the measured error, not emitted silently).
//!
//! The subsystem's `f32` law (the delta form, executed by `law::eval`, which computes the
//! generated `f32` controllers' numbers bit for bit) and the `f64` runtime controller each fly
//! their own copy of the design model (1.6): the outer loop closed where there is one, no
//! limiter, a unit step on every command entry at 0.5 s, `Lambda = 0.6 I` from 2.5 s, 10 s,
//! RK4 with `u` held; once with adaptation off and once on. The `f32` flight's `u` must stay
//! within [`LIMIT`] of the range of the runtime's `u`, entry by entry, and the `f32` controller
//! may not refuse a step. The adaptive flight is judged only when the `f64` flight itself stays
//! bounded (its peak `|u|` within [`BOUNDED`] times the non-adaptive flight's, no refusal): a
//! design whose adaptive loop runs away on the linear model (the GHV lateral loop's Gamma, "to
//! be tuned" in its spec) has no `f64` reference to compare with, and the header says so.

use hac_dsl::spec::Subsystem;
use hac_runtime::controller::Controller;
use hac_synth::SubsystemDesign;
use nalgebra::{DMatrix, DVector};

use super::EmitError;
use crate::bridge::controller::controller_data;
use crate::bridge::partition::{measure, rk4_sample};
use crate::law::eval::Eval;
use crate::law::Law;

/// The largest deviation of `u` from the `f64` runtime's, relative to its range.
pub const LIMIT: f64 = 1e-3;

/// The check flight's length (s).
const SECONDS: f64 = 10.0;

/// How much larger than the non-adaptive flight's the adaptive `f64` flight's peak `|u|` may be
/// for the adaptive flight to be judged.
pub const BOUNDED: f64 = 10.0;

/// What the check measured: the largest relative deviation of `u` with adaptation off, and
/// with it on when that flight was judged.
#[derive(Clone, Copy, Debug)]
pub struct Checked {
    pub fixed: f64,
    pub adaptive: Option<f64>,
}

/// Both check flights; a refusal or a deviation beyond [`LIMIT`] is the error.
pub(super) fn check(
    target: &'static str,
    sub: &Subsystem,
    d: &SubsystemDesign,
    law: &Law,
) -> Result<Checked, EmitError> {
    check_against(target, sub, d, law, LIMIT)
}

/// [`check`] with another limit (the test of the refusal).
pub(super) fn check_against(
    target: &'static str,
    sub: &Subsystem,
    d: &SubsystemDesign,
    law: &Law,
    limit: f64,
) -> Result<Checked, EmitError> {
    let fail = |message: String| EmitError::Render {
        target,
        message: format!("subsystem `{}`: {message}", sub.name),
    };
    let judge = |f: &Flight, what: &str| -> Result<f64, EmitError> {
        if let Some(why) = &f.f32_failed {
            return Err(fail(format!(
                "in single precision the {what} check flight {why}; use the f64 target"
            )));
        }
        if f.worst.is_nan() || f.worst > limit {
            let name = sub.inputs.get(f.input).map_or("?", |s| s.name.as_str());
            return Err(fail(format!(
                "in single precision u[`{name}`] deviates from the f64 runtime by {:.3e} of its \
                 range (limit {limit:e}) over the {SECONDS} s {what} closed-loop check flight on \
                 the design model (unit steps on every command, Lambda = 0.6 I from {} s); use \
                 the f64 target",
                f.worst,
                SECONDS / 4.0
            )));
        }
        Ok(f.worst)
    };
    let still = fly(sub, d, law, false).map_err(fail)?;
    if still.f64_failed {
        return Err(fail(
            "the f64 runtime itself does not complete the non-adaptive check flight".into(),
        ));
    }
    let fixed = judge(&still, "non-adaptive")?;
    let moving = fly(sub, d, law, true).map_err(fail)?;
    let bounded = !moving.f64_failed && moving.peak <= BOUNDED * still.peak;
    let adaptive = if bounded {
        Some(judge(&moving, "adaptive")?)
    } else {
        None
    };
    Ok(Checked { fixed, adaptive })
}

/// What one check flight measured.
struct Flight {
    /// The largest relative deviation of `u` and the input it was at.
    worst: f64,
    input: usize,
    /// The `f64` flight's peak `|u|`.
    peak: f64,
    /// The `f64` runtime refused a step, or its plant diverged.
    f64_failed: bool,
    /// The `f32` controller refused a step or its plant diverged (why).
    f32_failed: Option<String>,
}

/// One check flight, adaptation `adaptation`; stops at the first failure of either side.
fn fly(
    sub: &Subsystem,
    d: &SubsystemDesign,
    law: &Law,
    adaptation: bool,
) -> Result<Flight, String> {
    let data = controller_data(sub, d, None).map_err(|e| e.to_string())?;
    let mut rt = Controller::new(data).map_err(|e| e.to_string())?;
    let mut ev = Eval::<f32>::new(law);
    rt.set_adaptation(adaptation);
    ev.adaptation = adaptation;
    let pl = &sub.plant;
    let (np, m) = (pl.b_p.nrows(), pl.b_p.ncols());
    let ng = pl.outer.as_ref().map_or(0, |o| o.a_g.nrows());
    let dt = law.dt;
    let steps = (SECONDS / dt).round() as usize;
    let (mut xa, mut xb) = (DVector::zeros(np + ng), DVector::zeros(np + ng));
    let mut lambda = DMatrix::<f64>::identity(m, m);
    let psi = DMatrix::<f64>::zeros(np, m);
    // Per input: the largest deviation and the runtime's min and max.
    let mut stats = vec![(0.0f64, f64::INFINITY, f64::NEG_INFINITY); m];
    let nc = law.sizes.nc;
    let mut out = Flight {
        worst: 0.0,
        input: 0,
        peak: 0.0,
        f64_failed: false,
        f32_failed: None,
    };
    for k in 0..steps {
        let t = k as f64 * dt;
        if k == steps / 4 {
            lambda *= 0.6;
        }
        let c = if t < 0.5 { 0.0 } else { 1.0 };
        let cmd = vec![c; rt.command_len()];
        let (y, z, yg) = measure(sub, &xa);
        let Ok(a) = rt.step(y.as_slice(), z.as_slice(), yg.as_slice(), &cmd) else {
            out.f64_failed = true;
            break;
        };
        let (y, z, yg) = measure(sub, &xb);
        let f = |v: &DVector<f64>| v.iter().map(|x| *x as f32).collect::<Vec<f32>>();
        let mut cmd32 = vec![c as f32; rt.command_len()];
        cmd32.resize(nc.max(cmd32.len()), 0.0);
        let b = match ev.step(&f(&y), &f(&z), &f(&yg), &cmd32) {
            Ok(b) => b,
            Err(e) => {
                out.f32_failed = Some(format!("was refused at {t} s ({e:?})"));
                break;
            }
        };
        for (j, s) in stats.iter_mut().enumerate() {
            let (ua, ub) = (a.u[j], f64::from(b.u[j]));
            s.0 = s.0.max((ua - ub).abs());
            s.1 = s.1.min(ua);
            s.2 = s.2.max(ua);
            out.peak = out.peak.max(ua.abs());
        }
        let ub = DVector::from_iterator(m, b.u.iter().map(|x| f64::from(*x)));
        rk4_sample(&mut xa, sub, &lambda, &psi, &a.u, dt, true);
        rk4_sample(&mut xb, sub, &lambda, &psi, &ub, dt, true);
        if !xa.iter().all(|v| v.is_finite()) {
            out.f64_failed = true;
            break;
        }
        if !xb.iter().all(|v| v.is_finite()) {
            out.f32_failed = Some(format!("diverged at {t} s"));
            break;
        }
    }
    for (j, (dev, lo, hi)) in stats.iter().enumerate() {
        let range = hi - lo;
        let rel = dev / range;
        // A NaN deviation is kept (and then refused): it is the worst.
        if range > 0.0 && !out.worst.is_nan() && (rel.is_nan() || rel > out.worst) {
            out.worst = rel;
            out.input = j;
        }
    }
    Ok(out)
}
