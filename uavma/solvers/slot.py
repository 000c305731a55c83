"""The best antennas and precoders of one slot (SPEC §12): :func:`solve_slot`.

The antenna positions act on one slot only, like the precoders, so a slot's best value depends on
the UAV's position alone::

    g(q) = max over x, w_c, w_e of  a_E sum_m E_m / E_ref + a_R R_c / R_ref     (SPEC §11's objective)

with ``x_n in [0, L]``, adjacent spacings ``>= lambda/2``, power and covertness as in §11.  For
given antennas the precoders are :class:`~uavma.solvers.beams.BeamSolver`'s; this module searches
the antennas (docs/slot.md derives and measures the method).

**Minorize-maximize.**  Every channel is ``h_i = A[:, i]`` with ``A[n, i] = sqrt(g_i) e^{j k c_i x_n}``,
and any precoder the solver returns lies in the span of the channels: ``w = A u``.  Hold the
coefficients ``u`` of both beams fixed and move the antennas: ``w' = A' u`` is a beam of the new
array, and after the energy beam is projected off the covert user (``h_c^H w_e = 0``, as the solver
keeps it) and the power split between the two is re-chosen in closed form under the covert cap
(:func:`~uavma.solvers._beam_families.power_split`), it is feasible.  Its value is a lower bound on
``g`` at the new array that equals ``g`` at the current one: a model that can be maximized over the
antennas cheaply, since moving one antenna changes one rank-one term of the Gram matrix
``A^H A = sum_n b(x_n) b(x_n)^H``, and the model's value then costs O(number of entities) per
candidate position.  One iteration: a coordinate search of the model (each antenna in turn over a
grid of ``[0, L]`` away from the others, then zooms around the best), then the beams solved exactly
at the new array; the value never decreases.

**Starts.**  The landscape over the antennas is rugged near the Warden, so the search starts from
the same :attr:`SlotSearch.starts` arrays at every position (a position's result never depends on
its batch): the lambda/2 ULA, the full span with equal spacings, the splits of the ULA into two
sub-arrays at both ends of ``[0, L]``, and fixed random arrays.  It runs one iteration from each,
keeps the best :attr:`SlotSearch.keep` and iterates them until they stop improving.  Over a
Warden's disc the model keeps the covert cap at :attr:`SlotSearch.warden_directions` directions of
the disc (the exact solve then makes the beams covert over all of it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from uavma.model.config import Config, Reward
from uavma.model.physics import SystemModel, geometry, warden_disc
from uavma.solvers.beams import BeamSolver, atoms, checked_slots, disc_rows

__all__ = ["solve_slot", "SlotSolver", "SlotSolution", "SlotSearch"]

Array = Any


class SlotSolution(NamedTuple):
    """The solved antennas and beams of a batch of UAV positions (leading shape ``...``)."""

    antenna_x: np.ndarray  # (..., N) m, x_1 = 0
    w_c: np.ndarray  # (..., N) complex, sqrt(W)
    w_e: np.ndarray  # (..., N) complex, sqrt(W)
    value: np.ndarray  # (...,) the slot's energy and rate terms of the objective (SPEC §6 normalization)


@dataclass(frozen=True)
class SlotSearch:
    """Hyperparameters of the antenna search (the same for every scenario; docs/slot.md measures them)."""

    starts: int = 16  # the ULA and starts - 1 fixed random arrays
    keep: int = 4  # starts iterated after the first iteration
    iterations: int = 6  # at most, after the first (a start stops when an iteration does not improve it)
    grid: int = 33  # points of [0, L] per antenna and sweep
    zooms: int = 2  # rounds of zoom_points points around the best, each 2 / (zoom_points - 1) as wide
    zoom_points: int = 9
    sweeps: int = 2  # passes over the antennas per iteration
    first_sweeps: int = 2  # in the first iteration, from every start
    probes: int = 2  # per antenna: the model's best alternatives solved exactly (0: none)
    probe_keep: int = 1  # kept arrays that are probed
    probe_rounds: int = 3  # at most, each followed by iterations
    warden_directions: int = 8  # directions of the Warden's disc in the model (warden_radius > 0)
    seed: int = 0  # of the random start arrays

    def __post_init__(self) -> None:
        for name in ("starts", "keep", "grid", "zoom_points", "sweeps", "warden_directions"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)!r}")
        for name in ("iterations", "zooms", "probes", "probe_keep", "probe_rounds"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")


def start_arrays(num_antennas: int, wavelength: float, array_length: float, count: int, seed: int = 0) -> np.ndarray:
    """``count`` feasible arrays (count, N) with ``x_1 = 0``: the lambda/2 ULA, the full span with
    equal spacings, the N - 1 splits of the ULA into two lambda/2 sub-arrays at both ends of
    ``[0, L]``, then arrays drawn uniformly (seeded) from the feasible set (spacings lambda/2 plus a
    uniform point of the simplex of the slack ``L - (N-1) lambda/2``)."""
    n, half = num_antennas, wavelength / 2.0
    ula = np.arange(n, dtype=np.float64) * half
    if n == 1:
        return ula[None]
    slack = array_length - (n - 1) * half
    structured = [ula, np.linspace(0.0, array_length, n)]
    structured += [np.where(np.arange(n) < k, ula, ula + slack) for k in range(1, n)]
    random = max(count - len(structured), 0)
    gaps = half + np.random.default_rng(seed).dirichlet(np.ones(n), size=random)[:, : n - 1] * slack
    drawn = np.concatenate([np.zeros((random, 1)), np.cumsum(gaps, -1)], -1)
    return np.concatenate([np.array(structured), drawn])[:count]


@dataclass(frozen=True)
class SlotSolver:
    """:func:`solve_slot` for one system model and reward weights (constants computed once)."""

    beams: BeamSolver
    starts: np.ndarray  # (S, N) the start arrays
    search: SlotSearch

    @classmethod
    def from_config(cls, config: Config, search: SlotSearch | None = None) -> "SlotSolver":
        return cls.from_system(SystemModel.from_config(config), config.reward, search)

    @classmethod
    def from_system(cls, system: SystemModel, weights: Reward, search: SlotSearch | None = None) -> "SlotSolver":
        search = search or SlotSearch()
        starts = start_arrays(system.num_antennas, system.wavelength, system.array_length, search.starts, search.seed)
        return cls(BeamSolver.from_system(system, weights), starts, search)

    def __call__(self, system: SystemModel, uav_xy: Array) -> SlotSolution:
        """The solved antennas and beams at ``uav_xy`` (..., 2): every position in one compiled call
        (:func:`~uavma.solvers._slot_kernel.solve_positions`); over a Warden's disc, the beams of the
        best array then solved again with the ascent (:class:`~uavma.solvers.beams.BeamSolver`), as
        :func:`uavma.solve_beams` solves them, and the λ/2 ULA's where they could be better (:meth:`_polished`)."""
        from uavma.solvers._slot_kernel import solve_positions

        uav_xy = np.asarray(uav_xy, dtype=np.float64)
        batch = uav_xy.shape[:-1]
        xy = uav_xy.reshape(-1, 2)
        layouts = _flat_layouts(system, batch)
        p, n, s = len(xy), system.num_antennas, self.search
        starts = self.starts if n > 1 else self.starts[:1]
        w = system.warden_index
        if system.warden_radius > 0 and self.beams.rate_weight > 0:
            amp, phase, wardens = _atoms(layouts, xy, s.warden_directions)
            disc = disc_rows(layouts, xy)
        else:
            (amp, phase), wardens, disc = atoms(layouts, xy), slice(w, w + 1), np.zeros((0, 5))
        out = SlotSolution(np.empty((p, n)), np.empty((p, n), complex), np.empty((p, n), complex), np.empty(p))
        schedule = (min(s.keep, len(starts)), s.iterations, s.sweeps, s.first_sweeps, s.probes,
                    min(s.probe_keep, s.keep, len(starts)), s.probe_rounds)
        solve_positions(amp, phase, np.ascontiguousarray(starts), w, self.beams.kernel_args(layouts),
                        self._model_args(layouts, wardens.start, wardens.stop), self._search_args(layouts), schedule,
                        disc, *out)
        if len(disc) and self.beams.polish:
            out = self._polished(layouts, xy, out.antenna_x, starts[0])
        return SlotSolution(*(np.reshape(a, (*batch, *a.shape[1:])) for a in out))

    def _polished(self, system: SystemModel, xy: np.ndarray, antenna_x: np.ndarray, ula: np.ndarray) -> SlotSolution:
        """Over a Warden's disc: the beams of the search's array solved with the ascent, and the λ/2
        ULA's too where its bound exceeds that value; the better kept per position.  The search ranks
        arrays by the exchanges' values, which the ascent can raise by 10 % at one array and by less
        than 1 % at another, so the search's choice alone can end below the ULA (docs/slot.md)."""
        sol = self.beams(system, xy, antenna_x)
        ula = np.broadcast_to(ula, antenna_x.shape)
        rows = np.flatnonzero(dataclasses.replace(self.beams, polish=False)(system, xy, ula).bound > sol.value)
        out = SlotSolution(antenna_x.copy(), sol.w_c, sol.w_e, sol.value)
        if len(rows):
            alt = self.beams(system.take_rows(rows), xy[rows], ula[rows])
            won = alt.value > sol.value[rows]
            better = rows[won]
            out.antenna_x[better], out.w_c[better], out.w_e[better] = ula[better], alt.w_c[won], alt.w_e[won]
            out.value[better] = alt.value[won]
        return out

    def _model_args(self, system: SystemModel, w0: int, w1: int) -> tuple:
        """The model's constants (:func:`~uavma.solvers._slot_kernel.search_row`), the Warden's
        directions the atoms' columns ``[w0, w1)``."""
        beams = self.beams
        energy_only = beams.rate_weight == 0.0
        _, to_energy, snr = (1.0, 0.0, 1.0) if energy_only else beams._units(system)
        return (system.num_iot, system.covert_index, w0, w1, to_energy, snr * snr, beams.rho,
                beams.energy_weight * system.max_power_w, energy_only)

    def _search_args(self, system: SystemModel) -> tuple:
        s = self.search
        return system.wavelength / 2.0, system.array_length, s.grid, s.zooms, s.zoom_points


