"""What every agent shares: the hyperparameters of the off-policy loop, the agent interface, a
cheap statistics log and the soft target update.

An agent is its networks plus its losses (SPEC §7).  The replay buffer, the training loop, the
evaluation path and the logger live elsewhere and are the same for every agent.

Hyperparameters are frozen dataclasses.  Fields shared by several agents are declared once, in
the class they inherit from (:class:`OffPolicyHP` for all of them, :class:`SoftHP` for SAC and
MoE-SAC), so the defaults of SAC and MoE-SAC cannot drift apart.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, Callable, ClassVar, Mapping, Sequence

import numpy as np
import torch
from torch import Tensor

from uavma.errors import ConfigError

__all__ = ["OffPolicyHP", "SoftHP", "Agent", "Batch", "StatsLog", "soft_update", "coerce_hp"]


def check_hp_value(ok: bool, key: str, rule: str, value: Any) -> None:
    if not ok:
        raise ConfigError(f"hp.{key}: {rule}, got {value!r}")


@dataclass(frozen=True)
class OffPolicyHP:
    """Defaults of SPEC §7 that every learning agent uses."""

    gamma: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    buffer_size: int = 1_000_000
    learning_starts: int = 1000  # uniform-random warm-up steps before the first gradient step
    lr: float = 3e-4  # every network (and the SAC temperature)
    critic_hidden: tuple[int, ...] = (256, 256)

    def __post_init__(self) -> None:
        check_hp_value(0.0 < self.gamma <= 1.0, "gamma", "must be in (0, 1]", self.gamma)
        check_hp_value(0.0 < self.tau <= 1.0, "tau", "must be in (0, 1]", self.tau)
        check_hp_value(self.batch_size >= 1, "batch_size", "must be an integer >= 1", self.batch_size)
        check_hp_value(self.buffer_size >= 1, "buffer_size", "must be an integer >= 1", self.buffer_size)
        check_hp_value(self.learning_starts >= 1, "learning_starts",
                       "must be an integer >= 1 (the buffer must hold a transition)", self.learning_starts)
        check_hp_value(self.lr > 0, "lr", "must be > 0", self.lr)
        check_hp_value(len(self.critic_hidden) >= 1 and all(h >= 1 for h in self.critic_hidden), "critic_hidden",
                       "must be a non-empty list of layer widths >= 1", self.critic_hidden)


@dataclass(frozen=True)
class SoftHP(OffPolicyHP):
    """What SAC and MoE-SAC share: automatic entropy temperature (SPEC §7)."""

    init_alpha: float = 1.0
    target_entropy: float | None = None  # None: -D, D the action dimension

    def __post_init__(self) -> None:
        super().__post_init__()
        check_hp_value(self.init_alpha > 0, "init_alpha", "must be > 0", self.init_alpha)


def coerce_hp(cls: type, hp: Any) -> Any:
    """``None`` -> the defaults; a mapping -> the defaults with those fields replaced (unknown
    names rejected, lists turned into tuples); an instance of ``cls`` -> itself."""
    if hp is None:
        return cls()
    if isinstance(hp, cls):
        return hp
    if not isinstance(hp, Mapping):
        raise ConfigError(f"hp: expected a {cls.__name__} or a mapping of its fields, got {type(hp).__name__}")
    known = {f.name: f for f in fields(cls)}
    values: dict[str, Any] = {}
    for key, value in hp.items():
        if key not in known:
            raise ConfigError(f"hp.{key}: unknown hyperparameter of {cls.__name__}; allowed: {', '.join(known)}")
        kind = str(known[key].type)
        if kind.startswith("tuple"):
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise ConfigError(f"hp.{key}: expected a list of integers, got {value!r}")
            value = tuple(value)
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
                raise ConfigError(f"hp.{key}: expected a list of integers, got {list(value)!r}")
        elif kind == "bool":
            if not isinstance(value, bool):
                raise ConfigError(f"hp.{key}: expected true or false, got {value!r}")
        elif kind == "int":
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
                raise ConfigError(f"hp.{key}: expected an integer, got {value!r}")
            value = int(value)
        elif kind.startswith("float") and not (value is None and "None" in kind):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"hp.{key}: expected a finite number, got {value!r}")
            value = float(value)
        values[key] = value
    return cls(**values)


Batch = tuple[Tensor, Tensor, Tensor, Tensor, Tensor]  # obs, act, reward, next_obs, terminated (float)


class StatsLog:
    """Per-update scalars (0-d tensors), averaged when popped; costs a list append per value."""

    def __init__(self) -> None:
        self._values: dict[str, list[Tensor]] = {}

    def add(self, name: str, value: Tensor) -> None:
        self._values.setdefault(name, []).append(value.detach())

    def pop(self, names: Sequence[str]) -> dict[str, float]:
        out = {}
        for name in names:
            values = self._values.get(name)
            out[name] = torch.stack(values).mean(0).tolist() if values else math.nan
        self._values = {}
        return out


@torch.no_grad()
def soft_update(target: torch.nn.Module, source: torch.nn.Module, tau: float) -> None:
    """Polyak averaging ``target <- (1 - tau) target + tau source``, one fused call."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


