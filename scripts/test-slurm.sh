#!/usr/bin/env bash
# End-to-end test of docs/cluster.md: the grid on a one-node Slurm and with GNU
# parallel, each interrupted midway and finished, against the same grid run
# locally with `lpopl reproduce`.
#
#   1. the grid locally (`lpopl reproduce --jobs 2`): the reference;
#   2. a one-node Slurm cluster up (scripts/slurm-cluster.sh, which installs it);
#   3. `lpopl reproduce --slurm` writes the array script, `sbatch` submits it, one
#      running task is requeued midway (`scontrol requeue`); every task must end
#      COMPLETED, every run done, `lpopl report` equal to the reference's and every
#      curve.csv byte-identical;
#   4. the lock: a one-run array task submitted again while its first instance
#      holds the run (suspended midway: a stalled task, a retry that came too
#      early) fails at once with "is in use"; the first is cancelled (`scancel`, a lost task), and the next pass resumes the
#      run from its checkpoint to the reference's curve;
#   5. GNU parallel on `lpopl reproduce --list` with a --joblog, stopped midway and
#      resumed (--resume-failed), checked the same way;
#   6. the cluster down, no daemon left.
#
# Needs root (it installs slurm-wlm, munge and parallel where missing). Uses
# $LPOPL_BIN, default target/debug/lpopl (`cargo test` builds it). Keeps its files
# with KEEP=1 (else removes them). Prints the wall time at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
T0=$(date +%s)

BIN=$(realpath "${LPOPL_BIN:-target/debug/lpopl}")
[ -x "$BIN" ] || {
  echo "error: $BIN is missing (cargo build, or set LPOPL_BIN)" >&2
  exit 1
}
# `lpopl reproduce --list` prints commands that call `lpopl`: this one.
PATH=$(dirname "$BIN"):$PATH
export PATH
[ "$(id -u)" -eq 0 ] || {
  echo "error: must run as root (it installs Slurm and starts its daemons)" >&2
  exit 1
}

# 2 algorithms × 2 maps × 2 seeds = 8 tabular runs of about 5 s each (debug build,
# idle machine), checkpointed every 20 000 steps so that an interruption has one
# to resume from; a test every 100 steps, so 6000 curve rows a run.
STEPS=600000
# shellcheck disable=SC2054 # the commas are lpopl's lists
GRID=(--experiment sequence --algos lpopl,hrl-e --maps 0,5 --seeds 2 --learner tabular --steps "$STEPS")
TRAIN=(-- --checkpoint-every 20000)
TASKS=4

WORK=$(mktemp -d /tmp/lpopl-test-slurm.XXXXXX)
LOCAL=$WORK/local
SL=$WORK/slurm
LK=$WORK/lock
PAR=$WORK/parallel
CLUSTER_UP=0

