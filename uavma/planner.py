"""``uavma plan``: a model-based reference optimizer of the whole mission (issue 5).

The environment is deterministic and its model is differentiable, so the whole plan -- the
velocity, both precoders and the antenna positions of all T slots -- can be optimized at once with
gradients through the very functions the environment calls (:mod:`uavma.physics`,
:mod:`uavma.projection`, :mod:`uavma.reward`; PyTorch autograd in float64, no second copy of any
formula).

Problem (SPEC §2, paper eq. optimization_problem)::

    maximize   sum_t objective_t            (the reward without shaping, penalties, arrival bonus)
    s.t.       rho_t <= rho_max             every slot covert (xi* >= 1 - xi)
               q_1..q_T inside the area
               ||q_T - q_d|| <= arrival_radius
               power, antenna positions, speed   (exact, by the action projection)

Parameterization (:meth:`PlanProblem.actions`): the decision variables ``z`` (T, D+2) give
normalized actions ``y`` in the environment's box, which the environment's
:class:`~uavma.projection.ActionProjection` maps to the physical plan, with ``q_{t+1} = q_t + v_t
delta`` from the start.  Velocity and antenna entries are ``y = tanh(z)``.  The precoders are
written in the frame of the current channels: ``w_c = P_w r_c + k_c (r_c - P_w r_c)`` with ``P_w``
the projector onto the complement of the Warden's channel, and ``w_e`` likewise with the covert
user's channel, ``r = tanh(z)`` and the leak ``k = tanh(z)`` (the last two columns of ``z``).
Every precoder is reachable (``k = 1`` gives ``w = r``), but a null at the Warden (or at the covert
user) is ``k = 0`` and *stays* a null while the trajectory and the antennas move.  In raw
coordinates a 5 cm shift of the trajectory breaks those nulls and costs half the objective, which
traps any gradient method at its starting trajectory (docs/planner.md).

Constraints ``g(z) <= 0`` (covertness, area, arrival; each scaled to O(1) and tightened by a small
margin so the plan passes :func:`uavma.evaluate_plan`'s exact checks) are handled by the
Powell-Hestenes-Rockafellar augmented Lagrangian ``L = -f + sum (max(0, lam + mu g)^2 - lam^2) /
(2 mu)``, minimized by L-BFGS (strong Wolfe line search) between multiplier updates.

Several restarts (restart 0: the straight line; then random via-point detours; zero-forcing
precoders as the starting beams) run one after the other; each finished restart is saved in the
output folder and reused when the same command runs again.  The best restart is checked with
:func:`uavma.evaluate_plan`, reported feasible only if every constraint holds there, and replayed
in the environment so that its ``reward`` is comparable with the DRL methods'.
See docs/planner.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from uavma.config import Action, Config
from uavma.physics import SystemModel, channels, max_covert_ratio, slot_metrics
from uavma.plan import PlanMetrics, evaluate_plan, plan_objective
from uavma.projection import VARIANTS, ActionProjection
from uavma.reward import RewardModel
from uavma.rollout import Episode

__all__ = [
    "PlannerSettings",
    "PlanProblem",
    "PlanTerms",
    "PlanResult",
    "RestartResult",
    "plan",
    "save_plan",
    "replay_episode",
    "optimize_restart",
    "zero_forcing_precoders",
    "PLANNER_METHOD",
    "CheckpointMismatch",
    "planning_config",
]

#: Method name under which plots and tables show the planner.
PLANNER_METHOD = "Planner"


class CheckpointMismatch(ValueError):
    """The output folder holds restarts of a different planning problem."""


@dataclass(frozen=True)
class PlannerSettings:
    """Hyperparameters of the augmented-Lagrangian planner (the same for every scenario)."""

    iterations: int = 2000  # objective+gradient evaluations per restart
    inner_steps: int = 500  # L-BFGS iterations between multiplier updates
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
        for name in ("iterations", "inner_steps", "history"):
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

    Every quantity is computed by :func:`uavma.physics.slot_metrics`, the
    :class:`~uavma.projection.ActionProjection` of ``variant`` and
    :meth:`uavma.reward.RewardModel.objective` on torch tensors (float64).
    """

    def __init__(self, config: Config, variant: str = "full", settings: PlannerSettings | None = None) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant: must be one of {', '.join(VARIANTS)}, got {variant!r}")
        self.config = config = planning_config(config)
        self.variant = variant
        self.settings = settings or PlannerSettings()
        self.system = SystemModel.from_config(config)
        self.projection = ActionProjection.from_config(config, variant)
        self.reward_model = RewardModel.from_config(config)
        s = config.scenario
        self.slots = s.slots
        self.action_dim = self.projection.dim
        self.dim = self.action_dim + 2  # plus the two leak logits
        self._w0 = 2 if self.projection.has_velocity else 0  # first precoder column of y
        self.rho_target = max_covert_ratio(config.radio.covertness) * (1.0 - self.settings.covert_margin)
        self._start = torch.tensor(s.start, dtype=torch.float64)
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
    def waypoints(self, velocity: torch.Tensor) -> torch.Tensor:
        """``q_0..q_T`` (T+1, 2) from the start, ``q_{t+1} = q_t + v_t delta``."""
        step = velocity * self.config.scenario.slot_duration
        return torch.cat([self._start[None], self._start + torch.cumsum(step, dim=0)], dim=0)

    def actions(self, z: torch.Tensor) -> torch.Tensor:
        """Normalized actions ``y`` (T, D) in the environment's box (what a policy would output)."""
        n, i = self.projection.num_antennas, self._w0
        y = torch.tanh(z[:, : self.action_dim])
        leak = torch.tanh(z[:, self.action_dim :])
        # velocity and antennas first (the precoder entries of y do not affect them)
        act = self.projection(y)
        h = channels(self.system, self.waypoints(act.velocity)[:-1], act.antenna_x)
        r_c = y[:, i : i + n] + 1j * y[:, i + n : i + 2 * n]
        r_e = y[:, i + 2 * n : i + 3 * n] + 1j * y[:, i + 3 * n : i + 4 * n]
        w_c = _null_steer(r_c, h[:, self.system.warden_index], leak[:, 0:1])
        w_e = _null_steer(r_e, h[:, self.system.covert_index], leak[:, 1:2])
        block = torch.cat([w_c.real, w_c.imag, w_e.real, w_e.imag], dim=1)
        # back into the box: a common positive factor changes nothing once the projection rescales
        # to full power, and max|entry| > 1 implies that it does
        block = block / torch.clamp(block.abs().amax(dim=1, keepdim=True), min=1.0)
        return torch.cat([y[:, :i], block, y[:, i + 4 * n :]], dim=1)

    def terms(self, z: torch.Tensor) -> PlanTerms:
        """Objective, scaled constraints ``g <= 0`` and the actions of ``z``.

        ``g`` stacks, in this order: T covertness terms ``log1p(rho_t / rho_target) - log 2``,
        4T area terms (way-points 1..T, distance past each edge over the side) when the UAV moves,
        and one arrival term ``(||q_T - q_d|| - r) / max(r, 1 m)``.
        """
        y = self.actions(z)
        act = self.projection(y)
        xy = self.waypoints(act.velocity)
        slot = slot_metrics(self.system, xy[:-1], act.antenna_x, act.w_c, act.w_e, act.velocity)
        objective = self.reward_model.objective(slot.harvested_energy.sum(-1), slot.covert_rate, slot.propulsion_energy).sum()
        parts = [torch.log1p(slot.warden_ratio / self.rho_target) - math.log(2.0)]
        if self.projection.has_velocity:
            q = xy[1:]
            parts.append(((self._lo - q) / self._side).reshape(-1))
            parts.append(((q - self._hi) / self._side).reshape(-1))
        gap = xy[-1] - self._destination
        # +1e-12 m^2 keeps the gradient finite when q_T hits the destination exactly
        distance = torch.sqrt(gap[0] ** 2 + gap[1] ** 2 + 1e-12)
        parts.append(((distance - self.arrival_target) / self._arrival_scale)[None])
        return PlanTerms(objective, torch.cat(parts), y)

    def lagrangian(self, z: torch.Tensor, multipliers: torch.Tensor, penalty: float) -> torch.Tensor:
        """PHR augmented Lagrangian ``-f + sum (max(0, lam + mu g)^2 - lam^2) / (2 mu)`` (to minimize)."""
        t = self.terms(z)
        return _augmented(t, multipliers, penalty)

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
        xy_all = s.start + np.cumsum(np.vstack([np.zeros((1, 2)), act.velocity * s.slot_duration]), axis=0)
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


