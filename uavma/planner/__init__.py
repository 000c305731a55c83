"""The Planner (``uavma plan``, method ``Planner``): the reference optimizer of the whole mission.

- :mod:`uavma.planner.run`: ``plan()``, by either method: ``global`` (the default) or ``local``;
- :mod:`uavma.planner.dynamic`: the global method's position grid and dynamic program;
- :mod:`uavma.planner.table`: each grid cell's solved slot, computed in chunks and kept on disk;
- :mod:`uavma.planner.local`: the local method: restarts of the augmented Lagrangian, their checkpoints;
- :mod:`uavma.planner.problem`: the local method's differentiable problem (objective, constraints, parameterization);
- :mod:`uavma.planner.optimizer`: the augmented Lagrangian with L-BFGS, one batch of restarts;
- :mod:`uavma.planner.result`: the result, its replay in the environment and its files.
"""

from uavma.planner.dynamic import DEFAULT_GRID
from uavma.planner.local import plan_local
from uavma.planner.optimizer import RestartResult, optimize_restarts
from uavma.planner.problem import PlannerSettings, PlanProblem, PlanTerms, planning_config
from uavma.planner.result import PLANNER_METHOD, CheckpointMismatch, PlanResult, replay_episode, save_plan
from uavma.planner.run import PLANNER_METHODS, plan, plan_global
from uavma.planner.table import TableMismatch

__all__ = [
    "PlannerSettings",
    "PlanProblem",
    "PlanTerms",
    "PlanResult",
    "RestartResult",
    "plan",
    "plan_global",
    "plan_local",
    "save_plan",
    "replay_episode",
    "optimize_restarts",
    "PLANNER_METHOD",
    "PLANNER_METHODS",
    "DEFAULT_GRID",
    "CheckpointMismatch",
    "TableMismatch",
    "planning_config",
]