log() { echo "== [$(($(date +%s) - T0))s] $*"; }
fail() {
  echo "FAIL: $*" >&2
  exit 1
}
cleanup() {
  local rc=$?
  if [ "$rc" -ne 0 ] && [ "$CLUSTER_UP" -eq 1 ]; then
    echo "--- squeue / task output / slurmctld log on failure:" >&2
    squeue >&2 || true
    tail -n 20 "$SL"/slurm/*.out "$LK"/slurm/*.out >&2 2>/dev/null || true
    tail -n 20 /var/lib/lpopl-slurm/log/slurmctld.log >&2 || true
  fi
  if [ "$CLUSTER_UP" -eq 1 ]; then
    scripts/slurm-cluster.sh down || true
  fi
  if [ "${KEEP:-0}" = 1 ]; then
    echo "kept $WORK" >&2
  else
    rm -rf "$WORK"
  fi
  exit "$rc"
}
trap cleanup EXIT

# wait_for SECONDS WHAT COMMAND…: polls COMMAND every 0.2 s until it succeeds.
wait_for() {
  local limit=$1 what=$2 end
  shift 2
  end=$(($(date +%s) + limit))
  until "$@"; do
    [ "$(date +%s)" -lt "$end" ] || fail "waited ${limit}s for: $what"
    sleep 0.2
  done
}

# The run folders of the grid (or of `--shard I/N`) under root $1, in grid order.
run_dirs() {
  local root=$1
  shift
  "$BIN" reproduce --list --out "$root" "${GRID[@]}" "$@" "${TRAIN[@]}" |
    sed -E 's/.* --out ([^ ]+) .*/\1/'
}
# Started: a checkpoint written, no summary yet.
started() { [ -e "$1/checkpoint.bin" ] && [ ! -e "$1/summary.json" ]; }
# Running midway: started, a quarter of the curve written.
midway() { started "$1" && [ "$(wc -l <"$1/curve.csv")" -gt $((STEPS / 100 / 4)) ]; }
count_done() { find "$1" -name summary.json | wc -l; }
# "field" of `scontrol show job -o` for job $1, e.g. JobState.
job_field() { scontrol show job -o "$1" | tr ' ' '\n' | sed -n "s/^$2=//p" | head -n1; }
job_gone() { [ -z "$(squeue -h -j "$1" -o %i 2>/dev/null)" ]; }
job_running() { [ "$(job_field "$1" JobState)" = RUNNING ]; }

# `lpopl report` of root $1 without what measures time (the wall-time column and
# the compute-time line), which differs between any two runs.
report() {
  "$BIN" report "$1" | awk -F'|' -v OFS='|' '
    /compute time/ { next }
    /^\|/ { if (!c) for (i = 1; i <= NF; i++) if ($i ~ /wall time/) c = i
             if (c) { for (i = c; i < NF; i++) $i = $(i + 1); NF-- } }
    { print }'
}

