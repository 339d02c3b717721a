//! Proc macros over `hac-codegen`, kept to a few lines each as `serde_derive` is over `serde`.
//!
//! `hac_macros::controller!("specs/pendulum.spec")` expands, at the call site, to one module per
//! subsystem of the spec (`pub mod cart { pub struct Controller ... }`), fixed-size, no heap, no
//! `unsafe`, `#![no_std]`-compatible; the path is relative to the calling crate's
//! `CARGO_MANIFEST_DIR`, and the expansion `include_bytes!`s the spec so that cargo rebuilds when
//! it changes. A spec error or a failing
//! certificate becomes a `compile_error!` naming `file:line:col` and the cause. The generated code
//! names only `::hac_runtime::fixed`, which `hac-runtime` provides with `default-features = false`.
//! See `hac_codegen::emit` for what is generated.

use proc_macro::TokenStream;

/// Expands a spec into its subsystems' controllers; see the crate docs.
#[proc_macro]
pub fn controller(input: TokenStream) -> TokenStream {
    let path = syn::parse_macro_input!(input as syn::LitStr);
    hac_codegen::emit::expand_macro(&path).into()
}

/// As [`controller!`], in single precision (`f32`): the law realised for it (the delta form
/// with a compensated state update; `hac_codegen::law::Law::delta_form`), for FPUs without
/// double precision.
#[proc_macro]
pub fn controller_f32(input: TokenStream) -> TokenStream {
    let path = syn::parse_macro_input!(input as syn::LitStr);
    hac_codegen::emit::expand_macro_f32(&path).into()
}

/// Expands a spec with a `vehicle` into its specialised nonlinear simulation: the controllers,
/// the vehicle model with its constants folded in, and one runner per `model = nonlinear`
/// scenario (`scenarios::<name>::run`); see `hac_codegen::emit::simulation_tokens`. Uses `std`.
#[proc_macro]
pub fn simulation(input: TokenStream) -> TokenStream {
    let path = syn::parse_macro_input!(input as syn::LitStr);
    hac_codegen::emit::expand_simulation_macro(&path).into()
}
