//! The self-contained HTML report of `hac run`: an overview of verdicts; per subsystem the
//! dimensions, gains, eigenvalues, margins, assumptions and certificate; per scenario its
//! interactive figure and metrics. No external resources: the chart library (uPlot, vendored in
//! `assets/uplot`), the report's script (`assets/report.js`) and every figure's data
//! ([`crate::chart`]) are inline, so it opens offline and can be mailed as one file. The markup
//! is well-formed XML (every element closed, attributes quoted, scripts and styles in CDATA
//! sections that HTML reads as comments), so tests parse it.

use std::fmt::Write;

use serde_json::Value;

use crate::sim::Flown;

/// Escape text for HTML/XML; characters XML 1.0 forbids (controls other than tab, CR, LF, and
/// U+FFFE/U+FFFF), which a spec's strings may hold, become U+FFFD.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in xml_safe(s).chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

/// `s` with the characters XML 1.0 forbids replaced by U+FFFD (plotters escapes markup but not
/// these, so titles and labels pass through here too).
pub fn xml_safe(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '\t' | '\n' | '\r' => c,
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => '\u{FFFD}',
            c => c,
        })
        .collect()
}

pub use crate::metrics::{metrics, Metrics};

/// A flown scenario as the report shows it.
pub struct ScenarioEntry<'a> {
    /// The flight (None: it could not be set up; `error` says why).
    pub flight: Option<&'a Flown>,
    /// Scenario name and description.
    pub name: String,
    /// Description from the spec.
    pub description: Option<String>,
    /// The figure's chart data ([`crate::chart::data`], as [`crate::chart::script_json`]).
    pub chart: Option<String>,
    /// The scenarios overlaid on its figure.
    pub compare: Vec<String>,
    /// Set-up error.
    pub error: Option<String>,
    /// CSV and figure file names (relative to the report).
    pub files: Vec<String>,
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e-3 && x.abs() < 1e5 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

