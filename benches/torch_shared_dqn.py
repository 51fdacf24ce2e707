#!/usr/bin/env python3
"""The shared-torso DQN step in PyTorch, to compare with `cargo bench --bench shared_dqn`.

The same shapes and the same step as `benches/shared_dqn.rs`: one network
637 → torso (ReLU) → K·A with K = 150 heads of A = 4 actions, observations of 26
ones among 637 floats, a minibatch of 32 sampled from a buffer of 2 000; the
target network's forward pass on s′, every member's target from a successor
table (1 when done, 0 when failed, else γ · max_a Q̄(s′)[j·A + a] for the
successor j), the online forward pass, the mean over (transition, member) of
the squared error at the taken action's output, backward, one Adam step (lr
1e-4, fused), and the target copied every 100 steps. Flush-to-zero is on
(`torch.set_flush_denormal(True)`), as in lpopl's step. With
`--first-layer sparse` the input layer is an `embedding_bag` (the sum of the
weight rows of the ones) instead of a matrix product, as lpopl's sparse path.

Run with a PyTorch install (CPU is enough):

    python3 benches/torch_shared_dqn.py                    # torso 256 256, 1 thread
    python3 benches/torch_shared_dqn.py --torso 64 64 128 128 256 256 512 512 --threads 1 2
    python3 benches/torch_shared_dqn.py --clock cpu        # CPU time, on a shared machine

It prints one line per case: ms per step (the median of `--repeats` timings of
`--seconds` each) and GFLOP/s (FLOPs counted as in benches/shared_dqn.rs).
"""

import argparse
import statistics
import time

import torch

from torch_bank import time_step  # the same timing as the bank's benchmark

F, ONES, A, K, B, CLASSES, STATES = 637, 26, 4, 150, 32, 16, 2000
GAMMA = 0.9
TARGET_EVERY = 100


def flops_per_step(torso):
    """As `flops_per_step` in benches/shared_dqn.rs."""
    widths = [F] + torso + [K * A]
    pairs = list(zip(widths, widths[1:]))
    fwd = sum(2 * B * i * o for i, o in pairs)
    bwd = sum(2 * B * i * o * (1 if l == 0 else 2) for l, (i, o) in enumerate(pairs))
    return 2 * fwd + bwd


class Torso(torch.nn.Module):
    """obs → torso (ReLU) → K·A; PyTorch's default initialisation, as lpopl's."""

    def __init__(self, torso, sparse):
        super().__init__()
        self.sparse = sparse
        widths = [F] + torso + [K * A]
        self.layers = torch.nn.ModuleList(
            torch.nn.Linear(i, o) for i, o in zip(widths, widths[1:])
        )

    def forward(self, x, ones):
        """x `[B, F]` (or, sparse, `ones` `[B, ONES]` the indices of its ones) → `[B, K·A]`."""
        first = self.layers[0]
        if self.sparse:
            h = torch.nn.functional.embedding_bag(ones, first.weight.t(), mode="sum") + first.bias
        else:
            h = first(x)
        for layer in self.layers[1:]:
            h = layer(torch.relu(h))
        return h


def make(torso, sparse):
    gen = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    online = Torso(torso, sparse)
    target = Torso(torso, sparse)
    target.load_state_dict(online.state_dict())
    for p in target.parameters():
        p.requires_grad_(False)
    opt = torch.optim.Adam(online.parameters(), lr=1e-4, eps=1e-8, fused=True)
    ones = torch.stack([torch.randperm(F, generator=gen)[:ONES] for _ in range(STATES)])
    xs = torch.zeros(STATES, F).scatter_(1, ones, 1.0)
    # Successor kinds: 0 bootstrap from `succ_j`, 1 done (target 1), 2 failed (0).
    draw = torch.randint(0, 8, (CLASSES, K), generator=gen)
    kind = torch.where(draw == 0, 1, torch.where(draw == 1, 2, 0))
    succ_j = torch.where(
        draw == 2, torch.randint(0, K, (CLASSES, K), generator=gen), torch.arange(K).expand(CLASSES, K)
    )
    done = (kind == 1).float()
    boot = (kind == 0).float()
    step_no = [0]

    def step():
        i = torch.randint(0, STATES, (B,), generator=gen)
        i2 = (i + 1) % STATES
        a = torch.randint(0, A, (B,), generator=gen)
        c = torch.randint(0, CLASSES, (B,), generator=gen)
        with torch.no_grad():
            q2 = target(xs[i2], ones[i2]).view(B, K, A).amax(dim=2)  # [B, K]
            t = done[c] + boot[c] * GAMMA * q2.gather(1, succ_j[c])
        q = online(xs[i], ones[i]).view(B, K, A)
        q = q.gather(2, a.view(B, 1, 1).expand(B, K, 1)).squeeze(2)
        loss = ((q - t) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step_no[0] += 1
        if step_no[0] % TARGET_EVERY == 0:
            with torch.no_grad():
                for pt, po in zip(target.parameters(), online.parameters()):
                    pt.copy_(po)

    return step


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--torso", type=int, nargs="+", default=[256, 256],
                    help="pairs of widths, one torso per pair [256 256]")
    ap.add_argument("--first-layer", choices=["dense", "sparse"], nargs="+", default=["dense"])
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--seconds", type=float, default=3.0, help="time per repeat [3]")
    ap.add_argument("--repeats", type=int, default=5, help="timings per case [5]")
    ap.add_argument(
        "--clock",
        choices=["wall", "cpu"],
        default="wall",
        help="wall time, or the CPU time of all the process's threads [wall]",
    )
    args = ap.parse_args()
    if len(args.torso) % 2:
        ap.error("--torso takes pairs of widths")
    torsos = [args.torso[i:i + 2] for i in range(0, len(args.torso), 2)]
    clock = time.perf_counter if args.clock == "wall" else time.process_time
    torch.set_flush_denormal(True)
    print(f"torch {torch.__version__}; K {K}, {F} inputs ({ONES} ones), {A} actions, "
          f"batch {B}; {args.clock} clock")
    for threads in args.threads:
        torch.set_num_threads(threads)
        for torso in torsos:
            for first in args.first_layer:
                step = make(torso, first == "sparse")
                time_step(step, 0.5, clock)  # warm-up
                ms = 1e3 * statistics.median(
                    time_step(step, args.seconds, clock) for _ in range(args.repeats)
                )
                gflops = flops_per_step(torso) / (ms * 1e-3) / 1e9
                name = "x".join(map(str, torso))
                print(f"threads {threads}  torso {name:>7} {first:6}: {ms:7.3f} ms per step, "
                      f"{gflops:5.1f} GFLOP/s", flush=True)


if __name__ == "__main__":
    main()
