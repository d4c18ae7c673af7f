//! The MCAP / ROS 2 log reader of `reach replay` and `reach stream`
//! (`reach_cli::mcap_in::McapLog::parse`, then `samples` onto a scenario).
//!
//! Raw bytes rarely get past MCAP's chunk CRCs, so most inputs are decoded as a *recipe*: the
//! target writes a real MCAP (mcap's own writer) with fuzzer-chosen topics, message types,
//! encodings, stamps and payloads (well-formed CDR of ROS 2 `Imu`, `Float64`,
//! `Float64MultiArray`, `JointState` (joint names chosen too), `PointStamped`, `PoseStamped` and `NavSatFix` with arbitrary values, NaN and inf included; truncated or arbitrary
//! payloads; REACH JSON recordings), optionally cut short, and feeds that. One input in four is
//! fed as raw bytes after the MCAP magic.
//!
//! The contract: no panic; an error names the file; an accepted log has at least two samples at
//! finite, strictly increasing times, one value per scenario measurement in each, and every
//! value finite or NaN (NaN = no sample; a non-finite value in a message is refused).
#![no_main]

use std::collections::BTreeMap;
use std::io::Cursor;

use libfuzzer_sys::arbitrary::{Result as AResult, Unstructured};
use libfuzzer_sys::fuzz_target;
use reach_cli::mcap_in::{MCAP_MAGIC, McapLog};
use reach_cli::scenario::Scenario;

const FILE: &str = "fuzz.mcap";

#[path = "support/scenarios.rs"]
mod support;
use support::scenarios;

const TOPICS: &[&str] = &[
    "/imu_1", "/imu_2", "/imu_3", "/bend_1", "/bend_2", "/bend_3", "/bend_4", "/bend_5",
    "/bend_9", "/fin/bend", "/reach/measurements", "/other", "/gps", "/joint_states",
];
const SCHEMAS: &[&str] = &[
    "sensor_msgs/msg/Imu",
    "std_msgs/msg/Float64",
    "std_msgs/msg/Float64MultiArray",
    "geometry_msgs/msg/Twist",
    "reach.Measurements",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/PointStamped",
    "geometry_msgs/msg/PoseStamped",
    "sensor_msgs/msg/NavSatFix",
];
/// Joint names a JointState may carry: the named scenario's, one it skips, and unknown ones.
const JOINTS: &[&str] = &[
    "fin_a1", "fin_a2", "fin_a3", "fin_a4", "fin_a5", "pump", "joint_1", "",
];
const ENCODINGS: &[&str] = &["cdr", "json", "ros1"];
const NAMES: &[&str] = &[
    "bend_1", "bend_2", "bend_3", "bend_4", "bend_5", "imu_2_ax", "imu_2_ay", "imu_2_wz",
    "imu_4_ax", "gps_x", "nope",
];

#[path = "../../tests/support/ros2_msgs.rs"]
mod ros2_msgs;
use ros2_msgs::{
    Dim, Header, Imu, JointState, MultiArray, NavSatFix, PointStamped, Quat, V3, cdr,
};

/// A value: mostly ordinary, sometimes one of the edge cases.
fn value(u: &mut Unstructured) -> AResult<f64> {
    Ok(match u.int_in_range(0..=9u8)? {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => f64::from_bits(u.arbitrary()?),
        4 => 1e300,
        _ => f64::from(u.int_in_range(-1000..=1000i16)?) * 1e-3,
    })
}

/// One message's payload for the given schema, well-formed or not.
fn payload(u: &mut Unstructured, schema: usize, stamp_ns: u64) -> AResult<Vec<u8>> {
    let little = u.arbitrary()?;
    let mut data = match (schema, u.int_in_range(0..=5u8)?) {
        (_, 0) => u.arbitrary::<Vec<u8>>()?,
        (0, _) => {
            let mut m = Imu::planar(stamp_ns, value(u)?, value(u)?, value(u)?);
            if u.ratio(1, 16)? {
                m.header.stamp.sec = u.arbitrary()?;
            }
            if u.ratio(1, 16)? {
                m.header.stamp.nanosec = u.arbitrary()?;
            }
            cdr(&m, little)
        }
        (1, _) => cdr(&value(u)?, little),
        (2, _) => {
            let n = u.int_in_range(0..=6usize)?;
            let mut data = Vec::with_capacity(n);
            for _ in 0..n {
                data.push(value(u)?);
            }
            cdr(
                &MultiArray {
                    dim: vec![Dim {
                        label: "x".into(),
                        size: n as u32,
                        stride: n as u32,
                    }],
                    data_offset: 0,
                    data,
                },
                little,
            )
        }
        (5, _) => {
            let n = u.int_in_range(0..=6usize)?;
            let mut position = Vec::with_capacity(n);
            for _ in 0..n {
                position.push(value(u)?);
            }
            let mut m = JointState::angles(stamp_ns, position);
            if u.ratio(1, 2)? {
                // Names by choice, repeats and a length that may not match `position`.
                let k = u.int_in_range(0..=7usize)?;
                m.name = (0..k)
                    .map(|_| u.choose(JOINTS).map(|j| j.to_string()))
                    .collect::<AResult<_>>()?;
            } else if u.ratio(1, 8)? {
                m.name.clear();
            }
            cdr(&m, little)
        }
        (6, _) => cdr(
            &PointStamped::planar(stamp_ns, value(u)?, value(u)?),
            little,
        ),
        (7, _) => {
            #[derive(serde::Serialize)]
            struct Pose {
                position: V3,
                orientation: Quat,
            }
            #[derive(serde::Serialize)]
            struct PoseStamped {
                header: Header,
                pose: Pose,
            }
            let (x, y) = (value(u)?, value(u)?);
            cdr(
                &PoseStamped {
                    header: Header::at(stamp_ns, "world"),
                    pose: Pose {
                        position: V3 { x, y, z: 0.0 },
                        orientation: Quat {
                            x: 0.0,
                            y: 0.0,
                            z: 0.0,
                            w: 1.0,
                        },
                    },
                },
                little,
            )
        }
        (8, _) => {
            // Near the navsatfix scenario's origin, or anywhere, or not a number.
            let near = |u: &mut Unstructured, at: f64| -> AResult<f64> {
                let v = value(u)?;
                Ok(if u.ratio(3, 4)? { at + v * 1e-3 } else { v })
            };
            let status = match u.int_in_range(0..=3u8)? {
                0 => -1,
                1 => u.arbitrary()?,
                _ => 0,
            };
            let (lat, lon) = (near(u, 32.8665)?, near(u, -117.2571)?);
            cdr(&NavSatFix::at(stamp_ns, status, lat, lon), little)
        }
        _ => {
            // A REACH recording's JSON message, with fuzzer-chosen names and values.
            let mut values = serde_json::Map::new();
            for _ in 0..u.int_in_range(0..=6u8)? {
                let name = *u.choose(NAMES)?;
                let v = value(u)?;
                values.insert(
                    name.into(),
                    if u.ratio(1, 4)? {
                        serde_json::Value::Null
                    } else {
                        serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, Into::into)
                    },
                );
            }
            serde_json::to_vec(&serde_json::json!({
                "t": stamp_ns as f64 / 1e9,
                "values": values,
            }))
            .expect("JSON serialises")
        }
    };
    if u.ratio(1, 16)? && !data.is_empty() {
        let keep = u.int_in_range(0..=data.len() - 1)?;
        data.truncate(keep);
    }
    Ok(data)
}

