//! `hac run` and `hac sim` as a user runs them: the outputs exist, the JSON parses, the HTML is
//! well-formed XML with one figure per scenario, and the exit code follows the spec's
//! expectations (a scenario that does not do what its `expect` says makes the run fail).

use std::path::{Path, PathBuf};
mod common;

use common::hac;

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Everything `hac run` promises for `spec` in `dir`.
fn check_outputs(spec: &str, dir: &Path) {
    let parsed = hac::dsl::load(Path::new(env!("CARGO_MANIFEST_DIR")).join(spec)).unwrap();
    let design: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("design.json")).unwrap()).unwrap();
    assert_eq!(
        design["subsystems"].as_array().unwrap().len(),
        parsed.subsystems.len()
    );
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let doc = roxmltree::Document::parse_with_options(
        &html,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("report.html is not well-formed: {e}"));
    for sc in &parsed.scenarios {
        for ext in ["csv", "png", "svg"] {
            let f = dir.join(format!("{}.{ext}", sc.name));
            assert!(f.is_file(), "{} missing", f.display());
        }
        // The scenario's section holds its interactive figure: a `fig-NAME` box and the chart
        // data of every panel (checked below), with the static files beside the report.
        let head = doc
            .descendants()
            .find(|n| n.attribute("id") == Some(&format!("sc-{}", sc.name)))
            .unwrap_or_else(|| panic!("no section for {}", sc.name));
        let section: Vec<_> = head
            .next_siblings()
            .skip(1) // the heading itself
            .take_while(|n| n.tag_name().name() != "h3")
            .collect();
        assert!(
            section
                .iter()
                .any(|n| n.attribute("id") == Some(&format!("fig-{}", sc.name))),
            "no figure box for scenario {}",
            sc.name
        );
        let data = section
            .iter()
            .filter(|n| n.tag_name().name() == "script")
            .filter_map(|n| n.text())
            .find_map(|t| {
                let t = t.trim().trim_start_matches("//").trim();
                let body = t.split_once("hac.add(")?.1.rsplit_once(");")?.0;
                Some(serde_json::from_str::<serde_json::Value>(body).unwrap())
            })
            .unwrap_or_else(|| panic!("no chart data for scenario {}", sc.name));
        check_chart(&data, sc, &section);
        let i = parsed
            .scenarios
            .iter()
            .position(|s| s.name == sc.name)
            .unwrap();
        let want: Vec<&str> = parsed
            .comparisons(i)
            .into_iter()
            .map(|k| parsed.scenarios[k].name.as_str())
            .collect();
        assert_eq!(data["compare"], serde_json::json!(want), "{}", sc.name);
        let csv = std::fs::read_to_string(dir.join(format!("{}.csv", sc.name))).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(header.starts_with("t,"), "{header}");
        // A scenario flown with a limiter reports, per limited state, how far the reference
        // model and the plant went (the limiter acts on the first).
        let section: String = section
            .iter()
            .flat_map(|n| n.descendants())
            .filter_map(|d| d.text())
            .collect();
        assert_eq!(
            section.contains("Limited state"),
            sc.limiter.is_some(),
            "limited-state line in {}",
            sc.name
        );
    }
    for sub in &parsed.subsystems {
        assert!(html.contains(&format!("id=\"sub-{}\"", sub.name)));
    }
    // The overview at the top: one table of subsystems and one of scenarios, every link into
    // the report resolving to a section, a dash (never "null") for what is missing.
    let tables: Vec<_> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("overview"))
        .collect();
    assert_eq!(tables.len(), 2, "overview tables");
    let text: String = tables
        .iter()
        .flat_map(|t| t.descendants())
        .filter_map(|d| d.text())
        .collect();
    assert!(!text.contains("null") && !text.contains("NaN"), "{text}");
    let ids: std::collections::HashSet<&str> = doc
        .descendants()
        .filter_map(|n| n.attribute("id"))
        .collect();
    let links: Vec<&str> = tables
        .iter()
        .flat_map(|t| t.descendants())
        .filter_map(|n| n.attribute("href"))
        .collect();
    assert_eq!(
        links.len(),
        parsed.subsystems.len() + parsed.scenarios.len(),
        "{links:?}"
    );
    for l in &links {
        let id = l.strip_prefix('#').unwrap_or_else(|| panic!("{l}"));
        assert!(ids.contains(id), "overview link {l} resolves to nothing");
    }
    for sc in &parsed.scenarios {
        assert!(links.contains(&format!("#sc-{}", sc.name).as_str()));
    }
    // A spec with a vehicle gets its modal analysis (Sec. 4.3.2) in the report.
    assert_eq!(
        html.contains("id=\"vehicle\""),
        parsed.vehicle.is_some(),
        "vehicle section"
    );
    if parsed.vehicle.is_some() {
        assert!(
            html.contains("short period") || html.contains("short-period"),
            "no mode classes"
        );
    }
}

