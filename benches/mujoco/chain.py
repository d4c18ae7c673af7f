"""The dry paper-sim-5 rod of `assrsim`'s `dry_rod` example, as a MuJoCo planar hinge chain.

Reads the rod and gait that `dry_rod` printed (JSON on stdin) and builds a chain of N rigid
links (N = the JSON's element count unless argv[1] says otherwise). Prints one JSON line with
  * the chain's first three free-free bending frequencies (exact generalized eigenproblem of
    MuJoCo's own mass matrix, `mj_fullM` at rest, and the hinge stiffness matrix), their errors
    against assrsim's continuum limit and against the chain's own N -> infinity limit;
  * the cost of a 30 s run with the gait (wall and on-CPU, best of 3 measurements of >= 1 s
    wall each): `Euler` at 0.6 of its bisected stability limit; `discrete` at dt = 10 ms and at
    the largest step whose stepped modes 1-3 are within 0.2 % of assrsim's limit (only where
    the chain's own modes are); `implicitfast` at 10 ms, and at 0.6 of its limit if 10 ms
    diverges;
  * for each stable run, the frequencies and damping ratios of modes 1-3 as stepped: the
    eigenvalues of MuJoCo's own linearized step at that dt (`mjd_transitionFD` at rest), with a
    log decrement of a free mode-1 vibration as a check.

The mapping from assrsim's FEM (docs/design/model.md sections 2.2-2.4) to the chain
-----------------------------------------------------------------------------------------
Element e of length l = L/N (nodes e, e+1) becomes link e: a rigid body of the same length.
  * Mass: m = rho A l at the link's midpoint (the FEM lumps rho A l / 2 on each node).
  * Rotary inertia about z at the midpoint: J = rho I l + m l^2 / 12. The first term is the
    sections' rotary inertia (the FEM's rho I l / 2 per node, I = pi r^4 / 4 the in-plane
    second moment); the second is the link's own mass spread along its length, which the FEM
    carries in its nodes' translations. (This is also exactly the inertia of a solid cylinder of
    radius r and length l about a transverse axis, m (3 r^2 + l^2) / 12.)
  * Hinges: one about z at each interior node (N - 1 of them); node 0 (head) and node N (tail)
    are free ends. The root link carries slide x, slide y and hinge z, so the chain is a free
    planar body: 3 rigid modes and N - 1 elastic ones, free-free. No gravity, no contact.
  * Hinge stiffness k = E I / l. The FEM element's bending energy is
    (2EI/l)(ta^2 + ta tb + tb^2); at a uniform curvature kappa (ta = -kappa l/2, tb = kappa l/2)
    that is EI kappa^2 l / 2, the continuum's. A hinge carrying the curvature of one element
    length has angle q = kappa l and energy k q^2 / 2 = k kappa^2 l^2 / 2, so k = EI / l. The
    N - 1 hinges cover the interior; the half links at the free ends carry no bending, where the
    continuum's moment vanishes.
  * Structural damping: hinge damping b = beta k (beta = the JSON's structural_damping_s),
    the FEM's Kelvin-Voigt beta K, in the runs with the gait. The eigenproblem and the
    numerical-damping measurement leave it out (it gives mode 1 a ratio beta w1 / 2 = 8.7e-4).
  * Actuation: the FEM applies -u_k on node a_k's rotation and +u_k on node b_k's. A node's
    rotation in the chain is the mean of its two links' angles (an end node: its one link), so
    by virtual work the node's moment goes half to each adjacent link. In hinge coordinates this
    is one fixed tendon per actuator, length = sum_j c_j q_j with c_j = 1 on the hinges inside
    the segment and 1/2 on the two hinges at its end nodes (none at a free end), driven by a
    `motor` actuator with ctrl = u_k. The tendon's length is then exactly the FEM's bend
    beta_k = theta_b - theta_a, so the bends at 30 s compare directly with dry_rod's.
    (rod.py's couple, +u on the segment's first element and -u on its last, is the same
    couple; here the boundary links share it as the FEM's shared nodes do.)
The chain's continuum limit is the Rayleigh beam (Euler-Bernoulli with rotary inertia), the
same as the FEM's, so assrsim's limit (2.77250, 7.50811, 14.39396 Hz) is the reference.

The gait: u_k(t) = c_a A_k sin(omega t + phi_k) ramp(t) + c_o tau_offset_k, ramp = min(t/ramp_s,
1), the JSON's gait (docs/design/model.md section 6). It is precomputed at the step times and
fed to `mujoco.rollout` (MuJoCo's C loop), in chunks of 1 s, so no Python runs per step; the
control array is built before the clock starts.
"""

