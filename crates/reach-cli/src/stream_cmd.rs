//! `reach stream`: a log on stdin, one estimate row per sample on stdout.

use std::path::PathBuf;

use anyhow::Context;

use reach_cli::report::{self};
use reach_cli::scenario::Scenario;

use crate::args::LabArgs;
use crate::{Failure, bad_input, check_out_dir, check_run_files, runtime};

pub(crate) fn stream_cmd(
    lab: LabArgs,
    json: bool,
    drop_late: bool,
    out: Option<PathBuf>,
    quiet: bool,
) -> Result<(), Failure> {
    use reach_cli::stream::{self, StreamError, StreamOptions};
    if let Some(dir) = &out {
        check_out_dir(dir)?;
        check_run_files(dir, &[dir.join("summary.json")])?;
    }
    let sc = lab
        .config
        .as_deref()
        .map(Scenario::from_path)
        .transpose()
        .map_err(bad_input)?;
    let mut options = crate::lab_cmd::lab_options(&lab)?;
    let stdout = std::io::stdout().lock();
    // A bad row's report quotes its cells, user text bound for a terminal.
    let stderr = reach_cli::terminal::EscapedLines::new(std::io::stderr());
    let opts = StreamOptions {
        json,
        drop_late,
        quiet_rows: quiet,
        strict: lab.strict,
    };
    // An MCAP file on stdin (REACH recording or ROS 2 bag, any sensors) becomes table rows.
    let (input, sc, from_mcap) = reach_cli::samples::stream_input(
        std::io::BufReader::new(std::io::stdin()),
        sc,
        options.calibration.as_ref(),
    )
    .map_err(|m| bad_input(anyhow::anyhow!(m)))?;
    if from_mcap {
        // Its rows are angles already, calibrated on the way where the bag held raw outputs.
        options.calibration = None;
    }
    if let Some(w) = sc.as_ref().and_then(Scenario::imu_resolution_warning) {
        eprintln!("{w}");
    }
    let report = stream::run_stream(
        sc.as_ref(),
        &options,
        input,
        "<stdin>",
        stdout,
        stderr,
        opts,
    )
    .map_err(|e| match e {
        StreamError::Header { .. }
        | StreamError::Scenario(_)
        | StreamError::Period(_)
        | StreamError::Gap(_)
        | StreamError::Restarted(_) => bad_input(e),
        _ => runtime(e),
    })?;
    eprintln!("{}", stream::describe(&report));
    for w in reach_cli::report::filter_warnings("<stdin>", report.counters.as_ref()) {
        eprintln!("{w}");
    }
    // A header and not one row: nothing was estimated, and the latencies above are no
    // measurement (they were reported as 0 ms, with a summary.json of them, exit 0).
    if report.estimates == 0 && report.bad_rows == 0 {
        return Err(bad_input(anyhow::anyhow!(
            "<stdin>: the input ended after its header, before the first row: nothing was \
             estimated (nothing written with --out)"
        )));
    }
    // Rows came and none was usable: the input was wrong throughout, not a run that went well.
    if report.estimates == 0 && report.bad_rows > 0 {
        let first = report
            .bad_row_list
            .first()
            .map(|b| format!(" (the first: line {}: {})", b.line, b.describe()))
            .unwrap_or_default();
        return Err(bad_input(anyhow::anyhow!(
            "<stdin>: no row was accepted: {} bad rows{first}",
            report.bad_rows
        )));
    }
    // Rows came and not one held a sample: the filter only predicted throughout (a sensor that
    // never reported, or a table of other sensors' columns), which is no estimate.
    if report.estimates > 0
        && report
            .counters
            .as_ref()
            .is_some_and(|c| c.updates == 0 && c.skipped_steps == 0)
    {
        // One row estimated and no update: normally the row at the estimator's start time,
        // which takes the initial estimate and no update whatever it holds. A one-row log, or
        // one whose other rows were all bad, was said to have "every sensor cell empty" though
        // its row had samples.
        if report.estimates == 1 {
            let bad = report
                .bad_row_list
                .first()
                .map(|b| {
                    format!(
                        ", the other {} bad (the first: line {}: {})",
                        report.bad_rows,
                        b.line,
                        b.describe()
                    )
                })
                .unwrap_or_default();
            return Err(bad_input(anyhow::anyhow!(
                "<stdin>: only one row was estimated{bad}, and it made no measurement update \
                 (a row at the estimator's start time takes the initial estimate without one; \
                 a row with every sensor cell empty has none): nothing was estimated from the \
                 log (nothing written with --out)"
            )));
        }
        return Err(bad_input(anyhow::anyhow!(
            "<stdin>: no row held a sample: every sensor cell of all {} rows was empty, so the \
             filter only predicted (nothing written with --out)",
            report.estimates
        )));
    }
    if let (Some(dir), Some(sc)) = (out, &report.scenario) {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating {}", dir.display()))
            .map_err(runtime)?;
        report::write_summary(&dir, &stream::summary_json(sc, &report))
            .with_context(|| format!("writing {}", dir.join("summary.json").display()))
            .map_err(runtime)?;
    }
    Ok(())
}
