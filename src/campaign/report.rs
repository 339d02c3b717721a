//! A whole campaign's figures and page: the envelopes of the trajectories with the nominal
//! flight, the failure map over the two parameters that most move the verdict, and
//! `report.html` (the summary's numbers, the worst samples, both figures inlined). Written by
//! the one-process run and by a merge, from the files that are the same either way.

use std::fmt::Write as _;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::envelope::{Envelope, Envelopes};
use super::rows::{Row, Status};
use super::summary::Summary;
use crate::plot::{register_font, FAMILY};
use crate::report::esc;

const WIDTH: u32 = 1100;
const PANEL_H: u32 = 200;

/// The two varied quantities whose values most move the verdict: the largest |correlation|
/// between a quantity and the failure indicator over the flown samples (or, when every sample
/// has the same verdict, the first metric), ties to the earlier. With one quantity, it and the
/// first metric.
pub fn influential(rows: &[Row]) -> (usize, Option<usize>) {
    let flown: Vec<&Row> = rows.iter().filter(|r| r.status != Status::Error).collect();
    let d = flown.first().map_or(0, |r| r.values.len());
    let fail: Vec<f64> = flown
        .iter()
        .map(|r| f64::from(u8::from(r.status.failure())))
        .collect();
    let first_metric: Vec<f64> = flown
        .iter()
        .map(|r| r.metrics.first().copied().unwrap_or(f64::NAN))
        .collect();
    let target = if fail.iter().any(|&f| f != fail[0]) {
        fail
    } else {
        first_metric
    };
    let corr = |k: usize| -> f64 {
        let pairs: Vec<(f64, f64)> = (flown.iter().zip(&target))
            .map(|(r, &y)| (r.values[k], y))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let n = pairs.len() as f64;
        if n < 2.0 {
            return 0.0;
        }
        let (mx, my) = pairs
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for (x, y) in &pairs {
            sxy += (x - mx) * (y - my);
            sxx += (x - mx) * (x - mx);
            syy += (y - my) * (y - my);
        }
        if sxx == 0.0 || syy == 0.0 {
            0.0
        } else {
            (sxy / (sxx * syy).sqrt()).abs()
        }
    };
    let mut ks: Vec<usize> = (0..d).collect();
    ks.sort_by(|a, b| corr(*b).total_cmp(&corr(*a)).then(a.cmp(b)));
    (ks.first().copied().unwrap_or(0), ks.get(1).copied())
}

fn envelopes_draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    env: &Envelopes,
    title: &str,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let root = root
        .titled(&crate::report::xml_safe(title), (FAMILY, 20))
        .map_err(e)?;
    let s = &env.samples;
    let n = s.signals.len().max(1);
    let cols = if n > 3 { 2 } else { 1 };
    let areas = root.split_evenly((n.div_ceil(cols), cols));
    for (k, area) in areas.iter().enumerate().take(s.signals.len()) {
        let (name, unit) = &s.signals[k];
        let nominal: Vec<(f64, f64)> = env
            .nominal
            .as_ref()
            .map(|nm| mid(nm, k))
            .unwrap_or_default();
        let vals = (s.lo[k].iter().chain(&s.hi[k]))
            .copied()
            .chain(nominal.iter().map(|p| p.1))
            .filter(|v| v.is_finite());
        let (lo, hi) = crate::plot::extent(vals);
        let (lo, hi, pad) = crate::plot::padded(lo, hi);
        let label = if unit.is_empty() {
            name.clone()
        } else {
            format!("{name} [{unit}]")
        };
        let mut chart = ChartBuilder::on(area)
            .margin(6)
            .x_label_area_size(32)
            .y_label_area_size(64)
            .caption(crate::report::xml_safe(&label), (FAMILY, 15))
            .build_cartesian_2d(0.0..s.duration, (lo - pad)..(hi + pad))
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .label_style((FAMILY, 12))
            .axis_desc_style((FAMILY, 12))
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .map_err(e)?;
        // The band between the lowest and highest value of each bin, as one polygon per run of
        // bins that some sample reached.
        let mut run: Vec<usize> = Vec::new();
        let mut flush = |run: &mut Vec<usize>| -> Result<(), String> {
            if run.is_empty() {
                return Ok(());
            }
            let mut pts: Vec<(f64, f64)> = run.iter().map(|&b| (s.time(b), s.hi[k][b])).collect();
            pts.extend(run.iter().rev().map(|&b| (s.time(b), s.lo[k][b])));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    pts,
                    RGBColor(90, 140, 230).mix(0.35).filled(),
                )))
                .map_err(e)?;
            run.clear();
            Ok(())
        };
        for b in 0..s.lo[k].len() {
            if s.lo[k][b].is_finite() && s.hi[k][b].is_finite() {
                run.push(b);
            } else {
                flush(&mut run)?;
            }
        }
        flush(&mut run)?;
        if !nominal.is_empty() {
            chart
                .draw_series(LineSeries::new(nominal, BLACK.stroke_width(2)))
                .map_err(e)?;
        }
    }
    root.present().map_err(e)
}

