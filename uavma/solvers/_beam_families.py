"""The families of candidate optima of one slot's beam problem (:mod:`uavma.solvers.beams`).

The method (derived and measured in docs/beams.md).  The semidefinite relaxation of the problem is
convex and tight (rank one), and its Lagrange dual says that at the optimum, with multipliers
``nu`` (power) and ``lambda`` (covertness),

- the energy beam is the top eigenvector of ``B = P R P + rho lambda P h_w h_w^H P`` (``P`` the
  projector onto the complement of ``h_c``), and ``nu`` its eigenvalue;
- the covert beam is ``(nu I - R + lambda h_w h_w^H)^-1 h_c``;
- the covert share of the power is a closed-form function of the two directions.

In the eigenbasis of ``P R P`` both ``lambda`` and the energy beam are explicit functions of ``nu``
(a secular equation read backwards), so the optimum lies on a one-parameter family that costs
O(N) per member: a grid over ``log(nu - lambda_max)`` and a few zooms find it.  A second family
covers optima whose energy beam is off (the covert beam carries all the power and the Warden gets
at most ``rho sigma^2``).  The returned point is always feasible: the covert share is capped by the
covert constraint, a last scaling absorbs rounding, and the power is exactly ``p_max``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from uavma.model.physics import SystemModel, steering_vector

Array = Any


def power_split(e_c: Array, e_e: Array, snr: Array, leak: Array, masking: Array, rho: float,
                p_max: Array | None = None) -> tuple[Array, Array]:
    """The best covert share ``p`` of the power for fixed beam directions, and the value it gives.

    In units where the rate's weight is 1 (nats) and the power is 1: the covert beam's direction
    harvests ``e_c`` and gives the user the SNR ``snr`` per unit power and the Warden ``leak``; the
    energy beam's harvests ``e_e`` and gives the Warden ``masking``.  With the whole power used
    (more of the energy beam only adds energy and masking), the value
    ``p e_c + (1 - p) e_e + ln(1 + p snr)`` is concave in ``p``, and the covert constraint
    ``p leak <= rho ((1 - p) masking + 1)`` is ``p <= p_max``: the maximizer is the stationary point
    ``1 / (e_e - e_c) - 1 / snr`` clipped to ``[0, p_max]``.  A given ``p_max`` replaces the cap
    of the one constraint (the Warden's disc has many).  The arithmetic is
    :func:`uavma.solvers._split.split_value`'s, which the slot solver's kernel calls too.
    """
    from uavma.solvers._split import split_ufunc

    if p_max is None:
        p_max = np.minimum(1.0, rho * (masking + 1.0) / np.maximum(leak + rho * masking, 1e-300))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return split_ufunc(e_c, e_e, snr, p_max)


class _Slots(NamedTuple):
    """One slot per row, in units where sigma^2 = p_max = 1 and the rate's weight is 1 (nats)."""

    lam: np.ndarray  # (K, N) eigenvalues of R (ascending)
    basis: np.ndarray  # (K, N, N) their eigenvectors
    c: np.ndarray  # (K, N) the covert user's channel in that basis
    w: np.ndarray  # (K, N) the Warden's
    w2: np.ndarray  # (K, N) |w_k|^2
    products: np.ndarray  # (K, N, 4) |c_k|^2, |w_k|^2, Re and Im of conj(w_k) c_k
    lam_e: np.ndarray  # (K, N-1) eigenvalues of R restricted to the complement of h_c
    basis_e: np.ndarray  # (K, N, N-1) their eigenvectors, in antenna coordinates
    z: np.ndarray  # (K, N-1) the Warden's channel in that basis
    z2: np.ndarray  # (K, N-1) |z|^2
    scale: np.ndarray  # (K,) the eigenvalue scale of R (>= 1e-9)


class _Member(NamedTuple):
    """Candidate optima per slot (K, G).  The covert direction is ``x = (c - beta w) / (mu - Lambda)``
    in R's eigenbasis (``M^-1 c`` with ``M = mu - Lambda + price w w^H``), the energy direction
    ``y = z / (nu_e - Lambda_e)`` in the complement's (its top eigenvector when ``nu_e`` is its top
    eigenvalue)."""

    value: np.ndarray
    share: np.ndarray  # covert share p of the power
    mu: np.ndarray  # the power multiplier, the covert direction's eigenvalue
    beta: np.ndarray  # complex
    nu_e: np.ndarray
    price: np.ndarray  # multiplier of the covert constraint (normalized units)
    lam1: np.ndarray  # multiplier of the SNR, 1 / c^H M^-1 c


def _prepare(gram: np.ndarray, g_c: np.ndarray, g_w: np.ndarray) -> _Slots:
    """Eigenbases of ``R`` and of ``R`` on the complement of ``g_c`` (a Householder basis)."""
    n = g_c.shape[-1]
    lam, basis = np.linalg.eigh(gram)
    adjoint = np.swapaxes(basis.conj(), -1, -2)
    c, w = (adjoint @ g_c[..., None])[..., 0], (adjoint @ g_w[..., None])[..., 0]
    if n > 1:
        complement = _complement(g_c)  # (K, N, N-1)
        lam_e, vec_e = np.linalg.eigh(np.swapaxes(complement.conj(), -1, -2) @ gram @ complement)
        basis_e = complement @ vec_e
        z = (np.swapaxes(basis_e.conj(), -1, -2) @ g_w[..., None])[..., 0]
        # a Warden channel along the covert user's leaves nothing to mask with: a tiny component on the
        # top direction keeps the family's formulas finite (it changes the problem by ~1e-24)
        tiny = 1e-12 * np.sqrt(_abs2(g_w).sum(-1))
        z[:, -1] = np.where(np.abs(z[:, -1]) < tiny, tiny, z[:, -1])
    else:
        lam_e, basis_e, z = np.zeros((len(c), 0)), np.zeros((len(c), 1, 0), complex), np.zeros((len(c), 0), complex)
    wc = w.conj() * c
    products = np.stack([_abs2(c), _abs2(w), wc.real, wc.imag], axis=-1)
    return _Slots(lam, basis, c, w, _abs2(w), products, lam_e, basis_e, z, _abs2(z), np.maximum(lam[:, -1], 1e-9))


def _complement(v: np.ndarray) -> np.ndarray:
    """An orthonormal basis (K, N, N-1) of the orthogonal complement of each ``v`` (K, N): the last
    N-1 columns of the Householder reflection that maps ``v`` onto the first axis."""
    n = v.shape[-1]
    u = v / np.sqrt(_abs2(v).sum(-1))[:, None]
    first = u[:, 0].copy()
    u[:, 0] += first / np.maximum(np.abs(first), 1e-300) + (first == 0)  # adding the phase of v_0: no cancellation
    u /= np.sqrt(_abs2(u).sum(-1))[:, None]
    reflection = np.eye(n) - 2.0 * u[:, :, None] * u.conj()[:, None, :]
    return reflection[:, :, 1:]


def _abs2(v: np.ndarray) -> np.ndarray:
    return v.real * v.real + v.imag * v.imag


def _safe(d: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``d`` away from 0 by at least 1e-14 of the scale (a pole of the covert direction)."""
    tiny = 1e-14 * scale
    return np.where(np.abs(d) < tiny, tiny, d)


def _poles(slots: _Slots, mu: np.ndarray) -> np.ndarray:
    """``1 / (mu - Lambda)`` (K, G, N), kept finite at the poles."""
    return 1.0 / _safe(mu[..., None] - slots.lam[:, None, :], slots.scale[:, None, None])


def _covert_terms(slots: _Slots, inv: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, ...]:
    """Energy, SNR and Warden leak per unit power of ``x = (c - beta w) / D`` (``inv = 1/D``), and
    ``lam1 = 1 / Re c^H x``.  Component by component: expanded into sums over ``1/D^2`` the terms
    cancel near a pole, where the optimum often is."""
    x = (slots.c[:, None, :] - beta[..., None] * slots.w[:, None, :]) * inv
    x2 = _abs2(x)
    norm2 = x2.sum(-1)
    along_c = (slots.c.conj()[:, None, :] * x).sum(-1)  # c^H x
    along_w = (slots.w.conj()[:, None, :] * x).sum(-1)  # w^H x
    energy = (x2 @ slots.lam[:, :, None])[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return energy / norm2, _abs2(along_c) / norm2, _abs2(along_w) / norm2, 1.0 / along_c.real


def _masking_bound(slots: _Slots, log_delta: np.ndarray, rho: float) -> np.ndarray:
    """The dual bound of the masking family's member at ``nu = max eig + e^log_delta`` (K, G), +inf
    where its multipliers are not a dual point: ``nu + rho price + rate part(1 / c^H M^-1 c)``, with
    ``c^H M^-1 c`` by Sherman-Morrison from real sums (no beam is formed)."""
    nu = slots.lam_e[:, -1:] + np.exp(log_delta)
    price = 1.0 / (rho * (slots.z2[:, None, :] / (nu[..., None] - slots.lam_e[:, None, :])).sum(-1))
    d = nu[..., None] - slots.lam[:, None, :]
    sums = (1.0 / d) @ slots.products  # (K, G, 4)
    secular = 1.0 + price * sums[..., 1]
    quad = sums[..., 0] - price * (sums[..., 2] * sums[..., 2] + sums[..., 3] * sums[..., 3]) / secular  # c^H M^-1 c
    # M = D + price w w^H is positive definite iff D is, or D has one negative entry and secular < 0
    negative = (d <= 0).sum(-1)
    bound = nu + rho * price + _rate_dual(1.0 / quad)
    ok = (quad > 0) & ((negative == 0) | ((negative == 1) & (secular < 0)))
    return np.where(ok & (bound == bound), bound, np.inf)


def _masking_member(slots: _Slots, log_delta: np.ndarray, rho: float) -> _Member:
    """Both beams on: ``nu = max eig + e^log_delta`` gives the energy direction ``(nu - Lambda_e)^-1 z``,
    the masking multiplier ``1 / (rho z^H (nu - Lambda_e)^-1 z)`` and the covert direction ``M^-1 c``."""
    nu = slots.lam_e[:, -1:] + np.exp(log_delta)
    inv = 1.0 / (nu[..., None] - slots.lam_e[:, None, :])  # (K, G, N-1)
    t1 = (inv * slots.z2[:, None, :]).sum(-1)  # z^H y, y = inv z
    t2 = (inv * inv * slots.z2[:, None, :]).sum(-1)  # ||y||^2
    tl = (inv * inv * (slots.lam_e * slots.z2)[:, None, :]).sum(-1)
    price = 1.0 / (rho * t1)
    inv_d = _poles(slots, nu)
    s = (slots.w.conj()[:, None, :] * slots.c[:, None, :] * inv_d).sum(-1)  # w^H D^-1 c
    k = (inv_d @ slots.w2[:, :, None])[..., 0]  # w^H D^-1 w
    beta = price * s / (1.0 + price * k)  # Sherman-Morrison
    e_c, snr, leak, lam1 = _covert_terms(slots, inv_d, beta)
    share, value = power_split(e_c, tl / t2, snr, leak, t1 * t1 / t2, rho)
    return _Member(np.nan_to_num(value, nan=-np.inf), share, nu, beta, nu, price, lam1)


def _null_member(slots: _Slots, log_delta: np.ndarray, rho: float, n: int) -> _Member:
    """No masking: the covert beam ``x = (c - tau s w) / D`` with ``D = mu - Lambda``, ``s = w^H D^-1 c``
    and ``tau`` where the Warden gets exactly ``rho`` of the noise at full power (a root of a
    quadratic; or 0 if it already gets less; or the exact null ``1/k``); the energy beam, if any, on
    the complement's top eigenvector."""
    mu = (slots.lam[:, -2:-1] if n > 1 else slots.lam[:, -1:]) + np.exp(log_delta)
    inv_d = _poles(slots, mu)
    p, q = slots.c[:, None, :] * inv_d, slots.w[:, None, :] * inv_d
    s = (slots.w.conj()[:, None, :] * p).sum(-1)  # w^H D^-1 c
    k = (inv_d @ slots.w2[:, :, None])[..., 0]  # w^H D^-1 w
    ss = _abs2(s)
    # |s|^2 (1 - tau k)^2 = rho ||p - tau s q||^2, a quadratic in tau
    a2 = ss * (k * k - rho * _abs2(q).sum(-1))
    a1 = 2.0 * (rho * (s * (p.conj() * q).sum(-1)).real - ss * k)
    a0 = ss - rho * _abs2(p).sum(-1)
    disc = np.sqrt(np.maximum(a1 * a1 - 4.0 * a2 * a0, 0.0))
    if n > 1:
        nu_e, e_e, masking = slots.lam_e[:, -1:] + 0.0 * mu, slots.lam_e[:, -1:], slots.z2[:, -1:]
    else:
        nu_e, e_e, masking = 0.0 * mu, 0.0 * mu, 0.0 * mu
    with np.errstate(divide="ignore", invalid="ignore"):
        root = -0.5 * (a1 + np.copysign(disc, a1))  # the stable pair: root / a2 and a0 / root
        taus = (np.zeros_like(k), root / a2, a0 / root, 1.0 / k)
    best = None
    for tau in taus:
        tau = np.nan_to_num(tau, nan=0.0, posinf=0.0, neginf=0.0)
        e_c, snr, leak, lam1 = _covert_terms(slots, inv_d, tau * s)
        share, value = power_split(e_c, e_e, snr, leak, masking, rho)
        with np.errstate(divide="ignore", invalid="ignore"):
            price = tau / (1.0 - tau * k)
        member = _Member(np.nan_to_num(value, nan=-np.inf), share, mu, tau * s, nu_e, price, lam1)
        best = member if best is None else _better(member, best)
    return best


def _rate_dual(lam1: np.ndarray) -> np.ndarray:
    """``max_g ln(1 + g) - lam1 g`` over g >= 0: the rate's part of the dual function."""
    g = np.maximum(1.0 / lam1 - 1.0, 0.0)
    return np.log1p(g) - lam1 * g


def _dual_bound(slots: _Slots, m: _Member, rho: float) -> np.ndarray:
    """An upper bound (K,) on each slot's optimum from the member's own multipliers (+inf where they
    do not form a dual point): the dual function ``max(lmax(A), lmax(B)) + rho price + rate part``,
    ``A = Lambda + lam1 c c^H - price w w^H``, ``B = Lambda_e + rho price z z^H`` (docs/beams.md).
    ``lam1 = 1 / c^H M^-1 c`` makes ``mu`` an eigenvalue of ``A``; it is the top one when ``M`` is
    positive definite (the signs of ``D = mu - Lambda`` and the secular term tell), and
    ``lmax(B) <= mu`` when the secular function of ``B`` at ``mu`` is >= 0."""
    mu, price, lam1 = m.mu[:, 0], m.price[:, 0], m.lam1[:, 0]
    d = mu[:, None] - slots.lam
    negative = (d <= 0).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        secular = 1.0 + price * (slots.w2 / d).sum(-1)
        definite = (negative == 0) | ((negative == 1) & (secular < 0))
        if slots.lam_e.shape[-1]:
            gap = mu[:, None] - slots.lam_e
            below = (gap > 0).all(-1) & (1.0 - rho * price * (slots.z2 / np.where(gap > 0, gap, 1.0)).sum(-1) >= -1e-9)
        else:
            below = np.ones_like(definite)
        valid = definite & below & (price >= 0) & (lam1 > 0) & np.isfinite(lam1)
        bound = np.maximum(mu, 0.0) + rho * price + _rate_dual(lam1)
    return np.where(valid, bound, np.inf)


def _diag(v: np.ndarray) -> np.ndarray:
    return v[..., :, None] * np.eye(v.shape[-1])


def _outer(v: np.ndarray) -> np.ndarray:
    return v[..., :, None] * v[..., None, :].conj()


def _warden_channel(system: SystemModel, antenna_x: np.ndarray, gain: np.ndarray, cosine: np.ndarray) -> np.ndarray:
    """The Warden's channel (..., N) at direction cosines ``cosine`` (...) with path gain ``gain``."""
    return (
        np.sqrt(gain)[..., None]
        * np.asarray(steering_vector(antenna_x, cosine[..., None], system.wavelength, xp=np))[..., 0, :]
    )


def _better(a: _Member, b: _Member) -> _Member:
    """Per slot and candidate, the member of larger value."""
    pick = a.value >= b.value
    return _Member(*(np.where(pick, u, v) for u, v in zip(a, b, strict=True)))


def _put(a: np.ndarray, rows: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = a.copy()
    out[rows] = b
    return out


def _where(mask: np.ndarray, a: NamedTuple, b: NamedTuple) -> NamedTuple:
    """Per slot, ``a`` where ``mask`` else ``b`` (two tuples of arrays of one type, slots first)."""
    return type(a)(*(np.where(mask.reshape(-1, *[1] * (u.ndim - 1)), u, v) for u, v in zip(a, b, strict=True)))


def _scatter(full: NamedTuple, rows: np.ndarray, part: NamedTuple) -> NamedTuple:
    """``full`` with its ``rows`` replaced by ``part``."""
    return type(full)(*(_put(u, rows, v) for u, v in zip(full, part, strict=True)))