def _null_steer(r: torch.Tensor, h: torch.Tensor, leak: torch.Tensor) -> torch.Tensor:
    """``r`` with its component along ``h`` scaled by ``leak``: ``r - (1 - leak) h (h^H r) / |h|^2``."""
    along = (h.conj() * r).sum(-1, keepdim=True) / (h.conj() * h).real.sum(-1, keepdim=True)
    return r - (1.0 - leak) * along * h


def _augmented(t: PlanTerms, multipliers: torch.Tensor, penalty: float) -> torch.Tensor:
    shifted = torch.clamp(multipliers + penalty * t.constraints, min=0.0)
    return -t.objective + (shifted**2 - multipliers**2).sum() / (2.0 * penalty)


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


# ---------------------------------------------------------------------------------------------
# the optimizer


@dataclass
class RestartResult:
    """The outcome of one restart: its best iterate, as normalized actions ``y`` (T, D)."""

    restart: int
    actions: np.ndarray
    objective: float  # planner objective of that iterate
    max_violation: float  # max scaled constraint violation (0 when all hold with their margins)
    evaluations: int
    wall_s: float
    reused: bool = False

    def summary(self) -> dict[str, Any]:
        return {
            "restart": self.restart,
            "objective": self.objective,
            "max_violation": self.max_violation,
            "evaluations": self.evaluations,
            "wall_s": self.wall_s,
            "reused": self.reused,
        }