import importlib.metadata
import json
import math
import sys
import time

import mujoco
import mujoco.rollout
import numpy as np
import scipy.linalg

ASSRSIM_LIMIT_HZ = (2.77250, 7.50811, 14.39396)
SAFETY = 0.6  # assrsim's safety factor on its explicit stability limit
DISCRETE_DT = 0.01


def segment_hinge_coefs(n_links, n_segments):
    """c[k, j]: the weight of hinge j (at node j + 1) in actuator k's bend."""
    per = n_links // n_segments
    assert per * n_segments == n_links, "links must divide evenly into segments"
    c = np.zeros((n_segments, n_links - 1))
    for k in range(n_segments):
        a, b = k * per, (k + 1) * per  # end nodes of segment k
        for node in range(a, b + 1):
            if node == 0 or node == n_links:
                continue  # a free end: no hinge there
            c[k, node - 1] = 1.0 if a < node < b else 0.5
    return c


def mjcf(rod, n_links, integrator, dt, damping=True):
    L, r, rho, E = rod["length_m"], rod["radius_m"], rod["density_kg_m3"], rod["youngs_modulus_pa"]
    l = L / n_links
    A, I = math.pi * r * r, math.pi * r**4 / 4.0
    m = rho * A * l
    izz = rho * I * l + m * l * l / 12.0
    ixx = rho * 2.0 * I * l  # polar; irrelevant in the plane, but MuJoCo wants it positive
    k = E * I / l
    b = rod["structural_damping_s"] * k if damping else 0.0
    lines = [
        '<mujoco model="dry-rod-chain">',
        f'  <option timestep="{dt!r}" integrator="{integrator}" gravity="0 0 0">',
        '    <flag contact="disable" autoreset="disable"/>',
        '  </option>',
        '  <worldbody>',
    ]
    indent = "    "
    for e in range(n_links):
        pos = "0 0 0" if e == 0 else f"{l!r} 0 0"
        lines.append(f'{indent}<body name="link{e}" pos="{pos}">')
        if e == 0:
            lines.append(f'{indent}  <joint name="root_x" type="slide" axis="1 0 0"/>')
            lines.append(f'{indent}  <joint name="root_y" type="slide" axis="0 1 0"/>')
            lines.append(f'{indent}  <joint name="root_z" type="hinge" axis="0 0 1"/>')
        else:
            lines.append(
                f'{indent}  <joint name="h{e}" type="hinge" axis="0 0 1" stiffness="{k!r}" '
                f'springref="0" damping="{b!r}"/>'
            )
        lines.append(
            f'{indent}  <inertial pos="{l / 2!r} 0 0" mass="{m!r}" '
            f'diaginertia="{ixx!r} {izz!r} {izz!r}"/>'
        )
        lines.append(
            f'{indent}  <geom type="capsule" fromto="0 0 0 {l!r} 0 0" size="{r!r}" '
            f'contype="0" conaffinity="0" mass="0"/>'
        )
        indent += "  "
    for e in reversed(range(n_links)):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines.append("  </worldbody>")
    n_seg = len(rod["gait"]["amplitude"])
    c = segment_hinge_coefs(n_links, n_seg)
    lines.append("  <tendon>")
    for kk in range(n_seg):
        lines.append(f'    <fixed name="bend{kk + 1}">')
        for j in np.nonzero(c[kk])[0]:
            lines.append(f'      <joint joint="h{j + 1}" coef="{float(c[kk, j])!r}"/>')
        lines.append("    </fixed>")
    lines.append("  </tendon>")
    lines.append("  <actuator>")
    for kk in range(n_seg):
        lines.append(f'    <motor name="u{kk + 1}" tendon="bend{kk + 1}" gear="1"/>')
    lines.append("  </actuator>")
    lines.append("</mujoco>")
    return "\n".join(lines)


def model(rod, n_links, integrator="Euler", dt=1e-4, damping=True):
    return mujoco.MjModel.from_xml_string(mjcf(rod, n_links, integrator, dt, damping))


def eigen_hz(rod, n_links):
    """First three elastic frequencies: K v = w^2 M v, M = mj_fullM at rest (qpos0)."""
    m = model(rod, n_links, damping=False)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    K = np.diag(m.jnt_stiffness)  # one dof per joint; the root's three are 0
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    w2 = np.sort(w2)[3:6]  # skip the three rigid modes
    return np.sqrt(w2) / (2 * math.pi), M, K


