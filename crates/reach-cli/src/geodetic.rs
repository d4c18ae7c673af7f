//! GNSS fixes (latitude, longitude) in the fish's world frame: the `[log] gps_origin` of a
//! scenario, and the WGS 84 conversion that places a `sensor_msgs/msg/NavSatFix` there.
//!
//! The world frame (`docs/design/model.md`) has the head at the origin at t = 0 and the fish
//! facing +x, with +y to its left. A fix is taken to the local east-north-up frame at the
//! origin (geodetic → ECEF → ENU, exact on the WGS 84 ellipsoid, no flat-earth
//! approximation), and east-north is turned so that the heading at t = 0 is +x. The way back
//! ([`GpsOrigin::geodetic`], for the `foxglove.LocationFix` topics of `run.mcap`) inverts that
//! map by Newton's iteration.

use serde::{Deserialize, Serialize};

/// WGS 84 semi-major axis. Units: m.
const WGS84_A: f64 = 6_378_137.0;
/// WGS 84 flattening. Units: 1.
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// Where and which way the fish starts, for GNSS fixes (`[log] gps_origin`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GpsOrigin {
    /// Latitude of the head at t = 0 (WGS 84). Units: degrees, -90..=90.
    pub latitude: f64,
    /// Longitude of the head at t = 0 (WGS 84). Units: degrees, -180..=180.
    pub longitude: f64,
    /// Ellipsoidal height of the water surface. Units: m. Default 0; an error in it scales the
    /// distances from the origin by 1 + error / 6.4e6 m, so it moves a fix 100 m out by about
    /// 1.6e-5 m per metre of error.
    #[serde(default)]
    pub altitude: f64,
    /// The fish's heading at t = 0, clockwise from true north (90 = facing east). Units:
    /// degrees, -360..=360.
    pub heading_deg: f64,
}

impl GpsOrigin {
    /// Why the origin cannot be used, naming the key (`None` when it can).
    pub fn problem(&self) -> Option<String> {
        let check = |key: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            (!(v.is_finite() && (lo..=hi).contains(&v))).then(|| {
                format!(
                    "[log] gps_origin.{key} = {}: must be a number of {unit} from {lo} to {hi}",
                    reach::error::Num(v)
                )
            })
        };
        check("latitude", self.latitude, -90.0, 90.0, "degrees")
            .or_else(|| check("longitude", self.longitude, -180.0, 180.0, "degrees"))
            // From the deepest ocean trench to above any lake.
            .or_else(|| check("altitude", self.altitude, -11_000.0, 10_000.0, "m"))
            .or_else(|| check("heading_deg", self.heading_deg, -360.0, 360.0, "degrees"))
    }

    /// A fix at `latitude`, `longitude` (degrees) in the world frame, `[x, y]` (m). The fix's
    /// altitude is not used: the fish swims in the plane of the water surface, and a
    /// receiver's altitude (often NaN, or metres off) would move a fix 100 m from the origin by
    /// at most some 1.6e-5 m per metre of error.
    pub fn world(&self, latitude: f64, longitude: f64) -> [f64; 2] {
        let (lat0, lon0) = (self.latitude.to_radians(), self.longitude.to_radians());
        let p0 = ecef(lat0, lon0, self.altitude);
        let p = ecef(latitude.to_radians(), longitude.to_radians(), self.altitude);
        let d = [p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]];
        let (sl, cl) = lon0.sin_cos();
        let (sp, cp) = lat0.sin_cos();
        let east = -sl * d[0] + cl * d[1];
        let north = -sp * cl * d[0] - sp * sl * d[1] + cp * d[2];
        // +x along the heading (sin b, cos b) in east-north; +y a quarter turn anticlockwise.
        let (sb, cb) = self.heading_deg.to_radians().sin_cos();
        [east * sb + north * cb, -east * cb + north * sb]
    }

    /// A world-frame position covariance `[xx, xy, yy]` (m^2) as the row-major 3 x 3
    /// east-north-up covariance of a `NavSatFix` or `foxglove.LocationFix`: east-north is the
    /// world frame turned by the heading ([`world`](Self::world)), `C_en = A C A^T` with
    /// `A = [[sin b, -cos b], [cos b, sin b]]`. Up is not estimated (the fish swims in the
    /// plane of the surface, at the origin's altitude), so its row and column are 0.
    pub fn enu_covariance(&self, c: [f64; 3]) -> [f64; 9] {
        let (sb, cb) = self.heading_deg.to_radians().sin_cos();
        let a = [[sb, -cb], [cb, sb]];
        let m = [[c[0], c[1]], [c[1], c[2]]];
        let mut en = [[0.0; 2]; 2];
        for (i, row) in en.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                for k in 0..2 {
                    for l in 0..2 {
                        *v += a[i][k] * m[k][l] * a[j][l];
                    }
                }
            }
        }
        // One off-diagonal for both: the two sums round differently.
        [
            en[0][0], en[0][1], 0.0, en[0][1], en[1][1], 0.0, 0.0, 0.0, 0.0,
        ]
    }

    /// The latitude and longitude (degrees) whose fix [`world`](Self::world) puts at `xy`
    /// (m), at the origin's altitude. Newton's iteration on `world`, started from the
    /// meridian and parallel radii at the origin. It stops when `world` of the result is within
    /// 1e-8 m of `xy`: ten times the rounding of `world` itself, whose ECEF coordinates of
    /// 6.4e6 m carry about 1e-9 m each (within the GPS's 10 km that takes two or three steps).
    pub fn geodetic(&self, xy: [f64; 2]) -> [f64; 2] {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let lat0 = self.latitude.to_radians();
        let s2 = lat0.sin().powi(2);
        // Metres per degree north and east at the origin.
        let m = (WGS84_A * (1.0 - e2) / (1.0 - e2 * s2).powf(1.5)).to_radians();
        let n = (WGS84_A / (1.0 - e2 * s2).sqrt() * lat0.cos()).to_radians();
        let (sb, cb) = self.heading_deg.to_radians().sin_cos();
        // The world offset (m) as east and north (m), then as degrees.
        let to_deg = |d: [f64; 2]| {
            let (east, north) = (d[0] * sb - d[1] * cb, d[0] * cb + d[1] * sb);
            [north / m, east / n.max(f64::MIN_POSITIVE)]
        };
        let mut ll = {
            let d = to_deg(xy);
            [self.latitude + d[0], self.longitude + d[1]]
        };
        for _ in 0..8 {
            let at = self.world(ll[0], ll[1]);
            let miss = [xy[0] - at[0], xy[1] - at[1]];
            if miss[0].hypot(miss[1]) < 1e-8 {
                break;
            }
            let d = to_deg(miss);
            ll = [ll[0] + d[0], ll[1] + d[1]];
        }
        ll
    }
}

