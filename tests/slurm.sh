#!/usr/bin/env bash
# End-to-end test of the Slurm path (issue 18): scripts/slurm-local.sh stands up a single-node
# Slurm, scripts/slurm-study.sh runs the gait study (--duration 2) as a 4-task job array; one task
# is cancelled mid-way (after its first run, before its last two) and resubmitted; the merged
# runs.csv, summary.md, figures and per-run rows and series equal the unsharded `reach study
# gaits` byte for byte (no study keeps a wall-clock figure without --timing).
# The start and stop scripts are also checked for idempotence, for refusing a non-root user, and
# for leaving no daemon behind.
#
# Needs root and Debian's apt (it installs slurm-wlm and munge if missing). .ci/run runs it;
# elsewhere: sudo bash tests/slurm.sh. Not root: it says so and exits 0 without testing.
# REACH=path overrides the binary (default: target/debug/reach, built if needed).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD

if [ "$(id -u)" -ne 0 ]; then
  echo "tests/slurm.sh: skipped (needs root to install and start Slurm)"
  exit 0
fi

passed=0
fail() {
  echo "tests/slurm.sh: FAILED: $*" >&2
  echo "slurm: $passed passed, 1 failed"
  exit 1
}
ok() {
  passed=$((passed + 1))
  echo "ok: $*"
}

if [ -z "${REACH:-}" ]; then
  cargo build --quiet -p reach-cli --bin reach
  REACH=$ROOT/target/debug/reach
fi
export REACH
export REACH_SLURM_STATE=${REACH_SLURM_STATE:-/var/lib/reach-slurm}
export SLURM_CONF=$REACH_SLURM_STATE/etc/slurm.conf
W=$(mktemp -d /tmp/reach-slurm-test.XXXXXX)
chmod 0755 "$W"

study_pid=""
cleanup() {
  if [ -n "$study_pid" ]; then kill "$study_pid" 2>/dev/null || true; fi
  "$ROOT/scripts/slurm-local.sh" stop >/dev/null 2>&1 || true
}
trap cleanup EXIT

# 1. Not root: refused before anything is installed or started. A world-readable copy, since the
#    checkout may sit under a home directory that nobody cannot enter.
cp scripts/slurm-local.sh "$W/slurm-local.sh"
chmod 0755 "$W/slurm-local.sh"
set +e
msg=$(setpriv --reuid=nobody --regid=nogroup --clear-groups "$W/slurm-local.sh" start 2>&1)
rc=$?
set -e
[ $rc -ne 0 ] && [[ $msg == *"must run as root"* ]] || fail "non-root start: rc=$rc, said: $msg"
ok "a non-root start is refused: $msg"

# 2. Start, twice: the second start finds the same daemons and starts nothing.
t0=$SECONDS
scripts/slurm-local.sh start
echo "install and start: $((SECONDS - t0)) s"
pids() { cat "$REACH_SLURM_STATE"/run/{munged,slurmctld,slurmd}.pid | tr '\n' ' '; }
first=$(pids)
scripts/slurm-local.sh start
[ "$(pids)" = "$first" ] || fail "a second start changed the daemons: $first -> $(pids)"
scripts/slurm-local.sh status >/dev/null || fail "status after start"
ok "start is idempotent (daemons $first)"

# 3. The unsharded reference.
"$REACH" study gaits --duration 2 --jobs 2 --quiet --out "$W/whole"
[ -f "$W/whole/gaits/runs.csv" ] || fail "the unsharded study did not finish"

# 4. The job array, with task K cancelled once it has finished a run and has two still to go.
#    Shard K of 4 holds plan entries K-1, K+3, ... of the 15: 4, 4, 4 and 3 runs.
mkdir -p "$W/array"
cd "$W/array"
"$ROOT/scripts/slurm-study.sh" gaits 4 --duration 2 --poll 0.5 --timeout 900 >"$W/first.log" 2>&1 &
study_pid=$!
cd "$ROOT"
size() { if [ "$1" -le 3 ]; then echo 4; else echo 3; fi; }
done_runs() {
  local d=$W/array/gaits/shards/$1/gaits/runs
  if [ -d "$d" ]; then find "$d" -name '[0-9]*.csv' ! -name '*.series.csv' | wc -l; else echo 0; fi
}
job=""
victim=""
deadline=$((SECONDS + 600))
while [ -z "$victim" ] && [ $SECONDS -lt $deadline ]; do
  if [ -z "$job" ]; then
    job=$(sed -n 's/^submitted job array \([0-9]*\) .*/\1/p' "$W/first.log")
  fi
  for k in 1 2 3 4; do
    d=$(done_runs "$k")
    if [ -n "$job" ] && [ "$d" -ge 1 ] && [ "$d" -le $(($(size "$k") - 2)) ]; then
      scancel "${job}_$k"
      victim=$k
      at_cancel=$d
      break
    fi
  done
  kill -0 "$study_pid" 2>/dev/null || break
  sleep 0.05
