"""Final-policy evaluation of every method through the one evaluation path (``run_episode``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uavma._procs import torch_threads
from uavma.agents.random_agent import RandomPolicy
from uavma.env import CovertWPTEnv
from uavma.env.rollout import METRIC_COLUMNS, Episode, run_episode, save_episode
from uavma.model.config import Config

__all__ = ["evaluate_run", "evaluate_random", "random_episodes", "run_policy", "RANDOM_EVAL_EPISODES"]

#: Random has no deterministic policy: its "final policy" metrics are the mean over this many episodes.
RANDOM_EVAL_EPISODES = 20


def run_policy(run_dir: str | Path) -> tuple[Config, str, Any]:
    """``(config, variant, policy)`` of any run folder: a trained agent's (:func:`uavma.training.load_policy`)
    or a slot model's program (:func:`uavma.imitation.load_slot_policy`)."""
    from uavma.imitation.slot_model import SLOT_MODEL_ALGO, load_slot_policy
    from uavma.training import RunDir, load_policy

    if RunDir(run_dir).read_meta().get("algo") == SLOT_MODEL_ALGO:
        return load_slot_policy(run_dir)
    return load_policy(run_dir)


def evaluate_run(run_dir: str | Path, out_dir: str | Path | None = None,
                 extra: dict[str, Any] | None = None) -> Episode:
    """Run a trained run's deterministic policy for one episode; save to ``out_dir`` (default RUN_DIR/eval).

    The policy acts with one torch thread, whatever the caller's count (restored afterwards): its
    actions, hence the metrics, would otherwise differ in the last bits between ``uavma evaluate``
    on a many-core machine and a reproduction's one-thread jobs.
    """
    config, variant, policy = run_policy(run_dir)
    env = CovertWPTEnv(config=config, variant=variant)
    with torch_threads(1):
        episode = run_episode(env, policy)
    save_episode(episode, out_dir if out_dir is not None else Path(run_dir) / "eval",
                 {"variant": variant, **(extra or {})})
    return episode


def evaluate_random(
    config: Config, seed: int, out_dir: str | Path, episodes: int = RANDOM_EVAL_EPISODES
) -> dict[str, Any]:
    """Mean metrics of ``episodes`` uniform-random episodes (seeded); the first episode's plan and
    trajectory are saved."""
    env = CovertWPTEnv(config=config, variant="full")
    runs, mean = random_episodes(env, 10_000 + seed, episodes, seed=seed)
    mean["feasible_fraction"] = float(np.mean([r.plan.feasible for r in runs]))
    # METRIC_COLUMNS and objective are the means; plan.npz, trajectory.csv and the plan totals
    # (total_harvested_energy, ...) describe the first of the episodes
    save_episode(runs[0], out_dir, {"policy": "random", "seed": seed, "averaged_over_episodes": episodes, **mean})
    return mean


def random_episodes(env: CovertWPTEnv, policy_seed: int, episodes: int, seed: int | None = None,
                    options: dict[str, Any] | None = None) -> tuple[list[Episode], dict[str, Any]]:
    """``episodes`` uniform-random episodes of ``env`` (one seeded policy; ``seed`` and ``options``
    go to each reset) and their mean metrics (SPEC §8 columns and the objective)."""
    policy = RandomPolicy(env.action_space, seed=policy_seed)
    runs = [run_episode(env, policy, seed=seed, options=options) for _ in range(episodes)]
    mean: dict[str, Any] = {k: float(np.mean([r.metrics[k] for r in runs])) for k in METRIC_COLUMNS}
    mean["objective"] = float(np.mean([r.objective for r in runs]))
    return runs, mean
