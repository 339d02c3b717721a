//! One row per flown sample, as CSV: what was drawn, whether the sample lies in the certified
//! set, how the flight ended and its numbers. The text of a number is its shortest round-trip
//! form, so a row read back and written again is the same bytes: the summary is always made from
//! rows read from text, whichever process flew them (one process, shards, a resumed run).

use std::io::Write;

/// How a sample's flight ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    /// Completed within every `fail` limit.
    Completed,
    /// Completed, but a `fail` limit was exceeded.
    Failed,
    /// Diverged, left a bound or integrated inaccurately.
    Diverged,
    /// Could not be flown (the vehicle refused the sample's uncertainty, the co-simulation
    /// failed): not a verdict on the controller.
    Error,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Failed => "failed",
            Status::Diverged => "diverged",
            Status::Error => "error",
        }
    }
    fn parse(s: &str) -> Option<Self> {
        [
            Status::Completed,
            Status::Failed,
            Status::Diverged,
            Status::Error,
        ]
        .into_iter()
        .find(|x| x.name() == s)
    }
    /// A failure of the controller (every status but completed and error).
    pub fn failure(self) -> bool {
        matches!(self, Status::Failed | Status::Diverged)
    }
}

/// One sample (or the nominal flight, `index: None`).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub index: Option<usize>,
    /// The varied quantities (base units), in the campaign's order.
    pub values: Vec<f64>,
    /// `inside`, `outside: WHY` or `not judged` (a physical uncertainty).
    pub certificate: String,
    pub status: Status,
    /// When the flight ended: its duration, or when it diverged.
    pub t_end: f64,
    pub cause: String,
    /// One per metric column (display units; NaN where unknown).
    pub metrics: Vec<f64>,
}

/// A number's text: the shortest that reads back to the same `f64` (`{}`, or `{:e}` where
/// that is shorter for very large or small magnitudes).
pub fn num(x: f64) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    let plain = format!("{x}");
    let sci = format!("{x:e}");
    if sci.len() < plain.len() {
        sci
    } else {
        plain
    }
}

fn parse_num(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .map_err(|_| format!("`{s}` is not a number"))
}

/// The columns of a campaign's CSV: sample, the varied quantities, the verdict, the metrics.
pub fn header(varied: &[String], metrics: &[String]) -> Vec<String> {
    let mut h = vec!["sample".to_string()];
    h.extend(varied.iter().cloned());
    h.extend(["certificate", "status", "t_end", "cause"].map(String::from));
    h.extend(metrics.iter().cloned());
    h
}

/// Write `rows` (in the order given) under `header`.
pub fn write(w: impl Write, header: &[String], rows: &[Row]) -> std::io::Result<()> {
    let mut out = csv::Writer::from_writer(w);
    out.write_record(header)?;
    for r in rows {
        out.write_record(record(r))?;
    }
    out.flush()
}

/// One row's fields.
pub fn record(r: &Row) -> Vec<String> {
    let mut f = vec![r.index.map_or("nominal".to_string(), |i| i.to_string())];
    f.extend(r.values.iter().map(|&v| num(v)));
    f.push(r.certificate.clone());
    f.push(r.status.name().into());
    f.push(num(r.t_end));
    f.push(r.cause.clone());
    f.extend(r.metrics.iter().map(|&v| num(v)));
    f
}

/// One row as a CSV line (with its newline), for the resumable log.
pub fn line(r: &Row) -> std::io::Result<Vec<u8>> {
    let mut out = csv::Writer::from_writer(Vec::new());
    out.write_record(record(r))?;
    out.into_inner().map_err(|e| e.into_error())
}

/// The rows of a CSV written by [`write`] (or lines of [`line`] after a header): its header,
/// checked to have `varied` varied columns, and its rows.
pub fn read(text: &[u8], varied: usize) -> Result<(Vec<String>, Vec<Row>), String> {
    read_rows(text, varied, false)
}

/// As [`read`], but the rows up to the first that does not read, the rest dropped (a log cut
/// by an interruption).
pub fn read_prefix(text: &[u8], varied: usize) -> Result<(Vec<String>, Vec<Row>), String> {
    read_rows(text, varied, true)
}

