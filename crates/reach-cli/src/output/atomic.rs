//! Files that appear under their final name only once complete.
//!
//! [`AtomicFile::create`] opens a temporary sibling (`.NAME.tmp-PID-N` in the same directory, so
//! the final rename never crosses file systems); [`AtomicFile::commit`] flushes, fsyncs and renames
//! it to the final name. Dropping an `AtomicFile` without committing removes the temporary file.
//!
//! A run writes a set of files, and a set half replaced is as misleading as a half-written
//! file: [`FileSet`] makes the set atomic. While one is open on a thread, every
//! [`AtomicFile::commit`] there only completes its temporary, and [`FileSet::commit`] renames them
//! all into place, putting every file it replaced or removed back if any rename fails.

use std::cell::RefCell;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

use super::OutputError;

/// Distinguishes temporary files created by one process for the same final name.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporaries this process has on disk, for [`discard_temporaries`] when a signal ends
/// it: SIGTERM while `simulate` wrote its outputs left six `.NAME.tmp-PID-N` files (6 MB) in
/// `--out`, which no later run removes.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Held while a [`FileSet`] is renamed into place, so that a signal waits for the set to be
/// published whole (or put back) instead of ending the process with half of it renamed.
static PUBLISHING: Mutex<()> = Mutex::new(());

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

fn track(temp: &Path) {
    live().push(temp.to_path_buf());
}

fn untrack(temp: &Path) {
    live().retain(|p| p != temp);
}

/// Removes every temporary this process has on disk and returns with publishing held (a set
/// being renamed finishes first; none starts after), for a signal handler that then ends the
/// process: the outputs already published stay, the rest leave nothing behind.
pub fn discard_temporaries() -> MutexGuard<'static, ()> {
    let held = PUBLISHING.lock().unwrap_or_else(PoisonError::into_inner);
    for p in live().drain(..) {
        let _ = fs::remove_file(p);
    }
    held
}

/// A hidden sibling of `path` (`.NAME.KIND-PID-N`), unique in this process.
fn sibling(path: &Path, kind: &str) -> Option<PathBuf> {
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name()?);
    name.push(format!(
        ".{kind}-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    Some(path.with_file_name(name))
}

/// The files of the open [`FileSet`] of this thread: complete temporaries waiting for their
/// rename, and files to remove.
#[derive(Default)]
struct Pending {
    staged: Vec<(PathBuf, PathBuf)>,
    removals: Vec<PathBuf>,
}

thread_local! {
    // Thread-local rather than a handle passed down: every writer (CSV, MCAP, SVG, JSON) ends in
    // `AtomicFile::commit`, and none of them had to learn about sets for the set to hold.
    static OPEN_SET: RefCell<Option<Pending>> = const { RefCell::new(None) };
}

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
            Ok(m) if m.file_type().is_symlink() => link_target(given),
            _ => given.to_path_buf(),
        };
        let io_err = |source| OutputError::Io {
            path: final_path.clone(),
            source,
        };
        let temp_path = sibling(&final_path, "tmp").ok_or_else(|| {
            io_err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "not a file name",
            ))
        })?;
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temp_path)
            .map_err(io_err)?;
        track(&temp_path);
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
        let deferred = OPEN_SET.with(|set| match set.borrow_mut().as_mut() {
            Some(p) => {
                p.staged
                    .push((self.temp_path.clone(), self.final_path.clone()));
                true
            }
            None => false,
        });
        if deferred {
            // The set renames it, or removes it if the set fails.
            self.temp_path = PathBuf::new();
            return Ok(());
        }
        fs::rename(&self.temp_path, &self.final_path).map_err(io_err)?;
        untrack(&self.temp_path);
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
            untrack(&self.temp_path);
        }
    }
}

