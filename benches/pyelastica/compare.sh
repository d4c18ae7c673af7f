#!/usr/bin/env bash
# The simulator against PyElastica on the same dry rod (issue 14's comparison, not part of
# `cargo test`): assrsim's `dry_rod` example and benches/pyelastica/rod.py, at 10, 20 and 40
# elements, one after the other on this machine. Creates its own venv (PyElastica from PyPI).
#
#   bash benches/pyelastica/compare.sh            # venv in target/pyelastica-venv
#   VENV=/tmp/pe bash benches/pyelastica/compare.sh
set -euo pipefail
source "$(dirname "$0")/../common.sh"
version="${PYELASTICA_VERSION:-1.0.0}"
bench_setup pyelastica "pyelastica==$version"
printf '%-9s %-12s %-14s %-16s %-16s %-18s %-16s %s\n' elements "assrsim sub" "PyElastica sub" "assrsim ms/sim s" "PyElastica ms/s" "PyElastica/assrsim" "implicit ms/s" "PyElastica/implicit"
for k in 2 4 8; do
  a="$("$bin" "$k" lumped)"
  i="$("$bin" "$k" lumped implicit)"
  p="$(printf '%s' "$a" | "$venv/bin/python" "$root/benches/pyelastica/rod.py" 3.0)"
  python3 - "$a" "$p" "$i" <<'PY'
import json, sys
a, p, i = (json.loads(x) for x in sys.argv[1:4])
print(f"{a['elements']:<9} {a['substeps']:<12} {p['steps_per_0.01_s']:<14.1f} "
      f"{a['ms_per_simulated_s']:<16.3f} {p['ms_per_simulated_s']:<16.2f} "
      f"{p['ms_per_simulated_s'] / a['ms_per_simulated_s']:<18.1f} "
      f"{i['ms_per_simulated_s']:<16.3f} {p['ms_per_simulated_s'] / i['ms_per_simulated_s']:.1f}x")
PY
done
echo "(assrsim: explicit stepper at 0.6 of its stability limit, lumped ends; implicit: ImplicitTrajectory,"
echo " 3 Bathe steps per 0.01 s (lever 8, docs/results/perf.md); PyElastica $version:"
echo " position Verlet at 0.6 of the bisected limit; wall time, best of 3 for PyElastica)"
