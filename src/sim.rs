//! Flying a spec's scenarios: plant selection, the scenario engine, traces and CSV files.
//!
//! Two ways to fly: [`fly`] keeps every recorded row in a [`Trace`] (for tests and library users
//! who want the numbers; its memory grows with the run), [`fly_streamed`] hands each row to a
//! [`Recorder`] that writes the CSV, folds the metrics and gathers the figure as the scenario
//! flies (what `hac run` and `hac sim` do; memory bounded by the number of columns).

use std::path::{Path, PathBuf};

use hac_codegen::bridge::scenario::{self, ScenarioError};
use hac_dsl::spec::{Expect, Model, Scenario, Spec};
use hac_runtime::sim::{Integration, LoopLaw, Native, Outcome, Plant, SimError, Trace};
use hac_synth::Design;

use crate::figure::Figure;
use crate::metrics::Metrics;
use crate::record::Recorder;

/// A flown scenario.
#[derive(Debug)]
pub struct Flight {
    /// Scenario name.
    pub name: String,
    /// How the run ended.
    pub outcome: Outcome,
    /// What the spec expects.
    pub expect: Expect,
    /// The recorded signals.
    pub trace: Trace,
}

impl Flight {
    /// Did the run do what the spec says it should (complete, or diverge in time)?
    pub fn as_expected(&self) -> bool {
        as_expected(self.expect, &self.outcome)
    }

    /// One line for people: completed, or diverged at t and why.
    pub fn verdict(&self) -> String {
        verdict(self.expect, &self.outcome)
    }
}

/// A scenario flown by [`fly_streamed`]: its outcome and what the recorder gathered, no rows.
#[derive(Debug)]
pub struct Flown {
    /// Scenario name.
    pub name: String,
    /// How the run ended.
    pub outcome: Outcome,
    /// What the spec expects.
    pub expect: Expect,
    /// The columns (no rows).
    pub header: Trace,
    /// Rows recorded (every `every`-th sample), of which the CSV holds every `k`-th.
    pub rows: usize,
    /// The CSV written and its data rows.
    pub csv: Option<(PathBuf, usize)>,
    /// The metrics of every recorded row.
    pub metrics: Option<Metrics>,
    /// The figure data (bounded, peaks kept: [`crate::figure`]).
    pub figure: Option<Figure>,
    /// Values the recorder's buffers held at the end ([`Recorder::retained_values`]): at most
    /// [`crate::record::RETAINED_VALUES_PER_COLUMN`] per column.
    pub retained: usize,
}

impl Flown {
    /// Did the run do what the spec says it should (complete, or diverge in time)?
    pub fn as_expected(&self) -> bool {
        as_expected(self.expect, &self.outcome)
    }

    /// One line for people: completed, or diverged at t and why.
    pub fn verdict(&self) -> String {
        verdict(self.expect, &self.outcome)
    }
}

fn as_expected(expect: Expect, outcome: &Outcome) -> bool {
    match (expect, outcome.diverged_at) {
        (Expect::Completes, None) => true,
        (Expect::Completes, Some(_)) => false,
        (Expect::Diverges { .. }, None) => false,
        (Expect::Diverges { before }, Some(t)) => before.is_none_or(|b| t <= b),
    }
}

fn verdict(expect: Expect, outcome: &Outcome) -> String {
    let what = match (&outcome.diverged_at, &outcome.reason) {
        (None, _) => "completed".to_string(),
        (Some(t), Some(r)) => format!("diverged at t = {t:.3} s ({r})"),
        (Some(t), None) => format!("diverged at t = {t:.3} s"),
    };
    let expected = match expect {
        Expect::Completes => "expected to complete".to_string(),
        Expect::Diverges { before: None } => "expected to diverge".to_string(),
        Expect::Diverges { before: Some(b) } => format!("expected to diverge before {b} s"),
    };
    let ok = if as_expected(expect, outcome) {
        "as expected"
    } else {
        "NOT as expected"
    };
    format!("{what}; {expected}: {ok}")
}

