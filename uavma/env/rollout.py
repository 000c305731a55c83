"""One evaluation path for every policy: run an episode, collect the executed plan, check it.

A *policy* is any callable ``obs -> action`` (a trained agent's deterministic actor, the
uniform-random baseline, a replayed plan).  :func:`run_episode` records what the environment
executed, re-evaluates it with :func:`uavma.evaluate_plan` and returns both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from uavma.model.metrics import METRIC_COLUMNS, PlanMetrics, evaluate_plan, plan_objective

__all__ = ["Episode", "run_episode", "plan_episode", "save_episode", "METRIC_COLUMNS"]

Policy = Callable[[np.ndarray], np.ndarray]


@dataclass
class Episode:
    """An executed episode: its SPEC §8 metrics, the executed plan and its re-evaluation."""

    metrics: dict[str, float]
    rewards: np.ndarray  # (T,)
    velocity: np.ndarray  # (T, 2) executed
    w_c: np.ndarray  # (T, N)
    w_e: np.ndarray  # (T, N)
    antenna_x: np.ndarray  # (T, N)
    plan: PlanMetrics

    @property
    def trajectory(self) -> np.ndarray:
        """(T+1, 3) way-points."""
        return self.plan.position

    def plan_arrays(self) -> dict[str, np.ndarray]:
        """The arguments of :func:`uavma.evaluate_plan`, e.g. for ``np.savez``."""
        return {"velocity": self.velocity, "w_c": self.w_c, "w_e": self.w_e, "antenna_x": self.antenna_x}

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.metrics)
        out["objective"] = self.objective
        out["feasible"] = self.plan.feasible
        return out

    objective: float = float("nan")


def run_episode(env: Any, policy: Policy, seed: int | None = None, options: dict[str, Any] | None = None) -> Episode:
    """Run one full episode of a CovertWPT environment (raw or wrapped) with ``policy``;
    ``options`` go to ``reset`` (e.g. ``{"layout": layout}``)."""
    obs, _ = env.reset(seed=seed, options=options)
    infos, rewards = [], []
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    base = env.unwrapped
    velocity = np.array([i["velocity"] for i in infos])
    w_c = np.array([i["w_c"] for i in infos])
    w_e = np.array([i["w_e"] for i in infos])
    antenna_x = np.array([i["antenna_x"] for i in infos])
    config = getattr(base, "episode_config", base.config)  # with this episode's layout
    plan = evaluate_plan(config, velocity, w_c, w_e, antenna_x)
    return Episode(
        metrics=infos[-1]["episode_metrics"],
        rewards=np.asarray(rewards),
        velocity=velocity,
        w_c=w_c,
        w_e=w_e,
        antenna_x=antenna_x,
        plan=plan,
        objective=plan_objective(config, plan),
    )


def plan_episode(config: Any, velocity: Any, w_c: Any, w_e: Any, antenna_x: Any) -> Episode:
    """A whole plan (the arguments of :func:`uavma.evaluate_plan`) as an :class:`Episode`, scored as
    given: its checks and objective by ``evaluate_plan``, each slot's reward by the environment's
    reward model (objective - penalties + shaping, and the arrival bonus at the last slot), for a
    plan that no environment executes (the global Planner's straight line under FT)."""
    from uavma.model.metrics import EpisodeTotals
    from uavma.model.reward import RewardModel

    plan = evaluate_plan(config, velocity, w_c, w_e, antenna_x)
    model = RewardModel.from_config(config)
    distance = np.hypot(*(plan.position[:, :2] - np.asarray(config.scenario.destination)).T)
    terminal = np.zeros(len(plan.covert_rate))
    terminal[-1] = model.terminal(plan.reached)
    rewards, _ = model.slot_reward(energy=plan.harvested_energy.sum(-1), covert_rate=plan.covert_rate,
                                   propulsion_energy=plan.propulsion_energy, left_area=~plan.in_bounds[1:],
                                   covert_violation=~plan.covert_ok, distance_before=distance[:-1],
                                   distance_after=distance[1:], terminal=terminal)
    metrics = EpisodeTotals.from_plan(plan, float(rewards.sum())).as_dict()
    return Episode(metrics=metrics, rewards=np.asarray(rewards), velocity=np.asarray(velocity, dtype=np.float64),
                   w_c=np.asarray(w_c), w_e=np.asarray(w_e), antenna_x=np.asarray(antenna_x, dtype=np.float64),
                   plan=plan, objective=plan_objective(config, plan))


def save_episode(episode: Episode, out_dir: Any, extra: dict[str, Any] | None = None) -> None:
    """Write ``metrics.json``, ``trajectory.csv`` and ``plan.npz`` (the arguments of
    ``evaluate_plan``) into ``out_dir``, each atomically."""
    import csv
    import io
    from pathlib import Path

    from uavma._io import atomic_path, atomic_write_json, atomic_write_text

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = episode.summary()
    summary.update(episode.plan.summary())
    if extra:
        summary.update(extra)
    atomic_write_json(out / "metrics.json", summary)
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["t", "x_m", "y_m", "z_m"])
    for t, (x, y, z) in enumerate(episode.trajectory):
        writer.writerow([t, f"{x:.6f}", f"{y:.6f}", f"{z:.6f}"])
    atomic_write_text(out / "trajectory.csv", buf.getvalue())
    with atomic_path(out / "plan.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **episode.plan_arrays())
