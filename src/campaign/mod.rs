//! `hac campaign`: a spec's `campaign` flies one scenario over many draws of its uncertainty,
//! event times and commands, on every core, and says how often the design fails, where, and how
//! badly (docs/campaigns.md).
//!
//! Everything is a function of (spec, campaign, seed): sample `i`'s values are drawn without
//! drawing the others ([`plan`]), so the threads, the shards of a cluster (`--shard k/K`: the
//! samples `i` with `i % K == k`) and a resumed run all fly the same flights. Each finished
//! sample's row is appended to `samples.partial.csv` at once; a run that is interrupted starts
//! again from it. The rows are sorted and written to `samples.csv`, and the summary made from
//! them read back from text ([`rows`]), so that `hac campaign merge` of any K shards writes the
//! same bytes as one process.

pub mod envelope;
pub mod plan;
pub mod report;
pub mod rows;
pub mod search;
pub mod summary;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use hac_dsl::spec::{Campaign, Distribution, FailMetric, Sampling, Scenario, Spec};
use hac_synth::Design;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::metrics::Metrics;
use crate::sim::{self, Streams};
use envelope::{Envelope, Envelopes};
use rows::{Row, Status};

/// What makes two runs the same campaign: the spec's text, the campaign and its draws. Shards
/// and resumed logs are accepted only with an equal manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The spec's file stem (the default output directory of a merge).
    pub spec: String,
    /// FNV-1a 64 of the spec's bytes.
    pub spec_hash: String,
    pub campaign: String,
    pub scenario: String,
    pub seed: u64,
    pub samples: usize,
    pub sampling: String,
    pub vary: Vec<VaryEntry>,
    /// `METRIC OUTPUT > LIMIT` (base units), as the campaign checks them.
    pub fail: Vec<String>,
    /// The hac that flew it (a different build may fly differently).
    pub hac: String,
    /// FNV-1a 64 of the design as `hac synth --json` writes it: shards whose synthesis gave
    /// different numbers (another build, another BLAS) are not one campaign.
    pub design_hash: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VaryEntry {
    pub name: String,
    pub distribution: String,
    pub lo: f64,
    pub hi: f64,
}

impl Manifest {
    pub fn of(spec_path: &Path, src: &str, spec: &Spec, design: &Design, c: &Campaign) -> Self {
        let design_text =
            serde_json::to_string(&crate::synth_report::design_json("", spec, design))
                .unwrap_or_default();
        let dist = |d: &Distribution| match *d {
            Distribution::Uniform { lo, hi } => ("uniform".to_string(), lo, hi),
            Distribution::Normal { mean, sd } => ("normal".to_string(), mean, sd),
        };
        Manifest {
            spec: sim::safe_stem(
                &spec_path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            ),
            spec_hash: hac_synth::offline::spec_hash(src),
            campaign: c.name.clone(),
            scenario: spec.scenarios[c.scenario].name.clone(),
            seed: c.seed,
            samples: c.samples,
            sampling: match c.sampling {
                Sampling::Random => "random".into(),
                Sampling::Latin => "latin".into(),
                Sampling::Grid { levels } => format!("grid of {levels} levels"),
            },
            vary: (c.vary.iter())
                .map(|v| {
                    let (distribution, lo, hi) = dist(&v.dist);
                    VaryEntry {
                        name: v.name.clone(),
                        distribution,
                        lo,
                        hi,
                    }
                })
                .collect(),
            fail: (c.fail.iter())
                .map(|f| format!("{} {} > {}", f.metric.name(), f.signal, rows::num(f.limit)))
                .collect(),
            hac: env!("CARGO_PKG_VERSION").into(),
            design_hash: format!(
                "{:#018x}",
                hac_runtime::fixed::fnv1a64(design_text.as_bytes())
            ),
        }
    }

