//! `hac design` as a user runs it (docs/offline-designs.md): the committed design files of the
//! shipped specs are current (the no_std consumer builds from them without an SDP solver, see
//! hac.sh), a design file is remade identically, and an edited spec makes its file stale with a
//! message that says how to refresh it.

mod common;

use common::{hac, root};

/// Every shipped spec that has a design file. If this fails after a change of the numerics, the
/// SDPs the synthesis asks changed: remake the files with `hac design specs/NAME.spec`.
#[test]
fn the_committed_design_files_are_current() {
    let mut checked = 0;
    for entry in std::fs::read_dir(root().join("specs")).unwrap() {
        let path = entry.unwrap().path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        let Some(stem) = name.strip_suffix(".offline.json") else {
            continue;
        };
        let spec = format!("specs/{stem}.spec");
        let (code, out, err) = hac(&["design", "--check", &spec]);
        assert_eq!(code, 0, "{spec}: {err}");
        assert!(out.contains("current"), "{out}");
        checked += 1;
    }
    // The three the no_std consumer expands.
    assert!(checked >= 3, "only {checked} design files");
}

#[test]
fn a_design_file_is_remade_identically_and_goes_stale_when_its_spec_is_edited() {
    let dir = std::env::temp_dir().join(format!("hac-design-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("b747.spec");
    std::fs::copy(root().join("specs/b747.spec"), &spec).unwrap();
    let spec_s = spec.display().to_string();
    let design = dir.join("b747.offline.json");

    let (code, out, err) = hac(&["design", &spec_s]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("1 subsystem certified"), "{out}");
    let first = std::fs::read_to_string(&design).unwrap();
    assert!(
        first.contains(&format!("\"remake\": \"hac design {spec_s}\"")),
        "{first}"
    );
    let (code, _, err) = hac(&["design", &spec_s]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read_to_string(&design).unwrap(),
        first,
        "remade identically"
    );

    let mut text = std::fs::read_to_string(&spec).unwrap();
    text.push_str("\n# an edit\n");
    std::fs::write(&spec, text).unwrap();
    let (code, _, err) = hac(&["design", "--check", &spec_s]);
    assert_eq!(code, 1);
    assert!(err.contains("is stale"), "{err}");
    assert!(
        err.contains(&format!("refresh it with `hac design {spec_s}`")),
        "{err}"
    );

    std::fs::remove_file(&design).unwrap();
    let (code, _, err) = hac(&["design", "--check", &spec_s]);
    assert_eq!(code, 1);
    assert!(err.contains("no design file"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_spec_that_does_not_certify_gets_no_design_file() {
    let dir = std::env::temp_dir().join(format!("hac-design-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("zero.spec");
    std::fs::copy(
        root().join("codegen/macros/tests/ui/specs/nonminimum_phase.spec"),
        &spec,
    )
    .unwrap();
    let (code, _, err) = hac(&["design", &spec.display().to_string()]);
    assert_eq!(code, 1);
    assert!(err.contains("transmission zero"), "{err}");
    assert!(!dir.join("zero.offline.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}
