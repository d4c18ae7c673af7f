//! MCAP input to `reach replay` and `reach stream` (issue 15): REACH's own `run.mcap` and ROS 2
//! bags (CDR) give the estimates of the CSV replay of the same samples, and bad logs exit 2
//! naming the topic and the log time. The ROS 2 cross-check writes its bag with the independent
//! writer of PyPI `mcap-ros2-support` (tests/python/write_ros2_bag.py; CI installs it).

use std::collections::BTreeMap;
use std::path::Path;

use crate::cli;
use cli::{
    Table, max_diff, ok, replay, samples_after_t0, scratch, simulate, stream, write_ros2_bag,
};

/// Five bend sensors, 1.5 s (A1 fails at 1 s as in the default).
const BEND_SCENARIO: &str = "[run]\nduration = 1.5\n";

/// An IMU on A3 and a bend sensor on every actuator, 1.5 s; the bag's topics as the Python
/// writer names them.
const IMU_SCENARIO: &str = r#"[run]
duration = 1.5

[[sensors]]
kind = "imu"
actuators = [3]

[[sensors]]
kind = "bend"
actuators = [1, 2, 3, 4, 5]

[log.topics]
"/imu_3" = "imu_3"
"/bends" = ["bend_1", "bend_2", "bend_3", "bend_4", "bend_5"]
"#;

/// A fresh scratch directory `name` with `scenario` simulated in it, and the run's samples
/// after t = 0 as `samples.csv`: (dir, scenario file, run directory, samples).
fn simulated_samples(
    name: &str,
    scenario: &str,
) -> (
    std::path::PathBuf,
    std::path::PathBuf,
    std::path::PathBuf,
    std::path::PathBuf,
) {
    let dir = scratch(name);
    let (sc, sim) = simulate(&dir, scenario, &[]);
    let csv = dir.join("samples.csv");
    samples_after_t0(&sim, &csv);
    (dir, sc, sim, csv)
}

/// `reach simulate`'s run.mcap replays to the same estimates as its measurements.csv, with the
/// recording's scenario found in its metadata; `reach stream` gives the same from either input.
#[test]
fn run_mcap_replays_like_measurements_csv() {
    let dir = scratch("mcap-input-own");
    let (sc, sim) = simulate(&dir, BEND_SCENARIO, &[]);
    let a = dir.join("from-mcap");
    let b = dir.join("from-csv");
    ok(replay(&sim.join("run.mcap"), None, &a, &[]));
    ok(replay(&sim.join("measurements.csv"), Some(&sc), &b, &[]));
    let d = max_diff(&a, &b);
    // Both inputs hold every f64 exactly (shortest round-trip text, and JSON read with
    // serde_json's float_roundtrip); run_mcap_reads_back_to_the_bit_on_a_sensitive_fish checks 0.
    assert!(
        d <= 1e-9,
        "run.mcap and measurements.csv replays differ by {d}"
    );
    assert_eq!(Table::estimate(&a).rows.len(), 151);

    let s_mcap = Table::of_stream(stream(&sim.join("run.mcap"), Some(&sc), &[]));
    let s_csv = Table::of_stream(stream(&sim.join("measurements.csv"), Some(&sc), &[]));
    assert_eq!(s_mcap.rows.len(), 151);
    // Same rows to the last printed digit, but for the rounding noted above: compare numbers.
    let d = s_mcap.max_diff(&s_csv);
    assert!(
        d <= 1e-9,
        "streams of run.mcap and measurements.csv differ by {d}"
    );
}

/// In a REACH recording a quantity left out of `values` (this recorder) or given as `null`
/// (recordings made before the Foxglove-compatible schemas) is a missing sample, as an empty cell
/// is in the CSV: the three replays give the same estimates.
#[test]
fn left_out_and_null_quantities_are_missing_samples() {
    use reach_cli::output::mcap_out::McapRecorder;

    let dir = scratch("mcap-input-missing");
    let (sc, sim) = simulate(&dir, BEND_SCENARIO, &[]);
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let names: Vec<String> = header[1..].to_vec();
    // bend_2 has no sample on every third row, bend_4 on every fifth (and t = 0 has none).
    let gap = |k: usize, n: &str| (n == "bend_2" && k % 3 == 1) || (n == "bend_4" && k % 5 == 2);
    let rows: Vec<(f64, Vec<Option<f64>>)> = lines
        .enumerate()
        .map(|(k, l)| {
            let f: Vec<&str> = l.split(',').collect();
            let v = names
                .iter()
                .zip(&f[1..])
                .map(|(n, x)| if gap(k, n) { None } else { x.parse().ok() })
                .collect();
            (f[0].parse().unwrap(), v)
        })
        .collect();
    let mut csv = header.join(",");
    csv.push('\n');
    for (t, v) in &rows {
        csv.push_str(&t.to_string());
        for x in v {
            csv.push(',');
            if let Some(x) = x {
                csv.push_str(&x.to_string());
            }
        }
        csv.push('\n');
    }
    let gapped_csv = dir.join("gapped.csv");
    std::fs::write(&gapped_csv, csv).unwrap();

    let left_out = dir.join("left-out.mcap");
    let mut rec = McapRecorder::create(&left_out, &names).unwrap();
    for (t, v) in &rows {
        rec.measurements(*t, &names, v).unwrap();
    }
    rec.finish().unwrap();

    let nulls = dir.join("nulls.mcap");
    write_measurement_messages(
        &nulls,
        rows.iter().map(|(t, v)| {
            let values = names
                .iter()
                .zip(v)
                .map(|(n, x)| (n.clone(), x.map_or(serde_json::Value::Null, Into::into)))
                .collect();
            (*t, values)
        }),
    );

    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    ok(replay(&gapped_csv, Some(&sc), &a, &[]));
    ok(replay(&left_out, Some(&sc), &b, &[]));
    ok(replay(&nulls, Some(&sc), &c, &[]));
    // The two recordings agree exactly. Against the CSV the health estimates agree within the
    // 1e-9 of `run_mcap_replays_like_measurements_csv` (9e-13 seen); a window mean sitting on
    // its bound can then flip the verdict, so only health and its sd are compared.
    assert_eq!(max_diff(&b, &c), 0.0);
    let (ta, tb) = (Table::estimate(&a), Table::estimate(&b));
    for name in ta.header.iter().filter(|h| h.starts_with("health_")) {
        for (u, v) in ta.numbers(name).iter().zip(tb.numbers(name)) {
            assert!((u - v).abs() <= 1e-9, "{name}: {u} vs {v}");
        }
    }
    // The gaps reached the filter: the estimate differs from the full log's.
    let full = dir.join("full");
    ok(replay(&sim.join("measurements.csv"), Some(&sc), &full, &[]));
    let tf = Table::estimate(&full);
    assert!(
        ta.numbers("health_sd_2")
            .iter()
            .zip(tf.numbers("health_sd_2"))
            .any(|(u, v)| u != &v)
    );
}

