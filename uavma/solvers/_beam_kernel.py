"""The beam solver of one slot, compiled (numba): :mod:`uavma.solvers.beams`' method, slot by slot.

docs/beams.md derives the method; in brief.  In units where ``sigma^2 = p_max = 1`` and the rate
weighs 1 nat, with ``R'`` the nodes' Gram matrix, ``g_c`` the covert user's and ``g_w`` the Warden's
channel, the relaxation of the slot's problem is tight and its Lagrange dual says that at the
optimum (multipliers ``nu`` of the power, ``lambda`` of the covert constraint)

- the energy beam is the top eigenvector of ``P R' P + rho lambda P g_w g_w^H P`` (``P`` the
  projector onto the complement of ``g_c``), with eigenvalue ``nu``;
- the covert beam is ``(nu - R' + lambda g_w g_w^H)^-1 g_c``;
- the covert share of the power is the closed form of :func:`uavma.solvers._split.split_value`.

In the eigenbasis of ``P R' P`` both ``lambda`` and the energy beam are explicit functions of
``nu``, so the optimum lies on a one-parameter family (the *masking* family), O(N) per member; the
family's own dual bound is unimodal in ``u = log(nu - lambda_max)``, and a grid with zooms finds
its minimizer.  Where the bound and the member's value do not meet, the *null* family (no masking:
the covert beam carries all the power) and a grid search of the 2-D dual follow.

Every function here works on one slot; :func:`solve_rows` loops over the rows of a batch, and the
slot solver's kernel (:mod:`uavma.solvers._slot_kernel`) calls :func:`solve_one` for each of its
arrays.  A row's answer never depends on the other rows.
"""

from __future__ import annotations

import math

import numpy as np

from uavma._jit import njit
from uavma.solvers._split import split_at, split_value

#: Every function here: compiled on first use, cached on disk, NumPy's semantics for a division by 0.
_kernel = njit(cache=True, error_model="numpy")

#: Points of the masking family's search grid (a golden-section search of the best point's
#: bracket follows).
_POINTS = 17
_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)
#: Grid points of a family's value search, then zoom rounds of ``2 * _ZOOM + 1`` points, each
#: shrinking the step by ``_ZOOM``, and a last parabolic step through the best three.
_GRID = 32
_ROUNDS = 5
_ZOOM = 4
#: Relative duality gap below which a slot counts as solved; above it the next method runs.
_GAP = 1e-7
#: The dual search: a grid of _DUAL_GRID^2 multiplier pairs, then zooms of 5 x 5 that halve the step.
_DUAL_GRID = 12
_DUAL_ROUNDS = 24

# the families of a value search
_MASKING = 0
_NULL = 1


@_kernel
def _abs2(z):
    return z.real * z.real + z.imag * z.imag


@_kernel
def atom_channel(amp, phase, x, out):
    """``out[i, n] = amp_i e^{j phase_i x_n}``: the channels (E, N) of entities with path gain
    ``amp_i^2`` and ``phase_i = 2 pi c_i / lambda`` at antennas ``x`` (N)."""
    for i in range(amp.shape[0]):
        for n in range(x.shape[0]):
            a = phase[i] * x[n]
            out[i, n] = amp[i] * complex(math.cos(a), math.sin(a))


# ---------------------------------------------------------------------------------------------
# the slot in the eigenbases (``_Slot``: a tuple of arrays, see _prepare)


@_kernel
def _complement(v):
    """An orthonormal basis (N, N-1) of the orthogonal complement of ``v``: the last N-1 columns of
    the Householder reflection that maps ``v`` onto the first axis."""
    n = v.shape[0]
    norm = 0.0
    for i in range(n):
        norm += _abs2(v[i])
    norm = math.sqrt(norm)
    u = np.empty(n, np.complex128)
    for i in range(n):
        u[i] = v[i] / norm
    first = u[0]
    size = abs(first)
    u[0] += first / max(size, 1e-300) + (1.0 if first == 0 else 0.0)  # the phase of v_0: no cancellation
    norm = 0.0
    for i in range(n):
        norm += _abs2(u[i])
    norm = math.sqrt(norm)
    for i in range(n):
        u[i] /= norm
    out = np.empty((n, n - 1), np.complex128)
    for i in range(n):
        for j in range(1, n):
            out[i, j - 1] = (1.0 if i == j else 0.0) - 2.0 * u[i] * u[j].conjugate()
    return out


