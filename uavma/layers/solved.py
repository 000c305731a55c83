"""The solved and path layers (``action.layer: solved``, SPEC §11, docs/beams.md; ``action.layer:
path``, SPEC §12, docs/slot.md): each slot's precoders are the best ones for the UAV's position and
that slot's antennas (:class:`~uavma.solvers.beams.BeamSolver`), in place of the action's; under
``path`` the antennas are the best ones for the position too (:class:`~uavma.solvers.slot.SlotSolver`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uavma.layers.projection import PhysicalAction
from uavma.model.config import Reward
from uavma.model.system import SystemModel
from uavma.solvers.beams import BeamSolver
from uavma.solvers.slot import SlotSolver

__all__ = ["SolvedLayer", "PathLayer"]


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


@dataclass(frozen=True)
class PathLayer:
    """The solved antennas and beams of the UAV's position (see the module docstring); the
    ``fixed_antenna`` variant (FAP) keeps the λ/2 ULA and solves only the beams, as under ``solved``."""

    slot: SlotSolver | None  # None for FAP
    beams: SolvedLayer | None  # FAP's

    @classmethod
    def from_system(cls, system: SystemModel, reward: Reward, variant: str) -> "PathLayer":
        if variant == "fixed_antenna":
            return cls(None, SolvedLayer.from_system(system, reward))
        return cls(SlotSolver.from_system(system, reward), None)

    def __call__(self, system: SystemModel, act: PhysicalAction, uav_xy: Any) -> PhysicalAction:
        """``act`` (its velocity) of a UAV at ``uav_xy`` (..., 2) with the antennas and beams solved there."""
        if self.slot is None:
            return self.beams(system, act, uav_xy)
        sol = self.slot(system, uav_xy)
        return act._replace(antenna_x=sol.antenna_x, w_c=sol.w_c, w_e=sol.w_e)
