"""The shared replay buffer: storage, ring overwrite, uniform sampling, persistence."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import stats

from uavma.agents.buffer import ReplayBuffer


def _transition(i: int, obs_dim: int = 3, act_dim: int = 2) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]:
    """Transition i is recognisable from every field: obs = i, act = -i, reward = 10 i, next = i + 0.5."""
    return (
        np.full(obs_dim, i, np.float32),
        np.full(act_dim, -i, np.float32),
        10.0 * i,
        np.full(obs_dim, i + 0.5, np.float32),
        i % 3 == 0,
    )


def test_sampled_rows_are_stored_transitions_with_consistent_fields() -> None:
    buf = ReplayBuffer(3, 2, capacity=100, seed=0)
    for i in range(50):
        buf.add(*_transition(i))
    obs, act, rew, next_obs, term = buf.sample(500)
    assert (
        obs.shape == (500, 3)
        and act.shape == (500, 2)
        and rew.shape == (500,)
        and next_obs.shape == (500, 3)
        and term.shape == (500,)
    )
    i = obs[:, 0]
    assert torch.equal(obs, i[:, None].expand(-1, 3))
    assert torch.equal(act, -i[:, None].expand(-1, 2))
    assert torch.equal(rew, 10 * i)
    assert torch.equal(next_obs, (i + 0.5)[:, None].expand(-1, 3))
    assert torch.equal(term, (i.long() % 3 == 0).float())
    assert set(i.long().tolist()) <= set(range(50))


def test_ring_overwrites_the_oldest_transitions() -> None:
    buf = ReplayBuffer(3, 2, capacity=5, seed=0)
    for i in range(8):
        buf.add(*_transition(i))
    assert len(buf) == 5 and buf.pos == 3
    seen = set(buf.sample(2000)[0][:, 0].long().tolist())
    assert seen == {3, 4, 5, 6, 7}


def test_sampling_is_uniform() -> None:
    buf = ReplayBuffer(3, 2, capacity=10, seed=1)
    for i in range(10):
        buf.add(*_transition(i))
    idx = buf.sample(50_000)[0][:, 0].long().numpy()
    assert stats.chisquare(np.bincount(idx, minlength=10)).pvalue > 1e-3


def test_state_dict_round_trip_continues_the_same_sample_sequence() -> None:
    a = ReplayBuffer(3, 2, capacity=7, seed=2)
    for i in range(9):
        a.add(*_transition(i))
    a.sample(10)
    state = a.state_dict()
    b = ReplayBuffer(3, 2, capacity=7, seed=99)
    b.load_state_dict(state)
    assert (b.pos, b.size) == (a.pos, a.size)
    for _ in range(3):
        for x, y in zip(a.sample(16), b.sample(16), strict=True):
            assert torch.equal(x, y)
    with pytest.raises(ValueError, match="width"):
        ReplayBuffer(4, 2, capacity=7).load_state_dict(state)


def test_empty_buffer_refuses_to_sample() -> None:
    with pytest.raises(RuntimeError, match="empty"):
        ReplayBuffer(3, 2, capacity=4).sample(1)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(3, 2, capacity=0)
