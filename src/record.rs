//! The recorder of `hac run` and `hac sim`: each controller sample becomes a row, and the row goes
//! at once to the CSV file, the metrics, the figure and the rate-limit check, and is not kept.
//!
//! A [`Trace`] kept every row: memory grew with duration times rate (1.08 GB for a 1e5 s
//! scenario) whatever `--every` said. A [`Recorder`] holds one row, a bounded figure
//! ([`crate::figure::BUCKETS`] buckets per column), a few numbers per column for the metrics and
//! the CSV's write buffer: its memory depends on the number of columns, not on the number of
//! samples. The rows are the trace's ([`Trace::row`]) and the CSV lines are written by the
//! trace's own [`Trace::write_csv_row`], so the file is byte for byte the one a kept trace wrote.

use std::io::Write;
use std::path::PathBuf;

use hac_runtime::sim::{Sample, Trace};

use crate::atomic::Partial;
use crate::figure::Figure;
use crate::metrics::Online;
use crate::sim::RateCheck;

/// Bound on [`Recorder::retained_values`] per column: one row and the figure's points
/// (`2 * BUCKETS + 2` of them, three numbers each), whatever the run's length.
pub const RETAINED_VALUES_PER_COLUMN: usize = 1 + 3 * (2 * crate::figure::BUCKETS + 2);

/// The CSV being written: every `every`-th row the recorder keeps, under a temporary name until
/// [`Recorder::finish`] commits it.
struct Csv {
    file: Partial,
    every: usize,
    seen: usize,
    rows: usize,
    line: String,
    /// The first write error; later rows are not written, and the file is never committed.
    error: Option<std::io::Error>,
}

/// A recorder of one flight (see the module's documentation).
pub struct Recorder {
    /// The columns and what to draw: never holds rows.
    header: Trace,
    /// Keep every `every`-th sample (the rows every consumer sees).
    every: usize,
    seen: usize,
    rows: usize,
    row: Vec<f64>,
    csv: Option<Csv>,
    metrics: Option<Online>,
    figure: Option<Figure>,
    rate: Option<RateCheck>,
    /// Replaying the flight for the metrics' late window: rows go there only.
    replay: bool,
}

/// What a finished recorder hands back.
pub struct Recorded {
    /// The columns and what to draw (no rows).
    pub header: Trace,
    /// Rows kept (every `every`-th sample).
    pub rows: usize,
    /// The committed CSV and its data rows.
    pub csv: Option<(PathBuf, usize)>,
    /// The metrics of the kept rows.
    pub metrics: Option<Online>,
    /// The figure of the kept rows.
    pub figure: Option<Figure>,
    /// The first kept row whose surface rate exceeds the vehicle's limit: (time, why).
    pub rate_exceeded: Option<(f64, String)>,
}

impl Recorder {
    /// A recorder keeping every `every`-th sample (at least 1) of `header`'s columns, feeding
    /// nothing yet (add consumers with the `with_` methods).
    pub fn new(header: &Trace, every: usize) -> Self {
        let mut header = header.clone();
        header.data = Vec::new();
        Self {
            row: Vec::with_capacity(header.columns.len()),
            header,
            every: every.max(1),
            seen: 0,
            rows: 0,
            csv: None,
            metrics: None,
            figure: None,
            rate: None,
            replay: false,
        }
    }

    /// Stream every `k`-th kept row to `file` (the header line is written now).
    pub fn with_csv(mut self, mut file: Partial, k: usize) -> std::io::Result<Self> {
        self.header.write_csv_header(&mut file)?;
        self.csv = Some(Csv {
            file,
            every: k.max(1),
            seen: 0,
            rows: 0,
            line: String::new(),
            error: None,
        });
        Ok(self)
    }

    /// Fold the kept rows into metrics; `end`: the time of the last kept row of a completed run.
    pub fn with_metrics(mut self, end: Option<f64>) -> Self {
        self.metrics = Some(Online::new(&self.header, end));
        self
    }

    /// Gather the figure of the kept rows.
    pub fn with_figure(mut self) -> Self {
        self.figure = Some(Figure::new(&self.header));
        self
    }

    /// Check the kept rows' surface rates.
    pub fn with_rate_check(mut self, check: Option<RateCheck>) -> Self {
        self.rate = check;
        self
    }

    /// Take a controller sample (every `every`-th one is kept).
    pub fn sample(&mut self, s: &Sample) {
        let keep = self.seen % self.every == 0;
        self.seen += 1;
        if !keep {
            return;
        }
        self.header.row(s, &mut self.row);
        if self.replay {
            if let Some(m) = &mut self.metrics {
                m.push_late(&self.row);
            }
            return;
        }
        self.rows += 1;
        let row = &self.row;
        if let Some(c) = &mut self.csv {
            if c.seen % c.every == 0 && c.error.is_none() {
                match self.header.write_csv_row(&mut c.file, row, &mut c.line) {
                    Ok(()) => c.rows += 1,
                    Err(e) => c.error = Some(e),
                }
            }
            c.seen += 1;
        }
        if let Some(m) = &mut self.metrics {
            m.push(row);
        }
        if let Some(f) = &mut self.figure {
            f.push(row);
        }
        if let Some(r) = &mut self.rate {
            r.push(row);
        }
    }

    /// The late window of the metrics was missed (the run ended before its expected end): the
    /// caller must fly the scenario again through [`Self::sample`], which then feeds the late
    /// window only. Returns whether a replay is needed.
    pub fn begin_replay(&mut self) -> bool {
        let Some(m) = &mut self.metrics else {
            return false;
        };
        if m.late_window_missed().is_none() {
            return false;
        }
        m.begin_late_replay();
        self.replay = true;
        self.seen = 0;
        true
    }

    /// The replay did not reproduce the flight: the late window's rms is reported unknown.
    pub fn abandon_replay(&mut self) {
        if let Some(m) = &mut self.metrics {
            m.abandon_late();
        }
    }

    /// Values held by the buffers (one row, the figure's points as three numbers each): at most
    /// [`RETAINED_VALUES_PER_COLUMN`] per column, whatever the run's length. The metrics hold a
    /// few more numbers per column, the CSV its 8 KiB write buffer.
    pub fn retained_values(&self) -> usize {
        self.row.capacity() + self.figure.as_ref().map_or(0, |f| 3 * f.capacity_points())
    }

    /// The figure gathered so far.
    pub fn figure(&self) -> Option<&Figure> {
        self.figure.as_ref()
    }

    /// Commit the CSV (flush, sync, rename) and hand back what was gathered.
    pub fn finish(self) -> std::io::Result<Recorded> {
        let csv = match self.csv {
            None => None,
            Some(mut c) => {
                let path = c.file.path().to_path_buf();
                if let Some(e) = c.error.take() {
                    return Err(crate::atomic::name_file(&path, e));
                }
                c.file
                    .flush()
                    .map_err(|e| crate::atomic::name_file(&path, e))?;
                c.file.commit()?;
                Some((path, c.rows))
            }
        };
        Ok(Recorded {
            header: self.header,
            rows: self.rows,
            csv,
            metrics: self.metrics,
            figure: self.figure,
            rate_exceeded: self.rate.and_then(RateCheck::found),
        })
    }
}
