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
    for who, k, n, t, ms in re.findall(
        r"^(lpopl|torch) sac train_step k=(\d+) n=(\d+) .*threads=(\d): ([0-9.]+) ms wall",
        text,
        re.M,
    ):
        f[f"sac_{who}_k{k}n{n}_t{t}"] = float(ms)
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

    def judged(text, x, ok):
        return None if x is None else (text(x), ok(x))

    def times(r, ok):
        return judged(lambda x: f"{x:.2f}x", r, ok)

    def threads(t):
        return f"{t} thread{'s' if t > 1 else ''}"

    out = [("the main job (lpopl train, its default threads) <= 60 s",
            judged(lambda w: f"{w:.1f} s", f.get("main_wall"), lambda w: w <= 60))]
    for k in (27, 300):
        out.append((f"the step at K = {k} >= 60 % of the FMA peak (1 thread)",
                    judged(lambda s: f"{100 * s:.1f} % ({f[f'dqn{k}t1']:.3f} ms, "
                                     f"{f[f'mflop{k}'] / f[f'dqn{k}t1']:.1f} of {f['peak']:.1f} GFLOP/s)",
                           share(k), lambda s: s >= 0.6)))
    out.append(("two threads at K = 300 >= 1.7x (bench)",
                times(ratio("dqn300t1", "dqn300t2"), lambda r: r >= 1.7)))
    out.append(("two threads >= 1.6x in the main job's steps/s (sequence, 20 000 steps)",
                times(ratio("sequence-t2_rate", "sequence-t1_rate"), lambda r: r >= 1.6)))
    for k, aim in ((27, 2.5), (300, 2.0)):
        for t in (1, 2):
            out.append((f"PyTorch / lpopl at K = {k}, {threads(t)} >= {aim}x",
                        times(ratio(f"torch{k}t{t}", f"dqn{k}t{t}"), lambda r: r >= aim)))
    for t in (1, 2):
        out.append((f"per sub-task, transfer50 / sequence, {threads(t)} <= 1.15x",
                    times(ratio(f"transfer50-t{t}_member", f"sequence-t{t}_member"),
                          lambda r: r <= 1.15)))
    # K = 27 over 20 features (the fixed-layout zones studies), K = 20 over 68 (random
    # layouts, the lidar).
    for k, n in ((27, 20), (20, 68)):
        for t in (1, 2):
            out.append((f"SAC step at K = {k}, N = {n}, PyTorch / lpopl, {threads(t)} >= 2x",
                        times(ratio(f"sac_torch_k{k}n{n}_t{t}", f"sac_lpopl_k{k}n{n}_t{t}"),
                              lambda r: r >= 2.0)))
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
