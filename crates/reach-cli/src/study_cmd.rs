//! `reach study`: the studies, their shards, resumes and merges.

use reach_cli::progress::Progress;
use reach_cli::study::{self, StudyKind, StudyOptions};

use crate::args::{PlacementSensor, StudyCommand};
use crate::{Failure, bad_input, check_out_dir, load_scenario, runtime};

pub(crate) fn study_cmd(which: StudyCommand) -> Result<(), Failure> {
    let (kinds, args) = match which {
        StudyCommand::Merge { out, dirs } => {
            check_out_dir(&out)?;
            let r = study::merge(&out, &dirs).map_err(|e| match e {
                study::StudyError::Invalid { .. }
                | study::StudyError::Usage(_)
                | study::StudyError::Config { .. } => bad_input(e),
                _ => runtime(e),
            })?;
            if r.finalized {
                eprintln!("merged {} runs into {}", r.planned, out.display());
            } else {
                eprintln!(
                    "merged {} of {} runs into {}; the study is incomplete (run the missing shards, then merge again)",
                    r.skipped,
                    r.planned,
                    out.display()
                );
            }
            return Ok(());
        }
        StudyCommand::Sensors(a) => (vec![StudyKind::Sensors], a),
        StudyCommand::Gaits(a) => (vec![StudyKind::Gaits], a),
        StudyCommand::Consistency(a) => (vec![StudyKind::Consistency], a),
        StudyCommand::Placement { sensor, args } => {
            let kinds = match sensor {
                Some(PlacementSensor::Imu) => vec![StudyKind::Placement {
                    sensor: assrsim::SensorKind::Imu,
                }],
                Some(PlacementSensor::Bend) => vec![StudyKind::Placement {
                    sensor: assrsim::SensorKind::Bend,
                }],
                None => vec![
                    StudyKind::Placement {
                        sensor: assrsim::SensorKind::Imu,
                    },
                    StudyKind::Placement {
                        sensor: assrsim::SensorKind::Bend,
                    },
                ],
            };
            (kinds, args)
        }
    };
    check_out_dir(&args.out)?;
    check_not_a_study_dir(&args.out, &kinds)?;
    let mut base = load_scenario(&args.config)?;
    if let Some(k) = args.filter_elements {
        if k == 0 {
            return Err(bad_input(anyhow::anyhow!(
                "--filter-elements: must be at least 1"
            )));
        }
        base.filter_design = base.filter_design.clone().with_elements_per_segment(k);
        base.filter_resolution_default = false;
        base.refresh_filter_damping();
        base.estimator_config()
            .validate()
            .map_err(|e| bad_input(anyhow::anyhow!("--filter-elements {k}: {}", e.message)))?;
    }
    if let Some(d) = args.duration {
        // NaN and at most a step here; an infinity is left to the common bound below, which
        // names it (refused here, `--duration inf` "must be longer than the step", which it is).
        if d.is_nan() || d <= base.dt {
            return Err(bad_input(anyhow::anyhow!(
                "--duration: must be longer than the step ({} s), got {}",
                reach::error::Num(base.dt),
                reach::error::Num(d)
            )));
        }
        if let Some(e) = reach_cli::scenario::duration_override_problem(&base, d) {
            return Err(bad_input(anyhow::anyhow!(e)));
        }
        base.duration = d;
    }
    // As `simulate` warns of an event after the end: every run would be rated on a failure it
    // never saw (with or without --quiet: it changes what the study means).
    let fail = study::failure_time(&base);
    if fail >= base.duration {
        eprintln!(
            "warning: {}: every run's failure (at t = {} s: the first [[health]] event, else 1 s) is at or after the run's end ({} s, run.duration or --duration): it never happens, so no run can find it",
            base.source,
            reach::error::Num(fail),
            reach::error::Num(base.duration)
        );
    }
    // Each run fails one actuator, to 0 at once at `fail`: a base scenario's other events, or
    // its event's value and ramp, ran unused without a word.
    let events = &base.health.events;
    if events.len() > 1
        || events
            .first()
            .is_some_and(|e| e.value != 0.0 || e.ramp_s != 0.0)
    {
        // Say what is not used: one event's value or ramp, or the events after the first.
        let unused = match events.len() {
            1 => "its one event's value and ramp are not used".to_string(),
            n => format!(
                "its other {} event{} and the first one's value and ramp are not used",
                n - 1,
                if n == 2 { "" } else { "s" }
            ),
        };
        eprintln!(
            "warning: {}: a study fails one actuator per run, to health 0 at once at t = {} s \
             (the first [[health]] event's time); of the base scenario's [[health]], {unused}",
            base.source,
            reach::error::Num(fail),
        );
    }
    if args.jobs == Some(0) {
        return Err(bad_input(anyhow::anyhow!(
            "--jobs: must be at least 1 (leave it out for one run per core), got 0"
        )));
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    for kind in kinds {
        let dir = args.out.join(kind.name());
        // The number of runs is known once the study has made its plan.
        let bar = Progress::new(&kind.name(), "runs", 0, !args.quiet);
        let tick = |done: u64, total: u64| bar.set_of(done, total);
        let opts = StudyOptions {
            jobs,
            shard: args.shard,
            progress: Some(&tick),
            warn: Some(&|w: &str| eprintln!("{w}")),
            timing: args.timing,
        };
        let r = study::run_study(kind, &base, &dir, opts).map_err(|e| match e {
            study::StudyError::Usage(_)
            | study::StudyError::Invalid { .. }
            | study::StudyError::Config { .. } => bad_input(e),
            // The bound's settings come from the scenario and --duration (a run too short for
            // the bound's window): the input's fault, not the machine's.
            study::StudyError::Bound(reach::observability::ObservabilityError::Config {
                ..
            }) => bad_input(anyhow::Error::new(e).context(
                "the run length (--duration or run.duration) must reach past the bound's window",
            )),
            _ => runtime(e),
        })?;
        bar.finish();
        if !args.quiet {
            eprintln!(
                "{}: {} runs planned, {} run now, {} already done, {:.1} s{} -> {}",
                kind.name(),
                r.planned,
                r.executed,
                r.skipped,
                r.wall_s,
                if r.finalized {
                    ""
                } else {
                    " (shard: merge to finish)"
                },
                dir.display()
            );
        }
    }
    Ok(())
}

/// `reach study --out OUT` writes into `OUT/<study>/`, while `study merge --out` names the
/// study directory itself. Given a study directory (one holding `study.json`, as a merge or
/// an earlier run leaves it), a resume started a second study inside it, `OUT/<study>/<study>/`,
/// with exit 0, and the study the user meant never got its runs.
pub(crate) fn check_not_a_study_dir(
    out: &std::path::Path,
    kinds: &[StudyKind],
) -> Result<(), Failure> {
    if !out.join("study.json").exists() {
        return Ok(());
    }
    let names: Vec<String> = kinds.iter().map(|k| k.name()).collect();
    let own = out
        .file_name()
        .and_then(|n| n.to_str())
        .filter(|n| names.iter().any(|k| k == n));
    let hint = match own {
        Some(_) => {
            let parent = out
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(std::path::Path::new("."));
            format!("to resume it, give its parent: --out {}", parent.display())
        }
        None => format!(
            "to resume it, move it to DIR/{} and give --out DIR (`study merge --out` names the \
             study directory itself, a study's --out the directory above it)",
            names[0]
        ),
    };
    Err(bad_input(anyhow::anyhow!(
        "--out {}: is a study directory (it holds study.json), but the study writes into {}: \
         that would start a second study inside this one; {hint}",
        out.display(),
        names
            .iter()
            .map(|n| out.join(n).display().to_string())
            .collect::<Vec<_>>()
            .join(" and ")
    )))
}
