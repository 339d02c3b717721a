//! The single-precision law on the spec's own scenarios (issue 18 item 3).
//!
//! `hac gen`'s built-in check (`hac_codegen::emit::precision`) flies each subsystem alone on its
//! design model. This flies the spec's scenarios as `hac sim` does, nonlinear vehicles included,
//! twice: with the `f64` runtime controllers and with the `f32` law standing in for them
//! (`hac_codegen::law::stand_in`, the generated `f32` controllers' numbers bit for bit), and
//! compares the two flights' `u`. `hac gen` reports it for the `f32` targets.

use hac_codegen::law::stand_in::{f32_laws, StandIn};
use hac_codegen::law::Law;
use hac_dsl::spec::{Scenario, Spec};
use hac_synth::Design;

use crate::sim::{fly, fly_with, Flight, FlyError};

/// The accuracy issue 18 asks of the `f32` controllers: `u` within this fraction of the range
/// the `f64` flight's `u` spans.
pub const LIMIT: f64 = 1e-3;

/// One scenario flown in both precisions.
#[derive(Clone, Debug)]
pub struct Compared {
    pub scenario: String,
    /// The two flights' verdicts (`Flight::verdict`).
    pub f64_verdict: String,
    pub f32_verdict: String,
    /// Both flights completed, or both diverged, and both as the scenario expects.
    pub same_verdict: bool,
    /// The largest deviation of the `f32` flight's `u` from the `f64` flight's over the
    /// samples both flew, relative to the `f64` flight's range of that input, and its column.
    pub worst: f64,
    pub column: String,
}

impl Compared {
    /// Within [`LIMIT`] and with the same verdict.
    pub fn within(&self) -> bool {
        self.same_verdict && self.worst <= LIMIT
    }
}

/// The `f32` laws of every subsystem of `spec` (as the `f32` targets write them).
pub fn laws(spec: &Spec, design: &Design) -> Result<Vec<Law>, String> {
    f32_laws(spec, &design.subsystems).map_err(|e| e.to_string())
}

/// Scenario `sc` flown with the `f64` runtime and with the `f32` `laws` (from [`laws`]).
pub fn compare(
    spec: &Spec,
    design: &Design,
    laws: &[Law],
    sc: &Scenario,
) -> Result<Compared, FlyError> {
    let a = fly(spec, design, sc, 1)?;
    let mut stand_in = StandIn::<f32>::new(laws, spec, sc)
        .map_err(|e| FlyError::Nonlinear(sc.name.clone(), e.to_string()))?;
    let b = fly_with(spec, design, sc, 1, &mut stand_in)?;
    Ok(judge(&a, &b))
}

/// The warning for the scenarios of `compared` that miss [`LIMIT`] or change their verdict,
/// naming them; `None` when every one is within.
pub fn warning(compared: &[Compared]) -> Option<String> {
    let missed: Vec<&str> = compared
        .iter()
        .filter(|c| !c.within())
        .map(|c| c.scenario.as_str())
        .collect();
    (!missed.is_empty()).then(|| {
        format!(
            "in single precision {} of the {} scenarios flown miss {LIMIT:e} of u's range or \
             change their verdict ({}): the f32 controllers fly these differently from the f64 \
             ones",
            missed.len(),
            compared.len(),
            missed.join(", ")
        )
    })
}

/// The `f64` flight `a` and the `f32` flight `b` of one scenario, compared.
pub fn judge(a: &Flight, b: &Flight) -> Compared {
    let (worst, column) = deviation(a, b);
    Compared {
        scenario: a.name.clone(),
        same_verdict: a.outcome.completed == b.outcome.completed
            && a.as_expected() == b.as_expected(),
        f64_verdict: a.verdict(),
        f32_verdict: b.verdict(),
        worst,
        column,
    }
}

/// The largest relative deviation of `b`'s `u_` columns from `a`'s, with the column: over the
/// samples both flew, relative to `a`'s range of the column (a constant column is skipped: it
/// has no range to compare with). NaN is the worst.
pub fn deviation(a: &Flight, b: &Flight) -> (f64, String) {
    let mut worst = (0.0f64, String::new());
    for c in a.trace.columns.iter().filter(|c| c.name.starts_with("u_")) {
        let (Some(ua), Some(ub)) = (a.trace.column(&c.name), b.trace.column(&c.name)) else {
            continue;
        };
        let n = ua.len().min(ub.len());
        let (lo, hi) = ua[..n]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(*v), h.max(*v))
            });
        let range = hi - lo;
        if range.is_nan() || range <= 0.0 {
            continue;
        }
        let dev = ua[..n]
            .iter()
            .zip(&ub[..n])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f64, |m, d| {
                if m.is_nan() || d.is_nan() {
                    f64::NAN
                } else {
                    m.max(d)
                }
            })
            / range;
        if !worst.0.is_nan() && (dev.is_nan() || dev > worst.0) {
            worst = (dev, c.name.clone());
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    fn compared(name: &str, worst: f64, same_verdict: bool) -> Compared {
        Compared {
            scenario: name.into(),
            f64_verdict: "completed".into(),
            f32_verdict: "completed".into(),
            same_verdict,
            worst,
            column: "u_elevator".into(),
        }
    }

    /// No shipped scenario misses since the wide error integral and Theta's carry
    /// (tests/f32_flights.rs), so the warning is checked here on made-up comparisons: a
    /// deviation beyond the limit, NaN (a flight that left the finite numbers) and a changed
    /// verdict are each named; within the limit, nothing is said.
    #[test]
    fn the_warning_names_every_scenario_that_misses() {
        assert_eq!(warning(&[compared("a", LIMIT, true)]), None);
        let w = warning(&[
            compared("a", 1e-4, true),
            compared("b", 2.0 * LIMIT, true),
            compared("c", f64::NAN, true),
            compared("d", 0.0, false),
        ])
        .unwrap();
        assert!(
            w.starts_with("in single precision 3 of the 4 scenarios flown miss 1e-3")
                && w.contains("(b, c, d)"),
            "{w}"
        );
    }
}