/// Why a scenario could not be flown (as opposed to diverging, which is an outcome).
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    /// Set-up from the spec.
    #[error(transparent)]
    Setup(#[from] ScenarioError),
    /// The engine refused the scenario.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The vehicle the nonlinear scenario flies could not be set up.
    #[error("scenario `{0}`: the vehicle cannot fly it: {1}")]
    Nonlinear(String, String),
    /// The plant is too stiff for RK4 at the controller's rate.
    #[error("scenario `{0}`: {1}")]
    Stiff(String, hac_runtime::sim::stiffness::StiffnessError),
    /// The trace would exceed the size limit.
    #[error(
        "scenario `{scenario}`: its trace would hold {rows:.3e} samples ({:.2} GB), more than \
         the {:.0} GB limit; record fewer samples (`--every K`) or fly a shorter scenario",
        bytes / 1e9,
        MAX_TRACE_BYTES / 1e9
    )]
    TooLarge {
        /// Scenario.
        scenario: String,
        /// Rows the trace would hold.
        rows: f64,
        /// Their size.
        bytes: f64,
    },
    /// Trace columns collide.
    #[error("scenario `{0}`: {1}")]
    Trace(String, hac_runtime::sim::trace::DuplicateColumn),
    /// The CSV could not be written (the error names the file): the run cannot go on.
    #[error("{0}")]
    Csv(std::io::Error),
}

/// Largest trace a flight may record: 2 GB of samples (rows times columns times 8 bytes). For
/// [`fly`] that is memory; for [`fly_streamed`], whose memory is bounded, it is the CSV it
/// writes (about 2.5 times as many bytes of text), sized before the run as a cost limit.
pub const MAX_TRACE_BYTES: f64 = 2e9;

/// Size above which a flight warns before it starts: 200 MB.
pub const WARN_TRACE_BYTES: f64 = 2e8;

/// Where a flight's recorded rows go, for the size check's words.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kept {
    /// Kept in memory ([`fly`]).
    Memory,
    /// Written to the CSV file ([`fly_streamed`]).
    Csv,
}

/// A scenario set up to fly: the engine, the plant and the trace's columns.
struct Prepared {
    sim: hac_runtime::sim::Scenario,
    plant: Box<dyn Plant>,
    /// The columns and what to draw (no rows).
    header: Trace,
    dt: f64,
}

/// The plant a scenario flies, for controller samples of `dt`.
fn plant_for(spec: &Spec, sc: &Scenario, dt: f64) -> Result<Box<dyn Plant>, FlyError> {
    match sc.model {
        Model::Linear | Model::Uncoupled => Ok(Box::new(
            scenario::linear_plant(spec, sc.model == Model::Linear)
                .map_err(ScenarioError::Plant)?,
        )),
        Model::Nonlinear => crate::vehicle::plant(spec, sc, dt)
            .map_err(|e| FlyError::Nonlinear(sc.name.clone(), e.to_string())),
    }
}

/// Set `sc` up to fly, recording every `every`-th sample: the engine, the plant, the columns,
/// the events and bands, the plotted subset, the RK4 substeps (said on stderr where they exceed
/// the spec's, unless `quiet`). `size`: the recorded rows are sized against [`MAX_TRACE_BYTES`]
/// first, counting one row per `stride` samples.
fn prepare(
    spec: &Spec,
    design: &Design,
    sc: &Scenario,
    every: usize,
    size: Option<(usize, Kept)>,
    quiet: bool,
) -> Result<Prepared, FlyError> {
    let (mut sim, names) = scenario::scenario(spec, &design.subsystems, sc)?;
    let dt = sim.dt()?;
    let plant = plant_for(spec, sc, dt)?;
    let units = scenario::display_units(spec);
    let (states, x0) = (plant.state_names(), plant.initial_state());
    // The spec's display units, else the plant's own for its states.
    let lookup = |n: &str| {
        units.get(n).cloned().or_else(|| {
            let i = states.iter().position(|s| s == n)?;
            plant.state_unit(i)
        })
    };
    let mut header = Trace::new(&states, &x0, &names, every, &lookup)
        .map_err(|e| FlyError::Trace(sc.name.clone(), e))?;
    header.events = sim
        .events
        .iter()
        .map(|e| (e.time, e.label.clone()))
        .collect();
    header.bands = scenario::bands(spec, sc, &states, &x0);
    if let Some((stride, kept)) = size {
        check_size(sc, dt, header.columns.len(), stride, kept)?;
    }
    if sc.model == Model::Nonlinear {
        header.plot = plotted(spec, &header);
    }
    // RK4 substeps from the plant's fastest mode: more than the spec asks where it is needed
    // (a plant that integrates itself has none).
    if plant.integration() == Integration::Own {
        return Ok(Prepared {
            sim,
            plant,
            header,
            dt,
        });
    }
    let zeros = vec![0.0; plant.input_len()];
    let stiff = hac_runtime::sim::stiffness::substeps_for(plant.as_ref(), &x0, &zeros, dt)
        .map_err(|e| FlyError::Stiff(sc.name.clone(), e))?;
    if stiff.substeps > sim.substeps {
        if !quiet {
            eprintln!(
                "hac: scenario `{}`: {} RK4 substeps per sample instead of {} (the plant's \
                 fastest mode, {:.4e} 1/s, is unstable for RK4 at fewer)",
                sc.name, stiff.substeps, sim.substeps, stiff.fastest
            );
        }
        sim.substeps = stiff.substeps;
    }
    Ok(Prepared {
        sim,
        plant,
        header,
        dt,
    })
}

