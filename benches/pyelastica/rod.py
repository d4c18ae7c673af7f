"""The dry paper-sim-5 rod of `assrsim`'s `dry_rod` example, in PyElastica.

Reads the rod and gait that `dry_rod` printed (JSON on stdin), finds PyElastica's explicit
(position Verlet) stability limit for that rod by bisection, steps at 0.6 of it (assrsim's own
safety factor on its stability limit) and prints one JSON line with the cost per simulated
second. The actuator torque u_i(t) acts as a couple on segment i: +u on its first element and
-u on its last, about the rod's normal (the bending plane is the rod's x-y plane).
"""

import contextlib
import importlib.metadata
import io
import json
import math
import sys
import time

import numpy as np
import elastica as ea


class Sim(ea.BaseSystemCollection, ea.Forcing, ea.Damping):
    pass


class SegmentCouples(ea.NoForces):
    """u_i(t) = C_A * A_i * sin(omega t + phi_i) * ramp(t) as a couple over segment i."""

    def __init__(self, gait, n_elements, n_segments):
        super().__init__()
        self.g = gait
        per = n_elements // n_segments
        self.first = [i * per for i in range(n_segments)]
        self.last = [(i + 1) * per - 1 for i in range(n_segments)]

    def apply_torques(self, system, time=0.0):
        g = self.g
        ramp = min(time / g["ramp_s"], 1.0) if g["ramp_s"] > 0 else 1.0
        for i, (a, p) in enumerate(zip(g["amplitude"], g["phase"])):
            u = g["c_a"] * a * math.sin(g["omega"] * time + p) * ramp
            # Material frame: d3 along the rod, d1 the normal (z), so bending in x-y is about d1.
            system.external_torques[0, self.first[i]] += u
            system.external_torques[0, self.last[i]] -= u


def build(rod, dt):
    sim = Sim()
    r = ea.CosseratRod.straight_rod(
        rod["elements"],
        np.zeros(3),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 0.0, 1.0]),
        rod["length_m"],
        rod["radius_m"],
        rod["density_kg_m3"],
        youngs_modulus=rod["youngs_modulus_pa"],
        shear_modulus=rod["youngs_modulus_pa"] / (2.0 * 1.5),
    )
    sim.append(r)
    sim.add_forcing_to(r).using(SegmentCouples, rod["gait"], rod["elements"], 5)
    # A light analytical damper: it is unconditionally stable, so it does not set the step.
    sim.dampen(r).using(ea.AnalyticalLinearDamper, uniform_damping_constant=0.01, time_step=dt)
    sim.finalize()
    return sim, r


def run(rod, dt, t_end):
    sim, r = build(rod, dt)
    stepper = ea.PositionVerlet()
    n = int(round(t_end / dt))
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # integrate prints the final time
        ea.integrate(stepper, sim, t_end, n, progress_bar=False)
    wall = time.perf_counter() - t0
    ok = bool(np.all(np.isfinite(r.position_collection))) and float(
        np.max(np.abs(r.position_collection))
    ) < 10.0 * rod["length_m"]
    return ok, wall, r


def main():
    rod = json.loads(sys.stdin.read())
    # Bisection on the largest step that stays bounded over 2 s (the ramp and two gait periods).
    lo, hi = 1e-7, 1e-2
    run(rod, 1e-4, 0.01)  # numba compiles here, outside every timing
    for _ in range(14):
        mid = math.sqrt(lo * hi)
        ok, _, _ = run(rod, mid, 2.0)
        lo, hi = (mid, hi) if ok else (lo, mid)
        if hi / lo < 1.05:
            break
    dt = 0.6 * lo
    t_end = float(sys.argv[1]) if len(sys.argv) > 1 else 3.0
    best = math.inf
    for _ in range(3):
        ok, wall, r = run(rod, dt, t_end)
        if not ok:
            sys.exit(f"rod.py: unstable at 0.6 x the bisected limit (dt = {dt:.3e} s)")
        best = min(best, wall)
    print(json.dumps({
        "elements": rod["elements"],
        "stable_dt_s": lo,
        "dt_s": dt,
        "steps_per_0.01_s": 0.01 / dt,
        "ms_per_simulated_s": 1e3 * best / t_end,
        "pyelastica": importlib.metadata.version("pyelastica"),
    }))


if __name__ == "__main__":
    main()
