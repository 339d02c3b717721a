//! Figures of a flown scenario in the thesis's style: one panel per state and input against
//! time, commands dashed over the output they command, limiter sets shaded (with the reference
//! model's value of the limited state dashed), events marked.
//! PNG and SVG files, for papers; the HTML report draws the same panels ([`layout`]) as
//! interactive charts. The font is embedded (DejaVu Sans Condensed, assets/fonts) so rendering
//! needs no system font library. The data is a [`Figure`], gathered as the scenario flies: at
//! most 4002 points per curve, peaks kept ([`crate::figure`]).

use std::path::Path;
use std::sync::OnceLock;

use crate::figure::Figure;
use plotters::coord::Shift;
use plotters::prelude::*;

const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSansCondensed.ttf");
pub(crate) const FAMILY: &str = "sans-serif";
const PANEL_H: u32 = 190;
const WIDTH: u32 = 1200;

pub(crate) fn register_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .map_err(|_| "the embedded font is not a valid TrueType font".to_string())
    })
    .clone()
}

/// One panel of a figure, as columns: a signal and, dashed over it, its command, the reference
/// model's value when it is limited, or both. Shared by the static figures and the report's
/// interactive charts ([`crate::chart`]) so that both show the same panels.
pub struct Layout {
    /// `name [unit]`.
    pub label: String,
    /// Column of the signal.
    pub main: usize,
    /// Columns drawn dashed over it.
    pub overlays: Vec<usize>,
    /// Limiter annulus (centre, inside, outside) in display units.
    pub band: Option<(f64, f64, f64)>,
}

/// The panels of a figure: every plant state (or those in `only`), every input, gamma.
pub fn layout(fig: &Figure, only: &[String]) -> Vec<Layout> {
    let trace = &fig.header;
    let mut out = Vec::new();
    for (j, c) in trace.columns.iter().enumerate().skip(1) {
        let n = c.name.as_str();
        // Commands are drawn over what they command; gamma gets its own panel.
        let derived =
            trace.derived.iter().any(|d| d == n) && !trace.gamma_columns.iter().any(|g| g == n);
        if derived || (!only.is_empty() && !only.iter().any(|o| o == n)) {
            continue;
        }
        // The dashed overlays: the command of a commanded output and the reference model's
        // value of a limited state (what the limiter acts on; the set is shaded).
        let overlays = trace
            .tracks
            .iter()
            .chain(&trace.references)
            .filter(|(_, s)| s == n)
            .filter_map(|(over, _)| trace.index(over))
            .collect();
        let band = trace.bands.iter().find(|b| b.column == n).map(|b| {
            (
                b.centre * c.per_base,
                b.inside * c.per_base,
                b.outside * c.per_base,
            )
        });
        let label = match &c.unit {
            Some(u) if !u.is_empty() => format!("{n} [{u}]"),
            _ => n.to_string(),
        };
        out.push(Layout {
            label,
            main: j,
            overlays,
            band,
        });
    }
    out
}

/// A panel's curves, as (t, value) points in display units.
struct Panel {
    label: String,
    main: Vec<(f64, f64)>,
    overlays: Vec<Vec<(f64, f64)>>,
    band: Option<(f64, f64, f64)>,
}

fn panels(fig: &Figure, only: &[String]) -> Vec<Panel> {
    layout(fig, only)
        .into_iter()
        .map(|l| Panel {
            main: fig.curve(l.main),
            overlays: l.overlays.iter().map(|&j| fig.curve(j)).collect(),
            label: l.label,
            band: l.band,
        })
        .collect()
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
    title: &str,
    only: &[String],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let trace = &fig.header;
    let span = fig.time_span();
    let (t0, t1) = (
        span.map_or(0.0, |s| s.0),
        span.map_or(1.0, |s| s.1).max(1e-9),
    );
    let ps = panels(fig, only);
    let title = crate::report::xml_safe(title);
    let root = root.titled(&title, (FAMILY, 22)).map_err(e)?;
    let root = if trace.events.is_empty() {
        root
    } else {
        let events: Vec<String> = trace
            .events
            .iter()
            .map(|(t, l)| format!("{t} s: {}", crate::report::xml_safe(l)))
            .collect();
        let text = format!("events (dashed grey lines): {}", events.join(";  "));
        root.titled(&text, (FAMILY, 14)).map_err(e)?
    };
    let cols = if ps.len() > 4 { 2 } else { 1 };
    let rows = ps.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    for (p, area) in ps.iter().zip(areas.iter()) {
        let finite = p
            .main
            .iter()
            .chain(p.overlays.iter().flatten())
            .map(|p| p.1)
            .filter(|v| v.is_finite());
        let (mut lo, mut hi) = extent(finite);
        if let Some((c, _, out)) = p.band {
            lo = lo.min(c - out);
            hi = hi.max(c + out);
        }
        let (lo, hi, pad) = padded(lo, hi);
        let mut chart = ChartBuilder::on(area)
            .margin(6)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .caption(&p.label, (FAMILY, 16))
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .label_style((FAMILY, 12))
            .axis_desc_style((FAMILY, 12))
            .x_labels(12)
            .y_labels(6)
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(225, 225, 225))
            .draw()
            .map_err(e)?;
        if let Some((c, inside, outside)) = p.band {
            let shade = RGBColor(255, 200, 120).mix(0.35);
            for s in [1.0, -1.0] {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(t0, c + s * inside), (t1, c + s * outside)],
                        shade.filled(),
                    )))
                    .map_err(e)?;
            }
        }
        for &(te, _) in &trace.events {
            chart
                .draw_series(DashedLineSeries::new(
                    [(te, lo - pad), (te, hi + pad)],
                    4,
                    4,
                    RGBColor(120, 120, 120).stroke_width(1),
                ))
                .map_err(e)?;
        }
        chart
            .draw_series(LineSeries::new(
                p.main.iter().copied(),
                BLUE.stroke_width(2),
            ))
            .map_err(e)?;
        for c in &p.overlays {
            chart
                .draw_series(DashedLineSeries::new(
                    c.iter().copied(),
                    8,
                    5,
                    RED.stroke_width(2),
                ))
                .map_err(e)?;
        }
    }
    root.present().map_err(e)
}

