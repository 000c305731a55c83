"""Solved beams (SPEC §11; docs/beams.md): the precoders that are best for one slot.

The precoders of slot t change nothing after it, so for a UAV at ``q`` with antennas at ``x`` the
best ``(w_c, w_e)`` solve a static problem (the slot's energy and rate terms of SPEC §6)::

    maximize   a_E (w_c^H R w_c + w_e^H R w_e) + a_R log2(1 + |h_c^H w_c|^2 / (|h_c^H w_e|^2 + sigma^2))
    subject to ||w_c||^2 + ||w_e||^2 <= p_max,   |h_w^H w_c|^2 <= rho (|h_w^H w_e|^2 + sigma^2)

with ``R = sum_m h_m h_m^H`` (linear EH model), ``a_E = w_energy eta delta / E_ref``,
``a_R = w_rate / R_ref`` and ``rho = (1 - COVERT_MARGIN) rho_max``.  :func:`solve_beams` solves it
with the energy beam in the orthogonal complement of ``h_c`` (no interference at the covert user,
as at every optimum measured on the preset; docs/beams.md says what this costs elsewhere).

The method lives in :mod:`uavma.solvers._beam_families` (the dual's families of candidate optima)
and :mod:`uavma.solvers._beam_search` (their searches); docs/beams.md derives and measures it.

With ``scenario.warden_radius > 0`` the covert constraint must hold for every Warden position in
the disc (:func:`uavma.model.physics.worst_warden`): the problem is solved for one Warden direction
at a time, moving to the worst direction of the current beams; where that leaves the bound open, a
local ascent with the constraint at many directions of the disc follows, and a final scaling of
``w_c`` covers what is left between them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from uavma.errors import ConfigError
from uavma.model.config import Config, Reward
from uavma.model.physics import (
    COVERT_MARGIN,
    SystemModel,
    channels,
    geometry,
    max_covert_ratio,
    warden_disc,
    worst_warden,
)
from uavma.model.reward import RewardModel
from uavma.solvers._beam_families import _complement, _scatter, _warden_channel, _where, power_split
from uavma.solvers._beam_search import _polish

__all__ = ["solve_beams", "BeamSolver", "BeamSolution", "power_split", "checked_slots"]

Array = Any

#: Warden directions of the disc at which the ascent starts to keep the covert constraint.
_POLISH_DIRECTIONS = 16
#: Rounds of the ascent, each with the last round's worst Warden direction added ...
_POLISH_ROUNDS = 8
#: ... until the Warden's worst ratio is at most this much above the target.
_POLISH_EXCESS = 1e-3


class BeamSolution(NamedTuple):
    """The solved beams of a batch of slots (leading shape ``...``)."""

    w_c: np.ndarray  # (..., N) complex, sqrt(W)
    w_e: np.ndarray  # (..., N) complex, sqrt(W)
    value: np.ndarray  # (...,) the slot's energy and rate terms of the objective (SPEC §6 normalization)
    bound: np.ndarray  # (...,) an upper bound on that value over all feasible beams (the dual's)
    # (...,) multiplier of the covert constraint written as rho <= target (objective per unit rho)
    warden_price: np.ndarray
    interference_price: np.ndarray  # (...,) complex multiplier of h_c^H w_e = 0 (objective per sqrt(W))


@dataclass(frozen=True)
class BeamSolver:
    """:func:`solve_beams` for one system model and reward weights (constants computed once)."""

    energy_weight: float  # a_E, per J
    rate_weight: float  # a_R, per bit/s/Hz
    rho: float  # covert target (1 - COVERT_MARGIN) rho_max
    reward: RewardModel
    #: The search zooms until its step in ``log(nu - max eig)`` is below this: 1e-2 leaves duality
    #: gaps of ~1e-8 (the environments); the Planner's envelope gradients want 1e-4 (docs/beams.md).
    step: float = 1e-2
    #: Over the Warden's disc, finish with the local ascent (:meth:`_polished`).  Its beams carry no
    #: multipliers, so the Planner's gradient steps go without it (docs/planner.md).
    polish: bool = True

    @classmethod
    def from_config(cls, config: Config) -> "BeamSolver":
        return cls.from_system(SystemModel.from_config(config), config.reward)

    @classmethod
    def from_system(cls, system: SystemModel, weights: Reward, step: float = 1e-2, polish: bool = True
                    ) -> "BeamSolver":
        for name in ("w_energy", "w_rate"):
            if getattr(weights, name) < 0:
                raise ConfigError(f"reward.{name}: must be >= 0 for solved beams (they maximize the objective), got "
                                  f"{getattr(weights, name)!r}")
        rm = RewardModel.from_system(system, weights)
        return cls(
            energy_weight=weights.w_energy * system.eh_efficiency * system.slot_duration / rm.energy_ref,
            rate_weight=weights.w_rate / rm.rate_ref,
            rho=max_covert_ratio(system.covertness) * (1.0 - COVERT_MARGIN),
            reward=rm,
            step=step,
            polish=polish,
        )

    def _units(self, system: SystemModel) -> tuple[float, float, float]:
        """Factors to the units where sigma^2 = p_max = 1 and the rate weighs 1 nat: of the objective
        (``to_nats``), of the node Gram matrix ``R`` (to ``R'``) and of the channels (SNR per unit power)."""
        to_nats, p_max = math.log(2.0) / self.rate_weight, system.max_power_w
        return to_nats, to_nats * self.energy_weight * p_max, math.sqrt(p_max / system.noise_w)

    def __call__(self, system: SystemModel, uav_xy: Array, antenna_x: Array) -> BeamSolution:
        """The solved beams at ``uav_xy`` (..., 2) with antennas ``antenna_x`` (..., N)."""
        uav_xy = np.asarray(uav_xy, dtype=np.float64)
        antenna_x = np.asarray(antenna_x, dtype=np.float64)
        n = system.num_antennas
        batch = np.broadcast_shapes(uav_xy.shape[:-1], antenna_x.shape[:-1], system.entity_xy.shape[:-2])
        flat_xy = np.broadcast_to(uav_xy, (*batch, 2)).reshape(-1, 2)
        flat_x = np.ascontiguousarray(np.broadcast_to(antenna_x, (*batch, n)).reshape(-1, n))
        if system.entity_xy.ndim > 2:
            system = dataclasses.replace(system, entity_xy=np.broadcast_to(
                system.entity_xy, (*batch, *system.entity_xy.shape[-2:])).reshape(-1, *system.entity_xy.shape[-2:]))
        amp, phase = atoms(system, flat_xy)
        if system.warden_radius > 0 and self.rate_weight > 0:  # energy only: w_c = 0 is covert anywhere
            sol = self._robust(system, flat_xy, flat_x, amp, phase)
        else:
            sol = self._rows(system, amp, phase, flat_x, check=True)
        return BeamSolution(*(np.reshape(a, (*batch, *a.shape[1:])) for a in sol))

    # -- one Warden direction -----------------------------------------------------------------
    def _rows(self, system: SystemModel, amp: np.ndarray, phase: np.ndarray, antenna_x: np.ndarray, check: bool
              ) -> BeamSolution:
        """The compiled solve (:func:`~uavma.solvers._beam_kernel.solve_rows`) of every row, the Warden
        the last column of the atoms ``amp, phase`` (K, E); with ``check``, each row made covert there."""
        from uavma.solvers._beam_kernel import solve_rows

        k, n = antenna_x.shape
        w_c, w_e = np.empty((k, n), complex), np.empty((k, n), complex)
        value, bound, price, xi = np.empty(k), np.empty(k), np.empty(k), np.empty(k, complex)
        solve_rows(amp, phase, antenna_x, amp.shape[1] - 1, self.kernel_args(system), check, w_c, w_e, value, bound,
                   price, xi)
        return BeamSolution(w_c, w_e, value, bound, price, xi)

    def kernel_args(self, system: SystemModel) -> tuple:
        """The constants of :func:`~uavma.solvers._beam_kernel.solve_one` after the channels:
        ``(nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max, noise, rho, step)``."""
        energy_only = self.rate_weight == 0.0
        to_nats, to_energy, gain = (0.0, 0.0, 0.0) if energy_only else self._units(system)
        return (system.num_iot, system.covert_index, energy_only, to_energy, gain, to_nats, self.energy_weight,
                system.max_power_w, system.noise_w, self.rho, self.step)

    # -- the Warden's disc ----------------------------------------------------------------------
    def _robust(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, amp: np.ndarray,
                phase: np.ndarray) -> BeamSolution:
        """Covert over the Warden's disc (docs/beams.md, method 6): the compiled exchanges of the
        Warden direction (:func:`~uavma.solvers._disc_kernel.solve_disc`) for every row, then, with
        :attr:`polish`, the local ascent where they leave the bound open."""
        from uavma.solvers._disc_kernel import POLISH_GAP, solve_disc_rows

        k, n = antenna_x.shape
        w = system.warden_index
        amp, phase = np.ascontiguousarray(amp[:, :w]), np.ascontiguousarray(phase[:, :w])
        disc = disc_rows(system, uav_xy)
        w_c, w_e = np.empty((k, n), complex), np.empty((k, n), complex)
        value, bound, price, xi = np.empty(k), np.empty(k), np.empty(k), np.empty(k, complex)
        args = self.kernel_args(system)
        solve_disc_rows(amp, phase, antenna_x, disc, args, w_c, w_e, value, bound, price, xi)
        best = BeamSolution(w_c, w_e, value, bound, price, xi)
        rows = np.flatnonzero(value < (1.0 - POLISH_GAP) * bound) if self.polish else np.zeros(0, int)
        if len(rows):
            best = self._polished(system, uav_xy, antenna_x, amp, phase, disc, args, best, rows)
        return best

    def _polished(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, amp: np.ndarray,
                  phase: np.ndarray, disc: np.ndarray, args: tuple, best: BeamSolution, rows: np.ndarray
                  ) -> BeamSolution:
        """A local ascent (:func:`~uavma.solvers._beam_search._polish`, SLSQP) of ``rows`` from ``best``,
        with the covert constraint at :data:`_POLISH_DIRECTIONS` directions spread over the disc and,
        where the result is not covert over the disc, its worst direction added (a cutting plane: the
        ascent likes to put a narrow null of the masking beam between two directions), up to
        :data:`_POLISH_ROUNDS` rounds; then made covert over the disc
        (:func:`~uavma.solvers._disc_kernel.finish`) and kept where it is better."""
        from uavma.solvers._disc_kernel import finish_rows

        p_max = system.max_power_w
        sub = system.take_rows(rows)
        gain, lo, hi = disc[rows, 0], disc[rows, 1], disc[rows, 2]
        h = np.asarray(channels(sub, uav_xy[rows], antenna_x[rows], xp=np))
        nodes = h[:, : system.num_iot]
        _, to_energy, snr = self._units(system)
        g_c = snr * h[:, system.covert_index]
        cosines = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, _POLISH_DIRECTIONS)
        energy = to_energy * (np.swapaxes(nodes, -1, -2) @ nodes.conj())
        complement = _complement(g_c)
        w_c, w_e = best.w_c[rows] / math.sqrt(p_max), best.w_e[rows] / math.sqrt(p_max)
        todo = np.arange(len(rows))
        for _ in range(_POLISH_ROUNDS):
            g_w = snr * _warden_channel(system, antenna_x[rows[todo], None, :], gain[todo, None], cosines)
            w_c[todo], w_e[todo] = _polish(energy[todo], g_c[todo], g_w, complement[todo], self.rho, w_c[todo],
                                           w_e[todo])
            rho, worst = worst_warden(sub.take_rows(todo), uav_xy[rows[todo]], antenna_x[rows[todo]],
                                      math.sqrt(p_max) * w_c[todo], math.sqrt(p_max) * w_e[todo], xp=np)
            short = rho > self.rho * (1.0 + _POLISH_EXCESS)
            if not short.any():
                break
            todo, cosines = todo[short], np.concatenate([cosines[short], worst[short, None]], axis=1)
        out_c, out_e, value = np.empty_like(w_c), np.empty_like(w_e), np.empty(len(rows))
        finish_rows(amp[rows], phase[rows], antenna_x[rows], disc[rows], args, math.sqrt(p_max) * w_c,
                    math.sqrt(p_max) * w_e, out_c, out_e, value)
        start = BeamSolution(*(a[rows] for a in best))
        better = value > start.value
        ascent = start._replace(w_c=out_c, w_e=out_e, value=value, bound=np.maximum(start.bound, value))
        return _scatter(best, rows, _where(better, ascent, start))


