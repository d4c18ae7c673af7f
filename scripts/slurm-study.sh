#!/usr/bin/env bash
# Run a reach study as a Slurm job array, one shard per array task, then merge the shards.
#
#   scripts/slurm-study.sh STUDY N [--tasks LIST] [--timeout S] [--poll S] [REACH STUDY OPTIONS...]
#
# STUDY is a `reach study` subcommand (sensors, gaits, consistency, placement); N the number of
# shards (array tasks 1..N). Run from any directory: everything goes under ./STUDY/:
#   STUDY/shards/I/       the --out of array task I (each task writes only its own shard)
#   STUDY/logs/J_I.log    stdout and stderr of task I of job array J
#   STUDY/<name>/         the merged study (runs.csv, summary.md, figures), as `reach study
#                         STUDY --out STUDY` would have written it; <name> is e.g. gaits or
#                         placement-bend
# The script submits `sbatch --array=1-N` (or --tasks LIST, e.g. `3` or `1,3`, to resubmit
# tasks that were cancelled or failed: their finished runs are kept, so a resubmitted task only
# runs what is missing), polls squeue until every task has ended (time-out --timeout, default a
# day), merges all N shards and exits 0 only if every task completed and the merge is complete.
# Other options (--duration, --config, --sensor, --filter-elements) go to `reach study`, and must
# be the same on a resubmission. sbatch reads further settings from SBATCH_* variables (e.g.
# SBATCH_PARTITION, SBATCH_TIMELIMIT).
#
# The binary: $REACH, else `reach` on PATH, else this checkout's target/release/reach. The
# cluster: $SLURM_CONF, else the single-node cluster of scripts/slurm-local.sh when it exists
# (its configuration under ${REACH_SLURM_STATE:-/var/lib/reach-slurm}), else Slurm's default.
set -euo pipefail

die() {
  echo "slurm-study.sh: $*" >&2
  exit 2
}

[ $# -ge 2 ] || die "usage: slurm-study.sh STUDY N [--tasks LIST] [--timeout S] [--poll S] [REACH STUDY OPTIONS...]"
STUDY=$1
N=$2
shift 2
case $STUDY in
  sensors | gaits | consistency | placement) ;;
  *) die "STUDY must be sensors, gaits, consistency or placement, got \`$STUDY'" ;;
esac
[[ $N =~ ^[1-9][0-9]*$ ]] || die "N must be a positive number of shards, got \`$N'"

TASKS=1-$N
TIMEOUT=86400
POLL=5
PASS=()
while [ $# -gt 0 ]; do
  case $1 in
    --tasks)
      [ $# -ge 2 ] || die "--tasks needs a list like 3 or 1,3"
      TASKS=$2
      shift 2
      ;;
    --timeout)
      [ $# -ge 2 ] && [[ $2 =~ ^[0-9]+$ ]] || die "--timeout needs a number of seconds"
      TIMEOUT=$2
      shift 2
      ;;
    --poll)
      [ $# -ge 2 ] && [[ $2 =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--poll needs a number of seconds"
      POLL=$2
      shift 2
      ;;
    --shard | --shard=* | --out | --out=* | --jobs | --jobs=*)
      die "$1 is set by this script (one shard per task, --jobs 1, --out STUDY/shards/I)"
      ;;
    *)
      PASS+=("$1")
      shift
      ;;
  esac
done
IFS=, read -r -a task_list <<<"$TASKS"
for t in "${task_list[@]}"; do
  if [[ $t =~ ^([0-9]+)-([0-9]+)$ ]]; then
    lo=${BASH_REMATCH[1]} hi=${BASH_REMATCH[2]}
  elif [[ $t =~ ^[0-9]+$ ]]; then
    lo=$t hi=$t
  else
    die "--tasks: \`$t' is not a task number or range"
  fi
  [ "$lo" -ge 1 ] && [ "$hi" -le "$N" ] && [ "$lo" -le "$hi" ] ||
    die "--tasks: \`$t' is outside 1..$N"
done

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ -z "${REACH:-}" ]; then
  if command -v reach >/dev/null 2>&1; then
    REACH=$(command -v reach)
  elif [ -x "$here/../target/release/reach" ]; then
    REACH=$here/../target/release/reach
  else
    die "no reach binary: set REACH, put reach on PATH, or cargo build --release -p reach-cli"
  fi
fi
REACH=$(cd "$(dirname "$REACH")" && pwd)/$(basename "$REACH")
[ -x "$REACH" ] || die "REACH=$REACH is not executable"
if [ -z "${SLURM_CONF:-}" ]; then
  local_conf=${REACH_SLURM_STATE:-/var/lib/reach-slurm}/etc/slurm.conf
  [ -f "$local_conf" ] && export SLURM_CONF=$local_conf
fi
command -v sbatch >/dev/null 2>&1 || die "sbatch not found (no Slurm client; scripts/slurm-local.sh start sets one up)"

OUT=$PWD/$STUDY
mkdir -p "$OUT/shards" "$OUT/logs"

# The batch script, with this invocation's arguments baked in (quoted once, here).
job=$OUT/job.sh
{
  echo '#!/usr/bin/env bash'
  echo "# Written by scripts/slurm-study.sh: one shard of \`reach study $STUDY' per array task."
  echo 'set -euo pipefail'
  printf 'exec %q study %q' "$REACH" "$STUDY"
  for a in "${PASS[@]}"; do printf ' %q' "$a"; done
  # shellcheck disable=SC2016 # $SLURM_ARRAY_TASK_ID is for the job to expand
  printf ' --jobs 1 --shard "$SLURM_ARRAY_TASK_ID/%s" --out %q/"$SLURM_ARRAY_TASK_ID"\n' "$N" "$OUT/shards"
} >"$job.tmp"
chmod +x "$job.tmp"
mv "$job.tmp" "$job"

