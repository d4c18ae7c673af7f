//! Long-run harness for `reach stream` (issue 17, item 5), `#[ignore]`d: a simulated 100 Hz
//! bend log of the healthy default fish, streamed for hours, must keep its peak memory flat and
//! its latency p99 unchanged: the last segment's p99 within 1.5x of that of a fresh process run
//! over one segment right after the long one (the control separates the stream's age from the
//! machine's drift over the hours; the first segment's p99 is printed too).
//!
//! The log: 12 s of the default fish at full health simulated once; its rows from t = 2 s (after
//! the gait's ramp) to 12 s are ten gait periods, repeated with shifted time stamps, so the
//! signal stays continuous and physically right for as long as the run lasts. It is written to
//! the binary's stdin as fast as the pipe takes it (the stream's compute latency is what is
//! measured; the pipe's back-pressure keeps the queue full), or paced at `REACH_LONG_SPEEDUP`
//! times real time when that is set.
//!
//! ```sh
//! REACH_LONG_SIM_S=86400 REACH_LONG_SEGMENT_S=3600 \
//!   cargo test --release -p reach-cli --test e2e stream_long -- --ignored --nocapture
//! ```
//! Pin it to one core for a steady figure (`RAYON_NUM_THREADS=1 taskset -c 1 ...`).
//! Per segment it prints and writes (`target/tmp/stream-long.csv`): samples, latency p50, p99
//! and max from the `latency_ms` column, VmRSS and VmHWM of the process at the segment's end.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use reach_cli::run::{self, RunOptions};
use reach_cli::scenario::{DEFAULT_SCENARIO, Scenario};

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}: not a number: {v}"))
        })
        .unwrap_or(default)
}

fn proc_kib(pid: u32, key: &str) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

struct Segment {
    samples: usize,
    p50_ms: f64,
    p99_ms: f64,
    max_ms: f64,
    rss_kib: u64,
    hwm_kib: u64,
}

/// One `reach stream` process fed `sim_s` of the repeated signal; its per-segment figures and
/// its `summary.json`.
fn stream_run(
    name: &str,
    period: &[Vec<f64>],
    dt: f64,
    sim_s: f64,
    segment_s: f64,
    speedup: f64,
) -> (Vec<Segment>, serde_json::Value) {
    let period = period.to_vec();
    let n_total = (sim_s / dt).round() as usize;
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&out);
    let mut child = Command::new(env!("CARGO_BIN_EXE_reach"))
        .args(["stream", "--quiet", "--out"])
        .arg(&out)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let pid = child.id();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        let start = Instant::now();
        let mut w = std::io::BufWriter::with_capacity(1 << 16, &mut stdin);
        writeln!(w, "t,bend_1,bend_2,bend_3,bend_4,bend_5").unwrap();
        let mut line = String::new();
        for k in 0..n_total {
            use std::fmt::Write as _;
            let t = (k + 1) as f64 * dt;
            line.clear();
            write!(line, "{t:.2}").unwrap();
            for v in &period[k % period.len()] {
                write!(line, ",{v}").unwrap();
            }
            line.push('\n');
            w.write_all(line.as_bytes()).unwrap();
            if speedup.is_finite() && k % 10 == 0 {
                w.flush().unwrap();
                let due = Duration::from_secs_f64(t / speedup);
                if let Some(wait) = due.checked_sub(start.elapsed()) {
                    std::thread::sleep(wait);
                }
            }
        }
        w.flush().unwrap();
    });

    let wall = Instant::now();
    let mut segments: Vec<Segment> = Vec::new();
    let mut lat: Vec<f64> = Vec::new();
    let mut seg_end = segment_s;
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    lines.next().unwrap().unwrap(); // header
    let close = |lat: &mut Vec<f64>, segments: &mut Vec<Segment>| {
        lat.sort_by(f64::total_cmp);
        let s = Segment {
            samples: lat.len(),
            p50_ms: quantile(lat, 0.5),
            p99_ms: quantile(lat, 0.99),
            max_ms: lat.last().copied().unwrap_or(f64::NAN),
            rss_kib: proc_kib(pid, "VmRSS:"),
            hwm_kib: proc_kib(pid, "VmHWM:"),
        };
        eprintln!(
            "segment {:>3} (to {:>8.0} s sim, {:>7.1} s wall): {} samples, latency p50 {:.4} ms p99 {:.4} ms max {:.3} ms, VmRSS {} KiB, VmHWM {} KiB",
            segments.len() + 1,
            (segments.len() + 1) as f64 * segment_s,
            wall.elapsed().as_secs_f64(),
            s.samples,
            s.p50_ms,
            s.p99_ms,
            s.max_ms,
            s.rss_kib,
            s.hwm_kib
        );
        segments.push(s);
        lat.clear();
    };
    for l in lines {
        let l = l.unwrap();
        let t: f64 = l.split(',').next().unwrap().parse().unwrap();
        if t > seg_end + 1e-9 {
            close(&mut lat, &mut segments);
            seg_end += segment_s;
        }
        lat.push(l.rsplit(',').next().unwrap().parse().unwrap());
    }
    if !lat.is_empty() {
        close(&mut lat, &mut segments);
    }
    writer.join().unwrap();
    assert!(child.wait().unwrap().success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // The last segment closes at end of input, when the process may already have exited and
    // /proc reads nothing; its memory is then the stream's own end-of-run VmHWM report, so the
    // flat-memory check below always compares two real readings.
    let peak_at_end = summary["peak_rss_kib"]
        .as_u64()
        .expect("summary.json: peak_rss_kib (VmHWM at the end of the run)");
    if let Some(last) = segments.last_mut() {
        if last.hwm_kib == 0 {
            last.hwm_kib = peak_at_end;
        }
    }
    eprintln!(
        "{} s simulated in {:.1} s wall: {} estimates, {} bad rows, {} recoveries, {} deadline misses, peak RSS {} KiB",
        sim_s,
        wall.elapsed().as_secs_f64(),
        summary["estimates"],
        summary["bad_rows"],
        summary["recoveries"],
        summary["deadline_misses"],
        summary["peak_rss_kib"]
    );
    assert_eq!(summary["estimates"].as_u64().unwrap() as usize, n_total);
    assert_eq!(summary["bad_rows"], 0);
    (segments, summary)
}

