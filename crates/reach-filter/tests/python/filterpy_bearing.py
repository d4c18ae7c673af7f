"""filterpy's range-bearing UKF (examples/bearing_filterpy.py) on measurements read from stdin,
one "range bearing" line per step; prints, per step, x (4 values), P (16, row-major) and the
NIS on one line. The argument picks the points: `merwe` (alpha 1, beta 2, kappa 0, the
default) or `julier` (kappa 1). Run by tests/filterpy.rs, which feeds the same measurements to reach-filter
with `reuse_predicted_points` and compares. Needs filterpy (`pip install filterpy`)."""
import sys

import numpy as np
from filterpy.kalman import JulierSigmaPoints, MerweScaledSigmaPoints, UnscentedKalmanFilter


def fx(x, dt):
    return np.array([x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]])


def hx(x):
    return np.array([np.hypot(x[0], x[1]), np.arctan2(x[1], x[0])])


def normalize(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def residual_z(a, b):
    y = a - b
    y[1] = normalize(y[1])
    return y


def z_mean(sigmas, wm):
    z = np.zeros(2)
    z[0] = np.sum(sigmas[:, 0] * wm)
    z[1] = np.arctan2(np.sum(np.sin(sigmas[:, 1]) * wm), np.sum(np.cos(sigmas[:, 1]) * wm))
    return z


if sys.argv[1:] == ["julier"]:
    points = JulierSigmaPoints(4, kappa=1.0)
else:
    points = MerweScaledSigmaPoints(4, alpha=1.0, beta=2.0, kappa=0.0)
ukf = UnscentedKalmanFilter(dim_x=4, dim_z=2, dt=1.0, hx=hx, fx=fx, points=points,
                            residual_z=residual_z, z_mean_fn=z_mean)
ukf.x = np.array([-100.0, 15.0, 0.5, -1.0])
ukf.P = np.diag([10.0, 10.0, 1.0, 1.0])
ukf.Q = np.eye(4) * 0.01
ukf.R = np.diag([0.25, 1e-4])
for line in sys.stdin:
    if not line.strip():
        continue
    z = np.array([float(v) for v in line.split()])
    ukf.predict()
    ukf.update(z)
    nis = ukf.y @ ukf.SI @ ukf.y
    print(" ".join(repr(float(v)) for v in [*ukf.x, *ukf.P.ravel(), nis]))
