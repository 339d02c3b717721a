//! Issue 14 item 3, "cost without bound": `hac run` kept every sample of every scenario in memory
//! whatever `--every` said (1.08 GB for a 1e5 s scenario). It now streams each row to the CSV,
//! the metrics and the figure as it is made ([`hac::sim::fly_streamed`]). These tests hold the
//! streamed path to the kept-trace path ([`hac::sim::fly`]) it replaces: the same CSV bytes, the
//! same metrics to the bit, the same figure data, and memory bounded by a stated constant.

mod common;

use hac::dsl::spec::Scenario;
use hac::figure::{Figure, BUCKETS};
use hac::metrics::Metrics;
use hac::record::RETAINED_VALUES_PER_COLUMN;
use hac::runtime::sim::Trace;
use hac::sim::{fly, fly_streamed, Flown, Streams};

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("hac-streaming-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn streamed(
    spec: &hac::dsl::spec::Spec,
    design: &hac::synth::Design,
    sc: &Scenario,
    every: usize,
    csv: Option<(&std::path::Path, usize)>,
) -> Flown {
    let streams = Streams {
        every,
        csv,
        metrics: true,
        figure: true,
        quiet: false,
    };
    fly_streamed(spec, design, sc, &streams).expect("scenario flies")
}

/// The metrics as `report.rs` computed them from a kept trace before they were streamed, copied
/// unchanged: the reference the streamed numbers must equal.
fn batch_metrics(trace: &Trace) -> Metrics {
    let w = trace.columns.len();
    let rows = trace.rows();
    let t = trace.column("t").unwrap_or_default();
    let t_end = t.last().copied().unwrap_or(0.0);
    let t_late =
        t.first().copied().unwrap_or(0.0) + 0.8 * (t_end - t.first().copied().unwrap_or(0.0));
    let unit = |j: usize| trace.columns[j].unit.clone().unwrap_or_default();
    let mut tracking = Vec::new();
    for (cmd, out) in &trace.tracks {
        let (Some(jc), Some(jo)) = (trace.index(cmd), trace.index(out)) else {
            continue;
        };
        let s = trace.columns[jo].per_base;
        let (mut all, mut n_all, mut late, mut n_late) = (0.0, 0usize, 0.0, 0usize);
        for (i, r) in trace.data.chunks_exact(w).enumerate() {
            let e = (r[jo] - r[jc]) * s;
            all += e * e;
            n_all += 1;
            if t[i] >= t_late {
                late += e * e;
                n_late += 1;
            }
        }
        let rms = |s: f64, n: usize| {
            if n == 0 {
                f64::NAN
            } else {
                (s / n as f64).sqrt()
            }
        };
        tracking.push((out.clone(), unit(jo), rms(all, n_all), rms(late, n_late)));
    }
    let mut peaks = Vec::new();
    for (j, c) in trace.columns.iter().enumerate().skip(1) {
        if trace.derived.contains(&c.name) {
            continue;
        }
        let p = trace
            .data
            .chunks_exact(w)
            .map(|r| (r[j] * c.per_base).abs())
            .fold(0.0, f64::max);
        peaks.push((c.name.clone(), unit(j), p));
    }
    let limiter = trace
        .gamma_columns
        .iter()
        .filter_map(|name| trace.index(name).map(|j| (name, j)))
        .map(|(name, j)| {
            let g: Vec<f64> = trace.data.chunks_exact(w).map(|r| r[j]).collect();
            let active = g.iter().filter(|&&x| x > 0.0).count();
            (
                name.clone(),
                active as f64 / rows.max(1) as f64,
                g.iter().copied().fold(0.0, f64::max),
            )
        })
        .collect();
    let mut limited = Vec::new();
    for (reference, state) in &trace.references {
        let (Some(jr), Some(js)) = (trace.index(reference), trace.index(state)) else {
            continue;
        };
        let Some(band) = trace.bands.iter().find(|b| &b.column == state) else {
            continue;
        };
        let s = trace.columns[js].per_base;
        let peak = |j: usize| {
            trace
                .data
                .chunks_exact(w)
                .map(|r| ((r[j] - band.centre) * s).abs())
                .fold(0.0, f64::max)
        };
        limited.push((
            state.clone(),
            unit(js),
            band.outside * s,
            peak(jr),
            peak(js),
        ));
    }
    Metrics {
        tracking,
        peaks,
        limiter,
        limited,
    }
}