    /// The first field in which `other` differs, for the refusal to mix them.
    fn differs(&self, other: &Manifest) -> Option<String> {
        let a = serde_json::to_value(self).ok()?;
        let b = serde_json::to_value(other).ok()?;
        let (a, b) = (a.as_object()?, b.as_object()?);
        a.iter().find(|(k, v)| b.get(*k) != Some(*v)).map(|(k, v)| {
            format!(
                "`{k}`: {v} against {}",
                b.get(k).cloned().unwrap_or_default()
            )
        })
    }
}

/// A shard's record of what it flew (`shard.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ShardRecord {
    pub manifest: Manifest,
    pub shard: usize,
    pub shards: usize,
}

/// `--shard k/K`: the k-th (0-based) of K slices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub of: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}` is not a shard: write k/K, e.g. 0/4"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("`{k}` in `{s}` is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`{n}` in `{s}` is not a whole number"))?;
        if n == 0 || k >= n {
            return Err(format!(
                "shard `{s}`: k counts from 0 and must be below K (the shards of {n} are 0/{n} \
                 to {}/{n})",
                n.max(1) - 1
            ));
        }
        Ok(Shard { k, of: n })
    }
}

impl Shard {
    fn has(&self, i: usize) -> bool {
        i % self.of == self.k
    }
}

/// Why a campaign could not run or merge.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error("the spec has no campaign `{name}` ({})", if .known.is_empty() { "it has none".to_string() } else { format!("it has {}", .known.join(", ")) })]
    Unknown { name: String, known: Vec<String> },
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("{0}")]
    Setup(String),
    #[error("cannot merge: {0}")]
    Merge(String),
}

/// How a campaign runs.
#[derive(Clone, Debug)]
pub struct Options {
    pub out: PathBuf,
    pub shard: Option<Shard>,
    /// Threads (default: every core).
    pub threads: Option<usize>,
}

/// What a run wrote.
#[derive(Debug)]
pub struct Outcome {
    pub dir: PathBuf,
    /// Samples this run flew (not those a resumed log already had).
    pub flown: usize,
    pub resumed: usize,
    /// For a whole campaign (not a shard): the summary's failure count and samples.
    pub failures: Option<(usize, usize)>,
}

/// The metric columns of a campaign's rows: the rms errors of every tracked output (whole run
/// and last 20 %), the peaks of the commanded inputs, and each limiter's active fraction; named
/// with their display units.
pub fn metric_columns(m: &Metrics) -> Vec<String> {
    let unit = |u: &str| {
        if u.is_empty() {
            String::new()
        } else {
            format!(" [{u}]")
        }
    };
    let mut cols = Vec::new();
    for (name, u, ..) in &m.tracking {
        cols.push(format!("rms {name}{}", unit(u)));
        cols.push(format!("late_rms {name}{}", unit(u)));
    }
    for (name, u, _) in m.peaks.iter().filter(|p| keep_peak(&p.0)) {
        cols.push(format!("peak {name}{}", unit(u)));
    }
    for (name, ..) in &m.limiter {
        cols.push(format!("active {name}"));
    }
    cols
}

/// The peaks a row keeps: the commanded inputs (a vehicle has dozens of states, and a tracked
/// output's peak is its operating point's on a nonlinear model; `fail peak NAME` reads any).
fn keep_peak(name: &str) -> bool {
    name.starts_with("u_")
}

/// The metric values of `m` in [`metric_columns`]' order.
fn metric_values(m: &Metrics) -> Vec<f64> {
    let mut v = Vec::new();
    for (_, _, all, late) in &m.tracking {
        v.push(*all);
        v.push(*late);
    }
    for (_, _, p) in m.peaks.iter().filter(|p| keep_peak(&p.0)) {
        v.push(*p);
    }
    for (_, active, _) in &m.limiter {
        v.push(*active);
    }
    v
}

/// What a campaign's flights record, known before the first: the metric columns of its rows and
/// the signals of its envelope (the `fail` rules checked against them).
struct Columns {
    metrics: Vec<String>,
    signals: Vec<(String, String)>,
}

