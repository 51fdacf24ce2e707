#!/usr/bin/env python3
"""The project's speed aims against one sitting's figures.

    python3 benches/aims.py SITTING.txt

SITTING.txt is what `benches/sitting.sh` writes (it runs this at its end); the
sittings kept in docs/data/sittings/ can be read again the same way. Each aim is
printed with the figure it is judged on and `met` or `NOT met`; a part the
sitting did not run (PyTorch without TORCH_PYTHON, say) is reported as missing.
Percentages of the peak use the best FMA peak of the widest vectors the sitting
measured, which is the path the step runs on.
"""

import re
import signal
import sys

UNITS = {"s": 1e3, "ms": 1.0, "µs": 1e-3, "us": 1e-3, "ns": 1e-6}


def parse(text):
    """The figures of a sitting, in ms, GFLOP/s, s and steps/s; absent ones missing."""
    f = {}
    peaks = {}
    for name, best in re.findall(r"^fma_peak/(\w+): best ([0-9.]+) GFLOP/s", text, re.M):
        peaks[name] = float(best)
    if peaks:
        f["peak_path"] = "avx512f_16lane" if "avx512f_16lane" in peaks else max(peaks, key=peaks.get)
        f["peak"] = peaks[f["peak_path"]]
    # The same FLOPs on either thread count.
    for k, mflop in re.findall(r"^train_step k=(\d+) threads=\d: ([0-9.]+) MFLOP", text, re.M):
        f[f"mflop{k}"] = float(mflop)
    for t, k, mid, unit in re.findall(
        r"^train_step/threads(\d)/(\d+)\s+time:\s+\[\S+ \S+ ([0-9.]+) (\S+) ", text, re.M
    ):
        f[f"dqn{k}t{t}"] = float(mid) * UNITS[unit]
    for t, k, ms in re.findall(r"^threads (\d)\s+K\s+(\d+):\s+([0-9.]+) ms per step", text, re.M):
        f[f"torch{k}t{t}"] = float(ms)
    for who, t, ms in re.findall(
        r"^(lpopl|torch) sac train_step .*threads=(\d): ([0-9.]+) ms wall", text, re.M
    ):
        f[f"sac_{who}_t{t}"] = float(ms)
    for name, wall, rate, member in re.findall(
        r"^([\w-]+): \d+ steps, \d+ members, wall ([0-9.]+) s \(([0-9.]+) steps/s\).*?"
        r"([0-9.]+) µs CPU per member",
        text,
        re.M,
    ):
        f[f"{name}_wall"] = float(wall)
        f[f"{name}_rate"] = float(rate)
        f[f"{name}_member"] = float(member)
    return f


def aims(f):
    """(aim, figure or None, met) for every aim, in the order of docs/performance.md."""

    def ratio(a, b):
        return f[a] / f[b] if a in f and b in f else None

    def share(k):
        if f"dqn{k}t1" not in f or f"mflop{k}" not in f or "peak" not in f:
            return None
        return f[f"mflop{k}"] / f[f"dqn{k}t1"] / f["peak"]

    out = []
    wall = f.get("main_wall")
    out.append(("the main job (lpopl train, its default threads) <= 60 s",
                None if wall is None else (f"{wall:.1f} s", wall <= 60)))
    for k in (27, 300):
        s = share(k)
        out.append((f"the step at K = {k} >= 60 % of the FMA peak (1 thread)",
                    None if s is None else
                    (f"{100 * s:.1f} % ({f[f'dqn{k}t1']:.3f} ms, "
                     f"{f[f'mflop{k}'] / f[f'dqn{k}t1']:.1f} of {f['peak']:.1f} GFLOP/s)", s >= 0.6)))
    r = ratio("dqn300t1", "dqn300t2")
    out.append(("two threads at K = 300 >= 1.7x (bench)",
                None if r is None else (f"{r:.2f}x", r >= 1.7)))
    r = ratio("sequence-t2_rate", "sequence-t1_rate")
    out.append(("two threads >= 1.6x in the main job's steps/s (sequence, 20 000 steps)",
                None if r is None else (f"{r:.2f}x", r >= 1.6)))
    for k, aim in ((27, 2.5), (300, 2.0)):
        for t in (1, 2):
            r = ratio(f"torch{k}t{t}", f"dqn{k}t{t}")
            out.append((f"PyTorch / lpopl at K = {k}, {t} thread{'s' if t > 1 else ''} >= {aim}x",
                        None if r is None else (f"{r:.2f}x", r >= aim)))
    for t in (1, 2):
        r = ratio(f"transfer50-t{t}_member", f"sequence-t{t}_member")
        out.append((f"per sub-task, transfer50 / sequence, {t} thread{'s' if t > 1 else ''} <= 1.15x",
                    None if r is None else (f"{r:.2f}x", r <= 1.15)))
    for t in (1, 2):
        r = ratio(f"sac_torch_t{t}", f"sac_lpopl_t{t}")
        out.append((f"SAC step, PyTorch / lpopl, {t} thread{'s' if t > 1 else ''} >= 2x",
                    None if r is None else (f"{r:.2f}x", r >= 2.0)))
    return out


def main():
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # quiet when piped into `head`
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip())
    try:
        text = open(sys.argv[1], encoding="utf-8").read()
    except OSError as e:
        sys.exit(f"aims.py: cannot read {sys.argv[1]}: {e.strerror}")
    f = parse(text)
    cpu = re.search(r"^cpu: (.*)$", text, re.M)
    cpu = cpu.group(1) if cpu else "not named in the sitting"
    if "peak" in f:
        peak = f"{f['peak']:.1f} GFLOP/s ({f['peak_path']})"
    else:
        peak = "missing (no fma_peak in the sitting)"
    print(f"cpu: {cpu}; FMA peak: {peak}")
    for aim, got in aims(f):
        if got is None:
            print(f"{aim}: missing from this sitting")
        else:
            print(f"{aim}: {got[0]}, {'met' if got[1] else 'NOT met'}")


if __name__ == "__main__":
    main()
