"""MoE-SAC's router, mixture policy and losses against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import stats
from torch import distributions as D

from uavma.agents.moe_sac import mixture_actor_loss
from uavma.agents.networks import (
    ROUTED_MIN_ROWS,
    MoEActor,
    StackedMLP,
    dense_weights,
    load_balancing_loss,
    mixture_log_prob,
    top_k_router,
)

pytestmark = pytest.mark.usefixtures("one_thread")


# -- router -------------------------------------------------------------------------------------
def test_router_keeps_exactly_k_weights_summing_to_one() -> None:
    g = torch.Generator().manual_seed(0)
    logits = 3.0 * torch.randn(500, 8, generator=g)
    routing = top_k_router(logits, 3)
    dense = dense_weights(routing, 8)
    assert ((dense > 0).sum(1) == 3).all()
    torch.testing.assert_close(dense.sum(1), torch.ones(500))
    # the kept experts are the 3 largest logits
    assert (torch.sort(routing.index, 1).values == torch.sort(logits.topk(3, 1).indices, 1).values).all()


def test_router_matches_hand_computation() -> None:
    logits = torch.tensor([[1.0, 2.0, 3.0, 0.0], [0.0, 0.0, 5.0, 1.0]])
    e = math.exp
    # row 0: softmax(1,2,3,0); K=2 keeps entries 2 and 1; g = softmax over those two probabilities
    z0 = e(1) + e(2) + e(3) + e(0)
    p2, p1 = e(3) / z0, e(2) / z0
    g0 = [e(p2) / (e(p2) + e(p1)), e(p1) / (e(p2) + e(p1))]
    # row 1: keeps entries 2 and 3
    z1 = 2 * e(0) + e(5) + e(1)
    q2, q3 = e(5) / z1, e(1) / z1
    g1 = [e(q2) / (e(q2) + e(q3)), e(q3) / (e(q2) + e(q3))]
    routing = top_k_router(logits, 2)
    expected = torch.tensor([[0.0, g0[1], g0[0], 0.0], [0.0, 0.0, g1[0], g1[1]]])
    torch.testing.assert_close(dense_weights(routing, 4), expected)
    assert routing.index[:, 0].tolist() == [2, 2]  # top-weighted expert first
    torch.testing.assert_close(routing.probs, torch.softmax(logits, 1))


# -- mixture log-density ---------------------------------------------------------------------------
def _independent_log_prob(action: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor,
                          weights: torch.Tensor) -> torch.Tensor:
    """log sum_k g_k pi_k(a) with pi_k = tanh-transformed diagonal Gaussian from torch.distributions."""
    per_expert = []
    for k in range(mean.shape[1]):
        base = D.Independent(D.Normal(mean[:, k], log_std[:, k].exp()), 1)
        per_expert.append(D.TransformedDistribution(base, [D.TanhTransform()]).log_prob(action))
    return torch.logsumexp(torch.stack(per_expert, 1).double() + weights.double().log(), 1)


def test_mixture_log_prob_equals_sum_of_tanh_gaussians() -> None:
    g = torch.Generator().manual_seed(1)
    batch, k, dim = 64, 3, 5
    mean = torch.randn(batch, k, dim, generator=g, dtype=torch.float64)
    log_std = -1.0 + 0.5 * torch.randn(batch, k, dim, generator=g, dtype=torch.float64)
    weights = torch.softmax(torch.randn(batch, k, generator=g, dtype=torch.float64), 1)
    u = 1.5 * torch.randn(batch, dim, generator=g, dtype=torch.float64)
    ours = mixture_log_prob(u, mean, log_std, weights.log())
    theirs = _independent_log_prob(torch.tanh(u), mean, log_std, weights)
    torch.testing.assert_close(ours, theirs, rtol=1e-9, atol=1e-7)


def test_actor_sample_returns_exact_mixture_log_prob() -> None:
    torch.manual_seed(0)
    actor = MoEActor(obs_dim=6, act_dim=4, num_experts=5, top_k=2, hidden=16,
                     generator=torch.Generator().manual_seed(2))
    obs = torch.randn(128, 6)
    with torch.no_grad():
        action, log_prob, routing, slot = actor.sample(obs, torch.Generator().manual_seed(3))
        mean, log_std, _ = actor(obs)
    rows = torch.arange(128).unsqueeze(1)
    kept_mean, kept_log_std = mean[routing.index, rows], log_std[routing.index, rows]
    expected = _independent_log_prob(action, kept_mean, kept_log_std, routing.weights)
    torch.testing.assert_close(log_prob.double(), expected, rtol=1e-4, atol=2e-3)
    assert ((slot >= 0) & (slot < 2)).all()
    assert action.abs().max() < 1.0


def test_policy_samples_have_the_mixture_statistics() -> None:
    """Monte Carlo: expert frequencies, per-dimension means (Gauss-Hermite) and the CDF (KS test)."""
    actor = MoEActor(obs_dim=3, act_dim=2, num_experts=4, top_k=3, hidden=8, generator=torch.Generator().manual_seed(4))
    with torch.no_grad():  # spread the experts apart so that the mixture is clearly multimodal
        actor.experts.layers[1].bias[:, 0, :2] = torch.tensor([[-1.5, 0.5], [0.0, -1.0], [1.2, 1.0], [0.4, 0.0]])
    n = 100_000
    obs = torch.full((n, 3), 0.3)
    with torch.no_grad():
        action, _, routing, slot = actor.sample(obs, torch.Generator().manual_seed(5))
        mean, log_std, r1 = actor(obs[:1])
    weights = r1.weights[0].double().numpy()
    index = r1.index[0].numpy()
    mu = mean[index, 0].double().numpy()  # (K, D)
    sd = log_std[index, 0].exp().double().numpy()

    counts = np.bincount(routing.index[torch.arange(n), slot].numpy(), minlength=4)[index]
    assert stats.chisquare(counts, weights / weights.sum() * n).pvalue > 1e-3

    x, w = np.polynomial.hermite.hermgauss(80)
    # (K, D)
    e_tanh = (w[:, None, None] * np.tanh(mu[None] + np.sqrt(2) * sd[None] * x[:, None, None])).sum(0) / np.sqrt(np.pi)
    expected_mean = weights @ e_tanh
    sample = action.double().numpy()
    assert np.all(np.abs(sample.mean(0) - expected_mean) < 5 * sample.std(0) / np.sqrt(n))

    def cdf(a: np.ndarray) -> np.ndarray:
        u = np.arctanh(np.clip(a, -1 + 1e-12, 1 - 1e-12))
        return sum(weights[k] * stats.norm.cdf((u - mu[k, 0]) / sd[k, 0]) for k in range(len(weights)))

    assert stats.kstest(sample[:20_000, 0], cdf).pvalue > 1e-3


# -- the experts, evaluated only where routed ------------------------------------------------
@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("batch", [ROUTED_MIN_ROWS - 1, ROUTED_MIN_ROWS + 8])  # the dense and the sorted path
def test_routed_experts_equal_each_expert_applied_by_hand(k: int, batch: int) -> None:
    """``StackedMLP.routed``: row b through expert index[b, j], against a per-row NumPy MLP, and its
    gradients against the dense ``forward`` gathered (another code path: one batched matmul)."""
    n = 5
    mlp = StackedMLP(n, [6, 16, 12, 4], torch.Generator().manual_seed(11)).double()
    x = torch.randn(batch, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(12), requires_grad=True)
    g = torch.Generator().manual_seed(13)
    index = torch.stack([torch.randperm(n - 1, generator=g)[:k] for _ in range(batch)])  # expert n-1 gets no row
    out = mlp.routed(x, index)
    assert out.shape == (batch, k, 4)
    weights = [(layer.weight.detach().numpy(), layer.bias.detach().numpy()[:, 0]) for layer in mlp.layers]
    for b in range(batch):
        for j in range(k):
            h = x[b].detach().numpy()
            for i, (w, bias) in enumerate(weights):
                h = h @ w[index[b, j]] + bias[index[b, j]]
                h = np.maximum(h, 0.0) if i < len(weights) - 1 else h
            np.testing.assert_allclose(out[b, j].detach().numpy(), h, rtol=1e-12, atol=1e-12)

    upstream = torch.randn(batch, k, 4, dtype=torch.float64, generator=g)
    grads = torch.autograd.grad((out * upstream).sum(), [x, *mlp.parameters()])
    dense = mlp(x)[index, torch.arange(batch).unsqueeze(1)]
    expected = torch.autograd.grad((dense * upstream).sum(), [x, *mlp.parameters()])
    for ours, theirs in zip(grads, expected, strict=True):
        torch.testing.assert_close(ours, theirs, rtol=1e-10, atol=1e-12)
    for grad in grads[1:]:  # the expert no row is routed to gets no gradient
        assert float(grad[n - 1].abs().sum()) == 0.0


def test_actor_kept_and_deterministic_equal_the_dense_experts() -> None:
    actor = MoEActor(obs_dim=7, act_dim=3, num_experts=6, top_k=2, hidden=16,
                     generator=torch.Generator().manual_seed(14))
    obs = torch.randn(50, 7, generator=torch.Generator().manual_seed(15))
    with torch.no_grad():
        mean, log_std, routing = actor(obs)
        kept_mean, kept_log_std, kept_routing = actor.kept(obs)
        rows = torch.arange(50).unsqueeze(1)
        torch.testing.assert_close(kept_mean, mean[routing.index, rows])
        torch.testing.assert_close(kept_log_std, log_std[routing.index, rows])
        assert torch.equal(kept_routing.index, routing.index)
        torch.testing.assert_close(actor.deterministic(obs), torch.tanh(mean[routing.index[:, 0], torch.arange(50)]))


# -- auxiliary loss and gradients -----------------------------------------------------------------
def test_aux_loss_matches_the_paper_formula_on_a_hand_made_batch() -> None:
    logits = torch.tensor([[2.0, 0.0, -1.0, 0.5], [0.2, 1.0, 0.0, -2.0], [1.0, 1.5, 3.0, 0.0]])
    routing = top_k_router(logits, 2)
    dense = dense_weights(routing, 4).numpy().astype(np.float64)
    probs = np.exp(logits.numpy()) / np.exp(logits.numpy()).sum(1, keepdims=True)
    # by hand: gate of the two largest entries, softmax over their probabilities
    gate = np.zeros((3, 4))
    for b in range(3):
        top = np.argsort(-probs[b])[:2]
        gate[b, top] = np.exp(probs[b, top]) / np.exp(probs[b, top]).sum()
    np.testing.assert_allclose(dense, gate, rtol=1e-6)
    importance, load = gate.sum(0), probs.sum(0)
    expected = 0.5 * (np.std(importance) / np.mean(importance)) ** 2 + 0.5 * (np.std(load) / np.mean(load)) ** 2
    ours = load_balancing_loss(dense_weights(routing, 4), routing.probs)
    assert float(ours) == pytest.approx(expected, rel=1e-5)
    # balanced routing has zero loss
    assert float(load_balancing_loss(torch.full((4, 4), 0.25), torch.full((4, 4), 0.25))) == pytest.approx(
        0.0, abs=1e-12
    )


def _grad_norms(actor: MoEActor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-expert gradient norms of both expert layers, and the router's total gradient norm."""

    def norms(p: torch.Tensor) -> torch.Tensor:  # a parameter the loss never reached has grad None
        return torch.zeros(p.shape[0]) if p.grad is None else p.grad.flatten(1).norm(dim=1)

    per_expert = sum(norms(layer.weight) + norms(layer.bias) for layer in actor.experts.layers)
    router = sum(0.0 if p.grad is None else float(p.grad.norm()) for p in actor.router.parameters())
    return per_expert, router


