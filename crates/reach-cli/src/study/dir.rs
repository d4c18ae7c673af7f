//! A study directory checked before any run: the files it may hold, temporaries and foreign content.

use std::path::{Path, PathBuf};

use super::*;

pub(super) fn different_study(dir: &Path) -> StudyError {
    StudyError::Invalid {
        path: dir.join("study.json"),
        message:
            "this directory holds a different study (kind, scenario or plan); use another --out"
                .into(),
    }
}

/// A study directory whose `study.json` another build planned (`old`), resumed by this one.
pub(super) fn other_build(dir: &Path, old: &StudyManifest, this: &StudyManifest) -> StudyError {
    StudyError::Invalid {
        path: dir.join("study.json"),
        message: format!(
            "planned by {}, and this is {}: the runs of one study must come from one build \
             (finish it with that build, or start a new study in another --out)",
            old.build_name(),
            this.build_name()
        ),
    }
}

/// `text` without a leading UTF-8 byte-order mark: an editor on Windows adds one on saving, as
/// it may CRLF line ends, which the study's files are read with too (the scenario, a trial log
/// and every other text input take both).
pub(super) fn without_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Why `dir` is no study directory, pointing at the study directories inside it: `OUT` given
/// where `OUT/<study>` was meant is the likely slip.
pub(super) fn no_study(dir: &Path) -> StudyError {
    let message = if !dir.exists() {
        "no such directory (give a study directory, one holding study.json)".to_string()
    } else if !dir.is_dir() {
        "not a directory (give a study directory, one holding study.json)".to_string()
    } else {
        let mut inside: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.join("study.json").is_file())
            .map(|p| p.display().to_string())
            .collect();
        inside.sort();
        if inside.is_empty() {
            "holds no study.json, so it is no study directory".to_string()
        } else {
            format!(
                "holds no study.json, so it is no study directory; the study directories in it: {} (give one of them)",
                inside.join(", ")
            )
        }
    };
    StudyError::Invalid {
        path: dir.to_path_buf(),
        message,
    }
}

/// Every file a study of `kind` with the runs `ids` reads back or writes into its directory:
/// the manifest, the tables, the figures and each run's files under `runs/` (with its id).
pub(super) fn study_files(kind: StudyKind, ids: &[String]) -> Vec<(PathBuf, Option<&str>)> {
    let mut names: Vec<String> = ["study.json", "runs.csv", "summary.md", "timing.md"]
        .map(String::from)
        .to_vec();
    match kind {
        StudyKind::Sensors => {
            names.extend(["rms.svg".into(), "rise_time.svg".into()]);
            names.extend(["gps", "imu", "bend"].map(|s| format!("health_{s}.svg")));
        }
        StudyKind::Placement { sensor } => {
            names.push(format!("placement_{}.svg", sensor_name(sensor)));
        }
        StudyKind::Gaits => names.extend(["gaits_rms.svg".into(), "gaits_rise_time.svg".into()]),
        StudyKind::Consistency => {
            names.extend(["gps", "imu", "bend"].map(|s| format!("nis_{s}.svg")));
        }
    }
    let mut files: Vec<(PathBuf, Option<&str>)> =
        names.iter().map(|n| (PathBuf::from(n), None)).collect();
    for id in ids {
        for ext in ["csv", "series.csv", "timing.csv"] {
            files.push((Path::new("runs").join(format!("{id}.{ext}")), Some(id)));
        }
    }
    files
}

/// Refuse, before anything is read or written, a study directory where one of the study's
/// files ([`study_files`]) is taken by something other than a regular file: a directory there
/// failed only once every run had run (writing the tables), a FIFO as `study.json` or a run
/// file hung the study reading it, and one as `summary.md` was silently replaced. A symbolic
/// link to a regular file is read and written through, as elsewhere.
pub(super) fn check_study_files(
    dir: &Path,
    kind: StudyKind,
    ids: &[String],
) -> Result<(), StudyError> {
    if !dir.is_dir() {
        return Ok(());
    }
    for (name, id) in study_files(kind, ids) {
        let path = dir.join(&name);
        if let Ok(m) = std::fs::metadata(&path)
            && !m.is_file()
        {
            let why = match id {
                Some(id) => format!("not a run file: remove it to run {id} again"),
                None => "where the study reads or writes its file of that name; remove it or \
                         use another --out"
                    .into(),
            };
            return Err(not_a_regular_file(path, &m, &why));
        }
    }
    Ok(())
}

/// `path` (metadata `m`) is no regular file; `why` says what that stops.
pub(super) fn not_a_regular_file(path: PathBuf, m: &std::fs::Metadata, why: &str) -> StudyError {
    StudyError::Invalid {
        path,
        message: format!(
            "exists and is not a regular file ({}), {why}",
            if m.is_dir() {
                "a directory"
            } else {
                "a FIFO, device or socket"
            }
        ),
    }
}

/// A temporary of [`crate::output::atomic`] (`.NAME.tmp-PID-N`), never a result.
pub(super) fn is_temporary(name: &std::ffi::OsStr) -> bool {
    let name = name.to_string_lossy();
    name.starts_with('.') && name.contains(".tmp-")
}

/// Check `dir` as the target of a study or merge before anything is written into it: the
/// manifest it already holds, if any. A directory with files but no `study.json` is refused,
/// so a study never mixes into (or leaves a `study.json` in) someone else's files; an empty
/// `runs/` and temporaries are what a study killed before its manifest leaves, and are allowed.
pub(super) fn check_target(dir: &Path) -> Result<Option<StudyManifest>, StudyError> {
    match std::fs::metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(dir, e)),
        Ok(m) if !m.is_dir() => {
            return Err(StudyError::Invalid {
                path: dir.to_path_buf(),
                message: "exists and is not a directory".into(),
            });
        }
        Ok(_) => {}
    }
    let runs = runs_dir(dir);
    if runs.exists() && !runs.is_dir() {
        return Err(StudyError::Invalid {
            path: runs,
            message: "exists and is not a directory (a study keeps its runs there)".into(),
        });
    }
    if dir.join("study.json").exists() {
        return read_manifest(dir).map(Some);
    }
    let listing = |d: &Path| -> Result<Vec<PathBuf>, StudyError> {
        Ok(std::fs::read_dir(d)
            .map_err(|e| io_err(d, e))?
            .filter_map(|e| e.ok())
            .filter(|e| !is_temporary(&e.file_name()))
            .map(|e| e.path())
            .collect())
    };
    let mut foreign = listing(dir)?;
    if runs.is_dir() {
        foreign.retain(|p| p != &runs);
        foreign.extend(listing(&runs)?);
    }
    foreign.sort();
    if let Some(first) = foreign.first() {
        return Err(StudyError::Invalid {
            path: dir.to_path_buf(),
            message: format!(
                "holds files ({}{}) but no study.json, so it is no study directory; use another --out",
                first.display(),
                if foreign.len() > 1 { ", ..." } else { "" }
            ),
        });
    }
    Ok(None)
}

/// Remove the temporaries (`.NAME.tmp-PID-N`, see [`crate::output::atomic`]) that a killed
/// process left in `dir`. Only those of processes no longer running go (checked in `/proc`, so
/// nothing is removed where there is none): another shard may be writing into the same
/// directory. Best effort: a temporary that cannot be removed is harmless, never read.
pub(super) fn remove_stale_temporaries(dir: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix('.')
            .and_then(|n| n.rsplit_once(".tmp-"))
            .and_then(|(_, tail)| tail.split_once('-'))
            .and_then(|(pid, n)| n.parse::<u64>().ok().and(pid.parse::<u32>().ok()))
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}