/// A scenario's chart data: a panel per plotted signal, every curve present and decoding to
/// 2 x 500 points, the compared scenarios known, and no peak lost: the decoded peak |value| of
/// each panel's signal matches the peak the metrics table shows (folded from every sample),
/// within the table's 4 digits and the encoding's stated bound (1/131068 of the local range).
fn check_chart(
    data: &serde_json::Value,
    sc: &hac::dsl::spec::Scenario,
    section: &[roxmltree::Node],
) {
    use base64::Engine;
    let n = data["n"].as_u64().unwrap() as usize;
    assert_eq!(n, hac::chart::COLUMNS);
    let panels = data["panels"].as_array().unwrap();
    assert!(!panels.is_empty(), "{}: no panels", sc.name);
    // A curve's segments and decoded values.
    let decode = |name: &str| -> (Vec<[f64; 2]>, Vec<Option<f64>>) {
        let c = &data["curves"][name];
        let segs: Vec<[f64; 2]> = serde_json::from_value(c["seg"].clone()).unwrap();
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(
                c["q"]
                    .as_str()
                    .unwrap_or_else(|| panic!("{}: no curve {name}", sc.name)),
            )
            .unwrap();
        let codes: Vec<u16> = bytes
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        let values = hac::chart::dequantise(&segs, &codes);
        (segs, values)
    };
    // The metrics table of the section: signal -> the peak it shows.
    let peaks: std::collections::HashMap<String, f64> = section
        .iter()
        .flat_map(|n| n.descendants())
        .filter(|n| n.tag_name().name() == "tr")
        .filter_map(|tr| {
            let tds: Vec<_> = tr
                .children()
                .filter(|c| c.tag_name().name() == "td")
                .collect();
            let [name, value] = tds.as_slice() else {
                return None;
            };
            let v = value.text()?.split_whitespace().next()?.parse().ok()?;
            Some((name.text()?.to_string(), v))
        })
        .collect();
    let mut checked = 0;
    for p in panels {
        let main = p["main"].as_str().unwrap();
        let (segs, ys) = decode(main);
        assert_eq!(ys.len(), 2 * n, "{}: {main}", sc.name);
        for o in p["over"].as_array().unwrap() {
            assert_eq!(decode(o.as_str().unwrap()).1.len(), 2 * n);
        }
        if let Some(&shown) = peaks.get(main) {
            let range = segs.iter().map(|s| s[1] - s[0]).fold(0.0, f64::max);
            let peak = ys.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
            let tol = 0.5e-4 + 1e-3 * shown.abs() + range / hac::chart::ERROR_DIVISOR;
            assert!(
                (peak - shown).abs() <= tol,
                "{}: {main}: peak {peak} in the chart, {shown} in the table",
                sc.name
            );
            checked += 1;
        }
    }
    assert!(checked > 0, "{}: no panel's peak checked", sc.name);
}

