#!/bin/sh
# Alternating pairs of two criterion bench runs, for a machine whose speed moves
# from minute to minute: A B, B A, A B, … (the order swapped every other pair, so
# that a bias for the first or second run of a pair cancels) and then each side's
# minimum and median and the median and range of the pairwise ratios A ÷ B.
#
#   benches/pairs.sh N 'BIN_A FILTER_A' 'BIN_B FILTER_B'
#
# BIN is a criterion bench executable (`cargo bench --bench dqn --no-run` prints
# its path; copy it away before building another commit), FILTER a bench id
# regex. Examples (docs/performance.md):
#   benches/pairs.sh 10 '/tmp/dqn-old train_step/threads2/300$' '/tmp/dqn-new train_step/threads2/300$'
#   benches/pairs.sh 8 "$B train_step/threads1/300\$" "$B train_step/threads2/300\$"
# WARM and MEASURE (seconds, default 0.3 and 1.2) set each run's criterion times.
set -eu
[ $# -eq 3 ] || { sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
n=$1
warm=${WARM:-0.3}
measure=${MEASURE:-1.2}
out=$(mktemp)
trap 'rm -f "$out"' EXIT
one() { # SIDE 'BIN FILTER'
    set -- "$1" $2
    t=$("$2" --bench "$3" --warm-up-time "$warm" --measurement-time "$measure" 2>/dev/null |
        sed -n 's/.*time: *\[[^ ]* [^ ]* \([0-9.]*\) \([a-zµ]*\) .*/\1 \2/p' | head -1)
    [ -n "$t" ] || { echo "no timing from: $2 --bench $3" >&2; exit 1; }
    echo "$1 $t" | tee -a "$out"
}
i=0
while [ $i -lt "$n" ]; do
    if [ $((i % 2)) -eq 0 ]; then
        one A "$2"
        one B "$3"
    else
        one B "$3"
        one A "$2"
    fi
    i=$((i + 1))
done
python3 - "$out" <<'PY'
import statistics as st, sys
unit = {"s": 1e6, "ms": 1e3, "µs": 1.0, "us": 1.0, "ns": 1e-3}
runs = {"A": [], "B": []}
for line in open(sys.argv[1]):
    side, v, u = line.split()
    runs[side].append(float(v) * unit[u])
for side, v in runs.items():
    print(f"{side}: {len(v)} runs, min {min(v):.1f} µs, median {st.median(v):.1f} µs")
r = [a / b for a, b in zip(runs["A"], runs["B"])]
print(f"A / B per pair: median {st.median(r):.3f}, range {min(r):.2f}-{max(r):.2f}")
PY