/// The trace's size is known before the run (one row per `stride` samples): refuse what the
/// limit does not allow, warn when large.
fn check_size(
    sc: &Scenario,
    dt: f64,
    columns: usize,
    stride: usize,
    kept: Kept,
) -> Result<(), FlyError> {
    let rows = ((sc.duration / dt).ceil() + 1.0) / stride.max(1) as f64;
    let bytes = rows * (columns * std::mem::size_of::<f64>()) as f64;
    if bytes > MAX_TRACE_BYTES {
        return Err(FlyError::TooLarge {
            scenario: sc.name.clone(),
            rows,
            bytes,
        });
    }
    if bytes > WARN_TRACE_BYTES {
        let whither = match kept {
            Kept::Memory => "keep",
            Kept::Csv => "write to its CSV",
        };
        eprintln!(
            "hac: scenario `{}` will {whither} {rows:.0} samples ({:.0} MB of numbers)",
            sc.name,
            bytes / 1e6
        );
    }
    Ok(())
}

/// The columns a nonlinear flight draws: the design states, inputs, commanded outputs and gamma
/// (what the thesis's figures show; the vehicle has more states than a reader wants).
fn plotted(spec: &Spec, header: &Trace) -> Vec<String> {
    header
        .columns
        .iter()
        .map(|c| c.name.clone())
        .filter(|n| {
            n.starts_with("u_")
                || header.gamma_columns.contains(n)
                || header.tracks.iter().any(|(_, o)| o == n)
                || spec.subsystems.iter().any(|s| {
                    s.inner_states
                        .iter()
                        .chain(&s.outer_states)
                        .any(|x| &x.name == n)
                })
        })
        .collect()
}

/// A flight that took a rate-limited state far past its limit is not a completed flight,
/// whatever else it did.
fn mark_rate_exceeded(outcome: &mut Outcome, why: Option<(f64, String)>) {
    if let Some((t, reason)) = why {
        outcome.completed = false;
        outcome.diverged_at = Some(t);
        outcome.reason = Some(reason);
    }
}

/// Fly one scenario, keeping every `every`-th controller sample in memory (refused beyond
/// [`MAX_TRACE_BYTES`]).
pub fn fly(spec: &Spec, design: &Design, sc: &Scenario, every: usize) -> Result<Flight, FlyError> {
    fly_with(spec, design, sc, every, &mut Native)
}

/// [`fly`] with `law` computing the loops' control (another implementation of the law standing
/// in for the engine's controllers, e.g. `hac_codegen::law::stand_in::StandIn<f32>`).
pub fn fly_with(
    spec: &Spec,
    design: &Design,
    sc: &Scenario,
    every: usize,
    law: &mut dyn LoopLaw,
) -> Result<Flight, FlyError> {
    let Prepared {
        mut sim,
        mut plant,
        header: mut trace,
        ..
    } = prepare(spec, design, sc, every, Some((every, Kept::Memory)), false)?;
    let mut outcome = sim.run_with(plant.as_mut(), &mut |s| trace.record(s), law)?;
    if sc.model == Model::Nonlinear {
        mark_rate_exceeded(&mut outcome, rate_limit_exceeded(spec, &trace));
    }
    Ok(Flight {
        name: sc.name.clone(),
        outcome,
        expect: sc.expect,
        trace,
    })
}

