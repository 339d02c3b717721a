//! Code emission: a certified design as fixed-size, allocation-free, `no_std` Rust.
//!
//! For every subsystem of a spec, [`spec_tokens`] emits one module named after the subsystem
//! (`pub mod cart { ... }`; a name that is a Rust keyword becomes a raw identifier, `r#type`)
//! holding
//! - every dimension, gain and discretised matrix as a `pub const` (row-major nested arrays,
//!   literals printed with `{:?}`, which round-trips an `f64` exactly),
//! - `pub enum Limiter` with one variant per limiter of the subsystem (its name in CamelCase),
//! - `pub struct Controller` with plain-array state and the runtime's API: `step`,
//!   `set_adaptation`, `set_limiter`, `set_outer_loop`, `reset` and read-only accessors.
//!
//! The module is rendered from the subsystem's [`crate::law::Law`], the one description of the
//! law every target shares: its matrices are not recomputed but read from the generic runtime
//! controller ([`hac_runtime::controller::Controller`]) built from the same certified design,
//! both of its modes (outer loop closed and open), and `step` performs the law's ops (the
//! runtime's operations in the runtime's order) through `::hac_runtime::fixed`, so a generated
//! `f64` controller computes the runtime's numbers bit for bit (up to the sign of a zero; see
//! that module). The C99 target (`c.rs`, [`c_files`]; docs/c-target.md) renders the same `Law`
//! as `PREFIX.h` and `PREFIX.c`, bit-identical to the runtime as well.
//!
//! The `f32` variants (`Real::F32`: [`formatted_f32`], `controller_f32!`, the C target's)
//! render the law in delta form with a compensated state update (`Law::delta_form`), measured
//! within 1e-3 of each signal's range of the `f64` runtime in closed loop (docs/c-target.md).
//! The same operations in plain `f32` deviated by up to 4.5e-3 in u; an earlier measurement of
//! them found O(1) on the pendulum.
//!
//! Differences from the runtime API, all forced by fixed sizes: inputs are arrays (so there is no
//! length error); `command` has `max(n_f, n_e)` entries (`NC`), of which the active mode reads
//! the first `n_f` (closed) or `n_e` (open), identical to the runtime whenever `n_f = n_e`; the
//! subsystem's limiters are all present and `set_limiter(Some(Limiter::X))` selects one (the
//! runtime is built with one limiter and switched with a bool); a new controller starts with no
//! limiter selected. Adaptation starts on and the outer loop closed, as in the runtime.
//!
//! Output is deterministic: no hash maps, fixed formatting, and the header's numbers come from
//! the synthesis, which is deterministic for a given spec on a given machine.

mod builder;
mod c;
mod controller;
mod design;
mod error;
mod fmu;
mod precision;
mod simulation;
pub mod vehicles;

pub use builder::Builder;
pub use c::{c_compiler, check_prefix, default_prefix, CFiles, Real, STRICT_CFLAGS};
pub use error::EmitError;
pub use fmu::{FmuFiles, FmuSources};

use std::path::{Path, PathBuf};

use proc_macro2::TokenStream;
use quote::quote;

use hac_dsl::spec::Subsystem;

use hac_synth::SubsystemDesign;

/// The emitted code of one spec.
#[derive(Clone, Debug)]
pub struct Emitted {
    /// One module per subsystem.
    pub tokens: TokenStream,
    /// The header as comment lines (`// ...\n`), for files.
    pub header: String,
    /// FNV-1a 64 of the spec's bytes.
    pub spec_hash: u64,
    /// The recorded design file the designs were replayed from, if they were not solved.
    pub design_file: Option<PathBuf>,
}

/// FNV-1a (64 bit) of the spec text, as in the header and `SPEC_HASH` (the same function as
/// `hac_runtime::fixed::fnv1a64`, so generated code can recompute it).
pub fn spec_hash(bytes: &[u8]) -> u64 {
    hac_runtime::fixed::fnv1a64(bytes)
}

/// Emits the controllers of a spec given as text. `shown` is the path as the user wrote it (for
/// errors and the header; it does not affect the numbers).
pub fn spec_tokens(shown: &str, src: &str) -> Result<Emitted, EmitError> {
    controllers(shown, src, None)
}

/// The controllers of a spec, from the design file next to `file` when there is a current one
/// (see [`design`]).
fn controllers(shown: &str, src: &str, file: Option<&Path>) -> Result<Emitted, EmitError> {
    controllers_in(shown, src, file, Real::F64)
}

/// [`controllers`] in single precision (the delta form; docs/c-target.md).
fn controllers_f32(shown: &str, src: &str, file: Option<&Path>) -> Result<Emitted, EmitError> {
    controllers_in(shown, src, file, Real::F32)
}

