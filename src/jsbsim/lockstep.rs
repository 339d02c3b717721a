//! One JSBSim flight in lockstep with the controller: a child process (`session.py` then
//! `fly.py`, embedded) that trims a fresh `FGFDMExec` and then, per controller sample, writes
//! the commanded properties, runs JSBSim a fixed number of steps and answers the read-back
//! properties. No pacing, no clock: the child waits for each frame, so a run is as deterministic
//! as JSBSim itself (a fresh FDM per flight; the spike measured bitwise-identical traces across
//! processes).
//!
//! Frames are little-endian f64, which round-trip exactly. The child's stderr (JSBSim's
//! messages) is drained by a thread into a bounded tail, so a chatty aircraft cannot fill the pipe
//! and stall the flight, and a child that dies mid-flight is reported with its last words.

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, ChildStdout};
use std::sync::{Arc, Mutex};

use serde::Deserialize;

use super::{python, spawn, Condition, JsbsimError, Speed};

const SCRIPT: &str = concat!(include_str!("session.py"), include_str!("fly.py"));

/// Most bytes of the child's stderr kept for an error message.
const TAIL_BYTES: usize = 4096;

/// What a lockstep flight writes and reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    pub aircraft: String,
    pub condition: Condition,
    /// JSBSim's step (s).
    pub dt: f64,
    /// JSBSim steps per frame (per controller sample).
    pub steps: usize,
    /// Properties written each frame, absolute values.
    pub inputs: Vec<String>,
    /// Properties read after each frame.
    pub outputs: Vec<String>,
    /// Fly the copy of the aircraft that takes physical uncertainty (`session.py`): each frame
    /// then carries the surface effectiveness and the CG shift aft (in) after the inputs.
    pub physical: bool,
}

/// The trim the child found, before the first frame.
#[derive(Debug, Clone, Deserialize)]
pub struct Trimmed {
    /// JSBSim's version.
    pub jsbsim: String,
    /// Properties read at the trim (the same set as the import reports).
    pub properties: std::collections::BTreeMap<String, f64>,
    /// The input properties' values at the trim (the commands are written about them).
    pub inputs: Vec<f64>,
    /// The output properties' values at the trim.
    pub outputs: Vec<f64>,
    /// The surfaces (of [`SURFACES`]) the physical copy's FCS writes, each of which takes a
    /// gain and an offset; empty for the aircraft itself.
    #[serde(default)]
    pub surfaces: Vec<String>,
}

/// The surface positions the physical copy scales and offsets, in the frame's order
/// (`session.py`'s `SURFACES`).
pub const SURFACES: [&str; 4] = [
    "fcs/elevator-pos-rad",
    "fcs/left-aileron-pos-rad",
    "fcs/right-aileron-pos-rad",
    "fcs/rudder-pos-rad",
];

/// Values a physical copy's frame carries after the inputs: a gain and an offset per surface of
/// [`SURFACES`], and the CG shift aft (in).
pub const PHYSICAL_VALUES: usize = 2 * SURFACES.len() + 1;

/// A running lockstep flight.
pub struct Lockstep {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    tail: Arc<Mutex<Vec<u8>>>,
    frame_in: Vec<u8>,
    frame_out: Vec<u8>,
    n_out: usize,
    pub trimmed: Trimmed,
}