@_kernel
def _prepare(gram, g_c, g_w):
    """Eigenbases of ``R'`` and of ``R'`` on the complement of ``g_c``, and the channels in them:
    ``(lam, basis, c, w, w2, products, lam_e, basis_e, z, z2, scale)``."""
    n = g_c.shape[0]
    lam, basis = np.linalg.eigh(gram)
    c = np.zeros(n, np.complex128)
    w = np.zeros(n, np.complex128)
    for k in range(n):
        for i in range(n):
            c[k] += basis[i, k].conjugate() * g_c[i]
            w[k] += basis[i, k].conjugate() * g_w[i]
    w2 = np.empty(n)
    products = np.empty((n, 4))
    for k in range(n):
        w2[k] = _abs2(w[k])
        wc = w[k].conjugate() * c[k]
        products[k, 0], products[k, 1], products[k, 2], products[k, 3] = _abs2(c[k]), w2[k], wc.real, wc.imag
    m = n - 1
    if m > 0:
        comp = _complement(g_c)
        reduced = np.zeros((m, m), np.complex128)
        for a in range(m):
            for b in range(m):
                acc = 0j
                for i in range(n):
                    row = 0j
                    for j in range(n):
                        row += gram[i, j] * comp[j, b]
                    acc += comp[i, a].conjugate() * row
                reduced[a, b] = acc
        lam_e, vec_e = np.linalg.eigh(reduced)
        basis_e = np.zeros((n, m), np.complex128)
        for i in range(n):
            for k in range(m):
                for a in range(m):
                    basis_e[i, k] += comp[i, a] * vec_e[a, k]
        z = np.zeros(m, np.complex128)
        ww = 0.0
        for i in range(n):
            ww += _abs2(g_w[i])
        for k in range(m):
            for i in range(n):
                z[k] += basis_e[i, k].conjugate() * g_w[i]
        # a Warden channel along the covert user's leaves nothing to mask with: a tiny component on the
        # top direction keeps the family's formulas finite (it changes the problem by ~1e-24)
        tiny = 1e-12 * math.sqrt(ww)
        if abs(z[m - 1]) < tiny:
            z[m - 1] = tiny
        z2 = np.empty(m)
        for k in range(m):
            z2[k] = _abs2(z[k])
    else:
        lam_e, basis_e, z, z2 = np.zeros(0), np.zeros((n, 0), np.complex128), np.zeros(0, np.complex128), np.zeros(0)
    return lam, basis, c, w, w2, products, lam_e, basis_e, z, z2, max(lam[n - 1], 1e-9)


@_kernel
def _safe(d, scale):
    """``d`` away from 0 by at least 1e-14 of the scale (a pole of the covert direction)."""
    tiny = 1e-14 * scale
    return tiny if abs(d) < tiny else d


@_kernel
def _rate_dual(lam1):
    """``max_g ln(1 + g) - lam1 g`` over g >= 0: the rate's part of the dual function."""
    g = 1.0 / lam1 - 1.0
    if not g > 0.0 and g == g:
        g = 0.0
    return math.log1p(g) - lam1 * g


@_kernel
def _covert_terms(slot, mu, beta):
    """Energy, SNR and Warden leak per unit power of the covert direction ``x = (c - beta w) / (mu - Lambda)``
    and ``lam1 = 1 / Re c^H x``, component by component (expanded into sums the terms would cancel
    near a pole, where the optimum often is)."""
    lam, c, w, scale = slot[0], slot[2], slot[3], slot[10]
    norm2 = 0.0
    energy = 0.0
    along_c = 0j
    along_w = 0j
    for k in range(lam.shape[0]):
        x = (c[k] - beta * w[k]) / _safe(mu - lam[k], scale)
        x2 = _abs2(x)
        norm2 += x2
        energy += x2 * lam[k]
        along_c += c[k].conjugate() * x
        along_w += w[k].conjugate() * x
    return energy / norm2, _abs2(along_c) / norm2, _abs2(along_w) / norm2, 1.0 / along_c.real


