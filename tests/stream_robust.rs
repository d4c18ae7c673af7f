//! `reach stream` against hostile input timing and size (issue 17, item 3): a stalled stdin,
//! a 10 MB line, a burst of 10 000 rows with `--drop-late`. Each spawns the binary on a
//! synthetic 100 Hz bend log of the default fish (`t,bend_1..bend_5`).

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const DT: f64 = 0.01;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("stream-robust-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const HEADER: &str = "t,bend_1,bend_2,bend_3,bend_4,bend_5\n";

/// Rows `k0..k1` of a gentle swim (bend angles of a travelling wave), at 100 Hz from t = DT.
fn rows(k0: usize, k1: usize) -> String {
    let mut s = String::new();
    for k in k0..k1 {
        let t = (k + 1) as f64 * DT;
        s.push_str(&format!("{t:.2}"));
        for i in 0..5 {
            let v = 0.05 * (std::f64::consts::TAU * t - 0.6 * i as f64).sin();
            s.push_str(&format!(",{v:.6}"));
        }
        s.push('\n');
    }
    s
}

struct Stream {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: mpsc::Receiver<String>,
    out: PathBuf,
}

fn spawn(name: &str, args: &[&str]) -> Stream {
    let out = scratch(name);
    let mut child = Command::new(env!("CARGO_BIN_EXE_reach"))
        .arg("stream")
        .args(args)
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdin = child.stdin.take();
    let stdout = child.stdout.take().unwrap();
    let (tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines() {
            let Ok(l) = l else { return };
            if tx.send(l).is_err() {
                return;
            }
        }
    });
    Stream {
        child,
        stdin,
        lines,
        out,
    }
}

impl Stream {
    fn write(&mut self, text: &str) {
        self.stdin
            .as_mut()
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
        self.stdin.as_mut().unwrap().flush().unwrap();
    }
    /// Wait for `n` more output lines.
    fn take(&self, n: usize) -> Vec<String> {
        (0..n)
            .map(|_| self.lines.recv_timeout(Duration::from_secs(120)).unwrap())
            .collect()
    }
    /// Close stdin, wait for exit, return the remaining output lines and summary.json.
    fn finish(mut self) -> (Vec<String>, serde_json::Value) {
        drop(self.stdin.take());
        let status = self.child.wait().unwrap();
        assert!(status.success(), "{status}");
        let rest: Vec<String> = self.lines.iter().collect();
        let summary = std::fs::read_to_string(self.out.join("summary.json")).unwrap();
        (rest, serde_json::from_str(&summary).unwrap())
    }
    /// User plus system CPU time of the process, all threads (`/proc/<pid>/stat`). Units: s.
    fn cpu_s(&self) -> f64 {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.child.id())).unwrap();
        // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
        let after = &stat[stat.rfind(')').unwrap() + 2..];
        let f: Vec<&str> = after.split(' ').collect();
        let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
        ticks / 100.0 // USER_HZ is 100 on Linux
    }
}

fn latency_ms(row: &str) -> f64 {
    row.rsplit(',').next().unwrap().parse().unwrap()
}

/// A sender that stops for 1.5 s: the stream blocks on the read (no busy loop: it uses a
/// small fraction of the stall in CPU time), and the rows after it are not counted as
/// deadline misses (the budget is each row's own period, not the wall time since the last).
#[test]
fn a_stalled_stdin_waits_without_spinning_or_a_miss_storm() {
    let mut s = spawn("stall", &[]);
    s.write(HEADER);
    s.write(&rows(0, 200));
    let before: Vec<String> = s.take(201).into_iter().skip(1).collect();
    let cpu0 = s.cpu_s();
    let stall = Duration::from_millis(1500);
    std::thread::sleep(stall);
    let cpu = s.cpu_s() - cpu0;
    // A spinning reader or filter would burn the whole stall (1.5 s); a blocked one only
    // scheduler noise. 0.1 s is 10 clock ticks.
    assert!(cpu < 0.1, "{cpu} s of CPU during a {stall:?} stall");
    s.write(&rows(200, 400));
    let after = s.take(200);
    let (rest, summary) = s.finish();
    assert!(rest.is_empty(), "{rest:?}");
    let misses = |rows: &[String]| rows.iter().filter(|r| latency_ms(r) > DT * 1e3).count();
    let (m0, m1) = (misses(&before), misses(&after));
    eprintln!("stall: {cpu} s CPU over {stall:?}; deadline misses {m0} before, {m1} after");
    // The same compute before and after: a storm would make (nearly) every row after the
    // stall a miss. Allow load noise of a shared machine: at most a tenth of the rows.
    assert!(m1 <= 20, "{m1} misses after the stall ({m0} before)");
    assert_eq!(summary["estimates"], 400);
    assert_eq!(summary["bad_rows"], 0);
    assert_eq!(
        summary["deadline_misses"].as_u64().unwrap() as usize,
        m0 + m1
    );
}

