"""Planner speed (``uavma bench planner``): wall time per plan and the objective it reaches.

Each seed is one call of :func:`uavma.planner.plan` on the preset (``full`` variant) with the given
restarts, iterations and torch threads, nothing reused from disk; the restarts of one plan are
optimized as one batched problem (``PlannerSettings.batch``).
"""

from __future__ import annotations

from typing import Any

from uavma.bench import machine_line

__all__ = ["bench_planner", "report"]


def bench_planner(seeds: tuple[int, ...] = (0, 1, 2), restarts: int = 8, iterations: int | None = None, threads: int = 2) -> dict[str, Any]:
    """``{"rows": [{"seed", "wall_s", "objective", "feasible"}...], ...}`` for one plan per seed."""
    from uavma.planner import plan

    rows = []
    for seed in seeds:
        result = plan(restarts=restarts, iterations=iterations, seed=seed, threads=threads, progress=False)
        rows.append({"seed": seed, "wall_s": result.wall_s, "objective": result.mission.objective, "feasible": bool(result.mission.plan.feasible)})
    return {"machine": machine_line(), "threads": threads, "restarts": restarts, "iterations": iterations or "default", "rows": rows}


def report(result: dict[str, Any]) -> str:
    lines = [
        f"machine: {result['machine']}; {result['threads']} torch thread(s); {result['restarts']} restarts x {result['iterations']} iterations per plan",
        "",
        "| seed | s per plan | objective | feasible |",
        "|---|---|---|---|",
    ]
    lines += [f"| {r['seed']} | {r['wall_s']:.1f} | {r['objective']:.2f} | {r['feasible']} |" for r in result["rows"]]
    return "\n".join(lines)
