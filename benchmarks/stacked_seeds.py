"""Would seeds trained together as one batched program train faster?  (issue: runs that train together)

Times the arithmetic of one SAC update for S runs stacked along the member axis of the networks'
batched matmuls (:class:`uavma.agents.networks.StackedMLP`, the layers every agent uses), against
one run alone: twin critics 2x256 on (obs + act) = 96 inputs, an actor 2x256 with 2 x 27 outputs,
batch 256; per step one no-grad target pass of the critics, one critic pass with backward, one
actor pass with backward and one Adam step over all parameters.  This is the work an S-run program
would do per update; what it saves is the per-operation overhead, since the FLOPs per run are the
same.  Reported: milliseconds per update per run, for each S and thread count.

Usage::

    python benchmarks/stacked_seeds.py [--runs 1,2,3,6] [--threads 1,2] [--updates 300]
"""

from __future__ import annotations

import argparse
import time


def per_run_ms(runs: int, threads: int, updates: int) -> float:
    import torch

    from uavma.agents.networks import StackedMLP

    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(0)
    critic = StackedMLP(2 * runs, [96, 256, 256, 1], g)
    actor = StackedMLP(runs, [69, 256, 256, 54], g)
    opt = torch.optim.Adam([*critic.parameters(), *actor.parameters()], lr=3e-4)
    x_critic, x_actor = torch.randn(2 * runs, 256, 96, generator=g), torch.randn(runs, 256, 69, generator=g)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(updates):
            with torch.no_grad():
                critic(x_critic)
            loss = critic(x_critic).square().mean() + actor(x_actor).square().mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best / updates / runs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", default="1,2,3,6")
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--updates", type=int, default=300)
    args = parser.parse_args(argv)
    counts = [int(s) for s in args.runs.split(",")]
    print("| threads | runs stacked | ms per update per run | vs one run alone |")
    print("|---|---|---|---|")
    for threads in (int(t) for t in args.threads.split(",")):
        alone = None
        for runs in counts:
            ms = per_run_ms(runs, threads, args.updates)
            alone = ms if alone is None else alone
            print(f"| {threads} | {runs} | {ms:.2f} | {alone / ms:.2f} x |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
