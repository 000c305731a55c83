"""The Planner's optimizer: the Powell-Hestenes-Rockafellar augmented Lagrangian, minimized by
L-BFGS (Armijo backtracking) between multiplier updates, every restart at once as one batched
problem.

Constraints ``g(z) <= 0`` (covertness, area, arrival; each scaled to O(1) and tightened by a small
margin so the plan passes :func:`uavma.evaluate_plan`'s exact checks) enter as
``L = -f + sum (max(0, lam + mu g)^2 - lam^2) / (2 mu)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch

from uavma.planner.problem import PlanProblem, augmented_lagrangian

__all__ = ["RestartResult", "optimize_restarts"]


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
        """Every field but the actions, JSON-ready."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "actions"}


def _two_loop(g: torch.Tensor, history: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]) -> torch.Tensor:
    """L-BFGS direction ``-H g`` of every row of ``g`` (R, n) from its own curvature pairs
    ``(s, y, 1/(s.y))`` (R, n), (R, n), (R,): the two-loop recursion, row by row in one batch
    (a row whose pair was rejected holds zeros there, which leave it unchanged)."""
    q = g.clone()
    alphas = []
    for s, y, rho in reversed(history):
        a = rho * (s * q).sum(-1)
        q -= a[:, None] * y
        alphas.append(a)
    if history:
        s, y, _ = history[-1]
        yy = (y * y).sum(-1)
        gamma = torch.where(yy > 0, (s * y).sum(-1) / torch.where(yy > 0, yy, 1.0), 1.0)
        q *= gamma[:, None]
    for (s, y, rho), a in zip(history, reversed(alphas), strict=True):
        b = rho * (y * q).sum(-1)
        q += (a - b)[:, None] * s
    return -q


