//! The `reach` command: arguments parsed, each command run, its failure reported with its exit
//! status (2 for bad input, 1 for a runtime failure).
//!
//! # Modules
//! | module | owns |
//! | --- | --- |
//! | `args` | the commands and options as clap parses them |
//! | `failure` | a failure's exit status and the one line it is reported as |
//! | `out_paths` | output paths checked before any work |
//! | `simulate_cmd` | `reach simulate` |
//! | `study_cmd` | `reach study` and `study merge` |
//! | `tune_cmd` | `reach tune` |
//! | `stream_cmd` | `reach stream` |
//! | `observability_cmd` | `reach observability` |
//! | `lab_cmd` | the laboratory commands: `calibrate`, `fit-stiffness`, `replay`, `generate-trial` |
//!
//! The formats and the front ends they drive live in the library (`reach_cli`); this binary
//! only wires arguments to them.

#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use reach_cli::report;
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};

/// `eprintln!` through `reach_cli::terminal::eprint_line`: a failed write dropped (std's
/// panics on a pipe whose reader has gone, exit 101 for every outcome) and control characters
/// from user text (a name, a path, a quoted TOML line) escaped.
macro_rules! eprintln {
    ($($arg:tt)*) => {
        reach_cli::terminal::eprint_line(format_args!($($arg)*))
    };
}

mod args;
mod failure;
mod lab_cmd;
mod observability_cmd;
mod out_paths;
mod simulate_cmd;
mod stream_cmd;
mod study_cmd;
mod tune_cmd;

pub(crate) use failure::{Failure, bad_input, error_line, runtime, to_stdout};
pub(crate) use out_paths::{check_out_dir, check_out_file, check_run_files, distinct_files};

pub(crate) use args::LabArgs;
use args::{Cli, Command, ScenarioCommand};
use observability_cmd::observability_cmd;
use simulate_cmd::simulate;
use stream_cmd::stream_cmd;
use study_cmd::study_cmd;
use tune_cmd::tune_cmd;

fn manpage(out: Option<PathBuf>) -> Result<(), Failure> {
    use clap::CommandFactory;
    let render = |cmd: clap::Command| -> Vec<u8> {
        let mut buf = Vec::new();
        clap_mangen::Man::new(cmd)
            .render(&mut buf)
            .expect("rendering into memory");
        buf
    };
    let mut cmd = Cli::command().disable_help_subcommand(true);
    cmd.build();
    let Some(dir) = out else {
        use std::io::Write;
        return std::io::stdout()
            .write_all(&render(cmd))
            .context("writing the manual page to stdout")
            .map_err(runtime);
    };
    check_out_dir(&dir)?;
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("creating {}", dir.display()))
        .map_err(runtime)?;
    // One page per command, named as clap_mangen names them (reach.1, reach-simulate.1, ...).
    fn pages(cmd: &clap::Command, out: &mut Vec<clap::Command>) {
        for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
            pages(sub, out);
        }
        out.push(cmd.clone());
    }
    let mut all = Vec::new();
    pages(&cmd, &mut all);
    let named: Vec<(PathBuf, clap::Command)> = all
        .into_iter()
        .map(|page| {
            (
                dir.join(clap_mangen::Man::new(page.clone()).get_filename()),
                page,
            )
        })
        .collect();
    // A directory or FIFO under one page's name failed after the pages before it were written.
    let paths: Vec<PathBuf> = named.iter().map(|(p, _)| p.clone()).collect();
    check_run_files(&dir, &paths)?;
    for (path, page) in named {
        reach_cli::output::write_atomic(path, &render(page)).map_err(runtime)?;
    }
    Ok(())
}

pub(crate) fn load_scenario(config: &Option<PathBuf>) -> Result<Scenario, Failure> {
    match config {
        Some(p) => Scenario::from_path(p).map_err(bad_input),
        None => Scenario::from_toml(DEFAULT_SCENARIO, "<embedded default>").map_err(bad_input),
    }
}

/// Print clap's help, version or usage error, and the status for it. clap's own
/// `Error::exit` drops a failed write: `reach --help > /dev/full` (or into a pipe whose reader
/// has gone) exited 0 with nothing written, where every command's own output exits 1 naming
/// stdout. A usage error keeps its status 2 whether stderr took it or not.
fn clap_exit(e: &clap::Error) -> ExitCode {
    use std::io::Write;
    let code = e.exit_code();
    // A usage error quotes the value given (`--seed $'\e[31m'`), and clap writes it as it is
    // to a terminal (it strips escape sequences only when stderr is not one). With a control
    // character in any argument, clap's plain text (its styles and escape sequences stripped)
    // goes out, the controls left in it escaped.
    let controls =
        std::env::args_os().any(|a| reach_cli::terminal::has_controls(&a.to_string_lossy()));
    if code != 0 && controls {
        let plain = e.render().to_string();
        let _ = write!(
            std::io::stderr(),
            "{}",
            reach_cli::terminal::escape_controls(&plain, true)
        );
        return ExitCode::from(u8::try_from(code).unwrap_or(2));
    }
    let written = e.print().and_then(|()| std::io::stdout().flush());
    match written {
        Err(w) if code == 0 => {
            let what = if e.kind() == clap::error::ErrorKind::DisplayVersion {
                "the version"
            } else {
                "the help"
            };
            eprintln!("error: writing {what} to stdout: {w}");
            ExitCode::from(1)
        }
        _ => ExitCode::from(u8::try_from(code).unwrap_or(2)),
    }
}