/// The comparisons the shipped specs get: the thesis's pairs. An adaptive run is overlaid with
/// its baseline twin (same flight, adaptation never on; found, not named), a limited run with
/// the unlimited one it names (`compare = [...]`), and a scenario without either with nothing.
#[test]
fn shipped_scenarios_compare_as_the_thesis_argues() {
    let cases: &[(&str, &str, &[&str])] = &[
        ("ghv.spec", "climb_adaptive", &["climb_uncertain_baseline"]),
        ("ghv.spec", "turn_adaptive", &["turn_uncertain_baseline"]),
        ("ghv.spec", "turn_beta_limited", &["turn_adaptive"]),
        ("ghv.spec", "turn_roll_limited", &[]),
        ("ghv.spec", "climb_nominal", &[]),
        ("ghv.spec", "climb_uncertain_baseline", &[]),
        ("b747.spec", "outer_limited", &["outer"]),
        ("b747.spec", "inner", &[]),
        ("pendulum.spec", "outer_limited", &["outer"]),
    ];
    for (file, name, want) in cases {
        let spec = hac::dsl::load(common::root().join("specs").join(file)).unwrap();
        let i = spec.scenarios.iter().position(|s| &s.name == name).unwrap();
        let got: Vec<&str> = spec
            .comparisons(i)
            .into_iter()
            .map(|k| spec.scenarios[k].name.as_str())
            .collect();
        assert_eq!(&got, want, "{file}: {name}");
    }
    // The twin is the same flight: move climb_uncertain_baseline's uncertainty and it is not.
    let src = std::fs::read_to_string(common::root().join("specs/ghv.spec")).unwrap();
    let moved = src.replacen(
        "  adaptation = off\n  command h = ramp(50 ft/s, at = 10 s, until = 30 s)\n  at 5 s:",
        "  adaptation = off\n  command h = ramp(50 ft/s, at = 10 s, until = 30 s)\n  at 6 s:",
        1,
    );
    assert_ne!(moved, src);
    let spec = hac::dsl::compile("ghv.spec", &moved).unwrap();
    let i = spec
        .scenarios
        .iter()
        .position(|s| s.name == "climb_adaptive")
        .unwrap();
    assert!(spec.comparisons(i).is_empty());
}

#[test]
fn run_on_every_shipped_spec_writes_everything_and_exits_0() {
    for spec in ["specs/pendulum.spec", "specs/b747.spec", "specs/ghv.spec"] {
        let dir = scratch(Path::new(spec).file_stem().unwrap().to_str().unwrap());
        let (code, out, err) = hac(&["run", spec, "--out", dir.to_str().unwrap()]);
        assert_eq!(code, 0, "{spec}: {out}\n{err}");
        assert!(out.contains("scenarios as expected"), "{out}");
        check_outputs(spec, &dir);
        // Issue 21 item 4: the GHV report, every scenario's interactive figure inline, under
        // 2 MB (it was 6.9 MB of inline SVG).
        let size = std::fs::metadata(dir.join("report.html")).unwrap().len();
        assert!(size < 2_000_000, "{spec}: report.html is {size} bytes");
    }
}