class _Batch:
    """The restarts of one batch: their variables, multipliers, penalties and best iterates."""

    def __init__(self, problem: PlanProblem, restarts: list[int], seed: int, bar: Any) -> None:
        st = problem.settings
        self.problem, self.restarts, self.bar, self.st = problem, restarts, bar, st
        self.z0 = torch.stack([problem.initial_point(k, seed) for k in restarts])  # (R, T, D+2)
        self.shape = self.z0.shape
        r = len(restarts)
        with torch.no_grad():
            self.multipliers = torch.zeros_like(problem.terms(self.z0).constraints)  # (R, C)
        self.penalty = torch.full((r,), st.penalty_init, dtype=torch.float64)
        self.evaluations = torch.zeros(r, dtype=torch.long)
        self.active = torch.ones(r, dtype=torch.bool)
        self.best_key = torch.full((r,), float("inf"), dtype=torch.float64)  # violation beyond the tolerance
        self.best_objective = torch.full((r,), -float("inf"), dtype=torch.float64)
        self.best_violation = torch.full((r,), float("inf"), dtype=torch.float64)
        self.best_actions: list[np.ndarray | None] = [None] * r

    def evaluate(self, x: torch.Tensor, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Augmented Lagrangian (R,) and its gradient (R, n) at ``x``.  For the ``rows`` that asked
        for this evaluation it counts one and keeps their best iterate (least violation beyond the
        tolerance, then the largest objective); the others ride along, so that each restart's
        course is the one it would take alone."""
        with torch.inference_mode(False):  # autograd here only: the callers run in inference mode
            z = x.clone().reshape(self.shape).requires_grad_(True)
            t = self.problem.terms(z)
            loss = augmented_lagrangian(t, self.multipliers, self.penalty)
            loss.sum().backward()  # the rows are independent: each gets its own gradient
        grad = torch.nan_to_num(z.grad.reshape(len(self.restarts), -1), nan=0.0, posinf=0.0, neginf=0.0)
        with torch.inference_mode():
            f = t.objective.detach()
            violation = torch.clamp(t.constraints.detach(), min=0.0).amax(-1)
            key = torch.clamp(violation - self.st.tolerance, min=0.0)
            better = rows & torch.isfinite(f) & ((key < self.best_key)
                                                 | ((key == self.best_key) & (f > self.best_objective)))
            for i in torch.nonzero(better).flatten().tolist():
                self.best_actions[i] = t.actions[i].detach().numpy().copy()
            self.best_key = torch.where(better, key, self.best_key)
            self.best_objective = torch.where(better, f, self.best_objective)
            self.best_violation = torch.where(better, violation, self.best_violation)
            counted = rows & (self.evaluations < self.st.iterations)
            self.evaluations += rows.long()
        if self.bar is not None:
            self.bar.update(int(counted.sum()))
            self.bar.set_postfix(restarts=len(self.restarts), it=int(self.evaluations.max()),
                                 best=f"{float(self.best_objective.max()):.3f}", refresh=False)
        return loss.detach(), grad

    def value(self, x: torch.Tensor) -> torch.Tensor:
        """The augmented Lagrangian without its gradient at ``x`` (B, n), the batch's rows repeated
        over the leading blocks of ``x`` (line-search trials)."""
        reps = x.shape[0] // len(self.restarts)
        with torch.inference_mode():
            t = self.problem.terms(x.reshape(reps * self.shape[0], *self.shape[1:]))
            return augmented_lagrangian(t, self.multipliers.repeat(reps, 1), self.penalty.repeat(reps))

    def line_search(self, x: torch.Tensor, f: torch.Tensor, d: torch.Tensor, gd: torch.Tensor, t0: torch.Tensor,
                    rows: torch.Tensor) -> torch.Tensor:
        """Per row, the largest step of ``t0 * (1, 1/2, 1/4, ...)`` along ``d`` that satisfies Armijo's
        condition (0 when none of :data:`_MAX_BACKTRACKS` does): the first trial of every row in one
        batched evaluation (it passes for most rows), then, if a row is still pending, the next three
        in one, then halving, one batched evaluation per halving."""
        chosen = torch.zeros_like(t0)
        pending = rows.clone()
        steps = t0.clone()
        for group in _FIRST_TRIALS:
            if not bool(pending.any()):
                return chosen
            factors = torch.tensor(group, dtype=torch.float64)
            trials = factors[:, None] * steps[None]  # (k, R)
            values = self.value((x[None] + trials[..., None] * d[None]).reshape(-1, x.shape[-1])).reshape(
                len(factors), -1
            )
            ok = pending[None] & torch.isfinite(values) & (values <= f[None] + _ARMIJO * trials * gd[None])
            first = torch.argmax(ok.to(torch.int8), dim=0)  # the largest passing step
            found = ok.any(0)
            chosen = torch.where(found, trials.gather(0, first[None])[0], chosen)
            pending &= ~found
        steps = steps * 0.5**_FIRST_COUNT
        for _ in range(_MAX_BACKTRACKS - _FIRST_COUNT):
            if not bool(pending.any()):
                break
            value = self.value(x + steps[:, None] * d)
            ok = pending & torch.isfinite(value) & (value <= f + _ARMIJO * steps * gd)
            chosen = torch.where(ok, steps, chosen)
            pending &= ~ok
            steps = steps * 0.5
        return chosen

    @torch.inference_mode()  # no autograd but in evaluate(): less bookkeeping per torch call
    def lbfgs(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Up to ``inner_steps`` L-BFGS iterations of every active row on the current Lagrangian,
        each with its own Armijo line search (:meth:`line_search`) and one gradient evaluation at
        the accepted point; returns the new ``x`` and each row's number of iterations."""
        st = self.st
        f, g = self.evaluate(x, self.active & (self.evaluations < st.iterations))
        history: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
        running = self.active.clone()
        steps = torch.zeros(len(self.restarts), dtype=torch.long)
        for it in range(st.inner_steps):
            running &= self.evaluations < st.iterations
            if not bool(running.any()):
                break
            d = _two_loop(g, history)
            gd = (g * d).sum(-1)
            uphill = gd >= 0
            d = torch.where(uphill[:, None], -g, d)
            gd = torch.where(uphill, -(g * g).sum(-1), gd)
            # the first step of a run is scaled like torch's L-BFGS: min(1, 1/|g|_1)
            t = torch.clamp(1.0 / g.abs().sum(-1).clamp(min=1e-300), max=1.0) if it == 0 else torch.ones_like(f)
            t = self.line_search(x, f, d, gd, t, running)
            stepped = running & (t > 0)
            x_new = torch.where(stepped[:, None], x + t[:, None] * d, x)
            f_try, g_try = self.evaluate(x_new, stepped)
            f_new, g_new = torch.where(stepped, f_try, f), torch.where(stepped[:, None], g_try, g)
            moved = stepped & running
            s, y = x_new - x, g_new - g
            sy = (s * y).sum(-1)
            keep = moved & (sy > 1e-10)
            if bool(keep.any()):
                history.append(
                    (
                        torch.where(keep[:, None], s, 0.0),
                        torch.where(keep[:, None], y, 0.0),
                        torch.where(keep, 1.0 / torch.where(keep, sy, 1.0), 0.0),
                    )
                )
                del history[: max(0, len(history) - st.history)]
            converged = (g_new.abs().amax(-1) <= 1e-9) | ((f_new - f).abs() <= 1e-12) | ~moved
            steps += running.long()
            x, f, g = x_new, f_new, g_new
            running &= ~converged
        return x, steps


#: Armijo constant and the most halvings of one line search.
_ARMIJO = 1e-4
_MAX_BACKTRACKS = 30
#: the first trial steps (factors of t0, halving), grouped by the batched evaluation they share
_FIRST_TRIALS = ((1.0,), (0.5, 0.25, 0.125))
_FIRST_COUNT = sum(map(len, _FIRST_TRIALS))


def optimize_restarts(problem: PlanProblem, restarts: list[int], seed: int, bar: Any = None) -> list[RestartResult]:
    """Augmented-Lagrangian L-BFGS from each restart's initial point, all restarts as one batched
    problem (one evaluation of the model computes every restart's Lagrangian and gradient; each has
    its own multipliers, penalty, L-BFGS memory and line search), for at most
    ``settings.iterations`` evaluations each; returns per restart the best iterate that satisfies
    every constraint (within ``settings.tolerance``), else the least violating one."""
    st = problem.settings
    t0 = time.perf_counter()
    batch = _Batch(problem, restarts, seed, bar)
    r = len(restarts)
    x = batch.z0.reshape(r, -1).clone()
    last_violation = torch.full((r,), float("inf"), dtype=torch.float64)
    quiet = torch.zeros(r, dtype=torch.long)
    while bool(batch.active.any()):
        x, steps = batch.lbfgs(x)
        with torch.no_grad():
            g = problem.terms(x.reshape(batch.shape)).constraints
            batch.multipliers = torch.where(
                batch.active[:, None],
                torch.clamp(batch.multipliers + batch.penalty[:, None] * g, min=0.0),
                batch.multipliers,
            )
            violation = torch.clamp(g, min=0.0).amax(-1)
        grow = batch.active & (violation > st.shrink * last_violation) & (violation > st.tolerance)
        batch.penalty = torch.where(
            grow, torch.clamp(batch.penalty * st.penalty_growth, max=st.penalty_max), batch.penalty
        )
        last_violation = torch.where(batch.active, violation, last_violation)
        # converged: feasible and L-BFGS stopped early twice in a row
        quiet = torch.where(
            (steps < st.inner_steps // 2) & (violation <= st.tolerance), quiet + 1, torch.zeros_like(quiet)
        )
        batch.active &= (quiet < 2) & (batch.evaluations < st.iterations)
    if bar is not None:
        bar.update(int(torch.clamp(st.iterations - batch.evaluations, min=0).sum()))  # unused budget of early stops
    wall = (time.perf_counter() - t0) / r
    results = []
    for i, k in enumerate(restarts):
        y = batch.best_actions[i]
        if y is None:  # every evaluation was NaN: report the start, evaluate_plan will say why
            with torch.no_grad():
                y = problem.actions(problem.initial_point(k, seed)).numpy()
        results.append(
            RestartResult(
                restart=k,
                actions=y,
                objective=float(batch.best_objective[i]),
                max_violation=float(batch.best_violation[i]),
                evaluations=int(batch.evaluations[i]),
                wall_s=wall,
            )
        )
    return results
