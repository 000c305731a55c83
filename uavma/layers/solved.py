"""The solved layer (``action.layer: solved``, SPEC §11; docs/beams.md): each slot's precoders are
the best ones for the UAV's position and that slot's antennas (:class:`~uavma.solvers.beams.BeamSolver`),
in place of the action's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uavma.layers.projection import PhysicalAction
from uavma.model.config import Reward
from uavma.model.system import SystemModel
from uavma.solvers.beams import BeamSolver

__all__ = ["SolvedLayer"]


@dataclass(frozen=True)
class SolvedLayer:
    """The solved beams of a physical action (see the module docstring)."""

    solver: BeamSolver

    @classmethod
    def from_system(cls, system: SystemModel, reward: Reward) -> "SolvedLayer":
        return cls(BeamSolver.from_system(system, reward))

    def __call__(self, system: SystemModel, act: PhysicalAction, uav_xy: Any) -> PhysicalAction:
        """``act`` of a UAV at ``uav_xy`` (..., 2) with the beams solved for its antennas."""
        beams = self.solver(system, uav_xy, act.antenna_x)
        return act._replace(w_c=beams.w_c, w_e=beams.w_e)