#[test]
fn a_scenario_that_does_not_behave_as_expected_fails_the_run() {
    // The pendulum's `inner_coupled` diverges; say it should complete.
    let src =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/pendulum.spec"))
            .unwrap();
    let edited = src.replace("expect diverges before 5 s", "expect completes");
    assert_ne!(src, edited);
    let dir = scratch("pendulum-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("pendulum.spec");
    std::fs::write(&spec, edited).unwrap();
    let out_dir = dir.join("out");
    let (code, _, err) = hac(&[
        "run",
        spec.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("inner_coupled") && err.contains("diverged at t ="),
        "{err}"
    );
    // The report is still written, and says so.
    let html = std::fs::read_to_string(out_dir.join("report.html")).unwrap();
    assert!(html.contains("NOT as expected"));
}

#[test]
fn sim_json_summaries_and_unknown_scenarios() {
    let dir = scratch("sim-json");
    let (code, out, err) = hac(&[
        "sim",
        "specs/pendulum.spec",
        "--all",
        "--json",
        "--every",
        "50",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4);
    let coupled = lines
        .iter()
        .find(|v| v["scenario"] == "inner_coupled")
        .unwrap();
    assert_eq!(coupled["completed"], false);
    assert!(coupled["diverged_at"].as_f64().unwrap() > 0.5);
    let inner = lines.iter().find(|v| v["scenario"] == "inner").unwrap();
    assert_eq!(inner["completed"], true);
    assert!(inner["diverged_at"].is_null());
    // 50 s at 1 kHz, every 50th sample: 1001 rows and a header.
    let csv = std::fs::read_to_string(inner["csv"].as_str().unwrap()).unwrap();
    assert_eq!(csv.lines().count(), 1002);
    let (code, _, err) = hac(&["sim", "specs/pendulum.spec", "-s", "iner"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no scenario `iner`") && err.contains("did you mean `inner`"),
        "{err}"
    );
}

#[test]
fn gen_prints_the_controllers_or_a_located_error() {
    let (code, out, err) = hac(&["gen", "specs/pendulum.spec"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with("// @generated by hac-codegen"),
        "{}",
        &out[..200.min(out.len())]
    );
    assert!(out.contains("pub mod cart"));
    let (code, out, err) = hac(&["gen", "--simulation", "specs/ghv.spec"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("pub mod scenarios") && out.contains("climb_nominal"),
        "{}",
        &out[..300.min(out.len())]
    );
    // The pendulum has no vehicle: no simulation to specialise, said so.
    let (code, _, err) = hac(&["gen", "--simulation", "specs/pendulum.spec"]);
    assert_eq!(code, 1);
    assert!(err.contains("vehicle"), "{err}");
    let (code, _, err) = hac(&["gen", "tests/specs/bad/bad_sign_lambda.spec"]);
    assert_eq!(code, 1);
    assert!(err.contains("bad_sign_lambda.spec:13:33: error:"), "{err}");
}

/// A compared scenario that has no figure (here: not flown) is named as not overlaid, and the
/// page's data does not pretend otherwise; one that has a figure is named as overlaid.
#[test]
fn a_compared_scenario_without_a_figure_is_said_not_overlaid() {
    use hac::report::ScenarioEntry;
    let (spec, design) = common::load("pendulum.spec");
    let streams = hac::sim::Streams {
        every: 10,
        csv: None,
        metrics: true,
        figure: true,
        quiet: false,
    };
    let limited = spec.scenario("outer_limited").unwrap();
    let flown = hac::sim::fly_streamed(&spec, &design, limited, &streams).unwrap();
    let fig = flown.figure.as_ref().unwrap();
    let compare = vec!["outer".to_string()];
    let chart = hac::chart::script_json(&hac::chart::data(fig, "outer_limited", "t", &compare));
    let design_json = hac::synth_report::design_json("pendulum.spec", &spec, &design);
    let entry = |outer: Option<ScenarioEntry<'static>>| {
        let mut v = vec![ScenarioEntry {
            flight: Some(&flown),
            name: "outer_limited".into(),
            description: None,
            chart: Some(chart.clone()),
            compare: compare.clone(),
            error: None,
            files: Vec::new(),
        }];
        v.extend(outer);
        v
    };
    let not_flown = ScenarioEntry {
        flight: None,
        name: "outer".into(),
        description: None,
        chart: None,
        compare: Vec::new(),
        error: Some("set-up failed".into()),
        files: Vec::new(),
    };
    let html = hac::report::html("p.spec", None, &design_json, &entry(Some(not_flown)), None);
    assert!(html.contains("Not overlaid") && !html.contains("Overlaid on the same axes"));
    // With `outer` flown and drawn it is overlaid.
    let drawn = ScenarioEntry {
        flight: None,
        name: "outer".into(),
        description: None,
        chart: Some("{}".into()),
        compare: Vec::new(),
        error: None,
        files: Vec::new(),
    };
    let html = hac::report::html("p.spec", None, &design_json, &entry(Some(drawn)), None);
    assert!(html.contains("Overlaid on the same axes") && !html.contains("Not overlaid"));
}