/// Geodetic (rad, rad, m) → Earth-centred, Earth-fixed (m), on WGS 84.
fn ecef(lat: f64, lon: f64, h: f64) -> [f64; 3] {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let (sp, cp) = lat.sin_cos();
    let (sl, cl) = lon.sin_cos();
    let n = WGS84_A / (1.0 - e2 * sp * sp).sqrt();
    [
        (n + h) * cp * cl,
        (n + h) * cp * sl,
        (n * (1.0 - e2) + h) * sp,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn origin(heading_deg: f64) -> GpsOrigin {
        GpsOrigin {
            latitude: 32.8801,
            longitude: -117.2340,
            altitude: 0.0,
            heading_deg,
        }
    }

    /// The origin maps to (0, 0); a fix north of it lies along +x for a fish facing north and
    /// along -y (to its right) for one facing west; one east of it, to the right of a fish
    /// facing north. The distances agree with the meridian and parallel arc lengths of WGS 84
    /// (M = a(1-e²)/(1-e² sin²φ)^1.5, N cos φ) to 1e-6 relative over 1e-4 degrees.
    #[test]
    fn fixes_land_where_the_heading_puts_them() {
        let o = origin(0.0);
        let [x, y] = o.world(o.latitude, o.longitude);
        assert!(x.abs() < 1e-9 && y.abs() < 1e-9, "{x} {y}");
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let s2 = o.latitude.to_radians().sin().powi(2);
        let m = WGS84_A * (1.0 - e2) / (1.0 - e2 * s2).powf(1.5);
        let n = WGS84_A / (1.0 - e2 * s2).sqrt() * o.latitude.to_radians().cos();
        let step = 1e-4_f64;
        let (north, east) = (m * step.to_radians(), n * step.to_radians());
        let [x, y] = o.world(o.latitude + step, o.longitude);
        assert!(
            (x - north).abs() < 1e-6 * north && y.abs() < 1e-6 * north,
            "{x} {y}"
        );
        let [x, y] = o.world(o.latitude, o.longitude + step);
        assert!(
            x.abs() < 1e-3 * east && (y + east).abs() < 1e-6 * east,
            "{x} {y}"
        );
        let [x, y] = origin(270.0).world(o.latitude + step, o.longitude);
        assert!(
            x.abs() < 1e-6 * north && (y + north).abs() < 1e-6 * north,
            "{x} {y}"
        );
    }

    /// `geodetic` inverts `world`: points out to the GPS's 10 km, in every direction, for
    /// origins at the equator, at 60° S facing west and at 80° N, come back to within 1e-8 m
    /// (`world`'s own rounding is about 1e-9 m).
    /// The covariance turns with the heading: facing east (90) the world's x is east, facing
    /// north (0) it is north; at any heading the turn keeps the variance along every direction
    /// (so the trace and the determinant).
    #[test]
    fn a_covariance_turns_with_the_heading_into_east_north() {
        let c = [4.0, 0.0, 1.0];
        let close = |a: [f64; 9], b: [f64; 9]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12);
        let east = origin(90.0).enu_covariance(c);
        assert!(
            close(east, [4.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
            "{east:?}"
        );
        let north = origin(0.0).enu_covariance(c);
        assert!(
            close(north, [1.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0]),
            "{north:?}"
        );
        let c = [3.0, 0.7, 2.0];
        let o = origin(-37.0);
        let k = o.enu_covariance(c);
        assert_eq!(k[1], k[3], "symmetric");
        assert!((k[0] + k[4] - 5.0).abs() < 1e-12);
        assert!((k[0] * k[4] - k[1] * k[3] - (6.0 - 0.49)).abs() < 1e-12);
        // The variance along the world's x is the variance along its east-north image.
        let (sb, cb) = (-37.0f64).to_radians().sin_cos();
        let u = [sb, cb];
        let along = u[0] * (k[0] * u[0] + k[1] * u[1]) + u[1] * (k[3] * u[0] + k[4] * u[1]);
        assert!((along - 3.0).abs() < 1e-12, "{along}");
    }

    #[test]
    fn geodetic_inverts_world() {
        for (lat, lon, heading) in [(0.0, 10.0, 0.0), (-60.0, 170.0, 270.0), (80.0, -5.0, 33.0)] {
            let o = GpsOrigin {
                latitude: lat,
                longitude: lon,
                altitude: 12.0,
                heading_deg: heading,
            };
            for k in 0..16 {
                let a = k as f64 * std::f64::consts::PI / 8.0;
                for r in [0.0, 0.5, 100.0, 1e4] {
                    let xy = [r * a.cos(), r * a.sin()];
                    let [la, lo] = o.geodetic(xy);
                    let back = o.world(la, lo);
                    let d = (back[0] - xy[0]).hypot(back[1] - xy[1]);
                    assert!(
                        d < 1e-8,
                        "{lat} {lon} {heading}: {xy:?} -> {back:?} ({d} m)"
                    );
                }
            }
        }
    }

    /// The altitude's documented effect: 1000 m of error moves a fix 100 m north of the origin
    /// by 100 m × 1000 m / (the radius of curvature there, some 6.35e6 m), 1.6e-2 m.
    #[test]
    fn an_altitude_error_scales_the_distances_by_the_radius() {
        let (low, mut high) = (origin(0.0), origin(0.0));
        high.altitude = 1000.0;
        let step = 100.0 / 110_900.0;
        let (a, b) = (
            low.world(low.latitude + step, low.longitude),
            high.world(high.latitude + step, high.longitude),
        );
        let moved = b[0] - a[0];
        assert!((a[0] - 100.0).abs() < 0.1, "{a:?}");
        assert!((moved - 1.6e-2).abs() < 0.1e-2, "moved {moved} m");
    }

    #[test]
    fn an_origin_off_the_globe_is_refused_naming_the_key() {
        let mut o = origin(10.0);
        assert_eq!(o.problem(), None);
        o.latitude = 117.2;
        assert!(o.problem().unwrap().contains("gps_origin.latitude = 117.2"));
        o = origin(f64::NAN);
        assert!(o.problem().unwrap().contains("gps_origin.heading_deg"));
    }
}
