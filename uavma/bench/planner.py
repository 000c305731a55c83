"""Planner speed (``uavma bench planner``): wall time per plan and the objective it reaches.

Each seed is one call of :func:`uavma.planner.plan` on the preset (``full`` variant) with the given
restarts, iterations, worker processes and torch threads per worker, nothing reused from disk; the
restarts of one plan are optimized as batched problems (``PlannerSettings.batch``), shared by the
workers (default: 2 workers x 1 thread, i.e. 2 cores).
"""

from __future__ import annotations

import time
from typing import Any

from uavma.bench import machine_line

__all__ = ["bench_planner", "report"]


def bench_planner(seeds: tuple[int, ...] = (0, 1, 2), restarts: int = 8, iterations: int | None = None,
                  threads: int = 1, workers: int = 2) -> dict[str, Any]:
    """``{"rows": [{"seed", "wall_s", "objective", "feasible"}...], ...}`` for one plan per seed
    (``wall_s`` includes starting the worker processes)."""
    from uavma.planner import plan

    rows = []
    for seed in seeds:
        t0 = time.perf_counter()
        result = plan(restarts=restarts, iterations=iterations, seed=seed, threads=threads, workers=workers,
                      progress=False)
        wall = time.perf_counter() - t0
        rows.append({"seed": seed, "wall_s": wall, "objective": result.mission.objective,
                     "feasible": bool(result.mission.plan.feasible)})
    return {"machine": machine_line(), "threads": threads, "workers": workers, "restarts": restarts,
            "iterations": iterations or "default", "rows": rows}


def report(result: dict[str, Any]) -> str:
    lines = [f"machine: {result['machine']}; {result.get('workers', 1)} worker process(es) x {result['threads']} torch "
             f"thread(s); {result['restarts']} restarts x {result['iterations']} iterations per plan", "",
             "| seed | s per plan | objective | feasible |", "|---|---|---|---|",]
    lines += [f"| {r['seed']} | {r['wall_s']:.1f} | {r['objective']:.2f} | {r['feasible']} |" for r in result["rows"]]
    return "\n".join(lines)
