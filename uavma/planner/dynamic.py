"""The global Planner's dynamic program (SPEC §12; docs/planner.md): the mission as a shortest path
over positions, on a position grid.

Each slot's best value depends on the UAV's position alone, ``g(q)`` (:func:`uavma.solve_slot`: the
antennas and precoders solved for that position; :mod:`uavma.planner.table`), and the slots couple
only through the flight.  On the grid ``start + M (i, j)`` inside the area::

    V_T(q) = 0 if ||q - q_d|| <= r, else -inf
    V_t(q) = g(q) + max over ||q' - q|| <= v_max delta of [ objective of the move q -> q' + V_{t+1}(q') ]

the move's objective being its propulsion term, ``-w_propulsion E_u((q' - q)/delta) / (P_hover delta)``.
``V_0(start)`` is the best objective of every plan whose way-points are grid points: the global
optimum of the grid problem for the ``g`` that ``solve_slot`` finds.  The maximum over the moves of
a whole table is a grey-scale dilation with the moves' objectives as the structuring element,
compiled (a few ms for the 40 slots of a 5 m grid, where ``scipy.ndimage.grey_dilation`` took about
20 ms: the first slot of "Learned g + DP" plans with it at decision time).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from uavma._jit import njit
from uavma.layers.feasible import AREA_MARGIN, ARRIVAL_MARGIN
from uavma.model.propulsion import propulsion_energy
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel

__all__ = ["PositionGrid", "Program", "ValueTables", "solve_program", "value_tables", "move_offsets",
           "DEFAULT_GRID"]

#: The default grid spacing of ``uavma plan --method global``, m.
DEFAULT_GRID = 2.5


@dataclass(frozen=True)
class PositionGrid:
    """The cells ``start + spacing (i, j)`` inside the area, ``i in [i0, i0 + H)``, ``j in [j0, j0 + W)``."""

    spacing: float  # m
    start: tuple[float, float]
    i0: int
    j0: int
    shape: tuple[int, int]  # (H, W)

    @classmethod
    def of(cls, system: SystemModel, spacing: float) -> "PositionGrid":
        x0, x1, y0, y1 = system.area
        sx, sy = system.start
        i0, i1 = math.ceil((x0 - sx) / spacing - 1e-9), math.floor((x1 - sx) / spacing + 1e-9)
        j0, j1 = math.ceil((y0 - sy) / spacing - 1e-9), math.floor((y1 - sy) / spacing + 1e-9)
        return cls(float(spacing), (float(sx), float(sy)), i0, j0, (i1 - i0 + 1, j1 - j0 + 1))

    def positions(self) -> np.ndarray:
        """(H, W, 2) m: the cells' coordinates (computed the same way for every grid, so that a grid
        of half the spacing has the very same numbers at its even cells)."""
        i = np.arange(self.i0, self.i0 + self.shape[0], dtype=np.float64)
        j = np.arange(self.j0, self.j0 + self.shape[1], dtype=np.float64)
        x = self.start[0] + self.spacing * i
        y = self.start[1] + self.spacing * j
        return np.stack(np.broadcast_arrays(x[:, None], y[None, :]), axis=-1)

    @property
    def start_cell(self) -> tuple[int, int]:
        return -self.i0, -self.j0

    def allowed(self, system: SystemModel) -> np.ndarray:
        """(H, W) bool: the cells a way-point after the start may take: inside the area by the
        arrival projection's margin (which would move a way-point on the edge)."""
        x0, x1, y0, y1 = system.area
        margin = AREA_MARGIN * max(x1 - x0, y1 - y0)
        q = self.positions()
        return ((q[..., 0] >= x0 + margin) & (q[..., 0] <= x1 - margin)
                & (q[..., 1] >= y0 + margin) & (q[..., 1] <= y1 - margin))

    def visited(self, system: SystemModel) -> np.ndarray:
        """(H, W) bool: the cells a plan may visit: the allowed ones and the start."""
        cells = self.allowed(system)
        cells[self.start_cell] = True
        return cells

    def final(self, system: SystemModel) -> np.ndarray:
        """(H, W) bool: the cells within the arrival radius (with the arrival projection's margin)."""
        d = self.positions() - np.asarray(system.destination)
        return np.hypot(d[..., 0], d[..., 1]) <= system.arrival_radius * (1.0 - ARRIVAL_MARGIN)


def move_offsets(spacing: float, reach: float) -> np.ndarray:
    """Integer cell offsets (O, 2) of the moves within ``reach`` m (``v_max delta``), in a fixed order."""
    r = int(math.floor(reach / spacing + 1e-9))
    i, j = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
    keep = (spacing * spacing) * (i * i + j * j) <= reach * reach
    return np.stack([i[keep], j[keep]], axis=-1)