/// Every number of `a` and `b`, bit for bit (so that NaN equals NaN and 0 is not -0).
fn assert_same(a: &Metrics, b: &Metrics, what: &str) {
    let bits = |m: &Metrics| -> Vec<(String, u64)> {
        let mut v = Vec::new();
        for (n, u, all, late) in &m.tracking {
            v.push((format!("tracking {n} [{u}] all"), all.to_bits()));
            v.push((format!("tracking {n} [{u}] late"), late.to_bits()));
        }
        for (n, u, p) in &m.peaks {
            v.push((format!("peak {n} [{u}]"), p.to_bits()));
        }
        for (n, frac, max) in &m.limiter {
            v.push((format!("limiter {n} active"), frac.to_bits()));
            v.push((format!("limiter {n} max"), max.to_bits()));
        }
        for (n, u, edge, r, p) in &m.limited {
            v.push((format!("limited {n} [{u}] edge"), edge.to_bits()));
            v.push((format!("limited {n} reference"), r.to_bits()));
            v.push((format!("limited {n} plant"), p.to_bits()));
        }
        v
    };
    let (x, y) = (bits(a), bits(b));
    assert_eq!(x.len(), y.len(), "{what}: {a:?} vs {b:?}");
    for (p, q) in x.iter().zip(&y) {
        assert_eq!(
            p,
            q,
            "{what}: {} = {} vs {}",
            p.0,
            f64::from_bits(p.1),
            f64::from_bits(q.1)
        );
    }
}

/// The metrics folded while a scenario flies equal the batch computation over its kept trace, on
/// shipped scenarios with every kind of metric: tracking, a limiter and a limited state
/// (`outer_limited`), and a flight that diverges (`inner_coupled`), whose late window is only
/// known at its end and is summed by flying it again.
#[test]
fn online_metrics_equal_the_kept_trace_metrics() {
    let (spec, design) = common::load("pendulum.spec");
    for name in ["outer_limited", "inner_coupled", "inner"] {
        let sc = spec.scenario(name).unwrap();
        let kept = fly(&spec, &design, sc, 1).unwrap();
        let want = batch_metrics(&kept.trace);
        let got = streamed(&spec, &design, sc, 1, None);
        assert_eq!(got.outcome, kept.outcome, "{name}");
        assert_eq!(got.rows, kept.trace.rows(), "{name}");
        let m = got.metrics.as_ref().unwrap();
        assert_same(m, &want, name);
        assert_same(&hac::report::metrics(&kept.trace), &want, name);
        // The shipped scenarios do exercise what the comparison is for.
        assert!(!m.tracking.is_empty() && m.tracking.iter().all(|t| t.3.is_finite()));
        if name == "outer_limited" {
            assert!(!m.limiter.is_empty() && m.limiter[0].1 > 0.0, "{m:?}");
            assert!(!m.limited.is_empty(), "{m:?}");
        }
        if name == "inner_coupled" {
            let t = got.outcome.diverged_at.expect("inner_coupled diverges");
            assert!(
                t < 0.8 * sc.duration,
                "diverged at {t}: late window not replayed"
            );
        }
    }
}

