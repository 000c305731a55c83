"""The one replay buffer of every agent: a preallocated ring of transitions, sampled uniformly.

One float32 row per transition, ``[obs | act | reward | terminated | next_obs]``, in a NumPy array
that a torch tensor views without copying: adding a transition is a NumPy row write, sampling a
batch is one ``torch.randint`` and one gather.  The array is allocated with ``np.empty``, so the
operating system commits memory only for rows actually written (10^6 rows of the preset are
0.67 GB of address space, 27 MB after a 40,000-step run).

Only ``terminated`` is stored: a transition cut by a time limit (``truncated``) is bootstrapped
like any other, because its next state has a value.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch

from uavma.agents.base import Batch

__all__ = ["ReplayBuffer"]


class ReplayBuffer:
    """Uniform replay of the last ``capacity`` transitions.

    Args:
        obs_dim, act_dim: sizes of an observation and an action.
        capacity: number of transitions kept (oldest overwritten first).
        seed: seed of the buffer's own sampling generator.
    """

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, seed: int = 0) -> None:
        if capacity < 1:
            raise ValueError(f"capacity: must be >= 1, got {capacity}")
        self.obs_dim, self.act_dim, self.capacity = obs_dim, act_dim, capacity
        self.width = 2 * obs_dim + act_dim + 2
        self._data = np.empty((capacity, self.width), dtype=np.float32)
        self._tensor = torch.from_numpy(self._data)
        o, a = obs_dim, act_dim
        self._cols = (slice(0, o), slice(o, o + a), o + a, o + a + 1, slice(o + a + 2, self.width))
        self.pos = 0  # next row to write
        self.size = 0
        self.generator = torch.Generator().manual_seed(int(np.random.SeedSequence([seed, 2]).generate_state(1)[0]))

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, act: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool) -> None:
        row = self._data[self.pos]
        c_obs, c_act, c_rew, c_term, c_next = self._cols
        row[c_obs] = obs
        row[c_act] = act
        row[c_rew] = reward
        row[c_term] = float(terminated)
        row[c_next] = next_obs
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement: (obs, act, reward, next_obs, terminated)."""
        if self.size == 0:
            raise RuntimeError("sample() from an empty replay buffer")
        index = torch.randint(self.size, (batch_size,), generator=self.generator)
        rows = self._tensor.index_select(0, index)
        c_obs, c_act, c_rew, c_term, c_next = self._cols
        return rows[:, c_obs], rows[:, c_act], rows[:, c_rew], rows[:, c_next], rows[:, c_term]

    # -- persistence ----------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The stored transitions (only the filled rows), the ring position and the sampler state."""
        return {
            "rows": torch.from_numpy(self._data[: self.size].copy()),
            "pos": self.pos,
            "size": self.size,
            "capacity": self.capacity,
            "generator": self.generator.get_state(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        rows = state["rows"]
        if state["capacity"] != self.capacity or rows.shape[1:] != (self.width,) or rows.shape[0] != state["size"]:
            raise ValueError(
                f"replay buffer: checkpoint holds {tuple(rows.shape)} rows of capacity {state['capacity']}, "
                f"this buffer has width {self.width} and capacity {self.capacity}"
            )
        self._data[: state["size"]] = rows.numpy()
        self.pos, self.size = int(state["pos"]), int(state["size"])
        self.generator.set_state(state["generator"])
