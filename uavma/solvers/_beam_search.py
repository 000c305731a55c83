"""The searches over the families of :mod:`uavma.solvers._beam_families`: a grid and zooms over one
parameter, the best member per slot with its bound, and the dual search where the families leave
a gap (docs/beams.md)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavma.solvers._beam_families import (
    _abs2,
    _better,
    _covert_terms,
    _diag,
    _dual_bound,
    _masking_bound,
    _masking_member,
    _Member,
    _null_member,
    _outer,
    _poles,
    _put,
    _rate_dual,
    _Slots,
    power_split,
)

#: Grid points over a family's parameter, then zoom rounds of ``2 * _ZOOM + 1`` points, each
#: shrinking the step by ``_ZOOM``, and a last parabolic step through the best three.
_GRID = 32
_ROUNDS = 5
_ZOOM = 4
#: Points of the masking family's search grid and of each of its zooms (which shrink the step
#: by (_POINTS - 1) / 2): the same for every batch, so that a slot's beams never depend on its batch.
_POINTS = 17
_TICKS = np.linspace(0.0, 1.0, _POINTS)
#: Relative duality gap below which a slot counts as solved; above it the next method runs.
_GAP = 1e-7
#: The dual search: a grid of _DUAL_GRID^2 multiplier pairs, then zooms of 5 x 5 that halve the step.
_DUAL_GRID = 12
_DUAL_ROUNDS = 24


def _best(slots: _Slots, rho: float, n: int, step: float) -> tuple[_Member, np.ndarray]:
    """The best member per slot (shapes (K, 1)) and an upper bound on the optimum (K,): the masking
    family, then, where its own multipliers leave a duality gap, the null family, then the dual search."""
    s = slots.scale
    zz, ww = slots.z2.sum(-1), slots.w2.sum(-1)
    best, bound = None, np.full(len(s), np.inf)
    if n > 1:
        # lambda ~ delta / (rho |z_top|^2) for small delta = nu - max eig: the range starts where
        # lambda |h_w|^2 is 1e-6 of R's scale, however weak the masking direction is
        lo = np.log(s * np.minimum(1e-10, 1e-6 * rho * zz / np.maximum(ww, 1e-300)) + 1e-300)
        hi = np.log(1e6 * s)
        # the family's own dual bound is the dual minimized over the SNR multiplier, a convex
        # function of the masking multiplier, which grows with u: unimodal in u
        u = _search(lambda v: -_masking_bound(slots, v, rho), lo, hi, step)
        best = _masking_member(slots, u[:, None], rho)
        bound = _masking_bound(slots, u[:, None], rho)[:, 0]

        def fallback(sub: _Slots) -> _Member:
            return _maximize(lambda v: _masking_member(sub, v, rho), lo_of(sub), np.log(1e6 * sub.scale))

    def lo_of(sub: _Slots) -> np.ndarray:
        return np.log(sub.scale * np.minimum(1e-10, 1e-6 * rho * sub.z2.sum(-1) / np.maximum(sub.w2.sum(-1), 1e-300))
                      + 1e-300)

    searches = [
        lambda sub: _maximize(
            lambda v: _null_member(sub, v, rho, n), np.log(1e-10 * sub.scale), np.log(1e6 * sub.scale)
        ),
        lambda sub: _dual_search(sub, rho),
    ]
    if n > 1:
        searches.insert(0, fallback)
    for search in searches:
        value = best.value[:, 0] if best is not None else np.full(len(s), -np.inf)
        rows = np.flatnonzero(~(np.isfinite(value) & (bound - value <= _GAP * np.maximum(np.abs(value), 1e-300))))
        if not len(rows):
            break
        sub = _Slots(*(a[rows] for a in slots))
        found = search(sub)
        found_bound = _dual_bound(sub, found, rho)
        if best is not None:
            found = _better(found, _Member(*(a[rows] for a in best)))
            best = _Member(*(_put(a, rows, b) for a, b in zip(best, found, strict=True)))
        else:
            best = found
        bound = _put(bound, rows, np.minimum(bound[rows], found_bound))
    return best, np.maximum(bound, best.value[:, 0])


def _dual_search(slots: _Slots, rho: float) -> _Member:
    """For the slots whose gap the families left open: minimize the convex dual function over
    ``(log lam1, log price)`` by a grid and zooms, and take the top eigenvectors of ``A`` and ``B``
    there as the beam directions (shapes (K, 1))."""
    cc, ww = _abs2(slots.c).sum(-1), np.maximum(slots.w2.sum(-1), 1e-300)
    lo = np.stack([-np.log1p(cc), np.log(1e-10 * slots.scale / ww)], -1)  # (K, 2); lam1 = 1 / (1 + SNR)
    hi = np.stack([np.zeros_like(cc), np.log(1e6 * slots.scale / ww)], -1)
    ticks = np.linspace(0.0, 1.0, _DUAL_GRID)
    u = lo[:, None] + (hi - lo)[:, None] * np.stack(np.meshgrid(ticks, ticks, indexing="ij"), -1).reshape(-1, 2)
    step = (hi - lo) / (_DUAL_GRID - 1)
    best = _dual_pick(slots, u, rho)
    offsets = np.stack(np.meshgrid(*[np.linspace(-1.0, 1.0, 5)] * 2, indexing="ij"), -1).reshape(-1, 2)
    for _ in range(_DUAL_ROUNDS):
        best = _dual_pick(slots, np.clip(best[:, None] + step[:, None] * offsets, lo[:, None], hi[:, None]), rho)
        step = step / 2.0
    lam1, price = np.exp(best[:, 0]), np.exp(best[:, 1])
    mu = np.linalg.eigvalsh(
        _diag(slots.lam) + lam1[:, None, None] * _outer(slots.c) - price[:, None, None] * _outer(slots.w)
    )[:, -1:]
    nu_e = (
        np.linalg.eigvalsh(_diag(slots.lam_e) + (rho * price)[:, None, None] * _outer(slots.z))[:, -1:]
        if slots.lam_e.shape[-1]
        else 0.0 * mu
    )
    inv_d = _poles(slots, mu)
    s = (slots.w.conj()[:, None, :] * slots.c[:, None, :] * inv_d).sum(-1)
    k = (inv_d @ slots.w2[:, :, None])[..., 0]
    beta = price[:, None] * s / (1.0 + price[:, None] * k)
    e_c, snr, leak, lam1_x = _covert_terms(slots, inv_d, beta)
    if slots.lam_e.shape[-1]:
        gap = np.maximum(nu_e - slots.lam_e, 1e-12 * slots.scale[:, None])
        t1, t2 = (slots.z2 / gap).sum(-1, keepdims=True), (slots.z2 / gap**2).sum(-1, keepdims=True)
        e_e, masking = (slots.lam_e * slots.z2 / gap**2).sum(-1, keepdims=True) / t2, t1 * t1 / t2
    else:
        e_e = masking = 0.0 * mu
    share, value = power_split(e_c, e_e, snr, leak, masking, rho)
    return _Member(np.nan_to_num(value, nan=-np.inf), share, mu, beta, nu_e, price[:, None], lam1_x)


def _dual_pick(slots: _Slots, u: np.ndarray, rho: float) -> np.ndarray:
    """The candidate ``u`` (K, G, 2) of least dual value, per slot (K, 2)."""
    lam1, price = np.exp(u[..., 0]), np.exp(u[..., 1])
    a = (
        _diag(slots.lam)[:, None]
        + lam1[..., None, None] * _outer(slots.c)[:, None]
        - price[..., None, None] * _outer(slots.w)[:, None]
    )
    top = np.linalg.eigvalsh(a)[..., -1]
    if slots.lam_e.shape[-1]:
        b = _diag(slots.lam_e)[:, None] + (rho * price)[..., None, None] * _outer(slots.z)[:, None]
        top = np.maximum(top, np.linalg.eigvalsh(b)[..., -1])
    value = np.maximum(top, 0.0) + rho * price + _rate_dual(lam1)
    return np.take_along_axis(u, np.argmin(value, axis=-1)[:, None, None], axis=1)[:, 0]


def _maximize(evaluate: Any, lo: np.ndarray, hi: np.ndarray) -> _Member:
    """The best member over ``u`` in ``[lo, hi]`` (K,) per slot: a grid, zooms around its best, and
    a parabolic step through the last three (kept only where it is better)."""
    u = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, _GRID)
    step = (hi - lo) / (_GRID - 1)
    best, value = _pick(u, evaluate(u))
    offsets = np.linspace(-1.0, 1.0, 2 * _ZOOM + 1)
    for _ in range(_ROUNDS):
        u = np.clip(best[:, None] + step[:, None] * offsets, lo[:, None], hi[:, None])
        best, value = _pick(u, evaluate(u))
        step = step / _ZOOM
    u = np.clip(best[:, None] + step[:, None] * np.array([-1.0, 0.0, 1.0]), lo[:, None], hi[:, None])
    three = evaluate(u).value
    curve = three[:, 0] - 2.0 * three[:, 1] + three[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = best + 0.5 * step * (three[:, 0] - three[:, 2]) / curve
    vertex = np.where((curve < 0) & np.isfinite(vertex), np.clip(vertex, best - step, best + step), best)
    final = evaluate(np.stack([best, vertex], -1))
    pick = np.argmax(final.value, axis=-1)[:, None]
    return _Member(*(np.take_along_axis(a, pick, axis=-1) for a in final))


def _search(score: Any, lo: np.ndarray, hi: np.ndarray, min_step: float) -> np.ndarray:
    """The maximizer (K,) of a unimodal ``score(u)`` (K, G) over ``[lo, hi]`` per slot: a grid of
    :data:`_POINTS`, then zooms of as many points around the best (for a unimodal score the
    maximizer lies within one step of it) until the slot's step is below ``min_step``, then the
    vertex of the parabola through the best point and its two neighbours where that scores higher.
    A slot's result does not depend on the other rows of the batch."""
    rows = np.arange(len(lo))
    ticks = _TICKS
    u, step = lo[:, None] + (hi - lo)[:, None] * ticks, (hi - lo) / (_POINTS - 1)
    values = score(u)
    grid, best_i = u, np.argmax(values, axis=-1)
    active = step > min_step
    while bool(active.any()):
        best = grid[rows, best_i]
        step = np.where(active, step * (2.0 / (_POINTS - 1)), step)
        u = np.minimum(
            np.maximum(best[:, None] + (step * (_POINTS - 1) / 2.0)[:, None] * (2.0 * ticks - 1.0), lo[:, None]),
            hi[:, None],
        )
        new = score(u)
        # a finished slot keeps its last grid and values: the same as if it had been alone
        grid, values = np.where(active[:, None], u, grid), np.where(active[:, None], new, values)
        best_i = np.argmax(values, axis=-1)
        active = active & (step > min_step)
    best = grid[rows, best_i]
    inner = np.clip(best_i, 1, _POINTS - 2)
    left, mid, right = values[rows, inner - 1], values[rows, inner], values[rows, inner + 1]
    h = grid[rows, inner + 1] - grid[rows, inner]
    curve = left - 2.0 * mid + right
    vertex = grid[rows, inner] + 0.5 * h * (left - right) / curve
    vertex = np.where(
        (curve < 0) & (vertex == vertex),
        np.minimum(np.maximum(vertex, grid[rows, inner - 1]), grid[rows, inner + 1]),
        best,
    )
    both = np.stack([best, vertex], -1)
    return both[rows, np.argmax(score(both), axis=-1)]


