"""Load a trained run's deterministic policy (for ``uavma evaluate`` and the benchmarks)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

import uavma
from uavma.agents import Agent, make_agent
from uavma.model.config import Config
from uavma.training.rundir import CHECKPOINT_FORMAT, POLICY_FORMAT, RunDir, RunError

__all__ = ["load_agent", "load_policy"]


def load_agent(run_dir: str | Path) -> tuple[Agent, dict[str, Any]]:
    """The run's agent with its final actor (``policy.pt``), or the last checkpoint's actor if the
    run has not finished; and the run's metadata (``run.json``)."""
    run = RunDir(run_dir)
    if not run.path.is_dir():
        raise RunError(f"run directory {str(run.path)!r}: not found")
    meta = run.read_meta()
    agent = make_agent(meta["algo"], meta["obs_dim"], meta["act_dim"], meta["hp"], meta["seed"])
    actor = agent.actor_module()
    if run.policy.exists():
        saved = run.load(run.policy, POLICY_FORMAT)
        if actor is not None:
            actor.load_state_dict(saved["actor"])
        meta = {**meta, "policy_from": "policy.pt"}
    elif run.checkpoint.exists():
        agent.load_state_dict(run.load(run.checkpoint, CHECKPOINT_FORMAT)["agent"])
        meta = {**meta, "policy_from": "checkpoints/last.pt"}
    else:
        raise RunError(f"run directory {str(run.path)!r}: neither policy.pt nor checkpoints/last.pt exists yet")
    return agent, meta


def load_policy(run_dir: str | Path) -> tuple[Config, str, Callable[[np.ndarray], np.ndarray]]:
    """``(config, variant, policy)`` of a CovertWPT run: ``policy(obs)`` is the deterministic action
    in ``[-1, 1]^D`` (MoE-SAC: the top-weighted expert's mean; SAC: ``tanh`` of the mean; TD3/DDPG:
    the actor; Random: a uniform draw).  Evaluate it with :func:`uavma.env.rollout.run_episode`."""
    agent, meta = load_agent(run_dir)
    if meta["env_id"] != uavma.ENV_ID:
        raise RunError(f"run directory {str(run_dir)!r} was trained on {meta['env_id']}, not {uavma.ENV_ID}")
    return Config.from_file(RunDir(run_dir).config), meta["variant"], agent.policy()
