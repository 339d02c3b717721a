// trybuild builds this in target/tests/trybuild/hac-macros/: the spec path is relative to that.
hac_macros::controller!("../../../../codegen/macros/tests/ui/specs/nonminimum_phase.spec");

fn main() {}
