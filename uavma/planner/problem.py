"""The Planner's problem: objective and constraints of a whole plan as differentiable functions.

Problem (SPEC §2, paper eq. optimization_problem)::

    maximize   sum_t objective_t            (the reward without shaping, penalties, arrival bonus)
    s.t.       rho_t <= rho_max             every slot covert (xi* >= 1 - xi; the worst case over
                                            the Warden's disc when scenario.warden_radius > 0)
               q_1..q_T inside the area
               ||q_T - q_d|| <= arrival_radius
               power, antenna positions, speed   (exact, by the action projection)

Every quantity comes from the functions the environment calls (:mod:`uavma.model.physics`,
:mod:`uavma.model.projection`, :mod:`uavma.model.reward`) on torch tensors in float64: no second
copy of any formula.

Parameterization (:meth:`PlanProblem.actions`): the decision variables ``z`` (T, D+2) give
normalized actions ``y`` in the environment's box, which the environment's
:class:`~uavma.model.projection.ActionProjection` maps to the physical plan, with ``q_{t+1} = q_t + v_t
delta`` from the start.  Velocity and antenna entries are ``y = tanh(z)``.  The precoders are
written in the frame of the current channels: ``w_c = P_w r_c + k_c (r_c - P_w r_c)`` with ``P_w``
the projector onto the complement of the Warden's channel, and ``w_e`` likewise with the covert
user's channel, ``r = tanh(z)`` and the leak ``k = tanh(z)`` (the last two columns of ``z``).
Every precoder is reachable (``k = 1`` gives ``w = r``), but a null at the Warden (or at the covert
user) is ``k = 0`` and *stays* a null while the trajectory and the antennas move.  In raw
coordinates a 5 cm shift of the trajectory breaks those nulls and costs half the objective, which
traps any gradient method at its starting trajectory (docs/planner.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch

from uavma.model.config import Action, Config
from uavma.model.physics import SystemModel, channels, max_covert_ratio, slot_metrics
from uavma.model.projection import ActionProjection, check_variant
from uavma.model.reward import RewardModel

__all__ = ["PlannerSettings", "PlanProblem", "PlanTerms", "planning_config", "zero_forcing_precoders", "augmented_lagrangian"]


@dataclass(frozen=True)
class PlannerSettings:
    """Hyperparameters of the augmented-Lagrangian planner (the same for every scenario)."""

    iterations: int = 2000  # L-BFGS iterations (one objective+gradient evaluation each) per restart
    inner_steps: int = 500  # L-BFGS iterations between multiplier updates
    batch: int = 4  # restarts optimized together as one batched problem (its cost grows with them)
    history: int = 100  # L-BFGS memory
    penalty_init: float = 10.0  # mu of the first outer iteration
    penalty_growth: float = 4.0  # mu *= growth when the violation did not shrink enough
    penalty_max: float = 1e6
    shrink: float = 0.25  # required decrease of the max violation per outer iteration
    covert_margin: float = 1e-3  # plan for rho <= (1 - margin) rho_max
    area_margin_m: float = 0.01  # plan for way-points this far inside the area
    arrival_margin: float = 0.01  # plan for ||q_T - q_d|| <= (1 - margin) arrival_radius
    tolerance: float = 1e-6  # a scaled violation below this counts as satisfied (inside every margin)
    init_scale: float = 0.5  # std of the random antenna logits of random restarts
    covert_share: float = 0.1  # share of p_max in w_c at the start
    covert_leak: float = 1e-3  # leak of w_c towards the Warden at the start

    def __post_init__(self) -> None:
        for name in ("iterations", "inner_steps", "history", "batch"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1, got {getattr(self, name)!r}")



# ---------------------------------------------------------------------------------------------
# the differentiable problem


class PlanTerms(NamedTuple):
    objective: torch.Tensor  # () the summed normalized objective
    constraints: torch.Tensor  # (C,) scaled constraints, feasible when <= 0
    actions: torch.Tensor  # (T, D) normalized actions y in the box


class PlanProblem:
    """Objective and constraints of a whole plan as differentiable functions of ``z`` (T, D+2).

    Every quantity is computed by :func:`uavma.model.physics.slot_metrics`, the
    :class:`~uavma.model.projection.ActionProjection` of ``variant`` and
    :meth:`uavma.model.reward.RewardModel.objective` on torch tensors (float64).
    """

    def __init__(self, config: Config, variant: str = "full", settings: PlannerSettings | None = None) -> None:
        check_variant(variant)
        self.config = config = planning_config(config)
        self.variant = variant
        self.settings = settings or PlannerSettings()
        self.system = SystemModel.from_config(config)
        self.projection = ActionProjection.from_system(self.system, variant)
        self.reward_model = RewardModel.from_system(self.system, config.reward)
        s = config.scenario
        self.slots = s.slots
        self.action_dim = self.projection.dim
        self.dim = self.action_dim + 2  # plus the two leak logits
        self._w0 = 2 if self.projection.has_velocity else 0  # first precoder column of y
        self.rho_target = max_covert_ratio(config.radio.covertness) * (1.0 - self.settings.covert_margin)
        self._destination = torch.tensor(s.destination, dtype=torch.float64)
        x0, x1, y0, y1 = s.area
        m = self.settings.area_margin_m
        mx, my = min(m, (x1 - x0) / 4), min(m, (y1 - y0) / 4)
        self._lo = torch.tensor([x0 + mx, y0 + my], dtype=torch.float64)
        self._hi = torch.tensor([x1 - mx, y1 - my], dtype=torch.float64)
        self._side = torch.tensor([x1 - x0, y1 - y0], dtype=torch.float64)
        self.arrival_target = s.arrival_radius * (1.0 - self.settings.arrival_margin)
        # arrival violation in units of the radius (of 1 m if the radius is smaller)
        self._arrival_scale = max(self.arrival_target, 1.0)

    # -- the map z -> plan ----------------------------------------------------------------------
    def actions(self, z: torch.Tensor) -> torch.Tensor:
        """Normalized actions ``y`` (..., T, D) in the environment's box (what a policy would output);
        ``z`` may carry leading batch axes (restarts optimized together)."""
        n, i = self.projection.num_antennas, self._w0
        y = torch.tanh(z[..., : self.action_dim])
        leak = torch.tanh(z[..., self.action_dim :])
        # velocity and antennas first (the precoder entries of y do not affect them)
        act = self.projection(y)
        h = channels(self.system, self.system.waypoints(act.velocity)[..., :-1, :], act.antenna_x)
        r_c = y[..., i : i + n] + 1j * y[..., i + n : i + 2 * n]
        r_e = y[..., i + 2 * n : i + 3 * n] + 1j * y[..., i + 3 * n : i + 4 * n]
        w_c = _null_steer(r_c, h[..., self.system.warden_index, :], leak[..., 0:1])
        w_e = _null_steer(r_e, h[..., self.system.covert_index, :], leak[..., 1:2])
        block = torch.cat([w_c.real, w_c.imag, w_e.real, w_e.imag], dim=-1)
        # back into the box: a common positive factor changes nothing once the projection rescales
        # to full power, and max|entry| > 1 implies that it does
        block = block / torch.clamp(block.abs().amax(dim=-1, keepdim=True), min=1.0)
        return torch.cat([y[..., :i], block, y[..., i + 4 * n :]], dim=-1)

    def terms(self, z: torch.Tensor) -> PlanTerms:
        """Objective, scaled constraints ``g <= 0`` and the actions of ``z``.

        ``g`` stacks, in this order: T covertness terms ``log1p(rho_t / rho_target) - log 2``,
        4T area terms (way-points 1..T, distance past each edge over the side) when the UAV moves,
        and one arrival term ``(||q_T - q_d|| - r) / max(r, 1 m)``.
        """
        y = self.actions(z)
        batch = y.shape[:-2]
        act = self.projection(y)
        xy = self.system.waypoints(act.velocity)
        slot = slot_metrics(self.system, xy[..., :-1, :], act.antenna_x, act.w_c, act.w_e, act.velocity)
        objective = self.reward_model.objective(slot.harvested_energy.sum(-1), slot.covert_rate, slot.propulsion_energy).sum(-1)
        parts = [torch.log1p(slot.warden_ratio / self.rho_target) - math.log(2.0)]
        if self.projection.has_velocity:
            q = xy[..., 1:, :]
            parts.append(((self._lo - q) / self._side).reshape(*batch, -1))
            parts.append(((q - self._hi) / self._side).reshape(*batch, -1))
        gap = xy[..., -1, :] - self._destination
        # +1e-12 m^2 keeps the gradient finite when q_T hits the destination exactly
        distance = torch.sqrt(gap[..., 0] ** 2 + gap[..., 1] ** 2 + 1e-12)
        parts.append(((distance - self.arrival_target) / self._arrival_scale)[..., None])
        return PlanTerms(objective, torch.cat(parts, dim=-1), y)

    def lagrangian(self, z: torch.Tensor, multipliers: torch.Tensor, penalty: float) -> torch.Tensor:
        """PHR augmented Lagrangian ``-f + sum (max(0, lam + mu g)^2 - lam^2) / (2 mu)`` (to minimize)."""
        t = self.terms(z)
        return augmented_lagrangian(t, multipliers, penalty)

    # -- initial points --------------------------------------------------------------------------
    def initial_point(self, restart: int, seed: int) -> torch.Tensor:
        """The starting ``z`` of restart ``restart`` (seeded by ``(seed, restart)``).

        Restart 0 flies the straight line with the antennas spread evenly; restart k > 0 a random
        via-point detour with random antenna logits.  The precoders of every restart start as the
        zero-forcing design of :func:`zero_forcing_precoders` on that trajectory, with leaks
        ``covert_leak`` (w_c) and 0 (w_e).
        """
        s, n, st = self.config.scenario, self.projection.num_antennas, self.settings
        rng = np.random.default_rng([seed, restart])
        if restart == 0:
            velocity = _polyline_velocity(s, [s.start, s.destination])
        else:
            velocity = _polyline_velocity(s, [s.start, _via_point(s, rng), s.destination])
        y = np.zeros((self.slots, self.dim))
        i = self._w0
        if self.projection.has_velocity:
            y[:, 0:2] = velocity / s.max_speed
        if self.projection.has_antennas and restart > 0:
            y[:, i + 4 * n : self.action_dim] = np.tanh(st.init_scale * rng.standard_normal((self.slots, n)))
        act = self.projection(y[:, : self.action_dim], xp=np)  # this start's velocity and antennas
        xy_all = self.system.waypoints(act.velocity, xp=np)
        w_c, w_e = zero_forcing_precoders(self.system, xy_all[:-1], act.antenna_x, st.covert_share)
        y[:, i : i + 4 * n] = np.concatenate([w_c.real, w_c.imag, w_e.real, w_e.imag], axis=1) / math.sqrt(self.system.max_power_w)
        # a small leak of w_c towards the Warden: with leak exactly 0 and the covert user's channel
        # along the Warden's, w_c = 0 would be a stationary point that no gradient method leaves
        y[:, self.action_dim] = st.covert_leak
        z = np.arctanh(np.clip(y, -0.999, 0.999))
        return torch.tensor(z, dtype=torch.float64)


def planning_config(config: Config) -> Config:
    """``config`` with the default ``action`` section: the Planner searches the physical plan itself
    (its own parameterization, constraints by the augmented Lagrangian), so how a policy's action is
    read (``action.beam_frame``) or corrected (``action.layer``) does not apply to it, and its plan
    is replayed under the paper's projection, where it is executed exactly."""
    return dataclasses.replace(config, action=Action())