impl Columns {
    fn of(spec: &Spec, design: &Design, c: &Campaign) -> Result<Self, CampaignError> {
        let sc = &spec.scenarios[c.scenario];
        let header =
            sim::header(spec, design, sc).map_err(|e| CampaignError::Setup(e.to_string()))?;
        check_fail_signals(c, &header)?;
        Ok(Self {
            metrics: metric_columns(&crate::metrics::Online::new(&header, None).finish()),
            signals: Envelope::signals_of(&crate::figure::Figure::new(&header)),
        })
    }

    fn judge<'a>(&'a self, spec: &'a Spec, design: &'a Design, c: &'a Campaign) -> Judge<'a> {
        Judge {
            spec,
            design,
            c,
            n_metrics: self.metrics.len(),
            signals: &self.signals,
            duration: spec.scenarios[c.scenario].duration,
        }
    }
}

/// What every sample of a campaign is flown and judged with.
struct Judge<'a> {
    spec: &'a Spec,
    design: &'a Design,
    c: &'a Campaign,
    n_metrics: usize,
    /// The envelope's signals, and the scenario's duration.
    signals: &'a [(String, String)],
    duration: f64,
}

impl Judge<'_> {
    /// Fly one sample's scenario and judge it; its envelope unless it diverged or could not
    /// fly.
    fn evaluate(
        &self,
        sc: &Scenario,
        index: Option<usize>,
        values: Vec<f64>,
    ) -> (Row, Option<Envelope>) {
        let mut env = None;
        let row = self.judge(sc, index, values, &mut env);
        let env = env.filter(|_| matches!(row.status, Status::Completed | Status::Failed));
        (row, env)
    }

    fn judge(
        &self,
        sc: &Scenario,
        index: Option<usize>,
        values: Vec<f64>,
        env: &mut Option<Envelope>,
    ) -> Row {
        let Judge {
            spec,
            design,
            c,
            n_metrics,
            ..
        } = *self;
        let certificate = match plan::certified(spec, sc) {
            None => "not judged".to_string(),
            Some(Ok(())) => "inside".to_string(),
            Some(Err(why)) => format!("outside: {why}"),
        };
        let streams = Streams {
            every: 1,
            csv: None,
            metrics: true,
            figure: true,
            quiet: true,
        };
        let mut row = Row {
            index,
            values,
            certificate,
            status: Status::Error,
            t_end: f64::NAN,
            cause: String::new(),
            metrics: vec![f64::NAN; n_metrics],
        };
        let flown = match sim::fly_streamed(spec, design, sc, &streams) {
            Ok(f) => f,
            Err(e) => {
                row.cause = e.to_string();
                return row;
            }
        };
        let Some(m) = flown.metrics.as_ref() else {
            row.cause = "no metrics".into();
            return row;
        };
        if let Some(fig) = &flown.figure {
            *env = Some(Envelope::of(self.duration, self.signals, fig));
        }
        let vals = metric_values(m);
        if vals.len() == n_metrics {
            row.metrics = vals;
        }
        if let Some(t) = flown.outcome.diverged_at {
            row.status = Status::Diverged;
            row.t_end = t;
            row.cause = flown
                .outcome
                .reason
                .clone()
                .unwrap_or_else(|| "diverged".into());
            return row;
        }
        row.t_end = sc.duration;
        row.status = Status::Completed;
        for f in &c.fail {
            let per_base = (flown.header.columns.iter())
                .find(|col| col.name == f.signal)
                .map_or(1.0, |col| col.per_base);
            let got = match f.metric {
                FailMetric::Rms | FailMetric::LateRms => {
                    m.tracking.iter().find(|t| t.0 == f.signal).map(|t| {
                        if f.metric == FailMetric::Rms {
                            t.2
                        } else {
                            t.3
                        }
                    })
                }
                FailMetric::Peak => m.peaks.iter().find(|p| p.0 == f.signal).map(|p| p.2),
            };
            let Some(got) = got else {
                row.status = Status::Error;
                row.cause = format!(
                    "`fail {} {}`: the flight records no such signal",
                    f.metric.name(),
                    f.signal
                );
                return row;
            };
            let limit = f.limit * per_base;
            if got > limit {
                row.status = Status::Failed;
                row.cause = format!(
                    "{} {} = {} > {}",
                    f.metric.name(),
                    f.signal,
                    rows::num(got),
                    rows::num(limit)
                );
                return row;
            }
        }
        row
    }
}

