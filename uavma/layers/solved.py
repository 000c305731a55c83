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
        x, w_c, w_e = self.solve(system, uav_xy, act.antenna_x)
        return act._replace(w_c=w_c, w_e=w_e)

    def solve(self, system: SystemModel, uav_xy: Any, antenna_x: Any) -> tuple[Any, Any, Any]:
        """``(antenna_x, w_c, w_e)`` of the slots at ``uav_xy`` with these antennas."""
        beams = self.solver(system, uav_xy, antenna_x)
        return antenna_x, beams.w_c, beams.w_e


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
        x, w_c, w_e = self.solve(system, uav_xy, act.antenna_x)
        return act._replace(antenna_x=x, w_c=w_c, w_e=w_e)

    def solve(self, system: SystemModel, uav_xy: Any, antenna_x: Any) -> tuple[Any, Any, Any]:
        """``(antenna_x, w_c, w_e)`` of the slots at ``uav_xy``: ``solve_slot``'s, or FAP's beams at
        ``antenna_x`` (the ULA)."""
        if self.slot is None:
            return self.beams.solve(system, uav_xy, antenna_x)
        sol = self.slot(system, uav_xy)
        return sol.antenna_x, sol.w_c, sol.w_e
