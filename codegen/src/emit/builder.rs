//! The `build.rs` entry point, in the manner of `prost-build`:
//!
//! ```no_run
//! // build.rs
//! fn main() -> Result<(), Box<dyn std::error::Error>> {
//!     hac_codegen::Builder::new().spec("specs/ghv.spec").generate()?;
//!     Ok(())
//! }
//! // src/lib.rs:  include!(concat!(env!("OUT_DIR"), "/ghv.rs"));
//! ```
//! Each spec becomes `<out_dir>/<spec file stem>.rs`, the formatted output of
//! [`super::formatted`], and cargo is told to rerun the build script when a spec changes.

use std::path::{Path, PathBuf};

use super::EmitError;

/// Generates controller source files from specs at build time.
#[derive(Clone, Debug, Default)]
pub struct Builder {
    specs: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    cargo_directives: bool,
    simulation: bool,
    c: bool,
}

impl Builder {
    /// No specs yet; output to `$OUT_DIR`; `cargo::rerun-if-changed` lines printed.
    pub fn new() -> Self {
        Builder {
            cargo_directives: true,
            ..Builder::default()
        }
    }
    /// Add a spec (relative paths are relative to the build script's working directory, the
    /// package root).
    pub fn spec(mut self, path: impl AsRef<Path>) -> Self {
        self.specs.push(path.as_ref().to_path_buf());
        self
    }
    /// Write here instead of `$OUT_DIR`.
    pub fn out_dir(mut self, dir: impl AsRef<Path>) -> Self {
        self.out_dir = Some(dir.as_ref().to_path_buf());
        self
    }
    /// Print `cargo::rerun-if-changed=` lines (default on; off outside build scripts).
    pub fn cargo_directives(mut self, on: bool) -> Self {
        self.cargo_directives = on;
        self
    }

    /// Also write `<out_dir>/<stem>_sim.rs`, the specialised simulation of each spec
    /// ([`super::simulation_formatted`]; the spec needs a `vehicle` and a nonlinear scenario).
    pub fn simulation(mut self, on: bool) -> Self {
        self.simulation = on;
        self
    }

    /// Also write `<out_dir>/<prefix>.h` and `<prefix>.c`, the spec's controllers in C99
    /// ([`super::c_files`], the prefix the spec's stem): for a build script that compiles them
    /// with the `cc` crate into firmware or a C test.
    pub fn c(mut self, on: bool) -> Self {
        self.c = on;
        self
    }

    /// Emit every spec; returns the files written. Nothing is written for a spec that fails,
    /// and a file whose content is unchanged is not rewritten (its mtime stays, so cargo does not
    /// rebuild the includer needlessly).
    pub fn generate(&self) -> Result<Vec<PathBuf>, EmitError> {
        if self.specs.is_empty() {
            return Err(EmitError::Builder("no spec given (call `.spec(path)`)"));
        }
        let out = match &self.out_dir {
            Some(d) => d.clone(),
            None => std::env::var_os("OUT_DIR")
                .map(PathBuf::from)
                .ok_or(EmitError::Builder(
                    "OUT_DIR is not set: call `.out_dir(dir)` outside a build script",
                ))?,
        };
        let mut written = Vec::new();
        for spec in &self.specs {
            // A newline in the path would inject a directive into cargo's output (and, before
            // the header escaped it, code into the generated file).
            if spec.to_string_lossy().chars().any(char::is_control) {
                return Err(EmitError::Builder(
                    "a spec path contains a newline or another control character",
                ));
            }
            if self.cargo_directives {
                println!("cargo::rerun-if-changed={}", spec.display());
                // The recorded design is an input too, when there is one (a path that does not
                // exist would rerun the build script on every build).
                let recorded = hac_synth::offline::design_path(spec);
                if recorded.exists() {
                    println!("cargo::rerun-if-changed={}", recorded.display());
                }
                println!("cargo::rerun-if-env-changed=HAC_OFFLINE");
            }
            let text = super::formatted(spec)?;
            let stem = spec
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .ok_or(EmitError::Builder("a spec path has no file name"))?;
            written.push(write_if_changed(&out.join(format!("{stem}.rs")), &text)?);
            if self.simulation {
                let sim = super::simulation_formatted(spec)?;
                written.push(write_if_changed(&out.join(format!("{stem}_sim.rs")), &sim)?);
            }
            if self.c {
                let files = super::c_files(spec, None)?;
                let (h, c) = files.file_names();
                written.push(write_if_changed(&out.join(h), &files.header)?);
                written.push(write_if_changed(&out.join(c), &files.source)?);
            }
        }
        Ok(written)
    }
}

/// Write `text` unless the file already holds it (its mtime stays, so cargo does not rebuild the
/// includer needlessly).
fn write_if_changed(path: &Path, text: &str) -> Result<PathBuf, EmitError> {
    let same = std::fs::read_to_string(path).is_ok_and(|old| old == text);
    if !same {
        // Through a temporary sibling and a rename, so that a build killed mid-write never
        // leaves a truncated file for `include!` to read.
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".partial");
        let tmp = PathBuf::from(tmp);
        std::fs::write(&tmp, text)
            .and_then(|()| std::fs::rename(&tmp, path))
            .map_err(|source| {
                let _ = std::fs::remove_file(&tmp);
                EmitError::Write {
                    path: path.display().to_string(),
                    source,
                }
            })?;
    }
    Ok(path.to_path_buf())
}
