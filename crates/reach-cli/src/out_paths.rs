//! Output paths checked before any work: a directory that can be made, names no directory or
//! device holds, and outputs that overwrite neither an input nor each other.

use std::path::PathBuf;

use crate::{Failure, bad_input, runtime};

/// An output directory given as --out, checked before any work: an existing non-directory
/// there is bad input (exit 2). A directory that does not exist yet is created and removed
/// again at once (with any parents it needed), so that a path no directory can be made at (a
/// file among its parents, a place like `/proc`, no permission) fails now rather than after
/// the whole run, as the same write failure it would have been (exit 1, the system's reason
/// once; `tests/inputs.rs`).
pub(crate) fn check_out_dir(out: &std::path::Path) -> Result<(), Failure> {
    match std::fs::metadata(out) {
        Ok(m) if !m.is_dir() => Err(bad_input(anyhow::anyhow!(
            "--out {}: exists and is not a directory (give a directory, or a new name)",
            out.display()
        ))),
        Ok(_) => writable(out).map_err(|e| {
            runtime(anyhow::Error::new(e).context(format!(
                "--out {}: cannot write into the directory (checked before the run)",
                out.display()
            )))
        }),
        // A symbolic link whose target is missing (or a loop of links) was "cannot create the
        // directory ... File exists (os error 17)", exit 1: the path exists, as a link.
        Err(_) if std::fs::symlink_metadata(out).is_ok_and(|m| m.file_type().is_symlink()) => {
            Err(bad_input(anyhow::anyhow!(
                "--out {}: is a symbolic link to {}, which does not exist or is a loop of \
                 links (create its target, or give another --out)",
                out.display(),
                std::fs::read_link(out).map_or("?".into(), |t| t.display().to_string())
            )))
        }
        Err(_) => {
            // Deepest first, so that they can be removed in this order.
            let missing: Vec<&std::path::Path> = out
                .ancestors()
                .filter(|a| !a.as_os_str().is_empty())
                .take_while(|a| std::fs::symlink_metadata(a).is_err())
                .collect();
            match std::fs::create_dir_all(out) {
                Ok(()) => {
                    for m in &missing {
                        let _ = std::fs::remove_dir(m);
                    }
                    Ok(())
                }
                Err(e) => Err(runtime(anyhow::Error::new(e).context(format!(
                    "--out {}: cannot create the directory (checked before the run)",
                    out.display()
                )))),
            }
        }
    }
}

/// A run's outputs are renamed into `out` when complete, so one of their names taken there by
/// something other than a regular file (a directory, a FIFO, a device) would fail only after
/// the whole run (a directory), or be replaced by a regular file (a FIFO): refused before any
/// work instead. A symbolic link to a regular file is written through, as elsewhere.
pub(crate) fn check_run_files(out: &std::path::Path, files: &[PathBuf]) -> Result<(), Failure> {
    for p in files {
        if let Ok(m) = std::fs::metadata(p) {
            if !m.is_file() {
                return Err(bad_input(anyhow::anyhow!(
                    "--out {}: {} exists and is not a regular file ({}), which the run's output \
                     of that name would have to replace; remove it or give another --out",
                    out.display(),
                    p.display(),
                    if m.is_dir() {
                        "a directory"
                    } else {
                        "a FIFO, device or socket"
                    }
                )));
            }
        }
    }
    Ok(())
}

