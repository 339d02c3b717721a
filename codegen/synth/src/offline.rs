//! Recorded designs: a spec's synthesis replayed without an SDP solver (issue 15 item 4).
//!
//! `hac design SPEC` synthesises with the solver and writes `SPEC_STEM.offline.json` next to the
//! spec: the spec's hash and, in order, each SDP the synthesis solved (the fingerprint of its data
//! and the solver's answer). [`replay`] runs the same synthesis with those answers in place of
//! the solver: every other step, the certificate of Theorem 2, the outer-loop and limiter
//! conditions included, is recomputed in pure Rust on the final matrices, so a design that no
//! longer certifies is refused exactly as a solved one would be. The replayed design is the
//! recorded one bit for bit (same SDP answers, same deterministic arithmetic elsewhere), so code
//! emitted from it equals code emitted after solving on the machine that recorded it.
//!
//! This is sqlx's offline mode, applied to the one step that needs a system library (OpenBLAS for
//! clarabel's SDP cones): the proc macro and the `Builder` of a crate that commits the design
//! file build with `hac-macros`' default features off, with no BLAS, gfortran or pkg-config.
//!
//! Why the SDP answers rather than the final matrices: a file of gains would need its own
//! loader for every part of a design and a second, separate check that the gains belong to the
//! spec; recording only what the solver said keeps one code path for both modes, and a spec
//! edit or a different hac that changes any SDP's data is caught by its fingerprint.

use std::path::{Path, PathBuf};

use hac_dsl::spec::Spec;
use serde::{Deserialize, Serialize};

use crate::conic::{self, Solve};
use crate::{Design, SynthError};

/// The format tag of a design file; a file with another tag is refused, not guessed at.
pub const FORMAT: &str = "hac-design/1";

/// A recorded design: what `hac design` writes and the macro and `Builder` read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignFile {
    pub format: String,
    /// Version of hac-synth that recorded it (for people: staleness is decided by the hashes).
    pub hac: String,
    /// The spec as the recording named it.
    pub spec: String,
    /// FNV-1a 64 of the spec's bytes, as `0x...` (the `SPEC_HASH` of the generated code).
    pub spec_hash: String,
    /// The command that remakes the file.
    pub remake: String,
    /// Per subsystem, what the recording certified (for review; replaying re-checks it).
    pub subsystems: Vec<Recorded>,
    /// Every SDP of the synthesis, in the order it asked them.
    pub solves: Vec<Solve>,
}

/// One subsystem as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recorded {
    pub name: String,
    /// Checks of its certificate and how many hold (every hard one: only certified designs are
    /// recorded; a soft check may not).
    pub checks: usize,
    pub passed: usize,
}

/// Why a recorded design cannot be used for a spec.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OfflineError {
    #[error("cannot read design file `{path}`: {reason}")]
    Read { path: String, reason: String },
    #[error("`{path}` is not a hac design file ({reason})")]
    Format { path: String, reason: String },
    /// The spec was edited after the recording.
    #[error(
        "design file `{path}` is stale: it was recorded for a spec with hash {recorded}, the spec \
         now has hash {now}; refresh it with `{remake}`"
    )]
    SpecChanged {
        path: String,
        recorded: String,
        now: String,
        remake: String,
    },
    /// The spec is the same but an SDP differs: a hac whose numerics differ recorded it.
    #[error(
        "design file `{path}` is stale: {reason} (recorded by hac {hac}); refresh it with \
         `{remake}`"
    )]
    SolvesChanged {
        path: String,
        reason: String,
        hac: String,
        remake: String,
    },
}

/// `dir/NAME.spec` -> `dir/NAME.offline.json`: the design file belongs next to its spec.
pub fn design_path(spec_path: &Path) -> PathBuf {
    let stem = spec_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "spec".to_string());
    spec_path.with_file_name(format!("{stem}.offline.json"))
}

