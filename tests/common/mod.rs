//! Shared helpers for the flight tests: fly a shipped scenario (optionally altered) and compare
//! traces with golden CSV files.
#![allow(dead_code)]

use std::path::PathBuf;

use hac::dsl::spec::{EventAction, Spec};
use hac::sim::Flight;
use hac::synth::{self, Design};

/// Run the `hac` binary in the workspace root: (exit code, stdout, stderr).
pub fn hac(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hac"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A file a test needs that `./hac.sh setup` installs (`path` absolute, or under the repository;
/// `what`: what setup installs there), or a failure that says to run the setup.
pub fn installed(path: &str, what: &str) -> PathBuf {
    let p = PathBuf::from(path);
    let p = if p.is_absolute() { p } else { root().join(p) };
    assert!(
        p.exists(),
        "{} is missing: run `./hac.sh setup` (it installs {what})",
        p.display()
    );
    p
}

pub fn load(spec: &str) -> (Spec, Design) {
    let spec = hac::dsl::load(root().join("specs").join(spec)).expect("shipped spec loads");
    let design = synth::synthesize(&spec).expect("shipped spec certifies");
    (spec, design)
}

/// How a test alters a shipped scenario to show what its assertion depends on.
#[derive(Clone, Copy, PartialEq, Debug)]
pub enum Variant {
    AsShipped,
    /// Adaptation never switched on (events removed).
    NoAdaptation,
    /// The plant stays nominal (uncertainty events removed).
    Nominal,
    /// No state limiter (the scenario's limiter and limiter events removed).
    NoLimiter,
    /// The uncertainty events moved to this time (s).
    UncertaintyAt(f64),
}

pub fn fly_with(spec: &Spec, design: &Design, name: &str, v: Variant, every: usize) -> Flight {
    let mut sc = spec.scenario(name).expect("scenario exists").clone();
    sc.events.retain(|e| {
        !matches!(
            (v, &e.action),
            (
                Variant::NoAdaptation,
                EventAction::Adaptation { on: true, .. }
            ) | (
                Variant::Nominal,
                EventAction::LinearUncertainty { .. } | EventAction::PhysicalUncertainty(_)
            )
        )
    });
    match v {
        Variant::NoAdaptation => sc.adaptation = false,
        Variant::NoLimiter => {
            sc.limiter = None;
            sc.events
                .retain(|e| !matches!(e.action, EventAction::Limiter { .. }));
        }
        Variant::UncertaintyAt(t) => {
            for e in &mut sc.events {
                if matches!(
                    e.action,
                    EventAction::LinearUncertainty { .. } | EventAction::PhysicalUncertainty(_)
                ) {
                    e.time = t;
                }
            }
        }
        Variant::AsShipped | Variant::Nominal => {}
    }
    hac::sim::fly(spec, design, &sc, every).expect("scenario flies")
}

/// rms and max |.| of `f(row)` over rows with t in [a, b).
pub fn window(fl: &Flight, a: f64, b: f64, f: impl Fn(&dyn Fn(&str) -> f64) -> f64) -> (f64, f64) {
    let tr = &fl.trace;
    let w = tr.columns.len();
    let (mut ss, mut mx, mut n) = (0.0, 0.0f64, 0usize);
    for row in tr.data.chunks_exact(w) {
        let t = row[0];
        if t < a || t >= b {
            continue;
        }
        let get = |name: &str| row[tr.index(name).unwrap_or_else(|| panic!("no column {name}"))];
        let v = f(&get);
        ss += v * v;
        mx = mx.max(v.abs());
        n += 1;
    }
    assert!(n > 0, "no samples in [{a}, {b})");
    ((ss / n as f64).sqrt(), mx)
}

/// Largest |value| of a column (base units) over t in [a, b).
pub fn peak(fl: &Flight, col: &str, a: f64, b: f64) -> f64 {
    window(fl, a, b, |g| g(col)).1
}

/// rms over [a, b) of the difference of a column between two runs sampled alike.
pub fn deviation(x: &Flight, y: &Flight, col: &str, a: f64, b: f64) -> f64 {
    let (cx, cy, t) = (
        x.trace.column(col).unwrap(),
        y.trace.column(col).unwrap(),
        x.trace.column("t").unwrap(),
    );
    let (mut ss, mut n) = (0.0, 0usize);
    for i in 0..cx.len().min(cy.len()) {
        if t[i] >= a && t[i] < b {
            ss += (cx[i] - cy[i]).powi(2);
            n += 1;
        }
    }
    assert!(n > 0);
    (ss / n as f64).sqrt()
}

/// Compare a flight's CSV (every `every`-th row) with `tests/golden/<dir>/<name>.csv`. Each column must
/// agree within `rel` of that column's range over the run (a scale-aware tolerance: the traces
/// contain exact zeros and values spanning decades, and absolute states such as an altitude of
/// 80,000 ft that move by a few hundred: their magnitude would hide a wrong trace). A column
/// that does not move is held to `rel` of its magnitude. Set `HAC_BLESS=1` to rewrite the file
/// after checking the new trace by eye.
pub fn golden(dir: &str, fl: &Flight, every: usize, rel: f64) {
    let mut text = Vec::new();
    fl.trace.decimated(every).write_csv(&mut text).unwrap();
    let text = String::from_utf8(text).unwrap();
    let path = root()
        .join("tests/golden")
        .join(dir)
        .join(format!("{}.csv", fl.name));
    if std::env::var_os("HAC_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (run with HAC_BLESS=1 to create)", path.display()));
    let parse = |s: &str| -> (Vec<String>, Vec<Vec<f64>>) {
        let mut lines = s.lines();
        let head = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        (head, rows)
    };
    let (h1, r1) = parse(&text);
    let (h0, r0) = parse(&want);
    assert_eq!(h1, h0, "{}: columns differ", path.display());
    assert_eq!(r1.len(), r0.len(), "{}: row counts differ", path.display());
    for j in 0..h0.len() {
        let (lo, hi) = r0
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r[j]), hi.max(r[j]))
            });
        let magnitude = lo.abs().max(hi.abs());
        let range = hi - lo;
        let scale = if range > 1e-9 * magnitude {
            range
        } else {
            magnitude
        }
        .max(1e-12);
        for (i, (a, b)) in r1.iter().zip(&r0).enumerate() {
            let d = (a[j] - b[j]).abs();
            assert!(
                d <= rel * scale,
                "{}: column `{}` row {} (t = {}): {} vs golden {} (|diff| {d:e} > {rel:e} * {scale:e})",
                path.display(),
                h0[j],
                i + 1,
                b[0],
                a[j],
                b[j]
            );
        }
    }
}
