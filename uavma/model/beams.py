"""Solved beams (SPEC §11; docs/beams.md): the precoders that are best for one slot.

The precoders of slot t change nothing after it, so for a UAV at ``q`` with antennas at ``x`` the
best ``(w_c, w_e)`` solve a static problem (the slot's energy and rate terms of SPEC §6)::

    maximize   a_E (w_c^H R w_c + w_e^H R w_e) + a_R log2(1 + |h_c^H w_c|^2 / (|h_c^H w_e|^2 + sigma^2))
    subject to ||w_c||^2 + ||w_e||^2 <= p_max,   |h_w^H w_c|^2 <= rho (|h_w^H w_e|^2 + sigma^2)

with ``R = sum_m h_m h_m^H`` (linear EH model), ``a_E = w_energy eta delta / E_ref``,
``a_R = w_rate / R_ref`` and ``rho = (1 - COVERT_MARGIN) rho_max``.  :func:`solve_beams` solves it
with the energy beam in the orthogonal complement of ``h_c`` (no interference at the covert user,
as at every optimum measured on the preset; docs/beams.md says what this costs elsewhere).

The method (derived and measured in docs/beams.md).  The semidefinite relaxation of the problem is
convex and tight (rank one), and its Lagrange dual says that at the optimum, with multipliers
``nu`` (power) and ``lambda`` (covertness),

- the energy beam is the top eigenvector of ``B = P R P + rho lambda P h_w h_w^H P`` (``P`` the
  projector onto the complement of ``h_c``), and ``nu`` its eigenvalue;
- the covert beam is ``(nu I - R + lambda h_w h_w^H)^-1 h_c``;
- the covert share of the power is a closed-form function of the two directions.

In the eigenbasis of ``P R P`` both ``lambda`` and the energy beam are explicit functions of ``nu``
(a secular equation read backwards), so the optimum lies on a one-parameter family that costs
O(N) per member: a grid over ``log(nu - lambda_max)`` and a few zooms find it.  A second family
covers optima whose energy beam is off (the covert beam carries all the power and the Warden gets
at most ``rho sigma^2``).  The returned point is always feasible: the covert share is capped by the
covert constraint, a last scaling absorbs rounding, and the power is exactly ``p_max``.

With ``scenario.warden_radius > 0`` the covert constraint must hold for every Warden position in
the disc (:func:`uavma.model.physics.worst_warden`): the problem is solved for one Warden direction
at a time, moving to the worst direction of the current beams, and a final scaling of ``w_c``
covers what those exchanges leave.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from uavma.errors import ConfigError
from uavma.model.config import Config, Reward
from uavma.model.layer import COVERT_MARGIN
from uavma.model.physics import SystemModel, channels, max_covert_ratio, steering_vector, warden_disc, worst_warden
from uavma.model.reward import RewardModel

__all__ = ["solve_beams", "BeamSolver", "BeamSolution", "power_split"]

Array = Any

#: Grid points over a family's parameter, then zoom rounds of ``2 * _ZOOM + 1`` points, each
#: shrinking the step by ``_ZOOM``, and a last parabolic step through the best three.
_GRID = 32
_ROUNDS = 5
_ZOOM = 4
#: Points of the masking family's search grid and of each of its zooms (which shrink the step
#: by (_POINTS - 1) / 2): the same for every batch, so that a slot's beams never depend on its batch.
_POINTS = 17
_TICKS = np.linspace(0.0, 1.0, _POINTS)
#: Relative duality gap below which a slot counts as solved; above it the next method runs.
_GAP = 1e-7
#: The dual search: a grid of _DUAL_GRID^2 multiplier pairs, then zooms of 5 x 5 that halve the step.
_DUAL_GRID = 12
_DUAL_ROUNDS = 24
#: The search over J Warden directions at once: (grid ticks per multiplier, zoom points per
#: multiplier, zooms that halve the step).  J = 2: a 9 x 9 grid, then 14 zooms of 5 x 5.
_MULTI_SEARCH = {2: (9, 5, 14), 3: (5, 5, 8), 4: (5, 5, 10), 5: (3, 3, 8)}
#: Where a disc's solution stays this far below its bound, J = 3..5 directions spread evenly over
#: the disc are tried as well (the optimum then has several active Warden directions).
_DISC_GAP = 5e-3
#: Exchanges of one of the J spread directions for the worst one.
_SPREAD_EXCHANGES = 2
#: Exchanges of the Warden direction (warden_radius > 0) before the last scaling.
_EXCHANGES = 4


class BeamSolution(NamedTuple):
    """The solved beams of a batch of slots (leading shape ``...``)."""

    w_c: np.ndarray  # (..., N) complex, sqrt(W)
    w_e: np.ndarray  # (..., N) complex, sqrt(W)
    value: np.ndarray  # (...,) the slot's energy and rate terms of the objective (SPEC §6 normalization)
    bound: np.ndarray  # (...,) an upper bound on that value over all feasible beams (the dual's)
    # (...,) multiplier of the covert constraint written as rho <= target (objective per unit rho)
    warden_price: np.ndarray
    interference_price: np.ndarray  # (...,) complex multiplier of h_c^H w_e = 0 (objective per sqrt(W))


def power_split(e_c: Array, e_e: Array, snr: Array, leak: Array, masking: Array, rho: float,
                p_max: Array | None = None) -> tuple[Array, Array]:
    """The best covert share ``p`` of the power for fixed beam directions, and the value it gives.

    In units where the rate's weight is 1 (nats) and the power is 1: the covert beam's direction
    harvests ``e_c`` and gives the user the SNR ``snr`` per unit power and the Warden ``leak``; the
    energy beam's harvests ``e_e`` and gives the Warden ``masking``.  With the whole power used
    (more of the energy beam only adds energy and masking), the value
    ``p e_c + (1 - p) e_e + ln(1 + p snr)`` is concave in ``p``, and the covert constraint
    ``p leak <= rho ((1 - p) masking + 1)`` is ``p <= p_max``: the maximizer is the stationary point
    ``1 / (e_e - e_c) - 1 / snr`` clipped to ``[0, p_max]``.  A given ``p_max`` replaces the cap
    of the one constraint (the Warden's disc has many).
    """
    if p_max is None:
        p_max = np.minimum(1.0, rho * (masking + 1.0) / np.maximum(leak + rho * masking, 1e-300))
    gap = e_e - e_c
    with np.errstate(divide="ignore", invalid="ignore"):
        stationary = np.where(gap > 0, 1.0 / np.where(gap > 0, gap, 1.0) - 1.0 / snr, np.inf)
    p = np.clip(stationary, 0.0, p_max)
    return p, p * e_c + (1.0 - p) * e_e + np.log1p(p * snr)


class _Slots(NamedTuple):
    """One slot per row, in units where sigma^2 = p_max = 1 and the rate's weight is 1 (nats)."""

    lam: np.ndarray  # (K, N) eigenvalues of R (ascending)
    basis: np.ndarray  # (K, N, N) their eigenvectors
    c: np.ndarray  # (K, N) the covert user's channel in that basis
    w: np.ndarray  # (K, N) the Warden's
    w2: np.ndarray  # (K, N) |w_k|^2
    products: np.ndarray  # (K, N, 4) |c_k|^2, |w_k|^2, Re and Im of conj(w_k) c_k
    lam_e: np.ndarray  # (K, N-1) eigenvalues of R restricted to the complement of h_c
    basis_e: np.ndarray  # (K, N, N-1) their eigenvectors, in antenna coordinates
    z: np.ndarray  # (K, N-1) the Warden's channel in that basis
    z2: np.ndarray  # (K, N-1) |z|^2
    scale: np.ndarray  # (K,) the eigenvalue scale of R (>= 1e-9)


class _Member(NamedTuple):
    """Candidate optima per slot (K, G).  The covert direction is ``x = (c - beta w) / (mu - Lambda)``
    in R's eigenbasis (``M^-1 c`` with ``M = mu - Lambda + price w w^H``), the energy direction
    ``y = z / (nu_e - Lambda_e)`` in the complement's (its top eigenvector when ``nu_e`` is its top
    eigenvalue)."""

    value: np.ndarray
    share: np.ndarray  # covert share p of the power
    mu: np.ndarray  # the power multiplier, the covert direction's eigenvalue
    beta: np.ndarray  # complex
    nu_e: np.ndarray
    price: np.ndarray  # multiplier of the covert constraint (normalized units)
    lam1: np.ndarray  # multiplier of the SNR, 1 / c^H M^-1 c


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

    @classmethod
    def from_config(cls, config: Config) -> "BeamSolver":
        return cls.from_system(SystemModel.from_config(config), config.reward)

    @classmethod
    def from_system(cls, system: SystemModel, weights: Reward, step: float = 1e-2) -> "BeamSolver":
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
        )

    def __call__(self, system: SystemModel, uav_xy: Array, antenna_x: Array) -> BeamSolution:
        """The solved beams at ``uav_xy`` (..., 2) with antennas ``antenna_x`` (..., N)."""
        uav_xy = np.asarray(uav_xy, dtype=np.float64)
        antenna_x = np.asarray(antenna_x, dtype=np.float64)
        h = np.asarray(channels(system, uav_xy, antenna_x, xp=np))  # (..., E, N)
        batch, n = h.shape[:-2], h.shape[-1]
        flat_xy, flat_x, h = (
            np.broadcast_to(uav_xy, (*batch, 2)).reshape(-1, 2),
            np.broadcast_to(antenna_x, (*batch, n)).reshape(-1, n),
            h.reshape(-1, *h.shape[-2:]),
        )
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # poles and empty families: masked below
            if system.warden_radius > 0:
                sol = self._robust(system, flat_xy, flat_x, h)
            else:
                sol = self._covert(
                    system, flat_xy, flat_x, h, self._solve(system, h, h[:, system.warden_index]), exact_value=False
                )
        return BeamSolution(*(np.reshape(a, (*batch, *a.shape[1:])) for a in sol))

    # -- one Warden direction -----------------------------------------------------------------
    def _solve(self, system: SystemModel, h: np.ndarray, h_w: np.ndarray) -> BeamSolution:
        """Beams for the channels ``h`` (K, E, N) with the Warden's channel ``h_w`` (K, N)."""
        p_max, noise = system.max_power_w, system.noise_w
        k, n = h.shape[0], h.shape[-1]
        nodes = h[:, : system.num_iot]
        gram = np.swapaxes(nodes, -1, -2) @ nodes.conj()  # R = sum_m h_m h_m^H
        if self.rate_weight == 0.0:  # energy only: one beam, unrestricted, on R's top eigenvector
            lam, vec = np.linalg.eigh(gram)
            w_e = math.sqrt(p_max) * vec[..., -1]
            value = self.energy_weight * p_max * lam[:, -1]
            return BeamSolution(np.zeros_like(w_e), w_e, value, value, np.zeros(k), np.zeros(k, complex))
        to_nats = math.log(2.0) / self.rate_weight  # objective -> units where the rate weighs 1 nat
        gain = math.sqrt(p_max / noise)  # channels -> SNR per unit power
        slots = _prepare(to_nats * self.energy_weight * p_max * gram, gain * h[:, system.covert_index], gain * h_w)
        best, bound = _best(slots, self.rho, n, self.step)
        d = best.mu[:, :1] - slots.lam
        u_c = (slots.basis @ ((slots.c - best.beta[:, :1] * slots.w) / _safe(d, slots.scale[:, None]))[..., None])[
            ..., 0
        ]
        u_c /= np.sqrt(_abs2(u_c).sum(-1))[:, None]
        if n > 1:
            gap = best.nu_e[:, :1] - slots.lam_e
            top = gap[:, -1] <= 1e-12 * slots.scale  # the energy beam on the top eigenvector itself
            y = np.where(top[:, None], np.eye(n - 1)[-1], slots.z / np.where(top[:, None], 1.0, gap))
            u_e = (slots.basis_e @ y[..., None])[..., 0]
            u_e /= np.sqrt(_abs2(u_e).sum(-1))[:, None]
        else:
            u_e = np.zeros_like(u_c)
        share = best.share[:, 0]
        w_c = np.sqrt(p_max * share)[:, None] * u_c
        w_e = np.sqrt(p_max * (1.0 - share))[:, None] * u_e
        back = 1.0 / to_nats
        # the multipliers, for the envelope theorem (the Planner): the covert constraint is
        # |h_w^H w_c|^2 <= rho (|h_w^H w_e|^2 + sigma^2), i.e. rho_w <= rho with rho_w's denominator zeta0
        masking_w = _abs2((h_w.conj() * w_e).sum(-1))
        price = best.price[:, 0] * back / noise  # per W of Warden power
        h_c = h[:, system.covert_index]
        # stationarity in w_e: a_E R w_e + price rho H_w w_e - nu w_e - xi h_c = 0, projected on h_c
        pushed = self.energy_weight * np.einsum("kmi,km->ki", nodes, (nodes.conj() * w_e[:, None, :]).sum(-1))
        pushed += (price * self.rho * (h_w.conj() * w_e).sum(-1))[:, None] * h_w
        xi = (h_c.conj() * pushed).sum(-1) / _abs2(h_c).sum(-1)
        return BeamSolution(w_c, w_e, best.value[:, 0] * back, bound * back, price * (masking_w + noise), xi)

    # -- feasibility and the Warden's disc ----------------------------------------------------
    def _covert(
        self,
        system: SystemModel,
        uav_xy: np.ndarray,
        antenna_x: np.ndarray,
        h: np.ndarray,
        sol: BeamSolution,
        exact_value: bool,
    ) -> BeamSolution:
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
            value = self.reward.objective(slot.harvested_energy.sum(-1), slot.covert_rate, 0.0)
        return sol._replace(w_c=w_c, w_e=w_e, value=value, bound=np.maximum(sol.bound, value))

    def _robust(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, h: np.ndarray) -> BeamSolution:
        """Covert over the Warden's disc.  The problem for one Warden direction (gain ``g_max``; a
        relaxation: its bound holds, and a solution covert over the disc is optimal), moving to the
        worst direction of the current beams while they are not covert over the disc; where that
        does not settle, two directions at once (:meth:`_multi_solve`), replacing the one with more
        room by the new worst.  Every candidate is made covert over the disc (:meth:`_on_disc`) and
        the best is kept."""
        from uavma.model.physics import geometry

        gain, lo, hi = warden_disc(system, uav_xy, xp=np)
        # the nominal direction first
        cosine = np.clip(geometry(system, uav_xy, xp=np)[1][:, system.warden_index], lo, hi)
        previous = cosine
        best, bound, todo = None, None, np.ones(len(h), dtype=bool)
        for _ in range(_EXCHANGES):
            raw = self._solve(system, h, _warden_channel(system, antenna_x, gain, cosine))
            fixed = self._on_disc(system, uav_xy, antenna_x, h, raw, gain, lo, hi)
            best = fixed if best is None else _where(todo & (fixed.value > best.value), fixed, best)
            bound = raw.bound if bound is None else np.minimum(bound, raw.bound)  # every relaxation bounds the optimum
            rho, worst = worst_warden(system, uav_xy, antenna_x, raw.w_c, raw.w_e, xp=np)
            todo = todo & (rho > self.rho * (1.0 + 1e-9))
            if not todo.any():
                break
            previous, cosine = np.where(todo, cosine, previous), np.where(todo, worst, cosine)
        if todo.any() and system.num_antennas > 2:
            rows = np.flatnonzero(todo)
            sub = uav_xy[rows], antenna_x[rows]
            pair = np.stack([previous[rows], cosine[rows]], -1)  # (K', 2)
            for _ in range(_EXCHANGES):
                raw = self._multi_solve(
                    system, h[rows], _warden_channel(system, sub[1][:, None, :], gain[rows, None], pair)
                )
                fixed = self._on_disc(system, *sub, h[rows], raw, gain[rows], lo[rows], hi[rows])
                better = _put(np.zeros(len(h), dtype=bool), rows, fixed.value > best.value[rows])
                best = _where(better, _scatter(best, rows, fixed), best)
                bound = _put(bound, rows, np.minimum(bound[rows], raw.bound))
                rho, worst = worst_warden(system, *sub, raw.w_c, raw.w_e, xp=np)
                still = rho > self.rho * (1.0 + 1e-9)
                if not still.any():
                    break
                # the new worst direction replaces the one whose constraint holds with more room
                rho_pair, _ = _ratios(system, sub[1], gain[rows], pair, raw.w_c, raw.w_e)
                slack = np.argmin(rho_pair, axis=-1)
                pair = np.where(still[:, None] & (np.arange(2) == slack[:, None]), worst[:, None], pair)
        best, bound = self._spread(system, uav_xy, antenna_x, h, best, bound, gain, lo, hi)
        return best._replace(bound=np.maximum(bound, best.value))

    def _spread(self, system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, h: np.ndarray, best: BeamSolution,
                bound: np.ndarray, gain: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[BeamSolution, np.ndarray]:
        """Where ``best`` stays more than :data:`_DISC_GAP` below ``bound``, the optimum has several
        active Warden directions: try J = 3..5 (at most N - 1) directions spread evenly over the disc
        at once, keeping the better beams and the lower bound."""
        for j in range(3, min(5, system.num_antennas - 1) + 1):
            rows = np.flatnonzero(best.value < (1.0 - _DISC_GAP) * bound)
            if not len(rows):
                break
            spread = lo[rows, None] + (hi - lo)[rows, None] * np.linspace(0.0, 1.0, j)  # (K', J)
            sub = uav_xy[rows], antenna_x[rows]
            for _ in range(_SPREAD_EXCHANGES + 1):
                wardens = _warden_channel(system, sub[1][:, None, :], gain[rows, None], spread)
                raw = self._multi_solve(system, h[rows], wardens)
                fixed = self._on_disc(system, *sub, h[rows], raw, gain[rows], lo[rows], hi[rows])
                better = _put(np.zeros(len(h), dtype=bool), rows, fixed.value > best.value[rows])
                best = _where(better, _scatter(best, rows, fixed), best)
                bound = _put(bound, rows, np.minimum(bound[rows], raw.bound))
                # as with two directions: the worst direction replaces the one with the most room
                _, worst = worst_warden(system, *sub, raw.w_c, raw.w_e, xp=np)
                ratios, _ = _ratios(system, sub[1], gain[rows], spread, raw.w_c, raw.w_e)
                spread = np.where(np.arange(j) == np.argmin(ratios, axis=-1)[:, None], worst[:, None], spread)
        return best, bound

    def _on_disc(
        self,
        system: SystemModel,
        uav_xy: np.ndarray,
        antenna_x: np.ndarray,
        h: np.ndarray,
        sol: BeamSolution,
        gain: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
    ) -> BeamSolution:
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
        to_nats = math.log(2.0) / self.rate_weight
        snr = p_max * _abs2((h[:, system.covert_index].conj() * u_c).sum(-1)) / noise
        e_c, e_e = to_nats * self.energy_weight * p_max * energy_c, to_nats * self.energy_weight * p_max * energy_e
        share, _ = power_split(
            e_c, e_e, snr, 0.0, 0.0, self.rho, p_max=np.where(power_e > 0, cap, np.minimum(cap, 1.0))
        )
        w = BeamSolution(
            np.sqrt(p_max * share)[:, None] * u_c,
            np.sqrt(p_max * (1.0 - share))[:, None] * u_e,
            sol.value,
            sol.bound,
            sol.warden_price,
            sol.interference_price,
        )
        return self._covert(system, uav_xy, antenna_x, h, w, exact_value=True)

    def _multi_solve(self, system: SystemModel, h: np.ndarray, h_w: np.ndarray) -> BeamSolution:
        """Beams covert for J Warden channels ``h_w`` (K, J, N) at once: the masking family of J
        multipliers, whose dual bound (minimized over the SNR multiplier) is convex in them, searched
        on a grid in their logarithms with zooms (:data:`_MULTI_SEARCH`); then its member.  The covert
        share is capped by all J constraints; the caller's last scaling covers the rest of the disc."""
        p_max, noise = system.max_power_w, system.noise_w
        nodes = h[:, : system.num_iot]
        gram = np.swapaxes(nodes, -1, -2) @ nodes.conj()
        to_nats = math.log(2.0) / self.rate_weight
        gain = math.sqrt(p_max / noise)
        rn, g_c, g_w = to_nats * self.energy_weight * p_max * gram, gain * h[:, system.covert_index], gain * h_w
        lam, basis = np.linalg.eigh(rn)
        adjoint = np.swapaxes(basis.conj(), -1, -2)
        # (K, N), (K, 2, N)
        c, w = (adjoint @ g_c[..., None])[..., 0], (adjoint @ np.swapaxes(g_w, -1, -2)).swapaxes(-1, -2)
        complement = _complement(g_c)
        lam_e, vec_e = np.linalg.eigh(np.swapaxes(complement.conj(), -1, -2) @ gram @ complement)
        lam_e = to_nats * self.energy_weight * p_max * lam_e
        basis_e = complement @ vec_e
        z = (np.swapaxes(basis_e.conj(), -1, -2) @ np.swapaxes(g_w, -1, -2)).swapaxes(-1, -2)  # (K, 2, N-1)
        scale = np.maximum(lam[:, -1], 1e-9)
        ww = _abs2(w).sum(-1)  # (K, 2)
        lo, hi = np.log(1e-8 * scale[:, None] / ww), np.log(1e6 * scale[:, None] / ww)
        j = h_w.shape[1]
        n_ticks, n_zoom, rounds = _MULTI_SEARCH[j]
        ticks = np.linspace(0.0, 1.0, n_ticks)
        u = lo[:, None] + (hi - lo)[:, None] * np.stack(np.meshgrid(*[ticks] * j, indexing="ij"), -1).reshape(-1, j)
        step = (hi - lo) / (n_ticks - 1.0)
        offsets = np.stack(np.meshgrid(*[np.linspace(-1.0, 1.0, n_zoom)] * j, indexing="ij"), -1).reshape(-1, j)
        # the primal value of the family's member is what is searched: with two covert constraints and
        # one share to set, the member is only as good as its multipliers are exact
        member = lambda v: _pair_member(lam, c, w, lam_e, z, np.exp(v), self.rho)  # noqa: E731
        rows = np.arange(len(h))
        best = u[rows, np.argmax(member(u)[0], axis=-1)]
        for _ in range(rounds):
            u = np.clip(best[:, None] + step[:, None] * offsets, lo[:, None], hi[:, None])
            best = u[rows, np.argmax(member(u)[0], axis=-1)]
            step = step / 2.0
        value, share, x, y, bound = (a[:, 0] for a in member(best[:, None]))
        u_c = (basis @ x[..., None])[..., 0]
        u_c /= np.sqrt(_abs2(u_c).sum(-1))[:, None]
        u_e = (basis_e @ y[..., None])[..., 0]
        u_e /= np.sqrt(_abs2(u_e).sum(-1))[:, None]
        back = 1.0 / to_nats
        w_c, w_e = np.sqrt(p_max * share)[:, None] * u_c, np.sqrt(p_max * (1.0 - share))[:, None] * u_e
        value = np.nan_to_num(value, nan=-np.inf)
        return BeamSolution(
            w_c, w_e, value * back, np.maximum(bound, value) * back, np.zeros(len(h)), np.zeros(len(h), complex)
        )


def _warden_channel(system: SystemModel, antenna_x: np.ndarray, gain: np.ndarray, cosine: np.ndarray) -> np.ndarray:
    """The Warden's channel (..., N) at direction cosines ``cosine`` (...) with path gain ``gain``."""
    return (
        np.sqrt(gain)[..., None]
        * np.asarray(steering_vector(antenna_x, cosine[..., None], system.wavelength, xp=np))[..., 0, :]
    )


def _ratios(
    system: SystemModel, antenna_x: np.ndarray, gain: np.ndarray, cosine: np.ndarray, w_c: np.ndarray, w_e: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The Warden's ``rho`` at each of the directions ``cosine`` (K, J), and its masking power."""
    h_w = _warden_channel(system, antenna_x[:, None, :], gain[:, None], cosine)  # (K, J, N)
    leak = _abs2((h_w.conj() * w_c[:, None, :]).sum(-1))
    masking = _abs2((h_w.conj() * w_e[:, None, :]).sum(-1)) + system.noise_w
    return leak / masking, masking


def _pair_member(
    lam: np.ndarray, c: np.ndarray, w: np.ndarray, lam_e: np.ndarray, z: np.ndarray, price: np.ndarray, rho: float
) -> tuple[np.ndarray, ...]:
    """The two-direction masking family's member at multipliers ``price`` (K, G, 2): its value
    (covert share capped by both constraints), the share, the covert direction ``M^-1 c`` (K, G, N)
    and energy direction (K, G, N-1), and its dual bound (+inf where it is not a dual point)."""
    zz = np.einsum("kja,kjb->kjab", z, z.conj())  # (K, 2, N-1, N-1)
    eig_b, vec_b = np.linalg.eigh(_diag(lam_e)[:, None] + rho * np.einsum("kgj,kjab->kgab", price, zz))
    nu, y = eig_b[..., -1], vec_b[..., -1]
    m = _diag(nu[..., None] - lam[:, None, :]) + np.einsum(
        "kgj,kjab->kgab", price, np.einsum("kja,kjb->kjab", w, w.conj())
    )
    definite = np.linalg.eigvalsh(m)[..., 0] > 0
    x = np.linalg.solve(m, np.broadcast_to(c[:, None, :, None], (*m.shape[:-1], 1)))[..., 0]
    quad = (c.conj()[:, None, :] * x).sum(-1).real
    bound = nu + rho * price.sum(-1) + _rate_dual(1.0 / quad)
    xx = _abs2(x).sum(-1)
    e_c, snr = (lam[:, None, :] * _abs2(x)).sum(-1) / xx, _abs2((c.conj()[:, None, :] * x).sum(-1)) / xx
    leak = _abs2(np.einsum("kja,kga->kgj", w.conj(), x)) / xx[..., None]  # (K, G, 2)
    e_e, masking = (lam_e[:, None, :] * _abs2(y)).sum(-1), _abs2(np.einsum("kja,kga->kgj", z.conj(), y))
    cap = rho * (masking + 1.0) / np.maximum(leak + rho * masking, 1e-300)
    j = np.argmin(cap, axis=-1)[..., None]  # the binding one of the two covert constraints caps the share
    share, value = power_split(
        e_c, e_e, snr, np.take_along_axis(leak, j, -1)[..., 0], np.take_along_axis(masking, j, -1)[..., 0], rho
    )
    return (
        np.nan_to_num(value, nan=-np.inf),
        share,
        x,
        y,
        np.where(definite & (quad > 0) & (bound == bound), bound, np.inf),
    )


def _where(mask: np.ndarray, a: BeamSolution, b: BeamSolution) -> BeamSolution:
    """Per slot, ``a`` where ``mask`` else ``b``."""
    return BeamSolution(*(np.where(mask.reshape(-1, *[1] * (u.ndim - 1)), u, v) for u, v in zip(a, b, strict=True)))


def _scatter(full: BeamSolution, rows: np.ndarray, part: BeamSolution) -> BeamSolution:
    """``full`` with its ``rows`` replaced by ``part``."""
    return BeamSolution(*(_put(u, rows, v) for u, v in zip(full, part, strict=True)))


def _best(slots: _Slots, rho: float, n: int, step: float) -> tuple[_Member, np.ndarray]:
    """The best member per slot (shapes (K, 1)) and an upper bound on the optimum (K,): the masking
    family, then, where its own multipliers leave a duality gap, the null family, then the dual search."""
    s = slots.scale
    zz, ww = slots.z2.sum(-1), slots.w2.sum(-1)
    best, bound = None, np.full(len(s), np.inf)
    if n > 1:
        # lambda ~ delta / (rho |z_top|^2) for small delta = nu - max eig: the range starts where
        # lambda |h_w|^2 is 1e-6 of R's scale, however weak the masking direction is
        lo = np.log(s * np.minimum(1e-10, 1e-6 * rho * zz / np.maximum(ww, 1e-300)) + 1e-300)
        hi = np.log(1e6 * s)
        # the family's own dual bound is the dual minimized over the SNR multiplier, a convex
        # function of the masking multiplier, which grows with u: unimodal in u
        u = _search(lambda v: -_masking_bound(slots, v, rho), lo, hi, step)
        best = _masking_member(slots, u[:, None], rho)
        bound = _masking_bound(slots, u[:, None], rho)[:, 0]

        def fallback(sub: _Slots) -> _Member:
            return _maximize(lambda v: _masking_member(sub, v, rho), lo_of(sub), np.log(1e6 * sub.scale))

    def lo_of(sub: _Slots) -> np.ndarray:
        return np.log(sub.scale * np.minimum(1e-10, 1e-6 * rho * sub.z2.sum(-1) / np.maximum(sub.w2.sum(-1), 1e-300))
                      + 1e-300)

    searches = [
        lambda sub: _maximize(
            lambda v: _null_member(sub, v, rho, n), np.log(1e-10 * sub.scale), np.log(1e6 * sub.scale)
        ),
        lambda sub: _dual_search(sub, rho),
    ]
    if n > 1:
        searches.insert(0, fallback)
    for search in searches:
        value = best.value[:, 0] if best is not None else np.full(len(s), -np.inf)
        rows = np.flatnonzero(~(np.isfinite(value) & (bound - value <= _GAP * np.maximum(np.abs(value), 1e-300))))
        if not len(rows):
            break
        sub = _Slots(*(a[rows] for a in slots))
        found = search(sub)
        found_bound = _dual_bound(sub, found, rho)
        if best is not None:
            found = _better(found, _Member(*(a[rows] for a in best)))
            best = _Member(*(_put(a, rows, b) for a, b in zip(best, found, strict=True)))
        else:
            best = found
        bound = _put(bound, rows, np.minimum(bound[rows], found_bound))
    return best, np.maximum(bound, best.value[:, 0])


def _prepare(gram: np.ndarray, g_c: np.ndarray, g_w: np.ndarray) -> _Slots:
    """Eigenbases of ``R`` and of ``R`` on the complement of ``g_c`` (a Householder basis)."""
    n = g_c.shape[-1]
    lam, basis = np.linalg.eigh(gram)
    adjoint = np.swapaxes(basis.conj(), -1, -2)
    c, w = (adjoint @ g_c[..., None])[..., 0], (adjoint @ g_w[..., None])[..., 0]
    if n > 1:
        complement = _complement(g_c)  # (K, N, N-1)
        lam_e, vec_e = np.linalg.eigh(np.swapaxes(complement.conj(), -1, -2) @ gram @ complement)
        basis_e = complement @ vec_e
        z = (np.swapaxes(basis_e.conj(), -1, -2) @ g_w[..., None])[..., 0]
        # a Warden channel along the covert user's leaves nothing to mask with: a tiny component on the
        # top direction keeps the family's formulas finite (it changes the problem by ~1e-24)
        tiny = 1e-12 * np.sqrt(_abs2(g_w).sum(-1))
        z[:, -1] = np.where(np.abs(z[:, -1]) < tiny, tiny, z[:, -1])
    else:
        lam_e, basis_e, z = np.zeros((len(c), 0)), np.zeros((len(c), 1, 0), complex), np.zeros((len(c), 0), complex)
    wc = w.conj() * c
    products = np.stack([_abs2(c), _abs2(w), wc.real, wc.imag], axis=-1)
    return _Slots(lam, basis, c, w, _abs2(w), products, lam_e, basis_e, z, _abs2(z), np.maximum(lam[:, -1], 1e-9))


def _complement(v: np.ndarray) -> np.ndarray:
    """An orthonormal basis (K, N, N-1) of the orthogonal complement of each ``v`` (K, N): the last
    N-1 columns of the Householder reflection that maps ``v`` onto the first axis."""
    n = v.shape[-1]
    u = v / np.sqrt(_abs2(v).sum(-1))[:, None]
    first = u[:, 0].copy()
    u[:, 0] += first / np.maximum(np.abs(first), 1e-300) + (first == 0)  # adding the phase of v_0: no cancellation
    u /= np.sqrt(_abs2(u).sum(-1))[:, None]
    reflection = np.eye(n) - 2.0 * u[:, :, None] * u.conj()[:, None, :]
    return reflection[:, :, 1:]


def _abs2(v: np.ndarray) -> np.ndarray:
    return v.real * v.real + v.imag * v.imag


def _safe(d: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``d`` away from 0 by at least 1e-14 of the scale (a pole of the covert direction)."""
    tiny = 1e-14 * scale
    return np.where(np.abs(d) < tiny, tiny, d)


def _poles(slots: _Slots, mu: np.ndarray) -> np.ndarray:
    """``1 / (mu - Lambda)`` (K, G, N), kept finite at the poles."""
    return 1.0 / _safe(mu[..., None] - slots.lam[:, None, :], slots.scale[:, None, None])


def _covert_terms(slots: _Slots, inv: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, ...]:
    """Energy, SNR and Warden leak per unit power of ``x = (c - beta w) / D`` (``inv = 1/D``), and
    ``lam1 = 1 / Re c^H x``.  Component by component: expanded into sums over ``1/D^2`` the terms
    cancel near a pole, where the optimum often is."""
    x = (slots.c[:, None, :] - beta[..., None] * slots.w[:, None, :]) * inv
    x2 = _abs2(x)
    norm2 = x2.sum(-1)
    along_c = (slots.c.conj()[:, None, :] * x).sum(-1)  # c^H x
    along_w = (slots.w.conj()[:, None, :] * x).sum(-1)  # w^H x
    energy = (x2 @ slots.lam[:, :, None])[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return energy / norm2, _abs2(along_c) / norm2, _abs2(along_w) / norm2, 1.0 / along_c.real


def _masking_bound(slots: _Slots, log_delta: np.ndarray, rho: float) -> np.ndarray:
    """The dual bound of the masking family's member at ``nu = max eig + e^log_delta`` (K, G), +inf
    where its multipliers are not a dual point: ``nu + rho price + rate part(1 / c^H M^-1 c)``, with
    ``c^H M^-1 c`` by Sherman-Morrison from real sums (no beam is formed)."""
    nu = slots.lam_e[:, -1:] + np.exp(log_delta)
    price = 1.0 / (rho * (slots.z2[:, None, :] / (nu[..., None] - slots.lam_e[:, None, :])).sum(-1))
    d = nu[..., None] - slots.lam[:, None, :]
    sums = (1.0 / d) @ slots.products  # (K, G, 4)
    secular = 1.0 + price * sums[..., 1]
    quad = sums[..., 0] - price * (sums[..., 2] * sums[..., 2] + sums[..., 3] * sums[..., 3]) / secular  # c^H M^-1 c
    # M = D + price w w^H is positive definite iff D is, or D has one negative entry and secular < 0
    negative = (d <= 0).sum(-1)
    bound = nu + rho * price + _rate_dual(1.0 / quad)
    ok = (quad > 0) & ((negative == 0) | ((negative == 1) & (secular < 0)))
    return np.where(ok & (bound == bound), bound, np.inf)


def _masking_member(slots: _Slots, log_delta: np.ndarray, rho: float) -> _Member:
    """Both beams on: ``nu = max eig + e^log_delta`` gives the energy direction ``(nu - Lambda_e)^-1 z``,
    the masking multiplier ``1 / (rho z^H (nu - Lambda_e)^-1 z)`` and the covert direction ``M^-1 c``."""
    nu = slots.lam_e[:, -1:] + np.exp(log_delta)
    inv = 1.0 / (nu[..., None] - slots.lam_e[:, None, :])  # (K, G, N-1)
    t1 = (inv * slots.z2[:, None, :]).sum(-1)  # z^H y, y = inv z
    t2 = (inv * inv * slots.z2[:, None, :]).sum(-1)  # ||y||^2
    tl = (inv * inv * (slots.lam_e * slots.z2)[:, None, :]).sum(-1)
    price = 1.0 / (rho * t1)
    inv_d = _poles(slots, nu)
    s = (slots.w.conj()[:, None, :] * slots.c[:, None, :] * inv_d).sum(-1)  # w^H D^-1 c
    k = (inv_d @ slots.w2[:, :, None])[..., 0]  # w^H D^-1 w
    beta = price * s / (1.0 + price * k)  # Sherman-Morrison
    e_c, snr, leak, lam1 = _covert_terms(slots, inv_d, beta)
    share, value = power_split(e_c, tl / t2, snr, leak, t1 * t1 / t2, rho)
    return _Member(np.nan_to_num(value, nan=-np.inf), share, nu, beta, nu, price, lam1)


def _null_member(slots: _Slots, log_delta: np.ndarray, rho: float, n: int) -> _Member:
    """No masking: the covert beam ``x = (c - tau s w) / D`` with ``D = mu - Lambda``, ``s = w^H D^-1 c``
    and ``tau`` where the Warden gets exactly ``rho`` of the noise at full power (a root of a
    quadratic; or 0 if it already gets less; or the exact null ``1/k``); the energy beam, if any, on
    the complement's top eigenvector."""
    mu = (slots.lam[:, -2:-1] if n > 1 else slots.lam[:, -1:]) + np.exp(log_delta)
    inv_d = _poles(slots, mu)
    p, q = slots.c[:, None, :] * inv_d, slots.w[:, None, :] * inv_d
    s = (slots.w.conj()[:, None, :] * p).sum(-1)  # w^H D^-1 c
    k = (inv_d @ slots.w2[:, :, None])[..., 0]  # w^H D^-1 w
    ss = _abs2(s)
    # |s|^2 (1 - tau k)^2 = rho ||p - tau s q||^2, a quadratic in tau
    a2 = ss * (k * k - rho * _abs2(q).sum(-1))
    a1 = 2.0 * (rho * (s * (p.conj() * q).sum(-1)).real - ss * k)
    a0 = ss - rho * _abs2(p).sum(-1)
    disc = np.sqrt(np.maximum(a1 * a1 - 4.0 * a2 * a0, 0.0))
    if n > 1:
        nu_e, e_e, masking = slots.lam_e[:, -1:] + 0.0 * mu, slots.lam_e[:, -1:], slots.z2[:, -1:]
    else:
        nu_e, e_e, masking = 0.0 * mu, 0.0 * mu, 0.0 * mu
    with np.errstate(divide="ignore", invalid="ignore"):
        root = -0.5 * (a1 + np.copysign(disc, a1))  # the stable pair: root / a2 and a0 / root
        taus = (np.zeros_like(k), root / a2, a0 / root, 1.0 / k)
    best = None
    for tau in taus:
        tau = np.nan_to_num(tau, nan=0.0, posinf=0.0, neginf=0.0)
        e_c, snr, leak, lam1 = _covert_terms(slots, inv_d, tau * s)
        share, value = power_split(e_c, e_e, snr, leak, masking, rho)
        with np.errstate(divide="ignore", invalid="ignore"):
            price = tau / (1.0 - tau * k)
        member = _Member(np.nan_to_num(value, nan=-np.inf), share, mu, tau * s, nu_e, price, lam1)
        best = member if best is None else _better(member, best)
    return best


def _better(a: _Member, b: _Member) -> _Member:
    """Per slot and candidate, the member of larger value."""
    pick = a.value >= b.value
    return _Member(*(np.where(pick, u, v) for u, v in zip(a, b, strict=True)))


def _put(a: np.ndarray, rows: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = a.copy()
    out[rows] = b
    return out


def _rate_dual(lam1: np.ndarray) -> np.ndarray:
    """``max_g ln(1 + g) - lam1 g`` over g >= 0: the rate's part of the dual function."""
    g = np.maximum(1.0 / lam1 - 1.0, 0.0)
    return np.log1p(g) - lam1 * g


def _dual_bound(slots: _Slots, m: _Member, rho: float) -> np.ndarray:
    """An upper bound (K,) on each slot's optimum from the member's own multipliers (+inf where they
    do not form a dual point): the dual function ``max(lmax(A), lmax(B)) + rho price + rate part``,
    ``A = Lambda + lam1 c c^H - price w w^H``, ``B = Lambda_e + rho price z z^H`` (docs/beams.md).
    ``lam1 = 1 / c^H M^-1 c`` makes ``mu`` an eigenvalue of ``A``; it is the top one when ``M`` is
    positive definite (the signs of ``D = mu - Lambda`` and the secular term tell), and
    ``lmax(B) <= mu`` when the secular function of ``B`` at ``mu`` is >= 0."""
    mu, price, lam1 = m.mu[:, 0], m.price[:, 0], m.lam1[:, 0]
    d = mu[:, None] - slots.lam
    negative = (d <= 0).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        secular = 1.0 + price * (slots.w2 / d).sum(-1)
        definite = (negative == 0) | ((negative == 1) & (secular < 0))
        if slots.lam_e.shape[-1]:
            gap = mu[:, None] - slots.lam_e
            below = (gap > 0).all(-1) & (1.0 - rho * price * (slots.z2 / np.where(gap > 0, gap, 1.0)).sum(-1) >= -1e-9)
        else:
            below = np.ones_like(definite)
        valid = definite & below & (price >= 0) & (lam1 > 0) & np.isfinite(lam1)
        bound = np.maximum(mu, 0.0) + rho * price + _rate_dual(lam1)
    return np.where(valid, bound, np.inf)


def _dual_search(slots: _Slots, rho: float) -> _Member:
    """For the slots whose gap the families left open: minimize the convex dual function over
    ``(log lam1, log price)`` by a grid and zooms, and take the top eigenvectors of ``A`` and ``B``
    there as the beam directions (shapes (K, 1))."""
    cc, ww = _abs2(slots.c).sum(-1), np.maximum(slots.w2.sum(-1), 1e-300)
    lo = np.stack([-np.log1p(cc), np.log(1e-10 * slots.scale / ww)], -1)  # (K, 2); lam1 = 1 / (1 + SNR)
    hi = np.stack([np.zeros_like(cc), np.log(1e6 * slots.scale / ww)], -1)
    ticks = np.linspace(0.0, 1.0, _DUAL_GRID)
    u = lo[:, None] + (hi - lo)[:, None] * np.stack(np.meshgrid(ticks, ticks, indexing="ij"), -1).reshape(-1, 2)
    step = (hi - lo) / (_DUAL_GRID - 1)
    best = _dual_pick(slots, u, rho)
    offsets = np.stack(np.meshgrid(*[np.linspace(-1.0, 1.0, 5)] * 2, indexing="ij"), -1).reshape(-1, 2)
    for _ in range(_DUAL_ROUNDS):
        best = _dual_pick(slots, np.clip(best[:, None] + step[:, None] * offsets, lo[:, None], hi[:, None]), rho)
        step = step / 2.0
    lam1, price = np.exp(best[:, 0]), np.exp(best[:, 1])
    mu = np.linalg.eigvalsh(
        _diag(slots.lam) + lam1[:, None, None] * _outer(slots.c) - price[:, None, None] * _outer(slots.w)
    )[:, -1:]
    nu_e = (
        np.linalg.eigvalsh(_diag(slots.lam_e) + (rho * price)[:, None, None] * _outer(slots.z))[:, -1:]
        if slots.lam_e.shape[-1]
        else 0.0 * mu
    )
    inv_d = _poles(slots, mu)
    s = (slots.w.conj()[:, None, :] * slots.c[:, None, :] * inv_d).sum(-1)
    k = (inv_d @ slots.w2[:, :, None])[..., 0]
    beta = price[:, None] * s / (1.0 + price[:, None] * k)
    e_c, snr, leak, lam1_x = _covert_terms(slots, inv_d, beta)
    if slots.lam_e.shape[-1]:
        gap = np.maximum(nu_e - slots.lam_e, 1e-12 * slots.scale[:, None])
        t1, t2 = (slots.z2 / gap).sum(-1, keepdims=True), (slots.z2 / gap**2).sum(-1, keepdims=True)
        e_e, masking = (slots.lam_e * slots.z2 / gap**2).sum(-1, keepdims=True) / t2, t1 * t1 / t2
    else:
        e_e = masking = 0.0 * mu
    share, value = power_split(e_c, e_e, snr, leak, masking, rho)
    return _Member(np.nan_to_num(value, nan=-np.inf), share, mu, beta, nu_e, price[:, None], lam1_x)


def _dual_pick(slots: _Slots, u: np.ndarray, rho: float) -> np.ndarray:
    """The candidate ``u`` (K, G, 2) of least dual value, per slot (K, 2)."""
    lam1, price = np.exp(u[..., 0]), np.exp(u[..., 1])
    a = (
        _diag(slots.lam)[:, None]
        + lam1[..., None, None] * _outer(slots.c)[:, None]
        - price[..., None, None] * _outer(slots.w)[:, None]
    )
    top = np.linalg.eigvalsh(a)[..., -1]
    if slots.lam_e.shape[-1]:
        b = _diag(slots.lam_e)[:, None] + (rho * price)[..., None, None] * _outer(slots.z)[:, None]
        top = np.maximum(top, np.linalg.eigvalsh(b)[..., -1])
    value = np.maximum(top, 0.0) + rho * price + _rate_dual(lam1)
    return np.take_along_axis(u, np.argmin(value, axis=-1)[:, None, None], axis=1)[:, 0]


def _diag(v: np.ndarray) -> np.ndarray:
    return v[..., :, None] * np.eye(v.shape[-1])


def _outer(v: np.ndarray) -> np.ndarray:
    return v[..., :, None] * v[..., None, :].conj()


def _maximize(evaluate: Any, lo: np.ndarray, hi: np.ndarray) -> _Member:
    """The best member over ``u`` in ``[lo, hi]`` (K,) per slot: a grid, zooms around its best, and
    a parabolic step through the last three (kept only where it is better)."""
    u = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, _GRID)
    step = (hi - lo) / (_GRID - 1)
    best, value = _pick(u, evaluate(u))
    offsets = np.linspace(-1.0, 1.0, 2 * _ZOOM + 1)
    for _ in range(_ROUNDS):
        u = np.clip(best[:, None] + step[:, None] * offsets, lo[:, None], hi[:, None])
        best, value = _pick(u, evaluate(u))
        step = step / _ZOOM
    u = np.clip(best[:, None] + step[:, None] * np.array([-1.0, 0.0, 1.0]), lo[:, None], hi[:, None])
    three = evaluate(u).value
    curve = three[:, 0] - 2.0 * three[:, 1] + three[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = best + 0.5 * step * (three[:, 0] - three[:, 2]) / curve
    vertex = np.where((curve < 0) & np.isfinite(vertex), np.clip(vertex, best - step, best + step), best)
    final = evaluate(np.stack([best, vertex], -1))
    pick = np.argmax(final.value, axis=-1)[:, None]
    return _Member(*(np.take_along_axis(a, pick, axis=-1) for a in final))


def _search(score: Any, lo: np.ndarray, hi: np.ndarray, min_step: float) -> np.ndarray:
    """The maximizer (K,) of a unimodal ``score(u)`` (K, G) over ``[lo, hi]`` per slot: a grid of
    :data:`_POINTS`, then zooms of as many points around the best (for a unimodal score the
    maximizer lies within one step of it) until the slot's step is below ``min_step``, then the
    vertex of the parabola through the best point and its two neighbours where that scores higher.
    A slot's result does not depend on the other rows of the batch."""
    rows = np.arange(len(lo))
    ticks = _TICKS
    u, step = lo[:, None] + (hi - lo)[:, None] * ticks, (hi - lo) / (_POINTS - 1)
    values = score(u)
    grid, best_i = u, np.argmax(values, axis=-1)
    active = step > min_step
    while bool(active.any()):
        best = grid[rows, best_i]
        step = np.where(active, step * (2.0 / (_POINTS - 1)), step)
        u = np.minimum(
            np.maximum(best[:, None] + (step * (_POINTS - 1) / 2.0)[:, None] * (2.0 * ticks - 1.0), lo[:, None]),
            hi[:, None],
        )
        new = score(u)
        # a finished slot keeps its last grid and values: the same as if it had been alone
        grid, values = np.where(active[:, None], u, grid), np.where(active[:, None], new, values)
        best_i = np.argmax(values, axis=-1)
        active = active & (step > min_step)
    best = grid[rows, best_i]
    inner = np.clip(best_i, 1, _POINTS - 2)
    left, mid, right = values[rows, inner - 1], values[rows, inner], values[rows, inner + 1]
    h = grid[rows, inner + 1] - grid[rows, inner]
    curve = left - 2.0 * mid + right
    vertex = grid[rows, inner] + 0.5 * h * (left - right) / curve
    vertex = np.where(
        (curve < 0) & (vertex == vertex),
        np.minimum(np.maximum(vertex, grid[rows, inner - 1]), grid[rows, inner + 1]),
        best,
    )
    both = np.stack([best, vertex], -1)
    return both[rows, np.argmax(score(both), axis=-1)]


def _pick(u: np.ndarray, member: _Member) -> tuple[np.ndarray, np.ndarray]:
    i = np.argmax(member.value, axis=-1)[:, None]
    return np.take_along_axis(u, i, axis=-1)[:, 0], np.take_along_axis(member.value, i, axis=-1)[:, 0]


def solve_beams(config: Config, uav_xy: Array, antenna_x: Array) -> tuple[np.ndarray, np.ndarray]:
    """The precoders ``(w_c, w_e)`` (..., N) complex that maximize each slot's objective (SPEC §11).

    ``uav_xy`` (..., 2) m and ``antenna_x`` (..., N) m, any leading shape.  The result is always
    feasible (power ``p_max``, covert with :data:`~uavma.model.layer.COVERT_MARGIN`, over the
    Warden's disc when ``scenario.warden_radius > 0``); docs/beams.md gives the method and its
    measured distance from the optimum.  :class:`BeamSolver` also returns each slot's value and a
    certified upper bound on it.
    """
    system = SystemModel.from_config(config)
    sol = BeamSolver.from_system(system, config.reward)(system, uav_xy, antenna_x)
    return sol.w_c, sol.w_e
