"""The expert of one layout: the global Planner's value tables ``V_t`` (:mod:`uavma.planner.dynamic`)
answer the best move from any state, on the optimal path or off it."""

from __future__ import annotations

import numpy as np

from uavma.model.config import Config
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.planner.dynamic import PositionGrid, value_tables

__all__ = ["Expert"]


class Expert:
    """``action(t, q)``: the path layer's action (velocity / v_max) of the program's best move from
    the grid cell nearest ``q`` in slot ``t``, aimed from ``q`` itself at the move's target cell (so
    that a state off the grid is steered back onto the optimal moves)."""

    def __init__(self, config: Config, g: np.ndarray, grid: float) -> None:
        self.system = system = SystemModel.from_config(config)
        cells = PositionGrid.of(system, grid)
        if g.shape != cells.shape:
            raise ValueError(f"g: expected the grid's shape {cells.shape}, got {g.shape}")
        self.values = value_tables(system, RewardModel.from_system(system, config.reward), cells, g)
        self.cells = cells
        self.positions = cells.positions()
        self.destination = np.asarray(system.destination, dtype=np.float64)

    def nearest_cell(self, q: np.ndarray) -> np.ndarray:
        c = self.cells
        ij = np.rint((np.asarray(q, dtype=np.float64) - np.asarray(c.start)) / c.spacing).astype(np.int64)
        return np.clip(ij - np.array([c.i0, c.j0]), 0, np.array(c.shape) - 1)

    def action(self, t: int, q: np.ndarray) -> np.ndarray:
        """(2,) in the unit disc.  Where no move reaches the destination in time, straight at it."""
        s = self.system
        cell = self.nearest_cell(q)
        move, score = self.values.best_move(int(t), cell)
        target = self.positions[tuple(cell + self.values.offsets[move])] if np.isfinite(score) else self.destination
        y = (target - np.asarray(q, dtype=np.float64)) / (s.max_speed * s.slot_duration)
        return y / max(1.0, float(np.hypot(*y)))