def augmented_lagrangian(t: PlanTerms, multipliers: torch.Tensor, penalty: float | torch.Tensor) -> torch.Tensor:
    """PHR augmented Lagrangian ``-f + sum (max(0, lam + mu g)^2 - lam^2) / (2 mu)`` of ``t`` (to minimize)."""
    mu = penalty[..., None] if isinstance(penalty, torch.Tensor) and penalty.ndim else penalty  # one penalty per row of a batch
    shifted = torch.clamp(multipliers + mu * t.constraints, min=0.0)
    return -t.objective + (shifted**2 - multipliers**2).sum(-1) / (2.0 * penalty)


def _null_steer(r: torch.Tensor, h: torch.Tensor, leak: torch.Tensor) -> torch.Tensor:
    """``r`` with its component along ``h`` scaled by ``leak``: ``r - (1 - leak) h (h^H r) / |h|^2``."""
    along = (h.conj() * r).sum(-1, keepdim=True) / (h.conj() * h).real.sum(-1, keepdim=True)
    return r - (1.0 - leak) * along * h


def zero_forcing_precoders(system: SystemModel, uav_xy: np.ndarray, antenna_x: np.ndarray, covert_share: float) -> tuple[np.ndarray, np.ndarray]:
    """A textbook starting design (T, N) each, at full power ``p_max``: ``w_c`` is the covert
    user's channel without its component along the Warden's channel (rho = 0, covert), with
    ``covert_share`` of the power; ``w_e`` carries the rest along the strongest eigenvector of
    ``sum_m h_m h_m^H`` restricted to the complement of the covert user's channel (most energy to
    the nodes, no interference at the covert user).  With one antenna there is no null space and
    ``w_c`` is the plain matched filter."""
    h = np.asarray(channels(system, uav_xy, antenna_x, xp=np))  # (T, E, N)
    n = h.shape[-1]
    h_c, h_w = h[:, system.covert_index], h[:, system.warden_index]

    def complement(v: np.ndarray) -> np.ndarray:  # I - v v^H / |v|^2, (T, N, N)
        return np.eye(n) - v[:, :, None] * v.conj()[:, None, :] / np.sum(np.abs(v) ** 2, axis=-1)[:, None, None]

    # |h^H w| is largest for w along h; project out the direction that must not hear the signal
    w_c = np.einsum("tij,tj->ti", complement(h_w), h_c)
    weak = np.linalg.norm(w_c, axis=-1) <= 1e-9 * np.linalg.norm(h_c, axis=-1)
    w_c[weak] = h_c[weak]
    nodes = h[:, : system.num_iot]
    gram = np.einsum("tmi,tmj->tij", nodes, nodes.conj())  # sum_m h_m h_m^H
    p_c = complement(h_c) if n > 1 else np.ones((len(h), 1, 1))
    _, vectors = np.linalg.eigh(p_c @ gram @ p_c)
    w_e = vectors[:, :, -1]
    p = system.max_power_w
    return _unit(w_c) * math.sqrt(covert_share * p), _unit(w_e) * math.sqrt((1.0 - covert_share) * p)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _via_point(s: Any, rng: np.random.Generator) -> tuple[float, float]:
    """A uniform point of the area whose detour start -> point -> destination can be flown at 80 %
    of the top speed (the destination itself, i.e. the straight line, if 100 draws fail)."""
    x0, x1, y0, y1 = s.area
    budget = 0.8 * s.max_speed * s.slots * s.slot_duration
    for _ in range(100):
        p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
        if math.dist(s.start, p) + math.dist(p, s.destination) <= budget:
            return p
    return s.destination


def _polyline_velocity(s: Any, points: list[Any]) -> np.ndarray:
    """Velocities (T, 2) that fly along the polyline at constant speed in exactly T slots."""
    pts = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    where = np.linspace(0.0, arc[-1], s.slots + 1)
    xy = np.column_stack([np.interp(where, arc, pts[:, 0]), np.interp(where, arc, pts[:, 1])])
    return np.diff(xy, axis=0) / s.slot_duration
