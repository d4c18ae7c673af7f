"""Independent evaluation of the specification's equations of motion (model.md sections 2.2-2.4,
3 and 6) on one state of `paper-sim-5` at one element per segment, elastic (no structural
damping), for `crates/assrsim/tests/spec_reference.rs`.

Written from the specification's formulas only (no code shared with assrsim): co-rotational
element forces, lumped mass with the 2x2 added-mass block, Morison drag and friction at two
Gauss points, Lighthill slice and tail terms, actuator moments +u at the tail-side node and -u
at the head-side node, and the gait law. Prints the generalized accelerations M^-1 F for each
hydrodynamic switch set, then the IMU and bend outputs, as Rust literals.

    python3 crates/assrsim/tests/python/spec_forces.py
"""
import numpy as np

RHO, RHO_W, E, D, L_SEG, N_ACT = 1000.0, 1000.0, 1e6, 0.1, 0.2, 5
CD, CF, CA = 1.0, 0.01, 1.0
A = np.pi * D**2 / 4
I = np.pi * D**4 / 64
EA, EI = E * A, E * I
H = D  # projected height of a circle
P = np.pi * D  # wetted perimeter
MA = CA * RHO_W * np.pi * (H / 2) ** 2  # added mass per length
NN = N_ACT + 1
L0 = L_SEG


def state():
    i = np.arange(NN, dtype=float)
    x = -0.2 * i + 0.001 * np.sin(1.3 * i + 0.2)
    y = 0.05 * np.sin(2.1 * i + 0.4)
    th = np.pi + 0.3 * np.sin(1.7 * i + 0.9) + 0.2
    vx = 0.3 + 0.2 * np.cos(1.1 * i)
    vy = 0.4 * np.sin(0.9 * i + 1.0)
    om = 1.5 * np.cos(1.9 * i + 0.3)
    return x, y, th, vx, vy, om


def torques(t, health):
    amp = 7.36
    omega = 2 * np.pi
    c_a, c_w, c_o, ramp_s = 1.0, 1.0, 0.3, 0.5
    ramp = min(t / ramp_s, 1.0)
    u = []
    for k in range(N_ACT):
        phi = -k * 2 * np.pi / N_ACT
        u.append(health[k] * (c_a * amp * np.sin(c_w * omega * t + phi) * ramp + c_o * (-amp)))
    return np.array(u)


def accel(sw, t, health):
    x, y, th, vx, vy, om = state()
    F = np.zeros((NN, 3))
    m = np.zeros(NN)
    J = np.zeros(NN)
    ma = np.zeros(NN)
    for e in range(N_ACT):
        a, b = e, e + 1
        for nd in (a, b):
            m[nd] += RHO * A * L0 / 2
            J[nd] += RHO * I * L0 / 2
            if sw["added_mass"]:
                ma[nd] += MA * L0 / 2
        dx, dy = x[b] - x[a], y[b] - y[a]
        l = np.hypot(dx, dy)
        c, s = dx / l, dy / l
        u = (l * l - L0 * L0) / (l + L0)
        tba = np.arctan2(np.sin(th[a]) * c - np.cos(th[a]) * s, np.cos(th[a]) * c + np.sin(th[a]) * s)
        tbb = np.arctan2(np.sin(th[b]) * c - np.cos(th[b]) * s, np.cos(th[b]) * c + np.sin(th[b]) * s)
        N = EA * u / L0
        Ma = 2 * EI / L0 * (2 * tba + tbb)
        Mb = 2 * EI / L0 * (tba + 2 * tbb)
        S = (Ma + Mb) / l
        F[a] -= [-c * N - s * S, -s * N + c * S, Ma]
        F[b] -= [c * N + s * S, s * N - c * S, Mb]
        tau = np.array([c, s])
        nrm = np.array([-s, c])
        bdot = (c * (vy[b] - vy[a]) - s * (vx[b] - vx[a])) / l
        for xi in (0.5 - 1 / (2 * np.sqrt(3)), 0.5 + 1 / (2 * np.sqrt(3))):
            vg = (1 - xi) * np.array([vx[a], vy[a]]) + xi * np.array([vx[b], vy[b]])
            vt, vn = vg @ tau, vg @ nrm
            f = np.zeros(2)
            if sw["drag_tangential"]:
                f -= (L0 / 2) * 0.5 * RHO_W * CF * P * abs(vt) * vt * tau
            if sw["drag_normal"]:
                f -= (L0 / 2) * 0.5 * RHO_W * CD * H * abs(vn) * vn * nrm
            if sw["lighthill_slice"]:
                f += (L0 / 2) * MA * bdot * (vt * nrm + vn * tau)
            F[a, :2] += (1 - xi) * f
            F[b, :2] += xi * f
    u = torques(t, health)
    for k in range(N_ACT):
        F[k + 1, 2] += u[k]  # tail-side node
        F[k, 2] -= u[k]  # head-side node
    if sw["lighthill_tail"]:
        nt = NN - 1
        tf = -np.array([np.cos(th[nt]), np.sin(th[nt])])
        n = np.array([-np.sin(th[nt]), np.cos(th[nt])])
        v = np.array([vx[nt], vy[nt]])
        uT, wT = v @ tf, v @ n
        F[nt, :2] += MA * (0.5 * wT**2 * tf - uT * wT * n)
    acc = np.zeros((NN, 3))
    for i in range(NN):
        n = np.array([-np.sin(th[i]), np.cos(th[i])])
        M = m[i] * np.eye(2) + ma[i] * np.outer(n, n)
        acc[i, :2] = np.linalg.solve(M, F[i, :2])
        acc[i, 2] = F[i, 2] / J[i]
    return acc


def imu(acc, k):
    # docs/design/model.md: IMU k at the actuator's arc-length midpoint (here the middle of its
    # one element), a_x along the body towards the head, a_y to the fish's left, w_z = dtheta/dt.
    x, y, th, vx, vy, om = state()
    a, b = k - 1, k
    ax, ay = 0.5 * (acc[a, :2] + acc[b, :2])
    dth = np.arctan2(np.sin(th[b] - th[a]), np.cos(th[b] - th[a]))
    t = th[a] + 0.5 * dth
    ex = -np.array([np.cos(t), np.sin(t)])
    ey = np.array([-ex[1], ex[0]])
    return [ex @ [ax, ay], ey @ [ax, ay], 0.5 * (om[a] + om[b])], dth


KEYS = ["drag_normal", "drag_tangential", "added_mass", "lighthill_slice", "lighthill_tail"]
T, HEALTH = 0.8, [1.0, 0.5, 1.0, 0.0, 1.2]
cases = [("off", {k: False for k in KEYS})]
cases += [(k, {j: j == k for j in KEYS}) for k in KEYS]
cases += [("full", {k: True for k in KEYS})]
for name, sw in cases:
    acc = accel(sw, T, HEALTH)
    print(f"// {name}")
    print("[" + ", ".join(repr(float(v)) for v in acc.ravel()) + "],")
acc = accel(cases[-1][1], T, HEALTH)
out, bend = imu(acc, 3)
print("imu_3:", ", ".join(repr(float(v)) for v in out), " bend_3:", repr(float(bend)))
