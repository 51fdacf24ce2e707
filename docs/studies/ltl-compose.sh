#!/bin/sh
# Zero-shot composition of tasks that never end (docs/ltl.md, "Composing tasks
# that never end"): agents trained on `recurrence` (map 0, seed 0: the four runs
# of docs/ltl.md's "Measured", tabular and DQN at slip 0 and 0.1, and tabular
# seeds 1 and 2 at slip 0) plan for the tasks of tasks/recurrence-new.ltl, none
# of which they were trained on, with their sub-tasks as options; each plan
# evaluated exactly.
#
#   sh docs/studies/ltl-compose.sh          # trains (the tabular runs in seconds,
#                                           # the DQN ones in minutes) and evaluates
#
# Then the same tasks and the recurrence set itself from two runs of co-safe
# tasks only (the paper's `sequence` and `interleaving` sets, tabular, 300 000
# steps), with `eval --semantics ltl`.
#
# RUNS (default runs/ltl-compose) holds the runs, OUT (default
# docs/data/ltl/compose) the evaluations: OPTIONS-at-SLIP.json, OPTIONS the run
# (options learned at slip 0 or 0.1) and SLIP the world's slip at evaluation;
# cosafe-SET-TASKS-at-SLIP.json for the co-safe runs. A finished run or
# evaluation is kept; the tables are printed from OUT.
set -e
L=${LPOPL:-target/release/lpopl}
RUNS=${RUNS:-runs/ltl-compose}
OUT=${OUT:-docs/data/ltl/compose}
NEW=tasks/recurrence-new.ltl
mkdir -p "$OUT"

train() { # NAME FLAGS...
    name=$1; shift
    [ -s "$RUNS/$name/summary.json" ] || $L train --semantics ltl --tasks recurrence \
        --out "$RUNS/$name" --save --quiet "$@"
    [ -s "$OUT/$name.summary.json" ] || {
        cp "$RUNS/$name/config.toml" "$OUT/$name.config.toml"
        cp "$RUNS/$name/summary.json" "$OUT/$name.summary.json"
    }
}
evaluate() { # NAME SLIP
    f=$OUT/$1-at-$2.json
    [ -s "$f" ] || { $L eval --load "$RUNS/$1" --tasks $NEW --slip "$2" --json > "$f.tmp" && mv "$f.tmp" "$f"; }
}

train slip0 --learner tabular --steps 200000 --test-every 10000
train slip0.1 --learner tabular --steps 20000000 --test-every 1000000 --slip 0.1 --alpha 0.02 \
    --set train.gamma=0.99 --set omega.accepting_discount=0.995 \
    --set train.epsilon.steps=10000000 --set train.epsilon.end=0.1
# The two DQN runs of "Measured" (300 000 steps each, minutes).
dqn="--learner dqn --steps 300000 --test-every 20000 --set dqn.threads=1 \
    --set omega.reward_scale=100 --set train.epsilon.steps=150000 --set train.epsilon.end=0.1"
train dqn-slip0 $dqn
train dqn-slip0.1 $dqn --slip 0.1
# Seeds 1 and 2 of the tabular slip-0 run.
for seed in 1 2; do
    train slip0-seed$seed --learner tabular --steps 200000 --test-every 10000 --seed $seed
    evaluate slip0-seed$seed 0
done
evaluate slip0 0
evaluate slip0 0.1
evaluate slip0.1 0.1
evaluate dqn-slip0 0
evaluate dqn-slip0.1 0.1

for set in sequence interleaving; do
    [ -s "$RUNS/cosafe-$set/summary.json" ] || $L train --tasks $set --learner tabular \
        --steps 300000 --out "$RUNS/cosafe-$set" --save --quiet
    [ -s "$OUT/cosafe-$set.summary.json" ] || {
        cp "$RUNS/cosafe-$set/config.toml" "$OUT/cosafe-$set.config.toml"
        cp "$RUNS/cosafe-$set/summary.json" "$OUT/cosafe-$set.summary.json"
    }
    for tasks in recurrence recurrence-new; do
        for slip in 0 0.1; do
            f=$OUT/cosafe-$set-$tasks-at-$slip.json
            [ -s "$f" ] || { $L eval --load "$RUNS/cosafe-$set" --tasks tasks/$tasks.ltl \
                --semantics ltl --slip "$slip" --json > "$f.tmp" && mv "$f.tmp" "$f"; }
        done
    done
done

python3 - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
cols = ["slip0-at-0", "slip0-at-0.1", "slip0.1-at-0.1", "dqn-slip0-at-0", "dqn-slip0.1-at-0.1"]
runs = {c: json.load(open(f"{out}/{c}.json"))["tasks"] for c in cols}
print("| task | " + " | ".join(cols) + " |")
print("|---|" + "---|" * len(cols))
for i, t in enumerate(runs[cols[0]]):
    cells = []
    for c in cols:
        r = runs[c][i]
        cells.append(f"{r['probability']:.0f} / {r['optimal_probability']:.0f}, "
                     f"{r['accepting_visits']:.1f} / {r['optimal_accepting_visits']:.1f} ({r['score']:.3f})")
    print(f"| {t['task']} | " + " | ".join(cells) + " |")
print("| mean score | " + " | ".join(
    f"{sum(r['score'] for r in runs[c]) / len(runs[c]):.3f}" for c in cols) + " |")
print()
for seed in [1, 2]:
    rows = json.load(open(f"{out}/slip0-seed{seed}-at-0.json"))["tasks"]
    print(f"tabular slip 0, seed {seed}: " + ", ".join(
        f"{r['task']} {r['probability']:.0f}/{r['optimal_probability']:.0f} ({r['score']:.3f})"
        for r in rows))
print()
for tasks in ["recurrence", "recurrence-new"]:
    cols = [f"cosafe-{s}-{tasks}-at-{p}" for s in ["sequence", "interleaving"] for p in ["0", "0.1"]]
    runs = {c: json.load(open(f"{out}/{c}.json"))["tasks"] for c in cols}
    print("| task | " + " | ".join(c.replace(f"-{tasks}", "") for c in cols) + " |")
    print("|---|" + "---|" * len(cols))
    for i, t in enumerate(runs[cols[0]]):
        cells = [f"{runs[c][i]['probability']:.0f} / {runs[c][i]['optimal_probability']:.0f} "
                 f"({runs[c][i]['score']:.3f})" for c in cols]
        print(f"| {t['task']} | " + " | ".join(cells) + " |")
    print()
PY
