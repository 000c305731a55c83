"""Agents of SPEC §7: MoE-SAC, SAC, TD3, DDPG, and the Random baseline.

An agent is its networks plus its losses; the replay buffer (:mod:`uavma.agents.buffer`), the
training loop, evaluation and logging (:mod:`uavma.training`) are shared by all of them.

>>> agent = make_agent("moe-sac", obs_dim=69, act_dim=27, hp={"aux_coef": 0.5}, seed=0)
"""

from __future__ import annotations

from typing import Any, Mapping

from uavma.agents.base import Agent, OffPolicyHP, SoftHP
from uavma.agents.buffer import ReplayBuffer
from uavma.agents.ddpg import DDPG, DDPGHP
from uavma.agents.moe_sac import MoESAC, MoESACHP
from uavma.agents.random_agent import RandomAgent, RandomHP
from uavma.agents.sac import SAC, SACHP
from uavma.agents.td3 import TD3, TD3HP
from uavma.algorithms import ALGORITHMS
from uavma.errors import ConfigError

__all__ = [
    "ALGORITHMS",
    "make_agent",
    "hp_class",
    "Agent",
    "ReplayBuffer",
    "OffPolicyHP",
    "SoftHP",
    "SAC",
    "SACHP",
    "MoESAC",
    "MoESACHP",
    "TD3",
    "TD3HP",
    "DDPG",
    "DDPGHP",
    "RandomAgent",
    "RandomHP",
]

_AGENTS: dict[str, type[Agent]] = {"moe-sac": MoESAC, "sac": SAC, "td3": TD3, "ddpg": DDPG, "random": RandomAgent}
assert tuple(_AGENTS) == ALGORITHMS  # the names the command line lists without importing the agents


def _agent_class(name: str) -> type[Agent]:
    try:
        return _AGENTS[name]
    except KeyError:
        raise ConfigError(f"algo: unknown algorithm {name!r}; allowed: {', '.join(ALGORITHMS)}") from None


def hp_class(name: str) -> type:
    """The hyperparameter dataclass of agent ``name``."""
    return _agent_class(name).HP


def make_agent(name: str, obs_dim: int, act_dim: int, hp: Any | Mapping[str, Any] | None = None,
               seed: int = 0) -> Agent:
    """Build agent ``name`` for ``obs_dim``-dimensional observations and actions in ``[-1, 1]^act_dim``.

    ``hp`` is None (the SPEC §7 defaults), an instance of the agent's dataclass, or a mapping of
    field overrides.  ``seed`` fixes the networks' initialisation and every random draw of the agent.
    """
    return _agent_class(name)(obs_dim, act_dim, hp, seed)
