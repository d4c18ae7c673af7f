//! Running a study: each planned run executed once, resumed where a directory stops, in parallel.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;

use crate::output::write_atomic;
use crate::run::{self, RunOptions};
use crate::scenario::Scenario;
use reach::metrics::Rating;

use super::*;

/// Run one planned run and write its files.
pub(super) fn execute(
    spec: &RunSpec,
    dir: &Path,
    keep_series: bool,
    timing: bool,
) -> Result<(), StudyError> {
    let rec =
        run::run(&spec.scenario, &RunOptions::default()).map_err(|source| StudyError::Run {
            id: spec.id.clone(),
            source,
        })?;
    let m = rec.metrics.as_ref().expect("a filter run has metrics");
    let a = &m.actuators[spec.failed_actuator - 1];
    let c = rec.counters.as_ref().expect("a filter run has counters");
    let rating =
        Rating::from(Some(a.rise_time_s), m.rms).with_skipped_steps(c.skipped_steps, c.steps);
    let row = RunRow {
        study: spec.study.clone(),
        sensor: spec.sensor.clone(),
        placement: spec.placement.clone(),
        gait: spec.gait.clone(),
        failed_actuator: format!("A{}", spec.failed_actuator),
        seed: spec.seed,
        rise_time_s: a.rise_time_s,
        settling_time_s: a.settling_time_s,
        rms: m.rms,
        rating: rating.as_str().into(),
        consistency_fraction: m.consistency_fraction,
        final_health_sd: rec
            .estimate
            .last()
            .map_or(f64::NAN, |e| e.sd[spec.failed_actuator - 1]),
        health_bound: spec.health_bound,
    };
    if keep_series {
        let i = spec.failed_actuator - 1;
        let mut text = String::from(SERIES_HEADER);
        text.push('\n');
        for (k, &t) in rec.t.iter().enumerate() {
            let e = &rec.estimate[k];
            writeln!(
                text,
                "{},{},{},{},{},{}",
                t,
                e.health[i],
                rec.truth[k].health[i],
                csv_opt(e.window_mean),
                csv_opt(e.lower),
                csv_opt(e.upper)
            )
            .expect("writing to a String");
        }
        write_atomic(
            runs_dir(dir).join(format!("{}.series.csv", spec.id)),
            text.as_bytes(),
        )?;
    }
    if timing {
        write_atomic(timing_path(dir, &spec.id), timing_text(m.rtf).as_bytes())?;
    }
    // The row file goes last: its presence marks the run as done.
    let text = format!("{RUNS_HEADER}\n{}\n", row_line(&row));
    write_atomic(
        runs_dir(dir).join(format!("{}.csv", spec.id)),
        text.as_bytes(),
    )?;
    Ok(())
}

/// Check the result files of `spec` that `dir` already holds, as a resumed study would skip
/// them: a run file that does not read (truncated, edited, copied in part) or that holds another
/// run would otherwise count as done, and be refused only at the end, once every missing run had
/// been run, or never in a shard. Nothing to check when the run is not done yet.
pub(super) fn check_done(dir: &Path, spec: &RunSpec, keep_series: bool) -> Result<(), StudyError> {
    let row_path = runs_dir(dir).join(format!("{}.csv", spec.id));
    if !row_path.exists() {
        return Ok(());
    }
    let redo = |path: &Path, what: String| StudyError::Invalid {
        path: path.to_path_buf(),
        message: format!(
            "{what}; a damaged result of an earlier run, not resumed: remove it to run {} again",
            spec.id
        ),
    };
    let read = |path: &Path| -> Result<String, StudyError> {
        if path.is_dir() {
            return Err(redo(path, "is a directory, not a run file".into()));
        }
        let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
        String::from_utf8(bytes).map_err(|_| redo(path, "not UTF-8 text".into()))
    };
    let unwrap_invalid = |e: StudyError| match e {
        StudyError::Invalid { path, message } => redo(&path, message),
        e => e,
    };
    let row = parse_row(&row_path, &read(&row_path)?).map_err(unwrap_invalid)?;
    if let Some(why) = other_run(&row, spec) {
        return Err(redo(&row_path, why));
    }
    if keep_series {
        // The series goes first and the row last (`execute`): a row without its series lost it.
        let series = runs_dir(dir).join(format!("{}.series.csv", spec.id));
        if !series.exists() {
            return Err(redo(
                &row_path,
                format!("its series {} is missing", series.display()),
            ));
        }
        parse_series(&series, &read(&series)?, Some(spec.scenario.n_steps() + 1))
            .map_err(unwrap_invalid)?;
    }
    let timing = timing_path(dir, &spec.id);
    if timing.exists() {
        parse_timing(&timing, &read(&timing)?).map_err(unwrap_invalid)?;
    }
    Ok(())
}

