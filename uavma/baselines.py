"""The paper's ``Random`` baseline: uniform actions in the normalized box of the ``full`` variant."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

__all__ = ["RandomPolicy"]


class RandomPolicy:
    """Uniform-random policy over a Box action space; ``policy(obs) -> action``.

    Every action is feasible after the environment's projection, so this is the paper's
    "randomly selected within the feasible physical space".
    """

    def __init__(self, action_space: spaces.Box, seed: int | None = None) -> None:
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        low, high = self.action_space.low, self.action_space.high
        return self.rng.uniform(low, high).astype(self.action_space.dtype)