/// Progress to a terminal bar, or a line per tenth for logs.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: std::sync::atomic::AtomicUsize,
}

impl Progress {
    fn new(total: usize, what: &str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} samples, eta {eta} {msg}",
            ) {
                bar.set_style(style);
            }
            bar.set_message(what.to_string());
            bar
        });
        Self {
            bar,
            total,
            done: Default::default(),
        }
    }
    fn inc(&self) {
        let done = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        match &self.bar {
            Some(b) => b.inc(1),
            None => {
                let tenth = (self.total / 10).max(1);
                if done % tenth == 0 || done == self.total {
                    eprintln!("[{done}/{}] samples flown", self.total);
                }
            }
        }
    }
    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Fly samples `indices` of campaign `c` on `threads` threads and return their rows (in that
/// order), writing nothing: what `run` does for each sample, without its log and files (for
/// benchmarks and library users).
pub fn fly_samples(
    spec: &Spec,
    design: &Design,
    c: &Campaign,
    indices: &[usize],
    threads: usize,
) -> Result<Vec<Row>, CampaignError> {
    let columns = Columns::of(spec, design, c)?;
    let judge = columns.judge(spec, design, c);
    let p = plan::Plan::new(c);
    on_threads(Some(threads), || {
        indices
            .par_iter()
            .map(|&i| {
                let v = p.values(i);
                judge.evaluate(&plan::scenario(spec, c, &v), Some(i), v).0
            })
            .collect()
    })
}

/// `f` on a pool of `threads` threads (`None`: rayon's global pool, every core).
fn on_threads<R: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> R + Send,
) -> Result<R, CampaignError> {
    match threads {
        Some(n) => Ok(rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| CampaignError::Setup(e.to_string()))?
            .install(f)),
        None => Ok(f()),
    }
}

/// Remove `path` if it is there.
fn remove_if_present(path: &Path) -> std::io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(crate::atomic::name_file(path, e))
        }
        _ => Ok(()),
    }
}

/// Every `fail` rule names a signal the flight records (a tracked output for the rms errors):
/// checked before the first sample, not found missing in every one.
fn check_fail_signals(c: &Campaign, header: &hac_runtime::sim::Trace) -> Result<(), CampaignError> {
    for f in &c.fail {
        let known: Vec<&str> = match f.metric {
            FailMetric::Peak => header.columns.iter().map(|c| c.name.as_str()).collect(),
            _ => header.tracks.iter().map(|(_, o)| o.as_str()).collect(),
        };
        if !known.contains(&f.signal.as_str()) {
            let near = hac_dsl::diag::suggest(&f.signal, known.iter().copied())
                .map(|h| format!(" ({h})"))
                .unwrap_or_default();
            return Err(CampaignError::Setup(format!(
                "`fail {} {}`: the flight records no such signal{near}; it records {}",
                f.metric.name(),
                f.signal,
                known.join(", ")
            )));
        }
    }
    Ok(())
}

/// The campaign `name` of `spec`.
pub fn find<'a>(spec: &'a Spec, name: &str) -> Result<&'a Campaign, CampaignError> {
    spec.campaigns
        .iter()
        .find(|c| c.name == name)
        .ok_or_else(|| CampaignError::Unknown {
            name: name.to_string(),
            known: spec
                .campaigns
                .iter()
                .map(|c| format!("`{}`", c.name))
                .collect(),
        })
}

