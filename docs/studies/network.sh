#!/usr/bin/env bash
# The network study of docs/network.md: DQN LPOPL with the paper's network (the
# defaults) against the public code's (`--preset public-code`) and one of its
# changes at a time. Every command resumes: finished runs are skipped and
# interrupted ones continue from their checkpoints, so run it again until it ends.
#
#   docs/studies/network.sh [ROOT] [JOBS]     (default: runs-network, cores)
#
# The paper network's runs are the DQN grid's: unpack docs/data/dqn-grid.tar.xz into
# ROOT/paper (this script does it if ROOT/paper is missing). The study's finished
# runs are kept in docs/data/network-study.tar.xz (pack them again as it grows:
#   cd ROOT && find . -name summary.json -not -path './paper/*' | sed 's|/summary.json||' |
#   while read d; do echo $d/config.toml $d/curve.csv $d/summary.json; done |
#   xargs tar -cJf docs/data/network-study.tar.xz).
set -euo pipefail
cd "$(dirname "$0")/../.."
root=${1:-runs-network}
jobs=${2:-$(nproc)}
lpopl=${LPOPL:-target/release/lpopl}
[ -x "$lpopl" ] || cargo build --release
if [ ! -d "$root/paper" ]; then
  mkdir -p "$root/paper"
  tar -xJf docs/data/dqn-grid.tar.xz -C "$root/paper"
fi
# The study's finished runs so far (on a new machine: only what is missing runs).
[ -d "$root/public-code" ] || tar -xJf docs/data/network-study.tar.xz -C "$root"
grid() { "$lpopl" reproduce --jobs "$jobs" "$@"; }
# 1. Safety, all maps and seeds, the public code's network.
grid --algos lpopl --experiment safety --preset public-code --out "$root/public-code"
# 2. One change at a time, maps 0 and 5.
grid --algos lpopl --experiment safety --maps 0,5 --set 'dqn.bank.hidden=[64,64,64]' --out "$root/depth"
grid --algos lpopl --experiment safety --maps 0,5 --set dqn.feature_divisor=1 --out "$root/raw"
grid --algos lpopl --experiment safety --maps 0,5 --set dqn.bank.init=truncated-normal \
  --set dqn.bank.init_bias=0.1 --out "$root/init"
# 3. The three baselines on safety with the public code's network (it made LPOPL
# clearly better on safety, so the whole safety set of the grid runs with it), and
# 4. sequence and interleaving with it. One seed on every map first, then the other
# two, so that a partial study covers every map. (The baselines are quick: a DQN-L
# or HRL run takes a minute or two, an LPOPL run five.)
for seeds in 1 3; do
  grid --algos dqn-l,hrl-e,hrl-l --experiment safety --preset public-code --seeds "$seeds" \
    --out "$root/public-code"
  grid --algos lpopl --experiment sequence,interleaving --preset public-code --seeds "$seeds" \
    --out "$root/public-code"
done
# 5. The loss reduction alone (a setting the public code changes that the paper's text
# does not name).
grid --algos lpopl --experiment safety --maps 0,5 --set dqn.bank.loss=sum --out "$root/loss"
