//! A certified design as the runtime's controller data: the one-way bridge from synthesis to the
//! generic runtime (the runtime knows nothing of synthesis).

use hac_dsl::spec::Saturation as SpecSaturation;
use hac_dsl::spec::{StateRef, Subsystem};
use hac_runtime::controller::{
    AntiWindup, Bounds, ControllerData, DataError, InnerLoop, InputLimit, Limit, Limiter,
    OuterLoop, Projection, Ranges, Robust, Saturation,
};
use nalgebra::DVector;

use hac_synth::SubsystemDesign;

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("subsystem `{subsystem}` has no limiter `{limiter}`")]
    NoLimiter { subsystem: String, limiter: String },
    #[error(transparent)]
    Data(#[from] DataError),
}

/// Controller data for one subsystem at the spec's sample rate, with the named limiter, if any.
pub fn controller_data(
    sub: &Subsystem,
    d: &SubsystemDesign,
    limiter: Option<&str>,
) -> Result<ControllerData, BridgeError> {
    let i = &d.inner;
    let inner = InnerLoop {
        a: d.plant.a.clone(),
        b: d.plant.b.clone(),
        c: d.plant.c.clone(),
        b_cmd: d.plant.b_cmd.clone(),
        k_x: i.k_x.clone(),
        l: i.l.clone(),
        s1: i.s1.clone(),
        gamma: i.gamma.clone(),
        sign_lambda: DVector::from_vec(sub.design.sign_lambda.clone()),
    };
    let outer = d.outer.as_ref().map(|o| OuterLoop {
        b_d: o.b_d.clone(),
        b_g: o.b_g.clone(),
        a_g: o.a_g.clone(),
        c_g: o.c_g.clone(),
        c_gz: o.c_gz.clone(),
        l_g: o.l_g.clone(),
        l_y: o.l_y.clone(),
        s_g: o.s_g.clone(),
        k_bar: o.forward.k_bar.clone(),
    });
    let lim = match limiter {
        None => None,
        Some(name) => {
            let found = sub
                .limiter(name)
                .zip(d.limiters.iter().find(|(n, _)| n == name));
            let Some((spec_lim, (_, ld))) = found else {
                return Err(BridgeError::NoLimiter {
                    subsystem: sub.name.clone(),
                    limiter: name.to_string(),
                });
            };
            let n = d.plant.a.nrows();
            Some(Limiter {
                k_lim: ld.k_lim.clone(),
                k_r: ld.k_r.clone(),
                limits: spec_lim
                    .limits
                    .iter()
                    .map(|ls| Limit {
                        index: match ls.index {
                            StateRef::Inner(k) => k,
                            StateRef::Outer(k) => n + k,
                        },
                        inside: ls.inside,
                        outside: ls.outside,
                    })
                    .collect(),
            })
        }
    };
    let r = &d.robust;
    let robust = Robust {
        limits: r
            .limits
            .iter()
            .map(|l| InputLimit {
                min: l.min,
                max: l.max,
                rate: l.rate,
            })
            .collect(),
        saturation: match r.saturation {
            SpecSaturation::Ignore => Saturation::Ignore,
            SpecSaturation::Freeze => Saturation::Freeze,
            SpecSaturation::Hedge => Saturation::Hedge,
        },
        projection: r.projection.as_ref().map(|p| Projection {
            radius: DVector::from_vec(p.radius.clone()),
            tolerance: p.tolerance,
        }),
        anti_windup: r.anti_windup.as_ref().map(|a| AntiWindup {
            inner: a.inner.clone(),
            outer: a.outer.clone(),
        }),
    };
    let ranges = Ranges {
        y_p: Bounds::from_pairs(&sub.ranges(&sub.measured)),
        z_p: Bounds::from_pairs(&sub.ranges(&sub.regulated)),
        y_g: Bounds::from_pairs(&sub.ranges(&sub.outer_measured)),
    };
    Ok(
        ControllerData::new(1.0 / sub.design.rate_hz, inner, outer, lim)?
            .with_robust(robust)?
            .with_ranges(ranges)?,
    )
}