/// The nominal flight's curve: each bin's midpoint.
fn mid(nm: &Envelope, k: usize) -> Vec<(f64, f64)> {
    (0..nm.lo[k].len())
        .filter(|&b| nm.lo[k][b].is_finite())
        .map(|b| (nm.time(b), 0.5 * (nm.lo[k][b] + nm.hi[k][b])))
        .collect()
}

fn map_draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    names: &[String],
    rows: &[Row],
    (kx, ky): (usize, Option<usize>),
    metric: &str,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let y_of = |r: &Row| match ky {
        Some(k) => r.values[k],
        None => r.metrics.first().copied().unwrap_or(f64::NAN),
    };
    let flown: Vec<&Row> = rows.iter().filter(|r| r.status != Status::Error).collect();
    let range = |f: &dyn Fn(&Row) -> f64| {
        let (a, b) = crate::plot::extent(flown.iter().map(|r| f(r)).filter(|v| v.is_finite()));
        if a.is_finite() && b > a {
            let p = 0.04 * (b - a);
            (a - p, b + p)
        } else if a.is_finite() {
            (a - 1.0, a + 1.0)
        } else {
            (0.0, 1.0)
        }
    };
    let (x0, x1) = range(&|r: &Row| r.values[kx]);
    let (y0, y1) = range(&y_of);
    let ylabel = ky.map_or(metric.to_string(), |k| names[k].clone());
    let mut chart = ChartBuilder::on(&root)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .caption(
            "failure map: completed (green), beyond a fail limit (orange), diverged (red); \
             hollow: outside the certified set",
            (FAMILY, 15),
        )
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(crate::report::xml_safe(&names[kx]))
        .y_desc(crate::report::xml_safe(&ylabel))
        .label_style((FAMILY, 12))
        .axis_desc_style((FAMILY, 13))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(230, 230, 230))
        .draw()
        .map_err(e)?;
    for r in &flown {
        let (x, y) = (r.values[kx], y_of(r));
        if !x.is_finite() || !y.is_finite() {
            continue;
        }
        let colour = match r.status {
            Status::Completed => RGBColor(30, 150, 60),
            Status::Failed => RGBColor(230, 140, 0),
            _ => RGBColor(210, 30, 30),
        };
        let style = if r.certificate.starts_with("outside") {
            colour.stroke_width(2)
        } else {
            colour.filled()
        };
        chart
            .draw_series(std::iter::once(Circle::new((x, y), 4, style)))
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// An SVG document drawn by `f` on a `w` x `h` canvas.
fn svg(
    w: u32,
    h: u32,
    f: impl FnOnce(DrawingArea<SVGBackend, Shift>) -> Result<(), String>,
) -> Result<String, String> {
    register_font()?;
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
        f(root)?;
    }
    Ok(s)
}

