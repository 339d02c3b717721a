//! Where an emitted spec's designs come from: its recorded design file, or the SDP solver.
//!
//! A spec file `NAME.spec` may have `NAME.offline.json` beside it (`hac design NAME.spec` writes
//! it; see `hac_synth::offline`). When it is current (same spec hash, same SDPs) the designs are
//! replayed from it: no SDP is solved, so no system BLAS is needed, and the certificate is
//! re-checked on the final matrices as always. Otherwise:
//! - with the `solve` feature (hac-macros' and hac-codegen's default) the SDPs are solved, so a
//!   spec being edited keeps building, and
//! - without it, or with `HAC_OFFLINE=1` in the build's environment (to make a CI check that the
//!   committed file is current), a missing or stale design file is an error that names the file
//!   and the command that refreshes it.

use std::path::{Path, PathBuf};

use hac_dsl::spec::Spec;
use hac_synth::offline;
use hac_synth::{Design, SubsystemDesign, SynthError};

use super::EmitError;

/// Whether this build may fall back to solving.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Policy {
    /// Replay a current design file, else solve.
    ReplayOrSolve,
    /// Replay only: a missing or stale design file is an error.
    Offline,
}

fn policy() -> Policy {
    let forced = std::env::var("HAC_OFFLINE")
        .is_ok_and(|v| !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false"));
    if forced || !cfg!(feature = "solve") {
        Policy::Offline
    } else {
        Policy::ReplayOrSolve
    }
}

/// The designs of every subsystem (located errors, as `hac synth` reports them), and the design
/// file they were replayed from. `file` is the spec's path (None: the spec is only text, so it
/// has no design file).
pub(super) fn designs(
    shown: &str,
    src: &str,
    spec: &Spec,
    file: Option<&Path>,
) -> Result<(Vec<SubsystemDesign>, Option<PathBuf>), EmitError> {
    designs_with(shown, src, spec, file, policy())
}

fn designs_with(
    shown: &str,
    src: &str,
    spec: &Spec,
    file: Option<&Path>,
    policy: Policy,
) -> Result<(Vec<SubsystemDesign>, Option<PathBuf>), EmitError> {
    let design_shown = offline::design_path(Path::new(shown)).display().to_string();
    if let Some(path) = file.map(offline::design_path) {
        let recorded = offline::load(&path).map_err(EmitError::Design)?;
        match recorded.map(|f| offline::replay(&f, &design_shown, src, spec)) {
            Some(Ok(replayed)) => return Ok((located(shown, src, replayed)?, Some(path))),
            Some(Err(stale)) if policy == Policy::Offline => return Err(EmitError::Design(stale)),
            // Stale while solving is allowed: the spec is being edited.
            Some(Err(_)) | None => {}
        }
    }
    if policy == Policy::Offline {
        return Err(EmitError::NoDesign {
            spec: shown.to_string(),
            design: design_shown,
            why: if cfg!(feature = "solve") {
                "HAC_OFFLINE is set"
            } else {
                "this build has no SDP solver (the `solve` feature is off)"
            },
        });
    }
    Ok((located(shown, src, hac_synth::synthesize(spec))?, None))
}

/// Synthesis failures located at the subsystem in the spec.
fn located(
    shown: &str,
    src: &str,
    r: Result<Design, Vec<SynthError>>,
) -> Result<Vec<SubsystemDesign>, EmitError> {
    match r {
        Ok(d) => Ok(d.subsystems),
        Err(errors) => {
            let located = errors
                .iter()
                .map(|e| hac_dsl::SpecError::new(e.code(), e.span(), e.to_string()))
                .collect();
            Err(EmitError::Synth(hac_dsl::SpecErrors::new(
                shown, src, located,
            )))
        }
    }
}

#[cfg(all(test, feature = "solve"))]
mod tests {
    use super::*;

    /// A scratch copy of the shipped pendulum, so that design files can be made and edited.
    fn scratch(tag: &str) -> (PathBuf, String) {
        let dir = std::env::temp_dir().join(format!("hac-design-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let src = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../specs/pendulum.spec"
        ))
        .unwrap();
        let path = dir.join("pendulum.spec");
        std::fs::write(&path, &src).unwrap();
        (path, src)
    }

    fn record(path: &Path, src: &str) {
        let spec = hac_dsl::compile("pendulum.spec", src).unwrap();
        let (_, file) = offline::record("pendulum.spec", src, &spec).unwrap();
        std::fs::write(offline::design_path(path), offline::to_json(&file)).unwrap();
    }

    fn emit(path: &Path, src: &str, policy: Policy) -> Result<Option<PathBuf>, EmitError> {
        let spec = hac_dsl::compile("pendulum.spec", src).unwrap();
        designs_with("pendulum.spec", src, &spec, Some(path), policy).map(|(_, f)| f)
    }

    #[test]
    fn offline_without_a_design_file_says_how_to_make_one() {
        let (path, src) = scratch("missing");
        let err = emit(&path, &src, Policy::Offline).unwrap_err().to_string();
        assert!(err.contains("pendulum.offline.json"), "{err}");
        assert!(err.contains("hac design pendulum.spec"), "{err}");
        // Solving is the fallback when allowed.
        assert_eq!(emit(&path, &src, Policy::ReplayOrSolve).unwrap(), None);
    }

    #[test]
    fn a_current_design_file_is_replayed_and_a_stale_one_is_an_error_offline() {
        let (path, src) = scratch("stale");
        record(&path, &src);
        let used = emit(&path, &src, Policy::Offline).unwrap();
        assert_eq!(used, Some(offline::design_path(&path)));
        let edited = format!("{src}\n# an edit\n");
        let err = emit(&path, &edited, Policy::Offline)
            .unwrap_err()
            .to_string();
        assert!(err.contains("stale"), "{err}");
        assert!(
            err.contains("refresh it with `hac design pendulum.spec`"),
            "{err}"
        );
        // While solving is allowed, an edited spec is solved, not refused.
        assert_eq!(emit(&path, &edited, Policy::ReplayOrSolve).unwrap(), None);
    }

    #[test]
    fn an_unreadable_design_file_is_named() {
        let (path, src) = scratch("garbage");
        std::fs::write(offline::design_path(&path), "not json").unwrap();
        let err = emit(&path, &src, Policy::ReplayOrSolve)
            .unwrap_err()
            .to_string();
        assert!(err.contains("pendulum.offline.json"), "{err}");
        assert!(err.contains("not a hac design file"), "{err}");
    }
}
