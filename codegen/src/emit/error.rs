//! Why no code was emitted. Spec and synthesis errors keep their location, so the proc macro's
//! `compile_error!` and `hac gen` both name `file:line:col` and the cause.

use crate::bridge::controller::BridgeError;
use hac_runtime::controller::DataError;

#[derive(Debug, thiserror::Error)]
pub enum EmitError {
    #[error("cannot read spec `{path}`: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The spec does not parse or lower: one `file:line:col: error: ...` line per problem.
    #[error("{0}")]
    Spec(hac_dsl::SpecErrors),
    /// A subsystem could not be designed or certified, located at the subsystem's name.
    #[error("{0}")]
    Synth(hac_dsl::SpecErrors),
    /// The spec's design file cannot be used (unreadable, or stale where only replaying is
    /// allowed).
    #[error("{0}")]
    Design(hac_synth::offline::OfflineError),
    /// Only replaying is allowed and the spec has no design file.
    #[error(
        "no design file `{design}` for `{spec}`, and {why}: make it with `hac design {spec}` (and \
         commit it), or enable hac-macros' `solve` feature to solve the SDPs in the build (it \
         needs a system OpenBLAS)"
    )]
    NoDesign {
        spec: String,
        design: String,
        why: &'static str,
    },
    #[error("subsystem `{subsystem}`: {source}")]
    Bridge {
        subsystem: String,
        #[source]
        source: BridgeError,
    },
    #[error("subsystem `{subsystem}`: runtime controller: {source}")]
    Data {
        subsystem: String,
        #[source]
        source: DataError,
    },
    /// A spec name cannot become a Rust identifier (e.g. `self`), or two become the same one.
    #[error("{what} `{name}` cannot be used in generated code: {reason}")]
    Name {
        what: &'static str,
        name: String,
        reason: String,
    },
    #[error("cannot write `{path}`: {source}")]
    Write {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A builder with no spec, or no `OUT_DIR` and no `out_dir`.
    #[error("builder: {0}")]
    Builder(&'static str),
    /// The spec cannot be simulated by generated code (no vehicle, no nonlinear scenario, a
    /// scenario the nonlinear plant refuses).
    #[error("simulation: {message}")]
    Simulation { message: String },
    /// A design that a target cannot express (named by `hac gen --target`), and why.
    #[error("target `{target}`: {message}")]
    Render {
        target: &'static str,
        message: String,
    },
    /// A bug in the emitter (the emitted tokens do not parse, the modes' matrices differ, ...).
    #[error("internal error in the emitter: {message}")]
    Internal { message: String },
}
