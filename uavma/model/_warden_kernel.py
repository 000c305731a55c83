"""The worst Warden position of a disc, compiled (numba): the search of :func:`uavma.model.physics.worst_warden`.

In the bound model of :func:`uavma.model.physics.warden_disc` every Warden position of the disc has
path gain at most ``g`` and direction cosine in ``[lo, hi]``; the Warden's ratio at cosine ``c`` is

    rho(c) = g |a(c)^H w_c|^2 / (g |a(c)^H w_e|^2 + sigma^2),   a(c)_n = exp(j k c x_n),  k = 2 pi / lambda.

Its maximum over ``[lo, hi]`` is sought on a grid of :data:`GRID` cosines (each steering vector the
previous one rotated: no sine or cosine per point), then by golden-section search of the brackets
around the grid's :data:`REFINE_TOP` largest ratios and its :data:`REFINE_TOP` weakest maskings
``|a^H w_e|`` (where a narrow peak of the ratio can hide between grid points), :data:`REFINE_STEPS`
steps each.  The beam solver's covert check (:mod:`uavma.solvers._beam_kernel`) and the physics'
evaluation of a plan call the same search, so they find the same worst position.
"""

from __future__ import annotations

import math

import numpy as np

from uavma._jit import njit

#: Cosines of the grid on which the worst Warden position is sought.
GRID = 256
#: Grid points around which the worst case is refined: the largest ratios and the weakest masking.
REFINE_TOP = 3
#: Golden-section steps of each refinement (the bracket shrinks by 0.618 per step).
REFINE_STEPS = 20
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0

_kernel = njit(cache=True, error_model="numpy")


@_kernel
def gains_at(k, c, x, w_c, w_e):
    """``|a(c)^H w_c|^2`` and ``|a(c)^H w_e|^2`` at cosine ``c``."""
    sc = 0j
    se = 0j
    for n in range(x.shape[0]):
        a = k * c * x[n]
        conj = complex(math.cos(a), -math.sin(a))
        sc += conj * w_c[n]
        se += conj * w_e[n]
    return sc.real * sc.real + sc.imag * sc.imag, se.real * se.real + se.imag * se.imag


@_kernel
def grid_gains(k, lo, step, count, x, w_c, w_e, leak, masking):
    """``|a(c_q)^H w_c|^2`` and ``|a(c_q)^H w_e|^2`` at ``c_q = lo + q step``, q < count (into
    ``leak``, ``masking``): the steering vector rotated from one cosine to the next."""
    n = x.shape[0]
    a = np.empty(n, np.complex128)
    rot = np.empty(n, np.complex128)
    for i in range(n):
        p, d = k * lo * x[i], k * step * x[i]
        a[i] = complex(math.cos(p), -math.sin(p))  # conj(a(c))
        rot[i] = complex(math.cos(d), -math.sin(d))
    for q in range(count):
        sc = 0j
        se = 0j
        for i in range(n):
            sc += a[i] * w_c[i]
            se += a[i] * w_e[i]
            a[i] *= rot[i]
        leak[q] = sc.real * sc.real + sc.imag * sc.imag
        masking[q] = se.real * se.real + se.imag * se.imag


@_kernel
def _ratio(g, noise, k, c, x, w_c, w_e):
    leak, masking = gains_at(k, c, x, w_c, w_e)
    return g * leak / (g * masking + noise)


@_kernel
def worst_case(g, lo, hi, k, noise, x, w_c, w_e, leak, masking):
    """``(rho, cosine)``: the worst Warden position of the disc for beams ``w_c, w_e`` (N) at antennas
    ``x`` (N); ``leak``, ``masking`` (:data:`GRID`) scratch, left holding the grid's gains."""
    step = (hi - lo) / (GRID - 1)
    grid_gains(k, lo, step, GRID, x, w_c, w_e, leak, masking)
    ratio = np.empty(GRID)
    for q in range(GRID):
        ratio[q] = g * leak[q] / (g * masking[q] + noise)
    best = np.argmax(ratio)
    best_rho, best_cos = ratio[best], lo + step * best
    centres = np.concatenate((np.argsort(ratio)[GRID - REFINE_TOP:], np.argsort(masking)[:REFINE_TOP]))
    for centre in centres:
        c = lo + step * centre
        a, b = max(c - step, lo), min(c + step, hi)
        c1, c2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        r1, r2 = _ratio(g, noise, k, c1, x, w_c, w_e), _ratio(g, noise, k, c2, x, w_c, w_e)
        for _ in range(REFINE_STEPS):
            if r1 >= r2:  # the maximum is in [a, c2]
                b, c2, r2 = c2, c1, r1
                c1 = b - _GOLDEN * (b - a)
                r1 = _ratio(g, noise, k, c1, x, w_c, w_e)
            else:
                a, c1, r1 = c1, c2, r2
                c2 = a + _GOLDEN * (b - a)
                r2 = _ratio(g, noise, k, c2, x, w_c, w_e)
        mid = 0.5 * (a + b)
        r = _ratio(g, noise, k, mid, x, w_c, w_e)
        if r > best_rho:
            best_rho, best_cos = r, mid
    return best_rho, best_cos


@_kernel
def worst_rows(gain, lo, hi, k, noise, x, w_c, w_e, out_cos):
    """:func:`worst_case` of every row: ``gain, lo, hi`` (K,), ``x, w_c, w_e`` (K, N); the worst
    cosines into ``out_cos`` (K,)."""
    leak, masking = np.empty(GRID), np.empty(GRID)
    for r in range(gain.shape[0]):
        out_cos[r] = worst_case(gain[r], lo[r], hi[r], k, noise, x[r], w_c[r], w_e[r], leak, masking)[1]
