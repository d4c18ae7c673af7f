"""An independent reading of a run's outputs: the windowed NIS test and the run metrics
recomputed from `estimate.csv` and `truth.csv` with numpy and scipy, from the definitions in
docs/design/estimator.md ("NIS test") and docs/design/experiment.md ("Metrics of a run"), and
compared with what `reach simulate` wrote in `estimate.csv`, `metrics.csv` and `summary.json`.

    python3 reference_metrics.py OUT_DIR RAMP_S [WINDOW ALPHA]

Prints one line per check and exits 1 on the first disagreement. The run must have no
re-inflating recovery (each one restarts the window; `summary.json` says how many) and no
delay (`delay_s` = 0), which the caller's scenarios are chosen for.
"""

import csv
import json
import math
import sys

import numpy as np
from scipy.stats import chi2


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def num(cell):
    return float(cell) if cell != "" else math.nan


def fail(msg):
    print(f"MISMATCH {msg}")
    sys.exit(1)


def close(a, b, rel=1e-9, abs_=1e-12):
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= max(abs_, rel * max(abs(a), abs(b)))


def main():
    out = sys.argv[1]
    ramp = float(sys.argv[2])
    window = int(sys.argv[3]) if len(sys.argv) > 3 else 50
    alpha = float(sys.argv[4]) if len(sys.argv) > 4 else 0.05
    est = read(f"{out}/estimate.csv")
    truth = read(f"{out}/truth.csv")
    summary = json.load(open(f"{out}/summary.json"))
    metrics = {r["actuator"]: r for r in read(f"{out}/metrics.csv")}
    if summary.get("recoveries", 0) != 0:
        fail(f"the run has {summary['recoveries']} recoveries; choose one without")
    n = sum(1 for k in est[0] if k.startswith("health_hat_"))
    t = np.array([num(r["t"]) for r in est])
    if [num(r["t"]) for r in truth] != list(t):
        fail("truth.csv and estimate.csv are not on the same times")
    h_hat = np.array([[num(r[f"health_hat_{i}"]) for i in range(1, n + 1)] for r in est])
    h = np.array([[num(r[f"health_{i}"]) for i in range(1, n + 1)] for r in truth])

    # The windowed NIS test: the last `window` updates (rows with a measurement), or the k
    # seen so far; bounds from the chi-square quantiles of the summed degrees of freedom.
    eps, dofs, verdicts = [], [], []
    checked = 0
    for r in est:
        dof = int(r["nis_dof"]) if r["nis_dof"] != "" else 0
        if dof == 0:
            if r["verdict"] not in ("",) and not eps:
                fail(f"t = {r['t']}: a verdict before the first update")
            continue
        eps.append(num(r["nis"]))
        dofs.append(dof)
        e, d = eps[-window:], dofs[-window:]
        k = len(e)
        mean = sum(e) / k
        lo = chi2.ppf(alpha / 2, sum(d)) / k
        hi = chi2.ppf(1 - alpha / 2, sum(d)) / k
        for name, mine in [("nis_window_mean", mean), ("nis_lower", lo), ("nis_upper", hi)]:
            if not close(mine, num(r[name]), rel=1e-7):
                fail(f"t = {r['t']}: {name} {r[name]}, the reference gives {mine!r}")
        verdict = "consistent" if lo < mean < hi else ("biased" if mean >= hi else "conservative")
        if verdict != r["verdict"]:
            fail(f"t = {r['t']}: verdict {r['verdict']}, the reference gives {verdict}")
        verdicts.append(verdict)
        checked += 1
    print(f"ok nis window: {checked} updates, mean, bounds and verdict")
    fraction = sum(v == "consistent" for v in verdicts) / len(verdicts)
    if not close(fraction, summary["consistency_fraction"]):
        fail(f"consistency_fraction {summary['consistency_fraction']}, reference {fraction}")
    print(f"ok consistency fraction {fraction:.4f}")

    # Metrics: from the end of the ramp or the change, whichever is later.
    found = np.abs(h_hat - h) <= 0.1
    rises, settles, changed = [], [], []
    for i in range(n):
        changes = np.nonzero(h[:, i] != h[0, i])[0]
        row = metrics[str(i + 1)]
        if len(changes) == 0:
            rise = settle = None
        else:
            tc = max(t[changes[0]], ramp)
            after = np.nonzero((t >= tc - 1e-12) & found[:, i])[0]
            rise = None if len(after) == 0 else t[after[0]] - tc
            not_found = np.nonzero(~found[:, i])[0]
            if not found[-1, i]:
                settle = None
            else:
                start = t[not_found[-1] + 1] if len(not_found) else t[0]
                settle = max(start, tc) - tc
            changed.append(i)
            rises.append(rise)
            settles.append(settle)
        for name, mine in [("rise_time_s", rise), ("settling_time_s", settle)]:
            theirs = None if row[name] == "" else float(row[name])
            if not close(mine, theirs, rel=1e-9, abs_=1e-9):
                fail(f"A{i + 1} {name} {theirs}, reference {mine}")
        last = slice(-100, None)
        rms_i = float(np.sqrt(np.mean((h_hat[last, i] - h[last, i]) ** 2)))
        if not close(rms_i, float(row["rms"]), rel=1e-6):
            fail(f"A{i + 1} rms {row['rms']}, reference {rms_i}")
    rms = float(np.sqrt(np.mean((h_hat[-100:] - h[-100:]) ** 2)))
    if not close(rms, summary["rms"], rel=1e-9):
        fail(f"rms {summary['rms']}, reference {rms}")
    if changed:
        run_rise = None if any(r is None for r in rises) else max(rises)
    else:
        run_rise = None
    if not close(run_rise, summary["rise_time_s"], abs_=1e-9):
        fail(f"rise_time_s {summary['rise_time_s']}, reference {run_rise}")
    if changed and run_rise is None:
        rating = "poor"
    else:
        rating = "poor"
        for name, rise_max, rms_max in [("acceptable", 2.0, 0.25), ("good", 1.5, 0.2), ("excellent", 1.0, 0.15)]:
            if (run_rise is None or run_rise < rise_max) and rms < rms_max:
                rating = name
    if rating != summary["rating"]:
        fail(f"rating {summary['rating']}, reference {rating}")
    print(f"ok metrics: rise {run_rise}, rms {rms:.4f}, rating {rating}")


main()
