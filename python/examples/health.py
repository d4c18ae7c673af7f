"""Run REACH from Python and plot the estimated health of each actuator.

    python python/examples/health.py [--duration 10] [--out health.png]

Simulates the embedded default scenario (the paper fish, A1 failing to 0 at t = 1 s) with
`reach.simulate`, then feeds the same measurements to a live `reach.Estimator` one sample at a
time (as a robot's control loop would) and checks both agree. Plots the estimate with its
±2 sd band against the true health with matplotlib when it is installed
(`pip install matplotlib`); prints a table otherwise.
"""

import argparse
import sys

import numpy as np

import reach


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds to simulate")
    ap.add_argument("--out", default="health.png", help="figure file (PNG, SVG, PDF)")
    args = ap.parse_args()

    toml = reach.scenario_toml("default").replace("duration = 10.0", f"duration = {args.duration}")
    run = reach.simulate(toml)
    t = run.estimate["t"]
    hat, sd = run.health(), run.health_sd()
    n = hat.shape[1]
    truth = np.column_stack([run.truth[f"health_{i}"] for i in range(1, n + 1)])
    print(f"{run.summary['scenario']}: rating {run.summary['rating']}, RMS {run.summary['rms']:.4f}")

    # The live path: every measurement row pushed as it would arrive from the robot.
    est = reach.Estimator(toml)
    z = np.column_stack([run.measurements[f"bend_{i}"] for i in range(1, n + 1)])
    for k in range(len(t)):
        live, _ = est.push(t[k], z[k], np.isfinite(z[k]))
    print(f"live estimator at t = {t[-1]:.2f} s: {np.round(live, 3)} (simulate: {np.round(hat[-1], 3)})")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: final estimate per actuator", file=sys.stderr)
        for i in range(n):
            print(f"  A{i + 1}: {hat[-1, i]:.3f} ± {sd[-1, i]:.3f} (true {truth[-1, i]:.2f})")
        return

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in range(n):
        (line,) = ax.plot(t, hat[:, i], label=f"A{i + 1}")
        ax.fill_between(t, hat[:, i] - 2 * sd[:, i], hat[:, i] + 2 * sd[:, i],
                        color=line.get_color(), alpha=0.15, linewidth=0)
        ax.plot(t, truth[:, i], color=line.get_color(), linestyle="--", linewidth=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("health (estimate ± 2 sd; dashed: truth)")
    ax.set_ylim(-0.3, 1.4)
    ax.legend(ncol=n, loc="lower right")
    ax.set_title("REACH on the default scenario")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
