"""``uavma plan``: the Planner, by either method (SPEC §12; docs/planner.md).

- ``global`` (the default): the dynamic program over a position grid (:mod:`uavma.planner.dynamic`)
  with each cell's slot solved by :func:`uavma.solve_slot` (:mod:`uavma.planner.table`), its plan
  replayed in the environment under ``action.layer: path``; then the local method started from that
  plan; the better of the two missions is the result.  FAP: the same program with the beams at
  the λ/2 ULA.  FT: the straight line, each way-point's slot solved (the trajectory is fixed).
- ``local``: the multi-restart augmented-Lagrangian L-BFGS of :mod:`uavma.planner.local`.

Either way the plan is executed in the environment (FT: evaluated as a whole) and scored by
:func:`uavma.evaluate_plan`.
"""

from __future__ import annotations

import dataclasses
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import numpy as np

from uavma._io import folder_lock
from uavma.env.rollout import plan_episode
from uavma.layers.projection import ActionProjection, check_variant
from uavma.model.config import Config
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.planner.dynamic import DEFAULT_GRID, solve_program
from uavma.planner.local import plan_local
from uavma.planner.problem import PlannerSettings, planning_config
from uavma.planner.result import PlanResult, replay_episode
from uavma.planner.table import grid_table, slot_table

__all__ = ["plan", "plan_global", "PLANNER_METHODS"]

#: ``uavma plan --method``: the first is the default.
PLANNER_METHODS = ("global", "local")


def plan(
    config: Config | None = None,
    variant: str = "full",
    method: str = "global",
    grid: float = DEFAULT_GRID,
    restarts: int = 8,
    iterations: int | None = None,
    seed: int = 0,
    threads: int = 1,
    progress: bool = True,
    out_dir: str | Path | None = None,
    settings: PlannerSettings | None = None,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
) -> PlanResult:
    """The Planner's best plan for ``config`` (the paper preset by default) and ``variant``.

    ``method="global"``: :func:`plan_global` on a grid of ``grid`` m (``restarts`` does not apply: the
    local method runs once, from the program's plan, with ``iterations``).  ``method="local"``:
    :func:`~uavma.planner.local.plan_local` with ``restarts`` restarts.  ``workers`` processes share
    the slot table (global) or the batches of restarts (local); ``backend="ray"`` makes the global
    method's table chunks Ray tasks instead (on the cluster at ``address``, or a local instance of
    ``workers`` CPUs; the same table).  ``out_dir`` keeps what is finished, so that the same call
    resumes.  The ``action`` section of ``config`` is ignored."""
    if method not in PLANNER_METHODS:
        raise ValueError(f"method: must be one of {', '.join(PLANNER_METHODS)}, got {method!r}")
    if method == "local":
        if backend != "local":
            raise ValueError(f"backend: the local method runs in local processes only, got {backend!r}")
        return plan_local(config, variant, restarts, iterations, seed, threads, progress, out_dir, settings, workers)
    return plan_global(config, variant, grid, iterations, seed, threads, progress, out_dir, settings, workers,
                       backend=backend, address=address)