def disc_rows(system: SystemModel, uav_xy: np.ndarray) -> np.ndarray:
    """``(g_max, c_lo, c_hi, 2 pi / lambda, nominal cosine)`` (K, 5) of the Warden's disc seen from each
    ``uav_xy`` (K, 2), as the compiled disc solver takes it (:func:`uavma.model.physics.warden_disc`)."""
    gain, lo, hi = warden_disc(system, uav_xy, xp=np)
    nominal = geometry(system, uav_xy, xp=np)[1][..., system.warden_index]
    k = np.full(len(uav_xy), 2.0 * math.pi / system.wavelength)
    return np.ascontiguousarray(np.stack(np.broadcast_arrays(gain, lo, hi, k, nominal), axis=-1))


def atoms(system: SystemModel, uav_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``sqrt(g_i)`` and ``2 pi c_i / lambda`` (K, E) of every entity seen from ``uav_xy`` (K, 2): the
    channels' amplitudes and phases per metre of antenna position, as the compiled kernels take them."""
    gain, cosine = geometry(system, uav_xy, xp=np)
    gain, cosine = np.broadcast_to(gain, (len(uav_xy), gain.shape[-1])), np.broadcast_to(cosine, gain.shape)
    return np.ascontiguousarray(np.sqrt(gain)), np.ascontiguousarray((2.0 * math.pi / system.wavelength) * cosine)


def solve_beams(config: Config, uav_xy: Array, antenna_x: Array) -> tuple[np.ndarray, np.ndarray]:
    """The precoders ``(w_c, w_e)`` (..., N) complex that maximize each slot's objective (SPEC §11).

    ``uav_xy`` (..., 2) m and ``antenna_x`` (..., N) m, any leading shape.  The result is always
    feasible (power ``p_max``, covert with :data:`~uavma.model.physics.COVERT_MARGIN`, over the
    Warden's disc when ``scenario.warden_radius > 0``); docs/beams.md gives the method and its
    measured distance from the optimum.  :class:`BeamSolver` also returns each slot's value and a
    certified upper bound on it.
    """
    system = SystemModel.from_config(config)
    uav_xy, antenna_x = checked_slots(system, uav_xy, antenna_x)
    sol = BeamSolver.from_system(system, config.reward)(system, uav_xy, antenna_x)
    return sol.w_c, sol.w_e


def checked_slots(system: SystemModel, uav_xy: Array, antenna_x: Array | None = None
                  ) -> tuple[np.ndarray, np.ndarray | None]:
    """The inputs of :func:`solve_beams` (and, without ``antenna_x``, of ``solve_slot``) as float64
    arrays, else a ValueError naming the argument: a non-numeric dtype, another trailing shape,
    NaN or inf, leading shapes that do not broadcast, antennas closer than lambda/2 or outside [0, L]."""
    from uavma.model.metrics import checked_array
    from uavma.model.physics import antenna_feasible

    uav_xy = checked_array("uav_xy", uav_xy, (2,), complex_ok=False, leading=True)
    if antenna_x is None:
        return uav_xy, None
    n = system.num_antennas
    antenna_x = checked_array("antenna_x", antenna_x, (n,), complex_ok=False, leading=True)
    try:
        np.broadcast_shapes(uav_xy.shape[:-1], antenna_x.shape[:-1])
    except ValueError:
        raise ValueError(f"uav_xy, antenna_x: leading shapes {uav_xy.shape[:-1]} and {antenna_x.shape[:-1]} do not "
                         "broadcast") from None
    ok = np.asarray(antenna_feasible(antenna_x, system.array_length, system.wavelength, xp=np))
    if not ok.all():
        first = np.argwhere(~np.atleast_1d(ok))[0].tolist()
        raise ValueError(f"antenna_x: adjacent antennas must be at least lambda/2 = {system.wavelength / 2:g} m apart, "
                         f"in increasing order, within [0, {system.array_length:g}] m; violated at index {first}")
    return uav_xy, antenna_x
