# The filterpy 2.0 original of examples/bearing.rs. Its filter (make_ukf) is imported by
# tests/python/filterpy_bearing.py, which tests/filterpy.rs compares reach-filter with.
import numpy as np
from filterpy.kalman import UnscentedKalmanFilter, MerweScaledSigmaPoints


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


def z_mean(sigmas, Wm):
    z = np.zeros(2)
    z[0] = np.sum(sigmas[:, 0] * Wm)
    z[1] = np.arctan2(np.sum(np.sin(sigmas[:, 1]) * Wm), np.sum(np.cos(sigmas[:, 1]) * Wm))
    return z


def make_ukf(points=None):
    points = points or MerweScaledSigmaPoints(4, alpha=1.0, beta=2.0, kappa=0.0)
    ukf = UnscentedKalmanFilter(dim_x=4, dim_z=2, dt=1.0, hx=hx, fx=fx, points=points,
                                residual_z=residual_z, z_mean_fn=z_mean)
    ukf.x = np.array([-100.0, 15.0, 0.5, -1.0])
    ukf.P = np.diag([10.0, 10.0, 1.0, 1.0])
    ukf.Q = np.eye(4) * 0.01
    ukf.R = np.diag([0.25, 1e-4])
    return ukf


if __name__ == "__main__":
    ukf = make_ukf()
    rng = np.random.default_rng(1)
    truth = ukf.x.copy()
    for k in range(30):
        truth = np.array([truth[0] + truth[2], truth[1] + truth[3], truth[2], truth[3]])
        n = rng.standard_normal(2)
        z = np.array([np.hypot(truth[0], truth[1]) + 0.5 * n[0], np.arctan2(truth[1], truth[0]) + 0.01 * n[1]])
        ukf.predict()
        ukf.update(np.array([z[0], normalize(z[1])]))
        print(f"{k:2} bearing {z[1]:+.3f} est ({ukf.x[0]:8.2f}, {ukf.x[1]:6.2f}) nis {ukf.y @ ukf.SI @ ukf.y:5.2f}")
