//! A scenario's figure as the data of the report's interactive charts (issue 21): the panels of
//! the static figure ([`crate::plot::layout`]), each curve decimated and quantised so that a
//! report of every long nonlinear scenario stays small, and no peak is lost.
//!
//! The encoding, and its error bound, which `assets/report.js` decodes:
//! - The run's time span `[t0, t1]` is cut into [`COLUMNS`] equal buckets (one per pixel column
//!   of a report panel's plot area). Each bucket keeps the minimum and the maximum of the curve's
//!   points in it (the [`Figure`]'s points, every row's extremes among them), in time order,
//!   drawn at its first and third quarter. So every peak is kept with its exact value, moved in
//!   time by less than one bucket, `(t1 - t0) / COLUMNS`; a bucket with one point holds it once.
//! - The values are quantised to 16 bits per segment of [`SEGMENT`] buckets, between the
//!   segment's own minimum and maximum (so a divergence at the end of a run does not flatten the
//!   detail before it): the error of a decoded value is at most `(hi - lo) / (2 * 65534)` of its
//!   segment, plus rounding. The code 65535 stands for "no point" (an empty bucket or a value
//!   that is not finite), drawn as a gap bridged by the line.
//! - The codes are little-endian u16, base64 in the JSON.

use base64::Engine;
use serde_json::{json, Value};

use crate::figure::Figure;

/// Buckets per curve: one per pixel column of a panel's plot area in the report.
pub const COLUMNS: usize = 500;
/// Buckets per quantisation segment.
pub const SEGMENT: usize = 50;
/// The code of "no point".
pub const GAP: u16 = u16::MAX;
/// The largest code of a value.
const TOP: f64 = (u16::MAX - 1) as f64;
/// A decoded value is within `(hi - lo) / ERROR_DIVISOR` of its segment `[lo, hi]` (half a code
/// step), plus rounding.
pub const ERROR_DIVISOR: f64 = 2.0 * TOP;

/// A curve on the bucket grid: per bucket two values (time order), `None` where none.
pub fn decimate(points: &[(f64, f64)], t0: f64, t1: f64) -> Vec<Option<f64>> {
    let mut out = vec![None; 2 * COLUMNS];
    let span = t1 - t0;
    // Per bucket: (index, value) of the minimum and of the maximum.
    let mut ext: Vec<Option<[(usize, f64); 2]>> = vec![None; COLUMNS];
    for (i, &(t, v)) in points.iter().enumerate() {
        if !v.is_finite() {
            continue;
        }
        let b = if span > 0.0 {
            (((t - t0) / span * COLUMNS as f64).floor().max(0.0) as usize).min(COLUMNS - 1)
        } else {
            0
        };
        let e = ext[b].get_or_insert([(i, v), (i, v)]);
        if v < e[0].1 {
            e[0] = (i, v);
        }
        if v > e[1].1 {
            e[1] = (i, v);
        }
    }
    for (b, e) in ext.iter().enumerate() {
        if let Some([lo, hi]) = e {
            let (first, second) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
            out[2 * b] = Some(first.1);
            if first.0 != second.0 {
                out[2 * b + 1] = Some(second.1);
            }
        }
    }
    out
}

/// The values of `curve` quantised per segment: ([lo, hi] per segment, codes).
pub fn quantise(curve: &[Option<f64>]) -> (Vec<[f64; 2]>, Vec<u16>) {
    let mut segs = Vec::new();
    let mut codes = Vec::with_capacity(curve.len());
    for seg in curve.chunks(2 * SEGMENT) {
        let (lo, hi) = seg
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) };
        segs.push([lo, hi]);
        codes.extend(seg.iter().map(|v| match v {
            None => GAP,
            Some(_) if hi == lo => 0,
            Some(v) => ((v - lo) / (hi - lo) * TOP).round().clamp(0.0, TOP) as u16,
        }));
    }
    (segs, codes)
}

/// The inverse of [`quantise`], as `assets/report.js` computes it.
pub fn dequantise(segs: &[[f64; 2]], codes: &[u16]) -> Vec<Option<f64>> {
    codes
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let [lo, hi] = segs[i / (2 * SEGMENT)];
            (c != GAP).then(|| lo + (hi - lo) * (c as f64 / TOP))
        })
        .collect()
}