@_kernel
def _cap(leak, masking, rho):
    """The covert cap on the share ``p``: ``p leak <= rho ((1 - p) masking + 1)`` (NaN propagates)."""
    cap = rho * (masking + 1.0) / max(leak + rho * masking, 1e-300)
    return cap if (cap != cap or cap < 1.0) else 1.0


@_kernel
def _masking_bound(slot, log_delta, rho):
    """The dual bound of the masking family's member at ``nu = max eig + e^log_delta``, +inf where its
    multipliers are not a dual point (``c^H M^-1 c`` by Sherman-Morrison from real sums)."""
    lam, products, lam_e, z2 = slot[0], slot[5], slot[6], slot[9]
    m = lam_e.shape[0]
    nu = lam_e[m - 1] + math.exp(log_delta)
    t = 0.0
    for k in range(m):
        t += z2[k] / (nu - lam_e[k])
    price = 1.0 / (rho * t)
    s0 = s1 = s2 = s3 = 0.0
    negative = 0
    for k in range(lam.shape[0]):
        d = nu - lam[k]
        if d <= 0:
            negative += 1
        inv = 1.0 / d
        s0 += inv * products[k, 0]
        s1 += inv * products[k, 1]
        s2 += inv * products[k, 2]
        s3 += inv * products[k, 3]
    secular = 1.0 + price * s1
    quad = s0 - price * (s2 * s2 + s3 * s3) / secular  # c^H M^-1 c
    # M = D + price w w^H is positive definite iff D is, or D has one negative entry and secular < 0
    bound = nu + rho * price + _rate_dual(1.0 / quad)
    ok = quad > 0 and (negative == 0 or (negative == 1 and secular < 0))
    return bound if ok and bound == bound else math.inf


@_kernel
def _masking_member(slot, log_delta, rho):
    """Both beams on: ``nu = max eig + e^log_delta`` gives the energy direction ``(nu - Lambda_e)^-1 z``,
    the masking multiplier ``1 / (rho z^H (nu - Lambda_e)^-1 z)`` and the covert direction ``M^-1 c``.
    A member is ``(value, share, mu, beta, nu_e, price, lam1, e_c, e_e, snr)``."""
    lam, w, w2, lam_e, z2, scale = slot[0], slot[3], slot[4], slot[6], slot[9], slot[10]
    c = slot[2]
    m = lam_e.shape[0]
    nu = lam_e[m - 1] + math.exp(log_delta)
    t1 = t2 = tl = 0.0
    for k in range(m):
        inv = 1.0 / (nu - lam_e[k])
        t1 += inv * z2[k]
        t2 += inv * inv * z2[k]
        tl += inv * inv * lam_e[k] * z2[k]
    price = 1.0 / (rho * t1)
    s = 0j
    kk = 0.0
    for k in range(lam.shape[0]):
        inv_d = 1.0 / _safe(nu - lam[k], scale)
        s += w[k].conjugate() * c[k] * inv_d
        kk += inv_d * w2[k]
    beta = price * s / (1.0 + price * kk)  # Sherman-Morrison
    e_c, snr, leak, lam1 = _covert_terms(slot, nu, beta)
    e_e = tl / t2
    share, value = split_value(e_c, e_e, snr, _cap(leak, t1 * t1 / t2, rho))
    if value != value:
        value = -math.inf
    return value, share, nu, beta, nu, price, lam1, e_c, e_e, snr


