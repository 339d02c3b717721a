//! The summary numbers of a flown scenario (rms tracking error, peaks, limiter activity, the
//! limited states' excursions), folded one row at a time.
//!
//! `hac run` no longer keeps a flight's rows: [`Online`] is fed each row as the scenario flies and
//! holds a few numbers per column, whatever the run's length. Every number uses every row, in the
//! order and with the arithmetic the batch computation over a kept trace used, so the report's
//! figures are the same to the last bit ([`metrics`] is that computation, over a [`Trace`]).
//!
//! One number depends on the future: the rms error "over the last 20 %" of a run starts at
//! `t_late = t_0 + 0.8 (t_end - t_0)`, and `t_end` is known before the run only if it completes.
//! [`Online`] is told the completed run's end and sums from the `t_late` it implies; when the run
//! ends elsewhere (it diverged), [`Online::late_window_missed`] says so and the caller flies the
//! scenario once more (it is deterministic) feeding [`Online::push_late`]: exact, at the cost of
//! a second flight of a diverged scenario only.

use hac_runtime::sim::Trace;

/// Summary numbers of one flown scenario, in display units.
#[derive(Clone, Debug, PartialEq)]
pub struct Metrics {
    /// Per commanded output: (name, unit, rms error over the run, rms error over its last 20 %).
    pub tracking: Vec<(String, String, f64, f64)>,
    /// Per plotted signal: (name, unit, peak |value|).
    pub peaks: Vec<(String, String, f64)>,
    /// Per limiter flown: (gamma column, fraction of samples with gamma > 0, max gamma).
    pub limiter: Vec<(String, f64, f64)>,
    /// Per limited state: (name, unit, outer edge of its set, peak |deviation from the operating
    /// point| of the reference model and of the plant). The limiter acts on the first; the plant
    /// follows with its tracking error, so a reader needs both.
    pub limited: Vec<(String, String, f64, f64, f64)>,
}

/// The metrics of a kept trace: its rows folded by [`Online`], told where the trace ends.
pub fn metrics(trace: &Trace) -> Metrics {
    let w = trace.columns.len();
    let jt = trace.index("t").unwrap_or(0);
    let end = trace.data.chunks_exact(w).last().map(|r| r[jt]);
    let mut m = Online::new(trace, end);
    for row in trace.data.chunks_exact(w) {
        m.push(row);
    }
    m.finish()
}

/// One commanded output: its squared errors, summed over the run and over its last 20 %.
#[derive(Clone, Debug)]
struct Track {
    name: String,
    unit: String,
    /// Columns of the command and of the output.
    jc: usize,
    jo: usize,
    /// Display units per base unit of the output.
    scale: f64,
    all: f64,
    n_all: usize,
    late: f64,
    n_late: usize,
}

/// A limited state: the peak deviations of the reference model and of the plant.
#[derive(Clone, Debug)]
struct Limited {
    name: String,
    unit: String,
    edge: f64,
    jr: usize,
    js: usize,
    centre: f64,
    scale: f64,
    reference: f64,
    plant: f64,
}

/// [`Metrics`] folded row by row: a few numbers per column, whatever the run's length.
#[derive(Clone, Debug)]
pub struct Online {
    /// Column of `t`.
    jt: usize,
    tracks: Vec<Track>,
    /// (name, unit, column, scale, peak |value|).
    peaks: Vec<(String, String, usize, f64, f64)>,
    /// (gamma column name, column, rows with gamma > 0, max gamma).
    gammas: Vec<(String, usize, usize, f64)>,
    limited: Vec<Limited>,
    rows: usize,
    t_first: Option<f64>,
    t_last: f64,
    /// The time of the last row of a completed run, when known.
    end: Option<f64>,
    /// Start of the late window the late sums are taken from.
    t_late: f64,
    /// The late window could not be summed exactly: its rms is reported as NaN.
    late_lost: bool,
}