def controls(rod, t):
    g = rod["gait"]
    ramp = np.minimum(t / g["ramp_s"], 1.0) if g["ramp_s"] > 0 else np.ones_like(t)
    a, p, off = (np.asarray(g[x]) for x in ("amplitude", "phase", "tau_offset"))
    return (g["c_a"] * a[None, :] * np.sin(g["omega"] * t[:, None] + p[None, :]) * ramp[:, None]
            + g["c_o"] * off[None, :])


def run(m, rod, t_end, chunk_s=1.0):
    """Gait run of t_end seconds through mujoco.rollout; returns ok, wall s, cpu s, bends."""
    dt = m.opt.timestep
    n = int(round(t_end / dt))
    u = controls(rod, np.arange(n) * dt)
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, x, spec)
    per = max(1, int(round(chunk_s / dt)))
    buf = np.empty((1, per, x.size))
    sens = np.empty((1, per, 0))
    w0, c0 = time.perf_counter(), time.process_time()
    for s in range(0, n, per):
        k = min(per, n - s)
        st = buf if k == per else np.empty((1, k, x.size))
        mujoco.rollout.rollout(m, d, x[None, :], u[None, s:s + k], nstep=k,
                               state=st, sensordata=sens[:, :k].copy())
        x = st[0, k - 1].copy()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    mujoco.mj_setState(m, d, x, spec)
    ok = bool(np.all(np.isfinite(x))) and float(np.max(np.abs(d.qpos[:2]))) < 10 * rod["length_m"] \
        and float(np.max(np.abs(d.qpos[3:]))) < math.pi
    mujoco.mj_forward(m, d)
    return ok, wall, cpu, [float(v) for v in d.ten_length]


def timed(m, rod, t_end, min_wall=1.0):
    """The 30 s run repeated for at least min_wall s of wall time (as dry_rod does)."""
    reps, wall, cpu, ok_all = 0, 0.0, 0.0, True
    while reps == 0 or wall < min_wall:
        ok, w, c, bends = run(m, rod, t_end)
        ok_all &= ok
        reps, wall, cpu = reps + 1, wall + w, cpu + c
        if not ok:
            break
    return ok_all, wall / (reps * t_end), cpu / (reps * t_end), bends


def best_of(m, rod, t_end, reps=3):
    """Best of 3 measurements (each >= 1 s of wall): ok, wall and cpu s per simulated s."""
    best_w, best_c, ok_all, bends = math.inf, math.inf, True, None
    for _ in range(reps):
        ok, w, c, bends = timed(m, rod, t_end)
        ok_all &= ok
        best_w, best_c = min(best_w, w), min(best_c, c)
        if not ok:
            break
    return ok_all, best_w, best_c, bends


def stability_limit(rod, n_links, integrator="Euler"):
    """Largest step that stays bounded over 2 s of the gait (bisection, as rod.py)."""
    lo, hi = 1e-6, 2e-2
    for _ in range(30):
        mid = math.sqrt(lo * hi)
        ok = run(model(rod, n_links, integrator, mid), rod, 2.0)[0]
        lo, hi = (mid, hi) if ok else (lo, mid)
        if hi / lo < 1.02:
            break
    return lo


def step_map_modes(rod, n_links, integrator, dt, M, K, log_decrement=True):
    """Modes 1-3 of MuJoCo's linearized step at rest (mjd_transitionFD, no hinge damping):
    the map's eigenvalues z give s = log(z) / dt, so frequency |s| / 2 pi and damping ratio
    -Re(s) / |s|. Mode 1's ratio is checked by the log decrement of a free vibration."""
    m = model(rod, n_links, integrator, dt, damping=False)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    nv = m.nv
    A = np.zeros((2 * nv, 2 * nv))
    mujoco.mjd_transitionFD(m, d, 1e-7, 1, A, None, None, None)
    s = np.log(np.linalg.eigvals(A).astype(complex)) / dt
    s = s[s.imag > 1e-9]
    w2, V = scipy.linalg.eigh(K, M)
    order = np.argsort(w2)
    out = []
    for kk in range(3):
        w = math.sqrt(w2[order[3 + kk]])
        i = int(np.argmin(np.abs(np.abs(s) - w)))
        out.append({"f_hz": float(abs(s[i]) / (2 * math.pi)),
                    "f_err_vs_chain_pct": float(100 * (abs(s[i]) / w - 1)),
                    "zeta": float(-s[i].real / abs(s[i]))})
    if not log_decrement:
        return out
    # check: log decrement of a free mode-1 vibration over 5 s, modal coordinate phi' M q
    phi = V[:, order[3]]
    d2 = mujoco.MjData(m)
    d2.qpos[:] = 1e-3 * phi / np.max(np.abs(phi[3:]))
    eta = []
    for _ in range(int(round(5.0 / dt))):
        mujoco.mj_step(m, d2)
        eta.append(float(phi @ M @ d2.qpos))
    eta = np.abs(np.array(eta))
    pk = [eta[i] for i in range(1, len(eta) - 1) if eta[i] >= eta[i - 1] and eta[i] > eta[i + 1]]
    zeta_ld = float("nan")
    if len(pk) >= 4:
        delta = math.log(pk[0] / pk[-1]) / ((len(pk) - 1) / 2)  # |eta| peaks every half period
        zeta_ld = delta / math.sqrt(4 * math.pi**2 + delta**2)
    out[0]["zeta_log_decrement"] = float(zeta_ld)
    return out


