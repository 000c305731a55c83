"""Planner speed (``uavma bench planner``): wall time per plan and the objective it reaches.

``global`` (the default): one call of :func:`uavma.planner.plan` on the preset (``full`` variant)
from a cold start (no table on disk; the compiled kernels cached as after any first use), on a
grid of ``grid`` m, its slot table shared by the worker processes; it has no random part, so one
run.  ``local``: one call per seed of the local method with the given restarts and iterations,
its restarts optimized as batched problems shared by the workers.  Default: 2 workers x 1 torch
thread, i.e. 2 cores.
"""

from __future__ import annotations

import time
from typing import Any

from uavma.bench import machine_line

__all__ = ["bench_planner", "report"]


def bench_planner(seeds: tuple[int, ...] = (0, 1, 2), restarts: int = 8, iterations: int | None = None,
                  threads: int = 1, workers: int = 2, method: str = "global", grid: float = 2.5) -> dict[str, Any]:
    """``{"rows": [{"seed", "wall_s", "objective", "feasible"}...], ...}``, one row per plan
    (``wall_s`` includes starting the worker processes)."""
    from uavma.planner import plan

    rows = []
    for seed in seeds if method == "local" else seeds[:1]:
        t0 = time.perf_counter()
        result = plan(method=method, grid=grid, restarts=restarts, iterations=iterations, seed=seed, threads=threads,
                      workers=workers, progress=False)
        wall = time.perf_counter() - t0
        row = {"seed": seed, "wall_s": wall, "objective": result.mission.objective,
               "feasible": bool(result.mission.plan.feasible)}
        if result.program is not None:
            row.update(program_value=result.program["value"], table_s=result.program["table_s"])
        rows.append(row)
    return {"machine": machine_line(), "threads": threads, "workers": workers, "method": method, "grid_m": grid,
            "restarts": restarts, "iterations": iterations or "default", "rows": rows}


def report(result: dict[str, Any]) -> str:
    method = result.get("method", "local")
    if method == "global":
        head = (f"machine: {result['machine']}; {result.get('workers', 1)} worker process(es) x {result['threads']} "
                f"torch thread(s); the global method on a {result['grid_m']:g} m grid, from a cold start, then the "
                f"local method from its plan ({result['iterations']} iterations)")
        lines = [head, "", "| s per plan | of it, the slot table | program's value | objective | feasible |",
                 "|---|---|---|---|---|"]
        lines += [f"| {r['wall_s']:.1f} | {r['table_s']:.1f} | {r['program_value']:.2f} | {r['objective']:.2f} | "
                  f"{r['feasible']} |" for r in result["rows"]]
        return "\n".join(lines)
    lines = [f"machine: {result['machine']}; {result.get('workers', 1)} worker process(es) x {result['threads']} torch "
             f"thread(s); the local method, {result['restarts']} restarts x {result['iterations']} iterations per plan",
             "", "| seed | s per plan | objective | feasible |", "|---|---|---|---|",]
    lines += [f"| {r['seed']} | {r['wall_s']:.1f} | {r['objective']:.2f} | {r['feasible']} |" for r in result["rows"]]
    return "\n".join(lines)