def _atoms(system: SystemModel, xy: np.ndarray, directions: int) -> tuple[np.ndarray, np.ndarray, slice]:
    """``sqrt(g_i)`` and ``k c_i`` (K, E') of every entity seen from ``xy`` (K, 2), the Warden's disc
    (``warden_radius > 0``) as ``directions`` cosines across it with the disc's largest gain, and
    the Warden's columns."""
    gain, cosine = geometry(system, xy, xp=np)  # (K, E)
    w = system.warden_index
    if system.warden_radius > 0:
        g_max, lo, hi = warden_disc(system, xy, xp=np)
        ticks = np.linspace(0.0, 1.0, directions) if directions > 1 else np.array([0.5])
        gain = np.concatenate([gain[:, :w], np.repeat(g_max[:, None], directions, 1)], axis=1)
        cosine = np.concatenate([cosine[:, :w], lo[:, None] + (hi - lo)[:, None] * ticks], axis=1)
    amp, phase = np.sqrt(gain), (2.0 * math.pi / system.wavelength) * cosine
    return np.ascontiguousarray(amp), np.ascontiguousarray(phase), slice(w, gain.shape[1])


def _flat_layouts(system: SystemModel, batch: tuple[int, ...]) -> SystemModel:
    """``system`` with its entity positions per flattened row when they carry a batch axis."""
    if system.entity_xy.ndim == 2:
        return system
    xy = np.broadcast_to(system.entity_xy, (*batch, *system.entity_xy.shape[-2:]))
    return dataclasses.replace(system, entity_xy=xy.reshape(-1, *xy.shape[-2:]))


def solve_slot(config: Config, uav_xy: Array) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The antennas ``antenna_x`` (..., N) m and precoders ``(w_c, w_e)`` (..., N) complex that
    maximize each slot's objective at the UAV positions ``uav_xy`` (..., 2) m (SPEC §12).

    The result is feasible (spacings ``>= lambda/2``, inside ``[0, L]`` with ``x_1 = 0``, power, covert
    over the Warden's disc); the beams are :func:`uavma.solve_beams`' at those antennas.
    :class:`SlotSolver` also returns each position's value."""
    system = SystemModel.from_config(config)
    uav_xy, _ = checked_slots(system, uav_xy)
    sol = SlotSolver.from_system(system, config.reward)(system, uav_xy)
    return sol.antenna_x, sol.w_c, sol.w_e