done
[ -n "$victim" ] || {
  cat "$W/first.log" >&2
  fail "no task was caught mid-way to cancel"
}
set +e
wait "$study_pid"
rc=$?
set -e
cat "$W/first.log"
[ $rc -ne 0 ] || fail "slurm-study.sh exited 0 although task $victim was cancelled"
grep -q "task(s) $victim of job $job did not complete ($victim=CANCELLED)" "$W/first.log" ||
  fail "slurm-study.sh did not report task $victim as cancelled"
for k in 1 2 3 4; do
  st=$(squeue -h -t all -j "${job}_$k" -o '%T')
  want=COMPLETED
  [ "$k" = "$victim" ] && want=CANCELLED
  [ "$st" = "$want" ] || fail "task $k of job $job ended $st, expected $want"
done
kept=$(done_runs "$victim")
[ "$kept" -ge 1 ] && [ "$kept" -lt "$(size "$victim")" ] ||
  fail "task $victim was cancelled with $kept of $(size "$victim") runs done: not mid-way"
[ ! -f "$W/array/gaits/gaits/runs.csv" ] || fail "a merge of an incomplete study wrote runs.csv"
ok "task $victim of job $job cancelled mid-way ($at_cancel runs done at the scancel, $kept kept); slurm-study.sh exited $rc"

# 5. Resubmit that index: it runs only what is missing, and the merge completes.
(cd "$W/array" && "$ROOT/scripts/slurm-study.sh" gaits 4 --tasks "$victim" --duration 2 --poll 0.5 --timeout 900) >"$W/second.log" 2>&1 ||
  {
    cat "$W/second.log" >&2
    fail "the resubmission failed"
  }
cat "$W/second.log"
job2=$(sed -n 's/^submitted job array \([0-9]*\) .*/\1/p' "$W/second.log")
task_log=$W/array/gaits/logs/${job2}_$victim.log
grep -q "15 runs planned, $(($(size "$victim") - kept)) run now, $kept already done" "$task_log" ||
  fail "the resubmitted task did not resume: $(cat "$task_log")"
squeue -t all -r -j "$job,$job2" -o '%.8i %.6K %.10T %.10M %R'
ok "resubmitted task $victim (job $job2) ran $(($(size "$victim") - kept)) runs and kept $kept"

# 6. Byte comparison with the unsharded study.
A=$W/whole/gaits
B=$W/array/gaits/gaits
cmp "$A/runs.csv" "$B/runs.csv" || fail "runs.csv differs"
[ "$(wc -l <"$B/runs.csv")" -eq 16 ] || fail "runs.csv has $(wc -l <"$B/runs.csv") lines, expected 16"
cmp "$A/summary.md" "$B/summary.md" || fail "summary.md differs"
cmp "$A/study.json" "$B/study.json" || fail "study.json differs"
svgs=$(cd "$A" && ls ./*.svg)
[ "$svgs" = "$(cd "$B" && ls ./*.svg)" ] || fail "different figures"
for f in $svgs; do cmp "$A/$f" "$B/$f" || fail "$f differs"; done
n=0
for f in "$A"/runs/*.csv; do
  cmp "$f" "$B/runs/$(basename "$f")" || fail "$(basename "$f") differs"
  n=$((n + 1))
done
[ $n -eq 30 ] || fail "$n run files, expected 15 rows and 15 series"
[ "$(ls "$B"/runs/*.csv | wc -l)" -eq 30 ] || fail "the merged study holds other run files: $(ls "$B"/runs)"
ok "merged study equals the unsharded one: runs.csv, summary.md, study.json, $(echo "$svgs" | wc -w) SVGs, $n run files (rows and series)"

# 7. Stop, twice: no daemon of the cluster remains.
survivors=$(pids)
scripts/slurm-local.sh stop
scripts/slurm-local.sh stop
for p in $survivors; do
  [ ! -d "/proc/$p" ] || fail "process $p ($(cat "/proc/$p/comm")) still runs after stop"
done
if scripts/slurm-local.sh status >/dev/null; then fail "status says running after stop"; fi
ok "stop ended munged, slurmctld and slurmd ($survivors) and is idempotent"

trap - EXIT
rm -rf "$W"
echo "slurm: $passed passed, 0 failed"