/// Why `row` is not the result of `spec`, if it is not: it holds another run (a file copied or
/// renamed from another study, another shard's run or another seed).
pub(super) fn other_run(row: &RunRow, spec: &RunSpec) -> Option<String> {
    let expected = (
        spec.study.as_str(),
        spec.sensor.as_str(),
        spec.placement.as_str(),
        spec.gait.as_str(),
        format!("A{}", spec.failed_actuator),
        spec.seed,
    );
    let found = (
        row.study.as_str(),
        row.sensor.as_str(),
        row.placement.as_str(),
        row.gait.as_str(),
        row.failed_actuator.clone(),
        row.seed,
    );
    (found != expected).then(|| {
        format!(
            "holds the result of another run ({} {} {} {} {} seed {}, where this plan has {} {} {} {} {} seed {})",
            found.0,
            found.1,
            found.2,
            found.3,
            found.4,
            found.5,
            expected.0,
            expected.1,
            expected.2,
            expected.3,
            expected.4,
            expected.5
        )
    })
}

/// Run (a shard of) a study into `dir`, skipping runs already done; when the whole plan is
/// present, write the tables and figures.
pub fn run_study(
    kind: StudyKind,
    base: &Scenario,
    dir: &Path,
    opts: StudyOptions<'_>,
) -> Result<StudyReport, StudyError> {
    let start = Instant::now();
    let specs = plan(kind, base)?;
    if let Some(warn) = opts.warn {
        for w in resolution_warnings(kind, &specs) {
            warn(&w);
        }
    }
    // A run refused only once the study has started would leave its manifest behind.
    for spec in &specs {
        let refused = |source| StudyError::Config {
            id: spec.id.clone(),
            source,
        };
        spec.scenario
            .estimator_config()
            .validate()
            .map_err(refused)?;
        spec.scenario
            .simulation_config()
            .validate()
            .map_err(refused)?;
    }
    let manifest = StudyManifest {
        kind,
        scenario: base.text.clone(),
        scenario_source: base.source.clone(),
        duration: base.duration,
        filter_elements: base
            .filter_design
            .segments
            .iter()
            .map(|s| s.elements)
            .collect(),
        filter_resolution: specs
            .iter()
            .map(|s| (s.sensor.clone(), s.scenario.filter_resolution()))
            .collect(),
        runs: specs.iter().map(|s| s.id.clone()).collect(),
        reach_build: crate::BUILD.to_string(),
    };
    check_study_files(dir, kind, &manifest.runs)?;
    if let Some(old) = check_target(dir)? {
        if old.reach_build != manifest.reach_build {
            return Err(other_build(dir, &old, &manifest));
        }
        if !old.same_study(&manifest) {
            return Err(different_study(dir));
        }
    }
    let mine: Vec<&RunSpec> = specs
        .iter()
        .filter(|s| opts.shard.is_none_or(|sh| sh.runs(s.index)))
        .collect();
    // A Slurm array larger than the study gives shards past its run count: each is a valid
    // empty shard (its study.json, no run files) that `study merge` takes, so the array's
    // extra tasks succeed; it says so rather than finishing silently.
    if let (Some(sh), Some(warn)) = (opts.shard, opts.warn) {
        if mine.is_empty() {
            warn(&format!(
                "warning: shard {}/{} holds none of the study's {} runs (shard I/N runs plan \
                 entries I, I+N, ...; N above {} leaves shards empty): it writes study.json \
                 alone, which `reach study merge` accepts",
                sh.index,
                sh.count,
                specs.len(),
                specs.len()
            ));
        }
    }
    let keep = kind.keeps_series();
    for spec in &mine {
        check_done(dir, spec, keep)?;
    }
    std::fs::create_dir_all(runs_dir(dir)).map_err(|e| io_err(&runs_dir(dir), e))?;
    write_manifest(dir, &manifest)?;
    remove_stale_temporaries(dir);
    remove_stale_temporaries(&runs_dir(dir));
    let todo: Vec<&RunSpec> = mine
        .iter()
        .copied()
        .filter(|s| !runs_dir(dir).join(format!("{}.csv", s.id)).exists())
        .collect();
    let skipped = mine.len() - todo.len();
    // More threads than runs would only idle, and a count far beyond the machine's (a typo)
    // would try to spawn that many threads.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.min(todo.len()).max(1))
        .build()
        .map_err(|e| StudyError::Usage(format!("--jobs: {e}")))?;
    let done = std::sync::atomic::AtomicU64::new(0);
    let total = todo.len() as u64;
    pool.install(|| {
        todo.par_iter().try_for_each(|spec| {
            execute(spec, dir, keep, opts.timing)?;
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if let Some(p) = opts.progress {
                p(d, total);
            }
            Ok::<(), StudyError>(())
        })
    })?;
    let finalized = finalize_if_complete(dir, &manifest, start.elapsed().as_secs_f64())?;
    Ok(StudyReport {
        planned: specs.len(),
        executed: todo.len(),
        skipped,
        finalized,
        wall_s: start.elapsed().as_secs_f64(),
    })
}
