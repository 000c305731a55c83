"""Networks of the agents: stacked (batched) MLPs, critics, Gaussian, deterministic and MoE actors.

Speed is the reason for the one unusual choice here: every layer is a :class:`StackedLinear`, i.e.
``n`` independent affine maps stored as one ``(n, in, out)`` weight and evaluated with one
``torch.baddbmm``.  The twin critics are therefore one network with ``n = 2``, and the O experts of
the MoE actor are one layer with ``n = O``: there is no Python loop over critics.  The experts are
the exception: a state uses only its K kept experts, so :meth:`StackedMLP.routed` runs each expert
on the states routed to it (a loop over the O experts, K/O of the arithmetic of evaluating all).

Initialisation is PyTorch's ``nn.Linear`` default (weights and biases ``U(-1/sqrt(fan_in),
1/sqrt(fan_in))``), drawn from an explicit ``torch.Generator`` so that a seed fixes every network
without touching the global RNG.

All actors act in the normalized box ``[-1, 1]^D`` (SPEC §9); the environment maps it to a physical
action.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = [
    "StackedLinear",
    "StackedMLP",
    "Critic",
    "GaussianActor",
    "DeterministicActor",
    "MoEActor",
    "Routing",
    "top_k_router",
    "dense_weights",
    "mixture_log_prob",
    "load_balancing_loss",
    "gaussian_log_prob",
    "tanh_log_det_jacobian",
    "squash_log_std",
    "LOG_STD_MIN",
    "LOG_STD_MAX",
    "ROUTED_MIN_ROWS",
]

#: Bounds of the Gaussian log-std (CleanRL's, applied smoothly through tanh).
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_LOG_2 = math.log(2.0)
#: Fewest rows for which :meth:`StackedMLP.routed` sorts rows by map (measured crossover on 2026-12-16:
#: 8 maps 69 -> 256 -> 54, one thread, AMD EPYC; the dense path is 2x faster at 1-16 rows).
ROUTED_MIN_ROWS = 32


class StackedLinear(nn.Module):
    """``n`` independent affine maps ``x @ W_i + b_i`` as one batched matmul.

    ``weight`` is ``(n, in, out)``, ``bias`` ``(n, 1, out)``.  The input is either ``(n, B, in)``
    (one batch per map) or ``(B, in)`` (the same batch for every map); the output is ``(n, B, out)``.
    """

    def __init__(self, n: int, in_features: int, out_features: int, generator: torch.Generator | None = None) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(in_features)
        self.weight = nn.Parameter(
            torch.empty(n, in_features, out_features).uniform_(-bound, bound, generator=generator)
        )
        self.bias = nn.Parameter(torch.empty(n, 1, out_features).uniform_(-bound, bound, generator=generator))

    def forward(self, x: Tensor, detach: bool = False) -> Tensor:
        w, b = (self.weight.detach(), self.bias.detach()) if detach else (self.weight, self.bias)
        if x.dim() == 2:
            x = x.expand(w.shape[0], -1, -1)
        return torch.baddbmm(b, x, w)


class StackedMLP(nn.Module):
    """``n`` independent ReLU MLPs of the same shape, evaluated together: ``(B, in) -> (n, B, out)``."""

    def __init__(self, n: int, sizes: Sequence[int], generator: torch.Generator | None = None) -> None:
        super().__init__()
        self.layers = nn.ModuleList(
            StackedLinear(n, a, b, generator) for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        )
        self._layers = list(self.layers)  # plain list: iterating a ModuleList costs more per step

    def forward(self, x: Tensor, detach: bool = False) -> Tensor:
        *hidden, last = self._layers
        for layer in hidden:
            x = layer(x, detach).relu_()  # in place: baddbmm's backward does not need its output
        return last(x, detach)

    def routed(self, x: Tensor, index: Tensor) -> Tensor:
        """Row ``b`` of ``x`` ``(B, in)`` through map ``index[b, k]`` for each ``k``: ``(B, K, out)``,
        the same numbers as ``forward(x)[index, arange(B)[:, None]]``.

        Each map runs only on the rows routed to it, so a sparse mixture (K of n maps per row) costs
        K/n of :meth:`forward`'s arithmetic: the rows are sorted by map, each map's rows go through
        its layers as plain matmuls, and the results are put back in ``index``'s order.  Below
        :data:`ROUTED_MIN_ROWS` rows (acting on one state) the sorting costs more than it saves,
        and every map runs on every row instead.
        """
        batch, k = index.shape
        if batch < ROUTED_MIN_ROWS:
            return self(x)[index, torch.arange(batch).unsqueeze(1)]
        flat = index.reshape(-1)
        order = torch.argsort(flat, stable=True)  # (B*K,) pairs (b, k) grouped by map
        counts = torch.bincount(flat, minlength=self._layers[0].weight.shape[0]).tolist()
        rows = x.index_select(0, order.div(k, rounding_mode="floor"))
        # unbind: one backward node per layer (a select per map would add a zero-filled
        # full-size gradient per map)
        params = [(layer.weight.unbind(0), layer.bias.unbind(0)) for layer in self._layers]
        outs = []
        for j, h in enumerate(rows.split(counts)):
            if counts[j] == 0:
                continue
            for i, (weight, bias) in enumerate(params):
                h = torch.addmm(bias[j], h, weight[j])
                if i < len(params) - 1:
                    h = h.relu_()
            outs.append(h)
        inverse = torch.empty_like(order)
        inverse[order] = torch.arange(order.numel())
        return torch.cat(outs).index_select(0, inverse).view(batch, k, -1)


class Critic(nn.Module):
    """``n`` Q-networks ``Q_i(s, a)`` (SPEC §7: 2x256 ReLU) evaluated as one stacked MLP.

    ``forward(obs, act)`` returns ``(n, B)``.  With ``detach=True`` the weights are used as
    constants: the actor loss needs ``dQ/da`` but not the critic's weight gradients.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        n: int = 2,
        hidden: Sequence[int] = (256, 256),
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.n = n
        self.net = StackedMLP(n, [obs_dim + act_dim, *hidden, 1], generator)

    def forward(self, obs: Tensor, act: Tensor, detach: bool = False) -> Tensor:
        return self.net(torch.cat((obs, act), dim=-1), detach).squeeze(-1)