impl Online {
    /// Metrics of the rows of `header`'s columns (its rows, if any, are not read). `end`: the
    /// time of the last row if the run completes (`None`: unknown, the late window is then always
    /// [`Self::late_window_missed`]).
    pub fn new(header: &Trace, end: Option<f64>) -> Self {
        let unit = |j: usize| header.columns[j].unit.clone().unwrap_or_default();
        let tracks = header
            .tracks
            .iter()
            .filter_map(|(cmd, out)| {
                let (jc, jo) = (header.index(cmd)?, header.index(out)?);
                Some(Track {
                    name: out.clone(),
                    unit: unit(jo),
                    jc,
                    jo,
                    scale: header.columns[jo].per_base,
                    all: 0.0,
                    n_all: 0,
                    late: 0.0,
                    n_late: 0,
                })
            })
            .collect();
        let peaks = (header.columns.iter().enumerate().skip(1))
            .filter(|(_, c)| !header.derived.contains(&c.name))
            .map(|(j, c)| (c.name.clone(), unit(j), j, c.per_base, 0.0))
            .collect();
        let gammas = (header.gamma_columns.iter())
            .filter_map(|name| header.index(name).map(|j| (name.clone(), j, 0, 0.0)))
            .collect();
        let limited = (header.references.iter())
            .filter_map(|(reference, state)| {
                let (jr, js) = (header.index(reference)?, header.index(state)?);
                let band = header.bands.iter().find(|b| &b.column == state)?;
                let scale = header.columns[js].per_base;
                Some(Limited {
                    name: state.clone(),
                    unit: unit(js),
                    edge: band.outside * scale,
                    jr,
                    js,
                    centre: band.centre,
                    scale,
                    reference: 0.0,
                    plant: 0.0,
                })
            })
            .collect();
        Self {
            jt: header.index("t").unwrap_or(0),
            tracks,
            peaks,
            gammas,
            limited,
            rows: 0,
            t_first: None,
            t_last: 0.0,
            end,
            t_late: f64::INFINITY,
            late_lost: false,
        }
    }

    /// Fold one row (base units, the header's columns).
    pub fn push(&mut self, row: &[f64]) {
        let t = row[self.jt];
        if self.t_first.is_none() {
            self.t_first = Some(t);
            if let Some(end) = self.end {
                self.t_late = t + 0.8 * (end - t);
            }
        }
        self.t_last = t;
        self.rows += 1;
        for k in &mut self.tracks {
            let e = (row[k.jo] - row[k.jc]) * k.scale;
            k.all += e * e;
            k.n_all += 1;
            if t >= self.t_late {
                k.late += e * e;
                k.n_late += 1;
            }
        }
        for (_, _, j, scale, peak) in &mut self.peaks {
            *peak = peak.max((row[*j] * *scale).abs());
        }
        for (_, j, active, max) in &mut self.gammas {
            let g = row[*j];
            if g > 0.0 {
                *active += 1;
            }
            *max = max.max(g);
        }
        for l in &mut self.limited {
            l.reference = l.reference.max(((row[l.jr] - l.centre) * l.scale).abs());
            l.plant = l.plant.max(((row[l.js] - l.centre) * l.scale).abs());
        }
    }

    /// Rows folded so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The run did not end where it was expected to (or that was unknown) and an output is
    /// tracked: the late sums are over the wrong window. Returns the window's true start; the
    /// caller then calls [`Self::begin_late_replay`] and feeds the same rows again to
    /// [`Self::push_late`].
    pub fn late_window_missed(&self) -> Option<f64> {
        let first = self.t_first?;
        let missed = self.end != Some(self.t_last) && !self.tracks.is_empty() && !self.late_lost;
        missed.then_some(first + 0.8 * (self.t_last - first))
    }

    /// Start summing the late window again, from where the rows ended.
    pub fn begin_late_replay(&mut self) {
        if let Some(t_late) = self.late_window_missed() {
            self.t_late = t_late;
            self.end = Some(self.t_last);
            for k in &mut self.tracks {
                (k.late, k.n_late) = (0.0, 0);
            }
        }
    }

    /// Fold one row of a replay into the late sums only (the other numbers have it already).
    pub fn push_late(&mut self, row: &[f64]) {
        if row[self.jt] < self.t_late {
            return;
        }
        for k in &mut self.tracks {
            let e = (row[k.jo] - row[k.jc]) * k.scale;
            k.late += e * e;
            k.n_late += 1;
        }
    }

    /// The replay did not reproduce the flight: the late rms is unknown (NaN), never wrong.
    pub fn abandon_late(&mut self) {
        self.late_lost = true;
    }

    /// The numbers.
    pub fn finish(&self) -> Metrics {
        let rms = |s: f64, n: usize| {
            if n == 0 {
                f64::NAN
            } else {
                (s / n as f64).sqrt()
            }
        };
        let late_known = !self.late_lost;
        Metrics {
            tracking: (self.tracks.iter())
                .map(|k| {
                    let late = if late_known {
                        rms(k.late, k.n_late)
                    } else {
                        f64::NAN
                    };
                    (k.name.clone(), k.unit.clone(), rms(k.all, k.n_all), late)
                })
                .collect(),
            peaks: (self.peaks.iter())
                .map(|(n, u, _, _, p)| (n.clone(), u.clone(), *p))
                .collect(),
            limiter: (self.gammas.iter())
                .map(|(n, _, active, max)| {
                    (n.clone(), *active as f64 / self.rows.max(1) as f64, *max)
                })
                .collect(),
            limited: (self.limited.iter())
                .map(|l| (l.name.clone(), l.unit.clone(), l.edge, l.reference, l.plant))
                .collect(),
        }
    }
}
