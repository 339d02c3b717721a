// trybuild builds this in target/tests/trybuild/hac-macros/: the spec path is relative to that.
hac_macros::controller!("../../../../codegen/macros/tests/ui/specs/no_such.spec");

fn main() {}
