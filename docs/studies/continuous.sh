#!/bin/sh
# The continuous-control study (docs/continuous.md): LPOPL with the SAC learner
# against SAC-L (dqn-l with --learner sac) on the zones world's sequence tasks
# (TASKS: another set, e.g. zones-interleaving), layouts 0-2 x seeds 0-2, STEPS
# training steps each (default 15 000: about five minutes an LPOPL run on a shared
# 2-core machine).
#
#   sh docs/studies/continuous.sh            # every run (skips the finished ones)
#   python3 docs/studies/continuous_figure.py runs-continuous docs/continuous.svg
#
# A run whose summary.json exists is skipped, and an interrupted one resumes from
# its checkpoint, so the script can be stopped and started again. TASKS, STEPS,
# LAYOUTS, SEEDS, ALGOS and OUT may be set, and EXTRA adds flags to every run (the
# learning-rate variant of docs/continuous.md: OUT=runs-continuous-lr STEPS=20000
# EXTRA="--set sac.lr=0.001 --threads 1"); the runs are niced (the machine is
# shared).
set -e
L=${LPOPL:-target/release/lpopl}
OUT=${OUT:-runs-continuous}
STEPS=${STEPS:-15000}
TASKS=${TASKS:-zones-sequence}
TEST_EVERY=${TEST_EVERY:-1000}
# Seed by seed, so that a partial study has every layout at the same seeds.
for seed in ${SEEDS:-0 1 2}; do
    for layout in ${LAYOUTS:-0 1 2}; do
        for algo in ${ALGOS:-lpopl dqn-l}; do
            run=$OUT/$TASKS/$algo/map$layout/seed$seed
            [ -f "$run/summary.json" ] && continue
            nice -n 10 $L train --world zones --learner sac --algo "$algo" \
                --tasks "$TASKS" --layout "$layout" --seed "$seed" \
                --steps "$STEPS" --test-every "$TEST_EVERY" --checkpoint-every 5000 \
                --quiet --out "$run" ${EXTRA:-}
        done
    done
done
