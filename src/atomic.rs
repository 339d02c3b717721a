//! Writes that are whole or absent.
//!
//! A kill during a write used to leave a CSV that parsed but held 13,848 of 2,000,001 rows, with
//! its previous content lost. Every output file is now written to a temporary file in the same
//! directory and renamed over the target (atomic on POSIX file systems): a reader sees the old
//! file or the new one, never a part. Errors name the file that failed, not only its directory.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary sibling of `path`: `.NAME.partial.PID.K.EXT`, unique per process and call, so
/// that concurrent runs into one directory never write into each other's temporary file (the
/// last rename wins with a whole file); the extension is kept, because the PNG encoder chooses
/// the format by it.
pub fn partial_path(path: &Path) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.partial.{}.{k}{ext}", std::process::id()))
}

/// `error` with the file it concerns in its message.
pub fn name_file(path: &Path, error: std::io::Error) -> std::io::Error {
    std::io::Error::new(error.kind(), format!("{}: {error}", path.display()))
}

/// A file being written under its temporary sibling ([`partial_path`]): [`Partial::commit`]
/// syncs it and renames it over the target; dropped without a commit (an error, a panic), it is
/// removed. A writer that produces its content piece by piece (a CSV streamed while a scenario
/// flies) thus keeps the rule of this module without holding the content in memory.
pub struct Partial {
    path: PathBuf,
    tmp: PathBuf,
    /// `None` once committed.
    w: Option<std::io::BufWriter<std::fs::File>>,
}

impl Partial {
    /// Create the temporary sibling of `path` (errors name `path`).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let tmp = partial_path(path);
        let file = std::fs::File::create(&tmp).map_err(|e| name_file(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            w: Some(std::io::BufWriter::new(file)),
        })
    }

    /// The file this will become.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flush, sync and rename over the target. On failure the temporary file is removed and the
    /// target keeps its previous content.
    pub fn commit(mut self) -> std::io::Result<()> {
        let result = (|| {
            let Some(w) = self.w.take() else {
                return Ok(());
            };
            let file = w.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            drop(file);
            std::fs::rename(&self.tmp, &self.path)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        result.map_err(|e| name_file(&self.path, e))
    }
}

impl Write for Partial {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.w {
            Some(w) => w.write(buf),
            None => Err(std::io::Error::other("write after commit")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.w.as_mut().map_or(Ok(()), |w| w.flush())
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        if self.w.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `path` through `fill` into its temporary sibling, syncs it, and renames it over
/// `path`. On failure the temporary file is removed and `path` keeps its previous content.
pub fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut file = Partial::create(path)?;
    fill(&mut file).map_err(|e| name_file(path, e))?;
    file.commit()
}

/// [`write_with`] for bytes in memory.
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    write_with(path, |w| w.write_all(bytes.as_ref()))
}

/// Renames a finished temporary file (written by a library that wants a path) over `path`.
pub fn commit(tmp: &Path, path: &Path) -> std::io::Result<()> {
    std::fs::rename(tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        name_file(path, e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_keeps_the_old_content_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("hac-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.csv");
        write(&path, "old\n").unwrap();
        let err = write_with(&path, |w| {
            w.write_all(b"new, partial")?;
            Err(std::io::Error::other("killed"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("a.csv: killed"), "{err}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old\n");
        let leftovers = std::fs::read_dir(&dir)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .map(|e| e.file_name().to_string_lossy().contains(".partial."))
                    .unwrap_or(false)
            })
            .count();
        assert_eq!(leftovers, 0, "a temporary file was left behind");
        write(&path, "new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new\n");
        let png = partial_path(&dir.join("x.png"));
        let name = png.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with(".x.partial.") && name.ends_with(".png"),
            "{name}"
        );
        assert_ne!(
            partial_path(&dir.join("x.png")),
            png,
            "temporaries must be unique"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A file streamed through [`Partial`] appears under its name only when committed; dropped
    /// before (a failed flight), it leaves neither the file nor its temporary.
    #[test]
    fn a_partial_file_is_whole_or_absent() {
        let dir = std::env::temp_dir().join(format!("hac-atomic-partial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.csv");
        let mut p = Partial::create(&path).unwrap();
        writeln!(p, "t,x").unwrap();
        assert!(!path.exists(), "the final name exists before the commit");
        drop(p);
        let names = || -> Vec<String> {
            let mut v: Vec<String> = std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        };
        assert!(names().is_empty(), "{:?}", names());
        let mut p = Partial::create(&path).unwrap();
        for i in 0..100_000 {
            writeln!(p, "{i},{}", 2 * i).unwrap();
        }
        assert!(!path.exists());
        p.commit().unwrap();
        assert_eq!(names(), vec!["s.csv".to_string()]);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 100_000);
        assert_eq!(text.lines().last(), Some("99999,199998"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Writers racing on one file (threads here, concurrent `hac run`s in use) each leave the
    /// file whole: one writer's content, never a mix or a truncation.
    #[test]
    fn concurrent_writers_leave_one_whole_file() {
        let dir = std::env::temp_dir().join(format!("hac-atomic-race-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.csv");
        let lines = 20_000;
        std::thread::scope(|s| {
            for t in 0..8 {
                let path = &path;
                s.spawn(move || {
                    let body: String = (0..lines).map(|i| format!("{t},{i}\n")).collect();
                    write(path, body).unwrap();
                });
            }
        });
        let got = std::fs::read_to_string(&path).unwrap();
        let first = got
            .lines()
            .next()
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .to_string();
        assert_eq!(got.lines().count(), lines);
        assert!(got.lines().all(|l| l.starts_with(&format!("{first},"))));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
