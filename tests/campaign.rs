//! `hac campaign`: the pendulum's shipped campaign (fewer samples) flown in one process with one
//! and two threads, in K = 1, 2 and 3 shards merged, and interrupted and resumed, always to the
//! same bytes (rows, summary and envelope); the rows' verdicts checked against their own numbers and the certified set; and
//! the refusals (a shard like `5/4`, shards of different seeds, a missing or repeated shard).

mod common;

use std::path::{Path, PathBuf};

use common::{hac, root};

/// A fresh directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hac-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The pendulum spec with its campaign's sample count (and seed) changed, written to `dir`.
fn pendulum(dir: &Path, samples: usize, seed: u64) -> PathBuf {
    let src = std::fs::read_to_string(root().join("specs/pendulum.spec")).unwrap();
    assert!(src.contains("  samples = 200\n") && src.contains("  seed = 1\n"));
    let src = src
        .replace("  samples = 200\n", &format!("  samples = {samples}\n"))
        .replace("  seed = 1\n", &format!("  seed = {seed}\n"));
    let p = dir.join(format!("pendulum-{samples}-{seed}.spec"));
    std::fs::write(&p, src).unwrap();
    p
}

fn run(args: &[&str]) -> String {
    let (code, out, err) = hac(args);
    assert_eq!(code, 0, "hac {args:?}:\n{out}\n{err}");
    out
}

/// The files a whole campaign writes that must not depend on how it was flown.
fn files(dir: &Path) -> (Vec<u8>, Vec<u8>, Vec<u8>) {
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    (
        read("samples.csv"),
        read("summary.json"),
        read("envelope.json"),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// One process with one thread or two, and K shards of one thread each merged, write the same
/// `samples.csv` and `summary.json`, byte for byte.
#[test]
fn threads_and_shards_give_the_same_bytes() {
    let d = scratch("shards");
    let spec = pendulum(&d, 12, 1);
    let one = d.join("one");
    run(&[
        "campaign",
        s(&spec),
        "outer_robustness",
        "--out",
        s(&one),
        "--threads",
        "1",
    ]);
    let want = files(&one);
    let two = d.join("two");
    run(&[
        "campaign",
        s(&spec),
        "outer_robustness",
        "--out",
        s(&two),
        "--threads",
        "2",
    ]);
    assert!(files(&two) == want, "two threads differ from one");
    for k_of in [1usize, 2, 3] {
        let mut dirs = Vec::new();
        for k in 0..k_of {
            let sd = d.join(format!("k{k_of}-{k}"));
            let shard = format!("{k}/{k_of}");
            let out = run(&[
                "campaign",
                s(&spec),
                "outer_robustness",
                "--shard",
                &shard,
                "--out",
                s(&sd),
                "--threads",
                "1",
            ]);
            assert!(out.contains("shard of"), "{out}");
            assert!(
                !sd.join("summary.json").exists(),
                "a shard writes no summary"
            );
            dirs.push(sd);
        }
        let merged = d.join(format!("merged-{k_of}"));
        let mut args: Vec<&str> = vec!["campaign", "merge"];
        // In reverse: the order of the shards on the command line does not matter.
        args.extend(dirs.iter().rev().map(|p| s(p)));
        args.extend(["--out", s(&merged)]);
        let out = run(&args);
        assert!(out.contains(&format!("merged {k_of} shards")), "{out}");
        assert!(
            files(&merged) == want,
            "{k_of} shards merged differ from one process"
        );
    }
    let text = String::from_utf8(want.1).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(summary["samples"], 12);
    assert_eq!(summary["manifest"]["seed"], 1);

    // The whole campaign's page and figures, and the worst-case search (one process only):
    // the page is well-formed XML with both figures inlined; the search starts from the worst
    // sample that did not diverge, never makes it better, and keeps to its budget.
    for dir in [&one, &d.join("merged-2")] {
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        let opts = roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        };
        let doc =
            roxmltree::Document::parse_with_options(&html, opts).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            doc.descendants().filter(|n| n.has_tag_name("svg")).count(),
            2
        );
        for f in [
            "envelopes.png",
            "envelopes.svg",
            "failure_map.png",
            "failure_map.svg",
        ] {
            assert!(dir.join(f).exists(), "{f}");
        }
    }
    let found: serde_json::Value =
        serde_json::from_slice(&std::fs::read(one.join("search.json")).unwrap()).unwrap();
    let start = found["start_value"].as_f64().unwrap();
    let worst_rms = summary["worst"][0]["value"].as_f64().unwrap();
    assert!(start <= worst_rms, "{found}");
    let diverged = found["outcome"].as_str().unwrap().starts_with("diverged");
    assert!(
        diverged || found["value"].as_f64().unwrap() >= start,
        "{found}"
    );
    assert!(found["evaluations"].as_u64().unwrap() <= 24, "{found}");
    assert!(one.join("worst_case.csv").exists());
    let html = std::fs::read_to_string(one.join("report.html")).unwrap();
    assert!(html.contains("Worst case found by search"));
}

