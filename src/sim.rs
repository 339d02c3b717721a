//! Flying a spec's scenarios: plant selection, the scenario engine, traces and CSV files.

use std::path::{Path, PathBuf};

use hac_codegen::bridge::scenario::{self, ScenarioError};
use hac_dsl::spec::{Expect, Model, Scenario, Spec};
use hac_runtime::sim::{Outcome, Plant, SimError, Trace};
use hac_synth::Design;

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
        match (self.expect, self.outcome.diverged_at) {
            (Expect::Completes, None) => true,
            (Expect::Completes, Some(_)) => false,
            (Expect::Diverges { .. }, None) => false,
            (Expect::Diverges { before }, Some(t)) => before.is_none_or(|b| t <= b),
        }
    }

    /// One line for people: completed, or diverged at t and why.
    pub fn verdict(&self) -> String {
        let what = match (&self.outcome.diverged_at, &self.outcome.reason) {
            (None, _) => "completed".to_string(),
            (Some(t), Some(r)) => format!("diverged at t = {t:.3} s ({r})"),
            (Some(t), None) => format!("diverged at t = {t:.3} s"),
        };
        let expected = match self.expect {
            Expect::Completes => "expected to complete".to_string(),
            Expect::Diverges { before: None } => "expected to diverge".to_string(),
            Expect::Diverges { before: Some(b) } => format!("expected to diverge before {b} s"),
        };
        let ok = if self.as_expected() {
            "as expected"
        } else {
            "NOT as expected"
        };
        format!("{what}; {expected}: {ok}")
    }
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
    /// The nonlinear model is not available for this spec.
    #[error("scenario `{0}`: `model = nonlinear` needs a vehicle model: {1}")]
    Nonlinear(String, String),
    /// The plant is too stiff for RK4 at the controller's rate.
    #[error("scenario `{0}`: {1}")]
    Stiff(String, hac_runtime::sim::stiffness::StiffnessError),
    /// The trace would not fit in the memory limit.
    #[error(
        "scenario `{scenario}`: its trace would hold {rows:.3e} samples ({:.2} GB), more than \
         the {:.0} GB limit; record fewer samples (`hac sim --every K`) or fly a shorter scenario",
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
}

/// Largest trace (bytes of samples in memory) a flight may keep: 2 GB.
pub const MAX_TRACE_BYTES: f64 = 2e9;

/// Size above which a flight warns before it starts: 200 MB.
pub const WARN_TRACE_BYTES: f64 = 2e8;

/// The plant a scenario flies.
fn plant_for(spec: &Spec, sc: &Scenario) -> Result<Box<dyn Plant>, FlyError> {
    match sc.model {
        Model::Linear | Model::Uncoupled => Ok(Box::new(
            scenario::linear_plant(spec, sc.model == Model::Linear)
                .map_err(ScenarioError::Plant)?,
        )),
        Model::Nonlinear => hac_codegen::bridge::vehicle::ghv_plant(spec)
            .map(|p| Box::new(p) as Box<dyn Plant>)
            .map_err(|e| FlyError::Nonlinear(sc.name.clone(), e.to_string())),
    }
}

/// Fly one scenario, recording every `every`-th controller sample.
pub fn fly(spec: &Spec, design: &Design, sc: &Scenario, every: usize) -> Result<Flight, FlyError> {
    let (mut sim, names) = scenario::scenario(spec, &design.subsystems, sc)?;
    let mut plant = plant_for(spec, sc)?;
    let units = scenario::display_units(spec);
    let lookup = |n: &str| units.get(n).cloned();
    let (states, x0) = (plant.state_names(), plant.initial_state());
    let mut trace = Trace::new(&states, &x0, &names, every, &lookup)
        .map_err(|e| FlyError::Trace(sc.name.clone(), e))?;
    trace.events = sim
        .events
        .iter()
        .map(|e| (e.time, e.label.clone()))
        .collect();
    trace.bands = scenario::bands(spec, sc, &states, &x0);
    // The trace's size is known before the run: refuse what memory cannot hold, warn when large.
    let dt = sim.dt()?;
    let rows = ((sc.duration / dt).ceil() + 1.0) / every.max(1) as f64;
    let bytes = rows * (trace.columns.len() * std::mem::size_of::<f64>()) as f64;
    if bytes > MAX_TRACE_BYTES {
        return Err(FlyError::TooLarge {
            scenario: sc.name.clone(),
            rows,
            bytes,
        });
    }
    if bytes > WARN_TRACE_BYTES {
        eprintln!(
            "hac: scenario `{}` will keep {rows:.0} samples in memory ({:.0} MB)",
            sc.name,
            bytes / 1e6
        );
    }
    if sc.model == Model::Nonlinear {
        // The design states, inputs, commanded outputs and gamma: what the thesis's figures show.
        trace.plot = trace
            .columns
            .iter()
            .map(|c| c.name.clone())
            .filter(|n| {
                n.starts_with("u_")
                    || trace.gamma_columns.contains(n)
                    || trace.tracks.iter().any(|(_, o)| o == n)
                    || spec.subsystems.iter().any(|s| {
                        s.inner_states
                            .iter()
                            .chain(&s.outer_states)
                            .any(|x| &x.name == n)
                    })
            })
            .collect();
    }
    // RK4 substeps from the plant's fastest mode: more than the spec asks where it is needed.
    let zeros = vec![0.0; plant.input_len()];
    let stiff = hac_runtime::sim::stiffness::substeps_for(plant.as_ref(), &x0, &zeros, dt)
        .map_err(|e| FlyError::Stiff(sc.name.clone(), e))?;
    if stiff.substeps > sim.substeps {
        eprintln!(
            "hac: scenario `{}`: {} RK4 substeps per sample instead of {} (the plant's fastest \
             mode, {:.4e} 1/s, is unstable for RK4 at fewer)",
            sc.name, stiff.substeps, sim.substeps, stiff.fastest
        );
        sim.substeps = stiff.substeps;
    }
    let mut outcome = sim.run(plant.as_mut(), &mut |s| trace.record(s))?;
    if sc.model == Model::Nonlinear {
        if let Some(why) = rate_limit_exceeded(spec, &trace) {
            // An integration that took a rate-limited state far past its limit is not a
            // completed flight, whatever else it did.
            outcome.completed = false;
            outcome.diverged_at = Some(why.0);
            outcome.reason = Some(why.1);
        }
    }
    Ok(Flight {
        name: sc.name.clone(),
        outcome,
        expect: sc.expect,
        trace,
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

/// The first sample at which a `surface_rate.*` state exceeds [`RATE_LIMIT_SLACK`] times the
/// vehicle's `actuators.rate_limit`, with a reason.
pub fn rate_limit_exceeded(spec: &Spec, trace: &Trace) -> Option<(f64, String)> {
    let limit = spec.vehicle.as_ref()?.get("actuators.rate_limit")?[(0, 0)];
    let w = trace.columns.len();
    let cols: Vec<usize> = (0..w)
        .filter(|&j| trace.columns[j].name.starts_with("surface_rate."))
        .collect();
    for row in trace.data.chunks_exact(w) {
        for &j in &cols {
            let rate = row[j];
            if rate.abs() > RATE_LIMIT_SLACK * limit {
                return Some((
                    row[0],
                    format!(
                        "integration inaccurate: `{}` reached {rate:.4e} rad/s, beyond its rate \
                         limit {limit:.4e} rad/s (more substeps are needed)",
                        trace.columns[j].name
                    ),
                ));
            }
        }
    }
    None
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