/// A file as the file system names it: canonical where it exists, else its canonical parent
/// joined with its name (an output not yet written), else as given.
pub(crate) fn file_identity(p: &std::path::Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match (std::fs::canonicalize(&parent), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// Refuse (exit 2, before any work) a command whose outputs would overwrite one of its inputs
/// or each other: the sweep of 2026-12-23 found `calibrate m.csv --out m.csv` replacing the
/// markers with the calibration, and `tune --out F --report F` losing the tuned scenario.
/// Each entry is the option's name and its path.
pub(crate) fn distinct_files(
    inputs: &[(&str, Option<&std::path::Path>)],
    outputs: &[(&str, Option<&std::path::Path>)],
) -> Result<(), Failure> {
    let ids = |v: &[(&str, Option<&std::path::Path>)]| -> Vec<(String, PathBuf, PathBuf)> {
        v.iter()
            .filter_map(|(name, p)| {
                p.map(|p| (name.to_string(), p.to_path_buf(), file_identity(p)))
            })
            .collect()
    };
    let (ins, outs) = (ids(inputs), ids(outputs));
    for (k, (oname, opath, oid)) in outs.iter().enumerate() {
        let clash = ins
            .iter()
            .chain(outs[..k].iter())
            .find(|(_, _, id)| id == oid);
        if let Some((name, path, _)) = clash {
            return Err(bad_input(anyhow::anyhow!(
                "{oname} {}: the same file as {name} {}; it would be overwritten (give another name)",
                opath.display(),
                path.display()
            )));
        }
    }
    Ok(())
}

/// An output file given as an option (`tune --out`, `--report`, `generate-trial --markers`):
/// checked before any work instead of after a whole tune. A directory in its place, a parent
/// that does not exist or is no directory are wrong arguments (exit 2); a parent that cannot be
/// reached otherwise (permissions) is the same runtime failure (exit 1, with the OS reason) as
/// a write that fails.
pub(crate) fn check_out_file(option: &str, path: Option<&std::path::Path>) -> Result<(), Failure> {
    let Some(path) = path else { return Ok(()) };
    if path.is_dir() {
        return Err(bad_input(anyhow::anyhow!(
            "{option} {}: is a directory (give a file name)",
            path.display()
        )));
    }
    // Every output is renamed into place (output/atomic.rs), so a device or FIFO there
    // (`--out /dev/null`) would be replaced by a regular file: as root, /dev/null itself.
    if let Ok(m) = std::fs::metadata(path) {
        if !m.is_file() {
            return Err(bad_input(anyhow::anyhow!(
                "{option} {}: is not a regular file (a device, FIFO or socket), which the \
                 output, written under a temporary name and renamed, would replace (give a \
                 file name; calibrate and fit-stiffness write to stdout without --out)",
                path.display()
            )));
        }
    }
    let cannot_write = |d: &std::path::Path, e: std::io::Error| {
        runtime(anyhow::Error::new(e).context(format!(
            "{option} {}: cannot write into {}",
            path.display(),
            d.display()
        )))
    };
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => match std::fs::metadata(d) {
            Ok(m) if m.is_dir() => writable(d).map_err(|e| cannot_write(d, e)),
            Ok(_) => Err(bad_input(anyhow::anyhow!(
                "{option} {}: {} is not a directory",
                path.display(),
                d.display()
            ))),
            // A path naming no directory is a wrong argument, like a missing input file; other
            // failures (permissions, a dead mount) are the system's, with its reason.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(bad_input(anyhow::anyhow!(
                "{option} {}: directory {} does not exist",
                path.display(),
                d.display()
            ))),
            Err(e) => Err(cannot_write(d, e)),
        },
        _ => {
            let here = std::path::Path::new(".");
            writable(here).map_err(|e| cannot_write(here, e))
        }
    }
}

/// Whether a file can be made in the existing directory `dir`, by making one and removing it:
/// the outputs are written there under temporary names (output/atomic.rs). A directory that
/// exists but takes no file (`/sys`, a read-only mount, no permission) failed only at the
/// end: `fit-stiffness --out /sys/s.toml` after its 12 s fit, `simulate --out /sys` after
/// the whole run. Permission bits alone do not tell it (root writes through them, a
/// read-only mount refuses root too).
fn writable(dir: &std::path::Path) -> std::io::Result<()> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let probe = dir.join(format!(".reach-probe-{}-{nanos}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)?;
    std::fs::remove_file(&probe)
}
