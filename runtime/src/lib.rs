//! Generic (dynamic-size) runtime for hac controllers and simulations.
//!
//! With the `std` feature (default) this crate provides [`controller`]: the reference
//! implementation of the hierarchical adaptive control law (thesis Sec. 3.5.3 / 3.6.3) as a
//! sampled-data controller with dynamic sizes; [`sim`]: plants (the linear design model and
//! the [`sim::Plant`] interface a nonlinear model implements: the vehicle crates, such as
//! `hac-ghv`, do), the scenario engine and traces.
//! [`fixed`] is always compiled, `no_std`: the types and helpers that generated fixed-size
//! controllers name as `::hac_runtime::fixed::...`, so a `#![no_std]` crate depending on
//! `hac-runtime` with `default-features = false` can use them.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod fixed;

#[cfg(feature = "std")]
pub mod controller;

#[cfg(feature = "std")]
pub use controller::{
    Controller, ControllerData, DataError, Dims, InnerLoop, InputLimit, Limit, Limiter, OuterLoop,
    Output, Projection, Robust, Saturation, StepError,
};

#[cfg(feature = "std")]
pub mod sim;

#[cfg(feature = "std")]
pub mod balance;
