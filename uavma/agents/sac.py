"""Soft actor-critic (Haarnoja et al. 2018; paper §V-B; SPEC §7).

Tanh-squashed Gaussian actor 2x256, twin critics 2x256 (one stacked network), automatic
temperature with target entropy ``-D``.  Losses, in the order of :meth:`SAC.update`:

- critics: ``1/2 sum_i E[(Q_i(s,a) - y)^2]``,
  ``y = r + gamma (1 - terminated) (min_i Qbar_i(s',a') - alpha log pi(a'|s'))``, ``a' ~ pi(.|s')``;
- actor: ``E[alpha log pi(a|s) - min_i Q_i(s,a)]``, ``a ~ pi(.|s)`` reparameterized, with the
  critics' weights held constant (no weight gradients are computed for them);
- temperature: ``E[-alpha (log pi(a|s) + target_entropy)]``;
- Polyak update of the target critics with ``tau``.

The actor and the temperature have disjoint parameters and use detached copies of each other's
values, so one backward pass through their summed losses and one Adam step give exactly the two
separate updates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np
import torch

from uavma.agents.base import Agent, Batch, SoftHP, fit_critic, make_adam, numpy_policy, soft_update, to_tensor
from uavma.agents.networks import Critic, GaussianActor

__all__ = ["SAC", "SACHP", "ActorStep"]


class ActorStep(NamedTuple):
    """What an actor loss gives :meth:`SAC.update`."""

    loss: torch.Tensor  # to minimize (with the temperature's)
    reported: torch.Tensor  # logged as actor_loss
    log_prob: torch.Tensor  # log pi(a|s) of the sampled actions (B,), for the temperature and the entropy
    logged: dict[str, torch.Tensor]  # anything else to log


@dataclass(frozen=True)
class SACHP(SoftHP):
    """SAC's hyperparameters; everything it shares with MoE-SAC is inherited from :class:`SoftHP`."""

    actor_hidden: tuple[int, ...] = (256, 256)


class SAC(Agent):
    name = "sac"
    HP = SACHP
    stat_names = ("critic_loss", "actor_loss", "alpha", "entropy", "q_mean")

    def __init__(self, obs_dim: int, act_dim: int, hp: SACHP | Mapping[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__(obs_dim, act_dim, hp, seed)
        hp, g = self.hp, self.generator
        self.actor = self.make_actor()
        self.critic = Critic(obs_dim, act_dim, 2, hp.critic_hidden, g)
        self.critic_target = Critic(obs_dim, act_dim, 2, hp.critic_hidden, g)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(hp.init_alpha), requires_grad=True)
        self.target_entropy = float(-act_dim if hp.target_entropy is None else hp.target_entropy)
        self.critic_opt = make_adam(self.critic.parameters(), hp.lr)
        self.actor_opt = make_adam([*self.actor.parameters(), self.log_alpha], hp.lr)

    def make_actor(self) -> torch.nn.Module:
        return GaussianActor(self.obs_dim, self.act_dim, self.hp.actor_hidden, self.generator)

    # -- acting ---------------------------------------------------------------------------------
    @torch.inference_mode()
    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.actor.sample(to_tensor(obs), self.generator)[0][0].numpy()

    def policy(self) -> Callable[[np.ndarray], np.ndarray]:
        return numpy_policy(self.actor.deterministic)

    def sample_action(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``a ~ pi(.|s)`` (reparameterized) and ``log pi(a|s)``."""
        return self.actor.sample(obs, self.generator)

    # -- learning -------------------------------------------------------------------------------
    def update(self, batch: Batch) -> None:
        """One SAC update: the critics on the soft Bellman residual, then the actor and the
        temperature in one backward pass, then the target critics (the order of the module doc)."""
        obs, act, reward, next_obs, terminated = batch
        alpha = self.log_alpha.detach().exp()
        # critics: y = r + gamma (1 - terminated) (min_i Qbar_i(s', a') - alpha log pi(a'|s'))
        with torch.no_grad():
            next_act, next_log_prob = self.sample_action(next_obs)
            next_q = self.critic_target(next_obs, next_act).min(0).values - alpha * next_log_prob
            target = reward + self.hp.gamma * (1.0 - terminated) * next_q
        q = fit_critic(self, obs, act, target)
        # actor (SAC's loss, or a subclass's) and temperature: disjoint parameters, one Adam step
        actor = self.actor_loss(obs, q.detach(), alpha)
        alpha_loss = -(self.log_alpha.exp() * (actor.log_prob.detach() + self.target_entropy)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        (actor.loss + alpha_loss).backward()
        self.actor_opt.step()
        soft_update(self.critic_target, self.critic, self.hp.tau)
        self.log.add("actor_loss", actor.reported)
        self.log.add("alpha", alpha)
        self.log.add("entropy", -actor.log_prob.detach().mean())
        for name, value in actor.logged.items():
            self.log.add(name, value)

    def actor_loss(self, obs: torch.Tensor, q_data: torch.Tensor, alpha: torch.Tensor) -> ActorStep:
        """SAC's ``E[alpha log pi(a|s) - min_i Q_i(s,a)]``, ``a ~ pi(.|s)`` reparameterized.
        ``q_data``, the critics' ``Q_i(s, a)`` of the batch's own actions ``(2, B)``, is for
        subclasses (MoE-SAC's baseline); SAC does not need it."""
        pi_act, log_prob = self.sample_action(obs)
        q_pi = self.critic(obs, pi_act, detach=True).min(0).values
        loss = (alpha * log_prob - q_pi).mean()
        return ActorStep(loss, loss, log_prob, {})

    # -- persistence ----------------------------------------------------------------------------
    def modules(self) -> dict[str, torch.nn.Module]:
        return {"actor": self.actor, "critic": self.critic, "critic_target": self.critic_target}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_opt, "critic": self.critic_opt}

    def actor_module(self) -> torch.nn.Module:
        return self.actor

    def extra_state(self) -> dict[str, Any]:
        return {"log_alpha": self.log_alpha.detach().clone()}

    def load_extra_state(self, state: Mapping[str, Any]) -> None:
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
