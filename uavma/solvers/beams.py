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
from uavma.solvers._beam_families import _abs2, _complement, _scatter, _warden_channel, _where, power_split
from uavma.solvers._beam_search import _polish

__all__ = ["solve_beams", "BeamSolver", "BeamSolution", "power_split", "checked_slots"]

Array = Any

#: Exchanges of the Warden direction (warden_radius > 0) before the last scaling.
_EXCHANGES = 4
#: Where a disc's best beams stay this far below the bound, a local ascent from them follows.
_POLISH_GAP = 1e-6
#: Warden directions of the disc at which the ascent keeps the covert constraint.
_POLISH_GRID = 64
#: Rounds of the ascent, each with the last round's worst Warden direction added.
_POLISH_ROUNDS = 6
#: ... until the Warden's worst ratio is at most this much above the target (the last scaling of
#: ``w_c`` then costs at most about as much of its power).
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
            h = np.asarray(channels(system, flat_xy, flat_x, xp=np))
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                sol = self._robust(system, flat_xy, flat_x, h, amp, phase)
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

    # -- feasibility and the Warden's disc ----------------------------------------------------
    def _covert(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, h: np.ndarray, sol: BeamSolution,
                exact_value: bool) -> BeamSolution:
        """Scale ``w_c`` down where ``rho`` exceeds the target (rounding, or what the exchanges left;
        over the disc by the physics' own worst case) and give the freed power to ``w_e``, which
        only adds masking; with ``exact_value``, the value is re-evaluated by the physics."""
        if system.warden_radius > 0:
            rho, _ = worst_warden(system, uav_xy, antenna_x, sol.w_c, sol.w_e, xp=np)
        else:  # the target is 1e-6 below rho_max: far above the rounding of another evaluation order
            h_w = h[:, system.warden_index].conj()
            rho = _abs2((h_w * sol.w_c).sum(-1)) / (_abs2((h_w * sol.w_e).sum(-1)) + system.noise_w)
        if not bool((rho > self.rho).any()) and not exact_value:
            return sol._replace(bound=np.maximum(sol.bound, sol.value))
        scale = np.sqrt(np.minimum(self.rho / np.maximum(rho, 1e-300), 1.0))
        power_c = (np.abs(sol.w_c) ** 2).sum(-1)
        power_e = (np.abs(sol.w_e) ** 2).sum(-1)
        grow = np.sqrt(
            np.where(power_e > 0, (power_e + power_c * (1.0 - scale**2)) / np.where(power_e > 0, power_e, 1.0), 1.0)
        )
        w_c, w_e = sol.w_c * scale[:, None], sol.w_e * grow[:, None]
        value = sol.value
        if exact_value or bool((scale < 1.0).any()):
            from uavma.model.physics import slot_metrics

            slot = slot_metrics(system, uav_xy, antenna_x, w_c, w_e, np.zeros_like(uav_xy), xp=np)
            exact = self.reward.objective(slot.harvested_energy.sum(-1), slot.covert_rate, 0.0)
            # only the scaled slots' values change: a slot's value never depends on its batch
            value = exact if exact_value else np.where(scale < 1.0, exact, sol.value)
        return sol._replace(w_c=w_c, w_e=w_e, value=value, bound=np.maximum(sol.bound, value))

    def _robust(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, h: np.ndarray, amp: np.ndarray,
                phase: np.ndarray) -> BeamSolution:
        """Covert over the Warden's disc.  The problem for one Warden direction (gain ``g_max``; a
        relaxation: its bound holds, and a solution covert over the disc is optimal), moving to the
        worst direction of the current beams while they are not covert over the disc; every candidate
        is made covert over the disc (:meth:`_on_disc`) and the best is kept.  Where that leaves the
        bound open, the optimum may have several active Warden directions: a local ascent from the
        best candidate (:meth:`_polished`) goes on from there."""
        gain, lo, hi = warden_disc(system, uav_xy, xp=np)
        w = system.warden_index
        # the nominal direction first
        cosine = np.clip(geometry(system, uav_xy, xp=np)[1][:, system.warden_index], lo, hi)
        best, bound, todo = None, None, np.ones(len(h), dtype=bool)
        for _ in range(_EXCHANGES):
            warden = (np.sqrt(gain)[:, None], (2.0 * math.pi / system.wavelength) * cosine[:, None])
            raw = self._rows(system, *(np.ascontiguousarray(np.concatenate([a[:, :w], b], axis=1))
                                       for a, b in zip((amp, phase), warden, strict=True)), antenna_x, check=False)
            fixed = self._on_disc(system, uav_xy, antenna_x, h, raw, gain, lo, hi)
            best = fixed if best is None else _where(todo & (fixed.value > best.value), fixed, best)
            bound = raw.bound if bound is None else np.minimum(bound, raw.bound)  # every relaxation bounds the optimum
            rho, worst = worst_warden(system, uav_xy, antenna_x, raw.w_c, raw.w_e, xp=np)
            todo = todo & (rho > self.rho * (1.0 + 1e-9))
            if not todo.any():
                break
            cosine = np.where(todo, worst, cosine)
        if self.polish:
            best = self._polished(system, uav_xy, antenna_x, h, best, bound, (gain, lo, hi))
        return best._replace(bound=np.maximum(bound, best.value))

    def _polished(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, h: np.ndarray,
                  best: BeamSolution, bound: np.ndarray, disc: tuple[np.ndarray, ...]) -> BeamSolution:
        """Where ``best`` is not certified (its value more than :data:`_POLISH_GAP` below the bound), a
        local ascent from it (:func:`~uavma.solvers._beam_search._polish`) with the covert constraint at
        :data:`_POLISH_GRID` directions of the disc, made covert over the disc and kept where better."""
        rows = np.flatnonzero(best.value < (1.0 - _POLISH_GAP) * bound)
        if not len(rows):
            return best
        p_max = system.max_power_w
        gain, lo, hi = (a[rows] for a in disc)
        nodes = h[rows, : system.num_iot]
        _, to_energy, snr = self._units(system)
        g_c = snr * h[rows, system.covert_index]
        cosines = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, _POLISH_GRID)
        energy = to_energy * (np.swapaxes(nodes, -1, -2) @ nodes.conj())
        complement = _complement(g_c)
        w_c, w_e = best.w_c[rows] / math.sqrt(p_max), best.w_e[rows] / math.sqrt(p_max)
        todo = np.arange(len(rows))
        for _ in range(_POLISH_ROUNDS):
            g_w = snr * _warden_channel(system, antenna_x[rows[todo], None, :], gain[todo, None], cosines)
            w_c[todo], w_e[todo] = _polish(energy[todo], g_c[todo], g_w, complement[todo], self.rho, w_c[todo],
                                           w_e[todo])
            # a narrow null of the masking beam between the directions can hide a peak of the Warden's
            # ratio: there the worst direction joins the constraints (a cutting plane) and the ascent goes on
            rho, worst = worst_warden(system.take_rows(rows[todo]), uav_xy[rows[todo]], antenna_x[rows[todo]],
                                      math.sqrt(p_max) * w_c[todo], math.sqrt(p_max) * w_e[todo], xp=np)
            short = rho > self.rho * (1.0 + _POLISH_EXCESS)
            if not short.any():
                break
            todo, cosines = todo[short], np.concatenate([cosines[short], worst[short, None]], axis=1)
        start = BeamSolution(*(a[rows] for a in best))
        ascent = start._replace(w_c=math.sqrt(p_max) * w_c, w_e=math.sqrt(p_max) * w_e)
        fixed = self._on_disc(system.take_rows(rows), uav_xy[rows], antenna_x[rows], h[rows], ascent, gain, lo, hi)
        return _scatter(best, rows, _where(fixed.value > start.value, fixed, start))

    def _on_disc(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, h: np.ndarray,
                 sol: BeamSolution, gain: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> BeamSolution:
        """``sol``'s beam directions with the best covert share that is covert for every Warden
        direction of the disc: the share's cap over :data:`~uavma.model.physics.WARDEN_GRID`
        directions, then :meth:`_covert` for the exact worst case; the value by the physics."""
        from uavma.model.physics import WARDEN_GRID

        p_max, noise = system.max_power_w, system.noise_w
        power_c = _abs2(sol.w_c).sum(-1)
        u_c = sol.w_c / np.sqrt(np.maximum(power_c, 1e-300))[:, None]
        power_e = _abs2(sol.w_e).sum(-1)
        u_e = sol.w_e / np.sqrt(np.maximum(power_e, 1e-300))[:, None]
        cosines = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, WARDEN_GRID)
        wardens = _warden_channel(system, antenna_x[:, None, :], gain[:, None], cosines)  # (K, G, N)
        leak = _abs2((wardens.conj() * u_c[:, None, :]).sum(-1))
        masking = _abs2((wardens.conj() * u_e[:, None, :]).sum(-1))
        # p P leak <= rho ((1 - p) P masking + sigma^2) at every direction: p <= cap
        cap = np.minimum(
            1.0,
            (self.rho * (p_max * masking + noise) / np.maximum(p_max * (leak + self.rho * masking), 1e-300)).min(-1),
        )
        nodes = h[:, : system.num_iot]
        energy_c = _abs2((nodes.conj() * u_c[:, None, :]).sum(-1)).sum(-1)
        energy_e = _abs2((nodes.conj() * u_e[:, None, :]).sum(-1)).sum(-1)
        snr = p_max * _abs2((h[:, system.covert_index].conj() * u_c).sum(-1)) / noise
        _, to_energy, _ = self._units(system)
        e_c, e_e = to_energy * energy_c, to_energy * energy_e
        share, _ = power_split(e_c, e_e, snr, 0.0, 0.0, self.rho, p_max=cap)  # cap <= 1 already
        w = BeamSolution(
            np.sqrt(p_max * share)[:, None] * u_c,
            np.sqrt(p_max * (1.0 - share))[:, None] * u_e,
            sol.value,
            sol.bound,
            sol.warden_price,
            sol.interference_price,
        )
        return self._covert(system, uav_xy, antenna_x, h, w, exact_value=True)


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