/// `0x...` of the FNV-1a 64 of the spec's bytes.
pub fn spec_hash(src: &str) -> String {
    format!("{:#018x}", hac_runtime::fixed::fnv1a64(src.as_bytes()))
}

/// Synthesises `spec` (text `src`, shown as `shown`) with the solver and records it. Only a
/// certified design is recorded: synthesis errors come back as they are.
pub fn record(
    shown: &str,
    src: &str,
    spec: &Spec,
) -> Result<(Design, DesignFile), Vec<SynthError>> {
    let (design, solves) = conic::record(|| crate::synthesize(spec));
    let design = design?;
    let subsystems = design
        .subsystems
        .iter()
        .map(|d| Recorded {
            name: d.name.clone(),
            checks: d.certificate.checks.len(),
            passed: d.certificate.checks.iter().filter(|c| c.holds).count(),
        })
        .collect();
    let file = DesignFile {
        format: FORMAT.to_string(),
        hac: env!("CARGO_PKG_VERSION").to_string(),
        spec: shown.to_string(),
        spec_hash: spec_hash(src),
        remake: format!("hac design {shown}"),
        subsystems,
        solves,
    };
    Ok((design, file))
}

/// Synthesises `spec` with every SDP answered from `file`. The outer `Err` is a file that does
/// not belong to this spec (edited since, or recorded by a hac whose SDPs differ); the inner
/// result is the synthesis's own (a design that no longer certifies is refused as usual).
pub fn replay(
    file: &DesignFile,
    path: &str,
    src: &str,
    spec: &Spec,
) -> Result<Result<Design, Vec<SynthError>>, OfflineError> {
    let now = spec_hash(src);
    if file.spec_hash != now {
        return Err(OfflineError::SpecChanged {
            path: path.to_string(),
            recorded: file.spec_hash.clone(),
            now,
            remake: file.remake.clone(),
        });
    }
    let (design, stale) = conic::replay(file.solves.clone(), || crate::synthesize(spec));
    match stale {
        // A synthesis that failed part-way (its design refused) leaves solves unasked: its own
        // errors say more than the count.
        Some(s) if !(s.unused && design.is_err()) => Err(OfflineError::SolvesChanged {
            path: path.to_string(),
            reason: s.reason,
            hac: file.hac.clone(),
            remake: file.remake.clone(),
        }),
        _ => Ok(design),
    }
}

/// Reads a design file; a missing file is `Ok(None)` (the caller decides whether to solve).
pub fn load(path: &Path) -> Result<Option<DesignFile>, OfflineError> {
    let shown = path.display().to_string();
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(OfflineError::Read {
                path: shown,
                reason: e.to_string(),
            })
        }
    };
    parse(&shown, &text).map(Some)
}

/// A design file's text; `shown` names it in errors.
pub fn parse(shown: &str, text: &str) -> Result<DesignFile, OfflineError> {
    let file: DesignFile = serde_json::from_str(text).map_err(|e| OfflineError::Format {
        path: shown.to_string(),
        reason: e.to_string(),
    })?;
    if file.format != FORMAT {
        return Err(OfflineError::Format {
            path: shown.to_string(),
            reason: format!("format `{}`, this hac reads `{FORMAT}`", file.format),
        });
    }
    Ok(file)
}

/// The file's text: pretty JSON with a final newline, so that it diffs well under review.
pub fn to_json(file: &DesignFile) -> String {
    let mut s = serde_json::to_string_pretty(file).expect("a design file serialises");
    s.push('\n');
    s
}

#[cfg(all(test, feature = "solve"))]
mod tests {
    use super::*;

    fn shipped(name: &str) -> (String, String, Spec) {
        let shown = format!("specs/{name}.spec");
        let path = format!("{}/../../{shown}", env!("CARGO_MANIFEST_DIR"));
        let src = std::fs::read_to_string(&path).unwrap();
        let spec = hac_dsl::compile(&shown, &src).unwrap();
        (shown, src, spec)
    }

