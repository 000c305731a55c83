"""TD3 (Fujimoto et al. 2018; SPEC §7): deterministic tanh actor 2x256, twin critics 2x256.

- critics: ``1/2 sum_i E[(Q_i(s,a) - y)^2]``, ``y = r + gamma (1 - terminated) min_i Qbar_i(s', a')``
  with target policy smoothing ``a' = clip(mubar(s') + clip(N(0, 0.2^2), -0.5, 0.5), -1, 1)``;
- actor, every ``policy_delay`` (= 2) critic steps: ``-E[Q_1(s, mu(s))]`` (critic weights constant);
  the target actor and critics are Polyak-averaged after each actor step;
- exploration: ``clip(mu(s) + N(0, 0.1^2), -1, 1)`` in the normalized box.

DDPG (:mod:`uavma.agents.ddpg`) is the same update with one critic, no target smoothing and an
actor step every critic step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np
import torch

from uavma.agents.base import (
    Agent,
    Batch,
    OffPolicyHP,
    check_hp_value,
    fit_critic,
    make_adam,
    numpy_policy,
    soft_update,
    to_tensor,
)
from uavma.agents.networks import Critic, DeterministicActor

__all__ = ["TD3", "TD3HP"]


@dataclass(frozen=True)
class TD3HP(OffPolicyHP):
    actor_hidden: tuple[int, ...] = (256, 256)
    n_critics: int = 2
    policy_delay: int = 2  # critic steps per actor step
    target_noise: float = 0.2  # std of the target policy smoothing noise
    noise_clip: float = 0.5
    exploration_noise: float = 0.1  # std of the Gaussian noise added when acting

    def __post_init__(self) -> None:
        super().__post_init__()
        check_hp_value(self.n_critics >= 1, "n_critics", "must be an integer >= 1", self.n_critics)
        check_hp_value(self.policy_delay >= 1, "policy_delay", "must be an integer >= 1", self.policy_delay)
        check_hp_value(self.target_noise >= 0, "target_noise", "must be >= 0", self.target_noise)
        check_hp_value(self.noise_clip >= 0, "noise_clip", "must be >= 0", self.noise_clip)
        check_hp_value(self.exploration_noise >= 0, "exploration_noise", "must be >= 0", self.exploration_noise)


class TD3(Agent):
    name = "td3"
    HP = TD3HP
    stat_names = ("critic_loss", "actor_loss", "q_mean")

    def __init__(self, obs_dim: int, act_dim: int, hp: TD3HP | Mapping[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(obs_dim, act_dim, hp, seed)
        hp, g = self.hp, self.generator
        self.actor = DeterministicActor(obs_dim, act_dim, hp.actor_hidden, g)
        self.actor_target = DeterministicActor(obs_dim, act_dim, hp.actor_hidden, g)
        self.critic = Critic(obs_dim, act_dim, hp.n_critics, hp.critic_hidden, g)
        self.critic_target = Critic(obs_dim, act_dim, hp.n_critics, hp.critic_hidden, g)
        for target, source in ((self.actor_target, self.actor), (self.critic_target, self.critic)):
            target.load_state_dict(source.state_dict())
            target.requires_grad_(False)
        self.actor_opt = make_adam(self.actor.parameters(), hp.lr)
        self.critic_opt = make_adam(self.critic.parameters(), hp.lr)
        self.updates = 0

    @torch.inference_mode()
    def act(self, obs: np.ndarray) -> np.ndarray:
        action = self.actor(to_tensor(obs))[0]
        if self.hp.exploration_noise > 0:
            action = (action + self.hp.exploration_noise * torch.randn(action.shape,
                                                                       generator=self.generator)).clamp_(-1.0, 1.0)
        return action.numpy()

    def policy(self) -> Callable[[np.ndarray], np.ndarray]:
        return numpy_policy(self.actor)

    def update(self, batch: Batch) -> None:
        obs, act, reward, next_obs, terminated = batch
        hp = self.hp
        with torch.no_grad():
            next_act = self.actor_target(next_obs)
            if hp.target_noise > 0:
                noise = torch.randn(next_act.shape, generator=self.generator) * hp.target_noise
                next_act = (next_act + noise.clamp_(-hp.noise_clip, hp.noise_clip)).clamp_(-1.0, 1.0)
            target = reward + hp.gamma * (1.0 - terminated) * self.critic_target(next_obs, next_act).min(0).values
        fit_critic(self, obs, act, target)

        self.updates += 1
        if self.updates % hp.policy_delay == 0:
            actor_loss = -self.critic(obs, self.actor(obs), detach=True)[0].mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            soft_update(self.critic_target, self.critic, hp.tau)
            soft_update(self.actor_target, self.actor, hp.tau)
            self.log.add("actor_loss", actor_loss)

    def modules(self) -> dict[str, torch.nn.Module]:
        return {"actor": self.actor, "actor_target": self.actor_target, "critic": self.critic,
                "critic_target": self.critic_target}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_opt, "critic": self.critic_opt}

    def actor_module(self) -> torch.nn.Module:
        return self.actor

    def extra_state(self) -> dict[str, Any]:
        return {"updates": self.updates}

    def load_extra_state(self, state: Mapping[str, Any]) -> None:
        self.updates = int(state["updates"])
