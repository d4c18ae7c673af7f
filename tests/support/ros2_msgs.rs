//! ROS 2 messages as REACH reads them from bags (`sensor_msgs/msg/Imu`,
//! `sensor_msgs/msg/JointState`, `sensor_msgs/msg/NavSatFix`, `geometry_msgs/msg/PointStamped`, `std_msgs/msg/Float64`,
//! `std_msgs/msg/Float64MultiArray` and their Float32 forms), serialisable with `cdr-encoding`, for the tests and the
//! MCAP fuzz target that write bags (shared by `#[path]`).
#![allow(dead_code)]

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`.
#[derive(Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

impl Header {
    /// A header stamped `stamp_ns` (ns since the log clock's epoch).
    pub fn at(stamp_ns: u64, frame_id: &str) -> Header {
        Header {
            stamp: Time {
                sec: (stamp_ns / 1_000_000_000) as i32,
                nanosec: (stamp_ns % 1_000_000_000) as u32,
            },
            frame_id: frame_id.into(),
        }
    }
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Serialize)]
pub struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Serialize)]
pub struct Quat {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// `sensor_msgs/msg/Imu`.
#[derive(Serialize)]
pub struct Imu {
    pub header: Header,
    pub orientation: Quat,
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: V3,
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: V3,
    pub linear_acceleration_covariance: [f64; 9],
}

impl Imu {
    /// An IMU sample at `stamp_ns` reading (ax, ay) m/s² and wz rad/s (the rest at rest).
    pub fn planar(stamp_ns: u64, ax: f64, ay: f64, wz: f64) -> Imu {
        Imu {
            header: Header::at(stamp_ns, "imu"),
            orientation: Quat {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
            orientation_covariance: [0.0; 9],
            angular_velocity: V3 {
                x: 0.0,
                y: 0.0,
                z: wz,
            },
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: V3 {
                x: ax,
                y: ay,
                z: 9.81,
            },
            linear_acceleration_covariance: [0.0; 9],
        }
    }
}

/// `geometry_msgs/msg/PointStamped`.
#[derive(Serialize)]
pub struct PointStamped {
    pub header: Header,
    pub point: V3,
}

impl PointStamped {
    /// A position fix (x, y) m at `stamp_ns`, in the world frame.
    pub fn planar(stamp_ns: u64, x: f64, y: f64) -> PointStamped {
        PointStamped {
            header: Header::at(stamp_ns, "world"),
            point: V3 { x, y, z: 0.0 },
        }
    }
}

/// `sensor_msgs/msg/NavSatStatus`.
#[derive(Serialize, Deserialize)]
pub struct NavSatStatus {
    pub status: i8,
    pub service: u16,
}

/// `sensor_msgs/msg/NavSatFix` (also read back, from the bags PyPI `mcap-ros2-support` writes).
#[derive(Serialize, Deserialize)]
pub struct NavSatFix {
    pub header: Header,
    pub status: NavSatStatus,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    pub position_covariance_type: u8,
}

impl NavSatFix {
    /// A GNSS fix (degrees) at `stamp_ns` with receiver status `status` (-1: no fix), altitude
    /// and covariance unknown.
    pub fn at(stamp_ns: u64, status: i8, latitude: f64, longitude: f64) -> NavSatFix {
        NavSatFix {
            header: Header::at(stamp_ns, "gps"),
            status: NavSatStatus { status, service: 1 },
            latitude,
            longitude,
            altitude: f64::NAN,
            position_covariance: [0.0; 9],
            position_covariance_type: 0,
        }
    }
}

/// `sensor_msgs/msg/JointState`.
#[derive(Serialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

impl JointState {
    /// Joint angles (rad) at `stamp_ns`, named `joint_1`, `joint_2`, ..., with no velocity or
    /// effort (ROS leaves those empty when a driver has none).
    pub fn angles(stamp_ns: u64, position: Vec<f64>) -> JointState {
        JointState {
            header: Header::at(stamp_ns, ""),
            name: (1..=position.len()).map(|k| format!("joint_{k}")).collect(),
            position,
            velocity: vec![],
            effort: vec![],
        }
    }
}

/// `std_msgs/msg/Float64`.
#[derive(Serialize)]
pub struct Float64 {
    pub data: f64,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Serialize)]
pub struct Dim {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

/// `std_msgs/msg/Float64MultiArray` (its layout flattened: `dim`, `data_offset`, then `data`).
#[derive(Serialize)]
pub struct MultiArray {
    pub dim: Vec<Dim>,
    pub data_offset: u32,
    pub data: Vec<f64>,
}

/// `std_msgs/msg/Float32`.
#[derive(Serialize)]
pub struct Float32 {
    pub data: f32,
}

/// `std_msgs/msg/Float32MultiArray` (layout flattened as in [`MultiArray`]).
#[derive(Serialize)]
pub struct MultiArray32 {
    pub dim: Vec<Dim>,
    pub data_offset: u32,
    pub data: Vec<f32>,
}

/// A message as a bag stores it: the 4-byte CDR encapsulation header (little- or big-endian
/// plain CDR), then the body.
pub fn cdr<T: Serialize>(m: &T, little: bool) -> Vec<u8> {
    let (head, body) = if little {
        (
            [0u8, 1, 0, 0],
            cdr_encoding::to_vec::<_, byteorder::LittleEndian>(m),
        )
    } else {
        (
            [0u8, 0, 0, 0],
            cdr_encoding::to_vec::<_, byteorder::BigEndian>(m),
        )
    };
    let mut out = head.to_vec();
    out.extend(body.expect("plain structs serialise"));
    out
}