/// The columns a flight of `sc` records, without flying it (a campaign names its rows' columns
/// before its first sample).
pub fn header(spec: &Spec, design: &Design, sc: &Scenario) -> Result<Trace, FlyError> {
    Ok(prepare(spec, design, sc, 1, None, true)?.header)
}

/// What [`fly_streamed`] records and where it goes.
#[derive(Clone, Debug)]
pub struct Streams<'a> {
    /// Record every `every`-th controller sample: the rows every consumer below sees.
    pub every: usize,
    /// Write `DIR/<scenario>.csv` with every `k`-th recorded row: (DIR, k).
    pub csv: Option<(&'a Path, usize)>,
    /// Fold the metrics of every recorded row (the late window's rms may fly a diverged
    /// scenario a second time: [`crate::metrics`]).
    pub metrics: bool,
    /// Gather the figure of the recorded rows.
    pub figure: bool,
    /// Say nothing on stderr (a campaign flies thousands of samples: the RK4 substeps note
    /// would repeat for each).
    pub quiet: bool,
}

/// Fly one scenario, streaming each recorded row to the CSV, the metrics and the figure as it is
/// made ([`crate::record`]): memory bounded whatever the run's length. The CSV is written under a
/// temporary name and renamed when whole ([`crate::atomic`]). Its rows are those of [`fly`] with
/// `every` written by [`Trace::write_csv_every`] with `k`, byte for byte. The CSV rows are sized
/// against [`MAX_TRACE_BYTES`] before the run.
pub fn fly_streamed(
    spec: &Spec,
    design: &Design,
    sc: &Scenario,
    streams: &Streams,
) -> Result<Flown, FlyError> {
    let every = streams.every.max(1);
    let stride = every * streams.csv.map_or(1, |(_, k)| k.max(1));
    let size = streams.csv.is_some().then_some((stride, Kept::Csv));
    let Prepared {
        mut sim,
        mut plant,
        header,
        dt,
    } = prepare(spec, design, sc, every, size, streams.quiet)?;
    let mut rec = Recorder::new(&header, every);
    if streams.metrics {
        // Where a completed run's last recorded row falls (`t_k = k dt`, as the engine computes
        // it): the late window is summed from there on the fly.
        let last = (sim.samples()? - 1) / every * every;
        rec = rec.with_metrics(Some(last as f64 * dt));
    }
    if streams.figure {
        rec = rec.with_figure();
    }
    if sc.model == Model::Nonlinear {
        rec = rec.with_rate_check(RateCheck::new(spec, &header));
    }
    if let Some((dir, k)) = streams.csv {
        std::fs::create_dir_all(dir)
            .map_err(|e| FlyError::Csv(crate::atomic::name_file(dir, e)))?;
        let path = dir.join(format!("{}.csv", sc.name));
        let file = crate::atomic::Partial::create(&path).map_err(FlyError::Csv)?;
        rec = rec
            .with_csv(file, k)
            .map_err(|e| FlyError::Csv(crate::atomic::name_file(&path, e)))?;
    }
    let mut outcome = sim.run(plant.as_mut(), &mut |s| rec.sample(s))?;
    if rec.begin_replay() {
        // The flight ended before its expected end (it diverged): fly it again for the exact
        // late window of its rms errors. The engine is deterministic; a replay that ends
        // elsewhere leaves that number unknown rather than wrong.
        let mut again = prepare(spec, design, sc, every, None, true)?;
        let replayed = again
            .sim
            .run(again.plant.as_mut(), &mut |s| rec.sample(s))?;
        if replayed != outcome {
            rec.abandon_replay();
        }
    }
    let retained = rec.retained_values();
    let got = rec.finish().map_err(FlyError::Csv)?;
    if sc.model == Model::Nonlinear {
        mark_rate_exceeded(&mut outcome, got.rate_exceeded);
    }
    Ok(Flown {
        name: sc.name.clone(),
        outcome,
        expect: sc.expect,
        header: got.header,
        rows: got.rows,
        csv: got.csv,
        metrics: got.metrics.map(|m| m.finish()),
        figure: got.figure,
        retained,
    })
}