const PARTIAL: &str = "samples.partial.csv";
const ENVELOPE_PARTIAL: &str = "envelope.partial.json";

/// The envelope of an unfinished run and the flights it holds, written every 2 % of them.
#[derive(Serialize, Deserialize)]
struct Checkpoint {
    tag: String,
    covered: Vec<Option<usize>>,
    envelopes: Envelopes,
}

/// The first line of a resumable log: which campaign's rows follow.
fn partial_tag(m: &Manifest, shard: Option<Shard>) -> String {
    let json = serde_json::to_string(&(m, shard.map(|s| (s.k, s.of)))).unwrap_or_default();
    format!(
        "# hac campaign log {:#018x}",
        hac_runtime::fixed::fnv1a64(json.as_bytes())
    )
}

/// Run campaign `c` of `spec` (its text `src`, read from `spec_path`) with `design`.
pub fn run(
    spec_path: &Path,
    src: &str,
    spec: &Spec,
    design: &Design,
    c: &Campaign,
    opts: &Options,
) -> Result<Outcome, CampaignError> {
    let manifest = Manifest::of(spec_path, src, spec, design, c);
    let dir = &opts.out;
    std::fs::create_dir_all(dir).map_err(|e| crate::atomic::name_file(dir, e))?;
    let nominal_sc = &spec.scenarios[c.scenario];
    let cols = Columns::of(spec, design, c)?;
    let columns = cols.metrics.clone();
    let varied: Vec<String> = c.vary.iter().map(|v| v.name.clone()).collect();
    let csv_header = rows::header(&varied, &columns);

    // The resumable log: rows already flown by an interrupted run of the same campaign.
    let partial = dir.join(PARTIAL);
    let tag = partial_tag(&manifest, opts.shard);
    let mut done: Vec<Row> = Vec::new();
    if let Ok(text) = std::fs::read(&partial) {
        let body = text
            .strip_prefix(format!("{tag}\n").as_bytes())
            .map(<[u8]>::to_vec);
        match body {
            Some(body) => {
                // A row cut short by the interruption is dropped and flown again.
                let whole = match body.iter().rposition(|&b| b == b'\n') {
                    Some(p) => &body[..=p],
                    None => &body[..],
                };
                // Rows up to the first that does not read (a cut that left a quote open).
                match rows::read_prefix(whole, varied.len()) {
                    Ok((h, r)) if h == csv_header => done = r,
                    _ => {}
                }
            }
            None => eprintln!(
                "hac campaign: {} is another campaign's log; starting afresh",
                partial.display()
            ),
        }
    }
    // The log rewritten whole (to a temporary file, renamed: an interruption now leaves the
    // old log or the new one), then appended to.
    {
        let mut head = format!("{tag}\n").into_bytes();
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&csv_header).map_err(std::io::Error::from)?;
        head.extend(w.into_inner().map_err(|e| e.into_error())?);
        for r in &done {
            head.extend(rows::line(r)?);
        }
        crate::atomic::write_with(&partial, |w| w.write_all(&head))?;
    }
    let log = std::fs::OpenOptions::new()
        .append(true)
        .open(&partial)
        .map_err(|e| crate::atomic::name_file(&partial, e))?;
    let resumed = done.len();
    let have: std::collections::HashSet<Option<usize>> = done.iter().map(|r| r.index).collect();

    // The envelope so far, and which flights it holds (a checkpoint of the interrupted run).
    let judge = cols.judge(spec, design, c);
    let signals = cols.signals.clone();
    let checkpoint = dir.join(ENVELOPE_PARTIAL);
    let mut state = Checkpoint {
        tag: tag.clone(),
        covered: Vec::new(),
        envelopes: Envelopes {
            samples: Envelope::new(nominal_sc.duration, signals.clone()),
            nominal: None,
        },
    };
    if let Some(cp) = std::fs::read(&checkpoint)
        .ok()
        .and_then(|t| serde_json::from_slice::<Checkpoint>(&t).ok())
        .filter(|cp| cp.tag == tag && cp.envelopes.samples.signals == signals)
    {
        // Only flights whose rows the log has count; the others are flown again anyway.
        state.covered = cp
            .covered
            .into_iter()
            .filter(|i| have.contains(i))
            .collect();
        state.envelopes = cp.envelopes;
    }
    let covered: std::collections::HashSet<Option<usize>> = state.covered.iter().copied().collect();

    // (sample, whether its row is still to be logged): a logged row that the envelope does not
    // hold yet is flown again for the envelope only.
    let with_nominal = opts.shard.is_none_or(|s| s.k == 0);
    let mut todo: Vec<(Option<usize>, bool)> = Vec::new();
    let mine = std::iter::once(None).filter(|_| with_nominal).chain(
        (0..c.samples)
            .filter(|&i| opts.shard.is_none_or(|s| s.has(i)))
            .map(Some),
    );
    for index in mine {
        match (have.contains(&index), covered.contains(&index)) {
            (false, _) => todo.push((index, true)),
            (true, false) => todo.push((index, false)),
            (true, true) => {}
        }
    }

    let p = plan::Plan::new(c);
    let every = (todo.len() / 50).max(1);
    let shared = Mutex::new((log, state, 0usize));
    let progress = Progress::new(todo.len(), &c.name);
    let fly = || -> Result<(), std::io::Error> {
        todo.par_iter()
            .map(|&(index, log_row)| {
                let (sc, values) = match index {
                    None => (nominal_sc.clone(), Vec::new()),
                    Some(i) => {
                        let v = p.values(i);
                        (plan::scenario(spec, c, &v), v)
                    }
                };
                let (mut row, env) = judge.evaluate(&sc, index, values);
                if index.is_none() {
                    // The nominal row carries the scenario's own values: NaN marks "as written".
                    row.values = vec![f64::NAN; varied.len()];
                }
                let line = rows::line(&row)?;
                {
                    let mut g = shared.lock().unwrap_or_else(|e| e.into_inner());
                    let (log, state, since) = &mut *g;
                    // The row first: a checkpoint never holds a flight the log has not.
                    if log_row {
                        log.write_all(&line)?;
                        log.flush()?;
                    }
                    match (index, env) {
                        (None, e) => state.envelopes.nominal = e,
                        (Some(_), Some(e)) => state.envelopes.samples.combine(&e),
                        (Some(_), None) => {}
                    }
                    state.covered.push(index);
                    *since += 1;
                    if *since >= every {
                        *since = 0;
                        write_json(&checkpoint, state)?;
                    }
                }
                progress.inc();
                Ok(())
            })
            .collect()
    };
    on_threads(opts.threads, fly)??;
    progress.finish();
    let (log, state, _) = shared.into_inner().unwrap_or_else(|e| e.into_inner());
    drop(log);
    let n_flown = todo.iter().filter(|t| t.1).count();
    let envelopes = state.envelopes.normalised();
    write_json(&dir.join("envelope.json"), &envelopes)?;

    // Everything from text, as a merge would see it.
    let text = std::fs::read(&partial)?;
    let body = &text[tag.len() + 1..];
    let (_, mut all) = rows::read(body, varied.len()).map_err(CampaignError::Setup)?;
    all.sort_by_key(|r| r.index.map_or(0, |i| i + 1));
    crate::atomic::write_with(&dir.join("samples.csv"), |w| {
        rows::write(w, &csv_header, &all)
    })?;
    let failures = match opts.shard {
        Some(s) => {
            let rec = ShardRecord {
                manifest: manifest.clone(),
                shard: s.k,
                shards: s.of,
            };
            write_json(&dir.join("shard.json"), &rec)?;
            None
        }
        None => {
            let metric = columns.first().map_or("", |s| s.as_str());
            let found = on_threads(opts.threads, || search::search(&judge, &all, metric))?;
            // A search of an earlier run with other settings is not this one's.
            for stale in ["search.json", "worst_case.csv"] {
                remove_if_present(&dir.join(stale))?;
            }
            if let Some((f, x)) = &found {
                write_json(&dir.join("search.json"), f)?;
                // Its trajectory, as `hac sim` writes a scenario's.
                let mut sc = plan::scenario(spec, c, x);
                sc.name = "worst_case".into();
                let streams = Streams {
                    every: 1,
                    csv: Some((dir, 10)),
                    metrics: false,
                    figure: false,
                    quiet: true,
                };
                sim::fly_streamed(spec, design, &sc, &streams)
                    .map_err(|e| CampaignError::Setup(e.to_string()))?;
            }
            Some(write_whole(
                dir,
                &manifest,
                &columns,
                &all,
                &envelopes,
                found.as_ref().map(|f| &f.0),
            )?)
        }
    };
    std::fs::remove_file(&partial).map_err(|e| crate::atomic::name_file(&partial, e))?;
    remove_if_present(&checkpoint)?;
    Ok(Outcome {
        dir: dir.clone(),
        flown: n_flown,
        resumed,
        failures,
    })
}