def squash_log_std(raw: Tensor) -> Tensor:
    """Map an unbounded output to ``[LOG_STD_MIN, LOG_STD_MAX]`` smoothly (CleanRL's choice)."""
    return LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(raw) + 1.0)


def gaussian_log_prob(u: Tensor, mean: Tensor, log_std: Tensor) -> Tensor:
    """``log N(u; mean, diag(exp(log_std))^2)`` summed over the last axis."""
    z = (u - mean) * torch.exp(-log_std)
    return -(0.5 * z * z + log_std).sum(-1) - u.shape[-1] * _HALF_LOG_2PI


def tanh_log_det_jacobian(u: Tensor) -> Tensor:
    """``sum log(1 - tanh(u)^2)`` over the last axis, computed stably as ``2 (log 2 - u - softplus(-2u))``."""
    return (2.0 * (_LOG_2 - u - F.softplus(-2.0 * u))).sum(-1)


class GaussianActor(nn.Module):
    """SAC's actor: a tanh-squashed diagonal Gaussian, MLP 2x256 -> (mean, log-std)."""

    def __init__(
        self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256), generator: torch.Generator | None = None
    ) -> None:
        super().__init__()
        self.act_dim = act_dim
        self.net = StackedMLP(1, [obs_dim, *hidden, 2 * act_dim], generator)

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        mean, raw = self.net(obs)[0].chunk(2, dim=-1)
        return mean, squash_log_std(raw)

    def sample(self, obs: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """A reparameterized action ``tanh(mean + std * eps)`` and its exact log-density."""
        mean, log_std = self(obs)
        eps = torch.randn(mean.shape, generator=generator)
        u = mean + log_std.exp() * eps
        # log N(u; mean, std) with z = eps exactly
        log_prob = -(0.5 * eps * eps + log_std).sum(-1) - self.act_dim * _HALF_LOG_2PI - tanh_log_det_jacobian(u)
        return torch.tanh(u), log_prob

    def deterministic(self, obs: Tensor) -> Tensor:
        return torch.tanh(self(obs)[0])


class DeterministicActor(nn.Module):
    """TD3's and DDPG's actor: ``tanh(MLP(obs))``, MLP 2x256."""

    def __init__(
        self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256), generator: torch.Generator | None = None
    ) -> None:
        super().__init__()
        self.net = StackedMLP(1, [obs_dim, *hidden, act_dim], generator)

    def forward(self, obs: Tensor) -> Tensor:
        return torch.tanh(self.net(obs)[0])


# ---------------------------------------------------------------------------------------------
# Mixture of experts (SPEC §7; paper eqs. routing network, actor network and the auxiliary loss)


class Routing(NamedTuple):
    """The router's decision for a batch of B states (K kept experts each)."""

    probs: Tensor  # (B, O) softmax of the router logits (the paper's "load" term uses these)
    weights: Tensor  # (B, K) g of the kept experts: softmax over the K kept probabilities
    log_weights: Tensor  # (B, K) log g of the kept experts
    index: Tensor  # (B, K) int64 expert indices, by decreasing weight


def top_k_router(logits: Tensor, k: int) -> Routing:
    """The paper's router ``g = Softmax(TopK(Softmax(logits)))``.

    As SPEC §7 reads it, the outer softmax runs over the K kept entries only and every other
    expert's weight is exactly 0 (a softmax over a vector with literal zeros would give every
    expert a non-zero weight).  Note that the kept entries are probabilities in (0, 1), so the
    ratio of two kept weights is at most ``e``.
    """
    probs = torch.softmax(logits, dim=-1)
    kept, index = probs.topk(k, dim=-1)  # sorted: index[:, 0] is the top-weighted expert
    log_weights = torch.log_softmax(kept, dim=-1)
    return Routing(probs, log_weights.exp(), log_weights, index)


