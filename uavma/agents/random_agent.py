"""The paper's Random baseline as an agent: uniform actions in ``[-1, 1]^D``, no learning.

It runs through the same training loop as the learning agents, so its per-episode CSV is
directly comparable (SPEC §8, Fig. "training").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import torch

from uavma.agents.base import Agent

__all__ = ["RandomAgent", "RandomHP"]


@dataclass(frozen=True)
class RandomHP:
    """No hyperparameters."""


class RandomAgent(Agent):
    name = "random"
    HP = RandomHP
    learns = False

    def act(self, obs: np.ndarray) -> np.ndarray:
        return (2.0 * torch.rand(self.act_dim, generator=self.generator) - 1.0).numpy()

    def policy(self) -> Callable[[np.ndarray], np.ndarray]:
        """The Random baseline has no deterministic policy: evaluation draws uniform actions too."""
        return self.act

    def update(self, batch: Any) -> None:  # pragma: no cover - never called (learns = False)
        raise RuntimeError("the random agent does not learn")