/// A ROS 2 bag written by mcap-ros2-support (Imu on /imu_3, Float64MultiArray on /bends) from a
/// simulated IMU run replays to the estimates of the CSV replay of the same samples (≤ 1e-9:
/// both carry the same f64 values; only the time stamps pass through integer ns).
#[test]
fn ros2_bag_from_an_independent_writer_replays_like_the_csv() {
    let (dir, sc, _, csv) = simulated_samples("mcap-input-ros2-python", IMU_SCENARIO);
    let bag = dir.join("robot.mcap");
    assert_eq!(write_ros2_bag(&csv, &bag), "wrote 300 messages");
    let a = dir.join("from-bag");
    let b = dir.join("from-csv");
    ok(replay(&bag, Some(&sc), &a, &[]));
    ok(replay(&csv, Some(&sc), &b, &[]));
    let d = max_diff(&a, &b);
    assert!(d <= 1e-9, "bag and CSV replays differ by {d}");
    // Not vacuous: the run saw A1 fail.
    let h1 = Table::estimate(&a).numbers("health_hat_1");
    assert_eq!(h1.len(), 150);
    assert!(h1[149] < 0.7, "{h1:?}");
}

// ---- bags written here (CDR by cdr-encoding), for the error cases ---------------------------

#[path = "support/ros2_msgs.rs"]
mod ros2_msgs;
use ros2_msgs::{Float32, Float64, Imu, JointState, MultiArray32, PointStamped};

fn cdr<T: serde::Serialize>(m: &T) -> Vec<u8> {
    ros2_msgs::cdr(m, true)
}

/// One message: topic, schema name, log time (ns), CDR bytes.
type Msg = (String, &'static str, u64, Vec<u8>);

/// The samples of measurements.csv (bend_1..bend_5, t > 0) as Float64 messages on /bend_k.
fn bend_messages(csv: &Path) -> Vec<Msg> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut out = Vec::new();
    for line in text.lines().skip(2) {
        let f: Vec<&str> = line.split(',').collect();
        let ns = (f[0].parse::<f64>().unwrap() * 1e9).round() as u64;
        for (k, v) in f[1..].iter().enumerate() {
            let data = v.parse::<f64>().unwrap();
            out.push((
                format!("/bend_{}", k + 1),
                "std_msgs/msg/Float64",
                ns,
                cdr(&Float64 { data }),
            ));
        }
    }
    out
}