def test_gradients_reach_the_router_and_every_selected_expert() -> None:
    actor = MoEActor(
        obs_dim=5, act_dim=3, num_experts=6, top_k=2, hidden=16, generator=torch.Generator().manual_seed(6)
    )
    with torch.no_grad():  # route every state to experts {0, 1, 2} only
        actor.router.layers[1].bias[0, 0] = torch.tensor([4.0, 4.0, 3.5, -8.0, -8.0, -8.0])
    obs = torch.randn(256, 5, generator=torch.Generator().manual_seed(7))
    w = torch.tensor([0.5, -1.0, 0.3])

    def loss_with(score_coef: float):
        return mixture_actor_loss(actor, obs, lambda o, a: a @ w, 0.2, 0.0, aux_coef=1.0, score_coef=score_coef,
                                  generator=torch.Generator().manual_seed(8))

    loss = loss_with(score_coef=1.0)
    selected = set(loss.routing.index.unique().tolist())
    assert selected == {0, 1, 2}
    loss.total.backward()
    per_expert, router = _grad_norms(actor)
    assert router > 0
    for o in range(6):
        assert (per_expert[o] > 0) == (o in selected), (o, per_expert)

    actor.zero_grad()
    loss = loss_with(score_coef=0.0)
    loss.aux.backward()  # the auxiliary loss alone trains only the router
    per_expert, router = _grad_norms(actor)
    assert router > 0 and float(per_expert.abs().sum()) == 0.0


