//! The robust additions to the adaptive law (issue 16): the output limiter from the spec's
//! actuators, the saturation handling, and the projection of Theta with its bound.
//!
//! The projection keeps each column `theta_j` of Theta (the gains of input j) within
//! `|theta_j| <= radius_j`, and the Lyapunov argument of Theorem 2 survives it only when the ideal
//! `theta*_j` lies in the smaller set where the projection does not act,
//! `|theta*_j| <= bound_j = radius_j / sqrt(1 + eps)` (docs/robust-adaptation.md). By the matching
//! condition (Remark 3, with the Lambda^-1 on Psi that the printed formula drops),
//! `Theta* = K_x (Lambda^-1 - I) - Psi Lambda^-1`, so for diagonal Lambda with
//! `|lambda_j| in [Lambda_min, Lambda_max]` of known sign and `||Psi||_2 < Psi_max`:
//! ```text
//! |theta*_j| <= |k_j| max_{|lambda| in range} |sgn_j / |lambda| - 1| + Psi_max / Lambda_min
//! ```
//! (`|psi_j| <= ||Psi||_2`). `projection = auto` takes this bound; a given bound is checked
//! against it (hard) when the spec states `Lambda_min`.

use hac_dsl::spec::{ProjectionChoice, Saturation, Subsystem};

use super::certificate::Certificate;
use super::error::SynthError;
use super::inner::InnerDesign;

/// One input's output limiter, about trim.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputLimit {
    pub min: f64,
    pub max: f64,
    pub rate: f64,
}

/// The projection of Theta, per column (input).
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectionDesign {
    /// The set the ideal `theta*_j` must lie in: `|theta*_j| <= bound_j` (the projection does not
    /// act there).
    pub bound: Vec<f64>,
    /// The radius Theta never leaves: `bound_j sqrt(1 + tolerance)`.
    pub radius: Vec<f64>,
    pub tolerance: f64,
    /// The bound on `|theta*_j|` implied by the uncertainty set, when the spec gives
    /// `Lambda_min`.
    pub theta_star: Option<Vec<f64>>,
    /// `projection = auto`: `bound = theta_star`.
    pub derived: bool,
}

/// The robust law of one subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustDesign {
    /// One per input when any input is limited; empty otherwise (no output limiter).
    pub limits: Vec<OutputLimit>,
    pub saturation: Saturation,
    pub projection: Option<ProjectionDesign>,
}

/// The bound on `|theta*_j|` per input from the uncertainty set (module docs), or `None` without
/// `Lambda_min`.
pub fn theta_star_bound(sub: &Subsystem, inner: &InnerDesign) -> Option<Vec<f64>> {
    let (lo, hi) = sub.design.lambda_range?;
    let psi = sub.design.psi_max;
    Some(
        sub.design
            .sign_lambda
            .iter()
            .enumerate()
            .map(|(j, &s)| {
                // |s / |lambda| - 1| is convex in |lambda| > 0: its maximum is at an end.
                let c = (s / lo - 1.0).abs().max((s / hi - 1.0).abs());
                inner.k_x.column(j).norm() * c + psi / lo
            })
            .collect(),
    )
}

/// The robust law from the spec, with its certificate checks.
pub fn design(
    sub: &Subsystem,
    inner: &InnerDesign,
    cert: &mut Certificate,
) -> Result<RobustDesign, SynthError> {
    let knob = |message: String| SynthError::Knob {
        subsystem: sub.name.clone(),
        span: sub.name_span,
        message,
    };
    let limited = sub.actuators.iter().any(|a| a.is_limited());
    let limits = if limited {
        sub.actuators
            .iter()
            .map(|a| OutputLimit {
                min: a.min,
                max: a.max,
                rate: a.rate,
            })
            .collect()
    } else {
        Vec::new()
    };
    for (a, lm) in sub.actuators.iter().zip(&limits) {
        cert.less(
            format!("output limits of `{}` contain the trim (min < 0)", a.input),
            "issue 16",
            lm.min,
            0.0,
            true,
        );
        cert.greater(
            format!("output limits of `{}` contain the trim (max > 0)", a.input),
            "issue 16",
            lm.max,
            0.0,
            true,
        );
        cert.greater(
            format!("rate limit of `{}`", a.input),
            "issue 16",
            lm.rate,
            0.0,
            true,
        );
    }
    let saturation = sub.design.inner.saturation;
    if saturation != Saturation::Ignore && !limited {
        return Err(knob(format!(
            "`saturation = {}` acts when an actuator limits the command, and no input of the \
             subsystem has an `actuator` with limits",
            saturation.word()
        )));
    }
    let m = sub.inputs.len();
    let eps = sub.design.inner.projection_tolerance;
    let theta_star = theta_star_bound(sub, inner);
    let projection = match &sub.design.inner.projection {
        ProjectionChoice::Off => None,
        ProjectionChoice::Auto => {
            let Some(ts) = theta_star.clone() else {
                return Err(knob(
                    "`projection = auto` bounds ||Theta*|| with Psi_max and Lambda_min: add \
                     `Lambda_min = ...` to `uncertainty`"
                        .into(),
                ));
            };
            Some((ts, true))
        }
        ProjectionChoice::Given(b) => {
            if b.len() != m {
                return Err(knob(format!(
                    "`projection` gives {} bounds for {m} inputs",
                    b.len()
                )));
            }
            Some((b.clone(), false))
        }
    };
    let projection = projection.map(|(bound, derived)| {
        let radius: Vec<f64> = bound.iter().map(|b| b * (1.0 + eps).sqrt()).collect();
        for (j, b) in bound.iter().enumerate() {
            let input = &sub.inputs[j].name;
            match &theta_star {
                Some(ts) => {
                    cert.at_least(
                        format!("projection bound of `{input}` covers |theta*_{j}|"),
                        "Remark 3, L&W ch. 11",
                        *b,
                        ts[j],
                        true,
                    );
                    cert.note(format!(
                        "|theta*| <= |k_j| max|1/lambda - 1| + Psi_max / Lambda_min = {:.6e}; \
                         Theta stays within {:.6e}",
                        ts[j], radius[j]
                    ));
                }
                None => {
                    cert.greater(
                        format!("projection bound of `{input}`"),
                        "L&W ch. 11",
                        *b,
                        0.0,
                        true,
                    );
                    cert.note(
                        "not checked against |theta*|: give `Lambda_min` in `uncertainty` to \
                         bound it",
                    );
                }
            }
        }
        ProjectionDesign {
            bound,
            radius,
            tolerance: eps,
            theta_star: theta_star.clone(),
            derived,
        }
    });
    Ok(RobustDesign {
        limits,
        saturation,
        projection,
    })
}