def optimize_restart(problem: PlanProblem, restart: int, seed: int, bar: Any = None) -> RestartResult:
    """Augmented-Lagrangian L-BFGS from restart ``restart``'s initial point, for at most
    ``settings.iterations`` evaluations; returns the best iterate that satisfies every constraint
    (within ``settings.tolerance``), else the least violating one."""
    st = problem.settings
    t0 = time.perf_counter()
    z = problem.initial_point(restart, seed).requires_grad_(True)
    with torch.no_grad():
        multipliers = torch.zeros_like(problem.terms(z).constraints)
    penalty = st.penalty_init
    last_violation = float("inf")
    best: list[Any] = [(float("inf"), float("inf")), float("nan"), float("inf"), None]  # key, f, violation, y
    evaluations = 0

    def closure() -> torch.Tensor:
        nonlocal evaluations
        optimizer.zero_grad(set_to_none=True)
        t = problem.terms(z)
        loss = _augmented(t, multipliers, penalty)
        loss.backward()
        # guard: a non-finite gradient entry (the model's cone points are finite since 8829d75, see
        # docs/planner.md) is dropped instead of poisoning L-BFGS's memory
        torch.nan_to_num_(z.grad, nan=0.0, posinf=0.0, neginf=0.0)
        evaluations += 1
        f, violation = float(t.objective.detach()), float(torch.clamp(t.constraints.detach(), min=0.0).max())
        key = (max(violation - st.tolerance, 0.0), -f)
        if key < best[0]:
            best[:] = [key, f, violation, t.actions.detach().numpy().copy()]
        if bar is not None:
            if evaluations <= st.iterations:  # the last line search may overrun the budget by a step
                bar.update(1)
            if evaluations % 10 == 0:
                bar.set_postfix(restart=restart, it=evaluations, obj=f"{f:.3f}", viol=f"{violation:.1e}", best=f"{best[1]:.3f}", refresh=False)
        return loss

    quiet = 0
    while evaluations < st.iterations:
        before = evaluations
        optimizer = torch.optim.LBFGS(
            [z], lr=1.0, max_iter=st.inner_steps, max_eval=min(st.iterations - evaluations, int(1.25 * st.inner_steps)),
            history_size=st.history, line_search_fn="strong_wolfe", tolerance_grad=1e-9, tolerance_change=1e-12,
        )
        optimizer.step(closure)
        with torch.no_grad():
            g = problem.terms(z).constraints
            multipliers = torch.clamp(multipliers + penalty * g, min=0.0)
            violation = float(torch.clamp(g, min=0.0).max())
        if violation > st.shrink * last_violation and violation > st.tolerance:
            penalty = min(penalty * st.penalty_growth, st.penalty_max)
        last_violation = violation
        # converged: feasible and L-BFGS stopped early twice in a row
        quiet = quiet + 1 if (evaluations - before < st.inner_steps // 2 and violation <= st.tolerance) else 0
        if quiet >= 2:
            break
    if bar is not None:
        bar.update(max(st.iterations - evaluations, 0))  # unused budget of an early stop
    _, f, violation, y = best
    if y is None:  # every evaluation was NaN: report the start, evaluate_plan will say why
        with torch.no_grad():
            y = problem.actions(problem.initial_point(restart, seed)).numpy()
    return RestartResult(restart=restart, actions=y, objective=f, max_violation=violation, evaluations=evaluations, wall_s=time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------
# the result


@dataclass
class PlanResult:
    """The best plan found, checked with :func:`uavma.evaluate_plan` and replayed in the environment."""

    config: Config
    variant: str
    actions: np.ndarray  # (T, D) normalized actions in the environment's box
    velocity: np.ndarray  # (T, 2) m/s
    w_c: np.ndarray  # (T, N) complex
    w_e: np.ndarray  # (T, N) complex
    antenna_x: np.ndarray  # (T, N) m
    metrics: PlanMetrics  # evaluate_plan of exactly this plan
    objective: float  # plan_objective(config, metrics)
    reward: float  # episode reward when the actions are replayed in the environment
    rewards: np.ndarray  # (T,) per-slot rewards of that replay
    wall_s: float  # optimization time of all restarts (including reused ones) + the final check
    threads: int
    seed: int
    settings: PlannerSettings
    restarts: list[RestartResult] = field(default_factory=list)
    best_restart: int = 0

    @property
    def feasible(self) -> bool:
        return self.metrics.feasible

    @property
    def violated_constraints(self) -> list[str]:
        return self.metrics.violated_constraints()

    def plan_arrays(self) -> dict[str, np.ndarray]:
        """The arguments of :func:`uavma.evaluate_plan`."""
        return {"velocity": self.velocity, "w_c": self.w_c, "w_e": self.w_e, "antenna_x": self.antenna_x}

    def episode(self) -> Episode:
        """The plan as an :class:`~uavma.rollout.Episode` (SPEC §8 metrics; ``reward`` from the replay)."""
        pm = self.metrics
        metrics = {
            "reward": self.reward,
            "harvested_energy_J": pm.total_harvested_energy,
            "sum_rate": pm.sum_rate,
            "covert_sum_rate": pm.covert_sum_rate,
            "propulsion_energy_J": pm.total_propulsion_energy,
            "covert_violations": pm.covert_violations,
            "reached": int(pm.reached),
        }
        return Episode(metrics=metrics, rewards=self.rewards, velocity=self.velocity, w_c=self.w_c, w_e=self.w_e, antenna_x=self.antenna_x, plan=pm, objective=self.objective)

    def summary(self) -> dict[str, Any]:
        """metrics.json content besides what :func:`uavma.rollout.save_episode` adds."""
        return {
            "method": PLANNER_METHOD,
            "variant": self.variant,
            "feasible": self.feasible,
            "violated_constraints": self.violated_constraints,
            "wall_s": self.wall_s,
            "threads": self.threads,
            "seed": self.seed,
            "restarts": len(self.restarts),
            "best_restart": self.best_restart,
            "iterations": self.settings.iterations,
            "restart_results": [r.summary() for r in self.restarts],
        }


def replay_episode(config: Config, variant: str, actions: np.ndarray) -> Episode:
    """Run the normalized ``actions`` (T, D) open-loop in the environment."""
    from uavma.env import CovertWPTEnv
    from uavma.rollout import run_episode

    env = CovertWPTEnv(config=config, variant=variant)
    rows = iter(np.asarray(actions, dtype=np.float64))
    return run_episode(env, lambda obs: next(rows))


def _finish(problem: PlanProblem, results: list[RestartResult], seed: int, threads: int, t_check: float) -> PlanResult:
    config, variant = problem.config, problem.variant
    checked = []
    for r in results:
        act = problem.projection(r.actions, xp=np)
        pm = evaluate_plan(config, act.velocity, act.w_c, act.w_e, act.antenna_x)
        checked.append((pm.feasible, plan_objective(config, pm), -len(pm.violated_constraints()), -r.max_violation, r, act, pm))
    # feasible first, then by objective; among infeasible ones the fewest failed constraints
    checked.sort(key=lambda c: (c[0], c[1] if c[0] else c[2], c[1] if c[0] else c[3]), reverse=True)
    feasible, objective, _, _, best, act, pm = checked[0]
    episode = replay_episode(config, variant, best.actions)
    return PlanResult(
        config=config,
        variant=variant,
        actions=best.actions,
        velocity=np.asarray(act.velocity),
        w_c=np.asarray(act.w_c),
        w_e=np.asarray(act.w_e),
        antenna_x=np.asarray(act.antenna_x),
        metrics=pm,
        objective=objective,
        reward=float(episode.metrics["reward"]),
        rewards=episode.rewards,
        wall_s=sum(r.wall_s for r in results) + (time.perf_counter() - t_check),
        threads=threads,
        seed=seed,
        settings=problem.settings,
        restarts=results,
        best_restart=best.restart,
    )


# ---------------------------------------------------------------------------------------------
# checkpoints of finished restarts

_RESTART_DIR = "restarts"


def _fingerprint(config: Config, variant: str, seed: int, settings: PlannerSettings) -> dict[str, Any]:
    return {"config": config.to_dict(), "variant": variant, "seed": seed, "settings": asdict(settings)}


def _load_restart(path: Path, restart: int) -> RestartResult | None:
    file = path / f"restart_{restart:03d}.npz"
    if not file.exists():
        return None
    with np.load(file) as data:
        return RestartResult(
            restart=restart,
            actions=np.array(data["actions"]),
            objective=float(data["objective"]),
            max_violation=float(data["max_violation"]),
            evaluations=int(data["evaluations"]),
            wall_s=float(data["wall_s"]),
            reused=True,
        )


def _save_restart(path: Path, r: RestartResult) -> None:
    from uavma._io import atomic_path

    with atomic_path(path / f"restart_{r.restart:03d}.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, actions=r.actions, objective=r.objective, max_violation=r.max_violation, evaluations=r.evaluations, wall_s=r.wall_s)


def _checkpoint_dir(out_dir: Path, fingerprint: dict[str, Any]) -> Path:
    from uavma._io import atomic_write_json

    path = Path(out_dir) / _RESTART_DIR
    settings_file = path / "settings.json"
    if settings_file.exists():
        stored = json.loads(settings_file.read_text(encoding="utf-8"))
        if stored != json.loads(json.dumps(fingerprint)):
            differ = sorted(k for k in fingerprint if json.loads(json.dumps(fingerprint[k])) != stored.get(k))
            raise CheckpointMismatch(
                f"out_dir: {str(out_dir)!r} holds restarts of a different planning problem "
                f"(differs in: {', '.join(differ)}); use another folder or delete {str(path)!r}"
            )
    else:
        path.mkdir(parents=True, exist_ok=True)
        atomic_write_json(settings_file, fingerprint)
    return path


# ---------------------------------------------------------------------------------------------
# public API


def plan(
    config: Config | None = None,
    variant: str = "full",
    restarts: int = 8,
    iterations: int | None = None,
    seed: int = 0,
    threads: int = 1,
    progress: bool = True,
    out_dir: str | Path | None = None,
    settings: PlannerSettings | None = None,
) -> PlanResult:
    """Optimize the whole plan of ``config`` (the paper preset by default) for ``variant``.

    The ``action`` section of ``config`` is ignored (:func:`planning_config`).

    Args:
        restarts: number of restarts (restart 0 is the straight-line warm start).
        iterations: objective+gradient evaluations per restart (overrides ``settings.iterations``).
        seed: seeds the random restarts; restart k depends only on ``(seed, k)``.
        threads: ``torch.set_num_threads`` during the optimization (restored afterwards).
        progress: show a tqdm bar (restart, iteration, objective, max constraint violation).
        out_dir: if given, every finished restart is saved in ``out_dir/restarts/`` and reused by
            a later call with the same config, variant, seed and settings (interrupt and resume).

    Returns:
        The best restart's plan, re-checked with :func:`uavma.evaluate_plan`; ``feasible`` tells
        whether every constraint holds, ``violated_constraints`` which fail otherwise.
    """
    from tqdm.auto import tqdm

    config = planning_config(Config.coerce(config))
    if restarts < 1:
        raise ValueError(f"restarts: must be >= 1, got {restarts!r}")
    if threads < 1:
        raise ValueError(f"threads: must be >= 1, got {threads!r}")
    settings = settings or PlannerSettings()
    if iterations is not None:
        settings = PlannerSettings(**{**asdict(settings), "iterations": int(iterations)})
    problem = PlanProblem(config, variant, settings)
    ckpt = _checkpoint_dir(Path(out_dir), _fingerprint(config, variant, seed, settings)) if out_dir is not None else None

    previous_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        results: list[RestartResult | None] = [(_load_restart(ckpt, k) if ckpt is not None else None) for k in range(restarts)]
        reused = sum(r is not None for r in results)
        with tqdm(total=restarts * settings.iterations, initial=reused * settings.iterations, desc="plan", unit="it", disable=not progress, dynamic_ncols=True) as bar:
            for k in range(restarts):
                if results[k] is not None:
                    continue
                r = optimize_restart(problem, k, seed, bar)
                if ckpt is not None:
                    _save_restart(ckpt, r)
                results[k] = r
        t_check = time.perf_counter()
        return _finish(problem, [r for r in results if r is not None], seed, threads, t_check)
    finally:
        torch.set_num_threads(previous_threads)


def save_plan(result: PlanResult, out_dir: str | Path) -> None:
    """Write ``plan.npz`` (the arguments of :func:`uavma.evaluate_plan`), ``metrics.json`` (the
    SPEC §8 episode metrics plus objective, feasibility, violated constraints, wall_s),
    ``trajectory.csv`` and ``config.yaml`` into ``out_dir``, each atomically."""
    from uavma.rollout import save_episode

    out = Path(out_dir)
    result.config.save(out / "config.yaml")
    save_episode(result.episode(), out, result.summary())