    /// Every matrix a design hands to code generation, as text with full precision.
    fn fingerprint_of(d: &Design) -> String {
        d.subsystems
            .iter()
            .map(|s| format!("{:?}{:?}{:?}{:?}", s.inner, s.outer, s.limiters, s.robust))
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn without_times(s: String) -> String {
        // Wall-clock solve times are the one thing a replay does not reproduce.
        let mut out = String::new();
        let mut rest = s.as_str();
        while let Some(i) = rest.find("solve_time: ") {
            let (head, tail) = rest.split_at(i + "solve_time: ".len());
            out.push_str(head);
            rest = tail.trim_start_matches(|c: char| c.is_ascii_digit() || ".e-".contains(c));
        }
        out.push_str(rest);
        out
    }

    #[test]
    fn a_replayed_design_is_the_recorded_one_bit_for_bit() {
        for name in ["pendulum", "b747", "ghv"] {
            let (shown, src, spec) = shipped(name);
            let (solved, file) = record(&shown, &src, &spec).unwrap();
            assert!(!file.solves.is_empty(), "{name}: the synthesis solves SDPs");
            let file = parse(&shown, &to_json(&file)).unwrap();
            let replayed = replay(&file, &shown, &src, &spec).unwrap().unwrap();
            assert_eq!(
                without_times(fingerprint_of(&replayed)),
                without_times(fingerprint_of(&solved)),
                "{name}"
            );
        }
    }

    #[test]
    fn an_edited_spec_is_stale_and_says_how_to_refresh() {
        let (shown, src, spec) = shipped("pendulum");
        let (_, file) = record(&shown, &src, &spec).unwrap();
        let edited = format!("{src}\n# an edit\n");
        let err = replay(&file, "specs/pendulum.offline.json", &edited, &spec).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, OfflineError::SpecChanged { .. }), "{msg}");
        assert!(msg.contains("hac design specs/pendulum.spec"), "{msg}");
    }

    #[test]
    fn a_recording_for_other_sdps_is_stale() {
        let (shown, src, spec) = shipped("pendulum");
        let (_, mut file) = record(&shown, &src, &spec).unwrap();
        file.solves[0].fingerprint = "0x0000000000000000".to_string();
        let err = replay(&file, "p.offline.json", &src, &spec).unwrap_err();
        assert!(matches!(err, OfflineError::SolvesChanged { .. }), "{err}");
        assert!(err.to_string().contains("SDP 0"), "{err}");
    }

    #[test]
    fn a_tampered_answer_is_refused_by_the_certificate() {
        // The replay trusts no number it is given: a recorded gain that breaks Theorem 2's
        // conditions is refused by the same certificate a solve goes through.
        let (shown, src, spec) = shipped("pendulum");
        let (_, mut file) = record(&shown, &src, &spec).unwrap();
        for s in &mut file.solves {
            if let Ok(o) = &mut s.result {
                for v in &mut o.x {
                    *v *= -1e3;
                }
            }
        }
        let result = replay(&file, "p.offline.json", &src, &spec).unwrap();
        assert!(result.is_err(), "a sign-flipped, scaled L must not certify");
    }

    #[test]
    fn bad_files_are_named_errors() {
        let e = parse("x.offline.json", "{").unwrap_err();
        assert!(e.to_string().contains("x.offline.json"), "{e}");
        let (shown, src, spec) = shipped("pendulum");
        let (_, mut file) = record(&shown, &src, &spec).unwrap();
        file.format = "hac-design/0".to_string();
        let e = parse("x.offline.json", &to_json(&file)).unwrap_err();
        assert!(e.to_string().contains("hac-design/1"), "{e}");
        assert_eq!(
            design_path(Path::new("specs/ghv.spec")),
            Path::new("specs/ghv.offline.json")
        );
    }
}
