//! The campaign's summary (`summary.json`): the failure rate with its confidence interval, the
//! samples inside and outside the certified set, the worst sample per metric and the nominal
//! flight. A function of the rows only, so one process and merged shards write the same bytes.

use serde::Serialize;

use super::rows::{Row, Status};
use super::Manifest;

#[derive(Serialize)]
pub struct Summary<'a> {
    pub manifest: &'a Manifest,
    /// Samples flown (all of them: a summary is written only when the campaign is whole).
    pub samples: usize,
    pub completed: usize,
    /// Completed but beyond a `fail` limit.
    pub failed: usize,
    pub diverged: usize,
    /// Could not be flown (not counted as failures of the controller, nor in the rate).
    pub errors: usize,
    /// (failed + diverged) / (samples - errors).
    pub failure_rate: f64,
    /// The Wilson score interval of the failure rate at 95 % confidence.
    pub failure_rate_95: [f64; 2],
    /// Samples whose uncertainty is in the certified set, and of those, how many failed.
    pub inside_certificate: Counted,
    pub outside_certificate: Counted,
    /// Physical uncertainties, which the certificate does not describe.
    pub not_judged: Counted,
    /// Per metric column, the largest value over the samples and the sample that made it.
    pub worst: Vec<Worst>,
    /// The earliest divergence, if any.
    pub first_divergence: Option<Divergence>,
    /// The scenario as written (nothing varied).
    pub nominal: Option<Nominal>,
}

#[derive(Serialize, Default)]
pub struct Counted {
    pub samples: usize,
    pub failures: usize,
}

#[derive(Serialize)]
pub struct Worst {
    pub metric: String,
    pub value: f64,
    pub sample: usize,
    /// The sample's varied quantities, by name (base units).
    pub at: Vec<(String, f64)>,
}

#[derive(Serialize)]
pub struct Divergence {
    pub sample: usize,
    pub t: f64,
    pub cause: String,
    pub at: Vec<(String, f64)>,
}

#[derive(Serialize)]
pub struct Nominal {
    pub status: &'static str,
    pub t_end: f64,
    pub cause: String,
    pub metrics: Vec<(String, f64)>,
}

/// The Wilson score interval for `k` successes in `n` trials at 95 % (z = 1.959964): unlike
/// the normal approximation it stays inside [0, 1] and is informative at k = 0.
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    // At k = 0 the lower end is 0 exactly (the formula leaves a rounding residue).
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    [lo, (centre + half).min(1.0)]
}

/// The summary of `rows` (samples in index order, and the nominal flight if flown) whose metric
/// columns are `metrics`.
pub fn summarise<'a>(
    manifest: &'a Manifest,
    metrics: &[String],
    rows: &[Row],
    nominal: Option<&Row>,
) -> Summary<'a> {
    let count = |s: Status| rows.iter().filter(|r| r.status == s).count();
    let (completed, failed, diverged, errors) = (
        count(Status::Completed),
        count(Status::Failed),
        count(Status::Diverged),
        count(Status::Error),
    );
    let judged = rows.len() - errors;
    let failures = failed + diverged;
    let mut inside = Counted::default();
    let mut outside = Counted::default();
    let mut not_judged = Counted::default();
    for r in rows.iter().filter(|r| r.status != Status::Error) {
        let c = if r.certificate == "inside" {
            &mut inside
        } else if r.certificate.starts_with("outside") {
            &mut outside
        } else {
            &mut not_judged
        };
        c.samples += 1;
        c.failures += usize::from(r.status.failure());
    }
    let at = |r: &Row| -> Vec<(String, f64)> {
        (manifest.vary.iter())
            .map(|v| v.name.clone())
            .zip(r.values.iter().copied())
            .collect()
    };
    let worst = (metrics.iter().enumerate())
        .filter_map(|(j, m)| {
            // The first of equal values: the order of the rows, not of the threads.
            let mut best: Option<&Row> = None;
            for r in rows.iter().filter(|r| r.metrics[j].is_finite()) {
                if best.is_none_or(|b| r.metrics[j] > b.metrics[j]) {
                    best = Some(r);
                }
            }
            let r = best?;
            Some(Worst {
                metric: m.clone(),
                value: r.metrics[j],
                sample: r.index.unwrap_or(0),
                at: at(r),
            })
        })
        .collect();
    let mut first: Option<&Row> = None;
    for r in rows.iter().filter(|r| r.status == Status::Diverged) {
        if first.is_none_or(|f| r.t_end < f.t_end) {
            first = Some(r);
        }
    }
    let first_divergence = first.map(|r| Divergence {
        sample: r.index.unwrap_or(0),
        t: r.t_end,
        cause: r.cause.clone(),
        at: at(r),
    });
    Summary {
        manifest,
        samples: rows.len(),
        completed,
        failed,
        diverged,
        errors,
        failure_rate: if judged == 0 {
            f64::NAN
        } else {
            failures as f64 / judged as f64
        },
        failure_rate_95: wilson(failures, judged),
        inside_certificate: inside,
        outside_certificate: outside,
        not_judged,
        worst,
        first_divergence,
        nominal: nominal.map(|r| Nominal {
            status: r.status.name(),
            t_end: r.t_end,
            cause: r.cause.clone(),
            metrics: metrics
                .iter()
                .cloned()
                .zip(r.metrics.iter().copied())
                .collect(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::wilson;

    /// The Wilson interval against values computed from its formula separately (Python, to
    /// 1e-5): 0 of 100 is [0, 0.036993], 10 of 100 is [0.055229, 0.174366].
    #[test]
    fn wilson_interval_matches_known_values() {
        let [lo, hi] = wilson(0, 100);
        assert!(lo == 0.0 && (hi - 0.036_993).abs() < 1e-5, "{lo} {hi}");
        let [lo, hi] = wilson(10, 100);
        assert!(
            (lo - 0.055_229).abs() < 1e-5 && (hi - 0.174_366).abs() < 1e-5,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 0), [0.0, 1.0]);
    }
}