#[test]
#[ignore = "long run: hours of simulated stream; see the module docs"]
fn a_long_100_hz_stream_keeps_memory_and_latency_flat() {
    let sim_s = env_f64("REACH_LONG_SIM_S", 86_400.0);
    let segment_s = env_f64("REACH_LONG_SEGMENT_S", 3_600.0);
    let speedup = env_f64("REACH_LONG_SPEEDUP", f64::INFINITY);
    let text = "health = []\n".to_string()
        + &DEFAULT_SCENARIO
            .replace("duration = 10.0", "duration = 12.0")
            .replace("[[health]]\nactuator = 1\ntime = 1.0\nvalue = 0.0\n", "");
    let sc = Scenario::from_toml(&text, "long").unwrap();
    let dt = sc.dt;
    let rec = run::run(&sc, &RunOptions::default()).unwrap();
    let first = rec.t.iter().position(|&t| t >= 2.0 - 1e-9).unwrap();
    let period: Vec<Vec<f64>> = rec.measurements[first..first + 1000]
        .iter()
        .map(|m| m.iter().map(|v| v.unwrap()).collect())
        .collect();

    let (segments, _) = stream_run("stream-long", &period, dt, sim_s, segment_s, speedup);
    // The control: a fresh process over one segment, started the moment the long one ends, on
    // the same machine in the same state. A machine whose speed drifts over the hours (other
    // load, clock, cache neighbours) moves both; a per-sample cost that grows with the stream's
    // age moves only the long run's last segment.
    eprintln!("control: a fresh stream over one segment");
    let (control, _) = stream_run(
        "stream-long-control",
        &period,
        dt,
        segment_s,
        segment_s,
        speedup,
    );
    let mut csv =
        String::from("segment,end_sim_s,samples,p50_ms,p99_ms,max_ms,vmrss_kib,vmhwm_kib\n");
    for (i, s) in segments.iter().enumerate() {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            i + 1,
            (i + 1) as f64 * segment_s,
            s.samples,
            s.p50_ms,
            s.p99_ms,
            s.max_ms,
            s.rss_kib,
            s.hwm_kib
        ));
    }
    let fresh = &control[0];
    csv.push_str(&format!(
        "control,{},{},{},{},{},{},{}\n",
        segment_s,
        fresh.samples,
        fresh.p50_ms,
        fresh.p99_ms,
        fresh.max_ms,
        fresh.rss_kib,
        fresh.hwm_kib
    ));
    std::fs::write(
        Path::new(env!("CARGO_TARGET_TMPDIR")).join("stream-long.csv"),
        csv,
    )
    .unwrap();
    // Flat memory: the peak at the end within 1 MiB + 5 % of the peak after the first segment.
    let (first, last) = (&segments[0], segments.last().unwrap());
    assert!(
        first.hwm_kib > 0,
        "no memory reading after the first segment"
    );
    assert!(
        last.hwm_kib <= first.hwm_kib + 1024 + first.hwm_kib / 20,
        "VmHWM {} KiB after the first segment, {} KiB at the end",
        first.hwm_kib,
        last.hwm_kib
    );
    // Unchanged p99: the 24-hour-old process's last segment within 1.5x of the fresh process's
    // (p99 of a shared core is noisy: between segments of one run it ranged 0.32-0.63 ms
    // here, docs/results/reliability.md). The first segment's p99 is printed beside them; it is
    // not the reference because the machine's speed can drift over the hours the run takes.
    eprintln!(
        "p99: first segment {:.4} ms, last segment {:.4} ms, fresh process {:.4} ms (p50 {:.4} / {:.4} / {:.4} ms)",
        first.p99_ms, last.p99_ms, fresh.p99_ms, first.p50_ms, last.p50_ms, fresh.p50_ms
    );
    assert!(
        last.p99_ms <= 1.5 * fresh.p99_ms,
        "p99 {} ms in the long run's last segment, {} ms in a fresh process right after it",
        last.p99_ms,
        fresh.p99_ms
    );
}
