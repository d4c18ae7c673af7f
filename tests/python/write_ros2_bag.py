"""Write a ROS 2 bag (MCAP, CDR) from `reach simulate`'s measurements.csv with the independent
writer of the PyPI package `mcap-ros2-support` (tests/mcap_input.rs replays it).

usage: write_ros2_bag.py MEASUREMENTS_CSV OUT_MCAP [--navsatfix LAT LON HEADING_DEG]

Columns imu_K_ax, imu_K_ay, imu_K_wz become sensor_msgs/msg/Imu on /imu_K (header.stamp = t,
linear_acceleration.x/.y and angular_velocity.z); the bend_K columns become one
std_msgs/msg/Float64MultiArray on /bends (entries in column order), gps_x and gps_y a
geometry_msgs/msg/PoseStamped on /gps (header.stamp = t, pose.position.x/.y). Rows with no
sample are left out. Log and publish times are t in ns.

With --navsatfix, the GPS is a GNSS receiver instead: sensor_msgs/msg/NavSatFix on /gps, its
latitude and longitude placed by PyPI `pymap3d` (an implementation of WGS 84 independent of
REACH's) for a fish whose head starts at LAT, LON (degrees, altitude 0) facing HEADING_DEG
(clockwise from north), and 5 ms before each fix a message without one (status -1, latitude
and longitude 0), as a receiver that loses its fix publishes.
"""

import csv
import math
import sys

from mcap_ros2.writer import Writer

SEP = "=" * 80
# The definitions the stamped messages share, in the concatenated form ROS 2 bags carry.
HEADER = f"""MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{SEP}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
QUATERNION = """MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
"""
XYZ = "float64 x\nfloat64 y\nfloat64 z\n"
IMU = f"""std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
{SEP}
{HEADER}{SEP}
{QUATERNION}{SEP}
MSG: geometry_msgs/Vector3
{XYZ}"""
POSE = f"""std_msgs/Header header
geometry_msgs/Pose pose
{SEP}
{HEADER}{SEP}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{SEP}
MSG: geometry_msgs/Point
{XYZ}{SEP}
{QUATERNION}"""
NAVSATFIX = f"""std_msgs/Header header
sensor_msgs/NavSatStatus status
float64 latitude
float64 longitude
float64 altitude
float64[9] position_covariance
uint8 position_covariance_type
{SEP}
{HEADER}{SEP}
MSG: sensor_msgs/NavSatStatus
int8 status
uint16 service
"""
ARRAY = f"""std_msgs/MultiArrayLayout layout
float64[] data
{SEP}
MSG: std_msgs/MultiArrayLayout
std_msgs/MultiArrayDimension[] dim
uint32 data_offset
{SEP}
MSG: std_msgs/MultiArrayDimension
string label
uint32 size
uint32 stride
"""


def fix_message(ns, status, lat, lon):
    return {
        "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "gps"},
        "status": {"status": status, "service": 1},
        "latitude": lat,
        "longitude": lon,
        "altitude": float("nan"),
        "position_covariance": [0.0] * 9,
        "position_covariance_type": 0,
    }


def main(src, dst, origin=None):
    with open(src, newline="") as f:
        rows = list(csv.DictReader(f))
    cols = list(rows[0].keys())
    imus = sorted({c.split("_")[1] for c in cols if c.startswith("imu_")}, key=int)
    bends = [c for c in cols if c.startswith("bend_")]
    with open(dst, "wb") as out:
        w = Writer(out)
        imu_schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU)
        arr_schema = w.register_msgdef("std_msgs/msg/Float64MultiArray", ARRAY)
        pose_schema = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE)
        fix_schema = w.register_msgdef("sensor_msgs/msg/NavSatFix", NAVSATFIX) if origin else None
        written = 0
        for r in rows:
            t = float(r["t"])
            ns = round(t * 1e9)
            for k in imus:
                v = [r[f"imu_{k}_{c}"] for c in ("ax", "ay", "wz")]
                if any(x == "" for x in v):
                    continue
                msg = {
                    "header": {
                        "stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                        "frame_id": f"imu_{k}",
                    },
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                    "orientation_covariance": [-1.0] + [0.0] * 8,
                    "angular_velocity": {"x": 0.0, "y": 0.0, "z": float(v[2])},
                    "angular_velocity_covariance": [0.0] * 9,
                    "linear_acceleration": {"x": float(v[0]), "y": float(v[1]), "z": 0.0},
                    "linear_acceleration_covariance": [0.0] * 9,
                }
                w.write_message(f"/imu_{k}", imu_schema, msg, log_time=ns, publish_time=ns)
                written += 1
            g = [r.get("gps_x", ""), r.get("gps_y", "")]
            if all(x != "" for x in g) and origin:
                import pymap3d

                lat0, lon0, heading = origin
                b = math.radians(heading)
                x, y = float(g[0]), float(g[1])
                # The world frame's +x is the heading (sin b, cos b) in east-north, +y a
                # quarter turn anticlockwise of it.
                east = x * math.sin(b) - y * math.cos(b)
                north = x * math.cos(b) + y * math.sin(b)
                lat, lon, _ = pymap3d.enu2geodetic(east, north, 0.0, lat0, lon0, 0.0)
                lost = ns - 5_000_000
                w.write_message("/gps", fix_schema, fix_message(lost, -1, 0.0, 0.0), log_time=lost, publish_time=lost)
                w.write_message("/gps", fix_schema, fix_message(ns, 0, float(lat), float(lon)), log_time=ns, publish_time=ns)
                written += 2
            elif all(x != "" for x in g):
                msg = {
                    "header": {
                        "stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                        "frame_id": "world",
                    },
                    "pose": {
                        "position": {"x": float(g[0]), "y": float(g[1]), "z": 0.0},
                        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                    },
                }
                w.write_message("/gps", pose_schema, msg, log_time=ns, publish_time=ns)
                written += 1
            b = [r[c] for c in bends]
            if bends and all(x != "" for x in b):
                msg = {
                    "layout": {"dim": [], "data_offset": 0},
                    "data": [float(x) for x in b],
                }
                w.write_message("/bends", arr_schema, msg, log_time=ns, publish_time=ns)
                written += 1
        w.finish()
    print(f"wrote {written} messages")


if __name__ == "__main__":
    if len(sys.argv) == 7 and sys.argv[3] == "--navsatfix":
        main(sys.argv[1], sys.argv[2], tuple(float(v) for v in sys.argv[4:7]))
    elif len(sys.argv) == 3:
        main(sys.argv[1], sys.argv[2])
    else:
        sys.exit(__doc__)
