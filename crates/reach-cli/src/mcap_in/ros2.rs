//! The ROS 2 messages REACH reads, decoded from CDR (after the 4-byte encapsulation header),
//! with their header stamps.

use byteorder::{BigEndian, LittleEndian};
use serde::Deserialize;

// ---- ROS 2 messages (CDR, after the 4-byte encapsulation header) ----------------------------

#[derive(Deserialize)]
pub(super) struct Time {
    sec: i32,
    nanosec: u32,
}

#[derive(Deserialize)]
pub(super) struct Header {
    stamp: Time,
    #[allow(dead_code)]
    frame_id: String,
}

#[derive(Deserialize)]
pub(super) struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
#[allow(dead_code)]
pub(super) struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Deserialize)]
#[allow(dead_code)]
pub(super) struct Imu {
    header: Header,
    orientation: Quaternion,
    orientation_covariance: [f64; 9],
    angular_velocity: Vector3,
    angular_velocity_covariance: [f64; 9],
    linear_acceleration: Vector3,
    linear_acceleration_covariance: [f64; 9],
}

/// `geometry_msgs/msg/Point`.
#[derive(Deserialize)]
pub(super) struct Point {
    x: f64,
    y: f64,
    #[allow(dead_code)]
    z: f64,
}

#[derive(Deserialize)]
pub(super) struct PointStamped {
    header: Header,
    point: Point,
}

#[derive(Deserialize)]
pub(super) struct Pose {
    position: Point,
    #[allow(dead_code)]
    orientation: Quaternion,
}

#[derive(Deserialize)]
pub(super) struct PoseStamped {
    header: Header,
    pose: Pose,
}

#[derive(Deserialize)]
pub(super) struct Float64 {
    data: f64,
}

#[derive(Deserialize)]
#[allow(dead_code)]
pub(super) struct MultiArrayDimension {
    label: String,
    size: u32,
    stride: u32,
}

#[derive(Deserialize)]
#[allow(dead_code)]
pub(super) struct MultiArrayLayout {
    dim: Vec<MultiArrayDimension>,
    data_offset: u32,
}

#[derive(Deserialize)]
pub(super) struct Float64MultiArray {
    #[allow(dead_code)]
    layout: MultiArrayLayout,
    data: Vec<f64>,
}

/// `sensor_msgs/msg/NavSatStatus`.
#[derive(Deserialize)]
pub(super) struct NavSatStatus {
    /// `STATUS_NO_FIX` = -1, `STATUS_FIX` = 0, `SBAS_FIX` = 1, `GBAS_FIX` = 2.
    status: i8,
    #[allow(dead_code)]
    service: u16,
}

/// `sensor_msgs/msg/NavSatFix`: what a GNSS receiver's ROS driver publishes.
#[derive(Deserialize)]
pub(super) struct NavSatFix {
    header: Header,
    status: NavSatStatus,
    latitude: f64,
    longitude: f64,
    #[allow(dead_code)]
    altitude: f64,
    #[allow(dead_code)]
    position_covariance: [f64; 9],
    #[allow(dead_code)]
    position_covariance_type: u8,
}

/// `sensor_msgs/msg/JointState`: how ROS publishes joint angles, here the bend angles.
#[derive(Deserialize)]
pub(super) struct JointState {
    header: Header,
    name: Vec<String>,
    position: Vec<f64>,
    #[allow(dead_code)]
    velocity: Vec<f64>,
    #[allow(dead_code)]
    effort: Vec<f64>,
}

/// `std_msgs/msg/Float32`: what a microcontroller's driver (micro-ROS) tends to publish.
#[derive(Deserialize)]
pub(super) struct Float32 {
    data: f32,
}

#[derive(Deserialize)]
pub(super) struct Float32MultiArray {
    #[allow(dead_code)]
    layout: MultiArrayLayout,
    data: Vec<f32>,
}