impl Lockstep {
    /// Start the child, trim, and read the trim answer.
    pub fn start(req: &Request) -> Result<Lockstep, JsbsimError> {
        let mut child = spawn(&python()?, SCRIPT)?;
        let tail = Arc::new(Mutex::new(Vec::new()));
        let mut err = child.stderr.take().expect("piped stderr");
        let sink = Arc::clone(&tail);
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = err.read(&mut buf) {
                if n == 0 {
                    break;
                }
                let mut t = sink.lock().unwrap_or_else(|p| p.into_inner());
                t.extend_from_slice(&buf[..n]);
                let excess = t.len().saturating_sub(TAIL_BYTES);
                t.drain(..excess);
            }
        });
        let mut stdin = child.stdin.take().expect("piped stdin");
        let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
        let mut json = serde_json::json!({
            "aircraft": req.aircraft,
            "altitude_ft": req.condition.altitude_ft,
            "dt": req.dt,
            "steps": req.steps,
            "inputs": req.inputs,
            "outputs": req.outputs,
            "physical": req.physical,
        });
        match req.condition.speed {
            Speed::CalibratedKts(v) => json["vc_kts"] = v.into(),
            Speed::Mach(m) => json["mach"] = m.into(),
        }
        let mut s = Lockstep {
            child,
            stdin: None,
            stdout,
            tail,
            frame_in: vec![
                0;
                8 * (req.inputs.len() + if req.physical { PHYSICAL_VALUES } else { 0 })
            ],
            frame_out: vec![0; 8 * req.outputs.len()],
            n_out: req.outputs.len(),
            trimmed: Trimmed {
                jsbsim: String::new(),
                properties: Default::default(),
                inputs: Vec::new(),
                outputs: Vec::new(),
                surfaces: Vec::new(),
            },
        };
        writeln!(stdin, "{json}")
            .and_then(|_| stdin.flush())
            .map_err(|e| s.died(&format!("writing the request: {e}")))?;
        s.stdin = Some(stdin);
        let mut line = String::new();
        s.stdout
            .read_line(&mut line)
            .map_err(|e| s.died(&format!("reading the trim: {e}")))?;
        if line.is_empty() {
            return Err(s.died("no answer"));
        }
        let answer: serde_json::Value = serde_json::from_str(&line)
            .map_err(|e| JsbsimError::Protocol(format!("unexpected answer ({e}): {line}")))?;
        if answer["ok"].as_bool() != Some(true) {
            return Err(super::failure(&req.aircraft, req.condition, &answer));
        }
        s.trimmed = serde_json::from_value(answer)
            .map_err(|e| JsbsimError::Protocol(format!("unexpected trim answer: {e}")))?;
        if s.trimmed.inputs.len() != req.inputs.len() || s.trimmed.outputs.len() != s.n_out {
            return Err(JsbsimError::Protocol(
                "the trim answer has the wrong number of values".into(),
            ));
        }
        Ok(s)
    }

    /// One frame: write `inputs` (absolute property values; with `physical`, followed by the
    /// surface effectiveness and the CG shift aft in inches), run, read the outputs into `out`.
    pub fn frame(&mut self, inputs: &[f64], out: &mut [f64]) -> Result<(), JsbsimError> {
        for (c, v) in self.frame_in.chunks_exact_mut(8).zip(inputs) {
            c.copy_from_slice(&v.to_le_bytes());
        }
        let stdin = self.stdin.as_mut().expect("started");
        let wrote = stdin.write_all(&self.frame_in).and_then(|_| stdin.flush());
        if let Err(e) = wrote {
            return Err(self.died(&format!("writing a frame: {e}")));
        }
        if let Err(e) = self.stdout.read_exact(&mut self.frame_out) {
            return Err(self.died(&format!("reading a frame: {e}")));
        }
        for (o, c) in out.iter_mut().zip(self.frame_out.chunks_exact(8)) {
            *o = f64::from_le_bytes(c.try_into().expect("8 bytes"));
        }
        Ok(())
    }

    /// The child failed: its exit status and the last line of its stderr.
    fn died(&mut self, doing: &str) -> JsbsimError {
        let status = self
            .child
            .wait()
            .map_or_else(|e| e.to_string(), |s| s.to_string());
        // The drain thread sees EOF once the child is gone; give it a moment to catch the tail.
        std::thread::sleep(std::time::Duration::from_millis(50));
        let tail = self.tail.lock().unwrap_or_else(|p| p.into_inner());
        let text = String::from_utf8_lossy(&tail);
        let last = text
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        JsbsimError::Protocol(format!(
            "the JSBSim child stopped ({doing}; {status}){}",
            if last.is_empty() {
                String::new()
            } else {
                format!(": {last}")
            }
        ))
    }
}

impl Drop for Lockstep {
    /// End of stdin ends the child's loop; it is then waited for, so no zombie is left.
    fn drop(&mut self) {
        drop(self.stdin.take());
        let _ = self.child.wait();
    }
}