@_kernel
def _null_member(slot, log_delta, rho):
    """No masking: the covert beam ``x = (c - tau s w) / D`` with ``D = mu - Lambda``, ``s = w^H D^-1 c``
    and ``tau`` where the Warden gets exactly ``rho`` of the noise at full power (a root of a
    quadratic; or 0 if it already gets less; or the exact null ``1/k``); the energy beam, if any, on
    the complement's top eigenvector."""
    lam, c, w, w2, lam_e, z2, scale = slot[0], slot[2], slot[3], slot[4], slot[6], slot[9], slot[10]
    n, m = lam.shape[0], lam_e.shape[0]
    mu = (lam[n - 2] if n > 1 else lam[n - 1]) + math.exp(log_delta)
    s = 0j
    kk = pp = qq = 0.0
    pq = 0j
    for k in range(n):
        inv_d = 1.0 / _safe(mu - lam[k], scale)
        p, q = c[k] * inv_d, w[k] * inv_d
        s += w[k].conjugate() * p
        kk += inv_d * w2[k]
        pp += _abs2(p)
        qq += _abs2(q)
        pq += p.conjugate() * q
    ss = _abs2(s)
    # |s|^2 (1 - tau k)^2 = rho ||p - tau s q||^2, a quadratic in tau
    a2 = ss * (kk * kk - rho * qq)
    a1 = 2.0 * (rho * (s * pq).real - ss * kk)
    a0 = ss - rho * pp
    disc = math.sqrt(max(a1 * a1 - 4.0 * a2 * a0, 0.0))
    if m > 0:
        nu_e, e_e, masking = lam_e[m - 1], lam_e[m - 1], z2[m - 1]
    else:
        nu_e, e_e, masking = 0.0, 0.0, 0.0
    root = -0.5 * (a1 + math.copysign(disc, a1))  # the stable pair: root / a2 and a0 / root
    best = (-math.inf, 0.0, mu, 0j, nu_e, 0.0, 0.0, 0.0, e_e, 0.0)
    for i in range(4):
        tau = 0.0 if i == 0 else (root / a2 if i == 1 else (a0 / root if i == 2 else 1.0 / kk))
        if not math.isfinite(tau):
            tau = 0.0
        e_c, snr, leak, lam1 = _covert_terms(slot, mu, tau * s)
        share, value = split_value(e_c, e_e, snr, _cap(leak, masking, rho))
        if value != value:
            value = -math.inf
        price = tau / (1.0 - tau * kk)
        if i == 0 or value >= best[0]:
            best = (value, share, mu, tau * s, nu_e, price, lam1, e_c, e_e, snr)
    return best


@_kernel
def _member(kind, slot, u, rho):
    if kind == _MASKING:
        return _masking_member(slot, u, rho)
    return _null_member(slot, u, rho)


# ---------------------------------------------------------------------------------------------
# the searches


@_kernel
def _search(slot, lo, hi, min_step, rho):
    """The minimizer of the masking family's dual bound (unimodal in ``u``) over ``[lo, hi]``: a grid
    of :data:`_POINTS`, then a golden-section search of the bracket around its best point (the
    minimizer lies within one step of it) down to ``min_step``, and the vertex of the parabola through
    the best point and its neighbours where that is lower."""
    step = (hi - lo) / (_POINTS - 1)
    best, best_value = lo, math.inf
    for q in range(_POINTS):
        u = lo + (hi - lo) * (q / (_POINTS - 1))
        v = _masking_bound(slot, u, rho)
        if v < best_value or q == 0:
            best, best_value = u, v
    a, b = max(best - step, lo), min(best + step, hi)
    c1, c2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    v1, v2 = _masking_bound(slot, c1, rho), _masking_bound(slot, c2, rho)
    while b - a > min_step:
        if v1 <= v2:  # the minimizer is in [a, c2]
            if v1 < best_value:
                best, best_value = c1, v1
            b, c2, v2 = c2, c1, v1
            c1 = b - _GOLDEN * (b - a)
            v1 = _masking_bound(slot, c1, rho)
        else:
            if v2 < best_value:
                best, best_value = c2, v2
            a, c1, v1 = c1, c2, v2
            c2 = a + _GOLDEN * (b - a)
            v2 = _masking_bound(slot, c2, rho)
    for u, v in ((c1, v1), (c2, v2)):
        if v < best_value:
            best, best_value = u, v
    # the vertex of the parabola through the best point and its neighbours at half the bracket
    h = 0.5 * (b - a)
    left, right = _masking_bound(slot, best - h, rho), _masking_bound(slot, best + h, rho)
    curve = left - 2.0 * best_value + right
    if curve > 0:
        vertex = best + 0.5 * h * (left - right) / curve
        if vertex == vertex and abs(vertex - best) <= h:
            v = _masking_bound(slot, vertex, rho)
            if v < best_value:
                best = vertex
    return best


