//! Files that appear under their final name only once complete.
//!
//! [`AtomicFile::create`] opens a temporary sibling (`.NAME.tmp-PID-N` in the same directory, so
//! the final rename never crosses file systems); [`AtomicFile::commit`] flushes, fsyncs and renames
//! it to the final name. Dropping an `AtomicFile` without committing removes the temporary file.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::OutputError;

/// Distinguishes temporary files created by one process for the same final name.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A file written under a temporary name and renamed to its final name by [`commit`](Self::commit).
///
/// Implements [`Write`] and [`Seek`] (writes are buffered). I/O errors returned through those
/// traits carry the final path in their message.
#[derive(Debug)]
pub struct AtomicFile {
    final_path: PathBuf,
    temp_path: PathBuf,
    file: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Opens a new temporary sibling of `path` for writing. `path` itself is not touched until
    /// [`commit`](Self::commit); an existing file there is replaced only then.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, OutputError> {
        let given = path.as_ref();
        // Through a symbolic link to the file it names, as a shell's `>` writes: renamed onto
        // the link itself, the output replaced the link and left its target as it was.
        let final_path = match fs::symlink_metadata(given) {
            Ok(m) if m.file_type().is_symlink() => {
                fs::canonicalize(given).unwrap_or_else(|_| given.to_path_buf())
            }
            _ => given.to_path_buf(),
        };
        let io_err = |source| OutputError::Io {
            path: final_path.clone(),
            source,
        };
        let name = final_path.file_name().ok_or_else(|| {
            io_err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "not a file name",
            ))
        })?;
        let mut temp_name = std::ffi::OsString::from(".");
        temp_name.push(name);
        temp_name.push(format!(
            ".tmp-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let temp_path = final_path.with_file_name(temp_name);
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temp_path)
            .map_err(io_err)?;
        Ok(Self {
            final_path,
            temp_path,
            file: Some(BufWriter::new(file)),
        })
    }

    /// The final name the file gets on [`commit`](Self::commit).
    pub fn path(&self) -> &Path {
        &self.final_path
    }

    /// The temporary name the data is written under until [`commit`](Self::commit).
    pub fn temp_path(&self) -> &Path {
        &self.temp_path
    }

    /// Flushes the buffer, fsyncs the data, renames the temporary file to the final name (replacing
    /// any file there) and fsyncs the directory where the platform allows it.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let io_err = |source| OutputError::Io {
            path: self.final_path.clone(),
            source,
        };
        let Some(writer) = self.file.take() else {
            return Err(io_err(io::Error::other("file already closed")));
        };
        let file = writer.into_inner().map_err(|e| io_err(e.into_error()))?;
        file.sync_all().map_err(io_err)?;
        drop(file);
        fs::rename(&self.temp_path, &self.final_path).map_err(io_err)?;
        // The rename is durable only once the directory is synced; not every platform can open a
        // directory, so this step is best effort.
        let dir = match self.final_path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        // Nothing left to clean up: the temporary name no longer exists.
        self.temp_path = PathBuf::new();
        Ok(())
    }

    fn writer(&mut self) -> io::Result<&mut BufWriter<File>> {
        self.file
            .as_mut()
            .ok_or_else(|| io::Error::other("file already closed"))
    }

    fn name_error(&self, e: io::Error) -> io::Error {
        io::Error::new(e.kind(), format!("{}: {e}", self.final_path.display()))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.writer().and_then(|w| w.write(buf)) {
            Ok(n) => Ok(n),
            Err(e) => Err(self.name_error(e)),
        }
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        match self.writer().and_then(|w| w.write_all(buf)) {
            Ok(()) => Ok(()),
            Err(e) => Err(self.name_error(e)),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match self.writer().and_then(|w| w.flush()) {
            Ok(()) => Ok(()),
            Err(e) => Err(self.name_error(e)),
        }
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        match self.writer().and_then(|w| w.seek(pos)) {
            Ok(n) => Ok(n),
            Err(e) => Err(self.name_error(e)),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Some(writer) = self.file.take() {
            // Uncommitted: discard the buffer unwritten.
            let (file, _unwritten) = writer.into_parts();
            drop(file);
        }
        // Also after a commit that failed past closing the file (a rename onto a directory,
        // say): the temporary must not outlive the error. A successful commit cleared the path.
        if !self.temp_path.as_os_str().is_empty() {
            let _ = fs::remove_file(&self.temp_path);
        }
    }
}

/// Writes `bytes` to `path` atomically (temporary sibling, fsync, rename).
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), OutputError> {
    let mut file = AtomicFile::create(path)?;
    let written = file.writer().and_then(|w| w.write_all(bytes));
    match written {
        Ok(()) => file.commit(),
        Err(source) => Err(OutputError::Io {
            path: file.path().to_path_buf(),
            source,
        }),
    }
}