def dense_weights(routing: Routing, num_experts: int) -> Tensor:
    """The full ``(B, O)`` gate ``g`` with exact zeros outside the kept experts."""
    return torch.zeros(routing.index.shape[0], num_experts, dtype=routing.weights.dtype).scatter(
        1, routing.index, routing.weights
    )


def mixture_log_prob(u: Tensor, mean: Tensor, log_std: Tensor, log_weights: Tensor) -> Tensor:
    """Exact log-density of ``a = tanh(u)`` under ``sum_k g_k pi_k(a|s)``, ``pi_k`` tanh-Gaussians.

    ``u`` is ``(B, D)``; ``mean``/``log_std`` are the kept experts' ``(B, K, D)``; ``log_weights``
    ``(B, K)``.  The tanh correction is the same for every expert (it depends on ``u`` only), so
    ``log sum_k g_k N_k(u) - sum log(1 - tanh(u)^2)`` is exact.
    """
    per_expert = gaussian_log_prob(u.unsqueeze(1), mean, log_std)  # (B, K)
    return torch.logsumexp(log_weights + per_expert, dim=-1) - tanh_log_det_jacobian(u)


def load_balancing_loss(weights: Tensor, probs: Tensor) -> Tensor:
    """The paper's auxiliary loss ``1/2 CV^2(importance) + 1/2 CV^2(load)``.

    ``weights`` is the dense gate ``g`` ``(B, O)``, ``probs`` the router softmax ``(B, O)``;
    importance and load are their sums over the batch's states, and ``CV = Std/Mean`` over the O
    experts, with the population standard deviation.
    """

    def cv_squared(x: Tensor) -> Tensor:
        return x.var(correction=0) / x.mean().square()

    return 0.5 * cv_squared(weights.sum(0)) + 0.5 * cv_squared(probs.sum(0))


class MoEActor(nn.Module):
    """MoE-SAC's actor: a Top-K router and O shallow tanh-Gaussian experts (SPEC §7).

    Each expert is one hidden layer (``hidden`` ReLU units) -> mean and log-std; the O experts are
    two :class:`StackedLinear` layers.  The router is a network of the same shape (one hidden
    layer -> O logits).  Only the K kept experts of a state enter the policy, and only they are
    evaluated (:meth:`StackedMLP.routed`; :meth:`forward` evaluates all of them, for tests and
    analysis).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        num_experts: int = 8,
        top_k: int = 3,
        hidden: int = 256,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        if not 1 <= top_k <= num_experts:
            raise ValueError(f"top_k: must be in [1, num_experts={num_experts}], got {top_k}")
        self.act_dim, self.num_experts, self.top_k = act_dim, num_experts, top_k
        self.experts = StackedMLP(num_experts, [obs_dim, hidden, 2 * act_dim], generator)
        self.router = StackedMLP(1, [obs_dim, hidden, num_experts], generator)

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor, Routing]:
        """Every expert's mean and log-std ``(O, B, D)`` and the routing of the batch."""
        mean, raw = self.experts(obs).chunk(2, dim=-1)
        return mean, squash_log_std(raw), self.route(obs)

    def route(self, obs: Tensor) -> Routing:
        """The router's decision for a batch of states (:func:`top_k_router` of its logits)."""
        return top_k_router(self.router(obs)[0], self.top_k)

    def kept(self, obs: Tensor) -> tuple[Tensor, Tensor, Routing]:
        """The kept experts' means and log-stds ``(B, K, D)`` (in ``routing.index`` order) and the
        routing; only the kept experts are evaluated."""
        routing = self.route(obs)
        mean, raw = self.experts.routed(obs, routing.index).chunk(2, dim=-1)  # (B, K, D) each
        return mean, squash_log_std(raw), routing

    def sample(self, obs: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor, Routing, Tensor]:
        """Sample the mixture: expert ``k ~ g``, then ``a = tanh(mean_k + std_k eps)`` (reparameterized).

        Returns the action ``(B, D)``, its exact mixture log-density ``(B,)``, the routing and the
        chosen slot ``(B,)`` in ``0..K-1`` (the expert is ``routing.index[b, slot[b]]``).
        """
        mean, log_std, routing = self.kept(obs)
        batch = obs.shape[0]
        # inverse-CDF draw of the slot among the K kept experts
        draw = torch.rand(batch, 1, generator=generator)
        slot = (routing.weights.cumsum(-1) < draw).sum(-1).clamp_(max=self.top_k - 1)
        rows = torch.arange(batch)
        eps = torch.randn(batch, self.act_dim, generator=generator)
        u = mean[rows, slot] + log_std[rows, slot].exp() * eps
        return torch.tanh(u), mixture_log_prob(u, mean, log_std, routing.log_weights), routing, slot

    def deterministic(self, obs: Tensor) -> Tensor:
        """The mean action of the top-weighted expert, ``tanh(mean_{argmax g})`` (on a batch of
        :data:`ROUTED_MIN_ROWS` states or more, only that expert is evaluated)."""
        top = self.route(obs).index[:, :1]
        return torch.tanh(self.experts.routed(obs, top)[:, 0, : self.act_dim])