/// The CSV streamed while a scenario flies is byte for byte the kept trace's, for `hac run`'s
/// recording (every sample, every `k`-th written) and `hac sim`'s (every `k`-th sample
/// recorded), on a completed and on a diverged flight.
#[test]
fn streamed_csv_is_byte_identical_to_the_kept_trace() {
    let (spec, design) = common::load("pendulum.spec");
    let dir = scratch("csv");
    for name in ["outer_limited", "inner_coupled"] {
        let sc = spec.scenario(name).unwrap();
        let full = fly(&spec, &design, sc, 1).unwrap();
        for k in [1, 7, 1000] {
            let got = streamed(&spec, &design, sc, 1, Some((&dir, k)));
            let mut want = Vec::new();
            full.trace.write_csv_every(&mut want, k).unwrap();
            let (path, rows) = got.csv.clone().unwrap();
            let bytes = std::fs::read(&path).unwrap();
            assert!(
                bytes == want,
                "{name}, hac run --every {k}: the CSVs differ"
            );
            assert_eq!(rows, full.trace.rows().div_ceil(k));
        }
        let every = 13;
        let kept = fly(&spec, &design, sc, every).unwrap();
        let got = streamed(&spec, &design, sc, every, Some((&dir, 1)));
        let mut want = Vec::new();
        kept.trace.write_csv(&mut want).unwrap();
        let bytes = std::fs::read(got.csv.unwrap().0).unwrap();
        assert!(bytes == want, "{name}, hac sim --every 13: the CSVs differ");
        assert_eq!(got.outcome, kept.outcome);
    }
    // Nothing is left under a temporary name.
    for e in std::fs::read_dir(&dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.contains(".partial."), "{n} left behind");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The figure gathered while a scenario flies is the figure of its kept trace: every row up to
/// 4000 rows (what the figures drew before), and beyond that the same bounded, peak-keeping
/// buckets ([`hac::figure`]) whether built on the fly or from the whole trace.
#[test]
fn streamed_figure_is_the_kept_trace_figure() {
    let (spec, design) = common::load("pendulum.spec");
    for (name, every) in [("inner_coupled", 1), ("outer_limited", 1), ("outer", 20)] {
        let sc = spec.scenario(name).unwrap();
        let kept = fly(&spec, &design, sc, every).unwrap();
        let got = streamed(&spec, &design, sc, every, None);
        let fig = got.figure.as_ref().unwrap();
        let whole = Figure::of_trace(&kept.trace);
        let tr = &kept.trace;
        for (j, c) in tr.columns.iter().enumerate() {
            let curve = fig.curve(j);
            assert_eq!(curve, whole.curve(j), "{name}: {}", c.name);
            let all: Vec<(f64, f64)> = tr
                .data
                .chunks_exact(tr.columns.len())
                .map(|r| (r[0], r[j] * c.per_base))
                .collect();
            if tr.rows() <= 2 * BUCKETS {
                assert_eq!(curve, all, "{name}: {}", c.name);
            } else {
                // Bounded, and the peaks are points of the curve.
                assert!(curve.len() <= 2 * BUCKETS + 2, "{name}: {}", curve.len());
                let hi = all.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
                let lo = all.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
                assert!(curve.iter().any(|p| p.1 == hi) && curve.iter().any(|p| p.1 == lo));
                assert_eq!(curve.first(), all.first());
                assert_eq!(curve.last(), all.last());
            }
        }
    }
}

/// A long run: the pendulum's `inner` scenario stretched from 50 s to 2000 s, 2 million
/// samples at 1 kHz, flown as `hac run --every 1000` flies it. The recorder's buffers hold at
/// most [`RETAINED_VALUES_PER_COLUMN`] values per column at the end (a kept trace would hold
/// 2 million rows), the figure has merged its buckets many times without growing, and the
/// CSV holds every 1000th row.
#[test]
fn a_long_run_is_recorded_in_bounded_memory() {
    let (spec, design) = common::load("pendulum.spec");
    let mut sc = spec.scenario("inner").unwrap().clone();
    sc.duration = 2000.0;
    let dir = scratch("long");
    let got = streamed(&spec, &design, &sc, 1, Some((&dir, 1000)));
    assert!(got.outcome.completed, "{}", got.verdict());
    let samples = 2_000_001;
    assert_eq!(got.rows, samples);
    let columns = got.header.columns.len();
    assert!(
        got.retained <= RETAINED_VALUES_PER_COLUMN * columns,
        "{} values held for {columns} columns",
        got.retained
    );
    let fig = got.figure.as_ref().unwrap();
    assert_eq!(fig.rows(), samples);
    assert!(fig.retained_points() <= (2 * BUCKETS + 2) * columns);
    assert_eq!(
        fig.capacity_points(),
        Figure::new(&got.header).capacity_points(),
        "the figure's buffers grew"
    );
    assert!(fig.bucket_width() >= 1024, "{}", fig.bucket_width());
    for j in 0..columns {
        assert!(fig.curve(j).len() <= 2 * BUCKETS + 2);
    }
    let (path, rows) = got.csv.clone().unwrap();
    assert_eq!(rows, samples.div_ceil(1000));
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().count(), rows + 1);
    assert!(text.lines().last().unwrap().starts_with("2000.0,"));
    // The metrics saw every sample: the late window is the last 20 % of 2000 s.
    let m = got.metrics.as_ref().unwrap();
    assert!(m
        .tracking
        .iter()
        .all(|t| t.2.is_finite() && t.3.is_finite()));
    std::fs::remove_dir_all(&dir).unwrap();
}
