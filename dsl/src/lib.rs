//! The hac spec language: a `pest` grammar, its syntax tree, and lowering to a validated [`Spec`].
//!
//! The crate knows shapes and names, not control theory: it checks that every matrix fits the
//! declared states, inputs and outputs and that every name resolves, and leaves the method's
//! assumptions to synthesis.

pub mod ast;
pub mod diag;
pub mod eval;
pub mod lower;
pub mod parse;
pub mod spec;
pub mod units;

pub use diag::{SpecError, SpecErrors};
pub use spec::Spec;

/// Parses and lowers spec text; `path` is only used to name the file in errors.
pub fn compile(path: &str, src: &str) -> Result<Spec, SpecErrors> {
    let file = parse::parse(src).map_err(|e| SpecErrors::new(path, src, e))?;
    lower::lower(&file, src).map_err(|e| SpecErrors::new(path, src, e))
}

/// Why a spec could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read spec `{path}`: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Spec(#[from] SpecErrors),
}

/// Reads and compiles a spec file.
pub fn load(path: impl AsRef<std::path::Path>) -> Result<Spec, LoadError> {
    let p = path.as_ref();
    let shown = p.display().to_string();
    let src = std::fs::read_to_string(p).map_err(|source| LoadError::Io {
        path: shown.clone(),
        source,
    })?;
    Ok(compile(&shown, &src)?)
}