fn controllers_in(
    shown: &str,
    src: &str,
    file: Option<&Path>,
    real: Real,
) -> Result<Emitted, EmitError> {
    let spec = hac_dsl::compile(shown, src).map_err(EmitError::Spec)?;
    let (designs, design_file) = design::designs(shown, src, &spec, file)?;
    let hash = spec_hash(src.as_bytes());
    let mut modules = Vec::new();
    let mut summaries = Vec::new();
    let mut checks = Vec::new();
    for (sub, d) in spec.subsystems.iter().zip(&designs) {
        let summary = certificate_summary(d);
        let doc = module_doc(shown, hash, sub, &summary);
        let (module, worst) = controller::module(sub, d, &doc, shown, hash, real)?;
        modules.push(module);
        summaries.push(summary);
        if let Some(w) = worst {
            checks.push(precision_line(&sub.name, w));
        }
    }
    let mut header = header(shown, src.len(), hash, &summaries);
    header.extend(checks);
    Ok(Emitted {
        tokens: quote! { #(#modules)* },
        header,
        spec_hash: hash,
        design_file,
    })
}

/// Reads and emits a spec file (replaying its design file when it has a current one).
pub fn file_tokens(path: &Path, shown: &str) -> Result<Emitted, EmitError> {
    controllers(shown, &read_spec(path)?, Some(path))
}

type EmitFn = fn(&str, &str, Option<&Path>) -> Result<Emitted, EmitError>;

/// The controllers of a spec file as formatted Rust source (prettyplease) behind the header
/// comment: what `hac gen SPEC` prints and what [`Builder`] writes.
pub fn formatted(spec_path: impl AsRef<Path>) -> Result<String, EmitError> {
    formatted_with(spec_path.as_ref(), controllers, "code")
}

/// [`formatted`] in single precision (`f32`, the delta form with a compensated state; the same
/// realisation as the C target's `Real::F32`): what `hac gen --target rust-f32` prints.
pub fn formatted_f32(spec_path: impl AsRef<Path>) -> Result<String, EmitError> {
    formatted_with(spec_path.as_ref(), controllers_f32, "code")
}

/// A spec file emitted by `emit` as formatted Rust source behind the header comment; `what`
/// names the emission in the error if it does not parse.
fn formatted_with(p: &Path, emit: EmitFn, what: &str) -> Result<String, EmitError> {
    let e = emit(&p.display().to_string(), &read_spec(p)?, Some(p))?;
    let file: syn::File = syn::parse2(e.tokens).map_err(|err| EmitError::Internal {
        message: format!("emitted {what} does not parse: {err}"),
    })?;
    Ok(format!("{}\n{}", e.header, prettyplease::unparse(&file)))
}

/// The expansion of `hac_macros::controller!`: the spec path is relative to the calling crate's
/// `CARGO_MANIFEST_DIR`; the expansion is the modules plus a `const _: &[u8] = include_bytes!`
/// of the spec, so that cargo rebuilds the caller when the spec changes. Errors come back as a
/// `compile_error!` at the path literal naming `file:line:col` and the cause.
pub fn expand_macro(path: &syn::LitStr) -> TokenStream {
    expand_with(path, controllers)
}

/// The expansion of `hac_macros::controller_f32!`: as [`expand_macro`], in `f32`.
pub fn expand_macro_f32(path: &syn::LitStr) -> TokenStream {
    expand_with(path, controllers_f32)
}

/// A macro's expansion: the spec read relative to the caller's manifest directory and emitted by
/// `emit`, behind an `include_bytes!` of it (the rebuild trigger); errors as `compile_error!`.
fn expand_with(path: &syn::LitStr, emit: EmitFn) -> TokenStream {
    let shown = path.value();
    let abs = match std::env::var_os("CARGO_MANIFEST_DIR") {
        Some(dir) => PathBuf::from(dir).join(&shown),
        None => PathBuf::from(&shown),
    };
    match read_spec(&abs).and_then(|src| emit(&shown, &src, Some(&abs))) {
        Ok(e) => {
            let abs_s = abs.display().to_string();
            let tokens = e.tokens;
            // The design file replayed is an input too: refreshing it rebuilds the caller.
            let design = e.design_file.map(|d| {
                let d = d.display().to_string();
                quote! { const _: &[u8] = include_bytes!(#d); }
            });
            quote! {
                const _: &[u8] = include_bytes!(#abs_s);
                #design
                #tokens
            }
        }
        Err(err) => syn::Error::new(path.span(), err.to_string()).to_compile_error(),
    }
}

/// A spec file's controllers as C99 (`PREFIX.h`, `PREFIX.c`; see `c.rs`): what `hac gen
/// --target c` and [`Builder::c`] write. The prefix defaults to the spec's stem
/// ([`default_prefix`]).
pub fn c_files(spec_path: impl AsRef<Path>, prefix: Option<&str>) -> Result<CFiles, EmitError> {
    c_files_in(spec_path, prefix, Real::F64)
}

/// As [`c_files`], computing in `real` (`hac gen --target c-f32`: `float`).
pub fn c_files_in(
    spec_path: impl AsRef<Path>,
    prefix: Option<&str>,
    real: Real,
) -> Result<CFiles, EmitError> {
    let p = spec_path.as_ref();
    let shown = p.display().to_string();
    let src = read_spec(p)?;
    let prefix = prefix.map_or_else(|| default_prefix(p), str::to_string);
    c_parts(&shown, &src, Some(p), &prefix, real).map(|p| p.c)
}

/// The C files of a spec given as text (`shown` as in [`spec_tokens`]).
pub fn c_tokens(shown: &str, src: &str, prefix: &str) -> Result<CFiles, EmitError> {
    c_parts(shown, src, None, prefix, Real::F64).map(|p| p.c)
}

/// What the C and FMU targets are made of.
struct CParts {
    c: CFiles,
    subsystems: Vec<Subsystem>,
    laws: Vec<crate::law::Law>,
    header: String,
    hash: u64,
}

fn c_parts(
    shown: &str,
    src: &str,
    file: Option<&Path>,
    prefix: &str,
    real: Real,
) -> Result<CParts, EmitError> {
    check_prefix(prefix)?;
    let spec = hac_dsl::compile(shown, src).map_err(EmitError::Spec)?;
    let (designs, _) = design::designs(shown, src, &spec, file)?;
    let hash = spec_hash(src.as_bytes());
    let summaries: Vec<Vec<String>> = designs.iter().map(certificate_summary).collect();
    let mut laws = c::laws(&spec.subsystems, &designs)?;
    let mut header = header(shown, src.len(), hash, &summaries);
    if real == Real::F32 {
        let mut checked = Vec::new();
        for ((l, sub), d) in laws.into_iter().zip(&spec.subsystems).zip(&designs) {
            let (law, worst) = f32_law(l, "c-f32", sub, d)?;
            header.push_str(&precision_line(&sub.name, worst));
            checked.push(law);
        }
        laws = checked;
    }
    let c = c::render(prefix, &header, hash, &laws, real)?;
    Ok(CParts {
        c,
        subsystems: spec.subsystems,
        laws,
        header,
        hash,
    })
}

/// A law in its single-precision realisation (the delta form), checked in `f32` against the
/// `f64` runtime ([`precision::check`]); what the check measured.
pub(crate) fn f32_law(
    law: crate::law::Law,
    target: &'static str,
    sub: &Subsystem,
    d: &hac_synth::SubsystemDesign,
) -> Result<(crate::law::Law, precision::Checked), EmitError> {
    let law = law.delta_form().map_err(|message| EmitError::Internal {
        message: format!("subsystem `{}`: delta form: {message}", sub.name),
    })?;
    let worst = precision::check(target, sub, d, &law)?;
    Ok((law, worst))
}

/// The header line that states a subsystem's single-precision check.
fn precision_line(sub: &str, c: precision::Checked) -> String {
    let adaptive = match c.adaptive {
        Some(w) => format!("{w:.2e} with adaptation on"),
        None => format!(
            "not judged with adaptation on (the f64 flight itself runs away, beyond {} times \
             the non-adaptive peak)",
            precision::BOUNDED
        ),
    };
    format!(
        "// subsystem `{sub}` in single precision: u within {:.2e} of its range of the f64 \
         runtime's in the check flight with adaptation off, {adaptive} (limit {:e})\n",
        c.fixed,
        precision::LIMIT
    )
}

/// A spec file's FMI 2.0 co-simulation FMUs as text (`fmu.rs`): the C target's files and, per
/// subsystem, the fmi2 wrapper and `modelDescription.xml`. `hac gen --target fmu` compiles and
/// zips them (`hac::fmu`).
pub fn fmu_sources(
    spec_path: impl AsRef<Path>,
    prefix: Option<&str>,
) -> Result<FmuSources, EmitError> {
    let p = spec_path.as_ref();
    let shown = p.display().to_string();
    let src = read_spec(p)?;
    let prefix = prefix.map_or_else(|| default_prefix(p), str::to_string);
    let parts = c_parts(&shown, &src, Some(p), &prefix, Real::F64)?;
    Ok(fmu::render(
        parts.c,
        &parts.subsystems,
        &parts.laws,
        parts.hash,
        &parts.header,
    ))
}

/// Emits the specialised simulation of a spec given as text (issue 7 item 3): the spec's
/// controllers (as [`spec_tokens`] emits them, one module per subsystem; a scenario that commands
/// an inner output flies its subsystem with the outer loop switched open), `plant` (the
/// vehicle's model with its constants folded in, rendered by its kind, see [`vehicles`]) and `scenarios::<name>::run` for every
/// `model = nonlinear` scenario. See `simulation.rs` for how it mirrors the generic engine. The
/// simulation uses `std` (its outcome carries the divergence reason as a `String`); the
/// controllers stay `no_std`.
pub fn simulation_tokens(shown: &str, src: &str) -> Result<Emitted, EmitError> {
    simulation(shown, src, None)
}

/// The specialised simulation of a spec, its designs from the spec's design file when current.
fn simulation(shown: &str, src: &str, file: Option<&Path>) -> Result<Emitted, EmitError> {
    let spec = hac_dsl::compile(shown, src).map_err(EmitError::Spec)?;
    // A kind without a generated simulation is refused before its (slow) synthesis.
    let kind = vehicles::simulated(shown, &spec)?;
    let (designs, design_file) = design::designs(shown, src, &spec, file)?;
    let hash = spec_hash(src.as_bytes());
    let sim = simulation::emit(&spec, kind, &designs)?;
    let mut modules = Vec::new();
    let mut summaries = Vec::new();
    for (sub, d) in spec.subsystems.iter().zip(&designs) {
        let summary = certificate_summary(d);
        let doc = module_doc(shown, hash, sub, &summary);
        modules.push(controller::module(sub, d, &doc, shown, hash, Real::F64)?.0);
        summaries.push(summary);
    }
    let sim_tokens = sim.tokens;
    let mut header = header(shown, src.len(), hash, &summaries);
    header.push_str(&format!(
        "// specialised simulation of the nonlinear scenarios: {}\n",
        sim.scenarios.join(", ")
    ));
    Ok(Emitted {
        tokens: quote! {
            #(#modules)*
            #sim_tokens
        },
        header,
        spec_hash: hash,
        design_file,
    })
}

/// The simulation of a spec file as formatted Rust source behind the header comment: what
/// `hac gen --simulation SPEC` prints and what [`Builder::simulation`] writes.
pub fn simulation_formatted(spec_path: impl AsRef<Path>) -> Result<String, EmitError> {
    formatted_with(spec_path.as_ref(), simulation, "simulation")
}

/// The expansion of `hac_macros::simulation!`: as [`expand_macro`], with [`simulation_tokens`].
pub fn expand_simulation_macro(path: &syn::LitStr) -> TokenStream {
    expand_with(path, simulation)
}

fn read_spec(path: &Path) -> Result<String, EmitError> {
    std::fs::read_to_string(path).map_err(|source| EmitError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// One line per certificate check, and a first line saying whether it holds.
fn certificate_summary(d: &SubsystemDesign) -> Vec<String> {
    let c = &d.certificate;
    let hard = c.checks.iter().filter(|k| k.hard).count();
    let warn = c.warnings().count();
    let mut out = vec![format!(
        "subsystem `{}`: certificate {} ({} hard checks hold, {} of {} soft checks fail)",
        d.name,
        if c.holds() { "holds" } else { "FAILS" },
        hard,
        warn,
        c.checks.len() - hard
    )];
    for k in &c.checks {
        out.push(format!(
            "  [{}] {} {}: {:.6e} {} {:.6e}{}",
            if k.holds { "ok" } else { "--" },
            if k.hard { "hard" } else { "soft" },
            k.name,
            k.value,
            k.relation,
            k.bound,
            if k.source.is_empty() {
                String::new()
            } else {
                format!(" {}", k.source)
            }
        ));
    }
    out
}

/// A path as it may be echoed into generated text: control characters (a newline in a spec path
/// used to end the header comment and inject code) and backticks escaped, the rest unchanged.
pub fn echoed_path(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    for c in path.chars() {
        if c.is_control() || c == '`' {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

fn header(shown: &str, len: usize, hash: u64, summaries: &[Vec<String>]) -> String {
    let shown = echoed_path(shown);
    let mut h = format!(
        "// @generated by hac-codegen {} from `{}`: do not edit; regenerate from the spec.\n\
         // spec: {} bytes, FNV-1a 64 = {:#018x}\n",
        env!("CARGO_PKG_VERSION"),
        shown,
        len,
        hash,
    );
    for s in summaries {
        for line in s {
            h.push_str("// ");
            h.push_str(line);
            h.push('\n');
        }
    }
    h
}

fn module_doc(shown: &str, hash: u64, sub: &Subsystem, summary: &[String]) -> String {
    let shown = echoed_path(shown);
    let mut doc = format!(
        " Controller of subsystem `{}`, generated by hac-codegen {} from `{}` (FNV-1a 64 \
         {:#018x}).\n\n```text\n",
        sub.name,
        env!("CARGO_PKG_VERSION"),
        shown,
        hash
    );
    for line in summary {
        doc.push_str(line);
        doc.push('\n');
    }
    doc.push_str("```");
    doc
}

#[cfg(test)]
mod tests;