/// The lowest and highest of `values` (infinite, the wrong way round, when there are none).
pub(crate) fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    })
}

/// The y range a panel draws: `lo..hi` (-1..1 when either is not finite: no values) and the
/// margin to add on each side, so that a flat curve is not drawn on the frame.
pub(crate) fn padded(lo: f64, hi: f64) -> (f64, f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    (
        lo,
        hi,
        ((hi - lo) * 0.08).max(1e-9 * hi.abs().max(1.0)).max(1e-12),
    )
}

/// The figure as an SVG document.
fn svg(fig: &Figure, title: &str, only: &[String]) -> Result<String, String> {
    register_font()?;
    let mut s = String::new();
    {
        let h = height(fig, only);
        let root = SVGBackend::with_string(&mut s, (WIDTH, h)).into_drawing_area();
        draw(root, fig, title, only)?;
    }
    Ok(s)
}

fn height(fig: &Figure, only: &[String]) -> u32 {
    let n = panels(fig, only).len();
    let rows = n.div_ceil(if n > 4 { 2 } else { 1 }).max(1) as u32;
    70 + rows * PANEL_H
}

/// Write `stem.png` and `stem.svg` (the figure's `plot` columns), the static figures for papers
/// (the report draws its own interactive charts from the same panels, [`crate::chart`]).
pub fn write(fig: &Figure, title: &str, stem: &Path) -> Result<(), String> {
    register_font()?;
    let only = &fig.header.plot;
    let svg_text = svg(fig, title, only)?;
    crate::atomic::write(&stem.with_extension("svg"), &svg_text).map_err(|e| e.to_string())?;
    let h = height(fig, only);
    // Drawn to a temporary sibling and renamed: a figure is whole or absent.
    let png = stem.with_extension("png");
    let tmp = crate::atomic::partial_path(&png);
    let drawn = {
        let root = BitMapBackend::new(&tmp, (WIDTH, h)).into_drawing_area();
        draw(root, fig, title, only)
    };
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(format!("{}: {e}", png.display()));
    }
    crate::atomic::commit(&tmp, &png).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use hac_runtime::sim::{Column, Trace};

    use super::panels;
    use crate::figure::Figure;

    fn column(name: &str) -> Column {
        Column {
            name: name.into(),
            unit: None,
            per_base: 1.0,
        }
    }

    #[test]
    fn a_commanded_and_limited_state_gets_both_overlays() {
        let names = ["t", "h", "cmd_h", "ref_h"];
        let mut tr = Trace::new(&[], &[], &[], 1, &|_| None).unwrap();
        tr.columns = names.iter().map(|s| column(s)).collect();
        tr.data = vec![0.0, 1.0, 2.0, 3.0, 1.0, 1.5, 2.5, 3.5];
        tr.derived = vec!["cmd_h".into(), "ref_h".into()];
        tr.tracks = vec![("cmd_h".into(), "h".into())];
        tr.references = vec![("ref_h".into(), "h".into())];
        let ps = panels(&Figure::of_trace(&tr), &[]);
        assert_eq!(ps.len(), 1, "overlays are not panels of their own");
        assert_eq!(
            ps[0].overlays,
            vec![vec![(0.0, 2.0), (1.0, 2.5)], vec![(0.0, 3.0), (1.0, 3.5)]]
        );
    }
}
