#!/usr/bin/env bash
# One benchmark sitting: every figure of docs/performance.md, in one go, on this
# machine. Run from anywhere: `benches/sitting.sh [OUT_DIR]` (default
# target/sitting/<UTC date-time>). It writes sitting.txt (everything below, with
# the CPU, the load before and after each part, and the commands, and at the end
# each speed aim against its figure: benches/aims.py) into OUT_DIR;
# about 10-15 minutes on 2 cores.
#
# Environment:
#   TORCH_PYTHON   a python with torch for benches/torch_bank.py (default python3;
#                  skipped if it cannot import torch)
#   CLOCK          wall (default, for a quiet machine) or cpu (a busy one): the
#                  clock of the bank's step in benches/dqn.rs and torch_bank.py
#   MAIN_STEPS     steps of the main job (default 100000, `lpopl train`'s default)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/sitting/$(date -u +%Y%m%dT%H%M%SZ)}
mkdir -p "$out"
log="$out/sitting.txt"
clock=${CLOCK:-wall}
torch_python=${TORCH_PYTHON:-python3}
main_steps=${MAIN_STEPS:-100000}

say() { echo "$*" | tee -a "$log"; }
load() { say "load: $(uptime | sed 's/.*load average/load average/')"; }

say "# lpopl benchmark sitting, $(date -u '+%Y-%m-%d %H:%M UTC')"
say "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//') ($(nproc) cores seen)"
say "flags: $(grep -m1 -o -w -E 'avx512f|avx2|fma' /proc/cpuinfo | sort -u | tr '\n' ' ')"
say "commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown); clock of the step: $clock"
load

say ""
say "## Build"
cargo build --release --quiet
cargo bench --no-run --quiet --bench fma_peak --bench kernels --bench dqn --bench sac \
  --bench shared_dqn 2>/dev/null
bin=target/release/lpopl

say ""
say "## FMA peak (cargo bench --bench fma_peak)"
cargo bench --quiet --bench fma_peak 2>/dev/null | tee -a "$log"
load

say ""
say "## Kernels on the bank's shapes (cargo bench --bench kernels)"
cargo bench --quiet --bench kernels 2>/dev/null | tee -a "$log"
load

say ""
say "## The bank's step, K = 27 and 300, 1 and 2 threads (cargo bench --bench dqn)"
bench_env=()
[ "$clock" = cpu ] && bench_env=(LPOPL_BENCH_CLOCK=cpu)
env "${bench_env[@]}" cargo bench --quiet --bench dqn -- 'train_step/threads[12]/(27|300)$' \
  --warm-up-time 1 --measurement-time 4 2>&1 \
  | grep -E '^train_step|time:|thrpt:|MFLOP' | tee -a "$log"
load

say ""
say "## PyTorch beside it (benches/torch_bank.py)"
if "$torch_python" -c 'import torch' 2>/dev/null; then
  say "torch $("$torch_python" -c 'import torch; print(torch.__version__)')"
  "$torch_python" benches/torch_bank.py --k 27 300 --threads 1 2 --seconds 3 --clock "$clock" \
    2>&1 | tee -a "$log"
else
  say "skipped: $torch_python cannot import torch (set TORCH_PYTHON)"
fi
load

say ""
say "## The SAC bank's step, K = 27 over N = 20 and K = 20 over N = 68 (the zones world's"
say "## random layouts), 1 and 2 threads (cargo bench --bench sac), PyTorch beside it"
cargo bench --quiet --bench sac 2>&1 | grep -v '^$' | tee -a "$log"
cargo bench --quiet --bench sac -- 20 n=68 2>&1 | grep -v '^$' | tee -a "$log"
if "$torch_python" -c 'import torch' 2>/dev/null; then
  "$torch_python" benches/torch_sac.py --k 27 --threads 1 2 2>&1 | tee -a "$log"
  "$torch_python" benches/torch_sac.py --k 20 --n 68 --threads 1 2 2>&1 | tee -a "$log"
fi
load

say ""
say "## The shared-torso DQN step, torso 256x256, 1 and 2 threads (cargo bench --bench shared_dqn), PyTorch beside it"
env "${bench_env[@]}" cargo bench --quiet --bench shared_dqn -- 'threads[12]/256x256/sparse$' \
  --warm-up-time 1 --measurement-time 4 2>&1 \
  | grep -E '^shared_dqn_step|time:|thrpt:|MFLOP' | tee -a "$log"
if "$torch_python" -c 'import torch' 2>/dev/null; then
  "$torch_python" benches/torch_shared_dqn.py --first-layer dense sparse --threads 1 2 \
    --seconds 2 --clock "$clock" 2>&1 | tee -a "$log"
fi
load

# One run: prints wall and CPU seconds, steps, members and CPU µs per member and
# training step (training starts after dqn.learning_starts = 1000 steps).
whole_run() {
  local name=$1
  shift
  local dir="$out/runs/$name"
  mkdir -p "$out/runs"
  rm -rf "$dir"
  local t0 t1
  t0=$(date +%s.%N)
  /usr/bin/time -f '%U %S' -o "$dir.time" "$bin" train "$@" --out "$dir" --quiet
  t1=$(date +%s.%N)
  python3 - "$dir" "$dir.time" "$t0" "$t1" "$name" <<'PY' | tee -a "$log"
import json, sys
d, tf, t0, t1, name = sys.argv[1:]
s = json.load(open(d + "/summary.json"))
cfg = open(d + "/config.toml").read()
user, sys_ = (float(v) for v in open(tf).read().split()[-2:])
cpu = user + sys_
wall = float(t1) - float(t0)
starts = 1000
for line in cfg.splitlines():
    if line.strip().startswith("learning_starts"):
        starts = int(line.split("=")[1])
train_steps = s["steps"] - starts
k = s["members"]
print(f"{name}: {s['steps']} steps, {k} members, wall {wall:.1f} s "
      f"({s['steps'] / wall:.0f} steps/s), CPU {cpu:.1f} s, "
      f"{cpu / train_steps * 1e3:.3f} ms CPU per training step, "
      f"{cpu / train_steps / k * 1e6:.1f} µs CPU per member and training step, "
      f"tests {s['test_seconds']:.1f} s")
PY
}

say ""
say "## The main job: lpopl train (DQN LPOPL, sequence, $main_steps steps, its default threads)"
whole_run main --steps "$main_steps"
load

say ""
say "## Whole runs per sub-task: sequence (27 sub-tasks) and transfer50 (297), 1 and 2 threads"
for t in 1 2; do
  whole_run "sequence-t$t" --steps 20000 --threads "$t"
  whole_run "transfer50-t$t" --tasks tasks/transfer50.ltl --steps 4000 --threads "$t"
done
load

say ""
say "## Against the aims (benches/aims.py)"
python3 benches/aims.py "$log" | tee -a "$log"
say ""
say "done: $(date -u '+%Y-%m-%d %H:%M UTC'); results in $log"