# Every run of root $1 done, its report equal to the reference's, every curve.csv
# byte-identical.
check_like_local() {
  local root=$1 n d rel
  n=$(count_done "$root")
  [ "$n" -eq "$RUNS" ] || fail "$root: $n of $RUNS runs done"
  [ -z "$("$BIN" reproduce --list --pending --out "$root" "${GRID[@]}" "${TRAIN[@]}")" ] ||
    fail "$root: reproduce --list --pending still lists runs"
  report "$root" >"$root.report"
  diff -u "$WORK/local.report" "$root.report" || fail "$root: lpopl report differs from the local run's"
  while read -r d; do
    rel=${d#"$LOCAL"/}
    cmp "$d/curve.csv" "$root/$rel/curve.csv" || fail "$rel/curve.csv differs"
  done < <(run_dirs "$LOCAL")
  echo "$root: $n of $RUNS runs done; lpopl report identical to the local run's; $RUNS curve.csv byte-identical"
}

log "lpopl: $BIN ($("$BIN" --version)); $(nproc) CPUs; $(lscpu | sed -n 's/^Model name: *//p')"
RUNS=$(run_dirs "$LOCAL" | wc -l)
log "the grid: $RUNS runs: ${GRID[*]} ${TRAIN[*]}"

log "1. the grid locally: lpopl reproduce --jobs 2"
"$BIN" reproduce --out "$LOCAL" --jobs 2 "${GRID[@]}" "${TRAIN[@]}"
"$BIN" report "$LOCAL"
report "$LOCAL" >"$WORK/local.report"

log "2. the cluster up: scripts/slurm-cluster.sh up"
CLUSTER_UP=1
scripts/slurm-cluster.sh up
eval "$(scripts/slurm-cluster.sh env)"

log "3. the grid as a job array: lpopl reproduce --slurm --array-tasks $TASKS"
"$BIN" reproduce --slurm --array-tasks "$TASKS" --out "$SL" "${GRID[@]}" "${TRAIN[@]}" >"$WORK/grid.sh"
cat "$WORK/grid.sh"
JOB=$(sbatch --parsable "$WORK/grid.sh")
log "submitted job array $JOB (tasks 0-$((TASKS - 1)))"
VICTIM=${JOB}_0
FIRST=$(run_dirs "$SL" --shard "0/$TASKS" | head -n1)
wait_for 600 "task $VICTIM running, ${FIRST#"$SL"/} midway" \
  eval 'job_running "$VICTIM" && midway "$FIRST"'
rows=$(($(wc -l <"$FIRST/curve.csv") - 1))
squeue -j "$JOB"
log "preempting task $VICTIM: scontrol requeue (its run ${FIRST#"$SL"/} has $rows curve rows)"
scontrol requeue "$VICTIM"
wait_for 60 "task $VICTIM requeued" eval '[ "$(job_field "$VICTIM" JobState)" = PENDING ]'
log "task $VICTIM: state $(job_field "$VICTIM" JobState), restarts $(job_field "$VICTIM" Restarts), \
may start at $(job_field "$VICTIM" StartTime) (Slurm holds a requeued job back); \
releasing it now: scontrol update JobId=$VICTIM StartTime=now"
scontrol update JobId="$VICTIM" StartTime=now
wait_for 900 "job array $JOB to finish" job_gone "$JOB"
log "job array $JOB finished:"
scontrol show job -o "$JOB" | while read -r line; do
  t=$(tr ' ' '\n' <<<"$line" | sed -n 's/^ArrayTaskId=//p')
  st=$(tr ' ' '\n' <<<"$line" | sed -n 's/^JobState=//p')
  rs=$(tr ' ' '\n' <<<"$line" | sed -n 's/^Restarts=//p')
  rt=$(tr ' ' '\n' <<<"$line" | sed -n 's/^RunTime=//p')
  echo "  task $t: $st, restarts $rs, last run time $rt"
  [ "$st" = COMPLETED ] || fail "task $t is $st"
done
[ "$(job_field "$VICTIM" Restarts)" -ge 1 ] || fail "task $VICTIM was not restarted"
grep -H "resuming from the checkpoint" "$FIRST/run.log" ||
  fail "${FIRST#"$SL"/} did not resume from its checkpoint after the requeue"
check_like_local "$SL"

log "4. the lock: a task retried while its first instance still trains"
GRID1=(--experiment sequence --algos lpopl --maps 0 --seeds 1 --learner tabular --steps "$STEPS")
"$BIN" reproduce --slurm --out "$LK" "${GRID1[@]}" "${TRAIN[@]}" >"$WORK/lock.sh"
RUN1=$LK/sequence/lpopl/map0/seed0
A=$(sbatch --parsable "$WORK/lock.sh")
wait_for 600 "job $A running, its run started" eval 'job_running "${A}_0" && started "$RUN1"'
# Suspended (SIGSTOP), the first instance holds the run folder's lock as long as
# the test needs, however fast the machine: a stalled task, still alive.
scontrol suspend "${A}_0"
log "job $A trains ${RUN1#"$LK"/} ($(($(wc -l <"$RUN1/curve.csv") - 1)) curve rows), suspended: \
$(job_field "${A}_0" JobState); submitting the same task again (the early retry)"
B=$(sbatch --parsable "$WORK/lock.sh")
wait_for 300 "job $B to end" job_gone "$B"
bstate=$(job_field "${B}_0" JobState)
log "retry $B: $bstate, exit $(job_field "${B}_0" ExitCode), run time $(job_field "${B}_0" RunTime); its output:"
cat "$LK/slurm/${B}_0.out"
[ "$bstate" = FAILED ] || fail "the retry $B is $bstate, not FAILED"
grep -q "is in use" "$LK/slurm/${B}_0.out" || fail "the retry's output does not say 'is in use'"
[ "$(job_field "${A}_0" JobState)" = SUSPENDED ] || fail "the first instance $A is not suspended"
grep -q "is in use" "$RUN1/run.log" && fail "the retry wrote into the first instance's run.log"
log "the first instance $A is still there (suspended); cancelling it (a lost task): scancel"
scancel "$A"
wait_for 60 "job $A to end" job_gone "$A"
[ ! -e "$RUN1/summary.json" ] || fail "${RUN1#"$LK"/} finished before it was cancelled"
log "the next pass: sbatch again"
C=$(sbatch --parsable "$WORK/lock.sh")
wait_for 600 "job $C to finish" job_gone "$C"
[ "$(job_field "${C}_0" JobState)" = COMPLETED ] || fail "the next pass $C is $(job_field "${C}_0" JobState)"
grep -H "resuming from the checkpoint" "$RUN1/run.log" || fail "the next pass did not resume"
cmp "$LOCAL/sequence/lpopl/map0/seed0/curve.csv" "$RUN1/curve.csv" ||
  fail "${RUN1#"$LK"/}/curve.csv differs from the local run's"
log "the next pass $C: COMPLETED; curve.csv byte-identical to the local run's"

log "5. GNU parallel with a joblog, stopped midway and resumed"
if ! command -v parallel >/dev/null; then
  log "installing parallel (apt-get)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq parallel >/dev/null ||
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq parallel >/dev/null; }
fi
mkdir -p "$PAR"
# docs/cluster.md pipes the list into parallel; here it goes through a file, so
# that $! is parallel's pid.
pass() {
  "$BIN" reproduce --list --out "$PAR" "${GRID[@]}" "${TRAIN[@]}" >"$WORK/parallel.list"
  parallel --will-cite -j 2 --joblog "$PAR/parallel.log" --resume-failed <"$WORK/parallel.list"
}
"$BIN" reproduce --list --out "$PAR" "${GRID[@]}" "${TRAIN[@]}" >"$WORK/parallel.list"
parallel --will-cite -j 2 --joblog "$PAR/parallel.log" --resume-failed <"$WORK/parallel.list" \
  >"$WORK/parallel-1.out" 2>&1 &