/// A spec's stem as one directory name: letters, digits, `_ - .` kept, anything else `_`; a
/// name of dots only (`...spec` has the stem `..`, which made `out/..` the current directory) or
/// an empty one becomes `spec`.
pub fn safe_stem(stem: &str) -> String {
    let s: String = stem
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.chars().all(|c| c == '.') {
        "spec".into()
    } else {
        s
    }
}

/// How far a surface rate may exceed the vehicle's rate limit in the trace before the flight is
/// called inaccurate. The actuator model holds its rate integrator at the limit, so a correct
/// integration overshoots only within one RK4 stage; twice the limit (the 3000 rad/s actuator at
/// 1 kHz) is an unstable integration.
pub const RATE_LIMIT_SLACK: f64 = 1.25;

/// The first row at which a `surface_rate.*` state exceeds [`RATE_LIMIT_SLACK`] times the
/// vehicle's `actuators.rate_limit`, folded one row at a time.
#[derive(Clone, Debug)]
pub struct RateCheck {
    limit: f64,
    /// The `surface_rate.*` columns: (index, name).
    cols: Vec<(usize, String)>,
    found: Option<(f64, String)>,
}

impl RateCheck {
    /// The check of `header`'s columns against `spec`'s vehicle (`None`: it has no rate limit).
    pub fn new(spec: &Spec, header: &Trace) -> Option<Self> {
        let limit = spec.vehicle.as_ref()?.get("actuators.rate_limit")?[(0, 0)];
        let cols = (header.columns.iter().enumerate())
            .filter(|(_, c)| c.name.starts_with("surface_rate."))
            .map(|(j, c)| (j, c.name.clone()))
            .collect();
        Some(Self {
            limit,
            cols,
            found: None,
        })
    }

    /// Check one row (base units; `t` first); only the first excess is kept.
    pub fn push(&mut self, row: &[f64]) {
        if self.found.is_some() {
            return;
        }
        let limit = self.limit;
        for (j, name) in &self.cols {
            let rate = row[*j];
            if rate.abs() > RATE_LIMIT_SLACK * limit {
                self.found = Some((
                    row[0],
                    format!(
                        "integration inaccurate: `{name}` reached {rate:.4e} rad/s, beyond its \
                         rate limit {limit:.4e} rad/s (more substeps are needed)"
                    ),
                ));
                return;
            }
        }
    }

    /// The first excess: (time, why).
    pub fn found(self) -> Option<(f64, String)> {
        self.found
    }
}

/// The first sample at which a `surface_rate.*` state exceeds [`RATE_LIMIT_SLACK`] times the
/// vehicle's `actuators.rate_limit`, with a reason.
pub fn rate_limit_exceeded(spec: &Spec, trace: &Trace) -> Option<(f64, String)> {
    let mut check = RateCheck::new(spec, trace)?;
    for row in trace.data.chunks_exact(trace.columns.len()) {
        check.push(row);
        if check.found.is_some() {
            break;
        }
    }
    check.found()
}

/// `out/<spec-stem>` unless a directory is given (the stem made safe by [`safe_stem`]).
pub fn out_dir(spec_path: &Path, given: Option<&Path>) -> PathBuf {
    given.map(Path::to_path_buf).unwrap_or_else(|| {
        let stem = spec_path
            .file_stem()
            .map(|s| safe_stem(&s.to_string_lossy()))
            .unwrap_or_else(|| "spec".into());
        Path::new("out").join(stem)
    })
}

/// Write `dir/<name>.csv` and return its path.
pub fn write_csv(dir: &Path, flight: &Flight) -> std::io::Result<PathBuf> {
    write_csv_every(dir, flight, 1)
}

/// Write `dir/<name>.csv` with every `k`-th recorded row and return its path.
pub fn write_csv_every(dir: &Path, flight: &Flight, k: usize) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| crate::atomic::name_file(dir, e))?;
    let path = dir.join(format!("{}.csv", flight.name));
    crate::atomic::write_with(&path, |w| flight.trace.write_csv_every(w, k))?;
    Ok(path)
}
