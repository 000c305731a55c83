"""Would seeds trained together as one batched program train faster?  (issue: runs that train together)

Times the arithmetic of one SAC update for S runs stacked along the member axis of the networks'
batched matmuls (:class:`uavma.agents.networks.StackedMLP`, the layers every agent uses), against
one run alone: twin critics 2x256 on (obs + act) = 96 inputs, an actor 2x256 with 2 x 27 outputs,
batch 256; per step one no-grad target pass of the critics, one critic pass with backward, one
actor pass with backward and one Adam step over all parameters.  This is the work an S-run program
would do per update; what it saves is the per-operation overhead, since the FLOPs per run are the
same.  Reported: milliseconds per update per run, for each S and thread count.

``--check-bits`` answers the other half of the question: would S stacked runs give each run's
numbers bit for bit?  It builds S separate critics (twin 2x256, as every agent's) and one stacked
copy of them, and compares the forward pass, the weight gradients and three steps of the fused
Adam every agent uses (with the thread count of the first ``--threads`` entry).

Usage::

    python benchmarks/stacked_seeds.py [--runs 1,2,3,6] [--threads 1,2] [--updates 300] [--check-bits]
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


def same_bits(runs: int, threads: int) -> dict[str, bool]:
    """Whether ``runs`` critics stacked into one :class:`StackedMLP` compute, bit for bit, what
    each computes alone: forward, weight gradients, and the parameters after 3 fused Adam steps."""
    import torch

    from uavma.agents.networks import StackedMLP

    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(0)
    alone = [StackedMLP(2, [96, 256, 256, 1], g) for _ in range(runs)]
    stacked = StackedMLP(2 * runs, [96, 256, 256, 1])
    with torch.no_grad():
        for k, layer in enumerate(stacked.layers):
            layer.weight.copy_(torch.cat([a.layers[k].weight for a in alone]))
            layer.bias.copy_(torch.cat([a.layers[k].bias for a in alone]))
    xs = [torch.randn(256, 96, generator=g) for _ in range(runs)]
    ys = [torch.randn(2, 256, 1, generator=g) for _ in range(runs)]
    outs = []
    for net, x, y in zip(alone, xs, ys, strict=True):  # a 2-D input goes to both critics, as in Critic
        out = net(x)
        (out - y).square().mean(1).sum().backward()
        outs.append(out)
    out = stacked(torch.stack(xs)[:, None].expand(runs, 2, 256, 96).reshape(2 * runs, 256, 96))
    (out - torch.cat(ys)).square().mean(1).sum().backward()

    def stacked_equal(attr: str) -> bool:  # "grad" or "data" of every parameter
        return all(torch.equal(getattr(p, attr), torch.cat([getattr(q, attr) for q in qs]))
                   for p, *qs in zip(stacked.parameters(), *(a.parameters() for a in alone), strict=True))

    result = {"forward": torch.equal(out, torch.cat(outs)), "gradients": stacked_equal("grad")}
    optimizers = [torch.optim.Adam(net.parameters(), lr=3e-4, fused=True) for net in [*alone, stacked]]
    for _ in range(3):
        for opt in optimizers:
            opt.step()
    result["after 3 fused Adam steps"] = stacked_equal("data")
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", default="1,2,3,6")
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--check-bits", action="store_true", help="Also compare stacked and separate runs bit for bit.")
    args = parser.parse_args(argv)
    counts = [int(s) for s in args.runs.split(",")]
    if args.check_bits:
        threads = int(args.threads.split(",")[0])
        for runs in counts:
            checks = ", ".join(f"{name} {'equal' if ok else 'DIFFERENT'}" for name,
                               ok in same_bits(runs, threads).items())
            print(f"{runs} runs stacked vs alone, {threads} thread(s): {checks}", flush=True)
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
