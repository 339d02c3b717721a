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

use hac_dsl::spec::{AntiWindupChoice, ProjectionChoice, Saturation, Subsystem};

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
    /// Back-calculation of the integrators, set by [`anti_windup`] once the outer loop is
    /// designed.
    pub anti_windup: Option<AntiWindupDesign>,
}

/// Back-calculation anti-windup (K. J. Astrom and L. Rundqwist, ACC 1989): the withheld command
/// `h = u_cmd - u` drives the integrators back, `x_e' += -inner h` (and `x_em` alike),
/// `x_fm' += -outer h`.
///
/// The gains undo, with the time constant `T`, the part of the command each integrator makes:
/// `u_cmd` holds `K_e^T x_em` (`K_e`: the integrator rows of K_x), so `inner = pinv(K_e^T) / T`
/// makes `u_cmd` approach the limited `u` at the rate `1/T` through the integrators alone. The
/// outer integrators reach `u` through the inner one, `x_em' = r + ...` with `r = Kbar_f^T x_fm +
/// ...`: the `r` that would undo `h` over `T` is `pinv(K_e^T) h / T`, and
/// `outer = pinv(Kbar_f^T) pinv(K_e^T) / T^2` removes it over `T` again.
#[derive(Debug, Clone, PartialEq)]
pub struct AntiWindupDesign {
    /// The tracking time constant (s).
    pub time: f64,
    /// `anti_windup = auto`: `time` from the design.
    pub derived: bool,
    /// n_e x m.
    pub inner: crate::Mat,
    /// n_f x m (0 x m without an outer loop).
    pub outer: crate::Mat,
}

/// MIL-F-9490D's gain-margin guideline for flight control loops (6 dB each way), the bound of the
/// soft check when the spec declares no Lambda range.
pub const GUIDELINE_GAIN_MARGIN_DB: f64 = 6.0;

/// How far the input gain may move before the baseline goes unstable, against the uncertainty
/// the spec declares. Soft checks: the baseline is allowed to fail where adaptation must act
/// (the thesis argues every result that way), so neither is a theorem condition; but Theorem 2's
/// bound on the adaptive loop grows with `|theta*|^2 / Gamma`, and a whole loop that goes unstable
/// within a few percent of the nominal input gain diverges there in practice, adaptation on or
/// off (measured: the JSBSim 747 import at `X_D = auto`, 0.1 dB, loses its outer loop at
/// Lambda = 0.9 at every Gamma from 1e2 to 1e8). The loop is the whole hierarchical one when
/// there is an outer loop, else the CRM's output feedback; each input's loop-at-input gain
/// margin (the others nominal) is compared with the declared `[Lambda_min, Lambda_max]` when the
/// spec states `Lambda_min`, else with [`GUIDELINE_GAIN_MARGIN_DB`] each way.
pub fn gain_margin_checks(sub: &Subsystem, margins: &crate::Margins, cert: &mut Certificate) {
    let (loop_name, ms) = if margins.hierarchical.is_empty() {
        (
            "the inner loop (CRM output feedback)",
            &margins.output_feedback,
        )
    } else {
        ("the whole loop (outer loop closed)", &margins.hierarchical)
    };
    for mg in ms {
        let input = sub
            .inputs
            .get(mg.input)
            .map_or_else(|| mg.input.to_string(), |i| i.name.clone());
        let sign = sub.design.sign_lambda.get(mg.input).copied().unwrap_or(1.0);
        match sub.design.lambda_range {
            Some((lo, hi)) if sign > 0.0 => {
                cert.less(
                    format!("gain margin of {loop_name} at `{input}` below Lambda_min (dB)"),
                    "baseline robustness",
                    mg.gm_db.0,
                    20.0 * lo.log10(),
                    false,
                );
                cert.note(
                    "where it does not hold, the baseline is unstable at Lambda_min and only \
                     adaptation holds the loop there",
                );
                cert.greater(
                    format!("gain margin of {loop_name} at `{input}` above Lambda_max (dB)"),
                    "baseline robustness",
                    mg.gm_db.1,
                    20.0 * hi.log10(),
                    false,
                );
            }
            _ => {
                cert.at_least(
                    format!("gain margin of {loop_name} at `{input}`, smaller side (dB)"),
                    "MIL-F-9490D guideline",
                    (-mg.gm_db.0).min(mg.gm_db.1),
                    GUIDELINE_GAIN_MARGIN_DB,
                    false,
                );
                cert.note(
                    "a guideline, not a theorem; `Lambda_min` (and `Lambda_max`) in \
                     `uncertainty` compare with the declared range instead",
                );
            }
        }
    }
}

/// The anti-windup of the spec's `anti_windup` knob, from the baseline gain and, with an outer
/// loop, its forward-loop gain `Kbar`; `auto` takes the slowest time constant of the baseline
/// loop `A_m = A + B K_x^T` (the integral action's), never below two samples.
pub fn anti_windup(
    sub: &Subsystem,
    inner: &InnerDesign,
    reference_modes: &[nalgebra::Complex<f64>],
    k_bar: Option<&crate::Mat>,
    limited: bool,
) -> Result<Option<AntiWindupDesign>, SynthError> {
    let choice = sub.design.inner.anti_windup;
    if choice == AntiWindupChoice::Off {
        return Ok(None);
    }
    if !limited {
        return Err(SynthError::Knob {
            subsystem: sub.name.clone(),
            span: sub.name_span,
            message: "`anti_windup` acts on the command an actuator withholds, and no input of \
                      the subsystem has an `actuator` with limits"
                .into(),
        });
    }
    let dt = 1.0 / sub.design.rate_hz;
    let (time, derived) = match choice {
        AntiWindupChoice::Time(t) => (t, false),
        _ => {
            let slowest = reference_modes
                .iter()
                .map(|l| -l.re)
                .filter(|r| *r > 0.0)
                .fold(f64::INFINITY, f64::min);
            ((1.0 / slowest).max(2.0 * dt), true)
        }
    };
    let n = inner.k_x.nrows();
    let m = inner.k_x.ncols();
    let n_e = sub.dims().n_e;
    let k_e_t = inner.k_x.rows(n - n_e, n_e).transpose();
    // pseudo_inverse fails only for a negative tolerance.
    let pinv = |a: crate::Mat| {
        let (r, c) = (a.ncols(), a.nrows());
        let tol = 1e-12 * a.norm();
        a.pseudo_inverse(tol)
            .unwrap_or_else(|_| crate::Mat::zeros(r, c))
    };
    let p_e = pinv(k_e_t);
    let inner_gain = &p_e / time;
    let outer_gain = match k_bar {
        Some(kb) => {
            let nb = kb.nrows();
            let n_f = sub.dims().n_eg.unwrap_or(0);
            let p_f = pinv(kb.rows(nb - n_f, n_f).transpose());
            &p_f * &p_e / (time * time)
        }
        None => crate::Mat::zeros(0, m),
    };
    Ok(Some(AntiWindupDesign {
        time,
        derived,
        inner: inner_gain,
        outer: outer_gain,
    }))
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
        anti_windup: None,
    })
}
