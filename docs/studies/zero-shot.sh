#!/bin/sh
# The zero-shot composition study (docs/zero-shot.md): LPOPL agents trained on
# mixed tasks, tested on the held-out sets of five shapes, by exact coverage
# (--compose off), by composition with exit models (--compose safe) and by
# LTL-Transfer's relaxed rule (--compose relaxed).
#
#   sh docs/studies/zero-shot.sh must    # tabular, 50 mixed tasks, map 0, seeds 0-2
#   sh docs/studies/zero-shot.sh grid    # tabular, 10-50 tasks, maps 0 1 5 6, seeds 0-2
#   sh docs/studies/zero-shot.sh dqn     # DQN, 50 mixed tasks, map 0, seed 0 (STEPS, default 120000)
#   sh docs/studies/zero-shot.sh slip    # tabular, 50 mixed tasks, map 0, seed 0: the safe
#                                        # rule at TOLERANCES under TOL_SLIPS, and relaxed
#   sh docs/studies/zero-shot.sh grid-slip  # the grid's agents under slip 0.2 (GRID_SLIP),
#                                        # the safe rule at tolerance 0 and 0.2, 10 episodes
#   python3 docs/studies/zero_shot_summary.py runs-zeroshot
#
# Every run and every evaluation is skipped when its result exists, so the script
# can be stopped and started again. SLIPS and EPISODES (at slip > 0) may be set;
# EVAL puts the evaluations elsewhere than $OUT/eval (the runs stay read-only);
# EVAL_FLAGS passes flags to every composed evaluation (e.g. "--waypoints on").
set -e
L=${LPOPL:-target/release/lpopl}
OUT=${OUT:-runs-zeroshot}
EVAL=${EVAL:-$OUT/eval}
T=${TASKS:-tasks/zero-shot}
SLIPS=${SLIPS:-0 0.2 0.4}
EPISODES=${EPISODES:-20}
EVAL_FLAGS=${EVAL_FLAGS:-}
SHAPES="hard soft soft-strict mixed none"
[ -f "$T/heldout-none.ltl" ] || python3 tasks/generate.py --zero-shot "$T" --seed 0

# evaluate RUN NAME: every shape x rule x slip, JSON into $OUT/eval/NAME/.
evaluate() {
    d=$EVAL/$2
    mkdir -p "$d"
    for slip in $SLIPS; do
        n=1; [ "$slip" = 0 ] || n=$EPISODES
        for shape in $SHAPES; do
            f=$d/off-$shape.json
            [ -s "$f" ] || { $L eval --load "$1" --tasks "$T/heldout-$shape.ltl" --compose off --json > "$f.tmp" && mv "$f.tmp" "$f"; }
            for rule in ${RULES:-safe relaxed}; do
                f=$d/$rule-slip$slip-$shape.json
                [ -s "$f" ] && continue
                # shellcheck disable=SC2086
                $L eval --load "$1" --tasks "$T/heldout-$shape.ltl" --compose $rule \
                    --slip "$slip" --episodes $n $EVAL_FLAGS --json > "$f.tmp" && mv "$f.tmp" "$f"
            done
        done
    done
}

# tolerances RUN NAME: the safe rule at every tolerance of TOLERANCES (0 is
# evaluate's) under every slip of TOL_SLIPS, JSON into $EVAL/NAME/.
tolerances() {
    d=$EVAL/$2
    mkdir -p "$d"
    for slip in ${TOL_SLIPS:-0.2 0.4}; do
        for shape in $SHAPES; do
            for tol in ${TOLERANCES:-0.05 0.2 1}; do
                f=$d/safe-tol$tol-slip$slip-$shape.json
                [ -s "$f" ] && continue
                $L eval --load "$1" --tasks "$T/heldout-$shape.ltl" --tolerance "$tol" \
                    --slip "$slip" --episodes "$EPISODES" --json > "$f.tmp" && mv "$f.tmp" "$f"
            done
        done
    done
}

# train SIZE MAP SEED: a tabular run of 1 M steps, saved; prints its folder (the
# training's own report goes to stderr).
train() {
    run=$OUT/tabular/mixed$1/map$2/seed$3
    [ -f "$run/agent.bin" ] || $L train --learner tabular --tasks "$T/train-mixed-$1.ltl" --map "$2" \
        --seed "$3" --steps 1000000 --test-every 10000 --save --quiet --out "$run" >&2
    echo "$run"
}

case "$1" in
must)
    for s in ${SEEDS:-0 1 2}; do
        run=$(train 50 0 "$s")
        evaluate "$run" "tabular-mixed50-map0-seed$s"
    done ;;
grid)
    for m in ${MAPS:-0 1 5 6}; do for k in ${SIZES:-10 20 30 40 50}; do for s in ${SEEDS:-0 1 2}; do
        run=$(train "$k" "$m" "$s")
        evaluate "$run" "tabular-mixed$k-map$m-seed$s"
    done; done; done ;;
dqn)
    run=$OUT/dqn/mixed50/map0/seed0
    [ -f "$run/agent.bin" ] || nice $L train --tasks "$T/train-mixed-50.ltl" --map 0 --seed 0 \
        --steps "${STEPS:-120000}" --test-every 5000 --threads 1 --save --quiet --out "$run" >&2
    evaluate "$run" "dqn-mixed50-map0-seed0" ;;
grid-slip)
    for m in ${MAPS:-0 1 5 6}; do for k in ${SIZES:-10 20 30 40 50}; do for s in ${SEEDS:-0 1 2}; do
        run=$(train "$k" "$m" "$s")
        SLIPS=${GRID_SLIP:-0.2} RULES=safe EPISODES=${EPISODES_GRID:-10} evaluate "$run" "tabular-mixed$k-map$m-seed$s"
        TOL_SLIPS=${GRID_SLIP:-0.2} TOLERANCES=0.2 EPISODES=${EPISODES_GRID:-10} tolerances "$run" "tabular-mixed$k-map$m-seed$s"
    done; done; done ;;
slip)
    run=$(train 50 0 0)
    SLIPS="0 ${TOL_SLIPS:-0.2 0.4}" evaluate "$run" tabular-mixed50-map0-seed0
    tolerances "$run" tabular-mixed50-map0-seed0 ;;
*)
    echo "usage: sh docs/studies/zero-shot.sh must|grid|grid-slip|dqn|slip" >&2; exit 2 ;;
esac
