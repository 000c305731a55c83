"""Training of every agent through one loop, one logger, one checkpoint format (SPEC §7–§8).

- :func:`train` — train (or resume) a run into a directory;
- :func:`run_status` — ``"missing"``, ``"running"`` or ``"finished"``;
- :func:`load_policy` — ``(config, variant, deterministic policy)`` of a CovertWPT run, evaluated
  through :func:`uavma.env.rollout.run_episode`;
- :func:`load_agent` — the agent and metadata of any run.
"""

from __future__ import annotations

from uavma.training.args import TrainArgs
from uavma.training.logger import LOOP_COLUMNS
from uavma.training.loop import DEFAULT_CHECKPOINT_EVERY, DEFAULT_EPISODES, make_training_env, train
from uavma.training.policy import load_agent, load_policy
from uavma.training.rundir import RunDir, RunError, run_status

__all__ = [
    "train",
    "TrainArgs",
    "run_status",
    "load_policy",
    "load_agent",
    "make_training_env",
    "RunDir",
    "RunError",
    "LOOP_COLUMNS",
    "DEFAULT_EPISODES",
    "DEFAULT_CHECKPOINT_EVERY",
]
