//! Inputs in a form REACH misread before (the robustness sweep of 2026-12-25,
//! `docs/results/replay.md`, "Sweep 12"): a stream whose byte-order mark stands on a blank line
//! before the header, an MCAP recording given where a CSV or TOML file belongs, a
//! `[log.topics]` that cannot feed the scenario (checked only against a bag), and a markers
//! header that is not the format's.

use std::io::Write;
use std::process::{Output, Stdio};

use crate::cli::{head_of_t1, reach, scratch, status, trials};

/// `reach stream --calibration <committed> --quiet` on `text`.
fn stream_of(text: &[u8]) -> Output {
    let mut child = reach()
        .arg("stream")
        .arg("--calibration")
        .arg(trials().join("calibration.toml"))
        .arg("--quiet")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stdin.take().unwrap();
    let data = text.to_vec();
    // A refusal may exit before it reads its input: a broken pipe is no failure here.
    let writer = std::thread::spawn(move || {
        let _ = pipe.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    out
}

/// The stream's estimate rows without their last column (`latency_ms`, wall-clock).
fn estimates(o: &Output) -> Vec<String> {
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string())
        .collect()
}

/// A spreadsheet's CSV export starts with a byte-order mark, and some leave a blank line
/// before the header: `replay` read such a log, `stream` refused it as a header whose first
/// column is `` (line 1), and refused a byte-order mark alone as that header too.
#[test]
fn a_stream_whose_byte_order_mark_stands_on_a_blank_line_reads_the_header_after_it() {
    let log = head_of_t1(30);
    let plain = stream_of(log.as_bytes());
    status(&plain, 0, "the plain log");
    let want = estimates(&plain);
    assert_eq!(want.len(), 31, "{want:?}");
    for (what, text) in [
        ("BOM, blank line", format!("\u{feff}\n{log}")),
        (
            "BOM, CRLF blank lines, CRLF log",
            format!("\u{feff}\r\n\r\n{}", log.replace('\n', "\r\n")),
        ),
        ("BOM before the header", format!("\u{feff}{log}")),
    ] {
        let o = stream_of(text.as_bytes());
        status(&o, 0, what);
        assert_eq!(estimates(&o), want, "{what}");
    }
    // A byte-order mark and nothing else is an input without a header, as blank lines are.
    for text in ["\u{feff}", "\u{feff}\r\n\r\n"] {
        let o = stream_of(text.as_bytes());
        let e = status(&o, 2, "a BOM alone");
        assert!(
            e.contains("(header): the input ended before a header"),
            "{text:?}: {e}"
        );
    }
}

/// A `run.mcap` given to a command that reads CSV or TOML (`fit-stiffness`, `calibrate`,
/// `--config`, `--calibration`, `--stiffness`) was refused as text whose byte 1 (0x89) is not
/// UTF-8, with the advice to save the file as UTF-8; it is a recording, which only `replay`
/// and `stream` read.
#[test]
fn an_mcap_recording_where_csv_or_toml_belongs_is_named_as_mcap() {
    let dir = scratch("sweep12-mcap-as-text");
    let run = dir.join("run");
    let o = reach()
        .args(["simulate", "--quiet", "--duration", "0.2", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    status(&o, 0, "simulate");
    let mcap = run.join("run.mcap");
    let mcap_s = mcap.to_str().unwrap();
    let cal = trials().join("calibration.toml");
    let cal_s = cal.to_str().unwrap();
    let t1 = trials().join("T1.csv");
    let t1_s = t1.to_str().unwrap();
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    let cases: [(&str, Vec<&str>); 6] = [
        ("fit-stiffness", vec!["fit-stiffness", mcap_s]),
        ("calibrate", vec!["calibrate", mcap_s]),
        (
            "simulate --config",
            vec!["simulate", "--config", mcap_s, "--out", out_s],
        ),
        (
            "replay --calibration",
            vec!["replay", t1_s, "--calibration", mcap_s, "--out", out_s],
        ),
        (
            "replay --stiffness",
            vec![
                "replay",
                t1_s,
                "--calibration",
                cal_s,
                "--stiffness",
                mcap_s,
                "--out",
                out_s,
            ],
        ),
        (
            "observability --config",
            vec!["observability", "--config", mcap_s],
        ),
    ];
    for (what, args) in cases {
        let o = reach().args(&args).output().unwrap();
        let e = status(&o, 2, what);
        assert!(
            e.contains(mcap_s)
                && e.contains("the file is MCAP (a REACH run.mcap or a ROS 2 bag)")
                && e.contains("only `reach replay` and `reach stream` read MCAP")
                && !e.contains("save the file as UTF-8"),
            "{what}: {e}"
        );
        assert!(!out.exists(), "{what}");
    }
}

/// The rest of `[log]` (sync_window_s, gps_origin, ignore) is checked as the scenario is read;
/// `[log.topics]` was checked only where a ROS 2 bag is read, so a scenario mapping a topic to
/// a sensor it does not have (`bend_9`), or two topics to one sensor, ran `simulate` and the
/// CSV replays with exit 0 and no word.
#[test]
fn a_log_topics_table_that_cannot_feed_the_scenario_is_refused_with_the_scenario() {
    let dir = scratch("sweep12-log-topics");
    let run = "[run]\nduration = 0.3\n";
    for (i, (topics, want)) in [
        (
            "\"/b\" = \"bend_9\"\n",
            "[log.topics] \"/b\" = \"bend_9\": not an imu_k, bend_k or gps sensor of the scenario",
        ),
        (
            "\"/bends\" = [\"bend_1\", \"bend_2\", \"bend_3\", \"bend_4\", \"bend_5\"]\n\
             \"/a1\" = \"bend_1\"\n",
            "[log.topics]: 2 topics feed `bend_1`",
        ),
        (
            "\"/bends\" = [\"bend_1\", \"bend_2\", \"bend_3\", \"bend_4\"]\n",
            "[log.topics]: no topic feeds `bend_5`",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let sc = dir.join(format!("s{i}.toml"));
        std::fs::write(&sc, format!("{run}[log.topics]\n{topics}")).unwrap();
        let out = dir.join(format!("o{i}"));
        let o = reach()
            .args(["simulate", "--quiet", "--truth-only", "--config"])
            .arg(&sc)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let e = status(&o, 2, want);
        assert!(
            e.contains(&format!("s{i}.toml: field `log.topics`: {want}")),
            "{want}: {e}"
        );
        assert!(!out.exists(), "{want}");
    }
    // A table that feeds every sensor once is a scenario like any other.
    let sc = dir.join("good.toml");
    std::fs::write(
        &sc,
        format!(
            "{run}[log.topics]\n\"/bends\" = [\"bend_1\", \"bend_2\", \"bend_3\", \"bend_4\"]\n\
             \"/tail\" = \"bend_5\"\n"
        ),
    )
    .unwrap();
    let o = reach()
        .args(["simulate", "--quiet", "--truth-only", "--config"])
        .arg(&sc)
        .arg("--out")
        .arg(dir.join("good"))
        .output()
        .unwrap();
    status(&o, 0, "a table that feeds every sensor");
}

/// `[log] ignore` listing a topic that feeds a sensor by default (`/bend_1`, with no
/// `[log.topics]`) was accepted with the scenario, and a bag that has that topic was then
/// refused as "topic /bend_1 ... has no message in the log" (sweep 13). As a topic that
/// `[log.topics]` maps, it is refused when the scenario is read; a topic no sensor reads is
/// ignored as before.
#[test]
fn a_log_ignore_of_a_default_topic_is_refused_with_the_scenario() {
    let dir = scratch("sweep13-log-ignore");
    let sc = dir.join("s.toml");
    std::fs::write(
        &sc,
        "[run]\nduration = 0.3\n[log]\nignore = [\"/rosout\", \"/bend_1\"]\n",
    )
    .unwrap();
    let run = || {
        reach()
            .args(["simulate", "--quiet", "--truth-only", "--config"])
            .arg(&sc)
            .arg("--out")
            .arg(dir.join("o"))
            .output()
            .unwrap()
    };
    let o = run();
    let e = status(&o, 2, "ignore /bend_1");
    assert!(
        e.contains(
            "s.toml: field `log.ignore`: [log] ignore lists the topic \"/bend_1\", which feeds \
             `bend_1` (the default topic of that sensor, without [log.topics])"
        ),
        "{e}"
    );
    assert!(!dir.join("o").exists());
    std::fs::write(
        &sc,
        "[run]\nduration = 0.3\n[log]\nignore = [\"/rosout\"]\n",
    )
    .unwrap();
    let o = run();
    status(&o, 0, "ignore /rosout");
}

/// A markers header that is not the format's was refused as "expected the header t,m1L_x,...,
/// raw_3", 20 names to compare by eye: now the message names the column that differs.
#[test]
fn a_markers_header_that_is_not_the_formats_names_the_column_that_differs() {
    let dir = scratch("sweep12-markers-header");
    let plain = std::fs::read_to_string(trials().join("markers.csv")).unwrap();
    let header = plain.lines().next().unwrap().to_string();
    let body: Vec<&str> = plain.lines().skip(1).collect();
    for (name, new_header, want) in [
        (
            "extra",
            format!("{header},frame"),
            "after `raw_3` comes `frame`, which is not a column of the format",
        ),
        (
            "swapped",
            header.replacen("m1L_x,m1L_y", "m1L_y,m1L_x", 1),
            "column 2 is `m1L_y` where `m1L_x` belongs",
        ),
    ] {
        let extra = if name == "extra" { ",7" } else { "" };
        let rows: String = body.iter().map(|l| format!("{l}{extra}\n")).collect();
        let p = dir.join(format!("{name}.csv"));
        std::fs::write(&p, format!("{new_header}\n{rows}")).unwrap();
        let o = reach().arg("calibrate").arg(&p).output().unwrap();
        let e = status(&o, 2, name);
        assert!(
            e.contains(&format!("{name}.csv: line 1: expected the header t,m1L_x,"))
                && e.contains("(of 3 raw_i columns): ")
                && e.contains(want),
            "{name}: {e}"
        );
    }
}

/// A log that arrives compressed or as a spreadsheet (`T1.csv.gz`, `T1.xlsx`, a zip archive)
/// was refused as "the text is UTF-16 ... or binary", which names neither what the file is nor
/// what to do (sweep 13). Now the message names the format by its magic number and how to get
/// the text out, in every reader of text: `replay`, `stream`, `calibrate`, `--config`.
#[test]
fn a_compressed_log_or_a_spreadsheet_is_named_as_such() {
    let dir = scratch("sweep13-packed");
    // The magic numbers, then bytes that are no UTF-8 (as the compressed data are).
    let gz = dir.join("T1.csv.gz");
    std::fs::write(
        &gz,
        b"\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03\xcb\xff\x0a\xfe",
    )
    .unwrap();
    let xlsx = dir.join("T1.xlsx");
    std::fs::write(&xlsx, b"PK\x03\x04\x14\x00\x06\x00\x08\x00\xff\xfe\x0a\x00").unwrap();
    let gunzip = "the file is gzip-compressed (a .gz file): decompress it first (gunzip)";
    let unzip = "the file is a zip archive (an .xlsx spreadsheet is one): unzip it, or save the sheet as \
         UTF-8 CSV";
    let out = dir.join("out");
    for (what, args, says) in [
        (
            "replay",
            vec!["replay".into(), gz.clone(), "--out".into(), out.clone()],
            gunzip,
        ),
        ("calibrate", vec!["calibrate".into(), xlsx.clone()], unzip),
        (
            "simulate --config",
            vec![
                "simulate".into(),
                "--config".into(),
                gz.clone(),
                "--out".into(),
                out.clone(),
            ],
            gunzip,
        ),
    ] {
        let o = reach().args(&args).output().unwrap();
        let e = status(&o, 2, what);
        let file = if what == "calibrate" { &xlsx } else { &gz };
        assert!(
            e.contains(&format!("{}: line 1", file.display())) && e.contains(says),
            "{what}: {e}"
        );
        assert!(!out.exists(), "{what}");
    }
    let e = status(&stream_of(&std::fs::read(&xlsx).unwrap()), 2, "stream");
    assert!(
        e.contains("<stdin>: line 1 (header): ") && e.contains(unzip),
        "{e}"
    );
}

/// A log written by pandas' `to_csv` or R's `write.csv` with their defaults starts with an
/// unnamed row-index column: it was refused as "the first column must be `t`, got ``", which
/// says neither what the column is nor how to write the log without it (sweep 13).
#[test]
fn a_log_with_a_row_index_before_t_is_told_how_to_write_it_without() {
    let dir = scratch("sweep13-row-index");
    let t1 = head_of_t1(30);
    let mut pandas = String::new();
    let mut r = String::new();
    for (i, line) in t1.lines().enumerate() {
        if i == 0 {
            pandas.push_str(&format!(",{line}\n"));
            let quoted: Vec<String> = line.split(',').map(|c| format!("\"{c}\"")).collect();
            r.push_str(&format!("\"\",{}\n", quoted.join(",")));
        } else {
            pandas.push_str(&format!("{},{line}\n", i - 1));
            r.push_str(&format!("\"{i}\",{line}\n"));
        }
    }
    let says = "line 1 (header): the first column must be `t`, got an unnamed column before it: \
                a row index, as pandas' `to_csv` and R's `write.csv` write by default";
    for (name, text) in [("pandas.csv", &pandas), ("r.csv", &r)] {
        let log = dir.join(name);
        std::fs::write(&log, text).unwrap();
        let out = dir.join("out");
        let o = reach()
            .arg("replay")
            .arg(&log)
            .arg("--calibration")
            .arg(trials().join("calibration.toml"))
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let e = status(&o, 2, name);
        assert!(
            e.contains(&format!("{}: {says}", log.display())),
            "{name}: {e}"
        );
        assert!(!out.exists(), "{name}");
        let e = status(&stream_of(text.as_bytes()), 2, name);
        assert!(e.contains(&format!("<stdin>: {says}")), "{name}: {e}");
    }
}