/// Write the MCAP the recipe describes.
fn recipe(u: &mut Unstructured) -> AResult<Vec<u8>> {
    let compression = match u.int_in_range(0..=2u8)? {
        0 => None,
        1 => Some(mcap::Compression::Zstd),
        _ => Some(mcap::Compression::Lz4),
    };
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .create(Cursor::new(Vec::new()))
        .expect("an in-memory writer");
    if u.ratio(1, 2)? {
        let mut meta = BTreeMap::new();
        meta.insert(
            "scenario".to_string(),
            if u.ratio(3, 4)? {
                reach_cli::scenario::DEFAULT_SCENARIO.to_string()
            } else {
                u.arbitrary::<String>()?
            },
        );
        w.write_metadata(&mcap::records::Metadata {
            name: "reach".into(),
            metadata: meta,
        })
        .expect("metadata writes");
    }
    let mut channels = Vec::new();
    for _ in 0..u.int_in_range(1..=6u8)? {
        let topic = *u.choose(TOPICS)?;
        let schema = u.choose_index(SCHEMAS.len())?;
        let encoding = *u.choose(ENCODINGS)?;
        let sid = w
            .add_schema(SCHEMAS[schema], "ros2msg", b"")
            .expect("schema writes");
        let cid = w
            .add_channel(sid, topic, encoding, &BTreeMap::new())
            .expect("channel writes");
        channels.push((cid, schema));
    }
    let mut t_ns: u64 = 0;
    let mut seq = 0u32;
    for _ in 0..u.int_in_range(0..=80u8)? {
        let (cid, schema) = channels[u.choose_index(channels.len())?];
        // Mostly 100 Hz, with repeats, jitter, jumps and steps back.
        t_ns = match u.int_in_range(0..=9u8)? {
            0 => t_ns,
            1 => t_ns.saturating_sub(10_000_000),
            2 => u.arbitrary()?,
            3 => t_ns.saturating_add(u64::from(u.arbitrary::<u16>()?)),
            _ => t_ns.saturating_add(10_000_000),
        };
        let data = payload(u, schema, t_ns)?;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: seq,
                log_time: t_ns,
                publish_time: t_ns,
            },
            &data,
        )
        .expect("message writes");
        seq = seq.wrapping_add(1);
    }
    w.finish().expect("finishes");
    let mut bytes = w.into_inner().into_inner();
    if u.ratio(1, 8)? && !bytes.is_empty() {
        let keep = u.int_in_range(0..=bytes.len() - 1)?;
        bytes.truncate(keep);
    }
    Ok(bytes)
}

fn check(bytes: &[u8], sc: &Scenario) {
    let log = match McapLog::parse(bytes, FILE) {
        Ok(log) => log,
        Err(e) => {
            assert!(e.to_string().starts_with(FILE), "{e}");
            return;
        }
    };
    if let Err(e) = log.default_scenario() {
        assert!(e.to_string().starts_with(FILE), "{e}");
    }
    match log.samples(sc, None) {
        Ok(s) => {
            assert!(s.len() >= 2, "accepted {} samples", s.len());
            assert_eq!(s.z.len(), s.t.len());
            assert!(s.t.iter().all(|t| t.is_finite()), "{:?}", s.t);
            assert!(s.t.windows(2).all(|w| w[1] > w[0]), "{:?}", s.t);
            for z in &s.z {
                assert_eq!(z.len(), s.names.len());
                assert!(z.iter().all(|v| v.is_finite() || v.is_nan()), "{z:?}");
            }
        }
        Err(e) => assert!(e.to_string().starts_with(FILE), "{e}"),
    }
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok(mode) = u.arbitrary::<u8>() else {
        return;
    };
    let sc = &scenarios()[usize::from(mode >> 2) % scenarios().len()];
    if mode & 3 == 0 {
        let mut bytes = MCAP_MAGIC.to_vec();
        bytes.extend_from_slice(u.take_rest());
        check(&bytes, sc);
    } else if let Ok(bytes) = recipe(&mut u) {
        check(&bytes, sc);
    }
});