PASS=$!
# shellcheck disable=SC2034 # used in the eval below
THIRD=$(run_dirs "$PAR" | sed -n 3p)
wait_for 600 "two runs done and the third midway under parallel" \
  eval '[ "$(count_done "$PAR")" -ge 2 ] && midway "$THIRD"'
# GNU parallel: the first TERM stops new jobs, the second kills the running ones.
kill -TERM "$PASS"
sleep 0.5
kill -TERM "$PASS" 2>/dev/null || true
wait "$PASS" || true
n=$(count_done "$PAR")
log "stopped parallel: $n of $RUNS runs done; the joblog:"
cut -f 1,7,8 "$PAR/parallel.log"
[ "$n" -lt "$RUNS" ] || fail "parallel was not stopped midway"
log "resuming: the same command"
pass >"$WORK/parallel-2.out" 2>&1
log "the joblog (sequence, exit value, signal):"
cut -f 1,7,8 "$PAR/parallel.log"
[ "$(awk -F'\t' 'NR > 1 && $7 == 0 { print $1 }' "$PAR/parallel.log" | sort -u | wc -l)" -eq "$RUNS" ] ||
  fail "the joblog does not show all $RUNS commands succeeded"
grep "resuming from the checkpoint" "$WORK/parallel-2.out" ||
  fail "no run resumed from its checkpoint in the second pass"
check_like_local "$PAR"
lines=$(wc -l <"$PAR/parallel.log")
pass
[ "$(wc -l <"$PAR/parallel.log")" -eq "$lines" ] || fail "a third pass ran jobs again"
log "a third pass ran nothing (the joblog is unchanged)"

log "6. the cluster down"
scripts/slurm-cluster.sh down
CLUSTER_UP=0
for d in slurmctld slurmd slurmstepd munged; do
  if pgrep -x "$d" >/dev/null; then fail "$d still runs after down"; fi
done
log "no slurmctld, slurmd, slurmstepd or munged left"
log "all checks passed in $(($(date +%s) - T0)) s"