fn png(
    path: &Path,
    w: u32,
    h: u32,
    f: impl FnOnce(DrawingArea<BitMapBackend, Shift>) -> Result<(), String>,
) -> Result<(), String> {
    let tmp = crate::atomic::partial_path(path);
    let drawn = {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        f(root)
    };
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(format!("{}: {e}", path.display()));
    }
    crate::atomic::commit(&tmp, path).map_err(|e| e.to_string())
}

/// Write `envelopes.{svg,png}`, `failure_map.{svg,png}` and `report.html` in `dir`.
pub fn write(
    dir: &Path,
    summary: &Summary,
    varied: &[String],
    metrics: &[String],
    rows: &[Row],
    env: &Envelopes,
    search: Option<&super::search::Found>,
) -> Result<(), String> {
    register_font()?;
    let m = summary.manifest;
    let title = format!(
        "campaign {}: scenario {}, {} samples ({})",
        m.campaign, m.scenario, m.samples, m.sampling
    );
    let n = env.samples.signals.len().max(1);
    let eh = 60 + n.div_ceil(if n > 3 { 2 } else { 1 }) as u32 * PANEL_H;
    let env_title = format!(
        "{title}: envelope of the {} samples that did not diverge (band), nominal (black)",
        env.samples.samples
    );
    let env_svg = svg(WIDTH, eh, |r| envelopes_draw(r, env, &env_title))?;
    crate::atomic::write(&dir.join("envelopes.svg"), &env_svg).map_err(|e| e.to_string())?;
    png(&dir.join("envelopes.png"), WIDTH, eh, |r| {
        envelopes_draw(r, env, &env_title)
    })?;
    let samples: Vec<Row> = rows.iter().filter(|r| r.index.is_some()).cloned().collect();
    let axes = influential(&samples);
    let metric = metrics.first().cloned().unwrap_or_default();
    let map_svg = svg(800, 600, |r| map_draw(r, varied, &samples, axes, &metric))?;
    crate::atomic::write(&dir.join("failure_map.svg"), &map_svg).map_err(|e| e.to_string())?;
    png(&dir.join("failure_map.png"), 800, 600, |r| {
        map_draw(r, varied, &samples, axes, &metric)
    })?;

    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\"><head><meta \
         charset=\"utf-8\"/><title>{t}</title><style>/*<![CDATA[*/{STYLE}/*]]>*/</style></head>\
         <body><h1>{t}</h1><p>spec <code>{spec}</code> (hash {hash}), seed {seed}; hac {hac}. \
         Rows: <a href=\"samples.csv\">samples.csv</a>, summary: \
         <a href=\"summary.json\">summary.json</a>, envelope: \
         <a href=\"envelope.json\">envelope.json</a>.</p>",
        t = esc(&title),
        spec = esc(&m.spec),
        hash = esc(&m.spec_hash),
        seed = m.seed,
        hac = esc(&m.hac),
    );
    h.push_str("<h2>What varies</h2><table><tr><th>quantity</th><th>distribution</th></tr>");
    for v in &m.vary {
        let d = if v.distribution == "normal" {
            format!("normal(mean {}, sd {})", v.lo, v.hi)
        } else {
            format!("uniform({}, {})", v.lo, v.hi)
        };
        let _ = write!(h, "<tr><td>{}</td><td>{}</td></tr>", esc(&v.name), esc(&d));
    }
    h.push_str("</table>");
    if !m.fail.is_empty() {
        let _ = write!(
            h,
            "<p>A completed sample fails beyond: {} (base units); a sample that diverges, \
             leaves a bound or integrates inaccurately fails always.</p>",
            esc(&m.fail.join("; "))
        );
    }
    let [lo, hi] = summary.failure_rate_95;
    let _ = write!(
        h,
        "<h2>Verdict</h2><table><tr><th>samples</th><th>completed</th><th>failed (limit)</th>\
         <th>diverged</th><th>could not fly</th><th>failure rate</th><th>95 % interval \
         (Wilson)</th></tr><tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
         <td class=\"{}\">{:.4}</td><td>[{lo:.4}, {hi:.4}]</td></tr></table>",
        summary.samples,
        summary.completed,
        summary.failed,
        summary.diverged,
        summary.errors,
        if summary.failed + summary.diverged == 0 {
            "pass"
        } else {
            "fail"
        },
        summary.failure_rate,
    );
    let _ = write!(
        h,
        "<table><tr><th></th><th>samples</th><th>failures</th></tr>\
         <tr><td>inside the certified set</td><td>{}</td><td>{}</td></tr>\
         <tr><td>outside it</td><td>{}</td><td>{}</td></tr>\
         <tr><td>not judged (physical uncertainty)</td><td>{}</td><td>{}</td></tr></table>",
        summary.inside_certificate.samples,
        summary.inside_certificate.failures,
        summary.outside_certificate.samples,
        summary.outside_certificate.failures,
        summary.not_judged.samples,
        summary.not_judged.failures,
    );
    if let Some(d) = &summary.first_divergence {
        let _ = write!(
            h,
            "<p>Earliest divergence: sample {} at {} s ({}), at {}.</p>",
            d.sample,
            d.t,
            esc(&d.cause),
            esc(&at_text(&d.at))
        );
    }
    h.push_str(
        "<h2>Worst samples</h2><table><tr><th>metric</th><th>value</th><th>sample</th><th>at</th>",
    );
    if summary.nominal.is_some() {
        h.push_str("<th>nominal</th>");
    }
    h.push_str("</tr>");
    for w in &summary.worst {
        let nominal = summary.nominal.as_ref().and_then(|n| {
            n.metrics
                .iter()
                .find(|(k, _)| *k == w.metric)
                .map(|(_, v)| *v)
        });
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td>{}</tr>",
            esc(&w.metric),
            super::rows::num(w.value),
            w.sample,
            esc(&at_text(&w.at)),
            nominal.map_or(String::new(), |v| format!(
                "<td>{}</td>",
                super::rows::num(v)
            ))
        );
    }
    h.push_str("</table>");
    if let Some(s) = search {
        let _ = write!(
            h,
            "<h2>Worst case found by search</h2><p>{} from sample {} ({}) to {} after {} \
             evaluations, at {}; its flight: {} (<a href=\"worst_case.csv\">worst_case.csv</a>).</p>",
            esc(&s.metric),
            s.start_sample,
            super::rows::num(s.start_value),
            super::rows::num(s.value),
            s.evaluations,
            esc(&at_text(&s.at)),
            esc(&s.outcome),
        );
    }
    let _ = writeln!(
        h,
        "<h2>Envelopes</h2>{}<h2>Failure map</h2><p class=\"small\">The two quantities whose \
         values correlate most with the verdict (or with the first metric when every sample has \
         the same verdict).</p>{}</body></html>",
        strip_xml_decl(&env_svg),
        strip_xml_decl(&map_svg)
    );
    crate::atomic::write(&dir.join("report.html"), &h).map_err(|e| e.to_string())
}

fn at_text(at: &[(String, f64)]) -> String {
    at.iter()
        .map(|(k, v)| format!("{k} = {}", super::rows::num(*v)))
        .collect::<Vec<_>>()
        .join(", ")
}

fn strip_xml_decl(s: &str) -> &str {
    match s.find("<svg") {
        Some(i) => &s[i..],
        None => s,
    }
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em;color:#222}\
table{border-collapse:collapse;margin:0.4em 0}td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px;text-align:left}\
.pass{color:#060;font-weight:bold}.fail{color:#b00;font-weight:bold}\
h2{border-bottom:2px solid #444;margin-top:2em}.small{font-size:12px;color:#555}svg{max-width:100%;height:auto}";