/// A whole campaign's `summary.json`, figures and `report.html`, from its sorted rows (nominal
/// first): (failures, samples).
fn write_whole(
    dir: &Path,
    manifest: &Manifest,
    columns: &[String],
    all: &[Row],
    envelopes: &Envelopes,
    found: Option<&search::Found>,
) -> Result<(usize, usize), CampaignError> {
    let (nominal, samples): (Vec<&Row>, Vec<&Row>) = all.iter().partition(|r| r.index.is_none());
    let samples: Vec<Row> = samples.into_iter().cloned().collect();
    let s = summary::summarise(manifest, columns, &samples, nominal.first().copied());
    write_json(&dir.join("summary.json"), &s)?;
    let varied: Vec<String> = manifest.vary.iter().map(|v| v.name.clone()).collect();
    report::write(dir, &s, &varied, columns, all, envelopes, found)
        .map_err(CampaignError::Setup)?;
    Ok((s.failed + s.diverged, s.samples))
}

fn write_json(path: &Path, v: &impl Serialize) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(v).map_err(std::io::Error::other)?;
    text.push('\n');
    crate::atomic::write_with(path, |w| w.write_all(text.as_bytes()))
}

/// `hac campaign merge`: the shards' rows combined into the campaign's `samples.csv` and
/// `summary.json`, as one process writes them; refused unless the shards are every slice of
/// one campaign, each once and complete.
pub fn merge(dirs: &[PathBuf], out: Option<&Path>) -> Result<Outcome, CampaignError> {
    let bad = |s: String| CampaignError::Merge(s);
    if dirs.is_empty() {
        return Err(bad("no shard directories given".into()));
    }
    let mut first: Option<(ShardRecord, PathBuf)> = None;
    let mut seen = vec![None::<PathBuf>; 0];
    let mut header: Option<Vec<String>> = None;
    let mut all: Vec<Row> = Vec::new();
    let mut envelopes: Option<Envelopes> = None;
    for d in dirs {
        let path = d.join("shard.json");
        let text = std::fs::read_to_string(&path).map_err(|e| {
            bad(format!(
                "{}: {e} (a shard's directory holds shard.json and samples.csv)",
                path.display()
            ))
        })?;
        let rec: ShardRecord =
            serde_json::from_str(&text).map_err(|e| bad(format!("{}: {e}", path.display())))?;
        match &first {
            None => {
                seen = vec![None; rec.shards];
                first = Some((rec.clone(), d.clone()));
            }
            Some((f, fd)) => {
                if let Some(why) = f.manifest.differs(&rec.manifest) {
                    return Err(bad(format!(
                        "{} and {} are shards of different campaigns ({why})",
                        fd.display(),
                        d.display()
                    )));
                }
                if f.shards != rec.shards {
                    return Err(bad(format!(
                        "{} is a shard of {} and {} of {}",
                        fd.display(),
                        f.shards,
                        d.display(),
                        rec.shards
                    )));
                }
            }
        }
        if rec.shard >= seen.len() {
            return Err(bad(format!(
                "{}: shard {} of {}",
                d.display(),
                rec.shard,
                rec.shards
            )));
        }
        if let Some(prev) = &seen[rec.shard] {
            return Err(bad(format!(
                "shard {}/{} is given twice ({} and {})",
                rec.shard,
                rec.shards,
                prev.display(),
                d.display()
            )));
        }
        seen[rec.shard] = Some(d.clone());
        let csv_path = d.join("samples.csv");
        let text =
            std::fs::read(&csv_path).map_err(|e| bad(format!("{}: {e}", csv_path.display())))?;
        let (h, rows) = rows::read(&text, rec.manifest.vary.len())
            .map_err(|e| bad(format!("{}: {e}", csv_path.display())))?;
        if header.as_ref().is_some_and(|x| *x != h) {
            return Err(bad(format!(
                "{}: its columns differ from the first shard's",
                csv_path.display()
            )));
        }
        header = Some(h);
        let env_path = d.join("envelope.json");
        let env: Envelopes = std::fs::read(&env_path)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_slice(&t).map_err(|e| e.to_string()))
            .map_err(|e| bad(format!("{}: {e}", env_path.display())))?;
        match &mut envelopes {
            None => envelopes = Some(env),
            Some(acc) => {
                if acc.samples.signals != env.samples.signals {
                    return Err(bad(format!(
                        "{}: its signals differ from the first shard's",
                        env_path.display()
                    )));
                }
                acc.samples.combine(&env.samples);
                if env.nominal.is_some() {
                    acc.nominal = env.nominal;
                }
            }
        }
        let want = (0..rec.manifest.samples)
            .filter(|i| i % rec.shards == rec.shard)
            .count()
            + usize::from(rec.shard == 0);
        let ours = rows.iter().all(|r| {
            r.index.map_or(rec.shard == 0, |i| {
                i % rec.shards == rec.shard && i < rec.manifest.samples
            })
        });
        if rows.len() != want || !ours {
            return Err(bad(format!(
                "{} holds {} rows, shard {}/{} has {want}: it is incomplete or not that shard's",
                csv_path.display(),
                rows.len(),
                rec.shard,
                rec.shards
            )));
        }
        all.extend(rows);
    }
    let (rec, _) = first.expect("one shard at least");
    let missing: Vec<String> = (seen.iter().enumerate())
        .filter(|(_, s)| s.is_none())
        .map(|(k, _)| format!("{k}/{}", rec.shards))
        .collect();
    if !missing.is_empty() {
        return Err(bad(format!("shard(s) {} missing", missing.join(", "))));
    }
    all.sort_by_key(|r| r.index.map_or(0, |i| i + 1));
    let ids: std::collections::HashSet<Option<usize>> = all.iter().map(|r| r.index).collect();
    if ids.len() != all.len() {
        return Err(bad("a sample appears twice".into()));
    }
    let header = header.expect("one shard at least");
    let columns = header[1 + rec.manifest.vary.len() + 4..].to_vec();
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| Path::new("out").join(&rec.manifest.campaign));
    std::fs::create_dir_all(&dir).map_err(|e| crate::atomic::name_file(&dir, e))?;
    crate::atomic::write_with(&dir.join("samples.csv"), |w| rows::write(w, &header, &all))?;
    let envelopes = envelopes.expect("one shard at least").normalised();
    write_json(&dir.join("envelope.json"), &envelopes)?;
    let failures = write_whole(&dir, &rec.manifest, &columns, &all, &envelopes, None)?;
    Ok(Outcome {
        dir,
        flown: 0,
        resumed: 0,
        failures: Some(failures),
    })
}
