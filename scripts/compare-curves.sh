#!/bin/bash
# Whether two lpopl binaries train alike: runs twelve short trainings (tabular and
# DQN LPOPL, DQN-L, HRL-E and HRL-L with both learners, the safety set, slip, two
# threads) with each binary and compares every curve.csv byte for byte.
# Usage: scripts/compare-curves.sh OLD_BIN NEW_BIN    (exit 1 if any curve differs)
# A refactoring that must not change results keeps a build of the old commit, e.g.
#   git worktree add /tmp/old HEAD~1 && (cd /tmp/old && cargo build --release)
#   scripts/compare-curves.sh /tmp/old/target/release/lpopl target/release/lpopl
set -u
if [ $# -ne 2 ]; then
  echo "usage: $0 OLD_BIN NEW_BIN" >&2
  exit 2
fi
OLD=$1
NEW=$2
D=$(mktemp -d /tmp/lpopl-curves.XXXX)
fail=0
run() { # name args...
  local name=$1; shift
  "$OLD" train "$@" --out "$D/old-$name" --quiet --fresh >/dev/null 2>"$D/old-$name.err" || { echo "OLD FAILED $name"; cat "$D/old-$name.err"; fail=1; }
  "$NEW" train "$@" --out "$D/new-$name" --quiet --fresh >/dev/null 2>"$D/new-$name.err" || { echo "NEW FAILED $name"; cat "$D/new-$name.err"; fail=1; }
  if cmp "$D/old-$name/curve.csv" "$D/new-$name/curve.csv"; then
    echo "same  $name ($(wc -l < "$D/new-$name/curve.csv") lines, $(md5sum < "$D/new-$name/curve.csv" | cut -c1-8))"
  else
    echo "DIFF  $name"; fail=1
  fi
}
S="--steps 5000 --test-every 500 --threads 1"
run lpopl-tab   --algo lpopl --learner tabular $S
run lpopl-dqn   --algo lpopl --learner dqn $S
run dqnl-tab    --algo dqn-l --learner tabular --q-init 1 --steps 20000 --test-every 2000
run dqnl-dqn    --algo dqn-l --learner dqn --steps 30000 --test-every 3000 --threads 1
run hrle-tab    --algo hrl-e --learner tabular $S
run hrle-dqn    --algo hrl-e --learner dqn --steps 15000 --test-every 1500 --threads 1
run hrll-tab    --algo hrl-l --learner tabular $S
run hrll-dqn    --algo hrl-l --learner dqn $S
run lpopl-tab-safety --algo lpopl --learner tabular --tasks safety --steps 20000 --test-every 2000
run lpopl-dqn-safety --algo lpopl --learner dqn --tasks safety --steps 4000 --test-every 500 --threads 1
run lpopl-tab-int-slip --algo lpopl --learner tabular --tasks interleaving --slip 0.1 --map 3 --seed 2 --steps 20000 --test-every 2000
run lpopl-dqn-2threads --algo lpopl --learner dqn --tasks interleaving --steps 3000 --test-every 500 --threads 2
rm -rf "$D"
[ $fail = 0 ] && echo "ALL SAME" || { echo "SOME DIFFER"; exit 1; }