class Program(NamedTuple):
    """The solved dynamic program."""

    value: float  # V_0(start): the best objective over the grid's plans
    cells: np.ndarray  # (T+1, 2) int: the optimal plan's cells, from the start
    velocity: np.ndarray  # (T, 2) m/s
    seconds: float


class ValueTables(NamedTuple):
    """``V_t`` of the module docstring on a grid, and the moves it maximizes over."""

    tables: np.ndarray  # (T+1, H, W): V_t of every cell (-inf: the destination is out of reach)
    offsets: np.ndarray  # (O, 2) int: the moves' cell offsets
    cost: np.ndarray  # (O,) each move's objective (its propulsion term)
    grid: PositionGrid
    g: np.ndarray  # (H, W) the slot values the tables were made from

    def best_move(self, t: int, cell: np.ndarray) -> tuple[int, float]:
        """The index of the best move from ``cell`` in slot ``t`` (into the tables of slot ``t + 1``)
        and its score ``cost + V_{t+1}`` (-inf when no move reaches the destination in time)."""
        scores = _successors(self.tables[t + 1], cell, self.offsets) + self.cost
        best = int(np.argmax(scores))
        return best, float(scores[best])


def value_tables(system: SystemModel, reward: RewardModel, grid: PositionGrid, g: np.ndarray) -> ValueTables:
    """The backward recursion of the module docstring over ``g`` (H, W)."""
    delta, slots = system.slot_duration, system.slots
    offsets = move_offsets(grid.spacing, system.max_speed * delta)
    velocity = offsets * (grid.spacing / delta)
    cost = np.asarray(reward.objective(0.0, 0.0, propulsion_energy(velocity, delta, system.uav_power, xp=np)),
                      dtype=np.float64).reshape(len(offsets))
    allowed = grid.allowed(system)
    final = np.where(grid.final(system) & allowed, 0.0, -np.inf)
    tables = _backward(final, np.ascontiguousarray(g, dtype=np.float64), allowed,
                       np.ascontiguousarray(offsets, dtype=np.int64).reshape(-1, 2), cost, int(slots))
    return ValueTables(tables, offsets, cost, grid, g)


@njit(cache=True)
def _backward(final: np.ndarray, g: np.ndarray, allowed: np.ndarray, offsets: np.ndarray, cost: np.ndarray,
              slots: int) -> np.ndarray:
    """``V_t = g + max over moves o of [cost_o + V_{t+1}(cell + o)]`` on allowed cells (-inf elsewhere
    and off the grid), from ``V_T = final`` back to ``V_0``: (slots + 1, H, W).  ``V_{t+1}`` sits in
    a frame of -inf as wide as the longest move, so that each move is one pass over whole rows (which
    the compiler vectorizes) with no bounds to test."""
    h, w = g.shape
    r = 0
    for k in range(offsets.shape[0]):
        r = max(r, abs(offsets[k, 0]), abs(offsets[k, 1]))
    tables = np.empty((slots + 1, h, w))
    tables[slots] = final
    padded = np.full((h + 2 * r, w + 2 * r), -np.inf)
    best = np.empty((h, w))
    for t in range(slots - 1, -1, -1):
        padded[r : r + h, r : r + w] = tables[t + 1]
        best[:] = -np.inf
        for k in range(offsets.shape[0]):
            a, b, c = r + offsets[k, 0], r + offsets[k, 1], cost[k]
            for i in range(h):
                row, out = padded[a + i, b : b + w], best[i]
                for j in range(w):
                    out[j] = max(out[j], row[j] + c)
        for i in range(h):
            for j in range(w):
                tables[t, i, j] = g[i, j] + best[i, j] if allowed[i, j] else -np.inf
    return tables


def solve_program(system: SystemModel, reward: RewardModel, grid: PositionGrid, g: np.ndarray) -> Program:
    """The dynamic program of the module docstring over ``g`` (H, W), and its optimal plan."""
    t0 = time.perf_counter()
    v = value_tables(system, reward, grid, g)
    # the start may lie on the area's edge: it is never moved, so its own value comes from V_1
    s = grid.start_cell
    cells = [np.array(s)]
    value = float(g[s] + v.best_move(0, cells[0])[1])
    for t in range(system.slots):
        cells.append(cells[-1] + v.offsets[v.best_move(t, cells[-1])[0]])
    cells = np.array(cells)
    return Program(value, cells, np.diff(cells, axis=0) * (grid.spacing / system.slot_duration),
                   time.perf_counter() - t0)


def _successors(table: np.ndarray, cell: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``table`` at ``cell + o`` for every offset (-inf off the grid)."""
    target = cell + offsets
    inside = (target >= 0).all(-1) & (target < np.array(table.shape)).all(-1)
    out = np.full(len(offsets), -np.inf)
    out[inside] = table[target[inside, 0], target[inside, 1]]
    return out