/// On SIGINT, SIGTERM or SIGHUP, the outputs being written are discarded before the process
/// ends by the signal as it did before: an interrupted `simulate` or `replay` left its hidden
/// temporaries in --out. A set of outputs being renamed into place is finished first.
#[cfg(unix)]
fn discard_temporaries_on_signal() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            let _publishing = reach_cli::output::atomic::discard_temporaries();
            let _ = signal_hook::low_level::emulate_default_handler(signal);
            std::process::exit(128 + signal);
        }
    });
}

fn main() -> ExitCode {
    #[cfg(unix)]
    discard_temporaries_on_signal();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_exit(&e),
    };
    let result = match cli.command {
        Command::Simulate {
            config,
            out,
            plot,
            truth_only,
            timing,
            duration,
            seed,
            quiet,
        } => simulate(
            config,
            out,
            report::Outputs {
                svg: plot,
                timing,
                ..report::Outputs::default()
            },
            truth_only,
            duration,
            seed,
            quiet,
        ),
        Command::Study { which } => study_cmd(which),
        Command::Tune {
            config,
            derive,
            blocks,
            tune_r,
            iterations,
            target,
            out,
            report,
        } => distinct_files(
            &[("--config", config.as_deref())],
            &[("--out", out.as_deref()), ("--report", report.as_deref())],
        )
        .and_then(|()| check_out_file("--out", out.as_deref()))
        .and_then(|()| check_out_file("--report", report.as_deref()))
        .and_then(|()| {
            tune_cmd(
                config, derive, blocks, tune_r, iterations, target, out, report,
            )
        }),
        Command::Stream {
            lab,
            json,
            drop_late,
            out,
            quiet,
        } => stream_cmd(lab, json, drop_late, out, quiet),
        Command::Observability {
            config,
            sensor,
            placements,
            duration,
            skip_s,
            delta,
            health,
            out,
        } => observability_cmd(
            config,
            sensor,
            &placements,
            duration,
            skip_s,
            delta,
            health.as_deref(),
            out,
        ),
        Command::Scenario {
            what: ScenarioCommand::Default,
        } => to_stdout("the scenario", DEFAULT_SCENARIO),
        Command::Scenario {
            what: ScenarioCommand::Ucsd3,
        } => to_stdout("the scenario", reach_cli::lab::UCSD3_SCENARIO),
        Command::Calibrate { markers, out } => {
            distinct_files(&[("markers", Some(&markers))], &[("--out", out.as_deref())])
                .and_then(|()| check_out_file("--out", out.as_deref()))
                .and_then(|()| lab_cmd::calibrate(markers, out))
        }
        Command::GenerateTrial {
            health,
            seed,
            robot_seed,
            duration,
            delay_s,
            raw_noise,
            config,
            out,
            markers,
        } => {
            // The name generate_trial gives the truth file beside the log.
            let truth = PathBuf::from(format!("{}.truth.toml", out.display()));
            distinct_files(
                &[("--config", config.as_deref())],
                &[
                    ("--out", Some(&out)),
                    ("the truth file", Some(&truth)),
                    ("--markers", markers.as_deref()),
                ],
            )
            .and_then(|()| {
                lab_cmd::generate_trial(
                    health, seed, robot_seed, duration, delay_s, raw_noise, config, out, markers,
                )
            })
        }
        Command::Replay {
            trial,
            lab,
            out,
            plot,
            timing,
            quiet,
        } => lab_cmd::replay(trial, lab, out, plot, timing, quiet),
        Command::FitStiffness {
            trial,
            config,
            calibration,
            delay_s,
            out,
        } => distinct_files(
            &[
                ("the trial log", Some(&trial)),
                ("--config", config.as_deref()),
                ("--calibration", calibration.as_deref()),
            ],
            &[("--out", out.as_deref())],
        )
        .and_then(|()| check_out_file("--out", out.as_deref()))
        .and_then(|()| lab_cmd::fit_stiffness(trial, config, calibration, delay_s, out)),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            use std::io::Write;
            // Into memory first: the generator panics on a write error (a closed pipe).
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "reach", &mut script);
            std::io::stdout()
                .write_all(&script)
                .context("writing the completion script to stdout")
                .map_err(runtime)
        }
        Command::Manpage { out } => manpage(out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", error_line(&f.error));
            ExitCode::from(f.status)
        }
    }
}