def _pick(u: np.ndarray, member: _Member) -> tuple[np.ndarray, np.ndarray]:
    i = np.argmax(member.value, axis=-1)[:, None]
    return np.take_along_axis(u, i, axis=-1)[:, 0], np.take_along_axis(member.value, i, axis=-1)[:, 0]


def _polish(energy: np.ndarray, g_c: np.ndarray, g_w: np.ndarray, complement: np.ndarray, rho: float,
            w_c: np.ndarray, w_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A local ascent (SLSQP, analytic gradients) of each slot's problem from the beams ``w_c, w_e``
    (K, N) at unit power, in the units where the rate weighs 1 nat: ``energy`` (K, N, N) is ``R'``,
    ``g_c`` (K, N) the user's and ``g_w`` (K, G, N) the Warden's channels per unit SNR at G directions,
    the energy beam kept in the span of ``complement`` (K, N, N-1).  Over a disc the optimum can have
    more active Warden directions than the families hold; the ascent goes on from their best candidate
    (docs/beams.md).  The returned beams are covert at the G directions only: the caller makes them
    covert over the disc.  Each slot alone: the result does not depend on its batch."""
    out_c, out_e = w_c.copy(), w_e.copy()
    for k in range(len(g_c)):
        out_c[k], out_e[k] = _ascend(energy[k], g_c[k], g_w[k], complement[k], rho, w_c[k], w_e[k])
    return out_c, out_e


def _ascend(r: np.ndarray, g_c: np.ndarray, g_w: np.ndarray, b: np.ndarray, rho: float, w_c: np.ndarray,
            w_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_polish` of one slot, over ``z = (Re a, Im a, Re v, Im v)`` with ``w_c = a``, ``w_e = B v``."""
    from scipy.optimize import minimize

    n = len(g_c)
    # each covert constraint per unit of its Warden's gain: all O(rho), however strong the channel
    unit = 1.0 / np.sqrt(_abs2(g_w).sum(-1))
    warden, warden_e, r_e = unit[:, None] * g_w.conj(), unit[:, None] * (g_w.conj() @ b), b.conj().T @ r @ b

    def split(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return z[:n] + 1j * z[n : 2 * n], z[2 * n : 3 * n - 1] + 1j * z[3 * n - 1 :]

    def pack(a: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.concatenate([a.real, a.imag, v.real, v.imag])

    def objective(z: np.ndarray) -> tuple[float, np.ndarray]:  # minus a^H R' a + v^H R~ v + ln(1 + |g_c^H a|^2)
        a, v = split(z)
        ra, rv, s = r @ a, r_e @ v, g_c.conj() @ a
        value = np.vdot(a, ra).real + np.vdot(v, rv).real + math.log1p(abs(s) ** 2)
        return -value, -2.0 * pack(ra + g_c * s / (1.0 + abs(s) ** 2), rv)

    def covert(z: np.ndarray) -> np.ndarray:  # rho (|g_k^H w_e|^2 + 1) - |g_k^H w_c|^2 >= 0, per unit gain
        a, v = split(z)
        return rho * (_abs2(warden_e @ v) + unit**2) - _abs2(warden @ a)

    def covert_jac(z: np.ndarray) -> np.ndarray:
        a, v = split(z)
        da, dv = 2.0 * (warden @ a).conj()[:, None] * warden, 2.0 * rho * (warden_e @ v).conj()[:, None] * warden_e
        return np.concatenate([-da.real, da.imag, dv.real, -dv.imag], axis=1)

    found = minimize(objective, pack(w_c, b.conj().T @ w_e), jac=True, method="SLSQP",
                     options={"maxiter": 300, "ftol": 1e-12},
                     constraints=[{"type": "ineq", "fun": lambda z: 1.0 - z @ z, "jac": lambda z: -2.0 * z},
                                  {"type": "ineq", "fun": covert, "jac": covert_jac}])
    a, v = split(found.x)
    scale = 1.0 / max(1.0, math.sqrt(found.x @ found.x))  # into the budget, if SLSQP left it a hair over
    return scale * a, scale * (b @ v)
