"""The model-based Planner (``uavma plan``, method ``Planner``): the whole mission optimized at once
with gradients through the environment's own physics.

- :mod:`uavma.planner.problem`: the differentiable problem (objective, constraints, parameterization);
- :mod:`uavma.planner.optimizer`: the augmented Lagrangian with L-BFGS, one restart;
- :mod:`uavma.planner.run`: restarts, their checkpoints, the checked result, ``plan()`` and ``save_plan()``.
"""

from uavma.planner.optimizer import RestartResult, optimize_restarts
from uavma.planner.problem import PlannerSettings, PlanProblem, PlanTerms, planning_config
from uavma.planner.run import PLANNER_METHOD, CheckpointMismatch, PlanResult, plan, replay_episode, save_plan

__all__ = [
    "PlannerSettings",
    "PlanProblem",
    "PlanTerms",
    "PlanResult",
    "RestartResult",
    "plan",
    "save_plan",
    "replay_episode",
    "optimize_restarts",
    "PLANNER_METHOD",
    "CheckpointMismatch",
    "planning_config",
]
