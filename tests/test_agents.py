"""Agents: SPEC §7 defaults, stacked networks, SAC's log-density, learning on a bandit, persistence."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import distributions as D

from uavma.agents import (
    ALGORITHMS,
    DDPGHP,
    SACHP,
    TD3HP,
    MoESACHP,
    OffPolicyHP,
    ReplayBuffer,
    SoftHP,
    hp_class,
    make_agent,
)
from uavma.agents.networks import Critic, GaussianActor, StackedLinear
from uavma.model.config import ConfigError

pytestmark = pytest.mark.usefixtures("one_thread")


# -- hyperparameters ----------------------------------------------------------------------------
def test_defaults_are_the_spec_values() -> None:
    for cls in (SACHP, MoESACHP, TD3HP, DDPGHP):
        hp = cls()
        assert (hp.gamma, hp.tau, hp.batch_size, hp.buffer_size, hp.lr, hp.critic_hidden, hp.learning_starts) == (
            0.99, 0.005, 256, 1_000_000, 3e-4, (256, 256), 1000)
    assert SACHP().actor_hidden == (256, 256) and SACHP().target_entropy is None
    moe = MoESACHP()
    assert (moe.num_experts, moe.top_k, moe.expert_hidden, moe.aux_coef) == (8, 3, 256, 1.0)
    td3 = TD3HP()
    assert (td3.n_critics, td3.policy_delay, td3.target_noise, td3.noise_clip, td3.exploration_noise,
            td3.actor_hidden) == (2, 2, 0.2, 0.5, 0.1, (256, 256))
    ddpg = DDPGHP()
    assert (ddpg.n_critics, ddpg.policy_delay, ddpg.target_noise, ddpg.exploration_noise) == (1, 1, 0.0, 0.1)
    assert make_agent("sac", 5, 3).target_entropy == -3.0


def test_sac_and_moe_sac_share_their_common_defaults_by_construction() -> None:
    """Every field both have is declared once, in a common base class, never redeclared."""
    shared = {f.name for f in dataclasses.fields(SACHP)} & {f.name for f in dataclasses.fields(MoESACHP)}
    assert shared == {f.name for f in dataclasses.fields(SoftHP)}
    for cls in (SACHP, MoESACHP):
        assert not shared & set(cls.__dict__.get("__annotations__", {})), cls
    assert not {f.name for f in dataclasses.fields(OffPolicyHP)} & set(SoftHP.__dict__.get("__annotations__", {}))


def test_bad_hyperparameters_name_the_field() -> None:
    with pytest.raises(ConfigError, match="hp.top_k: must be in"):
        make_agent("moe-sac", 4, 2, hp={"top_k": 9})
    with pytest.raises(ConfigError, match="hp.bogus: unknown hyperparameter"):
        make_agent("sac", 4, 2, hp={"bogus": 1})
    with pytest.raises(ConfigError, match="hp.gamma: must be in"):
        make_agent("td3", 4, 2, hp={"gamma": 1.5})
    with pytest.raises(ConfigError, match="hp.critic_hidden: expected a list of integers"):
        make_agent("ddpg", 4, 2, hp={"critic_hidden": "256"})
    with pytest.raises(ConfigError, match="algo: unknown algorithm"):
        make_agent("ppo", 4, 2)
    assert hp_class("moe-sac") is MoESACHP
    assert make_agent("sac", 4, 2, hp={"critic_hidden": [32, 16]}).hp.critic_hidden == (32, 16)


# -- networks -----------------------------------------------------------------------------------
def test_stacked_critic_equals_independent_mlps() -> None:
    critic = Critic(5, 2, n=3, hidden=(7, 6), generator=torch.Generator().manual_seed(0))
    obs, act = torch.randn(11, 5), torch.randn(11, 2)
    out = critic(obs, act)
    assert out.shape == (3, 11)
    x = torch.cat([obs, act], 1)
    for i in range(3):
        h = x
        for j, layer in enumerate(critic.net.layers):
            h = F.linear(h, layer.weight[i].T, layer.bias[i, 0])
            h = h.relu() if j < 2 else h
        torch.testing.assert_close(out[i], h[:, 0])


def test_detached_layer_passes_input_gradients_but_no_weight_gradients() -> None:
    layer = StackedLinear(2, 3, 4, torch.Generator().manual_seed(0))
    x = torch.randn(5, 3, requires_grad=True)
    layer(x, detach=True).sum().backward()
    assert layer.weight.grad is None and layer.bias.grad is None
    torch.testing.assert_close(x.grad, layer.weight.sum((0, 2)).expand(5, 3).detach())


def test_sac_log_prob_equals_torch_distributions() -> None:
    actor = GaussianActor(4, 3, (16, 16), torch.Generator().manual_seed(1))
    obs = torch.randn(64, 4)
    with torch.no_grad():
        action, log_prob = actor.sample(obs, torch.Generator().manual_seed(2))
        mean, log_std = actor(obs)
    dist = D.TransformedDistribution(D.Independent(D.Normal(mean, log_std.exp()), 1), [D.TanhTransform()])
    torch.testing.assert_close(log_prob, dist.log_prob(action), rtol=1e-4, atol=2e-3)


# -- behaviour ----------------------------------------------------------------------------------
_SMALL = {"critic_hidden": (64, 64), "lr": 1e-3, "batch_size": 128}
# a small initial temperature: the bandit's optimum is then sharp (the entropy bonus would blur it)
_SMALL_ACTOR = {"sac": {"actor_hidden": (64, 64), "init_alpha": 0.05},
                "moe-sac": {"expert_hidden": 32, "init_alpha": 0.05}, "td3": {"actor_hidden": (64, 64)},
                "ddpg": {"actor_hidden": (64, 64)}}


@pytest.mark.parametrize("algo", ["sac", "moe-sac", "td3", "ddpg"])
def test_agent_learns_a_one_step_bandit(algo: str) -> None:
    """Reward -||a - a*||^2, every episode one step long: the deterministic action must approach a*."""
    torch.manual_seed(0)
    obs_dim, act_dim, best = 3, 2, np.array([0.4, -0.5], np.float32)
    agent = make_agent(algo, obs_dim, act_dim, hp={**_SMALL, **_SMALL_ACTOR[algo]}, seed=0)
    buf = ReplayBuffer(obs_dim, act_dim, 10_000, seed=0)
    rng = np.random.default_rng(0)
    obs = np.array([0.1, -0.2, 0.3], np.float32)
    for step in range(1000):
        act = rng.uniform(-1, 1, act_dim).astype(np.float32) if step < 200 else agent.act(obs)
        buf.add(obs, act, -float(np.sum((act - best) ** 2)), obs, True)
        if step >= 200:
            agent.update(buf.sample(128))
    action = agent.policy()(obs)
    assert action.shape == (act_dim,) and action.dtype == np.float32
    assert np.abs(action - best).max() < 0.1, action
    stats = agent.pop_stats()
    assert np.isfinite(stats["critic_loss"]) and np.isfinite(stats["actor_loss"])


@pytest.mark.parametrize("algo", ["sac", "moe-sac", "td3", "ddpg"])
def test_state_dict_restores_training_bit_for_bit(algo: str) -> None:
    hp = {**_SMALL, **_SMALL_ACTOR[algo], "batch_size": 32}
    a = make_agent(algo, 4, 2, hp=hp, seed=3)
    buf = ReplayBuffer(4, 2, 1000, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        buf.add(rng.normal(size=4), rng.uniform(-1, 1, 2), rng.normal(), rng.normal(size=4), bool(rng.random() < 0.1))
    for _ in range(3):
        a.update(buf.sample(32))
    a.act(np.zeros(4, np.float32))
    file = io.BytesIO()  # through the checkpoint's own format (in memory, torch shares optimizer tensors)
    torch.save(a.state_dict(), file)
    file.seek(0)
    b = make_agent(algo, 4, 2, hp=hp, seed=77)
    b.load_state_dict(torch.load(file, weights_only=True))
    batches = [buf.sample(32) for _ in range(4)]
    for batch in batches:
        a.update(batch)
        b.update(batch)
    assert np.array_equal(a.act(np.ones(4, np.float32)), b.act(np.ones(4, np.float32)))
    for name, module in a.modules().items():
        for (k, p), q in zip(module.state_dict().items(), b.modules()[name].state_dict().values(), strict=True):
            assert torch.equal(p, q), (name, k)


def test_td3_updates_its_actor_every_second_step_and_ddpg_every_step() -> None:
    buf = ReplayBuffer(4, 2, 100, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        buf.add(rng.normal(size=4), rng.uniform(-1, 1, 2), 1.0, rng.normal(size=4), False)
    for algo, delay in (("td3", 2), ("ddpg", 1)):
        agent = make_agent(algo, 4, 2, hp={"critic_hidden": (8,), "actor_hidden": (8,)}, seed=0)
        assert agent.critic.n == (2 if algo == "td3" else 1)
        changed = []
        for _ in range(4):
            before = agent.actor.net.layers[0].weight.detach().clone()
            agent.update(buf.sample(16))
            changed.append(not torch.equal(before, agent.actor.net.layers[0].weight))
        assert changed == [(i + 1) % delay == 0 for i in range(4)]


def test_random_agent_is_uniform_and_does_not_learn() -> None:
    agent = make_agent("random", 3, 4, seed=0)
    assert not agent.learns and agent.actor_module() is None
    actions = np.array([agent.act(np.zeros(3)) for _ in range(4000)])
    assert actions.shape == (4000, 4) and actions.min() >= -1 and actions.max() <= 1
    assert np.allclose(actions.mean(0), 0, atol=0.05) and np.allclose(actions.var(0), 1 / 3, atol=0.03)
    assert set(ALGORITHMS) == {"moe-sac", "sac", "td3", "ddpg", "random"}