fn write_bag(path: &Path, msgs: &[Msg]) {
    // Small chunks, so that a file cut short still holds complete messages.
    let mut w = mcap::WriteOptions::new()
        .chunk_size(Some(2048))
        .create(std::io::BufWriter::new(
            std::fs::File::create(path).unwrap(),
        ))
        .unwrap();
    let mut channels: BTreeMap<(String, &str), u16> = BTreeMap::new();
    for (topic, schema, ns, data) in msgs {
        let key = (topic.clone(), *schema);
        let id = match channels.get(&key) {
            Some(&id) => id,
            None => {
                let s = w.add_schema(schema, "ros2msg", b"").unwrap();
                let id = w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap();
                channels.insert(key, id);
                id
            }
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: 0,
                log_time: *ns,
                publish_time: *ns,
            },
            data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

const GPS_SCENARIO: &str = r#"[run]
duration = 1.5

[[sensors]]
kind = "gps"
rate = 10.0

[[sensors]]
kind = "imu"
actuators = [3]
"#;

/// A GPS (or motion-capture) position as `geometry_msgs/msg/PoseStamped` from mcap-ros2-support,
/// or as `PointStamped` written here, on the default topic `/gps` at its own 10 Hz beside an IMU
/// on `/imu_3` at 100 Hz: both bags replay like the CSV of the same samples (≤ 1e-9, as above).
/// A `/gps` topic of another type is refused naming the types it needs; a fix 20 km out or an
/// acceleration of 5000 m/s² (beyond the full ranges a measurement table is held to) is refused
/// naming the topic and field.
#[test]
fn a_bag_of_gps_poses_or_points_replays_like_the_csv() {
    let (dir, sc, _, csv) = simulated_samples("mcap-input-gps", GPS_SCENARIO);
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|c| *c == n).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let fixes = rows.iter().filter(|r| !r[col("gps_x")].is_empty()).count();
    // Not vacuous: the GPS samples at its own rate, so most rows carry no fix.
    assert!(
        (10..=16).contains(&fixes),
        "{fixes} fixes in 1.5 s at 10 Hz"
    );
    let pose = dir.join("pose.mcap");
    assert_eq!(
        write_ros2_bag(&csv, &pose),
        format!("wrote {} messages", rows.len() + fixes)
    );
    let mut msgs: Vec<Msg> = Vec::new();
    for r in &rows {
        let ns = (r[0].parse::<f64>().unwrap() * 1e9).round() as u64;
        let v = |n: &str| r[col(n)].parse::<f64>().unwrap();
        if !r[col("gps_x")].is_empty() {
            let m = PointStamped::planar(ns, v("gps_x"), v("gps_y"));
            msgs.push(("/gps".into(), "geometry_msgs/msg/PointStamped", ns, cdr(&m)));
        }
        let m = Imu::planar(ns, v("imu_3_ax"), v("imu_3_ay"), v("imu_3_wz"));
        msgs.push(("/imu_3".into(), "sensor_msgs/msg/Imu", ns, cdr(&m)));
    }
    let point = dir.join("point.mcap");
    write_bag(&point, &msgs);
    let from_csv = dir.join("from-csv");
    ok(replay(&csv, Some(&sc), &from_csv, &[]));
    for bag in [&pose, &point] {
        let out = dir.join(format!(
            "from-{}",
            bag.file_stem().unwrap().to_string_lossy()
        ));
        ok(replay(bag, Some(&sc), &out, &[]));
        let d = max_diff(&out, &from_csv);
        assert!(
            d <= 1e-9,
            "{}: bag and CSV replays differ by {d}",
            bag.display()
        );
    }
    let wrong: Vec<Msg> = msgs
        .iter()
        .map(|(t, s, ns, d)| match t.as_str() {
            "/gps" => (
                t.clone(),
                "std_msgs/msg/Float64",
                *ns,
                cdr(&Float64 { data: 0.0 }),
            ),
            _ => (t.clone(), *s, *ns, d.clone()),
        })
        .collect();
    let bag = dir.join("wrong.mcap");
    write_bag(&bag, &wrong);
    let o = replay(&bag, Some(&sc), &dir.join("from-wrong"), &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("topic /gps")
            && e.contains(
                "geometry_msgs/msg/PointStamped, PoseStamped, or sensor_msgs/msg/NavSatFix"
            ),
        "{e}"
    );
    let first = |topic: &str| msgs.iter().position(|m| m.0 == topic).unwrap();
    for (name, topic, data, want) in [
        (
            "far",
            "/gps",
            cdr(&PointStamped::planar(msgs[first("/gps")].2, 2e4, 0.0)),
            "point.x: a GPS position of 20000 m lies beyond ±10000 m",
        ),
        (
            "hard",
            "/imu_3",
            cdr(&Imu::planar(msgs[first("/imu_3")].2, 5000.0, 0.0, 0.0)),
            "linear_acceleration.x: an acceleration of 5000 m/s² lies beyond ±1000 m/s²",
        ),
    ] {
        let mut bad = msgs.clone();
        bad[first(topic)].3 = data;
        let bag = dir.join(format!("{name}.mcap"));
        write_bag(&bag, &bad);
        let o = replay(&bag, Some(&sc), &dir.join(format!("from-{name}")), &[]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(
            e.contains(&format!("topic {topic}")) && e.contains(want),
            "{name}: {e}"
        );
    }
}

/// A bag of the samples replays like the CSV of the same samples (≤ 1e-9); shuffled messages
/// (unsorted stamps) give exactly the sorted bag's estimates, since samples are sorted by stamp;
/// without --config the bag's five /bend_k topics pick the embedded default scenario.
#[test]
fn ros2_bag_of_bend_topics_replays_like_the_csv_in_any_order() {
    let (dir, sc, sim, csv) = simulated_samples("mcap-input-ros2-rust", BEND_SCENARIO);
    let msgs = bend_messages(&sim.join("measurements.csv"));
    let bag = dir.join("sorted.mcap");
    write_bag(&bag, &msgs);
    let mut shuffled = msgs.clone();
    shuffled.reverse();
    shuffled.swap(3, 400);
    let bag2 = dir.join("unsorted.mcap");
    write_bag(&bag2, &shuffled);
    for (name, log, cfg) in [
        ("csv", &csv, Some(&sc)),
        ("bag", &bag, Some(&sc)),
        ("unsorted", &bag2, None),
    ] {
        let out = replay(log, cfg.map(|p| p.as_path()), &dir.join(name), &[]);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // Stamps pass through integer ns (k * 0.01 is not always the double nearest k / 100).
    let d = max_diff(&dir.join("csv"), &dir.join("bag"));
    assert!(d <= 1e-9, "bag and CSV replays differ by {d}");
    assert_eq!(max_diff(&dir.join("bag"), &dir.join("unsorted")), 0.0);
}

/// A bag whose clock restarted (a second recording appended to the first: its messages, in file
/// order after the first's, stamped again from near 0) is refused, naming the topic, its log
/// times and stamps, as a CSV log whose clock restarted is: sorted by stamp, the second
/// recording's first 0.3 s (3 ms after the first's samples) were interleaved with the first's,
/// and the replay exited 0 with estimates of the mixture (the median period stayed 0.01 s).
/// Messages of a topic out of order one at a time, as in the shuffled bag above, are not such
/// a run.
#[test]
fn a_bag_whose_clock_restarted_is_refused_not_interleaved() {
    let (dir, sc, sim, _) = simulated_samples("mcap-input-restart", BEND_SCENARIO);
    let mut msgs = bend_messages(&sim.join("measurements.csv"));
    let again: Vec<Msg> = msgs
        .iter()
        .filter(|m| m.2 <= 300_000_000)
        .map(|(topic, schema, ns, data)| (topic.clone(), *schema, ns + 3_000_000, data.clone()))
        .collect();
    msgs.extend(again);
    let bag = dir.join("restarted.mcap");
    write_bag(&bag, &msgs);
    let out = dir.join("out");
    let o = replay(&bag, Some(&sc), &out, &[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    for needle in [
        "restarted.mcap: topic /bend_1 from log time 0.013 s to 0.053 s: 5 messages in a row",
        "before the topic's latest stamp 1.5 s",
        "clock restarted",
    ] {
        assert!(e.contains(needle), "{needle:?} not in {e}");
    }
    assert!(!out.exists());
    let o = stream(&bag, Some(&sc), &[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("clock restarted"), "{e}");
}

/// A bag of a log whose times are decimals of whole nanoseconds (as a robot's logger writes
/// them: `0.03`, not simulate's `k * dt`, `0.030000000000000002`) replays exactly like the log.
/// The sample time was the stamp's nanoseconds times 1e-9, which is not exact, so 30 000 000 ns
/// read as 0.030000000000000002 s against the log's 0.03, and the two replays differed (by
/// 1e-12 here; by 1.5 of health on a nine-actuator fish whose filter kept recovering).
#[test]
fn a_bag_of_a_decimal_clock_replays_exactly_like_its_log() {
    let (dir, sc, sim, _) = simulated_samples("mcap-input-decimal-clock", BEND_SCENARIO);
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let mut lines = text.lines();
    let mut decimal = format!("{}\n", lines.next().unwrap());
    for (k, l) in lines.enumerate() {
        let (_, rest) = l.split_once(',').unwrap();
        decimal += &format!("{},{rest}\n", k as f64 / 100.0);
    }
    let csv = dir.join("decimal.csv");
    std::fs::write(&csv, &decimal).unwrap();
    let bag = dir.join("decimal.mcap");
    write_bag(&bag, &bend_messages(&csv));
    for (name, log) in [("csv", &csv), ("bag", &bag)] {
        ok(replay(log, Some(&sc), &dir.join(name), &[]));
    }
    // The CSV's first row (t = 0, no sample) has no message in the bag.
    let mut csv_est = Table::estimate(&dir.join("csv"));
    csv_est.rows.remove(0);
    let bag_est = Table::estimate(&dir.join("bag"));
    assert_eq!(csv_est.max_diff(&bag_est), 0.0);
    assert_eq!(csv_est.column("t"), bag_est.column("t"));
}

/// A GNSS receiver's `sensor_msgs/msg/NavSatFix` on `/gps`, its latitude and longitude placed
/// by PyPI `pymap3d` (WGS 84, independent of REACH's conversion) for a fish starting at UCSD's
/// pier facing 57° east of north, with a message without a fix before each fix: with the same
/// `[log] gps_origin` the bag gives the CSV's GPS samples to 1e-6 m (the round trip through
/// degrees keeps about 1e-9 m; pymap3d iterates its inverse to a tolerance) and the CSV's
/// health to 1e-6, and the fixless messages are counted on stderr, not read as (0°, 0°). Without
/// the origin the topic is refused saying what to give; an origin off the globe names its key;
/// one with latitude and longitude swapped puts the fixes beyond the GPS's range and is refused;
/// one 2 km away is warned about.
#[test]
fn a_bag_of_navsatfix_replays_like_the_csv_from_its_gps_origin() {
    let (dir, _, _, csv) = simulated_samples("mcap-input-navsatfix", GPS_SCENARIO);
    let (lat, lon, heading) = ("32.8665", "-117.2571", "57");
    let bag = dir.join("fix.mcap");
    let wrote = cli::write_ros2_bag_with(&csv, &bag, &["--navsatfix", lat, lon, heading]);
    let fixes = Table::parse(&std::fs::read_to_string(&csv).unwrap())
        .numbers("gps_x")
        .iter()
        .filter(|x| x.is_finite())
        .count();
    assert!(fixes >= 10, "{fixes} fixes: {wrote}");
    let with_origin = |name: &str, origin: &str| {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(
            &cfg,
            format!("{GPS_SCENARIO}\n[log]\ngps_origin = {{ {origin} }}\n"),
        )
        .unwrap();
        cfg
    };
    let sc = with_origin(
        "origin",
        &format!("latitude = {lat}, longitude = {lon}, heading_deg = {heading}"),
    );
    let (a, b) = (dir.join("from-bag"), dir.join("from-csv"));
    let o = ok(replay(&bag, Some(&sc), &a, &[]));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(&format!(
            "topic /gps: {fixes} sensor_msgs/msg/NavSatFix messages without a fix (status -1) gave no sample"
        )),
        "{e}"
    );
    ok(replay(&csv, Some(&sc), &b, &[]));
    let (ma, mb) = (
        Table::parse(&std::fs::read_to_string(a.join("measurements.csv")).unwrap()),
        Table::parse(&std::fs::read_to_string(b.join("measurements.csv")).unwrap()),
    );
    let mut d: f64 = 0.0;
    for c in ["gps_x", "gps_y"] {
        let (x, y) = (ma.numbers(c), mb.numbers(c));
        assert_eq!(x.len(), y.len(), "{c}");
        for (u, v) in x.iter().zip(&y) {
            assert_eq!(u.is_finite(), v.is_finite(), "{c}: {u} against {v}");
            if u.is_finite() {
                d = d.max((u - v).abs());
            }
        }
    }
    assert!(d <= 1e-6, "GPS positions differ by {d} m");
    let h = max_column_diff(&Table::estimate(&a), &Table::estimate(&b), "health_hat_", 5);
    assert!(h <= 1e-6, "health differs by {h}");
    run_mcap_puts_the_fixes_on_the_map(&bag, &a.join("run.mcap"));

    let refused = |cfg: &Path, want: &str| {
        let out = dir.join("refused");
        let o = replay(&bag, Some(cfg), &out, &[]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains(want), "no {want:?} in {e}");
        assert!(!out.exists());
    };
    let plain = dir.join("plain.toml");
    std::fs::write(&plain, GPS_SCENARIO).unwrap();
    refused(
        &plain,
        "a sensor_msgs/msg/NavSatFix (latitude, longitude) needs the fish's start",
    );
    refused(
        &with_origin(
            "off",
            "latitude = -117.2571, longitude = 32.8665, heading_deg = 57",
        ),
        "[log] gps_origin.latitude = -117.2571: must be a number of degrees from -90 to 90",
    );
    refused(
        &with_origin(
            "swapped",
            "latitude = 32.8665, longitude = 117.2571, heading_deg = 57",
        ),
        "km from [log] gps_origin, beyond the GPS's full range of ±10 km",
    );
    // 2 km south: within the GPS's range, but far from where a run starts.
    let south = with_origin(
        "south",
        "latitude = 32.8845, longitude = -117.2571, heading_deg = 57",
    );
    let o = ok(replay(&bag, Some(&south), &dir.join("from-south"), &[]));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("m from [log] gps_origin, where the head starts"),
        "{e}"
    );
}

/// The replay's run.mcap, from a scenario with a `[log] gps_origin`, carries the GPS samples
/// and the estimated head as `foxglove.LocationFix` for Foxglove's Map panel: every message
/// valid against the vendored schema (Python's jsonschema); the GPS fixes back at the bag's own
/// latitudes and longitudes (placed by pymap3d) to 1e-6 m, through REACH's world frame and back;
/// one estimated head per scene message, within 5 m (five sd of the fix's noise) of the fix at
/// each GPS sample.
fn run_mcap_puts_the_fixes_on_the_map(bag: &Path, run: &Path) {
    let read = |path: &Path| std::fs::read(path).unwrap();
    let (bag, run) = (read(bag), read(run));
    let mut sent = Vec::new();
    for m in mcap::MessageStream::new(&bag).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/gps" {
            continue;
        }
        let f: ros2_msgs::NavSatFix =
            cdr_encoding::from_bytes::<_, byteorder::LittleEndian>(&m.data[4..])
                .unwrap()
                .0;
        if f.status.status >= 0 {
            sent.push((m.log_time, f.latitude, f.longitude));
        }
    }
    let schema: serde_json::Value =
        serde_json::from_str(reach_cli::output::mcap_out::LOCATION_FIX_SCHEMA_JSON).unwrap();
    let (mut gps, mut head, mut scenes) = (Vec::new(), BTreeMap::new(), 0);
    let mut all = Vec::new();
    for m in mcap::MessageStream::new(&run).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let ll = || {
            (
                v["latitude"].as_f64().unwrap(),
                v["longitude"].as_f64().unwrap(),
            )
        };
        match m.channel.topic.as_str() {
            "/reach/fix/gps" => gps.push((m.log_time, ll().0, ll().1)),
            "/reach/fix/estimate" => {
                head.insert(m.log_time, ll());
            }
            "/assrsim/body" => scenes += 1,
            _ => continue,
        }
        if m.channel.topic.starts_with("/reach/fix/") {
            assert_eq!(
                m.channel.schema.as_ref().unwrap().name,
                "foxglove.LocationFix"
            );
            all.push(v);
        }
    }
    let verdicts =
        crate::json_schema::validate(&[schema], &all.iter().map(|v| (0, v)).collect::<Vec<_>>());
    assert!(verdicts.iter().all(Option::is_none), "{verdicts:?}");
    assert_eq!(gps.len(), sent.len());
    assert_eq!(head.len(), scenes);
    // Metres per degree north and east at 32.87° N (WGS 84).
    let (m_lat, m_lon) = (110_900.0, 93_600.0);
    for (&(t, la, lo), &(ts, sla, slo)) in gps.iter().zip(&sent) {
        assert_eq!(t, ts);
        let d = ((la - sla) * m_lat).hypot((lo - slo) * m_lon);
        assert!(d <= 1e-6, "fix at {t} ns moved {d} m");
        let (hla, hlo) = head[&t];
        let d = ((hla - la) * m_lat).hypot((hlo - lo) * m_lon);
        // The fix's noise is 1 m per axis (the GPS default): 5 m is five of its sd.
        assert!(d <= 5.0, "estimated head {d} m from the fix at {t} ns");
    }
}

/// The bend angles as one `sensor_msgs/msg/JointState` per sample (`position` in the order
/// `[log.topics]` lists), recorded 2.5 ms after their `header.stamp`: the replay takes the stamp,
/// so it gives the CSV's estimates (≤ 1e-9) where the log time would move every sample.
#[test]
fn a_bag_of_joint_states_replays_like_the_csv_at_its_header_stamps() {
    let sc_text = format!(
        "{BEND_SCENARIO}\n[log.topics]\n\"/joint_states\" = [\"bend_1\", \"bend_2\", \"bend_3\", \"bend_4\", \"bend_5\"]\n"
    );
    let (dir, sc, _, csv) = simulated_samples("mcap-input-joint-states", &sc_text);
    let text = std::fs::read_to_string(&csv).unwrap();
    let msgs: Vec<Msg> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            let ns = (f[0] * 1e9).round() as u64;
            let m = JointState::angles(ns, f[1..].to_vec());
            let recorded = ns + 2_500_000;
            (
                "/joint_states".into(),
                "sensor_msgs/msg/JointState",
                recorded,
                cdr(&m),
            )
        })
        .collect();
    assert_eq!(msgs.len(), 150);
    bag_replays_like_the_csv(&dir, "joints", &msgs, &csv, &sc);
}