/// Peak RSS (KiB) and summary of a stream fed `input` at once.
fn run_once(name: &str, args: &[&str], input: String) -> (u64, serde_json::Value, usize) {
    let mut s = spawn(name, args);
    let mut stdin = s.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(input.as_bytes());
    });
    let (rest, summary) = s.finish();
    writer.join().unwrap();
    (
        summary["peak_rss_kib"].as_u64().unwrap(),
        summary,
        rest.len(),
    )
}

/// A 10 MB line in the middle of a log is one bad row (named by its line and length), the rows
/// around it are estimated, and the process's peak memory does not grow by the line: the reader
/// caps a line's length instead of reading it whole.
#[test]
fn a_10_mb_line_is_a_bad_row_with_bounded_memory() {
    let line_len = 10 * 1024 * 1024;
    let base = format!("{HEADER}{}{}", rows(0, 50), rows(50, 100));
    let mut long = String::with_capacity(line_len + 1);
    while long.len() < line_len {
        long.push_str("0.125,");
    }
    long.push('\n');
    let bad = format!("{HEADER}{}{long}{}", rows(0, 50), rows(50, 100));
    let (rss0, s0, n0) = run_once("line-base", &["--quiet"], base);
    let (rss1, s1, n1) = run_once("line-10mb", &["--quiet"], bad);
    assert_eq!((n0, n1), (101, 101), "header and 100 estimates each");
    assert_eq!(s0["bad_rows"], 0);
    assert_eq!(s1["bad_rows"], 1);
    assert_eq!(s1["estimates"], 100);
    let row = &s1["bad_row_list"][0];
    assert_eq!(row["line"], 52);
    assert!(
        row["reason"].as_str().unwrap().contains("bytes long"),
        "{row}"
    );
    eprintln!("10 MB line: VmHWM {rss0} KiB without, {rss1} KiB with");
    // Holding the line once would add 10 MiB (a String grown by doubling, up to 16 MiB).
    let grown = rss1.saturating_sub(rss0);
    assert!(
        grown < 2048,
        "peak RSS {rss1} KiB with the line, {rss0} KiB without: +{grown} KiB"
    );
}

/// 100 rows at their pace, then 10 000 rows (100 s of log) written at once with `--drop-late`:
/// every row is either estimated or dropped (none refused: the skipping stops where the
/// estimator's max_gap_s, 10 s, would refuse the next sample, so at least one estimate per 10 s
/// of log), the stream ends on the newest sample, and no estimated sample waited more than one
/// period from its arrival beyond the compute of the estimate before it.
#[test]
fn a_burst_of_10000_rows_with_drop_late_stays_within_a_period() {
    let n = 10_000;
    let mut s = spawn("burst", &["--quiet", "--drop-late"]);
    s.write(HEADER);
    for k in 0..100 {
        s.write(&rows(k, k + 1));
        s.take(usize::from(k == 0) + 1);
    }
    let mut stdin = s.stdin.take().unwrap();
    let burst = rows(100, 100 + n);
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(burst.as_bytes());
    });
    let (rest, summary) = s.finish();
    writer.join().unwrap();
    let estimates = summary["estimates"].as_u64().unwrap();
    let dropped = summary["dropped"].as_u64().unwrap();
    assert_eq!(summary["bad_rows"], 0, "{summary}");
    assert_eq!(estimates + dropped, 100 + n as u64);
    assert_eq!(rest.len() as u64, estimates - 100);
    assert!(dropped > n as u64 / 2, "{dropped} dropped of {n}");
    assert!(
        estimates >= 110,
        "{estimates}: one per max_gap_s of log at least"
    );
    assert_eq!(summary["last_t"].as_f64().unwrap(), 101.0);
    let ts: Vec<f64> = rest
        .iter()
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        ts.windows(2)
            .all(|w| w[1] > w[0] && w[1] - w[0] <= 10.0 + 1e-9)
    );
    let wait = summary["wait_max_s"].as_f64().unwrap();
    eprintln!(
        "burst: {estimates} estimates, {dropped} dropped, wait max {wait} s, lag max {} s, latency max {} s",
        summary["lag_max_s"], summary["latency_max_s"]
    );
    // The rule: a sample starts within one period of its arrival unless the skipping ended on
    // it; then it waited for at most the skip (parsing the skipped rows) and the estimate
    // before it, which coasted over up to max_gap_s. So: one period, plus the largest compute
    // latency, plus slack for a shared 2-core machine's scheduling: five periods. One period
    // of slack failed once in the whole suite at a load average of 2.7, where the other
    // tests' processes preempt this one for tens of milliseconds (alone it waits at most
    // 0.0135 s). Five keep the test a test: without the skip the last sample waits for every
    // estimate before it, seconds for this burst.
    let latency_max = summary["latency_max_s"].as_f64().unwrap();
    assert!(
        wait <= 6.0 * DT + latency_max,
        "waited {wait} s (latency max {latency_max} s)"
    );
}
