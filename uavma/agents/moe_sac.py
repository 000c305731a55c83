"""MoE-SAC (paper §V-C; SPEC §7): SAC whose actor is a sparse mixture of shallow experts.

The critics, the temperature and the target update are SAC's (:class:`~uavma.agents.sac.SAC`);
only the actor and its loss differ.

Policy.  The router gives ``g = softmax over the K kept entries of TopK(softmax(logits))`` (others
exactly 0).  To act, an expert ``o ~ g`` is drawn and then ``a = tanh(mean_o + std_o eps)``.  Every
loss uses the exact mixture log-density ``log sum_o g_o pi_o(a|s)`` (tanh correction included).
The deterministic action is ``tanh(mean)`` of the top-weighted expert.

Actor loss, per state, with ``f = alpha log pi(a|s) - min_i Q_i(s, a)``::

    f  +  router_score_coef * sg(f - b(s)) * log g_o  +  aux_coef * L_aux

- ``f`` is SAC's loss.  Its gradient reaches the *chosen* expert through the reparameterized
  action (``dQ/da`` and ``d log pi/da``), every kept expert and the router through the mixture
  density ``log sum_o g_o pi_o`` (at fixed ``a``).
- The expert index is a discrete draw, so the reparameterized ``f`` alone misses the derivative of
  ``E_{o~g}[...]`` with respect to ``g``; in particular ``Q`` would never reach the router.  The
  second term is the score-function (REINFORCE) estimator of exactly that missing part, so that
  the sum is an unbiased gradient of the true mixture objective.  ``sg`` stops gradients; the
  baseline ``b(s) = -min_i Q_i(s, a_buffer)`` (the critics' value of the batch's stored action,
  already computed in the critic step) does not depend on the draw, so it lowers the variance
  without biasing the gradient.  ``router_score_coef = 0`` gives the plain reparameterized
  estimator.
- ``L_aux`` is the paper's importance + load loss (:func:`~uavma.agents.networks.load_balancing_loss`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np
import torch

from uavma.agents.base import SoftHP, check_hp_value, numpy_policy, to_tensor
from uavma.agents.networks import MoEActor, Routing, dense_weights, load_balancing_loss
from uavma.agents.sac import SAC, ActorStep

__all__ = ["MoESAC", "MoESACHP", "mixture_actor_loss", "ActorLoss"]


@dataclass(frozen=True)
class MoESACHP(SoftHP):
    """MoE-SAC's hyperparameters; everything it shares with SAC is inherited from :class:`SoftHP`."""

    num_experts: int = 8  # O
    top_k: int = 3  # K
    expert_hidden: int = 256  # units of each expert's (and the router's) one hidden layer
    aux_coef: float = 1.0  # weight of the importance + load loss
    router_score_coef: float = 1.0  # weight of the score-function term of the expert draw

    def __post_init__(self) -> None:
        super().__post_init__()
        check_hp_value(self.num_experts >= 1, "num_experts", "must be an integer >= 1", self.num_experts)
        check_hp_value(1 <= self.top_k <= self.num_experts, "top_k",
                       f"must be in [1, num_experts={self.num_experts}]", self.top_k)
        check_hp_value(self.expert_hidden >= 1, "expert_hidden", "must be an integer >= 1", self.expert_hidden)
        check_hp_value(self.aux_coef >= 0, "aux_coef", "must be >= 0", self.aux_coef)
        check_hp_value(self.router_score_coef >= 0, "router_score_coef", "must be >= 0", self.router_score_coef)


class ActorLoss(NamedTuple):
    total: torch.Tensor  # what the actor's optimizer minimizes
    sac: torch.Tensor  # E[alpha log pi - Q]
    aux: torch.Tensor  # importance + load loss
    log_prob: torch.Tensor  # (B,) log pi(a|s) of the sampled actions
    routing: Routing


def mixture_actor_loss(
    actor: MoEActor,
    obs: torch.Tensor,
    q: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    alpha: torch.Tensor | float,
    baseline: torch.Tensor | float,
    aux_coef: float,
    score_coef: float,
    generator: torch.Generator | None = None,
) -> ActorLoss:
    """MoE-SAC's actor loss (see the module docstring) on a batch of states.

    ``q(obs, act) -> (B,)`` is the critic with constant weights; ``baseline`` ``(B,)`` any value
    independent of the expert draw.
    """
    action, log_prob, routing, slot = actor.sample(obs, generator)
    f = alpha * log_prob - q(obs, action)
    log_g_chosen = routing.log_weights.gather(1, slot.unsqueeze(1)).squeeze(1)
    score = (f.detach() - baseline) * log_g_chosen
    aux = load_balancing_loss(dense_weights(routing, actor.num_experts), routing.probs)
    total = f.mean() + score_coef * score.mean() + aux_coef * aux
    return ActorLoss(total, f.mean(), aux, log_prob, routing)


class MoESAC(SAC):
    name = "moe-sac"
    HP = MoESACHP

    def __init__(self, obs_dim: int, act_dim: int, hp: MoESACHP | Mapping[str, Any] | None = None,
                 seed: int = 0) -> None:
        super().__init__(obs_dim, act_dim, hp, seed)
        o = self.hp.num_experts
        self.usage_names = tuple(f"expert_usage_{i}" for i in range(o))
        self.stat_names = (*SAC.stat_names, "aux_loss", "expert_usage")

    def make_actor(self) -> MoEActor:
        hp = self.hp
        return MoEActor(self.obs_dim, self.act_dim, hp.num_experts, hp.top_k, hp.expert_hidden, self.generator)

    # -- acting ---------------------------------------------------------------------------------
    @torch.inference_mode()
    def act(self, obs: np.ndarray) -> np.ndarray:
        action, _, routing, _ = self.actor.sample(to_tensor(obs), self.generator)
        self.log.add("expert_usage", dense_weights(routing, self.hp.num_experts)[0])
        return action[0].numpy()

    def policy(self) -> Callable[[np.ndarray], np.ndarray]:
        return numpy_policy(self.actor.deterministic)

    def sample_action(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        action, log_prob, _, _ = self.actor.sample(obs, self.generator)
        return action, log_prob

    # -- learning -------------------------------------------------------------------------------
    def actor_loss(self, obs: torch.Tensor, q_data: torch.Tensor, alpha: torch.Tensor) -> ActorStep:
        """:func:`mixture_actor_loss`; the temperature loss and the Adam step are SAC's."""
        hp = self.hp
        critic = lambda o, a: self.critic(o, a, detach=True).min(0).values  # noqa: E731
        baseline = -q_data.min(0).values  # -Q(s, a_buffer): independent of the expert draw
        loss = mixture_actor_loss(
            self.actor, obs, critic, alpha, baseline, hp.aux_coef, hp.router_score_coef, self.generator
        )
        return ActorStep(loss.total, loss.sac.detach(), loss.log_prob, {"aux_loss": loss.aux.detach()})

    def pop_stats(self) -> dict[str, float]:
        stats = self.log.pop(self.stat_names)
        usage = stats.pop("expert_usage")
        usage = usage if isinstance(usage, list) else [usage] * self.hp.num_experts  # NaN before the first act()
        stats.update(zip(self.usage_names, usage, strict=True))
        return stats
