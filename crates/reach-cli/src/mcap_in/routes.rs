//! Which topic feeds which measurement row: the scenario's `[log]` section (`topics`, `ignore`,
//! `sync_window_s`, `gps_origin`) resolved against its sensors.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::scenario::Scenario;

use super::*;

/// The scenario's `[log]` section (read from its text, so that the scenario struct stays as is).
pub fn log_section(sc: &Scenario) -> Result<LogSection, String> {
    #[derive(Deserialize)]
    struct Only {
        #[serde(default)]
        log: LogSection,
    }
    toml::from_str::<Only>(&sc.text)
        .map(|o| o.log)
        .map_err(|e| format!("{}: [log]: {}", sc.source, e.message()))
}

/// Where a topic's values go: measurement rows (None = skipped entry) or one IMU.
#[derive(Debug, Clone)]
pub(super) enum Route {
    Imu([Option<usize>; 3]),
    Position([Option<usize>; 2]),
    Rows(Vec<Option<usize>>),
    /// A JointState's joint name → row (None = a joint that feeds nothing).
    Joints(BTreeMap<String, Option<usize>>),
}

impl Route {
    pub(super) fn rows(&self) -> Vec<Option<usize>> {
        match self {
            Route::Imu(r) => r.to_vec(),
            Route::Position(r) => r.to_vec(),
            Route::Rows(r) => r.clone(),
            Route::Joints(m) => m.values().copied().collect(),
        }
    }

    pub(super) fn describe(&self, names: &[String]) -> String {
        match self {
            Route::Imu(r) => format!(
                "an IMU ({}; needs sensor_msgs/msg/Imu)",
                r.iter()
                    .flatten()
                    .map(|&i| names[i].as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Route::Position(_) => "the GPS (gps_x, gps_y; needs geometry_msgs/msg/PointStamped, \
                 PoseStamped, or sensor_msgs/msg/NavSatFix with [log] gps_origin)"
                .into(),
            Route::Rows(r) => format!(
                "{} (needs std_msgs/msg/Float64{}, or sensor_msgs/msg/JointState)",
                r.iter()
                    .flatten()
                    .map(|&i| names[i].as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                if r.len() == 1 {
                    " or Float64MultiArray"
                } else {
                    "MultiArray"
                }
            ),
            Route::Joints(m) => format!(
                "{} by joint name (needs sensor_msgs/msg/JointState)",
                m.iter()
                    .filter_map(|(j, r)| r.map(|i| format!("{j:?} -> {}", names[i])))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
}

/// Why the scenario's `[log.topics]` cannot feed its measurements, if it cannot (a name the
/// scenario does not measure, a measurement fed twice or by no topic): what [`routes`] refuses
/// when a bag is read, checked as the scenario is read. The message starts with its source.
pub(crate) fn topics_problem(sc: &Scenario, log: &LogSection) -> Option<String> {
    routes(sc, log, &crate::samples::measurement_names(sc)).err()
}

/// The topic table: the scenario's `[log.topics]`, or `/imu_k` and `/bend_k` per sensor.
pub(super) fn routes(
    sc: &Scenario,
    log: &LogSection,
    names: &[String],
) -> Result<BTreeMap<String, Route>, String> {
    let row = |n: &str| names.iter().position(|x| x == n);
    let target = |topic: &str, n: &str| -> Result<Route, String> {
        if let Some(r) = row(&format!("{n}_ax")) {
            return Ok(Route::Imu([Some(r), Some(r + 1), Some(r + 2)]));
        }
        if let Some(r) = row(&format!("{n}_x")).filter(|_| n == "gps") {
            return Ok(Route::Position([Some(r), Some(r + 1)]));
        }
        match row(n) {
            Some(r) if n.starts_with("bend_") => Ok(Route::Rows(vec![Some(r)])),
            _ => Err(format!(
                "{}: [log.topics] \"{topic}\" = \"{n}\": not an imu_k, bend_k or gps sensor of the scenario (it measures {names:?})",
                sc.source
            )),
        }
    };
    let mut out = BTreeMap::new();
    if log.topics.is_empty() {
        for s in &sc.sensors {
            let k = s.actuator.unwrap_or(0);
            let (topic, n) = match s.kind {
                assrsim::SensorKind::Imu => (format!("/imu_{k}"), format!("imu_{k}")),
                assrsim::SensorKind::Bend => (format!("/bend_{k}"), format!("bend_{k}")),
                assrsim::SensorKind::Gps => ("/gps".to_string(), "gps".to_string()),
            };
            // As for a topic `[log.topics]` maps (`LogSection::ignore_problem`): ignored, the
            // bag's `/bend_1` was refused as "has no message in the log".
            if log.ignore.contains(&topic) {
                return Err(format!(
                    "{}: [log] ignore lists the topic {topic:?}, which feeds `{n}` (the default \
                     topic of that sensor, without [log.topics]): a topic is either read or \
                     ignored, not both",
                    sc.source
                ));
            }
            let r = target(&topic, &n)?;
            out.insert(topic, r);
        }
    } else {
        for (topic, t) in &log.topics {
            let r = match t {
                TopicTarget::One(n) => target(topic, n)?,
                TopicTarget::Many(ns) => Route::Rows(
                    ns.iter()
                        .map(|n| {
                            if n.is_empty() {
                                return Ok(None);
                            }
                            match target(topic, n)? {
                                Route::Rows(r) => Ok(r[0]),
                                Route::Imu(_) | Route::Position(_) | Route::Joints(_) => Err(format!(
                                    "{}: [log.topics] \"{topic}\": an array lists bend rows, not the sensor {n}",
                                    sc.source
                                )),
                            }
                        })
                        .collect::<Result<_, String>>()?,
                ),
                TopicTarget::Named(joints) => {
                    if joints.is_empty() {
                        return Err(format!(
                            "{}: [log.topics.\"{topic}\"]: the table names no joint",
                            sc.source
                        ));
                    }
                    Route::Joints(
                        joints
                            .iter()
                            .map(|(j, n)| {
                                if n.is_empty() {
                                    return Ok((j.clone(), None));
                                }
                                match target(topic, n)? {
                                    Route::Rows(r) => Ok((j.clone(), r[0])),
                                    _ => Err(format!(
                                        "{}: [log.topics.\"{topic}\"] {j:?} = {n:?}: a joint feeds a bend row, not the sensor {n}",
                                        sc.source
                                    )),
                                }
                            })
                            .collect::<Result<_, String>>()?,
                    )
                }
            };
            out.insert(topic.clone(), r);
        }
    }
    // Every measurement row fed by exactly one topic entry.
    let mut fed = vec![0usize; names.len()];
    for r in out.values() {
        for i in r.rows().into_iter().flatten() {
            fed[i] += 1;
        }
    }
    for (n, f) in names.iter().zip(&fed) {
        match f {
            1 => {}
            0 => return Err(format!("{}: [log.topics]: no topic feeds `{n}`", sc.source)),
            _ => {
                return Err(format!(
                    "{}: [log.topics]: {f} topics feed `{n}`",
                    sc.source
                ));
            }
        }
    }
    Ok(out)
}
