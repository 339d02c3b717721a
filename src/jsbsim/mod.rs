//! JSBSim through its official distribution: the `jsbsim` Python package, run as a child process
//! (`linearise.py`, embedded in the binary). hac never re-implements JSBSim: the aircraft, its
//! trim and its linearisation are JSBSim's own (`FGFDMExec::DoTrim`, `FGLinearization`).
//!
//! A child process rather than a linked library because the package is a CPython extension with
//! no C API, because it keeps JSBSim's LGPL code and the GPL aircraft files in their own process,
//! and because JSBSim writes to stdout: the child moves stdout aside before importing it.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde::Deserialize;

/// The Python that `./hac.sh` sets up for JSBSim, relative to the repository.
pub const VENV_PYTHON: &str = ".venv/jsbsim/bin/python";

/// The JSBSim version the shipped specs and tests were made with (`./hac.sh` installs it).
pub const JSBSIM_VERSION: &str = "1.3.3";

/// How to get JSBSim, for the one-line error when it is missing.
pub const INSTALL: &str = "run `./hac.sh setup` (it makes .venv/jsbsim with `pip install \
                           jsbsim==1.3.3`), or point HAC_JSBSIM_PYTHON at a Python that has it";

pub mod lockstep;
pub mod vehicle;

const SCRIPT: &str = concat!(include_str!("session.py"), include_str!("linearise.py"));

/// The flight condition to trim at: altitude and calibrated airspeed or Mach number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    pub altitude_ft: f64,
    pub speed: Speed,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// Calibrated airspeed (JSBSim's `ic/vc-kts`).
    CalibratedKts(f64),
    Mach(f64),
}

/// JSBSim's trim and linearisation of one aircraft, as `linearise.py` reports it.
#[derive(Debug, Clone, Deserialize)]
pub struct Linearisation {
    /// JSBSim's version (`jsbsim.__version__`).
    pub jsbsim: String,
    pub aircraft: String,
    /// Properties read at the trim, by JSBSim property name.
    pub properties: std::collections::BTreeMap<String, f64>,
    /// Components with dynamics (filters, integrators, PIDs, rate limits, actuators) in the
    /// FCS's pitch channels, read from the aircraft's XML: `FGLinearization` runs the FCS
    /// statically, so none of them is in A and B.
    #[serde(default)]
    pub fcs_dynamics: Vec<FcsComponent>,
    /// Where the FCS clips a command (`*-cmd-norm`) summed with its trim: the command's range
    /// about the trim, read from the aircraft's XML and the trimmed values.
    #[serde(default)]
    pub fcs_clips: Vec<FcsClip>,
    /// `FGLinearization`'s states (Vt, Alpha, Theta, Q, ..., Alt) and their units.
    pub x_names: Vec<String>,
    pub x_units: Vec<String>,
    /// Its inputs (ThtlCmd, DaCmd, DeCmd, DrCmd: the FCS command inputs, normalised).
    pub u_names: Vec<String>,
    pub u_units: Vec<String>,
    pub x0: Vec<f64>,
    pub u0: Vec<f64>,
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
}

/// One FCS component with dynamics.
#[derive(Debug, Clone, Deserialize)]
pub struct FcsComponent {
    pub channel: String,
    /// The JSBSim element: `pid`, `kinematic`, `lag_filter`, ...
    #[serde(rename = "type")]
    pub kind: String,
    pub name: String,
    /// `longitudinal` (pitch channels) or `lateral` (roll and yaw channels).
    #[serde(default)]
    pub axis: String,
}

/// The range of one FCS command about the trim, from a clipping summer of the FCS.
#[derive(Debug, Clone, Deserialize)]
pub struct FcsClip {
    /// The command property (`fcs/elevator-cmd-norm`).
    pub property: String,
    pub min: f64,
    pub max: f64,
    /// The clipping component's name and channel.
    pub component: String,
    pub channel: String,
}

impl Linearisation {
    /// The FCS's clip of a command property, if the FCS clips it.
    pub fn clip(&self, property: &str) -> Option<&FcsClip> {
        self.fcs_clips.iter().find(|c| c.property == property)
    }

    /// The index of a state by `FGLinearization`'s name.
    pub fn state(&self, name: &str) -> Result<usize, JsbsimError> {
        index(&self.x_names, name, "state")
    }

    /// The index of an input by `FGLinearization`'s name.
    pub fn input(&self, name: &str) -> Result<usize, JsbsimError> {
        index(&self.u_names, name, "input")
    }

    /// A property read at the trim.
    pub fn property(&self, name: &str) -> Result<f64, JsbsimError> {
        self.properties
            .get(name)
            .copied()
            .ok_or_else(|| JsbsimError::Protocol(format!("JSBSim did not report `{name}`")))
    }
}

