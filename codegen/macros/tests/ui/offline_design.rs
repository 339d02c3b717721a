// Built with HAC_OFFLINE=1 (tests/offline_ui.rs): the 747's controller comes from the committed
// specs/b747.offline.json, replayed and re-certified without an SDP solve.
hac_macros::controller!("../../../../specs/b747.spec");

fn main() {
    let mut c = longitudinal::Controller::new();
    let u = c.step(&[0.0; longitudinal::L], &[0.0; longitudinal::NE], &[0.0; longitudinal::PG], &[0.0; longitudinal::NC]);
    assert!(u.is_ok());
}