def plan_global(config: Config | None = None, variant: str = "full", grid: float = DEFAULT_GRID,
                iterations: int | None = None, seed: int = 0, threads: int = 1, progress: bool = True,
                out_dir: str | Path | None = None, settings: PlannerSettings | None = None, workers: int = 1,
                polish: bool = True, backend: str = "local", address: str | None = None) -> PlanResult:
    """The global method (module docstring): the program's plan and, with ``polish``, the local
    method started from it; the better mission (feasible first, then by objective)."""
    config = Config.coerce(config)
    check_variant(variant)
    if not grid > 0:
        raise ValueError(f"grid: must be > 0 m, got {grid!r}")
    t0 = time.perf_counter()
    with folder_lock(out_dir) if out_dir is not None else nullcontext():
        if variant == "fixed_trajectory":
            return _straight_line(config, out_dir, workers, progress, t0)
        system = SystemModel.from_config(config)
        cells, wanted, table, g = grid_table(config, variant, grid, out_dir, workers, progress, backend, address)
        program = solve_program(system, RewardModel.from_system(system, config.reward), cells, g)
        if not np.isfinite(program.value):
            raise ValueError(f"grid: no plan on a grid of {grid:g} m reaches the destination (no cell within the "
                             f"arrival radius of {system.arrival_radius:g} m, or none in reach); use a finer --grid")
        actions = program.velocity / system.max_speed  # the path layer's action: the velocity in [-1, 1]
        t_replay = time.perf_counter()
        mission = replay_episode(config, variant, actions, layer="path")
        info: dict[str, Any] = {
            "value": program.value, "grid_m": grid, "cells": int(wanted.sum()), "table_s": table.seconds,
            "table_computed": table.computed, "table_reused": table.reused, "solve_s": program.seconds,
            "replay_s": time.perf_counter() - t_replay, "replay_objective": mission.objective,
            "relative_gap": abs(mission.objective - program.value) / max(abs(program.value), 1e-300),
        }
        result = PlanResult(planning_config(config, "path"), variant, actions, mission, 0.0, threads, workers, seed,
                            settings or PlannerSettings(), method="global", program=info, layer="path")
        if polish:
            result = _polished(result, system, table, wanted, program.cells, iterations, seed, threads, progress,
                               out_dir, settings)
        result.wall_s = time.perf_counter() - t0
        return result


def _polished(result: PlanResult, system: SystemModel, table: Any, wanted: np.ndarray, path: np.ndarray,
              iterations: int | None, seed: int, threads: int, progress: bool, out_dir: str | Path | None,
              settings: PlannerSettings | None) -> PlanResult:
    """The local method from the program's plan (its antennas as near as the solved layer's action
    reaches them); its mission replaces the program's where it is better."""
    t0 = time.perf_counter()
    projection = ActionProjection.from_system(system, result.variant, precoders=False)
    velocity = result.actions  # already / v_max
    parts = [velocity]
    if projection.has_antennas:
        index = np.cumsum(wanted.reshape(-1)) - 1  # the table's row of each wanted cell
        flat = path[:-1, 0] * wanted.shape[1] + path[:-1, 1]
        parts.append(projection.antenna_action(table.antenna_x[index[flat]]))
    start = np.concatenate(parts, axis=-1)
    folder = None if out_dir is None else Path(out_dir) / "polish" / f"grid_{result.program['grid_m']:g}m"
    local = plan_local(result.config, result.variant, 1, iterations, seed, threads, progress, folder, settings,
                       workers=1, start=start)
    info = dict(result.program or {}, local_objective=local.mission.objective, local_s=time.perf_counter() - t0)
    if _better(local, result):
        return dataclasses.replace(local, method="global", program=dict(info, chosen="local"), layer="solved",
                                   workers=result.workers)
    return dataclasses.replace(result, program=dict(info, chosen="program"))


def _better(a: PlanResult, b: PlanResult) -> bool:
    if a.mission.plan.feasible != b.mission.plan.feasible:
        return a.mission.plan.feasible
    return a.mission.objective > b.mission.objective


def _straight_line(config: Config, out_dir: str | Path | None, workers: int, progress: bool, t0: float) -> PlanResult:
    """FT: the straight line at constant speed, each way-point's antennas and beams solved."""
    from uavma.layers.projection import straight_line_velocity

    system = SystemModel.from_config(config)
    velocity = np.tile(straight_line_velocity(system), (system.slots, 1))
    here = np.asarray(system.waypoints(velocity, xp=np))[:-1]
    table = slot_table(config, "full", here, out_dir, workers, progress)
    mission = plan_episode(config, velocity, table.w_c, table.w_e, table.antenna_x)
    info = {"value": mission.objective, "grid_m": None, "cells": len(here), "table_s": table.seconds,
            "table_computed": table.computed, "table_reused": table.reused}
    return PlanResult(config, "fixed_trajectory", np.zeros((system.slots, 0)), mission, time.perf_counter() - t0, 1,
                      workers, 0, PlannerSettings(), method="global", program=info, layer="none")
