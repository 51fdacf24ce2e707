#!/bin/sh
# The new-tasks study (docs/new-tasks.md): train LPOPL on the sequence tasks, then
# (a) zero-shot on the interleaving tasks, (b) warm-started on them against a cold
# start; and a larger generated task set with held-out tasks.
#
#   sh docs/studies/new-tasks.sh tabular     # maps 0-9 x 3 seeds, tabular (minutes)
#   sh docs/studies/new-tasks.sh dqn         # maps 0 and 5 x 3 seeds, DQN (hours on 2 cores)
#   SEEDS="1 2" sh docs/studies/new-tasks.sh dqn   # only some seeds
#   sh docs/studies/new-tasks.sh large       # the generated set, tabular
#   python3 docs/studies/new_tasks_summary.py runs-newtasks
#
# Every run is resumable and a finished one is skipped, so the script can be
# stopped and started again.
set -e
L=${LPOPL:-target/release/lpopl}
OUT=${OUT:-runs-newtasks}
case "$1" in
tabular)
    for m in 0 1 2 3 4 5 6 7 8 9; do for s in 0 1 2; do
        seq=$OUT/tabular/sequence/lpopl/map$m/seed$s
        $L train --learner tabular --tasks sequence --map $m --seed $s --save --quiet --out "$seq"
        mkdir -p "$OUT/tabular/zero-shot"
        $L eval --load "$seq" --tasks interleaving --compose off --json > "$OUT/tabular/zero-shot/map$m-seed$s.json"
        $L train --learner tabular --tasks interleaving --map $m --seed $s --init-from "$seq" --quiet \
            --out "$OUT/tabular-warm/interleaving/lpopl/map$m/seed$s"
        $L train --learner tabular --tasks interleaving --map $m --seed $s --quiet \
            --out "$OUT/tabular-cold/interleaving/lpopl/map$m/seed$s"
    done; done ;;
dqn)
    # One lane per map, both at once, one thread each, niced (the machine is shared).
    lane() {
        for s in ${SEEDS:-0 1 2}; do
            seq=$OUT/dqn/sequence/lpopl/map$1/seed$s
            nice $L train --tasks sequence --map $1 --seed $s --threads 1 --save --quiet --out "$seq"
            mkdir -p "$OUT/dqn/zero-shot"
            $L eval --load "$seq" --tasks interleaving --compose off --json > "$OUT/dqn/zero-shot/map$1-seed$s.json"
            nice $L train --tasks interleaving --map $1 --seed $s --threads 1 --init-from "$seq" --quiet \
                --out "$OUT/dqn-warm/interleaving/lpopl/map$1/seed$s"
        done
    }
    lane 0 & lane 5 & wait
    # The cold starts are the DQN grid's runs (docs/data/dqn-grid.tar.xz), same settings.
    mkdir -p "$OUT/dqn-cold"
    tar -xJf docs/data/dqn-grid.tar.xz -C "$OUT/dqn-cold" \
        interleaving/lpopl/map0 interleaving/lpopl/map5 ;;
large)
    mkdir -p "$OUT/large"
    python3 tasks/generate.py --n 50 --seed 0 --held-out 5 --out "$OUT/large/large"
    for m in 0 1 2 3 4 5 6 7 8 9; do for s in 0 1 2; do
        run=$OUT/large/train/lpopl/map$m/seed$s
        $L train --learner tabular --tasks "$OUT/large/large-train.ltl" --map $m --seed $s \
            --steps 300000 --save --quiet --out "$run"
        $L eval --load "$run" --tasks "$OUT/large/large-heldout.ltl" --compose off --json \
            > "$OUT/large/zero-shot-map$m-seed$s.json"
        # Then the held-out tasks learned, warm-started from it and cold.
        $L train --learner tabular --tasks "$OUT/large/large-heldout.ltl" --map $m --seed $s \
            --init-from "$run" --quiet --out "$OUT/large/heldout-warm/lpopl/map$m/seed$s"
        $L train --learner tabular --tasks "$OUT/large/large-heldout.ltl" --map $m --seed $s \
            --quiet --out "$OUT/large/heldout-cold/lpopl/map$m/seed$s"
    done; done ;;
*)
    echo "usage: $0 tabular|dqn|large" >&2; exit 2 ;;
esac
