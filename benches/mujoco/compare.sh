#!/usr/bin/env bash
# The simulator against MuJoCo on the same dry rod (issue 14, goal 5; not part of `cargo test`):
# assrsim's `dry_rod` example at 10, 20 and 40 lumped elements and 10 corrected ones, and
# benches/mujoco/chain.py, a planar MuJoCo hinge chain of the same rod with N = 10, 20, 40 links
# (the mapping is documented at the top of chain.py). Creates its own venv (MuJoCo from PyPI).
#
#   bash benches/mujoco/compare.sh            # venv in target/mujoco-venv
#   VENV=/tmp/mj bash benches/mujoco/compare.sh
#
# Prints the load average before and after, then one table; the raw JSON lines go to
# target/mujoco-compare.jsonl.
set -euo pipefail
source "$(dirname "$0")/../common.sh"
version="${MUJOCO_VERSION:-4.2.0}"
bench_setup mujoco "mujoco==$version" scipy
raw="$root/target/mujoco-compare.jsonl"
echo "before: $(uptime)"
"$venv/bin/python" - "$bin" "$root/benches/mujoco/chain.py" "$raw" <<'PY'
import json, resource, subprocess, sys, time

bin_, chain, raw = sys.argv[1:4]
LIMIT = (2.77250, 7.50811, 14.39396)  # assrsim's continuum limit (docs/results/perf.md)


def assrsim(k, ends):
    """dry_rod three times; the best wall figure, and the process's on-CPU share of its wall."""
    best = None
    for _ in range(3):
        r0, w0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        a = json.loads(subprocess.run([bin_, str(k), ends], check=True, capture_output=True,
                                      text=True).stdout)
        w, r1 = time.perf_counter() - w0, resource.getrusage(resource.RUSAGE_CHILDREN)
        a["cpu_share"] = (r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime) / w
        if best is None or a["ms_per_simulated_s"] < best["ms_per_simulated_s"]:
            best = a
    return best


def pct(f):
    return " / ".join(f"{100 * (a / b - 1):+.3f}" for a, b in zip(f, LIMIT))


rows, bends = [], []
with open(raw, "w") as out:
    for k, ends in ((2, "lumped"), (4, "lumped"), (8, "lumped"), (2, "corrected")):
        a = assrsim(k, ends)
        out.write(json.dumps(a) + "\n")
        n = a["elements"]
        rows.append((f"assrsim {ends}", n, pct(a["bending_hz"]), "(eigen)", f"{a['substeps']}",
                     f"{a['ms_per_simulated_s']:.3f}",
                     f"≈{a['ms_per_simulated_s'] * min(a['cpu_share'], 1.0):.3f}", ""))
        if ends != "lumped":
            continue
        p = json.loads(subprocess.run([sys.executable, chain, str(n)], input=json.dumps(a),
                                      check=True, capture_output=True, text=True).stdout)
        out.write(json.dumps(p) + "\n")
        e = pct(p["bending_hz"])
        for key, label in (("euler", "MuJoCo Euler, 0.6 x limit"),
                           ("discrete_10ms", "MuJoCo discrete, 10 ms"),
                           ("discrete_0.2pct", "MuJoCo discrete, largest step within 0.2 %"),
                           ("implicitfast_10ms", "MuJoCo implicitfast, 10 ms"),
                           ("implicitfast", "MuJoCo implicitfast, 0.6 x limit")):
            r = p.get(key)
            if r is None:
                continue
            if not r["ok"]:
                rows.append((label, n, e, "diverges", f"{r['steps_per_0.01_s']:.2f}", "—", "—", ""))
                continue
            sm = r["step_map_modes"]
            stepped = pct([m["f_hz"] for m in sm])
            note = f"ζ1 {abs(sm[0]['zeta']):.4f} (log dec. {abs(sm[0]['zeta_log_decrement']):.4f})"
            if "stable_dt_s" in r:
                note += f"; limit {1e3 * r['stable_dt_s']:.3f} ms"
            rows.append((label, n, e, stepped, f"{r['steps_per_0.01_s']:.2f}",
                         f"{r['ms_per_simulated_s_wall']:.3f}", f"{r['ms_per_simulated_s_cpu']:.3f}",
                         note))
        bends.append((n, a["bends_at_30s_rad"], p["euler"]["bends_at_30s_rad"]))
        lim = p["chain_limit_hz"]
        rows.append(("  (chain's own N→∞ limit)", n, " / ".join(f"{v:.5f}" for v in lim) + " Hz",
                     " / ".join(f"{v:+.3f}" for v in p["err_vs_chain_limit_pct"]) + " vs it",
                     "", "", "", f"order {p['chain_order'][0]:.2f}"))

print("| model | N | modes 1 / 2 / 3, % vs continuum (eigen) | as stepped, % | steps or "
      "sub-steps per 0.01 s | ms per simulated s, wall | ms on-CPU | notes |")
print("|---|---|---|---|---|---|---|---|")
for r in rows:
    print("| " + " | ".join(str(x) for x in r) + " |")
print()
print("Bends at 30 s (rad), assrsim lumped against the MuJoCo Euler chain:")
for n, a, c in bends:
    print(f"  N = {n}: assrsim " + " ".join(f"{v:+.3f}" for v in a)
          + "  chain " + " ".join(f"{v:+.3f}" for v in c))
PY
echo "after: $(uptime)"
echo "(assrsim: dry_rod, best of 3, wall; on-CPU ≈ wall x the process's CPU share. MuJoCo $version:"
echo " mujoco.rollout, best of 3 measurements of >= 1 s wall each; 'as stepped' = the frequencies"
echo " of MuJoCo's linearized step map at that dt, mjd_transitionFD at rest)"
