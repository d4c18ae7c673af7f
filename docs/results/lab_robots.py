#!/usr/bin/env python3
"""The laboratory chain on robots held apart from the fixtures (docs/results/replay.md,
"Robots held apart from the fixtures").

For each robot seed: a full-health trial with its markers, `reach calibrate`, `reach
fit-stiffness` (per filter setting, since the fit uses that scenario), then six trials at the
healths below, each replayed with every setting. Prints one line per replay and a summary per
setting: (trial, actuator) pairs whose final estimate lies within 0.15 of the truth, trials with
all three within, the worst error, the mean consistent fraction and the median real-time factor.

    python3 docs/results/lab_robots.py --reach target/release/reach --robots 2-11 \
        --truth-elements 4 --settings default,keep --out /tmp/lab-robots

Settings: `default` (the embedded ucsd-3 scenario), `keep` (`--keep-body-covariance`: no
modal body-covariance reset), `fine-modes` (actuators at 4 filter elements and the reset's
modes below 5 Hz). Seeds: the full-health trial 1000 + robot, trial k 2000 + 10 robot + k.
Needs only the Python standard library.
"""

import argparse
import json
import os
import subprocess

HEALTHS = ["1,1,1", "1,0.5,1", "0.5,1,1", "1,0,1", "0.8,0.5,1", "1,0.8,0.5"]


def robots_arg(s):
    if "-" in s:
        a, b = s.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in s.split(",")]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reach", default="target/release/reach")
    ap.add_argument("--robots", type=robots_arg, default=robots_arg("2-11"))
    ap.add_argument("--truth-elements", type=int, default=4,
                    help="truth elements per segment (the embedded ucsd-3 has 4)")
    ap.add_argument("--settings", default="default,keep")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)

    def reach(*args):
        return subprocess.run([a.reach, *args], check=True, capture_output=True, text=True).stdout

    base = reach("scenario", "ucsd-3")
    truth = base.replace("elements_per_segment = 4", f"elements_per_segment = {a.truth_elements}", 1)
    scenarios = {
        "truth": truth,
        "default": base,
        "keep": base,
        "fine-modes": base.replace("elements = [4, 2, 4, 2, 4, 2, 4]", "elements = [4, 4, 4, 4, 4, 4, 4]", 1)
        .replace("reset_modes_below_hz = 2.0", "reset_modes_below_hz = 5.0", 1),
    }
    for name, text in scenarios.items():
        with open(os.path.join(a.out, f"{name}.toml"), "w") as f:
            f.write(text)
    cfg = lambda name: os.path.join(a.out, f"{name}.toml")
    flags = {"default": [], "keep": ["--keep-body-covariance"], "fine-modes": []}
    settings = a.settings.split(",")
    results = {s: [] for s in settings}
    for rs in a.robots:
        d = os.path.join(a.out, f"r{rs}")
        os.makedirs(d, exist_ok=True)
        reach("generate-trial", "--config", cfg("truth"), "--health", "1,1,1", "--seed", str(1000 + rs),
              "--robot-seed", str(rs), "--duration", "24", "--out", f"{d}/F.csv", "--markers", f"{d}/markers.csv")
        reach("calibrate", f"{d}/markers.csv", "--out", f"{d}/cal.toml")
        for s in settings:
            reach("fit-stiffness", f"{d}/F.csv", "--config", cfg(s), "--calibration", f"{d}/cal.toml",
                  "--delay-s", "0.1", "--out", f"{d}/st-{s}.toml")
        for k, h in enumerate(HEALTHS):
            log = f"{d}/T{k}.csv"
            reach("generate-trial", "--config", cfg("truth"), "--health", h, "--seed", str(2000 + 10 * rs + k),
                  "--robot-seed", str(rs), "--duration", "24", "--out", log)
            truth_h = [float(x) for x in h.split(",")]
            for s in settings:
                out = f"{d}/o{k}-{s}"
                reach("replay", log, "--config", cfg(s), "--calibration", f"{d}/cal.toml", "--stiffness",
                      f"{d}/st-{s}.toml", "--delay-s", "0.1", "--out", out, "--quiet", "--timing", *flags[s])
                with open(f"{out}/summary.json") as f:
                    summary = json.load(f)
                with open(f"{out}/timing.json") as f:
                    rtf = json.load(f)["rtf"]
                est = summary["final_estimate"]
                err = [abs(x - y) for x, y in zip(est, truth_h)]
                results[s].append((err, summary["consistency_fraction"], rtf))
                print(f"robot {rs} health [{h}] {s}: {[round(x, 3) for x in est]} "
                      f"error {max(err):.3f} consistent {summary['consistency_fraction']:.2f} rtf {rtf:.1f}",
                      flush=True)
    for s, rows in results.items():
        pairs = sum(e <= 0.15 for err, _, _ in rows for e in err)
        trials = sum(max(err) <= 0.15 for err, _, _ in rows)
        worst = max(max(err) for err, _, _ in rows)
        cons = sum(c for _, c, _ in rows) / len(rows)
        rtf = sorted(r for _, _, r in rows)[len(rows) // 2]
        print(f"SUMMARY {s} (truth {a.truth_elements} elements per segment): pairs within 0.15 "
              f"{pairs}/{3 * len(rows)}, trials {trials}/{len(rows)}, worst {worst:.3f}, "
              f"mean consistent {cons:.2f}, median rtf {rtf:.1f}")


if __name__ == "__main__":
    main()
