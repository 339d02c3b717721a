//! A `#![no_std]` library depending only on `hac-macros` and on `hac-runtime` without default
//! features: it compiles only if the generated controllers name nothing of `std` and nothing of
//! `hac-runtime` beyond its `no_std` core (`hac_runtime::fixed`). Built on its own
//! (`cargo build -p hac-nostd-consumer`, see hac.sh) so that no other workspace member turns
//! `hac-runtime`'s `std` feature on.
#![no_std]
#![forbid(unsafe_code)]

/// specs/pendulum.spec: module `cart`.
pub mod pendulum {
    hac_macros::controller!("../../specs/pendulum.spec");
}

/// specs/b747.spec: module `longitudinal`.
pub mod b747 {
    hac_macros::controller!("../../specs/b747.spec");
}

/// specs/ghv.spec: modules `velocity`, `longitudinal`, `lateral`.
pub mod ghv {
    hac_macros::controller!("../../specs/ghv.spec");
}

/// One step of the GHV lateral controller with the roll limiter, in a `no_std` function: what
/// flight software would call every sample.
pub fn lateral_step(
    c: &mut ghv::lateral::Controller,
    y_p: &[f64; ghv::lateral::L],
    z_p: &[f64; ghv::lateral::NE],
    y_g: &[f64; ghv::lateral::PG],
    command: &[f64; ghv::lateral::NC],
) -> Result<[f64; ghv::lateral::M], hac_runtime::fixed::StepError> {
    c.set_limiter(Some(ghv::lateral::Limiter::Roll));
    c.step(y_p, z_p, y_g, command).map(|o| o.u)
}