/// A decoded message: what REACH reads of it.
pub(super) enum Decoded {
    Imu {
        stamp: u64,
        v: [f64; 3],
    },
    /// `fields`: where x and y were read, for the messages.
    Position {
        stamp: u64,
        v: [f64; 2],
        fields: [&'static str; 2],
    },
    Float64(f64),
    Array(Vec<f64>),
    /// A NavSatFix's fix (degrees), at its header's stamp; `fixed`: its status is not
    /// `STATUS_NO_FIX` (-1).
    Fix {
        stamp: u64,
        fixed: bool,
        latitude: f64,
        longitude: f64,
    },
    /// A JointState's `name` and `position`, at its header's stamp.
    Joints {
        stamp: u64,
        name: Vec<String>,
        position: Vec<f64>,
    },
}

impl Decoded {
    pub(super) fn field(&self, i: usize) -> String {
        match self {
            Decoded::Imu { .. } => [
                "linear_acceleration.x",
                "linear_acceleration.y",
                "angular_velocity.z",
            ][i]
                .into(),
            Decoded::Position { fields, .. } => fields[i].into(),
            Decoded::Fix { .. } => ["latitude", "longitude"][i].into(),
            Decoded::Float64(_) => "data".into(),
            Decoded::Array(_) => format!("data[{i}]"),
            Decoded::Joints { name, .. } => match name.get(i) {
                Some(j) => format!("position[{i}] (joint {j:?})"),
                None => format!("position[{i}]"),
            },
        }
    }
}

pub(super) fn cdr<'de, T: Deserialize<'de>>(data: &'de [u8], schema: &str) -> Result<T, String> {
    let body = data
        .get(4..)
        .ok_or(format!("{schema}: shorter than the CDR header"))?;
    let r = match data[..2] {
        [0, 1] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        [0, 0] => cdr_encoding::from_bytes::<T, BigEndian>(body),
        [a, b] => {
            return Err(format!(
                "{schema}: unsupported CDR encapsulation {a:#04x}{b:02x}"
            ));
        }
        _ => unreachable!("a two-byte slice"),
    };
    let (v, used) = r.map_err(|e| format!("{schema}: cannot decode the CDR message: {e}"))?;
    // CDR pads a message to 4 bytes at most; more left over is a message of another type (a
    // Float64MultiArray read as a Float64 gave its layout's bytes as the value).
    if body.len() - used > 3 {
        return Err(format!(
            "{schema}: {} bytes left after the message ({} of {} bytes decoded): the payload is \
             not a {schema}",
            body.len() - used,
            used + 4,
            data.len()
        ));
    }
    Ok(v)
}

/// A header's stamp in ns since the epoch of the log's clock.
pub(super) fn stamp_ns(h: &Header) -> Result<u64, String> {
    let s = &h.stamp;
    if s.sec < 0 || s.nanosec >= 1_000_000_000 {
        return Err(format!(
            "header.stamp {}.{:09} is not a valid non-negative time",
            s.sec, s.nanosec
        ));
    }
    Ok(s.sec as u64 * 1_000_000_000 + u64::from(s.nanosec))
}

pub(super) fn decode(schema: &str, data: &[u8]) -> Result<Decoded, String> {
    match schema {
        "sensor_msgs/msg/Imu" => {
            let m: Imu = cdr(data, schema)?;
            Ok(Decoded::Imu {
                stamp: stamp_ns(&m.header)?,
                v: [
                    m.linear_acceleration.x,
                    m.linear_acceleration.y,
                    m.angular_velocity.z,
                ],
            })
        }
        "geometry_msgs/msg/PointStamped" => {
            let m: PointStamped = cdr(data, schema)?;
            Ok(Decoded::Position {
                stamp: stamp_ns(&m.header)?,
                v: [m.point.x, m.point.y],
                fields: ["point.x", "point.y"],
            })
        }
        "geometry_msgs/msg/PoseStamped" => {
            let m: PoseStamped = cdr(data, schema)?;
            Ok(Decoded::Position {
                stamp: stamp_ns(&m.header)?,
                v: [m.pose.position.x, m.pose.position.y],
                fields: ["pose.position.x", "pose.position.y"],
            })
        }
        "sensor_msgs/msg/NavSatFix" => {
            let m: NavSatFix = cdr(data, schema)?;
            Ok(Decoded::Fix {
                stamp: stamp_ns(&m.header)?,
                fixed: m.status.status >= 0,
                latitude: m.latitude,
                longitude: m.longitude,
            })
        }
        "sensor_msgs/msg/JointState" => {
            let m: JointState = cdr(data, schema)?;
            Ok(Decoded::Joints {
                stamp: stamp_ns(&m.header)?,
                name: m.name,
                position: m.position,
            })
        }
        "std_msgs/msg/Float64" => Ok(Decoded::Float64(cdr::<Float64>(data, schema)?.data)),
        "std_msgs/msg/Float64MultiArray" => {
            Ok(Decoded::Array(cdr::<Float64MultiArray>(data, schema)?.data))
        }
        // Single precision is widened exactly; a bend sensor's reading needs no more.
        "std_msgs/msg/Float32" => Ok(Decoded::Float64(f64::from(
            cdr::<Float32>(data, schema)?.data,
        ))),
        "std_msgs/msg/Float32MultiArray" => Ok(Decoded::Array(
            cdr::<Float32MultiArray>(data, schema)?
                .data
                .into_iter()
                .map(f64::from)
                .collect(),
        )),
        // A channel without a schema (schema id 0) has no type to decode its CDR by; it was
        // named as `wrong message type ""`.
        "" => Err(
            "the channel has no schema (schema id 0), so the message type is unknown: a ROS \
             2 bag names each channel's type in its schema (e.g. std_msgs/msg/Float64)"
                .into(),
        ),
        other => Err(format!(
            "wrong message type {other:?}: REACH reads sensor_msgs/msg/Imu, \
             sensor_msgs/msg/JointState, sensor_msgs/msg/NavSatFix, \
             geometry_msgs/msg/PointStamped, geometry_msgs/msg/PoseStamped, \
             std_msgs/msg/Float64, std_msgs/msg/Float64MultiArray, std_msgs/msg/Float32 and \
             std_msgs/msg/Float32MultiArray"
        )),
    }
}
