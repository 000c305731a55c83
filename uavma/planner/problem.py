"""The Planner's problem: objective and constraints of a whole plan as differentiable functions.

Problem (SPEC §2, §11; paper eq. optimization_problem)::

    maximize   sum_t objective_t            (the reward without shaping, penalties, arrival bonus)
    s.t.       q_1..q_T inside the area
               ||q_T - q_d|| <= arrival_radius
               power, covertness (the worst case over the Warden's disc when
               scenario.warden_radius > 0)  (exact, by the solved beams)
               antenna positions, speed      (exact, by the action projection)

The decision variables ``z`` (T, D) are the velocities and antenna positions only: ``y = tanh(z)``
is the action of ``action.layer: solved`` (D = 2 + N; FAP 2, FT N), mapped by the environment's
own :class:`~uavma.layers.projection.ActionProjection`.  The precoders of every slot are
:class:`~uavma.solvers.beams.BeamSolver`'s at that slot's way-point and antennas, so every plan the
Planner considers is slot-optimal in its beams, and covert by construction.

The gradient of a slot's optimal value with respect to the way-point and the antennas is, by the
envelope theorem (Danskin's theorem with constraints that move), the partial gradient of the
slot's Lagrangian at the optimal beams and multipliers: the objective with the beams held fixed,
minus the covert multiplier times the Warden's ratio, minus the interference multiplier times
``h_c^H w_e`` (docs/planner.md).  Every quantity comes from the functions the environment calls
(:mod:`uavma.model.physics`, :mod:`uavma.layers.projection`, :mod:`uavma.model.reward`) on torch
tensors in float64: no second copy of any formula.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch

from uavma.layers.projection import ActionProjection, check_variant
from uavma.model.config import Action, Config
from uavma.model.physics import SystemModel, channels, slot_metrics
from uavma.model.reward import RewardModel
from uavma.solvers.beams import BeamSolver

__all__ = ["PlannerSettings", "PlanProblem", "PlanTerms", "planning_config", "augmented_lagrangian"]


@dataclass(frozen=True)
class PlannerSettings:
    """Hyperparameters of the augmented-Lagrangian planner (the same for every scenario)."""

    iterations: int = 500  # L-BFGS iterations (one objective+gradient evaluation each) per restart
    inner_steps: int = 250  # L-BFGS iterations between multiplier updates
    batch: int = 4  # restarts optimized together as one batched problem (its cost grows with them)
    history: int = 100  # L-BFGS memory
    penalty_init: float = 10.0  # mu of the first outer iteration
    penalty_growth: float = 4.0  # mu *= growth when the violation did not shrink enough
    penalty_max: float = 1e6
    shrink: float = 0.25  # required decrease of the max violation per outer iteration
    area_margin_m: float = 0.01  # plan for way-points this far inside the area
    arrival_margin: float = 0.01  # plan for ||q_T - q_d|| <= (1 - margin) arrival_radius
    tolerance: float = 1e-6  # a scaled violation below this counts as satisfied (inside every margin)
    init_scale: float = 0.5  # std of the random antenna logits of random restarts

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
    """Objective and constraints of a whole plan as differentiable functions of ``z`` (T, D).

    The precoders are solved per slot (:class:`~uavma.solvers.beams.BeamSolver`, NumPy, no
    gradient); the objective carries the envelope-theorem gradient of the slots' optimal values
    (module docstring).  Every other quantity is computed by :func:`uavma.model.physics.slot_metrics`,
    the :class:`~uavma.layers.projection.ActionProjection` of ``variant`` under ``action.layer:
    solved`` and :meth:`uavma.model.reward.RewardModel.objective` on torch tensors (float64).
    """

    def __init__(self, config: Config, variant: str = "full", settings: PlannerSettings | None = None,
                 start: np.ndarray | None = None) -> None:
        check_variant(variant)
        self.config = config = planning_config(config)
        self.start = None if start is None else np.asarray(start, dtype=np.float64)  # restart 0's actions
        self.variant = variant
        self.settings = settings or PlannerSettings()
        self.system = SystemModel.from_config(config)
        self.projection = ActionProjection.from_system(self.system, variant, precoders=False)
        self.reward_model = RewardModel.from_system(self.system, config.reward)
        # the optimization's beams: a finer search than the environments', since the envelope gradient
        # is as exact as the multipliers; the final plan's are the environment's own (solve_beams)
        self.beams = BeamSolver.from_system(self.system, config.reward, step=1e-4, polish=False)
        self.env_beams = BeamSolver.from_system(self.system, config.reward)
        s = config.scenario
        self.slots = s.slots
        self.action_dim = self.dim = self.projection.dim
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
        """Normalized actions ``y`` (..., T, D) of ``action.layer: solved`` (what a policy would
        output); ``z`` may carry leading batch axes (restarts optimized together)."""
        return torch.tanh(z)

    def plan(self, y: np.ndarray) -> Any:
        """The physical plan (a :class:`~uavma.layers.projection.PhysicalAction` of (..., T, ...)
        arrays) of the actions ``y``, with the beams :func:`uavma.solve_beams` gives (as the
        environment under ``action.layer: solved`` executes them)."""
        act = self.projection(np.asarray(y, dtype=np.float64), xp=np)
        xy = self.system.waypoints(act.velocity, xp=np)[..., :-1, :]
        beams = self.env_beams(self.system, xy, act.antenna_x)
        return act._replace(w_c=beams.w_c, w_e=beams.w_e)

    def terms(self, z: torch.Tensor) -> PlanTerms:
        """Objective, scaled constraints ``g <= 0`` and the actions of ``z``.

        ``g`` stacks 4T area terms (way-points 1..T, distance past each edge over the side) when
        the UAV moves, and one arrival term ``(||q_T - q_d|| - r) / max(r, 1 m)``.
        """
        y = self.actions(z)
        batch = y.shape[:-2]
        act = self.projection(y)
        xy = self.system.waypoints(act.velocity)
        here = xy[..., :-1, :]
        with torch.no_grad():
            beams = self.beams(self.system, here.detach().numpy(), act.antenna_x.detach().numpy())
        w_c, w_e = torch.from_numpy(beams.w_c), torch.from_numpy(beams.w_e)
        slot = slot_metrics(self.system, here, act.antenna_x, w_c, w_e, act.velocity)
        objective = self.reward_model.objective(slot.harvested_energy.sum(-1), slot.covert_rate, slot.propulsion_energy)
        # the envelope theorem: the slot's Lagrangian at the solved beams and their multipliers; the
        # multipliers' terms are zero at the current point (active constraints), only their gradients count
        h_c = channels(self.system, here, act.antenna_x)[..., self.system.covert_index, :]
        leak = (h_c.conj() * w_e).sum(-1)
        xi = torch.from_numpy(beams.interference_price)
        moved = (
            torch.from_numpy(beams.warden_price) * (slot.warden_ratio - slot.warden_ratio.detach())
            + 2.0 * (xi.conj() * (leak - leak.detach())).real
        )
        objective = (objective - moved).sum(-1)
        parts = []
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

        Restart 0 flies the straight line with the antennas spread evenly (or starts from the
        problem's ``start`` actions); restart k > 0 a random via-point detour with random antenna logits.
        """
        s, n, st = self.config.scenario, self.projection.num_antennas, self.settings
        if restart == 0 and self.start is not None:
            if self.start.shape != (self.slots, self.dim):
                raise ValueError(f"start: expected shape {(self.slots, self.dim)}, got {self.start.shape}")
            return torch.tensor(np.arctanh(np.clip(self.start, -0.999, 0.999)), dtype=torch.float64)
        rng = np.random.default_rng([seed, restart])
        if restart == 0:
            velocity = _polyline_velocity(s, [s.start, s.destination])
        else:
            velocity = _polyline_velocity(s, [s.start, _via_point(s, rng), s.destination])
        y = np.zeros((self.slots, self.dim))
        i = 2 if self.projection.has_velocity else 0
        if self.projection.has_velocity:
            y[:, 0:2] = velocity / s.max_speed
        if self.projection.has_antennas and restart > 0:
            y[:, i:] = np.tanh(st.init_scale * rng.standard_normal((self.slots, n)))
        return torch.tensor(np.arctanh(np.clip(y, -0.999, 0.999)), dtype=torch.float64)


def planning_config(config: Config, layer: str = "solved") -> Config:
    """``config`` with ``action.layer: solved`` (or ``layer``) and the other action keys at their
    defaults: the local Planner's actions are the velocities and antennas of the solved layer, the
    global Planner's the velocities of the path layer, under which a plan is replayed exactly (the
    layer's arrival projection is the identity on a plan that arrives with the Planner's margin);
    how a policy's precoders are read or corrected does not apply to it."""
    return dataclasses.replace(config, action=Action(layer=layer))


def augmented_lagrangian(t: PlanTerms, multipliers: torch.Tensor, penalty: float | torch.Tensor) -> torch.Tensor:
    """PHR augmented Lagrangian ``-f + sum (max(0, lam + mu g)^2 - lam^2) / (2 mu)`` of ``t`` (to minimize)."""
    # one penalty per row of a batch
    mu = penalty[..., None] if isinstance(penalty, torch.Tensor) and penalty.ndim else penalty
    shifted = torch.clamp(multipliers + mu * t.constraints, min=0.0)
    return -t.objective + (shifted**2 - multipliers**2).sum(-1) / (2.0 * penalty)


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
