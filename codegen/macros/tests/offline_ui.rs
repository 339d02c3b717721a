//! The macro with `HAC_OFFLINE=1` (trybuild; golden `.stderr` under tests/ui): a committed,
//! current design file is replayed (the 747 builds and steps), and a design file recorded before
//! its spec was edited is a `compile_error!` at the macro call that names the file, both hashes
//! and the command that refreshes it. Its own test binary, so that the variable does not reach
//! the other trybuild cases (which must solve).

#[test]
fn offline_builds_replay_the_design_file_or_say_how_to_refresh_it() {
    // Edition 2021: setting the variable is safe; this binary runs no other test.
    std::env::set_var("HAC_OFFLINE", "1");
    let t = trybuild::TestCases::new();
    t.pass("tests/ui/offline_design.rs");
    t.compile_fail("tests/ui/stale_design.rs");
}