def main():
    rod = json.loads(sys.stdin.read())
    n = int(sys.argv[1]) if len(sys.argv) > 1 else int(rod["elements"])
    t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 30.0
    f, M, K = eigen_hz(rod, n)
    # The chain's own limit: its frequencies at 160 and 320 links, Richardson with the order
    # the 80/160/320 sequence shows (2, as the trend prints).
    fs = {nn: eigen_hz(rod, nn)[0] for nn in (80, 160, 320)}
    p = np.log2((fs[80] - fs[160]) / (fs[160] - fs[320]))
    lim = fs[320] + (fs[320] - fs[160]) / (2.0**np.round(p) - 1.0)
    out = {
        "links": n,
        "bending_hz": [float(v) for v in f],
        "err_vs_assrsim_limit_pct": [float(100 * (a / b - 1)) for a, b in zip(f, ASSRSIM_LIMIT_HZ)],
        "chain_limit_hz": [float(v) for v in lim],
        "chain_order": [float(v) for v in p],
        "err_vs_chain_limit_pct": [float(100 * (a / b - 1)) for a, b in zip(f, lim)],
    }
    run(model(rod, n, "Euler", 1e-3), rod, 0.1)  # warm-up, outside every timing

    def entry(integ, dt, limit=None):
        ok, w, c, bends = best_of(model(rod, n, integ, dt), rod, t_end)
        e = {"dt_s": dt, "steps_per_0.01_s": 0.01 / dt, "ok": ok}
        if limit is not None:
            e["stable_dt_s"] = limit
        if ok:
            e.update({"ms_per_simulated_s_wall": 1e3 * w, "ms_per_simulated_s_cpu": 1e3 * c,
                      "bends_at_30s_rad": bends,
                      "step_map_modes": step_map_modes(rod, n, integ, dt, M, K)})
        return e

    lim_dt = stability_limit(rod, n, "Euler")
    out["euler"] = entry("Euler", SAFETY * lim_dt, lim_dt)
    out["discrete_10ms"] = entry("discrete", DISCRETE_DT)
    # The largest discrete step whose stepped modes 1-3 are all within 0.2 % of assrsim's
    # continuum limit (goal 5's accuracy), by bisection on the step map; only where the chain's
    # own (continuous-time) modes are within 0.2 %, since discrete only lowers them further.
    if max(abs(v) for v in out["err_vs_assrsim_limit_pct"]) < 0.2:
        def accurate(dt):
            sm = step_map_modes(rod, n, "discrete", dt, M, K, log_decrement=False)
            return all(abs(100 * (mm["f_hz"] / ref - 1)) <= 0.2
                       for mm, ref in zip(sm, ASSRSIM_LIMIT_HZ))
        lo, hi = 1e-5, DISCRETE_DT
        for _ in range(40):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if accurate(mid) else (lo, mid)
            if hi / lo < 1.02:
                break
        out["discrete_0.2pct"] = entry("discrete", lo)
    out["implicitfast_10ms"] = entry("implicitfast", DISCRETE_DT)
    if not out["implicitfast_10ms"]["ok"]:
        lim_if = stability_limit(rod, n, "implicitfast")
        out["implicitfast"] = entry("implicitfast", SAFETY * lim_if, lim_if)
    out["assrsim_bends_at_30s_rad"] = rod.get("bends_at_30s_rad")
    out["mujoco"] = importlib.metadata.version("mujoco")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