/// The file a symbolic link names, to be written through it: canonical where it exists; where
/// it does not yet (a link made ahead of the file), the target followed link by link and
/// joined to its canonical directory, as a shell's `>` creates it. Renamed onto the link
/// itself, `calibrate --out LINK` replaced a link to a missing file by a regular file and left
/// the target absent. A chain that ends nowhere (a loop, a missing directory) is left as given.
fn link_target(link: &Path) -> PathBuf {
    if let Ok(c) = fs::canonicalize(link) {
        return c;
    }
    let mut at = link.to_path_buf();
    // Linux's own bound on links followed in one lookup.
    for _ in 0..40 {
        match fs::symlink_metadata(&at) {
            Ok(m) if m.file_type().is_symlink() => {
                let Ok(next) = fs::read_link(&at) else { break };
                at = match at.parent() {
                    Some(d) if next.is_relative() => d.join(next),
                    _ => next,
                };
            }
            Ok(_) => break,
            Err(_) => {
                let dir = match at.parent() {
                    Some(d) if !d.as_os_str().is_empty() => d,
                    _ => Path::new("."),
                };
                if let (Ok(d), Some(name)) = (fs::canonicalize(dir), at.file_name()) {
                    return d.join(name);
                }
                break;
            }
        }
    }
    link.to_path_buf()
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

/// The output files of one run, published together: either every file of the set appears
/// (replacing the earlier run's files of the same names, and removing those given to
/// [`remove`](Self::remove)), or none does and every earlier file is left as it was.
///
/// While it is open, [`AtomicFile::commit`] on this thread completes (flushes and fsyncs) its
/// temporary without renaming it. [`commit`](Self::commit) then moves each file the set
/// replaces or removes aside to a hidden backup, renames the new files into place, and deletes
/// the backups; a failure at any step deletes the new files renamed so far and renames the
/// backups back. Dropped without a commit (an error on the way), it removes every temporary.
/// A set begun while another is open on the thread joins it: the outer one publishes.
#[must_use = "nothing is published until the set is committed"]
pub struct FileSet {
    owner: bool,
    // Not Send: the files it holds are the ones committed on this thread.
    _thread: std::marker::PhantomData<*const ()>,
}

impl FileSet {
    /// Opens a set on this thread (or joins the one open).
    pub fn begin() -> Self {
        let owner = OPEN_SET.with(|set| {
            let mut set = set.borrow_mut();
            if set.is_some() {
                false
            } else {
                *set = Some(Pending::default());
                true
            }
        });
        Self {
            owner,
            _thread: std::marker::PhantomData,
        }
    }

    /// Removes `path` (if it exists) when the set is published, and only then.
    pub fn remove(&self, path: impl AsRef<Path>) {
        let path = path.as_ref().to_path_buf();
        OPEN_SET.with(|set| {
            if let Some(p) = set.borrow_mut().as_mut() {
                p.removals.push(path);
            }
        });
    }

    /// Publishes the set (see the type's notes); the error names the file that failed.
    pub fn commit(self) -> Result<(), OutputError> {
        if !self.owner {
            return Ok(());
        }
        let pending = OPEN_SET
            .with(|set| set.borrow_mut().take())
            .unwrap_or_default();
        publish(pending)
    }
}

impl Drop for FileSet {
    fn drop(&mut self) {
        if !self.owner {
            return;
        }
        if let Some(p) = OPEN_SET.with(|set| set.borrow_mut().take()) {
            for (temp, _) in p.staged {
                let _ = fs::remove_file(&temp);
                untrack(&temp);
            }
        }
    }
}

fn publish(p: Pending) -> Result<(), OutputError> {
    let _publishing = PUBLISHING.lock().unwrap_or_else(PoisonError::into_inner);
    let io_err = |path: &Path, source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut backups: Vec<(PathBuf, PathBuf)> = Vec::new();
    let mut published: Vec<PathBuf> = Vec::new();
    let mut renamed = 0;
    let result = (|| -> Result<(), OutputError> {
        let replaced = p.staged.iter().map(|(_, f)| f);
        for path in replaced.chain(&p.removals) {
            if backups.iter().any(|(f, _)| f == path) {
                continue;
            }
            match fs::symlink_metadata(path) {
                Ok(m) if m.is_dir() => {
                    return Err(io_err(
                        path,
                        io::Error::other("is a directory, where an output file goes"),
                    ));
                }
                Ok(_) => {
                    let backup = sibling(path, "old")
                        .ok_or_else(|| io_err(path, io::Error::other("not a file name")))?;
                    fs::rename(path, &backup).map_err(|e| io_err(path, e))?;
                    backups.push((path.clone(), backup));
                }
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_err(path, e)),
            }
        }
        for (temp, path) in &p.staged {
            fs::rename(temp, path).map_err(|e| io_err(path, e))?;
            untrack(temp);
            renamed += 1;
            published.push(path.clone());
        }
        Ok(())
    })();
    match result {
        Ok(()) => {
            for (_, backup) in &backups {
                let _ = fs::remove_file(backup);
            }
            let mut dirs: Vec<PathBuf> = p
                .staged
                .iter()
                .map(|(_, f)| match f.parent() {
                    Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                    _ => PathBuf::from("."),
                })
                .collect();
            dirs.dedup();
            for d in dirs {
                if let Ok(d) = File::open(&d) {
                    let _ = d.sync_all();
                }
            }
            Ok(())
        }
        Err(e) => {
            for path in published.iter().rev() {
                let _ = fs::remove_file(path);
            }
            for (path, backup) in backups.iter().rev() {
                let _ = fs::rename(backup, path);
            }
            for (temp, _) in &p.staged[renamed..] {
                let _ = fs::remove_file(temp);
                untrack(temp);
            }
            Err(e)
        }
    }
}
