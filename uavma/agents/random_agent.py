"""The paper's Random baseline: uniform actions in the normalized box, no learning.

:class:`RandomPolicy` is the one uniform sampler: the evaluation of the Random baseline, the
training loop's warm-up and :class:`RandomAgent` (the baseline run through the same training loop
as the learning agents, so its per-episode CSV is directly comparable, SPEC §8) all draw from it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np
from gymnasium import spaces

from uavma.agents.base import Agent

__all__ = ["RandomPolicy", "RandomAgent", "RandomHP"]


class RandomPolicy:
    """Uniform actions over a Box (or ``[-1, 1]^dim``); ``policy(obs) -> action``.

    Every action in the box is feasible after the environment's projection, so this is the paper's
    "randomly selected within the feasible physical space".  ``rng`` may pass a generator to draw
    from instead of one seeded by ``seed``.
    """

    def __init__(self, space: spaces.Box | int, seed: int | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.action_space = (
            space if isinstance(space, spaces.Box) else spaces.Box(-1.0, 1.0, shape=(int(space),), dtype=np.float32)
        )
        self.rng = rng if rng is not None else np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray | None = None) -> np.ndarray:
        low, high = self.action_space.low, self.action_space.high
        return self.rng.uniform(low, high).astype(self.action_space.dtype)


@dataclass(frozen=True)
class RandomHP:
    """No hyperparameters."""


class RandomAgent(Agent):
    name = "random"
    HP = RandomHP
    learns = False

    def __init__(self, obs_dim: int, act_dim: int, hp: Any = None, seed: int = 0) -> None:
        super().__init__(obs_dim, act_dim, hp, seed)
        self.sampler = RandomPolicy(act_dim, rng=np.random.default_rng(np.random.SeedSequence([seed, 7])))

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.sampler(obs)

    def policy(self) -> Callable[[np.ndarray], np.ndarray]:
        """The Random baseline has no deterministic policy: evaluation draws uniform actions too."""
        return self.act

    def update(self, batch: Any) -> None:  # pragma: no cover - never called (learns = False)
        raise RuntimeError("the random agent does not learn")

    def extra_state(self) -> dict[str, Any]:
        return {"sampler": json.dumps(self.sampler.rng.bit_generator.state)}

    def load_extra_state(self, state: Mapping[str, Any]) -> None:
        self.sampler.rng.bit_generator.state = json.loads(state["sampler"])