/// The chart data of a scenario's figure (`name`: the scenario; `title`: its description;
/// `compare`: the scenarios whose curves the report overlays).
pub fn data(fig: &Figure, name: &str, title: &str, compare: &[String]) -> Value {
    let (t0, t1) = fig.time_span().unwrap_or((0.0, 1.0));
    let trace = &fig.header;
    let panels = crate::plot::layout(fig, &trace.plot);
    let mut curves = serde_json::Map::new();
    let mut used: Vec<usize> = panels
        .iter()
        .flat_map(|p| std::iter::once(p.main).chain(p.overlays.iter().copied()))
        .collect();
    used.sort_unstable();
    used.dedup();
    for j in used {
        let (segs, codes) = quantise(&decimate(&fig.curve(j), t0, t1));
        let bytes: Vec<u8> = codes.iter().flat_map(|c| c.to_le_bytes()).collect();
        curves.insert(
            trace.columns[j].name.clone(),
            json!({
                "seg": segs,
                "q": base64::engine::general_purpose::STANDARD.encode(bytes),
            }),
        );
    }
    let col = |j: usize| trace.columns[j].name.clone();
    json!({
        "name": name,
        "title": crate::report::xml_safe(title),
        "t0": t0,
        "t1": t1,
        "n": COLUMNS,
        "seg": SEGMENT,
        "events": trace.events.iter().map(|(t, l)| json!([t, crate::report::xml_safe(l)])).collect::<Vec<_>>(),
        "panels": panels.iter().map(|p| json!({
            "label": crate::report::xml_safe(&p.label),
            "main": col(p.main),
            "over": p.overlays.iter().map(|&j| col(j)).collect::<Vec<_>>(),
            "band": p.band.map(|(c, i, o)| [c, i, o]),
        })).collect::<Vec<_>>(),
        "curves": curves,
        "compare": compare,
    })
}

/// `v` as JSON that may sit inside an inline `<script>` of a document that is both HTML and
/// well-formed XML: `<`, `>` and `&` (only ever inside strings) written as `\u` escapes, so
/// neither `</script>` nor `]]>` nor an entity can occur.
pub fn script_json(v: &Value) -> String {
    let s = v.to_string();
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A long run with a one-row spike, a divergence at the end and a gap: the spike's exact
    /// value survives decimation, and every decoded value is within its segment's stated bound
    /// of a value the curve took in that bucket.
    #[test]
    fn peaks_survive_and_the_error_is_within_the_stated_bound() {
        let n = 60_000;
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let v = if k == 12_345 {
                    7.5
                } else if k > 59_000 {
                    1e6 * (k - 59_000) as f64
                } else if (30_000..30_010).contains(&k) {
                    f64::NAN
                } else {
                    (t * 3.0).sin() * 0.1
                };
                (t, v)
            })
            .collect();
        let (t0, t1) = (0.0, (n - 1) as f64 * 1e-3);
        let grid = decimate(&pts, t0, t1);
        assert_eq!(grid.len(), 2 * COLUMNS);
        let (segs, codes) = quantise(&grid);
        let back = dequantise(&segs, &codes);
        // The spike is its segment's maximum: decoded to its value (code TOP maps to hi).
        assert!(
            back.iter().flatten().any(|&v| (v - 7.5).abs() < 1e-12),
            "spike lost"
        );
        for (i, (g, b)) in grid.iter().zip(&back).enumerate() {
            let [lo, hi] = segs[i / (2 * SEGMENT)];
            match (g, b) {
                (Some(g), Some(b)) => {
                    let bound = (hi - lo) / ERROR_DIVISOR * (1.0 + 1e-12) + 1e-15 * hi.abs();
                    assert!((g - b).abs() <= bound, "{i}: {g} vs {b}, bound {bound}");
                }
                (None, None) => {}
                _ => panic!("{i}: gap mismatch {g:?} {b:?}"),
            }
        }
        // The early segments keep their detail: 0.1-amplitude sine decoded to ~1e-6, not
        // flattened by the 1e9 at the end.
        let [lo, hi] = segs[0];
        assert!(hi - lo < 0.21, "{lo} {hi}");
    }

    /// A run shorter than the bucket count keeps each point (one per bucket at most), and a
    /// constant curve decodes exactly.
    #[test]
    fn short_and_constant_curves() {
        let pts: Vec<(f64, f64)> = (0..100).map(|k| (k as f64, 2.5)).collect();
        let grid = decimate(&pts, 0.0, 99.0);
        assert_eq!(grid.iter().flatten().count(), 100);
        let (segs, codes) = quantise(&grid);
        assert!(dequantise(&segs, &codes)
            .iter()
            .flatten()
            .all(|&v| v == 2.5));
    }

    #[test]
    fn script_json_has_no_markup() {
        let v = json!({"title": "a </script> ]]> & <b>"});
        let s = script_json(&v);
        assert!(
            !s.contains('<') && !s.contains('>') && !s.contains('&'),
            "{s}"
        );
        let back: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(back, v);
    }
}
