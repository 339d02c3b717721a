// trybuild builds this in target/tests/trybuild/hac-macros/: the spec path is relative to that.
// Issue 14: nesting at the limit parses in the proc macro (unoptimised, on rustc's stack), and an
// entry beyond 1e150 is a located compile error rather than a hung rustc.
hac_macros::controller!("../../../../codegen/macros/tests/ui/specs/hostile.spec");

fn main() {}