submitted=$(sbatch --parsable --array="$TASKS" --ntasks=1 --cpus-per-task=1 \
  --job-name="reach-$STUDY" --chdir="$OUT" --output="$OUT/logs/%A_%a.log" --open-mode=append "$job")
JOB=${submitted%%;*}
echo "submitted job array $JOB (tasks $TASKS of $N) for reach study $STUDY into $OUT"

# Poll until every task has been seen in a terminal state. squeue forgets a finished task after
# MinJobAge (300 s by default), so each task's last state seen is kept here; a task that vanishes
# unseen ends as UNKNOWN and the merge decides.
declare -A state=()
expect=()
for t in "${task_list[@]}"; do
  if [[ $t =~ ^([0-9]+)-([0-9]+)$ ]]; then
    for ((i = BASH_REMATCH[1]; i <= BASH_REMATCH[2]; i++)); do expect+=("$i"); done
  else
    expect+=("$t")
  fi
done
terminal() {
  case $1 in
    COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | PREEMPTED | BOOT_FAIL | DEADLINE | OUT_OF_MEMORY | UNKNOWN) return 0 ;;
    *) return 1 ;;
  esac
}
deadline=$((SECONDS + TIMEOUT))
while :; do
  # A failed squeue (controller busy or restarting) skips this poll; "Invalid job id" means the
  # whole array has been purged, which is a (empty) answer.
  if ! listing=$(squeue -h -r -t all -j "$JOB" -o '%K %T' 2>"$OUT/logs/.squeue.err"); then
    if grep -q "Invalid job id" "$OUT/logs/.squeue.err"; then
      listing=""
    else
      if [ $SECONDS -ge $deadline ]; then
        echo "slurm-study.sh: squeue keeps failing: $(cat "$OUT/logs/.squeue.err")" >&2
        exit 1
      fi
      sleep "$POLL"
      continue
    fi
  fi
  seen=()
  while read -r task st; do
    [ -n "${task:-}" ] || continue
    seen+=("$task")
    if [ "${state[$task]:-}" != "$st" ]; then
      echo "task $task: $st"
      state[$task]=$st
    fi
  done <<<"$listing"
  open=0
  for t in "${expect[@]}"; do
    st=${state[$t]:-}
    if [ -n "$st" ] && ! terminal "$st" && [[ " ${seen[*]} " != *" $t "* ]]; then
      echo "task $t: vanished from squeue while $st"
      state[$t]=UNKNOWN
    fi
    terminal "${state[$t]:-PENDING}" || open=$((open + 1))
  done
  [ $open -eq 0 ] && break
  if [ $SECONDS -ge $deadline ]; then
    echo "slurm-study.sh: $open task(s) of job $JOB still not finished after $TIMEOUT s; they keep running (scancel $JOB ends them)" >&2
    exit 1
  fi
  sleep "$POLL"
done

rm -f "$OUT/logs/.squeue.err"
failed=()
for t in "${expect[@]}"; do
  [ "${state[$t]}" = COMPLETED ] || failed+=("$t")
done

# Merge all N shards (a resubmission completes the shards of an earlier submission). Each study
# a shard holds (placement without --sensor has two) is merged into a fresh STUDY/<name>/.
names=()
for d in "$OUT"/shards/*/*/; do
  [ -f "$d/study.json" ] || continue
  name=$(basename "$d")
  [[ " ${names[*]} " == *" $name "* ]] || names+=("$name")
done
incomplete=0
for name in "${names[@]}"; do
  dirs=()
  for ((i = 1; i <= N; i++)); do
    if [ -f "$OUT/shards/$i/$name/study.json" ]; then
      dirs+=("$OUT/shards/$i/$name")
    else
      echo "slurm-study.sh: shard $i of $name never started" >&2
      incomplete=1
    fi
  done
  rm -rf "$OUT/${name:?}"
  "$REACH" study merge --out "$OUT/$name" "${dirs[@]}"
  if [ ! -f "$OUT/$name/runs.csv" ]; then
    echo "slurm-study.sh: $name is incomplete after the merge" >&2
    incomplete=1
  fi
done
[ ${#names[@]} -gt 0 ] || {
  echo "slurm-study.sh: no shard wrote a study (see $OUT/logs/)" >&2
  incomplete=1
}

if [ ${#failed[@]} -gt 0 ]; then
  list=$(
    IFS=,
    echo "${failed[*]}"
  )
  echo "slurm-study.sh: task(s) $list of job $JOB did not complete ($(for t in "${failed[@]}"; do printf '%s=%s ' "$t" "${state[$t]}"; done | sed 's/ $//')); logs in $OUT/logs/" >&2
  resub="$0 $STUDY $N --tasks $list"
  for a in "${PASS[@]}"; do resub+=" $(printf '%q' "$a")"; done
  echo "slurm-study.sh: resubmit them (finished runs are kept): $resub" >&2
  exit 1
fi
[ $incomplete -eq 0 ] || exit 1
echo "merged: $(for n in "${names[@]}"; do printf '%s ' "$OUT/$n"; done | sed 's/ $//')"
