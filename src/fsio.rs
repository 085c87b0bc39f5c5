//! Files that survive a kill, a full disk and a second process: whole files written by
//! temp file + fsync + rename (+ folder fsync), reads bounded in size before they are
//! trusted, and an exclusive lock per output folder.
//!
//! Guarantees: after [`write_atomic`] returns, the file holds the new content even if the
//! machine loses power; if it fails or the process is killed during it, the file holds
//! the old content (or does not exist), never a mixture or a truncated file.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The largest file [`read_bounded`] accepts by default (256 MiB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Writes `bytes` to `path` atomically: a temp file beside it, fsync, rename over `path`,
/// fsync of the folder.
///
/// # Errors
/// I/O errors (the old file, if any, is then unchanged and the temp file removed).
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let path = path.as_ref();
    let dir = folder_of(path);
    let name = path
        .file_name()
        .ok_or_else(|| Error::invalid("path", format!("{} names no file", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let written = (|| -> std::io::Result<()> {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        sync_folder(&dir)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    Ok(written?)
}

/// Reads a whole file as UTF-8 text, refusing one larger than `max_bytes`.
///
/// # Errors
/// [`Error::InvalidParameter`] for a file over the limit; [`Error::Serialization`] for
/// text that is not UTF-8; I/O errors.
pub fn read_bounded(path: impl AsRef<Path>, max_bytes: u64) -> Result<String> {
    let path = path.as_ref();
    let buf = read_bounded_bytes(path, max_bytes)?;
    String::from_utf8(buf)
        .map_err(|e| Error::Serialization(format!("{}: not UTF-8 text ({e})", path.display())))
}

/// Reads a whole file, refusing one larger than `max_bytes`.
///
/// # Errors
/// [`Error::InvalidParameter`] for a file over the limit; I/O errors.
pub fn read_bounded_bytes(path: impl AsRef<Path>, max_bytes: u64) -> Result<Vec<u8>> {
    let path = path.as_ref();
    let f = File::open(path)?;
    let len = f.metadata()?.len();
    if len > max_bytes {
        return Err(too_large(path, len, max_bytes));
    }
    let mut buf = Vec::with_capacity(len as usize);
    f.take(max_bytes + 1).read_to_end(&mut buf)?;
    if buf.len() as u64 > max_bytes {
        return Err(too_large(path, buf.len() as u64, max_bytes));
    }
    Ok(buf)
}

fn too_large(path: &Path, len: u64, max: u64) -> Error {
    Error::invalid(
        "file",
        format!(
            "{} has {len} bytes, more than the {max} accepted",
            path.display()
        ),
    )
}

/// An exclusive lock on an output folder, held while the value lives (the OS releases it
/// when the process ends, however it ends).
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    path: PathBuf,
}

impl FolderLock {
    /// Takes the lock file `name` in `folder` (created if missing) without waiting.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when another writer holds it; I/O errors.
    pub fn acquire(folder: impl AsRef<Path>, name: &str) -> Result<Self> {
        let path = folder.as_ref().join(name);
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)?;
        match file.try_lock() {
            Ok(()) => Ok(FolderLock { _file: file, path }),
            Err(std::fs::TryLockError::WouldBlock) => Err(Error::state(
                "output folder",
                format!(
                    "{} is locked by another writer (another run on the same folder?)",
                    path.display()
                ),
            )),
            Err(std::fs::TryLockError::Error(e)) => Err(e.into()),
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Checks that `folder` takes a write of `probe_bytes` now (a read-only or full folder is
/// found before work that cannot be undone, such as a robot episode).
///
/// # Errors
/// The I/O error of the probe.
pub fn check_writable(folder: impl AsRef<Path>, probe_bytes: usize) -> Result<()> {
    let probe = folder
        .as_ref()
        .join(format!("{PROBE_PREFIX}{}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = File::create(&probe)?;
        f.write_all(&vec![0u8; probe_bytes])?;
        f.sync_all()
    })();
    let _ = std::fs::remove_file(&probe);
    Ok(result?)
}

/// The name of [`check_writable`]'s probe files: `.write-probe-<pid>`.
const PROBE_PREFIX: &str = ".write-probe-";

/// Removes the probe files that [`check_writable`] left in `folder` when its process was
/// killed between writing and removing one; call it while holding the folder's lock
/// ([`FolderLock`]), so that no other process's probe is live. The number removed.
///
/// # Errors
/// The I/O error of listing the folder or removing a probe.
pub fn remove_stale_probes(folder: impl AsRef<Path>) -> Result<usize> {
    let mut removed = 0;
    for entry in std::fs::read_dir(folder.as_ref())? {
        let entry = entry?;
        let is_probe = entry
            .file_name()
            .to_str()
            .is_some_and(|n| n.starts_with(PROBE_PREFIX));
        if is_probe && entry.file_type()?.is_file() {
            std::fs::remove_file(entry.path())?;
            removed += 1;
        }
    }
    Ok(removed)
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn sync_folder(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// Writes a CSV file of numbers with a header line, atomically ([`write_atomic`]).
///
/// # Errors
/// I/O errors.
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<()> {
    let mut text = header.join(",");
    text.push('\n');
    for row in rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())
}
