//! The worst-case search after the sampling (`search = N` evaluations): from the sample with the
//! largest tracking error that did not diverge, a coordinate (compass) search over the box of
//! the varied quantities for the values that make the error largest, keeping to the certified
//! set where the certificate describes the uncertainty. Each round tries a step up and down in
//! every coordinate (flown in parallel, chosen in a fixed order, so the result does not depend
//! on the threads), moves to the best that improves, and halves the steps when none does. A
//! flight that diverges ends the search: the boundary is found.
//!
//! The compass search is the simplest of the direct-search methods whose convergence to a
//! stationary point is proved for smooth objectives (Kolda, Lewis and Torczon, "Optimization by
//! direct search", SIAM Review 45(3), 2003, Sec. 3); a tracking error over a flight is not
//! smooth everywhere, so what it finds is a local worst case, reported as that.

use rayon::prelude::*;
use serde::Serialize;

use super::rows::{Row, Status};
use super::{plan, Judge};

/// What the search found.
#[derive(Clone, Debug, Serialize)]
pub struct Found {
    /// The metric maximised (the first: rms of the first tracked output); a flight that
    /// diverges counts as the largest, whatever its value up to then.
    pub metric: String,
    pub start_sample: usize,
    pub start_value: f64,
    pub value: f64,
    pub evaluations: usize,
    /// The varied quantities (base units).
    pub at: Vec<(String, f64)>,
    /// How the worst case's flight ended.
    pub outcome: String,
}

/// The search from the rows of a whole campaign; `None` when no sample qualifies as a start
/// (every one diverged or could not fly) or the campaign asks for none.
pub(super) fn search(judge: &Judge, rows: &[Row], metric: &str) -> Option<(Found, Vec<f64>)> {
    let c = judge.c;
    let budget = c.search;
    if budget == 0 || c.vary.is_empty() {
        return None;
    }
    let start = rows
        .iter()
        .filter(|r| r.index.is_some())
        .filter(|r| matches!(r.status, Status::Completed | Status::Failed))
        .filter(|r| !r.certificate.starts_with("outside"))
        .filter(|r| r.metrics.first().is_some_and(|v| v.is_finite()))
        .fold(None::<&Row>, |b, r| match b {
            Some(b) if b.metrics[0] >= r.metrics[0] => Some(b),
            _ => Some(r),
        })?;
    let bounds: Vec<(f64, f64)> = c.vary.iter().map(|v| v.dist.range()).collect();
    // The value of a point: its metric, infinite if it diverged; outside the certified set
    // (where the certificate speaks) it is not a candidate.
    // (score, the metric, how the flight ended).
    let eval = |x: &[f64]| -> Option<(f64, f64, String)> {
        let sc = plan::scenario(judge.spec, c, x);
        if matches!(plan::certified(judge.spec, &sc), Some(Err(_))) {
            return None;
        }
        let (row, _) = judge.evaluate(&sc, None, x.to_vec());
        match row.status {
            Status::Diverged => Some((
                f64::INFINITY,
                row.metrics[0],
                format!("diverged at {} s: {}", row.t_end, row.cause),
            )),
            Status::Error => None,
            s => Some((row.metrics[0], row.metrics[0], s.name().to_string())),
        }
    };
    let mut x = start.values.clone();
    let mut best = (
        start.metrics[0],
        start.metrics[0],
        start.status.name().to_string(),
    );
    let mut step: Vec<f64> = bounds.iter().map(|(lo, hi)| 0.25 * (hi - lo)).collect();
    let mut evaluations = 0;
    while evaluations < budget && best.0.is_finite() {
        let mut candidates: Vec<Vec<f64>> = Vec::new();
        for k in 0..x.len() {
            for s in [1.0, -1.0] {
                let mut y = x.clone();
                y[k] = (y[k] + s * step[k]).clamp(bounds[k].0, bounds[k].1);
                if y[k] != x[k] {
                    candidates.push(y);
                }
            }
        }
        candidates.truncate(budget - evaluations);
        if candidates.is_empty() {
            break;
        }
        evaluations += candidates.len();
        let values: Vec<Option<(f64, f64, String)>> =
            candidates.par_iter().map(|y| eval(y)).collect();
        let mut moved = false;
        for (y, v) in candidates.iter().zip(values) {
            if let Some(v) = v.filter(|v| v.0 > best.0) {
                (x, best) = (y.clone(), v);
                moved = true;
            }
        }
        if !moved {
            for s in &mut step {
                *s *= 0.5;
            }
            if step
                .iter()
                .zip(&bounds)
                .all(|(s, (lo, hi))| *s < 1e-4 * (hi - lo))
            {
                break;
            }
        }
    }
    let names = c.vary.iter().map(|v| v.name.clone());
    Some((
        Found {
            metric: metric.to_string(),
            start_sample: start.index.unwrap_or(0),
            start_value: start.metrics[0],
            value: best.1,
            evaluations,
            at: names.zip(x.iter().copied()).collect(),
            outcome: best.2,
        },
        x,
    ))
}
