//! The macro's errors at compile time (trybuild, golden `.stderr` under tests/ui): a spec error
//! and a synthesis failure each become a `compile_error!` at the macro call naming the spec's
//! `file:line:col` and the cause; a missing spec names the path; a hostile spec (nesting at the
//! limit, an entry whose square overflows) is a located error, not a crash or a hang of rustc.
//! Kept to four cases: each trybuild case is a cargo build.

#[test]
fn spec_and_synthesis_errors_are_compile_errors() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/spec_error.rs");
    t.compile_fail("tests/ui/synth_error.rs");
    t.compile_fail("tests/ui/missing_spec.rs");
    t.compile_fail("tests/ui/hostile_spec.rs");
}
