"""The Planner's optimizer: the Powell-Hestenes-Rockafellar augmented Lagrangian, minimized by
L-BFGS (strong Wolfe line search) between multiplier updates, from one restart's initial point.

Constraints ``g(z) <= 0`` (covertness, area, arrival; each scaled to O(1) and tightened by a small
margin so the plan passes :func:`uavma.evaluate_plan`'s exact checks) enter as
``L = -f + sum (max(0, lam + mu g)^2 - lam^2) / (2 mu)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from uavma.planner.problem import PlanProblem, augmented_lagrangian

__all__ = ["RestartResult", "optimize_restart"]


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


@dataclass
class _Best:
    """The best iterate so far: the least violation beyond the tolerance, then the largest objective."""

    key: tuple[float, float] = (float("inf"), float("inf"))
    objective: float = float("nan")
    violation: float = float("inf")
    actions: np.ndarray | None = None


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
    best = _Best()
    evaluations = 0

    def closure() -> torch.Tensor:
        nonlocal evaluations
        optimizer.zero_grad(set_to_none=True)
        t = problem.terms(z)
        loss = augmented_lagrangian(t, multipliers, penalty)
        loss.backward()
        # guard: a non-finite gradient entry (the model's cone points are finite, see
        # docs/planner.md) is dropped instead of poisoning L-BFGS's memory
        torch.nan_to_num_(z.grad, nan=0.0, posinf=0.0, neginf=0.0)
        evaluations += 1
        f, violation = float(t.objective.detach()), float(torch.clamp(t.constraints.detach(), min=0.0).max())
        key = (max(violation - st.tolerance, 0.0), -f)
        if key < best.key:
            best.key, best.objective, best.violation, best.actions = key, f, violation, t.actions.detach().numpy().copy()
        if bar is not None:
            if evaluations <= st.iterations:  # the last line search may overrun the budget by a step
                bar.update(1)
            if evaluations % 10 == 0:
                bar.set_postfix(restart=restart, it=evaluations, obj=f"{f:.3f}", viol=f"{violation:.1e}", best=f"{best.objective:.3f}", refresh=False)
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
    f, violation, y = best.objective, best.violation, best.actions
    if y is None:  # every evaluation was NaN: report the start, evaluate_plan will say why
        with torch.no_grad():
            y = problem.actions(problem.initial_point(restart, seed)).numpy()
    return RestartResult(restart=restart, actions=y, objective=f, max_violation=violation, evaluations=evaluations, wall_s=time.perf_counter() - t0)