/// A campaign killed part-way is resumed from its log: the finished samples are not flown again
/// and the files are those of an uninterrupted run. Then each row's verdict is checked against
/// its own numbers: outside the certified set exactly when `||Psi_p|| > Psi_max` (10), failed
/// exactly when it completed with an rms error beyond the campaign's 1 m, diverged before the
/// end otherwise, and the summary's counts are the rows'.
#[test]
fn an_interrupted_campaign_resumes_and_the_rows_verdicts_follow_their_numbers() {
    let d = scratch("resume");
    let spec = pendulum(&d, 60, 3);
    let clean = d.join("clean");
    run(&[
        "campaign",
        s(&spec),
        "outer_robustness",
        "--out",
        s(&clean),
        "--threads",
        "2",
    ]);
    let want = files(&clean);

    let resumed = d.join("resumed");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_hac"))
        .args([
            "campaign",
            s(&spec),
            "outer_robustness",
            "--out",
            s(&resumed),
        ])
        .args(["--threads", "1"])
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let log = resumed.join("samples.partial.csv");
    let lines = || {
        std::fs::read_to_string(&log)
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    // The tag and the header, then at least 10 rows.
    let t0 = std::time::Instant::now();
    while lines() < 12 && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !resumed.join("summary.json").exists(),
        "the campaign finished before it was interrupted"
    );
    let had = lines() - 2;
    assert!(had >= 10, "{had} rows logged");
    let out = run(&[
        "campaign",
        s(&spec),
        "outer_robustness",
        "--out",
        s(&resumed),
    ]);
    let n: usize = out
        .split(" resumed")
        .next()
        .and_then(|a| a.rsplit('(').next())
        .and_then(|x| x.trim().parse().ok())
        .unwrap_or_else(|| panic!("no resumed count in {out}"));
    // A row cut short by the kill is flown again: at most one fewer than the log held.
    assert!(n + 1 >= had && n <= had, "resumed {n} of {had} logged");
    assert!(out.contains(&format!("{} flown here", 61 - n)), "{out}");
    assert!(files(&resumed) == want, "the resumed campaign differs");
    assert!(
        !log.exists(),
        "the log is removed when the campaign is whole"
    );

    // The verdicts against the rows' own numbers.
    let mut rd = csv::Reader::from_reader(&want.0[..]);
    let header = rd.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (jpsi, jcert, jstat, jt, jrms) = (
        col("uncertainty.Psi_p[2, 1]"),
        col("certificate"),
        col("status"),
        col("t_end"),
        col("rms x_pend"),
    );
    let (mut outside, mut failures) = (0, 0);
    for rec in rd.records().skip(1) {
        let f = rec.unwrap();
        let line = f.iter().collect::<Vec<_>>().join(",");
        let num = |j: usize| -> f64 { f[j].parse().unwrap_or_else(|_| panic!("{line}")) };
        let (psi, t_end, rms) = (num(jpsi), num(jt), num(jrms));
        let cert = &f[jcert];
        assert_eq!(cert.starts_with("outside"), psi.abs() > 10.0, "{line}");
        if !cert.starts_with("outside") {
            assert_eq!(cert, "inside", "{line}");
        }
        outside += usize::from(psi.abs() > 10.0);
        match &f[jstat] {
            "completed" => assert!(t_end == 60.0 && rms <= 1.0, "{line}"),
            "failed" => assert!(t_end == 60.0 && rms > 1.0, "{line}"),
            "diverged" => assert!(t_end < 60.0, "{line}"),
            other => panic!("status {other}: {line}"),
        }
        failures += usize::from(&f[jstat] != "completed");
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(clean.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["samples"], 60);
    assert_eq!(summary["outside_certificate"]["samples"], outside);
    assert_eq!(
        summary["failed"].as_u64().unwrap() + summary["diverged"].as_u64().unwrap(),
        failures as u64
    );
    assert!(
        outside > 0,
        "the campaign reaches beyond Psi_max: some samples are outside"
    );
    let [lo, hi] = [0, 1].map(|k| summary["failure_rate_95"][k].as_f64().unwrap());
    let rate = summary["failure_rate"].as_f64().unwrap();
    assert!(lo <= rate && rate <= hi, "{lo} {rate} {hi}");
}

/// What a campaign refuses, with the reason: a shard beyond its count, an unknown campaign,
/// shards of campaigns with different seeds, a shard missing or given twice.
#[test]
fn bad_shards_and_mixed_merges_are_refused() {
    let d = scratch("refuse");
    let spec = pendulum(&d, 4, 1);
    let (code, _, err) = hac(&["campaign", s(&spec), "outer_robustness", "--shard", "5/4"]);
    assert_ne!(code, 0);
    assert!(err.contains("k counts from 0 and must be below K"), "{err}");
    let (code, _, err) = hac(&["campaign", s(&spec), "outer_robust"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("no campaign `outer_robust` (it has `outer_robustness`)"),
        "{err}"
    );

    let other = pendulum(&d, 4, 2);
    let shard = |spec: &Path, k: usize, name: &str| {
        let sd = d.join(name);
        let sh = format!("{k}/2");
        run(&[
            "campaign",
            s(spec),
            "outer_robustness",
            "--shard",
            &sh,
            "--out",
            s(&sd),
        ]);
        sd
    };
    let a0 = shard(&spec, 0, "a0");
    let a1 = shard(&spec, 1, "a1");
    let b1 = shard(&other, 1, "b1");
    let merged = d.join("merged");
    let merge = |dirs: &[&Path]| {
        let mut args = vec!["campaign", "merge"];
        args.extend(dirs.iter().map(|p| s(p)));
        args.extend(["--out", s(&merged)]);
        let (code, _, err) = hac(&args);
        assert_ne!(code, 0, "{dirs:?} merged");
        err
    };
    let err = merge(&[&a0, &b1]);
    assert!(
        err.contains("shards of different campaigns") && err.contains("(`seed`: 1 against 2)"),
        "{err}"
    );
    let err = merge(&[&a0]);
    assert!(err.contains("shard(s) 1/2 missing"), "{err}");
    let err = merge(&[&a0, &a1, &a0]);
    assert!(err.contains("shard 0/2 is given twice"), "{err}");
    run(&[
        "campaign",
        "merge",
        s(&a0),
        s(&a1),
        "--out",
        s(&d.join("merged")),
    ]);
}
