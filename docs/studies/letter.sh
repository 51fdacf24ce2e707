#!/bin/sh
# The letter-world benchmark (docs/benchmarks.md): the field's protocol on the
# runs of `lpopl train --world letter`, one per seed.
#
#   sh docs/studies/letter.sh train     # SEEDS (default 0 1 2 3 4), STEPS each (100000, the
#                                       # default), the default family letter-train-pairs
#   sh docs/studies/letter.sh eval      # each seed: the five benchmark tasks (EPISODES, 500),
#                                       # the held-out sets and the non-myopic set (HELDOUT, 100)
#   sh docs/studies/letter.sh curve     # seed 0 again at CURVE_STEPS (5000 10000 20000 40000),
#                                       # the benchmark tasks at HELDOUT episodes
#   sh docs/studies/letter.sh small     # SEEDS at SMALL_STEPS (400000) with the smaller family
#                                       # letter-train (156 primitives), the benchmark tasks
#                                       # (planned without waypoints, as first measured)
#   sh docs/studies/letter.sh omega     # each seed: the tasks that never end
#                                       # (tasks/letter-omega.ltl, EPISODES), composed
#   sh docs/studies/letter.sh table     # the tables of docs/benchmarks.md, and its figure
#
# A run of fewer steps is the beginning of a longer run of the same seed (the
# same random streams, step for step), so `curve` measures seed 0's agent as it
# was after those steps. Every run and every evaluation is skipped when its
# result exists, so the script can be stopped and started again; a run folder is
# never overwritten. OUT (default runs-letter) holds runs/seedS and eval/seedS.
set -e
L=${LPOPL:-target/release/lpopl}
OUT=${OUT:-runs-letter}
SEEDS=${SEEDS:-0 1 2 3 4}
STEPS=${STEPS:-100000}
EPISODES=${EPISODES:-500}
HELDOUT=${HELDOUT:-100}
CURVE_STEPS=${CURVE_STEPS:-5000 10000 20000 40000}
SMALL_STEPS=${SMALL_STEPS:-400000}
SETS="reach avoid disjunction nested"
T=tasks/letter

# train DIR SEED STEPS [FLAGS...]: one run, unless DIR holds a finished one.
train() {
    [ -s "$1/summary.json" ] && return
    d=$1 s=$2 n=$3
    shift 3
    $L train --world letter --steps "$n" --test-every 20000 --seed "$s" --save --quiet --out "$d" "$@"
}

# protocol RUN DIR: the benchmark tasks, the held-out and the non-myopic sets.
protocol() {
    mkdir -p "$2"
    evaluate "$1" tasks/letter-bench.ltl "$EPISODES" "$2/bench.json"
    for set in $SETS; do
        evaluate "$1" "$T/heldout-$set.ltl" "$HELDOUT" "$2/heldout-$set.json"
    done
    evaluate "$1" "$T/nonmyopic.ltl" "$HELDOUT" "$2/heldout-nonmyopic.json"
}

# evaluate RUN FILE EPISODES OUT.json [FLAGS...], unless OUT.json exists.
evaluate() {
    [ -s "$4" ] && return
    r=$1 t=$2 n=$3 o=$4
    shift 4
    $L eval --load "$r" --tasks "$t" --episodes "$n" "$@" --json > "$o.tmp" && mv "$o.tmp" "$o"
}

case "$1" in
train)
    for s in $SEEDS; do train "$OUT/runs/seed$s" "$s" "$STEPS"; done ;;
eval)
    for s in $SEEDS; do protocol "$OUT/runs/seed$s" "$OUT/eval/seed$s"; done ;;
small)
    for s in $SEEDS; do
        train "$OUT/runs/f156-seed$s" "$s" "$SMALL_STEPS" --tasks letter-train
        mkdir -p "$OUT/eval/f156-seed$s"
        evaluate "$OUT/runs/f156-seed$s" tasks/letter-bench.ltl "$EPISODES" "$OUT/eval/f156-seed$s/bench.json" \
            --waypoints off
    done ;;
curve)
    for n in $CURVE_STEPS; do
        train "$OUT/runs/curve$n" 0 "$n"
        mkdir -p "$OUT/eval/curve"
        evaluate "$OUT/runs/curve$n" tasks/letter-bench.ltl "$HELDOUT" "$OUT/eval/curve/bench$n.json"
    done ;;
omega)
    for s in $SEEDS; do
        mkdir -p "$OUT/eval/seed$s"
        evaluate "$OUT/runs/seed$s" tasks/letter-omega.ltl "$EPISODES" "$OUT/eval/seed$s/omega.json" \
            --semantics ltl
    done ;;
table)
    if [ -s "$OUT/eval/seed0/omega.json" ]; then
        python3 docs/studies/letter_omega_table.py "$OUT"/eval/seed*/omega.json
    fi
    python3 docs/studies/letter_table.py --runs "$OUT"/runs/seed* -- "$OUT"/eval/seed*/bench.json
    python3 docs/studies/letter_heldout.py "$OUT"/eval/seed*/heldout-*.json
    if [ -d "$OUT/runs/f156-seed0" ]; then
        python3 docs/studies/letter_table.py --runs "$OUT"/runs/f156-seed* -- "$OUT"/eval/f156-seed*/bench.json
    fi
    python3 docs/studies/letter_figure.py "$OUT" docs/letter-steps.svg ;;
*)
    sed -n '2,22p' "$0"; exit 2 ;;
esac
