//! Merging shards into one study directory, and finishing a study once every run is present.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::output::write_atomic;
use crate::scenario::Scenario;

use super::*;

/// Join shard directories into `out` and write the tables and figures. Every shard (its plan
/// and every run file) and `out` itself are checked before anything is written, so a refused
/// merge leaves `out` as it was; a new `out` is built under a temporary sibling name and
/// renamed into place once complete.
pub fn merge(out: &Path, shards: &[PathBuf]) -> Result<StudyReport, StudyError> {
    let start = Instant::now();
    let first = shards.first().ok_or_else(|| {
        StudyError::Usage("study merge needs at least one shard directory".into())
    })?;
    let manifest = read_manifest(first)?;
    for d in shards {
        let m = read_manifest(d)?;
        if m.reach_build != manifest.reach_build {
            return Err(StudyError::Invalid {
                path: d.join("study.json"),
                message: format!(
                    "planned by {}, but {} by {}: the shards of one study must come from one build",
                    m.build_name(),
                    first.join("study.json").display(),
                    manifest.build_name()
                ),
            });
        }
        if !m.same_study(&manifest) {
            return Err(StudyError::Invalid {
                path: d.join("study.json"),
                message: format!("planned a different study than {}", first.display()),
            });
        }
    }
    let specs = manifest_plan(first, &manifest)?;
    check_study_files(out, manifest.kind, &manifest.runs)?;
    let existing = check_target(out)?;
    if let Some(m) = &existing
        && m.reach_build != manifest.reach_build
    {
        return Err(StudyError::Invalid {
            path: out.join("study.json"),
            message: format!(
                "holds a study planned by {}, the shards by {}: one study's runs must come \
                 from one build; merge into another --out",
                m.build_name(),
                manifest.build_name()
            ),
        });
    }
    if existing.as_ref().is_some_and(|m| !m.same_study(&manifest)) {
        return Err(different_study(out));
    }
    // Run files by name, with the file each came from. What `out` already holds counts as a
    // source too, so a differing copy is refused rather than silently replaced.
    let mut files: BTreeMap<std::ffi::OsString, (PathBuf, Vec<u8>)> = BTreeMap::new();
    let sources = existing.is_some().then_some(out).into_iter();
    for d in sources.chain(shards.iter().map(PathBuf::as_path)) {
        let rd = runs_dir(d);
        if !rd.is_dir() {
            continue;
        }
        let mut entries: Vec<_> = std::fs::read_dir(&rd)
            .map_err(|e| io_err(&rd, e))?
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "csv"))
            .filter(|p| !p.file_name().is_some_and(is_temporary))
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                return Err(StudyError::Invalid {
                    path: p,
                    message: "is a directory, not a run file".into(),
                });
            }
            // A FIFO would block the read forever.
            if let Ok(m) = std::fs::metadata(&p)
                && !m.is_file()
            {
                return Err(not_a_regular_file(p, &m, "not a run file"));
            }
            let bytes = std::fs::read(&p).map_err(|e| io_err(&p, e))?;
            let text = std::str::from_utf8(&bytes).map_err(|_| StudyError::Invalid {
                path: p.clone(),
                message: "not UTF-8 text".into(),
            })?;
            let file_name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            let file_name = file_name.unwrap_or_default();
            let (id, kind) = if let Some(id) = file_name.strip_suffix(".series.csv") {
                (id, RunFile::Series)
            } else if let Some(id) = file_name.strip_suffix(".timing.csv") {
                (id, RunFile::Timing)
            } else {
                (file_name.trim_end_matches(".csv"), RunFile::Row)
            };
            // A file of no planned run was copied into the result, unread by its tables.
            let spec = specs.get(id).ok_or_else(|| StudyError::Invalid {
                path: p.clone(),
                message: format!(
                    "is no run of this study (its plan in study.json has no run `{id}`): a file \
                     of another study? remove it"
                ),
            })?;
            match kind {
                RunFile::Series => {
                    // The plan's scenarios keep the base's duration; the runs used the
                    // manifest's.
                    let rows = (manifest.duration / spec.scenario.dt).round() as usize + 1;
                    parse_series(&p, text, Some(rows))?;
                }
                RunFile::Timing => {
                    parse_timing(&p, text)?;
                }
                RunFile::Row => {
                    if let Some(why) = other_run(&parse_row(&p, text)?, spec) {
                        // The tables group the runs by what their row says, not by file name.
                        return Err(StudyError::Invalid {
                            path: p.clone(),
                            message: format!("{why}: a file of another run or study? remove it"),
                        });
                    }
                }
            }
            let name = p.file_name().expect("a listed file has a name").to_owned();
            match files.get(&name) {
                // Two shards that both ran one run (a resubmitted array task) measured its
                // wall clock twice: the same result, and the first copy's timing is kept.
                Some((q, b)) if kind != RunFile::Timing && *b != bytes => {
                    return Err(StudyError::Invalid {
                        path: p.clone(),
                        message: format!(
                            "differs from {}: two shards hold this run with different results; keep one",
                            q.display()
                        ),
                    });
                }
                Some(_) => {}
                None => {
                    files.insert(name, (p, bytes));
                }
            }
        }
    }
    let build = |dir: &Path| -> Result<bool, StudyError> {
        let rd = runs_dir(dir);
        std::fs::create_dir_all(&rd).map_err(|e| io_err(&rd, e))?;
        for (name, (_, bytes)) in &files {
            let target = rd.join(name);
            if std::fs::read(&target).ok().as_deref() != Some(bytes.as_slice()) {
                write_atomic(&target, bytes)?;
            }
        }
        write_manifest(dir, &manifest)?;
        finalize_if_complete(dir, &manifest, start.elapsed().as_secs_f64())
    };
    let finalized = if out.exists() {
        build(out)?
    } else {
        let staging = staging_dir(out)?;
        let built = build(&staging).and_then(|f| {
            std::fs::rename(&staging, out)
                .map(|()| f)
                .map_err(|e| io_err(out, e))
        });
        if built.is_err() {
            let _ = std::fs::remove_dir_all(&staging);
        }
        built?
    };
    let present = manifest
        .runs
        .iter()
        .filter(|id| runs_dir(out).join(format!("{id}.csv")).exists())
        .count();
    Ok(StudyReport {
        planned: manifest.runs.len(),
        executed: 0,
        skipped: present,
        finalized,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Which of a run's files (`runs/<id>.csv`, `.series.csv`, `.timing.csv`).
#[derive(Clone, Copy, PartialEq, Eq)]
enum RunFile {
    Row,
    Series,
    Timing,
}

/// The runs `manifest` (the `study.json` of `dir`) plans, by id, planned again from its scenario:
/// the runs a merge may take. A run list edited in `study.json` (a run left out, a run of another
/// plan) is refused, since the tables would then be made of what the list says.
pub(super) fn manifest_plan(
    dir: &Path,
    manifest: &StudyManifest,
) -> Result<BTreeMap<String, RunSpec>, StudyError> {
    let invalid = |message: String| StudyError::Invalid {
        path: dir.join("study.json"),
        message,
    };
    let base = Scenario::from_toml(&manifest.scenario, &manifest.scenario_source)
        .map_err(|e| invalid(format!("its scenario does not read: {e}")))?;
    let specs = plan_runs(manifest.kind, &base, false)
        .map_err(|e| invalid(format!("its scenario plans no study: {e}")))?;
    let ids: Vec<&String> = specs.iter().map(|s| &s.id).collect();
    if ids.len() != manifest.runs.len() || ids.iter().zip(&manifest.runs).any(|(a, b)| *a != b) {
        let first = ids
            .iter()
            .zip(&manifest.runs)
            .position(|(a, b)| *a != b)
            .unwrap_or(ids.len().min(manifest.runs.len()));
        return Err(invalid(format!(
            "its run list ({} runs) is not the plan of its scenario ({} runs; they differ at \
             entry {}): was study.json edited?",
            manifest.runs.len(),
            ids.len(),
            first + 1
        )));
    }
    Ok(specs.into_iter().map(|s| (s.id.clone(), s)).collect())
}

/// A new, empty temporary sibling of `out` (`.NAME.tmp-PID-merge`, so the final rename stays on
/// one file system), its parents created.
pub(super) fn staging_dir(out: &Path) -> Result<PathBuf, StudyError> {
    let name = out.file_name().ok_or_else(|| StudyError::Invalid {
        path: out.to_path_buf(),
        message: "--out needs a directory name".into(),
    })?;
    let mut temp = std::ffi::OsString::from(".");
    temp.push(name);
    temp.push(format!(".tmp-{}-merge", std::process::id()));
    let staging = out.with_file_name(temp);
    if let Some(parent) = staging.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
    }
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir(&staging).map_err(|e| io_err(&staging, e))?;
    Ok(staging)
}

pub(super) fn finalize_if_complete(
    dir: &Path,
    manifest: &StudyManifest,
    wall_s: f64,
) -> Result<bool, StudyError> {
    let mut rows = Vec::with_capacity(manifest.runs.len());
    for id in &manifest.runs {
        let p = runs_dir(dir).join(format!("{id}.csv"));
        if !p.exists() {
            return Ok(false);
        }
        let text = std::fs::read_to_string(&p).map_err(|e| io_err(&p, e))?;
        rows.push(parse_row(&p, &text)?);
    }
    let mut text = String::from(RUNS_HEADER);
    text.push('\n');
    for r in &rows {
        text.push_str(&row_line(r));
        text.push('\n');
    }
    write_atomic(dir.join("runs.csv"), text.as_bytes())?;
    let series = |id: &str| -> Result<Option<Series>, StudyError> {
        let p = runs_dir(dir).join(format!("{id}.series.csv"));
        if p.exists() {
            read_series(&p).map(Some)
        } else {
            Ok(None)
        }
    };
    let mut md = String::new();
    match manifest.kind {
        StudyKind::Sensors => summarize_sensors(dir, &rows, manifest, &series, &mut md)?,
        StudyKind::Placement { sensor } => summarize_placement(dir, sensor, &rows, &mut md)?,
        StudyKind::Gaits => summarize_gaits(dir, &rows, &mut md)?,
        StudyKind::Consistency => summarize_consistency(dir, &rows, manifest, &series, &mut md)?,
    }
    if !manifest.filter_resolution.is_empty() {
        let list: Vec<String> = manifest
            .filter_resolution
            .iter()
            .map(|(sensor, res)| format!("{sensor} {res}"))
            .collect();
        writeln!(
            md,
            "\nFilter model resolution (elements per segment): {}.",
            list.join(", ")
        )
        .ok();
    }
    write_atomic(dir.join("summary.md"), md.as_bytes())?;
    // Wall-clock figures live apart from the deterministic tables, and only where a run kept
    // them (`--timing`): a study without them leaves no timing.md, nor an older one.
    let mut rtfs = Vec::new();
    for id in &manifest.runs {
        let p = timing_path(dir, id);
        if p.exists() {
            let text = std::fs::read_to_string(&p).map_err(|e| io_err(&p, e))?;
            rtfs.push(parse_timing(&p, &text)?);
        }
    }
    let timing_md = dir.join("timing.md");
    if rtfs.is_empty() {
        if timing_md.is_file() {
            std::fs::remove_file(&timing_md).map_err(|e| io_err(&timing_md, e))?;
        }
        return Ok(true);
    }
    let mean_rtf = rtfs.iter().sum::<f64>() / rtfs.len() as f64;
    let min_rtf = rtfs.iter().copied().fold(f64::INFINITY, f64::min);
    let timing = format!(
        "# {} timing\n\n| runs timed | last invocation wall time (s) | mean filter RTF | min filter RTF | cores |\n|---|---|---|---|---|\n| {} of {} | {:.1} | {:.1} | {:.1} | {} |\n",
        manifest.kind.name(),
        rtfs.len(),
        rows.len(),
        wall_s,
        mean_rtf,
        min_rtf,
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    write_atomic(timing_md, timing.as_bytes())?;
    Ok(true)
}