@_kernel
def _maximize(kind, slot, lo, hi, rho):
    """The best member of a family over ``u`` in ``[lo, hi]``: a grid, zooms around its best, and a
    parabolic step through the last three (kept only where it is better)."""
    step = (hi - lo) / (_GRID - 1)
    best, value = lo, -math.inf
    for q in range(_GRID):
        u = lo + (hi - lo) * (q / (_GRID - 1))
        v = _member(kind, slot, u, rho)[0]
        if v > value or q == 0:
            best, value = u, v
    for _ in range(_ROUNDS):
        centre = best
        first = True
        for q in range(2 * _ZOOM + 1):
            u = min(max(centre + step * (q / _ZOOM - 1.0), lo), hi)
            v = _member(kind, slot, u, rho)[0]
            if v > value or first:
                best, value, first = u, v, False
        step = step / _ZOOM
    left = _member(kind, slot, min(max(best - step, lo), hi), rho)[0]
    mid = _member(kind, slot, min(max(best, lo), hi), rho)[0]
    right = _member(kind, slot, min(max(best + step, lo), hi), rho)[0]
    curve = left - 2.0 * mid + right
    vertex = best
    if curve < 0:
        v = best + 0.5 * step * (left - right) / curve
        if math.isfinite(v):
            vertex = min(max(v, best - step), best + step)
    at_best = _member(kind, slot, best, rho)
    at_vertex = _member(kind, slot, vertex, rho)
    return at_vertex if at_vertex[0] > at_best[0] else at_best


@_kernel
def _dual_value(slot, log_lam1, log_price, rho, a, b):
    """The dual function at ``(lam1, price) = exp(...)`` (``a``, ``b``: scratch of A's and B's shape)."""
    lam, c, w, lam_e, z = slot[0], slot[2], slot[3], slot[6], slot[8]
    lam1, price = math.exp(log_lam1), math.exp(log_price)
    n, m = lam.shape[0], lam_e.shape[0]
    for i in range(n):
        for j in range(n):
            a[i, j] = lam1 * c[i] * c[j].conjugate() - price * w[i] * w[j].conjugate()
        a[i, i] += lam[i]
    top = np.linalg.eigvalsh(a)[n - 1]
    if m > 0:
        for i in range(m):
            for j in range(m):
                b[i, j] = rho * price * z[i] * z[j].conjugate()
            b[i, i] += lam_e[i]
        top = max(top, np.linalg.eigvalsh(b)[m - 1])
    return max(top, 0.0) + rho * price + _rate_dual(lam1)


@_kernel
def _dual_search(slot, rho):
    """For a slot whose gap the families left open: minimize the convex dual function over
    ``(log lam1, log price)`` by a grid and zooms, and take the top eigenvectors of ``A`` and ``B``
    there as the beam directions."""
    lam, c, w, w2, lam_e, z, z2, scale = slot[0], slot[2], slot[3], slot[4], slot[6], slot[8], slot[9], slot[10]
    n, m = lam.shape[0], lam_e.shape[0]
    cc = 0.0
    ww = 0.0
    for k in range(n):
        cc += _abs2(c[k])
        ww += w2[k]
    ww = max(ww, 1e-300)
    lo0, lo1 = -math.log1p(cc), math.log(1e-10 * scale / ww)  # lam1 = 1 / (1 + SNR)
    hi0, hi1 = 0.0, math.log(1e6 * scale / ww)
    a = np.empty((n, n), np.complex128)
    b = np.empty((m, m), np.complex128)
    best0, best1, best_value = lo0, lo1, math.inf
    for i in range(_DUAL_GRID):
        for j in range(_DUAL_GRID):
            u0 = lo0 + (hi0 - lo0) * (i / (_DUAL_GRID - 1))
            u1 = lo1 + (hi1 - lo1) * (j / (_DUAL_GRID - 1))
            v = _dual_value(slot, u0, u1, rho, a, b)
            if v < best_value:
                best0, best1, best_value = u0, u1, v
    step0, step1 = (hi0 - lo0) / (_DUAL_GRID - 1), (hi1 - lo1) / (_DUAL_GRID - 1)
    for _ in range(_DUAL_ROUNDS):
        c0, c1 = best0, best1
        best_value = math.inf
        for i in range(5):
            for j in range(5):
                u0 = min(max(c0 + step0 * (i / 2.0 - 1.0), lo0), hi0)
                u1 = min(max(c1 + step1 * (j / 2.0 - 1.0), lo1), hi1)
                v = _dual_value(slot, u0, u1, rho, a, b)
                if v < best_value:
                    best0, best1, best_value = u0, u1, v
        step0, step1 = step0 / 2.0, step1 / 2.0
    lam1, price = math.exp(best0), math.exp(best1)
    for i in range(n):
        for j in range(n):
            a[i, j] = lam1 * c[i] * c[j].conjugate() - price * w[i] * w[j].conjugate()
        a[i, i] += lam[i]
    mu = np.linalg.eigvalsh(a)[n - 1]
    nu_e = 0.0
    if m > 0:
        for i in range(m):
            for j in range(m):
                b[i, j] = rho * price * z[i] * z[j].conjugate()
            b[i, i] += lam_e[i]
        nu_e = np.linalg.eigvalsh(b)[m - 1]
    s = 0j
    kk = 0.0
    for k in range(n):
        inv_d = 1.0 / _safe(mu - lam[k], scale)
        s += w[k].conjugate() * c[k] * inv_d
        kk += inv_d * w2[k]
    beta = price * s / (1.0 + price * kk)
    e_c, snr, leak, lam1_x = _covert_terms(slot, mu, beta)
    e_e = masking = 0.0
    if m > 0:
        t1 = t2 = tl = 0.0
        for k in range(m):
            gap = max(nu_e - lam_e[k], 1e-12 * scale)
            t1 += z2[k] / gap
            t2 += z2[k] / (gap * gap)
            tl += lam_e[k] * z2[k] / (gap * gap)
        e_e, masking = tl / t2, t1 * t1 / t2
    share, value = split_value(e_c, e_e, snr, _cap(leak, masking, rho))
    if value != value:
        value = -math.inf
    return value, share, mu, beta, nu_e, price, lam1_x, e_c, e_e, snr


