#!/usr/bin/env python3
"""The SAC bank's training step in PyTorch, to compare with `cargo bench --bench sac`.

The same shapes and the same step as `benches/sac.rs`: K members, each a
squashed-Gaussian actor N → 64 → 64 → 2D and two critics (N + D) → 64 → 64 → 1
with target copies and a temperature; a minibatch of 64 shared by all members;
member m bootstraps from its successor on the transition's class (a chain:
m on class 0, m + 1 on class 1, true on class 2 and for the last member on 1).
One step: every member's soft value at s′ (actor sample, min of the target
critics, minus α log π), then the critics' loss and an Adam step, the actor's
loss through the updated critics and an Adam step, the temperature's loss and
an Adam step, the Polyak average (τ = 0.005). The K members are batched: every
layer is one `torch.baddbmm` over `[K, in, out]` weights, so a step is a few
dozen large kernels, the way one would write a bank of SACs in PyTorch.
Flush-to-zero is on, as in lpopl's step.

    python3 benches/torch_sac.py                  # K = 27, N = 20, 1 and 2 threads
    python3 benches/torch_sac.py --k 27 100 --seconds 3
    python3 benches/torch_sac.py --k 20 --n 68    # the zones world's random layouts

Prints one line per case: ms per step by wall time and by this process's CPU
time (the median of --repeats timings of about --seconds each), and the CPU.
"""

import argparse
import statistics
import time

import torch

D, B = 2, 64
N = 20  # set by --n
HIDDEN = [64, 64]
LOG_STD = (-20.0, 2.0)
GAMMA, TAU, LR = 0.9, 0.005, 3e-4


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


class Bank(torch.nn.Module):
    """K MLPs of one shape, batched: `[K, B, in]` → `[K, B, out]`."""

    def __init__(self, k, widths, gen):
        super().__init__()
        self.w = torch.nn.ParameterList()
        self.b = torch.nn.ParameterList()
        for i, o in zip(widths, widths[1:]):
            lim = (6.0 / (i + o)) ** 0.5
            self.w.append(torch.nn.Parameter((torch.rand(k, i, o, generator=gen) * 2 - 1) * lim))
            self.b.append(torch.nn.Parameter(torch.zeros(k, 1, o)))

    def forward(self, x):
        n = len(self.w)
        for l, (w, b) in enumerate(zip(self.w, self.b)):
            x = torch.baddbmm(b, x, w)
            if l + 1 < n:
                x = torch.relu(x)
        return x


class SacBank:
    def __init__(self, k, gen):
        self.k = k
        self.actor = Bank(k, [N] + HIDDEN + [2 * D], gen)
        self.q = [Bank(k, [N + D] + HIDDEN + [1], gen) for _ in range(2)]
        self.target = [Bank(k, [N + D] + HIDDEN + [1], gen) for _ in range(2)]
        for t, q in zip(self.target, self.q):
            t.load_state_dict(q.state_dict())
            t.requires_grad_(False)
        self.log_alpha = torch.full((k, 1, 1), float(torch.log(torch.tensor(0.05))), requires_grad=True)
        self.opt_q = torch.optim.Adam([p for q in self.q for p in q.parameters()], lr=LR)
        self.opt_actor = torch.optim.Adam(self.actor.parameters(), lr=LR)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=LR)

    def sample(self, x):
        out = self.actor(x)
        mu, log_std = out[..., :D], out[..., D:].clamp(*LOG_STD)
        eps = torch.randn_like(mu)
        u = mu + log_std.exp() * eps
        a = torch.tanh(u)
        logp = (-0.5 * eps * eps - log_std - 0.9189385 - torch.log(1 - a * a + 1e-6)).sum(-1, keepdim=True)
        return a, logp

    def step(self, s, a, s2, succ, done, reward):
        k = self.k
        xs = s.expand(k, B, N)
        xs2 = s2.expand(k, B, N)
        with torch.no_grad():
            a2, logp2 = self.sample(xs2)
            sa2 = torch.cat([xs2, a2], -1)
            v = torch.min(self.target[0](sa2), self.target[1](sa2)) - self.log_alpha.exp() * logp2
            # Each member's target reads its successor's soft value.
            y = reward + GAMMA * (1 - done) * torch.gather(v, 0, succ)
        sa = torch.cat([xs, a.expand(k, B, D)], -1)
        q_loss = sum(0.5 * ((q(sa) - y) ** 2).mean(dim=(1, 2)).sum() for q in self.q)
        self.opt_q.zero_grad(set_to_none=True)
        q_loss.backward()
        self.opt_q.step()
        a_new, logp = self.sample(xs)
        san = torch.cat([xs, a_new], -1)
        alpha = self.log_alpha.exp().detach()
        actor_loss = (alpha * logp - torch.min(self.q[0](san), self.q[1](san))).mean(dim=(1, 2)).sum()
        self.opt_actor.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.opt_actor.step()
        alpha_loss = (-self.log_alpha * (logp.detach() - D)).mean(dim=(1, 2)).sum()
        self.opt_alpha.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.opt_alpha.step()
        with torch.no_grad():
            for t, q in zip(self.target, self.q):
                for pt, p in zip(t.parameters(), q.parameters()):
                    pt.mul_(1 - TAU).add_(p, alpha=TAU)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--k", type=int, nargs="+", default=[27])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--n", type=int, default=20, help="features per observation [20]")
    args = ap.parse_args()
    global N
    N = args.n
    torch.set_flush_denormal(True)
    print(f"cpu: {cpu_model()}; torch {torch.__version__}")
    for threads in args.threads:
        torch.set_num_threads(threads)
        for k in args.k:
            gen = torch.Generator().manual_seed(0)
            bank = SacBank(k, gen)
            s = torch.rand(1, B, N, generator=gen) * 2 - 1
            s2 = torch.rand(1, B, N, generator=gen) * 2 - 1
            a = torch.rand(1, B, D, generator=gen) * 2 - 1
            cls = torch.arange(B) % 3
            m = torch.arange(k).unsqueeze(1)
            nxt = torch.where(cls == 0, m, torch.clamp(m + 1, max=k - 1))
            done = ((cls == 2) | ((cls == 1) & (m == k - 1))).float().unsqueeze(-1)
            succ = nxt.unsqueeze(-1)
            reward = done.clone()
            for _ in range(20):
                bank.step(s, a, s2, succ, done, reward)
            wall, cpu = [], []
            for _ in range(args.repeats):
                t0, c0, n = time.perf_counter(), time.process_time(), 0
                while time.perf_counter() - t0 < args.seconds:
                    bank.step(s, a, s2, succ, done, reward)
                    n += 1
                wall.append((time.perf_counter() - t0) * 1e3 / n)
                cpu.append((time.process_time() - c0) * 1e3 / n)
            print(
                f"torch sac train_step k={k} n={N} d={D} batch={B} threads={threads}: "
                f"{statistics.median(wall):.3f} ms wall, {statistics.median(cpu):.3f} ms cpu "
                f"(median of {args.repeats})"
            )


if __name__ == "__main__":
    main()