fn matrix(v: &Value) -> String {
    let rows: Vec<Vec<f64>> = match v {
        Value::Number(n) => vec![vec![n.as_f64().unwrap_or(f64::NAN)]],
        Value::Array(a) => a
            .iter()
            .map(|r| match r {
                Value::Array(c) => c.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect(),
                x => vec![x.as_f64().unwrap_or(f64::NAN)],
            })
            .collect(),
        _ => return String::new(),
    };
    let mut s = String::from("<table class=\"mat\">");
    for r in rows {
        s.push_str("<tr>");
        for x in r {
            let _ = write!(s, "<td>{}</td>", fmt_num(x));
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>");
    s
}

/// Eigenvalues as a scatter on a signed-log real axis (they span -1e5 to +1): one colour per set.
fn eig_plot(sets: &[(&str, &Value, &str)]) -> String {
    let (w, pad) = (640.0, 36.0);
    // Legend rows on top, the plane below them.
    let top = 14.0 + 13.0 * sets.len() as f64 + 8.0;
    let h = top + 200.0 + pad;
    let slog = |x: f64| x.signum() * (1.0 + x.abs()).log10();
    let pts: Vec<(usize, f64, f64)> = sets
        .iter()
        .enumerate()
        .flat_map(|(k, (_, v, _))| {
            v.as_array().into_iter().flatten().filter_map(move |p| {
                let a = p.as_array()?;
                Some((k, a.first()?.as_f64()?, a.get(1)?.as_f64()?))
            })
        })
        .collect();
    if pts.is_empty() {
        return String::new();
    }
    let xmin = pts.iter().map(|p| slog(p.1)).fold(-1.0, f64::min);
    let xmax = pts.iter().map(|p| slog(p.1)).fold(0.5, f64::max);
    let ymax = pts.iter().map(|p| slog(p.2).abs()).fold(0.5, f64::max);
    let sx = |x: f64| pad + (slog(x) - xmin) / (xmax - xmin) * (w - 2.0 * pad);
    let mid = (top + h - pad) / 2.0;
    let sy = |y: f64| mid - slog(y) / ymax * ((h - pad - top) / 2.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"11\">"
    );
    let _ = write!(
        s,
        "<rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"white\" stroke=\"#ccc\"/>\
         <line x1=\"{pad}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"#999\"/>\
         <line x1=\"{2}\" y1=\"{top}\" x2=\"{2}\" y2=\"{3}\" stroke=\"#c00\" stroke-dasharray=\"3,3\"/>",
        mid,
        w - pad,
        sx(0.0),
        h - pad
    );
    let mut tick = 1.0;
    while slog(tick) <= xmax.max(-xmin) + 1e-9 {
        for x in [tick, -tick] {
            if slog(x) >= xmin && slog(x) <= xmax {
                let _ = write!(
                    s,
                    "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
                    sx(x),
                    h - 12.0,
                    if x > 0.0 {
                        format!("{tick:e}")
                    } else {
                        format!("-{tick:e}")
                    }
                );
            }
        }
        tick *= 10.0;
    }
    let colours = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"];
    for (k, re, im) in &pts {
        let _ = write!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3.5\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\"><title>{}: {} {:+}j</title></circle>",
            sx(*re),
            sy(*im),
            colours[k % colours.len()],
            esc(sets[*k].0),
            fmt_num(*re),
            fmt_num(*im)
        );
    }
    for (k, (name, _, note)) in sets.iter().enumerate() {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" fill=\"{}\">{} {}</text>",
            pad + 4.0,
            14.0 + 13.0 * k as f64,
            colours[k % colours.len()],
            esc(name),
            esc(note)
        );
    }
    let _ = write!(
        s,
        "<text x=\"4\" y=\"{:.1}\">Im</text><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">Re; both axes signed log10(1 + |x|); dashed: the imaginary axis</text></svg>",
        top + 10.0,
        w - pad,
        h - 1.0
    );
    s
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1250px;margin:auto;padding:1em;color:#222}\
table{border-collapse:collapse;margin:0.4em 0}td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px;text-align:left}\
table.mat td{border:none;border-left:1px solid #eee;text-align:right;font-family:monospace}\
.pass{color:#060;font-weight:bold}.fail{color:#b00;font-weight:bold}.warn{color:#a60;font-weight:bold}\
h2{border-bottom:2px solid #444;margin-top:2em}h3{margin-top:1.4em}.small{font-size:12px;color:#555}\
svg{max-width:100%;height:auto}.fig{display:flex;flex-wrap:wrap;gap:4px 10px}\
.panel{flex:none;margin-bottom:10px;padding-bottom:4px;border-bottom:1px solid #eee}\
.panel .u-title{font-size:14px}.panel .u-legend{font-size:11px}";

/// uPlot 1.6.32 (MIT licence, Leon Sorokin; from the npm registry, `assets/uplot/LICENSE`).
const UPLOT_JS: &str = include_str!("../assets/uplot/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../assets/uplot/uPlot.min.css");
/// The report's charts: decodes [`crate::chart`]'s data and draws it with uPlot.
const REPORT_JS: &str = include_str!("../assets/report.js");

/// `code` as the text of a `<script>` element that HTML runs and XML parses: in a CDATA section
/// whose markers are JavaScript comments. The vendored sources never hold `]]>` (tested).
fn script(code: &str) -> String {
    format!("<script>//<![CDATA[\n{code}\n//]]></script>")
}

/// The whole report.
/// `vehicle`: the vehicle model's analysis (`hac analyze`: trim, linearisation, modes), when
/// the spec has one.
pub fn html(
    spec_path: &str,
    title: Option<&str>,
    design: &Value,
    scenarios: &[ScenarioEntry],
    vehicle: Option<&str>,
) -> String {
    let mut s = String::new();
    let heading = title.unwrap_or(spec_path);
    let certified = design["subsystems"].as_array().is_some_and(|a| {
        a.iter()
            .all(|d| d["certificate"]["holds"].as_bool() == Some(true))
    });
    let behaved = scenarios
        .iter()
        .all(|e| e.flight.is_some_and(|f| f.as_expected()));
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\"><head><meta charset=\"utf-8\"/><title>{}</title><style>/*<![CDATA[*/{UPLOT_CSS}\n{STYLE}/*]]>*/</style>{}{}</head><body>",
        esc(heading),
        script(UPLOT_JS),
        script(REPORT_JS),
    );
    let _ = write!(
        s,
        "<h1>{}</h1><p class=\"small\">hac {} report for <code>{}</code></p>",
        esc(heading),
        env!("CARGO_PKG_VERSION"),
        esc(spec_path)
    );
    let verdict = |ok: bool, yes: &str, no: &str| {
        if ok {
            format!("<span class=\"pass\">{}</span>", esc(yes))
        } else {
            format!("<span class=\"fail\">{}</span>", esc(no))
        }
    };
    let _ = write!(
        s,
        "<p>Certificates: {}. Scenarios: {}.</p>",
        verdict(
            certified,
            "every subsystem certified",
            "a certificate fails"
        ),
        verdict(
            behaved,
            "every scenario behaves as the spec expects",
            "a scenario does not behave as expected"
        )
    );
    overview(&mut s, design, scenarios);
    // Contents.
    s.push_str("<ul>");
    for d in design["subsystems"].as_array().into_iter().flatten() {
        let n = d["name"].as_str().unwrap_or("?");
        let _ = write!(s, "<li><a href=\"#sub-{0}\">subsystem {0}</a></li>", esc(n));
    }
    if vehicle.is_some() {
        s.push_str("<li><a href=\"#vehicle\">vehicle model</a></li>");
    }
    for e in scenarios {
        let _ = write!(
            s,
            "<li><a href=\"#sc-{0}\">scenario {0}</a></li>",
            esc(&e.name)
        );
    }
    s.push_str("</ul>");
    for d in design["subsystems"].as_array().into_iter().flatten() {
        subsystem(&mut s, d);
    }
    if let Some(text) = vehicle {
        let _ = write!(
            s,
            "<h2 id=\"vehicle\">Vehicle model</h2><p>Trim, linearisation against the subsystems' \
             design models, eigenvalues with the sensitivity matrix of Sec. 4.3.2 and the mode \
             classes (as <code>hac analyze</code> prints them).</p><pre>{}</pre>",
            esc(text)
        );
    }
    s.push_str("<h2>Scenarios</h2>");
    // The scenarios with a figure: only those can be overlaid on another's.
    let charted: Vec<&str> = scenarios
        .iter()
        .filter(|e| e.chart.is_some())
        .map(|e| e.name.as_str())
        .collect();
    for e in scenarios {
        scenario(&mut s, e, &charted);
    }
    s.push_str("</body></html>\n");
    s
}

/// A value or a dash: the overview never shows "null" for what a subsystem or a run does not have.
fn or_dash(v: Option<String>) -> String {
    v.unwrap_or_else(|| "\u{2014}".to_string())
}

/// A gain-margin interval in dB from design.json (`null` edges are unbounded).
fn gm_text(mg: &Value) -> Option<String> {
    let edge = |i: usize, inf: &str| {
        mg["gm_db"][i]
            .as_f64()
            .map_or(inf.to_string(), |v| format!("{v:.1}"))
    };
    mg.get("gm_db")?;
    Some(format!("{} .. {}", edge(0, "-inf"), edge(1, "+inf")))
}

/// The largest peak deflection and rate of the surfaces, as "name value unit": the vehicle's
/// surface states (`surface.*`, `surface_rate.*`) where it has them, else the linear model's
/// actuator states (`*.position`, `*.rate`) or outputs (`*.actual`), else the commanded inputs
/// (`u_*`, what reaches the surfaces of a plant without actuators). A rate only where the plant
/// has it as a state.
fn surface_peaks(m: &Metrics) -> (Option<String>, Option<String>) {
    let largest = |pick: &dyn Fn(&str) -> bool| {
        m.peaks
            .iter()
            .filter(|(n, _, _)| pick(n))
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(n, u, p)| format!("{} {} {}", esc(n), fmt_num(*p), esc(u)))
    };
    let deflection = largest(&|n| n.starts_with("surface."))
        .or_else(|| largest(&|n| n.ends_with(".position")))
        .or_else(|| largest(&|n| n.ends_with(".actual")))
        .or_else(|| largest(&|n| n.starts_with("u_")));
    let rate =
        largest(&|n| n.starts_with("surface_rate.")).or_else(|| largest(&|n| n.ends_with(".rate")));
    (deflection, rate)
}

/// The overview at the top (issue 21, item 1): per subsystem the certificate's verdict and the
/// margins, per scenario its verdict against the expectation, divergence time, tracking error and
/// limiter activity, each linked to its section.
fn overview(s: &mut String, design: &Value, scenarios: &[ScenarioEntry]) {
    s.push_str(
        "<table class=\"overview\"><tr><th>subsystem</th><th>certificate</th><th>soft checks \
         not met</th><th>input</th><th>gain margin, inner loop [dB]</th><th>gain margin, whole \
         loop [dB]</th><th>phase margin, whole loop [deg]</th></tr>",
    );
    for d in design["subsystems"].as_array().into_iter().flatten() {
        let name = d["name"].as_str().unwrap_or("?");
        let holds = d["certificate"]["holds"].as_bool() == Some(true);
        let soft = d["certificate"]["checks"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|c| c["hard"].as_bool() == Some(false) && c["holds"].as_bool() == Some(false))
            .count();
        let inner = d["margins"]["output_feedback"]
            .as_array()
            .cloned()
            .unwrap_or_default();
        let whole = d["margins"]["whole_loop"]
            .as_array()
            .cloned()
            .unwrap_or_default();
        let rows = inner.len().max(1);
        for i in 0..rows {
            let head = if i == 0 {
                format!(
                    "<td rowspan=\"{rows}\"><a href=\"#sub-{0}\">{0}</a></td><td rowspan=\"{rows}\" class=\"{1}\">{2}</td><td rowspan=\"{rows}\">{soft}</td>",
                    esc(name),
                    if holds { "pass" } else { "fail" },
                    if holds { "holds" } else { "fails" }
                )
            } else {
                String::new()
            };
            let input = inner.get(i).and_then(|m| m["input"].as_str()).map(esc);
            let w = whole.get(i);
            let _ = write!(
                s,
                "<tr>{head}<td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                or_dash(input),
                or_dash(inner.get(i).and_then(gm_text)),
                or_dash(w.and_then(gm_text)),
                or_dash(
                    w.and_then(|m| m["pm_deg"].as_f64())
                        .map(|v| format!("{v:.1}"))
                )
            );
        }
    }
    s.push_str("</table>");
    s.push_str(
        "<table class=\"overview\"><tr><th>scenario</th><th>verdict</th><th>expected</th>\
         <th>diverged at [s]</th><th>largest rms tracking error</th><th>peak surface \
         deflection</th><th>peak surface rate</th><th>limiter active</th></tr>",
    );
    for e in scenarios {
        let link = format!("<a href=\"#sc-{0}\">{0}</a>", esc(&e.name));
        let Some(f) = e.flight else {
            let _ = write!(
                s,
                "<tr><td>{link}</td><td class=\"fail\">not flown</td>{}</tr>",
                "<td>\u{2014}</td>".repeat(6)
            );
            continue;
        };
        let ok = f.as_expected();
        let expected = match f.expect {
            hac_dsl::spec::Expect::Completes => "completes".to_string(),
            hac_dsl::spec::Expect::Diverges { before: None } => "diverges".to_string(),
            hac_dsl::spec::Expect::Diverges { before: Some(t) } => {
                format!("diverges before {t} s")
            }
        };
        let m = f.metrics.as_ref();
        let worst = m.and_then(|m| {
            m.tracking
                .iter()
                .max_by(|a, b| a.2.total_cmp(&b.2))
                .map(|(n, u, all, _)| format!("{} {} {}", esc(n), fmt_num(*all), esc(u)))
        });
        let limiter = m.and_then(|m| {
            m.limiter
                .iter()
                .map(|(_, frac, _)| *frac)
                .reduce(f64::max)
                .map(|f| format!("{:.1} %", 100.0 * f))
        });
        let (deflection, rate) = m.map_or((None, None), surface_peaks);
        let _ = write!(
            s,
            "<tr><td>{link}</td><td class=\"{}\">{}</td><td>{expected}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            if ok { "pass" } else { "fail" },
            if ok { "as expected" } else { "NOT as expected" },
            or_dash(f.outcome.diverged_at.map(|t| format!("{t:.3}"))),
            or_dash(worst),
            or_dash(deflection),
            or_dash(rate),
            or_dash(limiter)
        );
    }
    s.push_str("</table>");
}

fn subsystem(s: &mut String, d: &Value) {
    let name = d["name"].as_str().unwrap_or("?");
    let _ = write!(s, "<h2 id=\"sub-{0}\">Subsystem {0}</h2>", esc(name));
    // Dimensions.
    s.push_str("<table><tr>");
    if let Some(o) = d["dims"].as_object() {
        for (k, v) in o {
            // A dimension the subsystem does not have (no outer loop) is a dash, not "null".
            let v = if v.is_null() {
                "\u{2014}".to_string()
            } else {
                esc(&v.to_string())
            };
            let _ = write!(s, "<th>{}</th><td>{v}</td>", esc(k));
        }
    }
    s.push_str("</tr></table>");
    // Assumptions.
    s.push_str("<h3>Assumptions</h3><table><tr><th>id</th><th>statement</th><th>numbers</th></tr>");
    for a in d["assumptions"].as_array().into_iter().flatten() {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(a["id"].as_str().unwrap_or("")),
            esc(a["statement"].as_str().unwrap_or("")),
            esc(a["detail"].as_str().unwrap_or(""))
        );
    }
    s.push_str("</table>");
    // Gains.
    s.push_str("<h3>Gains</h3><table>");
    let inner = &d["inner"];
    for k in ["Kx", "S1", "L", "X", "Gamma"] {
        if !inner[k].is_null() {
            let _ = write!(s, "<tr><th>{k}</th><td>{}</td></tr>", matrix(&inner[k]));
        }
    }
    let outer = &d["outer"];
    if !outer.is_null() {
        for k in ["Kbar", "XD", "Pg", "Sg", "Lg", "Ly"] {
            if !outer[k].is_null() {
                let _ = write!(s, "<tr><th>{k}</th><td>{}</td></tr>", matrix(&outer[k]));
            }
        }
    }
    for l in d["limiter"].as_array().into_iter().flatten() {
        let n = l["name"].as_str().unwrap_or("");
        let _ = write!(
            s,
            "<tr><th>K_lim ({})</th><td>{}</td></tr>",
            esc(n),
            matrix(&l["Klim"])
        );
    }
    s.push_str("</table>");
    // Eigenvalues.
    let m = &d["modes"];
    let mut sets: Vec<(&str, &Value, &str)> = vec![
        ("reference model A_m", &m["reference_model"], ""),
        ("error dynamics A + LC", &m["error_dynamics"], ""),
        ("nominal loop with B_gd, outer open", &m["coupled"], ""),
    ];
    if !outer.is_null() {
        sets.push((
            "outer forward loop Abar_m",
            &outer["Abar_m_eigenvalues"],
            "",
        ));
        sets.push(("A_g + L_g C_g", &outer["Ag_LgCg_eigenvalues"], ""));
    }
    s.push_str("<h3>Eigenvalues</h3>");
    s.push_str(&eig_plot(&sets));
    // Margins.
    s.push_str("<h3>Loop-at-input margins</h3><table><tr><th>loop</th><th>input</th><th>gain margin [dB] (down, up)</th><th>phase margin [deg]</th><th>crossover [rad/s]</th></tr>");
    for (what, key) in [
        ("state feedback", "state_feedback"),
        ("output feedback", "output_feedback"),
        ("whole loop (outer closed)", "whole_loop"),
    ] {
        for mg in d["margins"][key].as_array().into_iter().flatten() {
            let gm: Vec<String> = mg["gm_db"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|x| x.as_f64().map_or("inf".into(), |v| format!("{v:.2}")))
                .collect();
            let _ = write!(
                s,
                "<tr><td>{what}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(mg["input"].as_str().unwrap_or("")),
                esc(&gm.join(", ")),
                mg["pm_deg"]
                    .as_f64()
                    .map_or("inf".into(), |v| format!("{v:.2}")),
                mg["crossover_rad_s"]
                    .as_f64()
                    .map_or("-".into(), |v| format!("{v:.3}"))
            );
        }
    }
    s.push_str("</table>");
    // Certificate.
    let holds = d["certificate"]["holds"].as_bool() == Some(true);
    let _ = write!(
        s,
        "<h3>Certificate: {}</h3><table><tr><th></th><th>check</th><th>value</th><th>needs</th><th>source</th><th>note</th></tr>",
        if holds { "<span class=\"pass\">holds</span>" } else { "<span class=\"fail\">fails</span>" }
    );
    for c in d["certificate"]["checks"].as_array().into_iter().flatten() {
        let ok = c["holds"].as_bool() == Some(true);
        let hard = c["hard"].as_bool() == Some(true);
        let mark = match (ok, hard) {
            (true, _) => "<span class=\"pass\">pass</span>",
            (false, true) => "<span class=\"fail\">FAIL</span>",
            (false, false) => "<span class=\"warn\">warn</span>",
        };
        // A value a check does not have (a margin without a crossing: unbounded) is a dash.
        let num = |v: &Value| match v {
            Value::Null => "\u{2014}".to_string(),
            v => v.as_f64().map_or_else(|| v.to_string(), fmt_num),
        };
        let _ = write!(
            s,
            "<tr><td>{mark}</td><td>{}</td><td>{}</td><td>{} {}</td><td>{}</td><td>{}</td></tr>",
            esc(c["name"].as_str().unwrap_or("")),
            num(&c["value"]),
            esc(c["relation"].as_str().unwrap_or("")),
            num(&c["bound"]),
            esc(c["source"].as_str().unwrap_or("")),
            esc(c["note"].as_str().unwrap_or(""))
        );
    }
    s.push_str("</table>");
}

fn scenario(s: &mut String, e: &ScenarioEntry, charted: &[&str]) {
    let _ = write!(s, "<h3 id=\"sc-{0}\">{0}</h3>", esc(&e.name));
    if let Some(d) = &e.description {
        let _ = write!(s, "<p>{}</p>", esc(d));
    }
    let Some(f) = e.flight else {
        let _ = write!(
            s,
            "<p class=\"fail\">not flown: {}</p>",
            esc(e.error.as_deref().unwrap_or("unknown error"))
        );
        return;
    };
    let class = if f.as_expected() { "pass" } else { "fail" };
    let _ = write!(s, "<p class=\"{class}\">{}</p>", esc(&f.verdict()));
    if let Some(chart) = &e.chart {
        let events = &f.header.events;
        if !events.is_empty() {
            let list: Vec<String> = events
                .iter()
                .map(|(t, l)| format!("{} s: {}", fmt_num(*t), esc(l)))
                .collect();
            let _ = write!(
                s,
                "<p class=\"small\">Events (dashed grey lines): {}.</p>",
                list.join("; ")
            );
        }
        let (shown, missing): (Vec<&String>, Vec<&String>) = e
            .compare
            .iter()
            .partition(|c| charted.contains(&c.as_str()));
        let links = |names: &[&String]| {
            names
                .iter()
                .map(|c| format!("<a href=\"#sc-{0}\">{0}</a>", esc(c)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        if !shown.is_empty() {
            let _ = write!(
                s,
                "<p class=\"small\">Overlaid on the same axes: {} (solid, in the colour the \
                 legend gives).</p>",
                links(&shown)
            );
        }
        if !missing.is_empty() {
            let _ = write!(
                s,
                "<p class=\"small warn\">Not overlaid (no figure: not flown, or its figure \
                 could not be drawn): {}.</p>",
                links(&missing)
            );
        }
        let _ = write!(
            s,
            "<p class=\"small\">Drag: zoom in time; wheel: zoom about the cursor; shift+drag: \
             pan; double-click: the whole run; click a legend entry to hide it. Curves: per \
             pixel column the minimum and maximum (peaks kept; times within 1/{} of the run, \
             values within 1/{} of their local range).</p><div class=\"fig\" id=\"fig-{2}\"></div>\
             <noscript><p>The figures need JavaScript; the static ones are {2}.png and {2}.svg.\
             </p></noscript>",
            crate::chart::COLUMNS,
            crate::chart::ERROR_DIVISOR,
            esc(&e.name)
        );
        s.push_str(&script(&format!("hac.add({chart});")));
    }
    // Folded while the scenario flew, from every recorded sample ([`crate::metrics`]).
    if let Some(m) = &f.metrics {
        metric_tables(s, m);
    }
    if !e.files.is_empty() {
        let links: Vec<String> = e
            .files
            .iter()
            .map(|f| format!("<a href=\"{0}\">{0}</a>", esc(f)))
            .collect();
        let _ = write!(s, "<p class=\"small\">files: {}</p>", links.join(", "));
    }
}

/// A scenario's metrics: tracking errors, limiter activity, limited states, peaks.
fn metric_tables(s: &mut String, m: &Metrics) {
    if !m.tracking.is_empty() {
        s.push_str("<table><tr><th>commanded output</th><th>rms error</th><th>rms error, last 20 %</th></tr>");
        for (n, u, all, late) in &m.tracking {
            let _ = write!(
                s,
                "<tr><td>{}</td><td>{} {}</td><td>{} {}</td></tr>",
                esc(n),
                fmt_num(*all),
                esc(u),
                fmt_num(*late),
                esc(u)
            );
        }
        s.push_str("</table>");
    }
    for (name, frac, max) in &m.limiter {
        let _ = write!(
            s,
            "<p>Limiter ({}) active (gamma &gt; 0) {:.1} % of the time, max gamma {:.3}.</p>",
            esc(name),
            100.0 * frac,
            max
        );
    }
    for (n, u, edge, reference, plant) in &m.limited {
        let _ = write!(
            s,
            "<p>Limited state {}: set {} {u} (outer edge, about the operating point); peak \
             |deviation| of the reference model (what the limiter acts on) {} {u}, of the plant \
             {} {u}.</p>",
            esc(n),
            fmt_num(*edge),
            fmt_num(*reference),
            fmt_num(*plant),
            u = esc(u)
        );
    }
    s.push_str("<table><tr><th>signal</th><th>peak |value|</th></tr>");
    for (n, u, p) in &m.peaks {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{} {}</td></tr>",
            esc(n),
            fmt_num(*p),
            esc(u)
        );
    }
    s.push_str("</table>");
}