class Agent:
    """Interface of an agent; see :mod:`uavma.agents.sac` for a complete one.

    ``act`` maps one observation to an action in ``[-1, 1]^D``; ``update`` does one gradient step
    on a batch from the shared replay buffer; ``pop_stats`` returns the means of the logged
    scalars since the last call (one CSV row per episode).
    """

    name: ClassVar[str]
    HP: ClassVar[type]
    learns: ClassVar[bool] = True
    #: scalar columns of the per-episode CSV this agent fills (after the loop's own)
    stat_names: tuple[str, ...] = ()

    def __init__(self, obs_dim: int, act_dim: int, hp: Any = None, seed: int = 0) -> None:
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.hp = coerce_hp(self.HP, hp)
        self.seed = seed
        self.generator = torch.Generator().manual_seed(int(np.random.SeedSequence([seed, 1]).generate_state(1)[0]))
        self.log = StatsLog()

    # -- acting ---------------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        """An exploratory action for one observation, float32 in [-1, 1]^D."""
        raise NotImplementedError

    def policy(self) -> Callable[[np.ndarray], np.ndarray]:
        """The deterministic policy ``obs -> action`` (evaluation)."""
        raise NotImplementedError

    # -- learning -------------------------------------------------------------------------------
    def update(self, batch: Batch) -> None:
        raise NotImplementedError

    def pop_stats(self) -> dict[str, float]:
        return self.log.pop(self.stat_names)

    # -- persistence ----------------------------------------------------------------------------
    def modules(self) -> dict[str, torch.nn.Module]:
        """Every network, by name (saved in checkpoints)."""
        return {}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {}

    def actor_module(self) -> torch.nn.Module | None:
        """The network the deterministic policy needs (saved as ``policy.pt``)."""
        return None

    def extra_state(self) -> dict[str, Any]:
        """Tensors and plain values besides networks and optimizers (e.g. the SAC temperature)."""
        return {}

    def load_extra_state(self, state: Mapping[str, Any]) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue training bit-identically (with the buffer and loop state)."""
        return {
            "modules": {k: m.state_dict() for k, m in self.modules().items()},
            "optimizers": {k: o.state_dict() for k, o in self.optimizers().items()},
            "generator": self.generator.get_state(),
            "extra": self.extra_state(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        for key, module in self.modules().items():
            module.load_state_dict(state["modules"][key])
        for key, opt in self.optimizers().items():
            opt.load_state_dict(state["optimizers"][key])
        self.generator.set_state(state["generator"])
        self.load_extra_state(state["extra"])

    def hp_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self.hp).items()}


def fit_critic(agent: "Agent", obs: Tensor, act: Tensor, target: Tensor) -> Tensor:
    """One Adam step of ``agent.critic`` on ``1/2 sum_i E[(Q_i(s, a) - y)^2]``; returns ``Q_i(s, a)``
    ``(n_critics, B)``.

    The regression every agent's critic update shares (SAC, MoE-SAC, TD3, DDPG differ only in the target ``y``).
    """
    q = agent.critic(obs, act)
    critic_loss = 0.5 * (q - target).square().mean(1).sum()
    agent.critic_opt.zero_grad(set_to_none=True)
    critic_loss.backward()
    agent.critic_opt.step()
    agent.log.add("critic_loss", critic_loss)
    agent.log.add("q_mean", q.mean())
    return q


def make_adam(params: Sequence[Any], lr: float) -> torch.optim.Adam:
    """Adam with the fused CPU kernel (the fastest of torch's three implementations here)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def to_tensor(obs: np.ndarray) -> Tensor:
    return torch.from_numpy(np.asarray(obs, dtype=np.float32)).unsqueeze(0)


def numpy_policy(fn: Callable[[Tensor], Tensor]) -> Callable[[np.ndarray], np.ndarray]:
    """Wrap a batched deterministic actor as ``obs (np) -> action (np float32)``."""

    @torch.inference_mode()
    def policy(obs: np.ndarray) -> np.ndarray:
        return fn(to_tensor(obs))[0].numpy()

    return policy
