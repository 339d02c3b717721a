//! `hac gen --target fmu`: each subsystem of a spec as an FMI 2.0 co-simulation FMU
//! (`PREFIX_SUB.fmu`), built from the text `hac_codegen::emit::fmu_sources` renders: the C
//! target's files and the fmi2 wrapper compiled with the system C compiler into the platform's
//! shared library, zipped with `modelDescription.xml` and the sources.
//!
//! The archive is deterministic (entries in a fixed order, stored, with the zip epoch as their
//! time), so the same spec gives the same FMU bytes with the same compiler.

use std::io::Write;
use std::path::{Path, PathBuf};

use hac_codegen::emit::{fmu_sources, FmuSources};

/// Why no FMU was written.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("{0}")]
    Emit(#[from] hac_codegen::emit::EmitError),
    #[error(
        "target `fmu`: FMI 2.0 names no binary folder for {os}/{arch} (it has linux64, darwin64 \
         and win64; build the library from the FMU's sources/ yourself)"
    )]
    Platform {
        os: &'static str,
        arch: &'static str,
    },
    #[error("target `fmu`: `{cc}` cannot compile {what}:\n{stderr}")]
    Compile {
        cc: String,
        what: String,
        stderr: String,
    },
    #[error("target `fmu`: cannot run the C compiler `{cc}` ({source}); set CC or install one")]
    NoCompiler {
        cc: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write `{path}`: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// The FMI 2.0 binary folder and shared-library extension of the platform hac runs on.
pub fn platform() -> Result<(&'static str, &'static str), FmuError> {
    use std::env::consts::{ARCH, OS};
    match (OS, ARCH) {
        ("linux", "x86_64") => Ok(("linux64", "so")),
        ("macos", "x86_64" | "aarch64") => Ok(("darwin64", "dylib")),
        (os, arch) => Err(FmuError::Platform { os, arch }),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FmuError + '_ {
    move |source| FmuError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Builds every subsystem's FMU of `spec` into `out` (created); returns the files written.
pub fn build(spec: &Path, prefix: Option<&str>, out: &Path) -> Result<Vec<PathBuf>, FmuError> {
    let (folder, ext) = platform()?;
    let sources = fmu_sources(spec, prefix)?;
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut written = Vec::new();
    for (k, f) in sources.fmus.iter().enumerate() {
        let library = compile(&sources, k, out, ext)?;
        let path = out.join(format!("{}.fmu", f.model_identifier));
        let (h, c) = sources.c.file_names();
        let entries: Vec<(String, Vec<u8>)> = vec![
            (
                "modelDescription.xml".into(),
                f.model_description.clone().into_bytes(),
            ),
            (
                format!("binaries/{folder}/{}.{ext}", f.model_identifier),
                library,
            ),
            (
                format!("sources/{h}"),
                sources.c.header.clone().into_bytes(),
            ),
            (
                format!("sources/{c}"),
                sources.c.source.clone().into_bytes(),
            ),
            (
                format!("sources/{}", f.wrapper_name),
                f.wrapper.clone().into_bytes(),
            ),
        ];
        let tmp = crate::atomic::partial_path(&path);
        zip_to(&tmp, &entries).map_err(io(&path))?;
        crate::atomic::commit(&tmp, &path).map_err(io(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// Compiles subsystem `k`'s shared library in a scratch directory under `out`; its bytes.
fn compile(sources: &FmuSources, k: usize, out: &Path, ext: &str) -> Result<Vec<u8>, FmuError> {
    let f = &sources.fmus[k];
    let dir = out.join(format!(
        ".build-{}-{}",
        f.model_identifier,
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let (h, c) = sources.c.file_names();
    for (name, text) in [
        (h.as_str(), &sources.c.header),
        (c.as_str(), &sources.c.source),
        (f.wrapper_name.as_str(), &f.wrapper),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(io(&p))?;
    }
    let lib = dir.join(format!("{}.{ext}", f.model_identifier));
    let cc = hac_codegen::emit::c_compiler();
    let result = std::process::Command::new(&cc)
        .args(["-std=c99", "-O2", "-fPIC", "-shared", "-o"])
        .arg(&lib)
        .arg(dir.join(&c))
        .arg(dir.join(&f.wrapper_name))
        .arg("-lm")
        .output()
        .map_err(|source| FmuError::NoCompiler {
            cc: cc.clone(),
            source,
        })?;
    if !result.status.success() {
        return Err(FmuError::Compile {
            cc,
            what: f.wrapper_name.clone(),
            stderr: String::from_utf8_lossy(&result.stderr).into_owned(),
        });
    }
    let bytes = std::fs::read(&lib).map_err(io(&lib))?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(bytes)
}

/// A zip of `entries`, stored, in order, with the zip epoch as every entry's time.
fn zip_to(path: &Path, entries: &[(String, Vec<u8>)]) -> std::io::Result<()> {
    let file = std::fs::File::create(path)?;
    let mut z = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    for (name, bytes) in entries {
        z.start_file(name.as_str(), options)
            .map_err(std::io::Error::other)?;
        z.write_all(bytes)?;
    }
    z.finish().map_err(std::io::Error::other)?.sync_all()
}
