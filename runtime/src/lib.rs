//! Generic (dynamic-size) runtime for hac controllers and simulations.
//!
//! The controller, plants, scenario engine and traces land with the runtime issue; until then this
//! crate only fixes the `no_std` / `std` split that generated code will depend on, so downstream
//! crates can already name it with `default-features = false`.
#![cfg_attr(not(feature = "std"), no_std)]