@_kernel
def _dual_bound(slot, member, rho):
    """An upper bound on the slot's optimum from the member's own multipliers (+inf where they do not
    form a dual point): ``max(lmax(A), lmax(B)) + rho price + rate part`` (docs/beams.md)."""
    lam, w2, lam_e, z2 = slot[0], slot[4], slot[6], slot[9]
    mu, price, lam1 = member[2], member[5], member[6]
    negative = 0
    t = 0.0
    for k in range(lam.shape[0]):
        d = mu - lam[k]
        if d <= 0:
            negative += 1
        t += w2[k] / d
    secular = 1.0 + price * t
    definite = negative == 0 or (negative == 1 and secular < 0)
    below = True
    if lam_e.shape[0] > 0:
        t = 0.0
        for k in range(lam_e.shape[0]):
            gap = mu - lam_e[k]
            if not gap > 0:
                below = False
            else:
                t += z2[k] / gap
        below = below and 1.0 - rho * price * t >= -1e-9
    valid = definite and below and price >= 0 and lam1 > 0 and math.isfinite(lam1)
    bound = max(mu, 0.0) + rho * price + _rate_dual(lam1)
    return bound if valid else math.inf


@_kernel
def _best(slot, rho, step, dual_search):
    """The best member and an upper bound on the optimum: the masking family, then, where its own
    multipliers leave a duality gap, the family's value search, the null family and (with
    ``dual_search``) the dual search."""
    lam, w2, z2, scale = slot[0], slot[4], slot[9], slot[10]
    n = lam.shape[0]
    zz = 0.0
    for k in range(z2.shape[0]):
        zz += z2[k]
    ww = 0.0
    for k in range(n):
        ww += w2[k]
    best = (-math.inf, 0.0, 0.0, 0j, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    bound = math.inf
    # lambda ~ delta / (rho |z_top|^2) for small delta = nu - max eig: the range starts where
    # lambda |h_w|^2 is 1e-6 of R's scale, however weak the masking direction is
    lo = math.log(scale * min(1e-10, 1e-6 * rho * zz / max(ww, 1e-300)) + 1e-300)
    hi = math.log(1e6 * scale)
    if n > 1:
        u = _search(slot, lo, hi, step, rho)
        best = _masking_member(slot, u, rho)
        bound = _masking_bound(slot, u, rho)
    for method in range(3 if dual_search else 2):
        if n == 1 and method == 0:
            continue
        value = best[0]
        if math.isfinite(value) and bound - value <= _GAP * max(abs(value), 1e-300):
            break
        if method == 0:
            found = _maximize(_MASKING, slot, lo, hi, rho)
        elif method == 1:
            found = _maximize(_NULL, slot, math.log(1e-10 * scale), math.log(1e6 * scale), rho)
        else:
            found = _dual_search(slot, rho)
        found_bound = _dual_bound(slot, found, rho)
        if found[0] >= best[0]:
            best = found
        bound = min(bound, found_bound)
    return best, max(bound, best[0])


@_kernel
def _directions(slot, member):
    """The member's unit beam directions ``(u_c, u_e)`` in antenna coordinates."""
    lam, basis, c, w, lam_e, basis_e, z, scale = slot[0], slot[1], slot[2], slot[3], slot[6], slot[7], slot[8], slot[10]
    n, m = lam.shape[0], lam_e.shape[0]
    mu, beta, nu_e = member[2], member[3], member[4]
    u_c = np.zeros(n, np.complex128)
    for k in range(n):
        x = (c[k] - beta * w[k]) / _safe(mu - lam[k], scale)
        for i in range(n):
            u_c[i] += basis[i, k] * x
    u_e = np.zeros(n, np.complex128)
    if m > 0:
        top = nu_e - lam_e[m - 1] <= 1e-12 * scale  # the energy beam on the top eigenvector itself
        for k in range(m):
            y = (1.0 if k == m - 1 else 0.0) if top else z[k] / (nu_e - lam_e[k])
            for i in range(n):
                u_e[i] += basis_e[i, k] * y
        _normalize(u_e)
    _normalize(u_c)
    return u_c, u_e


@_kernel
def _normalize(v):
    norm = 0.0
    for i in range(v.shape[0]):
        norm += _abs2(v[i])
    norm = math.sqrt(norm)
    for i in range(v.shape[0]):
        v[i] /= norm


@_kernel
def _inner(h, i, v):
    """``h_i^H v``."""
    acc = 0j
    for n in range(v.shape[0]):
        acc += h[i, n].conjugate() * v[n]
    return acc


@_kernel
def solve_one(h, h_w, nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max, noise, rho, step,
              dual_search, out_c, out_e):
    """The beams of one slot with channels ``h`` (E, N) (the nodes ``[0, nodes)``, the covert user
    ``user``) and the Warden's channel ``h_w`` (N), into ``out_c, out_e``; returns
    ``(value, bound, warden_price, interference_price, e_c, e_e, snr, share)``: the slot's objective
    and its upper bound (SPEC §6 normalization), the multipliers of the covert constraint (per unit
    rho) and of ``h_c^H w_e = 0``, and what re-splitting the power needs (:func:`rescale`): the
    two directions' energy and the user's SNR per unit power, and the covert share.  ``dual_search``:
    whether the 2-D dual search may follow the families (:func:`_best`)."""
    n = h.shape[1]
    gram = np.zeros((n, n), np.complex128)
    for m in range(nodes):
        for a in range(n):
            for b in range(n):
                gram[a, b] += h[m, a] * h[m, b].conjugate()
    if energy_only:  # energy only: one beam, unrestricted, on R's top eigenvector
        lam, vec = np.linalg.eigh(gram)
        for i in range(n):
            out_c[i] = 0j
            out_e[i] = math.sqrt(p_max) * vec[i, n - 1]
        value = energy_weight * p_max * lam[n - 1]
        return value, value, 0.0, 0j, 0.0, 0.0, 0.0, 0.0
    for a in range(n):
        for b in range(n):
            gram[a, b] *= to_energy
    g_c = np.empty(n, np.complex128)
    g_w = np.empty(n, np.complex128)
    for i in range(n):
        g_c[i] = gain * h[user, i]
        g_w[i] = gain * h_w[i]
    slot = _prepare(gram, g_c, g_w)
    best, bound = _best(slot, rho, step, dual_search)
    u_c, u_e = _directions(slot, best)
    share = best[1]
    for i in range(n):
        out_c[i] = math.sqrt(p_max * share) * u_c[i]
        out_e[i] = math.sqrt(p_max * (1.0 - share)) * u_e[i]
    back = 1.0 / to_nats
    # the multipliers, for the envelope theorem (the Planner): the covert constraint is
    # |h_w^H w_c|^2 <= rho (|h_w^H w_e|^2 + sigma^2), i.e. rho_w <= rho with rho_w's denominator zeta0
    hw_e = 0j
    for i in range(n):
        hw_e += h_w[i].conjugate() * out_e[i]
    price = best[5] * back / noise  # per W of Warden power
    # stationarity in w_e: a_E R w_e + price rho H_w w_e - nu w_e - xi h_c = 0, projected on h_c
    xi = 0j
    hc2 = 0.0
    for i in range(n):
        hc2 += _abs2(h[user, i])
    for m in range(nodes):
        hm_e = _inner(h, m, out_e)
        proj = 0j
        for i in range(n):
            proj += h[user, i].conjugate() * h[m, i]
        xi += energy_weight * hm_e * proj
    proj = 0j
    for i in range(n):
        proj += h[user, i].conjugate() * h_w[i]
    xi += price * rho * hw_e * proj
    xi /= hc2
    return best[0] * back, bound * back, price * (_abs2(hw_e) + noise), xi, best[7], best[8], best[9], share


@_kernel
def warden_ratio(h_w, noise, w_c, w_e):
    """The Warden's ratio ``|h_w^H w_c|^2 / (|h_w^H w_e|^2 + sigma^2)``."""
    leak = 0j
    mask = 0j
    for i in range(w_c.shape[0]):
        leak += h_w[i].conjugate() * w_c[i]
        mask += h_w[i].conjugate() * w_e[i]
    return _abs2(leak) / (_abs2(mask) + noise)


@_kernel
def rescale(ratio, rho, out_c, out_e, e_c, e_e, snr, share, to_nats):
    """Where the Warden's ratio exceeds ``rho`` (rounding, or what a grid of directions left), scale
    ``w_c`` down to it and give the freed power to ``w_e`` (which only adds masking); returns the value
    at the new share, or NaN where nothing changed."""
    if not ratio > rho:
        return math.nan
    n = out_c.shape[0]
    scale = math.sqrt(min(rho / max(ratio, 1e-300), 1.0))
    power_c = power_e = 0.0
    for i in range(n):
        power_c += _abs2(out_c[i])
        power_e += _abs2(out_e[i])
    grow = math.sqrt((power_e + power_c * (1.0 - scale * scale)) / power_e) if power_e > 0 else 1.0
    for i in range(n):
        out_c[i] *= scale
        out_e[i] *= grow
    return split_at(e_c, e_e, snr, share * scale * scale) / to_nats


@_kernel
def solve_checked(amp, phase, x, warden, args, h, out_c, out_e):
    """The beams of one slot at antennas ``x`` (N) for entities of atoms ``amp, phase`` (E,) (``h`` (E, N):
    scratch), covert at the Warden (column ``warden``); returns ``(value, bound, warden_price,
    interference_price)``.  ``args``: :meth:`uavma.solvers.beams.BeamSolver.kernel_args`."""
    nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max, noise, rho, step = args
    atom_channel(amp, phase, x, h)
    r = solve_one(h, h[warden], nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max, noise, rho,
                  step, True, out_c, out_e)
    value = r[0]
    if not energy_only:
        fixed = rescale(warden_ratio(h[warden], noise, out_c, out_e), rho, out_c, out_e, r[4], r[5], r[6], r[7],
                        to_nats)
        if fixed == fixed:
            value = fixed
    return value, max(r[1], value), r[2], r[3]


@_kernel
def solve_rows(amp, phase, x, warden, args, check, out_c, out_e, out_value, out_bound, out_price, out_xi):
    """:func:`solve_checked` (with ``check``; else :func:`solve_one` alone) for every row k: atoms
    ``amp, phase`` (K, E), antennas ``x`` (K, N)."""
    rows, e = amp.shape
    n = x.shape[1]
    h = np.empty((e, n), np.complex128)
    nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max, noise, rho, step = args
    for k in range(rows):
        if check:
            out_value[k], out_bound[k], out_price[k], out_xi[k] = solve_checked(amp[k], phase[k], x[k], warden, args, h,
                                                                                out_c[k], out_e[k])
        else:
            atom_channel(amp[k], phase[k], x[k], h)
            r = solve_one(h, h[warden], nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max,
                          noise, rho, step, True, out_c[k], out_e[k])
            out_value[k], out_bound[k], out_price[k], out_xi[k] = r[0], r[1], r[2], r[3]
