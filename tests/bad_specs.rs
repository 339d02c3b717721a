//! Every file under tests/specs/bad is a spec with one deliberate mistake. Its second line says
//! where the error must be reported and what it must say: `# expect: LINE:COL MESSAGE`. The
//! expectations were produced by `hac check` and read against the mistake each file describes.

use std::path::PathBuf;

#[test]
fn each_bad_spec_reports_its_error_where_it_is() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/specs/bad");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "spec") {
            continue;
        }
        n += 1;
        let src = std::fs::read_to_string(&path).unwrap();
        let expect = src
            .lines()
            .find_map(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: no `# expect:` line", path.display()));
        let (loc, msg) = expect.split_once(' ').unwrap();
        let shown = path.display().to_string();
        let err = match hac_dsl::compile(&shown, &src) {
            Ok(_) => panic!("{shown}: accepted, expected {expect}"),
            Err(e) => e,
        };
        let want_loc = format!("{shown}:{loc}");
        assert!(
            err.errors
                .iter()
                .any(|e| err.location(e) == want_loc && e.message.contains(msg)),
            "{shown}: expected `{loc} {msg}`, got:\n{}",
            err.plain()
        );
    }
    assert!(n >= 15, "only {n} bad specs");
}