fn index(names: &[String], name: &str, what: &str) -> Result<usize, JsbsimError> {
    names.iter().position(|n| n == name).ok_or_else(|| {
        JsbsimError::Protocol(format!(
            "JSBSim's linearisation has no {what} `{name}` (it has {})",
            names.join(", ")
        ))
    })
}

#[derive(Debug, thiserror::Error)]
pub enum JsbsimError {
    #[error("JSBSim is not available ({0}): {INSTALL}")]
    Missing(String),
    #[error("JSBSim has no aircraft `{name}`; it has: {}", available.join(", "))]
    UnknownAircraft {
        name: String,
        available: Vec<String>,
    },
    #[error("JSBSim could not trim {aircraft} at {condition}: {reason}")]
    Trim {
        aircraft: String,
        condition: String,
        reason: String,
    },
    /// A property the aircraft does not have, or an input it cannot write.
    #[error("JSBSim: {0}")]
    Property(String),
    #[error("talking to JSBSim: {0}")]
    Protocol(String),
}

/// The Python to run JSBSim with: `HAC_JSBSIM_PYTHON`, else `.venv/jsbsim/bin/python` in the
/// current directory or the nearest ancestor that has one (so `cargo run` and the tests find
/// the setup's venv from anywhere in the repository).
pub fn python() -> Result<PathBuf, JsbsimError> {
    if let Some(p) = std::env::var_os("HAC_JSBSIM_PYTHON") {
        return Ok(PathBuf::from(p));
    }
    let cwd = std::env::current_dir().map_err(|e| JsbsimError::Missing(e.to_string()))?;
    let mut roots: Vec<&Path> = cwd.ancestors().collect();
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    roots.push(manifest);
    roots
        .into_iter()
        .map(|d| d.join(VENV_PYTHON))
        .find(|p| p.is_file())
        .ok_or_else(|| JsbsimError::Missing(format!("no {VENV_PYTHON} here or above")))
}

/// Trim `aircraft` at `condition` in JSBSim and linearise it there.
pub fn linearise(aircraft: &str, condition: Condition) -> Result<Linearisation, JsbsimError> {
    let mut req = serde_json::json!({ "aircraft": aircraft, "altitude_ft": condition.altitude_ft });
    match condition.speed {
        Speed::CalibratedKts(v) => req["vc_kts"] = v.into(),
        Speed::Mach(m) => req["mach"] = m.into(),
    }
    let answer = ask(&python()?, &req)?;
    match answer["ok"].as_bool() {
        Some(true) => serde_json::from_value(answer)
            .map_err(|e| JsbsimError::Protocol(format!("unexpected answer: {e}"))),
        _ => Err(failure(aircraft, condition, &answer)),
    }
}

/// The error a child's `{"ok": false, "kind": ..., "message": ...}` answer stands for.
fn failure(aircraft: &str, condition: Condition, answer: &serde_json::Value) -> JsbsimError {
    let kind = answer["kind"].as_str().unwrap_or_default();
    let message = answer["message"].as_str().unwrap_or_default().to_string();
    match kind {
        "no_jsbsim" => JsbsimError::Missing(message),
        "unknown_aircraft" => JsbsimError::UnknownAircraft {
            name: aircraft.to_string(),
            available: serde_json::from_value(answer["available"].clone()).unwrap_or_default(),
        },
        "trim" => JsbsimError::Trim {
            aircraft: aircraft.to_string(),
            condition: describe(condition),
            reason: message,
        },
        "property" => JsbsimError::Property(message),
        _ => JsbsimError::Protocol(message),
    }
}

/// The condition as a person writes it: `20000 ft, 300 kt calibrated`.
pub fn describe(c: Condition) -> String {
    match c.speed {
        Speed::CalibratedKts(v) => format!("{} ft, {} kt calibrated", c.altitude_ft, v),
        Speed::Mach(m) => format!("{} ft, Mach {}", c.altitude_ft, m),
    }
}

/// A JSBSim child: `script` on `-c`, every stream piped. A Python that cannot be started is
/// JSBSim missing.
fn spawn(python: &Path, script: &str) -> Result<std::process::Child, JsbsimError> {
    Command::new(python)
        .arg("-c")
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| JsbsimError::Missing(format!("{}: {e}", python.display())))
}

/// One request, one answer: the script on `-c`, the request on stdin, the answer on stdout.
fn ask(python: &Path, req: &serde_json::Value) -> Result<serde_json::Value, JsbsimError> {
    let mut child = spawn(python, SCRIPT)?;
    child
        .stdin
        .take()
        .expect("piped stdin")
        .write_all(req.to_string().as_bytes())
        .map_err(|e| JsbsimError::Protocol(e.to_string()))?;
    let out = child
        .wait_with_output()
        .map_err(|e| JsbsimError::Protocol(e.to_string()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_default();
    serde_json::from_str(line).map_err(|_| {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("no output").to_string();
        JsbsimError::Protocol(format!(
            "{} exited with {} and no answer: {last}",
            python.display(),
            out.status
        ))
    })
}