fn read_rows(text: &[u8], varied: usize, prefix: bool) -> Result<(Vec<String>, Vec<Row>), String> {
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .from_reader(text);
    let header: Vec<String> = rd
        .headers()
        .map_err(|e| e.to_string())?
        .iter()
        .map(String::from)
        .collect();
    let fixed = 1 + varied + 4;
    if header.len() < fixed || header[0] != "sample" || header[1 + varied] != "certificate" {
        return Err(format!(
            "not a campaign's rows with {varied} varied quantities (header: {})",
            header.join(",")
        ));
    }
    let n_metrics = header.len() - fixed;
    let mut rows = Vec::new();
    for (k, rec) in rd.records().enumerate() {
        let rec = match rec {
            Ok(r) => r,
            Err(_) if prefix => break,
            Err(e) => return Err(format!("row {}: {e}", k + 1)),
        };
        let f: Vec<&str> = rec.iter().collect();
        match row_of(&f, varied, fixed, n_metrics) {
            Ok(r) => rows.push(r),
            Err(_) if prefix => break,
            Err(e) => return Err(format!("row {}: {e}", k + 1)),
        }
    }
    Ok((header, rows))
}

/// One record's fields as a row.
fn row_of(f: &[&str], varied: usize, fixed: usize, n_metrics: usize) -> Result<Row, String> {
    let index = match f[0] {
        "nominal" => None,
        s => Some(
            s.parse::<usize>()
                .map_err(|_| format!("`{s}` is not a sample"))?,
        ),
    };
    let values = (f[1..1 + varied].iter())
        .map(|s| parse_num(s))
        .collect::<Result<Vec<_>, _>>()?;
    let status = Status::parse(f[2 + varied])
        .ok_or_else(|| format!("`{}` is not a status", f[2 + varied]))?;
    let metrics = (f[fixed..fixed + n_metrics].iter())
        .map(|s| parse_num(s))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Row {
        index,
        values,
        certificate: f[1 + varied].to_string(),
        status,
        t_end: parse_num(f[3 + varied])?,
        cause: f[4 + varied].to_string(),
        metrics,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows written, read and written again are the same bytes, awkward text and numbers
    /// included (what makes a merged or resumed campaign's files identical to a single run's).
    #[test]
    fn rows_round_trip_to_the_same_bytes() {
        let rows = vec![
            Row {
                index: None,
                values: vec![0.1, 1e-300],
                certificate: "not judged".into(),
                status: Status::Completed,
                t_end: 60.0,
                cause: String::new(),
                metrics: vec![f64::NAN, 1.0 / 3.0],
            },
            Row {
                index: Some(12),
                values: vec![-2.5e17, 3.0],
                certificate: "outside: ||Psi_p|| = 12, exceeds \"Psi_max\"".into(),
                status: Status::Diverged,
                t_end: 4.125,
                cause: "left bound alpha, at 4.125 s\nsecond line".into(),
                metrics: vec![7.0e-12, 0.0],
            },
        ];
        let h = header(
            &["a".into(), "b".into()],
            &["rms.q".into(), "peak.u".into()],
        );
        let mut first = Vec::new();
        write(&mut first, &h, &rows).unwrap();
        let (h2, back) = read(&first, 2).unwrap();
        assert_eq!(h2, h);
        assert_eq!(back.len(), 2);
        assert!(back[0].metrics[0].is_nan());
        assert_eq!(back[1], rows[1]);
        let mut second = Vec::new();
        write(&mut second, &h2, &back).unwrap();
        assert_eq!(first, second);
        assert!(read(&first, 3).is_err());
        // A log cut inside a quoted field: the whole rows before it, nothing after.
        let cut = &first[..first.len() - 12];
        assert!(read(cut, 2).is_err());
        let (_, some) = read_prefix(cut, 2).unwrap();
        assert_eq!(some.len(), 1);
        assert_eq!(some[0].index, None);
    }
}