/// Writes `msgs` as `dir/<name>.mcap` and replays it and `csv` with the scenario `sc`: the
/// estimates agree to 1e-9. Returns the bag and the two output directories.
fn bag_replays_like_the_csv(
    dir: &Path,
    name: &str,
    msgs: &[Msg],
    csv: &Path,
    sc: &Path,
) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let bag = dir.join(format!("{name}.mcap"));
    write_bag(&bag, msgs);
    let (a, b) = (
        dir.join(format!("{name}-from-bag")),
        dir.join(format!("{name}-from-csv")),
    );
    ok(replay(&bag, Some(sc), &a, &[]));
    ok(replay(csv, Some(sc), &b, &[]));
    let d = max_diff(&a, &b);
    assert!(d <= 1e-9, "{name}: bag and CSV replays differ by {d}");
    (bag, a, b)
}

/// A JointState topic mapped by joint name reads each position by its `name`, whatever the
/// driver's order, with joints that are no bend sensor skipped (`""`) and the joints of one
/// sample split over two messages of one stamp: the bag replays like the CSV. A joint the
/// table does not know, a `name` shorter than `position`, a joint named twice, and a table
/// mapping a joint to an IMU are refused naming the topic (and the joint).
#[test]
fn a_bag_of_joint_states_mapped_by_name_replays_like_the_csv_whatever_the_joint_order() {
    let table = "[log.topics.\"/joint_states\"]\nfin_a1 = \"bend_1\"\nfin_a2 = \"bend_2\"\n\
                 fin_a3 = \"bend_3\"\nfin_a4 = \"bend_4\"\nfin_a5 = \"bend_5\"\npump = \"\"\n";
    let sc_text = format!("{BEND_SCENARIO}\n{table}");
    let (dir, sc, _, csv) = simulated_samples("mcap-input-joint-names", &sc_text);
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 150);
    // Two messages per sample, in an order that changes with the sample, as a driver that
    // publishes its buses one by one does.
    let named = |ns: u64, joints: &[(&str, f64)]| {
        let mut m = JointState::angles(ns, joints.iter().map(|j| j.1).collect());
        m.name = joints.iter().map(|j| j.0.to_string()).collect();
        cdr(&m)
    };
    let msg = |ns: u64, data: Vec<u8>| -> Msg {
        (
            "/joint_states".into(),
            "sensor_msgs/msg/JointState",
            ns + 1_000_000,
            data,
        )
    };
    let mut msgs: Vec<Msg> = Vec::new();
    for (k, f) in rows.iter().enumerate() {
        let ns = (f[0] * 1e9).round() as u64;
        let mut a = vec![("pump", 0.7), ("fin_a3", f[3]), ("fin_a1", f[1])];
        let mut b = vec![("fin_a5", f[5]), ("fin_a2", f[2]), ("fin_a4", f[4])];
        if k % 2 == 1 {
            a.reverse();
            b.rotate_left(1);
            std::mem::swap(&mut a, &mut b);
        }
        msgs.push(msg(ns, named(ns, &a)));
        msgs.push(msg(ns, named(ns, &b)));
    }
    let (bag, _, b) = bag_replays_like_the_csv(&dir, "named", &msgs, &csv, &sc);
    // Not vacuous: with A1's and A5's joint names swapped in the table, the same bag is
    // another robot.
    let swapped = dir.join("swapped.toml");
    let swapped_table = table
        .replace("fin_a1 = \"bend_1\"", "fin_a1 = \"bend_5\"")
        .replace("fin_a5 = \"bend_5\"", "fin_a5 = \"bend_1\"");
    std::fs::write(&swapped, format!("{BEND_SCENARIO}\n{swapped_table}")).unwrap();
    let c = dir.join("from-swapped");
    ok(replay(&bag, Some(&swapped), &c, &[]));
    let d = max_column_diff(&Table::estimate(&c), &Table::estimate(&b), "health_hat_", 5);
    assert!(
        d > 0.1,
        "swapping two joints' names moved health by only {d}"
    );

    let bad = |name: &str, first: Vec<u8>, cfg: &Path, want: &[&str]| {
        let mut m = msgs.clone();
        m[0].3 = first;
        let bag = dir.join(format!("{name}.mcap"));
        write_bag(&bag, &m);
        let out = dir.join(name);
        let o = replay(&bag, Some(cfg), &out, &[]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        for w in want {
            assert!(e.contains(w), "{name}: no {w:?} in {e}");
        }
        assert!(!out.exists(), "{name}: wrote {}", out.display());
    };
    let ns = (rows[0][0] * 1e9).round() as u64;
    bad(
        "unknown-joint",
        named(ns, &[("fin_a1", 0.0), ("tail_cam", 0.1)]),
        &sc,
        &[
            "topic /joint_states",
            "joint \"tail_cam\" (name[1])",
            "to skip it",
        ],
    );
    let mut short = JointState::angles(ns, vec![0.0, 0.1, 0.2]);
    short.name.truncate(2);
    bad(
        "short-names",
        cdr(&short),
        &sc,
        &["name has 2 entries and position 3"],
    );
    bad(
        "twice",
        named(ns, &[("fin_a1", 0.0), ("fin_a1", 0.1)]),
        &sc,
        &["joint \"fin_a1\" appears twice"],
    );
    let imu = dir.join("imu-joint.toml");
    std::fs::write(
        &imu,
        format!(
            "{BEND_SCENARIO}\n[[sensors]]\nkind = \"imu\"\nactuators = [3]\n[[sensors]]\n\
             kind = \"bend\"\nactuators = [1, 2, 3, 4, 5]\n{table}imu = \"imu_3\"\n"
        ),
    )
    .unwrap();
    // Every message renames fin_a4, to a joint the table skips: bend_4 would have no sample
    // in the whole run.
    let renamed: Vec<Msg> = msgs
        .iter()
        .map(|m| {
            let mut m = m.clone();
            let (from, to) = (b"fin_a4".as_slice(), b"fin_b4".as_slice());
            if let Some(i) = m.3.windows(6).position(|w| w == from) {
                m.3[i..i + 6].copy_from_slice(to);
            }
            m
        })
        .collect();
    let renamed_bag = dir.join("renamed.mcap");
    write_bag(&renamed_bag, &renamed);
    let skip_b4 = dir.join("skip-b4.toml");
    std::fs::write(&skip_b4, format!("{BEND_SCENARIO}\n{table}fin_b4 = \"\"\n")).unwrap();
    let o = replay(&renamed_bag, Some(&skip_b4), &dir.join("from-renamed"), &[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("no message names the joint \"fin_a4\" (feeding bend_4)"),
        "{e}"
    );
    let empty = dir.join("no-joint.toml");
    std::fs::write(
        &empty,
        format!("{BEND_SCENARIO}\n[log.topics.\"/joint_states\"]\n"),
    )
    .unwrap();
    bad(
        "empty-table",
        named(ns, &[("fin_a1", 0.0)]),
        &empty,
        &["[log.topics.\"/joint_states\"]: the table names no joint"],
    );
    bad(
        "to-imu",
        named(ns, &[("fin_a1", 0.0)]),
        &imu,
        &["\"imu\" = \"imu_3\": a joint feeds a bend row, not the sensor imu_3"],
    );
}

/// The largest difference between two estimate tables over the columns `prefix1..prefixN`.
fn max_column_diff(a: &Table, b: &Table, prefix: &str, n: usize) -> f64 {
    (1..=n)
        .flat_map(|k| {
            let name = format!("{prefix}{k}");
            a.numbers(&name)
                .into_iter()
                .zip(b.numbers(&name))
                .map(|(x, y)| (x - y).abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}

/// A microcontroller's driver (micro-ROS) tends to publish single precision. A bag of
/// `std_msgs/msg/Float32` on /bend_1../bend_4 and a `Float32MultiArray` on /tail carrying
/// bend_5 replays like the CSV of the same samples: the angles are rounded to f32 (a relative
/// 6e-8, some 2e-8 rad, a millionth of the sensor's noise), so health agrees to 1e-5.
#[test]
fn a_bag_of_single_precision_bends_replays_like_the_csv() {
    let (dir, sc, sim, csv) = simulated_samples("mcap-input-ros2-f32", BEND_SCENARIO);
    let msgs: Vec<Msg> = bend_messages(&sim.join("measurements.csv"))
        .into_iter()
        .map(|(topic, _, ns, data)| {
            // The Float64 body after the 4-byte header, narrowed.
            let x = f64::from_le_bytes(data[4..12].try_into().unwrap()) as f32;
            if topic == "/bend_5" {
                let m = MultiArray32 {
                    dim: Vec::new(),
                    data_offset: 0,
                    data: vec![x],
                };
                (
                    "/tail".into(),
                    "std_msgs/msg/Float32MultiArray",
                    ns,
                    cdr(&m),
                )
            } else {
                (topic, "std_msgs/msg/Float32", ns, cdr(&Float32 { data: x }))
            }
        })
        .collect();
    let bag = dir.join("f32.mcap");
    write_bag(&bag, &msgs);
    let cfg = dir.join("f32.toml");
    std::fs::write(
        &cfg,
        format!(
            "{}\n[log.topics]\n\"/bend_1\" = \"bend_1\"\n\"/bend_2\" = \"bend_2\"\n\
             \"/bend_3\" = \"bend_3\"\n\"/bend_4\" = \"bend_4\"\n\"/tail\" = [\"bend_5\"]\n",
            std::fs::read_to_string(&sc).unwrap()
        ),
    )
    .unwrap();
    ok(replay(&bag, Some(&cfg), &dir.join("from-bag"), &[]));
    ok(replay(&csv, Some(&sc), &dir.join("from-csv"), &[]));
    let (a, b) = (
        Table::estimate(&dir.join("from-bag")),
        Table::estimate(&dir.join("from-csv")),
    );
    assert_eq!(a.numbers("health_hat_1").len(), 150);
    let d = max_column_diff(&a, &b, "health_hat_", 5);
    assert!(d <= 1e-5, "bag and CSV health differ by {d}");
    assert!(a.numbers("health_hat_1")[149] < 0.7);
}

/// A robot's sensor drivers stamp with their own clocks, so one sample's messages differ by a
/// fraction of a millisecond. Each /bend_k here is stamped up to ±0.4 ms off the sample
/// (a fixed pattern per topic and sample). Such a bag was refused: every message made a
/// sample of its own, and the median period came out at a fifth of `run.dt`. The messages
/// within `[log] sync_window_s` (default half a step) now make one sample, at the mean of their
/// stamps, so the bag replays with the CSV's 150 samples, at times within 0.4 ms of them, and
/// with health within 0.01 of the CSV replay. That is a tenth of the 0.1 band the rating
/// counts as found: 0.4 ms of a 1 Hz gait moves a bend reading by about 1e-3 rad, a tenth
/// of the sensor's noise.
#[test]
fn a_bag_whose_topics_are_stamped_apart_groups_into_the_csvs_samples() {
    let (dir, sc, sim, csv) = simulated_samples("mcap-input-ros2-sync", BEND_SCENARIO);
    let mut msgs = bend_messages(&sim.join("measurements.csv"));
    for (i, m) in msgs.iter_mut().enumerate() {
        // -0.4 .. +0.4 ms in 0.1 ms steps, different for each topic and sample.
        let off = ((i * 7) % 9) as i64 * 100_000 - 400_000;
        m.2 = (m.2 as i64 + off) as u64;
    }
    let bag = dir.join("apart.mcap");
    write_bag(&bag, &msgs);
    ok(replay(&csv, Some(&sc), &dir.join("from-csv"), &[]));
    ok(replay(&bag, Some(&sc), &dir.join("from-bag"), &[]));
    let (a, b) = (
        Table::estimate(&dir.join("from-bag")),
        Table::estimate(&dir.join("from-csv")),
    );
    let (ta, tb) = (a.numbers("t"), b.numbers("t"));
    assert_eq!(ta.len(), tb.len());
    let dt = ta
        .iter()
        .zip(&tb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(dt <= 0.4e-3 + 1e-9, "sample times {dt} s off");
    let d = max_column_diff(&a, &b, "health_hat_", 5);
    assert!(d <= 0.01, "bag and CSV health differ by {d}");
    // Not vacuous: the failure was seen, and with no window the bag is refused as before.
    assert!(a.numbers("health_hat_1")[149] < 0.7);
    let text = std::fs::read_to_string(&sc).unwrap();
    for (name, window, want) in [
        ("exact", "0.0", "sample intervals: sample period"),
        (
            "whole-step",
            "0.01",
            "[log] sync_window_s = 0.01: must be at least 0 and less than",
        ),
        ("negative", "-1e-3", "[log] sync_window_s = -0.001"),
    ] {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(&cfg, format!("{text}\n[log]\nsync_window_s = {window}\n")).unwrap();
        let out = replay(&bag, Some(&cfg), &dir.join(name), &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(want), "{name}: no {want:?} in {err}");
    }
}

/// Bad logs exit 2 and name the topic and the log time: a truncated file, an unknown topic,
/// a wrong message type, a NaN in a message, one topic twice at one stamp, and a bend angle
/// beyond a full turn (a bag in degrees).
#[test]
fn bad_bags_exit_2_naming_topic_and_log_time() {
    let dir = scratch("mcap-input-ros2-bad");
    let (sc, sim) = simulate(&dir, BEND_SCENARIO, &[]);
    let msgs = bend_messages(&sim.join("measurements.csv"));
    // At rest (zero acceleration, not even gravity): the value is beside the point, the type
    // is wrong for a bend topic.
    let mut imu = Imu::planar(500_000_000, 0.0, 0.0, 0.1);
    imu.linear_acceleration.z = 0.0;
    let at = |k: usize| {
        msgs.iter()
            .position(|m| m.2 == k as u64 * 10_000_000)
            .unwrap()
    };
    let mut unknown = msgs.clone();
    unknown.insert(
        at(50),
        (
            "/camera".into(),
            "std_msgs/msg/Float64",
            500_000_000,
            cdr(&Float64 { data: 1.0 }),
        ),
    );
    let mut wrong = msgs.clone();
    let i = at(50) + 1;
    wrong[i] = (
        "/bend_2".into(),
        "sensor_msgs/msg/Imu",
        500_000_000,
        cdr(&imu),
    );
    let mut nan = msgs.clone();
    let i = at(30) + 2;
    nan[i].3 = cdr(&Float64 { data: f64::NAN });
    let mut dup = msgs.clone();
    dup.insert(at(20) + 1, dup[at(20)].clone());
    let mut degrees = msgs.clone();
    let i = at(40) + 1;
    degrees[i].3 = cdr(&Float64 { data: 45.0 });
    let cases: [(&str, Vec<Msg>, &[&str]); 5] = [
        (
            "unknown",
            unknown,
            &["/camera", "log time 0.5 s", "unknown topic"],
        ),
        (
            "wrong",
            wrong,
            &[
                "/bend_2",
                "log time 0.5 s",
                "wrong message type",
                "sensor_msgs/msg/Imu",
            ],
        ),
        ("nan", nan, &["/bend_3", "log time 0.3 s", "not finite"]),
        ("dup", dup, &["/bend_1", "log time 0.2 s", "second message"]),
        (
            "degrees",
            degrees,
            &[
                "/bend_2",
                "log time 0.4 s",
                "bend angle of 45 rad",
                "in degrees?",
            ],
        ),
    ];
    let check = |name: &str, path: &Path, want: &[&str]| {
        let out = replay(path, Some(&sc), &dir.join(format!("out-{name}")), &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(&path.display().to_string()), "{name}: {err}");
        for w in want {
            assert!(err.contains(w), "{name}: no {w:?} in: {err}");
        }
        assert!(
            !dir.join(format!("out-{name}"))
                .join("estimate.csv")
                .exists(),
            "{name}"
        );
    };
    for (name, m, want) in cases {
        let path = dir.join(format!("{name}.mcap"));
        write_bag(&path, &m);
        check(name, &path, want);
    }
    // Truncated: the good bag cut short names the last complete message.
    let good = dir.join("good.mcap");
    write_bag(&good, &msgs);
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    check("cut", &cut, &["truncated", "topic /bend_", "log time"]);
}

/// A `/reach/measurements` message stamped before the gait's start (t < 0), or more than the
/// estimator's longest gap after the previous one, or at or beyond the last time a recording
/// can stamp (1.8e10 s), or carrying a bend angle beyond a full turn, is refused, naming the
/// topic, as the CSV reader refuses such a row.
#[test]
fn a_negative_time_or_a_jump_exits_2_naming_the_topic() {
    let dir = scratch("mcap-input-negative-t");
    let (sc, sim) = simulate(&dir, BEND_SCENARIO, &[]);
    let text = std::fs::read_to_string(sim.join("measurements.csv")).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .skip(1)
        .map(String::from)
        .collect();
    let rows: Vec<&str> = lines.collect();
    // `time(k, t)`: the time written for row k, whose simulated time is t.
    let write_with = |name: &str, time: &dyn Fn(usize, f64) -> f64, degrees: Option<usize>| {
        let path = dir.join(name);
        write_measurement_messages(
            &path,
            rows.iter().enumerate().map(|(k, l)| {
                let f: Vec<&str> = l.split(',').collect();
                let values = names
                    .iter()
                    .zip(&f[1..])
                    .map(|(n, x)| {
                        let v = match x.parse::<f64>() {
                            Ok(v) if degrees == Some(k) => (v.to_degrees() + 45.0).into(),
                            Ok(v) => v.into(),
                            Err(_) => serde_json::Value::Null,
                        };
                        (n.clone(), v)
                    })
                    .collect();
                (time(k, f[0].parse().unwrap()), values)
            }),
        );
        path
    };
    let write = |name: &str, time: &dyn Fn(usize, f64) -> f64| write_with(name, time, None);
    let negative = write("negative.mcap", &|k, t| if k == 0 { -0.5 } else { t });
    // The recording resumes 100 s later from its fifth message on: beyond the estimator's
    // 10 s, named at the message rather than by the estimator after the filter ran.
    let jump = write("jump.mcap", &|k, t| if k >= 4 { t + 100.0 } else { t });
    // Row 3 in degrees (and 45° more, so that no angle is near 0).
    let degrees = write_with("degrees.mcap", &|_, t| t, Some(3));
    // A clock 2e10 s in, past the last nanosecond a u64 log time holds: it was estimated and
    // then failed writing run.mcap (exit 1), leaving estimate.csv and measurements.csv.
    let beyond = write("beyond.mcap", &|_, t| t + 2e10);
    for (path, what) in [
        (&negative, "negative"),
        (&jump, "more than the 10 s"),
        (&degrees, "`bend_1`: a bend angle of"),
        (
            &beyond,
            "t: time 20000000000 s is not below 18000000000 s (570 years)",
        ),
    ] {
        let out = dir.join("out");
        let o = replay(path, Some(&sc), &out, &[]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{e}");
        let file = path.file_name().unwrap().to_string_lossy();
        assert!(
            e.contains(&*file) && e.contains("/reach/measurements") && e.contains(what),
            "{e}"
        );
        assert!(!out.exists());
    }
}

/// A REACH recording whose `reach` metadata holds an empty scenario is one without its
/// scenario: exit 2 asking for --config. The empty text was read as the embedded default, and
/// this recording of one bend sensor was replayed as the default five-actuator fish with exit
/// 0 ("using the scenario recorded in ...").
#[test]
fn a_recording_of_an_empty_scenario_asks_for_config() {
    let dir = scratch("mcap-input-empty-scenario");
    let path = dir.join("empty-scenario.mcap");
    write_recording(
        &path,
        (0..20).map(|k| {
            let values = serde_json::Map::from_iter([("bend_1".to_string(), 0.01.into())]);
            (f64::from(k) * 0.01, values)
        }),
        &[("scenario", "")],
    );
    let out = dir.join("out");
    let o = replay(&path, None, &out, &[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains(
            "empty-scenario.mcap: a REACH recording without its scenario metadata: give --config"
        ),
        "{e}"
    );
    assert!(!out.exists());
}

/// A `/reach/measurements` recording written by hand (JSON messages `{t, values}`), for
/// recordings that `McapRecorder` would not write: nulls, or a time below 0 (its log time is
/// then clamped to 0, as MCAP log times cannot go below it).
fn write_measurement_messages(
    path: &Path,
    messages: impl Iterator<Item = (f64, serde_json::Map<String, serde_json::Value>)>,
) {
    write_recording(path, messages, &[]);
}

/// [`write_measurement_messages`] with `reach` metadata entries (`scenario`, say) when given.
fn write_recording(
    path: &Path,
    messages: impl Iterator<Item = (f64, serde_json::Map<String, serde_json::Value>)>,
    metadata: &[(&str, &str)],
) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let schema = w
        .add_schema("reach.Measurements", "jsonschema", b"{}")
        .unwrap();
    let ch = w
        .add_channel(schema, "/reach/measurements", "json", &BTreeMap::new())
        .unwrap();
    for (k, (t, values)) in messages.enumerate() {
        let data = serde_json::to_vec(&serde_json::json!({"t": t, "values": values})).unwrap();
        let ns = (t.max(0.0) * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: k as u32,
            log_time: ns,
            publish_time: ns,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    if !metadata.is_empty() {
        w.write_metadata(&mcap::records::Metadata {
            name: "reach".into(),
            metadata: metadata
                .iter()
                .map(|(k, v)| ((*k).to_string(), (*v).to_string()))
                .collect(),
        })
        .unwrap();
    }
    w.finish().unwrap();
}

/// simulate's run.mcap decodes to its measurements to the bit, so its replay gives simulate's
/// own estimates exactly. A short stiff fish (five 2 cm actuators) shows why this matters: JSON
/// numbers read back one unit in the last place off (serde_json without `float_roundtrip`)
/// grew there into 0.05 of health within 2 s (the robot sweep of 2026-12-24).
#[test]
fn run_mcap_reads_back_to_the_bit_on_a_sensitive_fish() {
    let dir = scratch("mcap-input-bits");
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 0.02\nelements = 4\nyoungs_modulus = 1e6\ndensity = 1000.0\nsection = { shape = \"circle\", diameter = 0.01 }\n";
    let scenario = format!("[run]\nduration = 2.0\n[fish]\n{}", seg.repeat(5));
    let (_, sim) = simulate(&dir, &scenario, &[]);
    let out = dir.join("from-mcap");
    ok(replay(&sim.join("run.mcap"), None, &out, &[]));
    let read = |d: &Path| std::fs::read_to_string(d.join("measurements.csv")).unwrap();
    assert!(
        read(&sim) == read(&out),
        "run.mcap's measurements decode to other numbers than simulate wrote"
    );
    assert_eq!(max_diff(&sim, &out), 0.0);
}

/// The 1.5 s default recording and the offset of its DataEnd record (opcode 0x0F), the end of
/// its data section: the summary follows it.
fn recording_and_data_end(dir: &Path) -> (Vec<u8>, usize) {
    let (_, sim) = simulate(dir, BEND_SCENARIO, &[]);
    let clean = std::fs::read(sim.join("run.mcap")).unwrap();
    // Walk the records (opcode, u64 length) from the magic to DataEnd.
    let mut pos = 8;
    let data_end = loop {
        let len = u64::from_le_bytes(clean[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if clean[pos] == 0x0F {
            break pos;
        }
        pos += 9 + len;
    };
    (clean, data_end)
}

/// Replay `clean` with one bit flipped at each offset of `at` (bit k % 8 for the k-th), each
/// of which must be refused (exit 2) naming the file and writing nothing.
fn flips_are_refused(dir: &Path, clean: &[u8], at: impl Iterator<Item = usize>) {
    for (k, at) in at.enumerate() {
        let mut bytes = clean.to_vec();
        bytes[at] ^= 1 << (k % 8);
        let log = dir.join(format!("flip-{k}.mcap"));
        std::fs::write(&log, &bytes).unwrap();
        let out = dir.join(format!("out-{k}"));
        let o = replay(&log, None, &out, &[]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "byte {at} bit {}: {e}", k % 8);
        assert!(e.contains(&format!("flip-{k}.mcap")), "{e}");
        assert!(!out.join("estimate.csv").exists(), "byte {at}");
    }
}

/// A recording damaged by one flipped bit in its data section is refused (exit 2), never
/// replayed: zstd alone let such flips through, and one in 60 changed the estimates silently,
/// so the chunk and data-section CRCs are checked too. 40 flips, spread over the data
/// section (everything before the DataEnd record), on the 1.5 s default recording.
#[test]
fn a_flipped_bit_in_the_data_section_is_refused() {
    let dir = scratch("mcap-input-flips");
    let (clean, data_end) = recording_and_data_end(&dir);
    assert!(data_end > 10_000, "a data section of {data_end} bytes");
    flips_are_refused(
        &dir,
        &clean,
        (0..40).map(|k| 8 + (data_end - 8) * (2 * k + 1) / 80),
    );
}

/// The same for the summary section (DataEnd up to the footer's CRC, the end magic excluded,
/// which the magic check covers): an index the replay does not use, but a damaged file, which
/// went through as if whole until the footer's summary CRC was checked (the sweep of
/// 2026-12-24). 20 flips spread over the summary, and every byte of the footer record.
#[test]
fn a_flipped_bit_in_the_summary_section_is_refused() {
    let dir = scratch("mcap-input-summary-flips");
    let (clean, data_end) = recording_and_data_end(&dir);
    // The footer: opcode, length 20, summary start, summary offset start, summary CRC; then the
    // 8 bytes of end magic.
    let footer = clean.len() - 8 - 29;
    assert_eq!(clean[footer], 0x02, "the footer record");
    assert!(
        footer - data_end > 1_000,
        "a summary of {} bytes",
        footer - data_end
    );
    let spread = (0..20).map(|k| data_end + (footer - data_end) * (2 * k + 1) / 40);
    flips_are_refused(&dir, &clean, spread.chain(footer..footer + 29));
}

/// A bag of a four-actuator robot's `/bend_1`..`/bend_4` without `--config` was read with the
/// five-actuator default and refused for a `/bend_5` "with no message", a topic that robot
/// does not have. It is refused as a trial log of four columns is, asking for the robot's
/// scenario, and with that scenario it replays like its table.
#[test]
fn a_bag_of_another_robots_bend_topics_asks_for_its_scenario() {
    let dir = scratch("mcap-input-four");
    let seg = "[[fish.segments]]\nkind = \"actuator\"\nlength = 0.2\nelements = 1\n\
               youngs_modulus = 1e6\ndensity = 1000.0\nsection = { shape = \"circle\", diameter = 0.1 }\n";
    let text = format!("[run]\nduration = 0.5\n[fish]\n{}", seg.repeat(4));
    let (sc, sim) = simulate(&dir, &text, &["--truth-only"]);
    let bag = dir.join("four.mcap");
    write_bag(&bag, &bend_messages(&sim.join("measurements.csv")));
    for (o, file) in [
        (replay(&bag, None, &dir.join("x"), &[]), "four.mcap"),
        (stream(&bag, None, &[]), "<stdin>"),
    ] {
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(
            e.contains("4 /bend_k topics but the fish of <embedded default> has 5 actuators")
                && e.contains(file)
                && !e.contains("/bend_5"),
            "{e}"
        );
    }
    assert!(!dir.join("x").exists());
    ok(replay(&bag, Some(&sc), &dir.join("own"), &[]));
}