def test_router_gradient_is_unbiased_for_the_true_mixture_objective() -> None:
    """With alpha = 0 and Q(s, a) = w.a, the loss's expected router gradient equals the gradient of
    the exact objective -sum_k g_k E[w.tanh(mean_k + std_k eps)] (Gauss-Hermite quadrature)."""
    torch.manual_seed(0)
    actor = MoEActor(obs_dim=2, act_dim=2, num_experts=4, top_k=3, hidden=8, generator=torch.Generator().manual_seed(9))
    w = torch.tensor([1.0, -2.0], dtype=torch.float64)
    actor.double()
    n = 200_000
    obs = torch.full((n, 2), 0.5, dtype=torch.float64)
    q = lambda o, a: a @ w  # noqa: E731
    loss = mixture_actor_loss(
        actor, obs, q, 0.0, -q(obs, torch.zeros_like(obs)), 0.0, 1.0, torch.Generator().manual_seed(10)
    )
    estimated = torch.autograd.grad(loss.total, list(actor.router.parameters()))

    x, hw = (torch.tensor(v, dtype=torch.float64) for v in np.polynomial.hermite.hermgauss(60))
    mean, log_std, routing = actor(obs[:1])
    kept = routing.index[0]
    # (nodes, K, D)
    u = mean[kept, 0].unsqueeze(0) + np.sqrt(2) * log_std[kept, 0].exp().unsqueeze(0) * x[:, None, None]
    e_q = ((hw[:, None, None] * torch.tanh(u)).sum(0) / np.sqrt(np.pi)) @ w  # (K,)
    exact = torch.autograd.grad(-(routing.weights[0] * e_q).sum(), list(actor.router.parameters()))
    for est, ex in zip(estimated, exact, strict=True):
        assert ex.abs().max() > 1e-4  # the router does get a Q signal
        torch.testing.assert_close(est, ex, atol=0.05 * float(ex.abs().max()), rtol=0.0)
