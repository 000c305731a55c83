"""What the Planner returns, either method (:mod:`uavma.planner.run`): the plan as the environment
executes it, and how it was found; its replay in the environment and its files."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavma.env.rollout import Episode
from uavma.model.config import Config
from uavma.planner.optimizer import RestartResult
from uavma.planner.problem import PlannerSettings, planning_config

__all__ = ["PlanResult", "save_plan", "replay_episode", "PLANNER_METHOD", "CheckpointMismatch"]

PLANNER_METHOD = "Planner"


class CheckpointMismatch(ValueError):
    """The output folder holds restarts of a different planning problem."""


@dataclass
class PlanResult:
    """The best plan found, as the environment executes it (``mission``, the one source of its
    metrics, beams, reward and :func:`uavma.evaluate_plan` check), and how it was found."""

    config: Config
    variant: str
    actions: np.ndarray  # (T, D) normalized actions in the environment's box
    mission: Episode  # the actions replayed: SPEC §8 totals, rewards, executed plan, evaluate_plan, objective
    wall_s: float  # elapsed optimization time (plus the recorded time of reused restarts) + the final check
    threads: int  # torch threads of each process
    workers: int
    seed: int
    settings: PlannerSettings
    restarts: list[RestartResult] = field(default_factory=list)
    best_restart: int = 0
    method: str = "local"  # how the plan was found: global (the dynamic program, then local) or local
    program: dict[str, Any] | None = None  # global: the dynamic program's value, grid, table and times
    layer: str = "solved"  # the action layer the actions replay under (global: path, or solved after local)

    def summary(self) -> dict[str, Any]:
        """metrics.json content besides what :func:`uavma.env.rollout.save_episode` adds."""
        return {
            "method": PLANNER_METHOD,
            "variant": self.variant,
            "feasible": self.mission.plan.feasible,
            "violated_constraints": self.mission.plan.violated_constraints(),
            "wall_s": self.wall_s,
            "threads": self.threads,
            "workers": self.workers,
            "seed": self.seed,
            "restarts": len(self.restarts),
            "best_restart": self.best_restart,
            "iterations": self.settings.iterations,
            "restart_results": [r.summary() for r in self.restarts],
            "planner_method": self.method,
            "layer": self.layer,
            **({"program": self.program} if self.program is not None else {}),
        }


def replay_episode(config: Config, variant: str, actions: np.ndarray, layer: str = "solved") -> Episode:
    """Run the Planner's normalized ``actions`` (T, D) open-loop in the environment, under
    :func:`planning_config` (``action.layer: solved``, or ``path``) whatever ``config``'s action
    section says."""
    from uavma.env import CovertWPTEnv
    from uavma.env.rollout import run_episode

    env = CovertWPTEnv(config=planning_config(config, layer), variant=variant)
    rows = iter(np.asarray(actions, dtype=np.float64))
    return run_episode(env, lambda obs: next(rows))


def save_plan(result: PlanResult, out_dir: str | Path) -> None:
    """Write ``plan.npz`` (the arguments of :func:`uavma.evaluate_plan`), ``metrics.json`` (the
    SPEC §8 episode metrics plus objective, feasibility, violated constraints, wall_s),
    ``trajectory.csv`` and ``config.yaml`` into ``out_dir``, each atomically."""
    from uavma.env.rollout import save_episode

    out = Path(out_dir)
    result.config.save(out / "config.yaml")
    save_episode(result.mission, out, result.summary())
