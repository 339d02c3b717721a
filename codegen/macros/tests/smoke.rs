hac_macros::controller!("../../specs/pendulum.spec");

#[test]
fn smoke() {
    let mut c = cart::Controller::new();
    let out = c.step(&[0.1], &[0.1], &[0.2], &[1.0]).unwrap();
    eprintln!("{out:?}");
}
