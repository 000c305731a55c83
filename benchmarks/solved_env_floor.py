"""Where a step of the environment under ``action.layer: solved`` spends its time.

Usage: ``python benchmarks/solved_env_floor.py [--steps 2000] [--core 0]`` (about 30 s).  One
pinned core, one thread.  Steps/s of the raw environment under ``solved`` as it is; with the beam
solver's one-parameter dual search replaced by a replay of its own answers (so the rest of the
solve still runs); with the whole solve replayed; and under ``paper``.  The replays return what
the solver returned on a first pass over the same actions, so every variant executes the same
missions.  The numbers in docs/beams.md and docs/benchmarks.md come from the defaults.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy loads: one thread
import numpy as np  # noqa: E402

import uavma  # noqa: E402
from uavma.solvers import _beam_search  # noqa: E402
from uavma.solvers.beams import BeamSolver  # noqa: E402


def _rate(env, actions: np.ndarray, repeats: int = 3) -> float:
    def run() -> None:
        env.reset(seed=0)
        for a in actions:
            if env.step(a)[2]:
                env.reset()

    run()  # warm-up
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = max(best, len(actions) / (time.perf_counter() - t0))
    return best


def _replayed(owner, name: str, env, actions: np.ndarray) -> float:
    """Steps/s with ``owner.name`` replaying the answers it gave on a first pass over ``actions``."""
    real, answers = getattr(owner, name), []

    def record(*args):
        answers.append(real(*args))
        return answers[-1]

    setattr(owner, name, record)
    try:
        env.reset(seed=0)
        for a in actions:
            if env.step(a)[2]:
                env.reset()
        replay = itertools.cycle(answers)
        setattr(owner, name, lambda *args: next(replay))
        return _rate(env, actions)
    finally:
        setattr(owner, name, real)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--core", type=int, default=0)
    args = parser.parse_args()
    os.sched_setaffinity(0, {args.core})
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
    rng = np.random.default_rng(0)
    env = uavma.make_env({"action": {"layer": "solved"}})
    actions = rng.uniform(-1, 1, size=(args.steps, env.action_space.shape[0])).astype(np.float32)
    paper = uavma.make_env()
    paper_actions = rng.uniform(-1, 1, size=(args.steps, paper.action_space.shape[0])).astype(np.float32)
    print(f"one core ({args.core}), one thread, {args.steps} steps, best of 3")
    print(f"solved, as it is:               {_rate(env, actions):7,.0f} steps/s")
    print(f"solved, the dual search free:   {_replayed(_beam_search, '_search', env, actions):7,.0f} steps/s")
    print(f"solved, the whole solve free:   {_replayed(BeamSolver, '__call__', env, actions):7,.0f} steps/s")
    print(f"paper layer:                    {_rate(paper, paper_actions):7,.0f} steps/s")


if __name__ == "__main__":
    main()
