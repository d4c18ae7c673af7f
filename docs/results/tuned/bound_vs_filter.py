"""The filter's final health sd against three bounds, for one placement grid.

Usage: python3 bound_vs_filter.py RUNS_CSV OBSERVABILITY_CSV P0_HEALTH_SD

RUNS_CSV is a placement study's runs.csv; its `health_bound` column is the Cramér-Rao bound
from the truth model (the fish as it is). OBSERVABILITY_CSV is `reach observability --out`
run on the same scenario with the truth resolution set to the filter model's, so that its
bound is what the filter's own model says the sensors carry. The third bound adds the filter's
prior (P0_HEALTH_SD, the scenario's `filter.p0_health_sd`) to that information, as the Bayesian
(van Trees) bound does: 1 / sqrt(1 / b^2 + 1 / p0^2).

Prints, for each bound, how many runs end with the filter's sd below it (an over-confident
filter by that measure), and lists the runs below the last one.
"""

import csv
import sys


def main() -> None:
    runs_path, obs_path, p0 = sys.argv[1], sys.argv[2], float(sys.argv[3])
    with open(obs_path, newline="") as f:
        obs = {r["placement"]: r for r in csv.DictReader(f)}
    with open(runs_path, newline="") as f:
        runs = list(csv.DictReader(f))
    counts = [0, 0, 0]
    left = []
    for r in runs:
        a = int(r["failed_actuator"][1:])
        sd = float(r["final_health_sd"])
        truth_bound = float(r["health_bound"])
        model_bound = float(obs[r["placement"]][f"sd_a{a}"])
        prior_bound = (1.0 / model_bound**2 + 1.0 / p0**2) ** -0.5
        for i, b in enumerate((truth_bound, model_bound, prior_bound)):
            counts[i] += sd < b
        if sd < prior_bound:
            left.append((r["placement"], r["failed_actuator"], r["rating"], sd, prior_bound))
    print(f"runs: {len(runs)}")
    print(f"final sd below the truth model's bound: {counts[0]}")
    print(f"final sd below the filter model's bound: {counts[1]}")
    print(f"final sd below the filter model's bound with the prior: {counts[2]}")
    for p, a, rating, sd, b in left:
        print(f"  {p} {a} {rating}: sd {sd:.4f} < {b:.4f}")


if __name__ == "__main__":
    main()
