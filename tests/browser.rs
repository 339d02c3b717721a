//! The reports in a real browser (issue 21 item 5): `hac run` on every spec in `specs/`, then
//! each `report.html` opened in headless Chromium (Debian's `chromium`, driven by Playwright from
//! `.venv/python`; both made by `./hac.sh setup`) by `tests/browser/check_report.py`, which
//! fails on a console error or uncaught exception, a figure without its charts, a panel whose
//! screenshot is blank, an overview link that resolves to nothing, or a zoom through uPlot's
//! API that does not change the range (of the panel and of its scenario's other panels) and the
//! picture, curves the page decodes otherwise than `src/chart.rs` encodes them, or a mouse that
//! does not zoom (wheel), pan (shift+drag), reset (double-click) or hide a signal (legend). The time from navigation to the last chart drawn is printed, not asserted (speed is
//! the benchmarks' business; README, "The report").

mod common;

use std::path::PathBuf;

#[test]
fn every_shipped_report_loads_draws_links_and_zooms_in_chromium() {
    let python = common::installed(".venv/python/bin/python", "Playwright in .venv/python");
    common::installed("/usr/bin/chromium", "Debian's chromium");
    let mut specs: Vec<PathBuf> = std::fs::read_dir(common::root().join("specs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "spec"))
        .collect();
    specs.sort();
    assert!(specs.len() >= 3, "{specs:?}");
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser");
    let _ = std::fs::remove_dir_all(&base);
    // The runs are independent processes: all at once (the JSBSim ones wait on JSBSim).
    let reports: Vec<PathBuf> = std::thread::scope(|scope| {
        let runs: Vec<_> = specs
            .iter()
            .map(|spec| {
                let dir = base.join(spec.file_stem().unwrap());
                scope.spawn(move || {
                    let (code, out, err) = common::hac(&[
                        "run",
                        spec.to_str().unwrap(),
                        "--out",
                        dir.to_str().unwrap(),
                    ]);
                    assert_eq!(code, 0, "{}: {out}\n{err}", spec.display());
                    dir.join("report.html")
                })
            })
            .collect();
        runs.into_iter().map(|r| r.join().unwrap()).collect()
    });
    let out = std::process::Command::new(python)
        .arg(common::root().join("tests/browser/check_report.py"))
        .args(&reports)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), reports.len(), "{stdout}");
    for l in &lines {
        assert!(l["panels"].as_u64().unwrap() > 0, "{l}");
        println!(
            "{}: {} figures, {} panels, drawn {:.0} ms after navigation",
            l["report"], l["figures"], l["panels"], l["open_ms"]
        );
    }
}
