#!/bin/sh
# The zones benchmark (docs/benchmarks.md): the field's protocol on LPOPL-SAC runs
# of `lpopl train --world zones` (a new layout every episode, the primitives of
# zones-train, one thread), one per seed, the benchmark tasks composed zero-shot.
#
#   sh docs/studies/zones.sh train     # SEEDS (default 0 1 2 3 4), STEPS each (150000),
#                                      # SET: settings, `--set` each (e.g. "sac.lr=0.001")
#   sh docs/studies/zones.sh eval      # each seed: DeepLTL's six tasks (EPISODES, 500) and
#                                      # the held-out set tasks/zones/heldout.ltl (HELDOUT, 100)
#   sh docs/studies/zones.sh curve     # seed 0 again at CURVE_STEPS (20000 50000 100000),
#                                      # the benchmark tasks at HELDOUT episodes
#   sh docs/studies/zones.sh table     # the table beside the published numbers, the figure
#
# EVAL_FLAGS passes flags to every evaluation (e.g. "--depth 2"). Every run and
# every evaluation is skipped when its result exists, so the script can be
# stopped and started again; a run folder is never overwritten. OUT (default
# runs-zones) holds runs/seedS and eval/seedS.
set -e
L=${LPOPL:-target/release/lpopl}
OUT=${OUT:-runs-zones}
SEEDS=${SEEDS:-0 1 2 3 4}
STEPS=${STEPS:-150000}
SET=${SET:-}
EPISODES=${EPISODES:-500}
HELDOUT=${HELDOUT:-100}
CURVE_STEPS=${CURVE_STEPS:-20000 50000 100000}
EVAL_FLAGS=${EVAL_FLAGS:-}

# train DIR SEED: one run, unless DIR holds a finished one.
train() {
    [ -s "$1/summary.json" ] && return
    sets=""
    for s in $SET; do sets="$sets --set $s"; done
    # shellcheck disable=SC2086
    $L train --world zones --steps "$STEPS" --test-every 10000 --threads 1 \
        --seed "$2" $sets --save --quiet --out "$1"
}

# evaluate RUN FILE EPISODES OUT.json, unless OUT.json exists.
evaluate() {
    [ -s "$4" ] && return
    # shellcheck disable=SC2086
    $L eval --load "$1" --tasks "$2" --episodes "$3" $EVAL_FLAGS --json > "$4.tmp" && mv "$4.tmp" "$4"
}

case "$1" in
train)
    for s in $SEEDS; do train "$OUT/runs/seed$s" "$s"; done ;;
eval)
    for s in $SEEDS; do
        mkdir -p "$OUT/eval/seed$s"
        evaluate "$OUT/runs/seed$s" tasks/zones-bench.ltl "$EPISODES" "$OUT/eval/seed$s/bench.json"
        evaluate "$OUT/runs/seed$s" tasks/zones/heldout.ltl "$HELDOUT" "$OUT/eval/seed$s/heldout.json"
    done ;;
curve)
    for n in $CURVE_STEPS; do
        train "$OUT/runs/curve$n" 0 "$n"
        mkdir -p "$OUT/eval/curve"
        evaluate "$OUT/runs/curve$n" tasks/zones-bench.ltl "$HELDOUT" "$OUT/eval/curve/bench$n.json"
    done ;;
table)
    python3 docs/studies/letter_table.py --world zones --runs "$OUT"/runs/seed* -- "$OUT"/eval/seed*/bench.json
    python3 docs/studies/letter_heldout.py "$OUT"/eval/seed*/heldout.json
    python3 docs/studies/letter_figure.py --world zones "$OUT" docs/zones-steps.svg ;;
*)
    sed -n '2,17p' "$0"; exit 2 ;;
esac
