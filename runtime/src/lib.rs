//! Generic (dynamic-size) runtime for hac controllers and simulations.
//!
//! With the `std` feature (default) this crate provides [`controller`]: the reference
//! implementation of the hierarchical adaptive control law (thesis Sec. 3.5.3 / 3.6.3) as a
//! sampled-data controller with dynamic sizes, [`sim`] (the plant interface scenarios fly) and
//! [`ghv`] (a GHV-like nonlinear evaluation model of thesis Ch. 4, not the AFRL model). Scenarios
//! and traces land with the rest of the runtime issue. Without `std` the crate is empty for now; it fixes the `no_std` / `std`
//! split that generated code will depend on, so downstream crates can already name it with
//! `default-features = false`.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
pub mod controller;

#[cfg(feature = "std")]
pub use controller::{
    Controller, ControllerData, DataError, Dims, InnerLoop, Limit, Limiter, OuterLoop, Output,
    StepError,
};

#[cfg(feature = "std")]
pub mod sim;

#[cfg(feature = "std")]
pub mod ghv;
