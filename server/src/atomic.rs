//! Atomic, durable file writes, shared by the command line and the server's designs folder.
//!
//! A file is written under a temporary name in its own folder (`.<name>.tmp-<pid>-<n>`,
//! created new, never over an existing file), synced, renamed over the target, and the folder
//! is synced so the rename survives a power cut. A reader therefore sees the old file or the
//! new one, never a part. Temporary names are recognised by [`is_temporary`] so that a folder
//! can be cleaned of what a killed process left behind.

use std::collections::BTreeSet;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A write that failed: the file it was for, and why. Nothing was left half-written.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot write: {source}", path.display())]
pub struct WriteError {
    /// The file being written (or the folder being synced).
    pub path: PathBuf,
    /// The operating system's reason.
    #[source]
    pub source: io::Error,
}

/// Temporary files made by this process so far (part of their names).
static TEMPORARIES: AtomicU64 = AtomicU64::new(0);

/// Whether `name` is a temporary file name of [`write()`] / [`write_all`].
pub fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp-")
}

/// Writes `bytes` to `path` atomically and durably (see the module docs).
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_all(&[(path.to_path_buf(), bytes)])
}

/// Writes files as a set: each to a temporary name in its folder first (synced), then all
/// renamed into place, then their folders synced. On a failure before the renames, every
/// temporary file is removed and no target changed.
pub fn write_all(files: &[(PathBuf, &[u8])]) -> Result<(), WriteError> {
    let temps: Vec<PathBuf> = files.iter().map(|(path, _)| temporary(path)).collect();
    let fail = |path: &Path, source: io::Error| {
        for t in &temps {
            let _ = fs::remove_file(t);
        }
        WriteError {
            path: path.to_path_buf(),
            source,
        }
    };
    for ((path, bytes), tmp) in files.iter().zip(&temps) {
        let write = || -> io::Result<()> {
            let mut f = OpenOptions::new().write(true).create_new(true).open(tmp)?;
            f.write_all(bytes)?;
            f.sync_all()
        };
        write().map_err(|e| fail(path, e))?;
    }
    for ((path, _), tmp) in files.iter().zip(&temps) {
        fs::rename(tmp, path).map_err(|e| fail(path, e))?;
    }
    let folders: BTreeSet<PathBuf> = files.iter().map(|(path, _)| folder(path)).collect();
    folders.iter().try_for_each(|dir| sync_folder(dir))
}

/// Syncs folder `dir`, so that the renames and removals made in it are durable.
pub fn sync_folder(dir: &Path) -> Result<(), WriteError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|source| WriteError {
            path: dir.to_path_buf(),
            source,
        })
}

/// The folder `path` is in (`.` for a bare file name).
fn folder(path: &Path) -> PathBuf {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf()
}

/// A fresh temporary name beside `path`.
fn temporary(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = TEMPORARIES.fetch_add(1, Ordering::Relaxed);
    folder(path).join(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_is_written_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.txt");
        let b = dir.path().join("b.txt");
        write_all(&[(a.clone(), b"one"), (b.clone(), b"two")]).unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"one");
        assert_eq!(fs::read(&b).unwrap(), b"two");
        // A second set whose last file cannot be written leaves the first files as they were.
        let missing = dir.path().join("no-such-folder").join("c.txt");
        let err = write_all(&[(a.clone(), b"changed"), (missing.clone(), b"x")]).unwrap_err();
        assert_eq!(err.path, missing);
        assert_eq!(fs::read(&a).unwrap(), b"one");
        let left: Vec<String> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| is_temporary(n))
            .collect();
        assert!(left.is_empty(), "temporaries left: {left:?}");
    }
}
