"""uavma: a UAV-carried movable-antenna array that powers IoT nodes by wireless power transfer and,
under that energy signal, talks covertly to a user while a Warden listens.

Public contract (SPEC §5, §11, §12): :class:`Config`, :func:`evaluate_plan` / :class:`PlanMetrics`,
:func:`solve_beams`, :func:`solve_slot`, and the Gymnasium environment ``uavma/CovertWPT-v0`` registered on import.
"""

from __future__ import annotations

import gymnasium as _gym

from uavma.env import ENV_ID
from uavma.errors import ConfigError
from uavma.model.config import Config
from uavma.model.metrics import PlanMetrics, evaluate_plan
from uavma.solvers.beams import solve_beams
from uavma.solvers.slot import solve_slot

__all__ = ["Config", "ConfigError", "PlanMetrics", "evaluate_plan", "solve_beams", "solve_slot", "ENV_ID", "make_env",
           "__version__"]
__version__ = "0.1.0"

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="uavma.env.covert_wpt:CovertWPTEnv",
                  vector_entry_point="uavma.env.vector:CovertWPTVectorEnv")


def make_env(config=None, variant: str = "full"):
    """The raw environment (no Gymnasium wrappers), e.g. for speed; ``gymnasium.make(ENV_ID, ...)`` also works."""
    from uavma.env import CovertWPTEnv

    return CovertWPTEnv(config=config, variant=variant)
