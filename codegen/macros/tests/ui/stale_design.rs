// Built with HAC_OFFLINE=1 (tests/offline_ui.rs): only the design file may be used, and it was
// recorded before the spec was edited.
hac_macros::controller!("../../../../codegen/macros/tests/ui/specs/stale.spec");

fn main() {}
