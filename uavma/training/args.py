"""What defines a training run (as CleanRL's ``Args``): one frozen, typed record, validated once,
saved in ``run.json`` and checked against it on resume."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping

from uavma.algorithms import ALGORITHMS
from uavma.env import ENV_ID
from uavma.layers.projection import check_variant
from uavma.training.rundir import RunError

__all__ = ["TrainArgs", "DEFAULT_EPISODES", "DEFAULT_CHECKPOINT_EVERY", "ENV_ID"]

#: SPEC §7: training episodes of a run of the paper's budget.
DEFAULT_EPISODES = 1000
#: Episodes between checkpoints (and between the periodic deterministic evaluations).
DEFAULT_CHECKPOINT_EVERY = 25
#: The fields a resumed run must keep (``episodes`` may grow, ``threads`` and ``checkpoint_every`` change).
_IDENTITY = ("algo", "variant", "env_id", "seed")


@dataclass(frozen=True)
class TrainArgs:
    """One training run: agent, environment variant, length, seed, torch threads and checkpoints.
    The config and the hyperparameters travel beside it (they have their own files and types)."""

    algo: str
    variant: str = "full"
    episodes: int = DEFAULT_EPISODES
    seed: int = 0
    env_id: str = ENV_ID
    threads: int = 1
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise RunError(f"algo: unknown algorithm {self.algo!r}; allowed: {', '.join(ALGORITHMS)}")
        for name in ("episodes", "checkpoint_every", "threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise RunError(f"{name}: must be an integer >= 1, got {value!r}")
        check_variant(self.variant)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def mismatch(self, meta: Mapping[str, Any], keys: tuple[str, ...] = _IDENTITY) -> tuple[str, Any, Any] | None:
        """Why a run with ``meta`` (its run.json) cannot be resumed with these arguments: the first of
        ``keys`` that differs, as ``(key, stored, given)``; None if none does."""
        for key in keys:
            if meta.get(key) != getattr(self, key):
                return key, meta.get(key), getattr(self, key)
        return None
