"""The worst Warden position of a disc, compiled (numba): the search of :func:`uavma.model.physics.worst_warden`.

In the bound model of :func:`uavma.model.physics.warden_disc` every Warden position of the disc has
path gain at most ``g`` and direction cosine in ``[lo, hi]``; the Warden's ratio at cosine ``c`` is

    rho(c) = g L(c) / (g M(c) + sigma^2),   L = |a(c)^H w_c|^2,  M = |a(c)^H w_e|^2,
    a(c)_n = exp(j k c x_n),  k = 2 pi / lambda.

Its maximum over ``[lo, hi]`` is found by branch and bound, and certified: the value returned is
within the factor ``1 +`` :data:`CERTIFY_TOL` of the maximum over the whole interval, far inside the
covert target's :data:`~uavma.model.physics.COVERT_MARGIN`.  A guess is not enough: a narrow peak of
the ratio (a null of the masking ``M``) can hide between the points of any fixed grid: one was
0.17 % above the covert limit in a Planner's slot, and a grid of 400,001 cosines did not see it.

The interval is cut into :data:`GRID` cells, evaluated at their centres (each steering vector the
previous one rotated: no sine or cosine per point).  On a cell of half-width ``h`` around ``m``,
``rho <= B`` wherever ``F(t) = g L(m + t) - B (g M(m + t) + sigma^2) <= 0``; ``L`` and ``M`` are
trigonometric polynomials, ``|L''| <= k^2 sum_{n,m} (x_n - x_m)^2 |w_n| |w_m|`` (and so ``M``), so

    F(t) <= F(0) + |F'(0)| h + |F''|_max h^2 / 2,

a bound whose error is second order in ``h``: a cell next to a peak is settled at ``h ~ sqrt(tol)``,
not ``h ~ tol``.  With ``B`` the best ratio found times ``1 + CERTIFY_TOL``, a cell whose bound is
not below zero is cut in three (the middle third keeps the centre), depth first from the grid's
largest ratio.  The beam solver's covert check (:mod:`uavma.solvers._disc_kernel`) and the physics'
evaluation of a plan call the same search, so they find the same worst position.
"""

from __future__ import annotations

import math

import numpy as np

from uavma._jit import njit

#: Cells into which the cosine interval is first cut (each evaluated at its centre).
GRID = 256
#: The maximum is certified within this factor (1 +): every cell's bound below it.
CERTIFY_TOL = 1e-8
#: Cells cut no further (half-width in cosine): a safeguard, far below the bound's reach at CERTIFY_TOL.
_MIN_HALF = 1e-15
#: The depth-first stack: the grid's cells and two more per cut (about 30 levels to _MIN_HALF).
_STACK = GRID + 128

_kernel = njit(cache=True, error_model="numpy")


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
def _curvature(k, x, w):
    """A bound on ``|d^2/dc^2 |a(c)^H w|^2|`` over every cosine."""
    total = 0.0
    for n in range(x.shape[0]):
        for m in range(n):
            d = x[n] - x[m]
            total += d * d * abs(w[n]) * abs(w[m])
    return 2.0 * k * k * total


@_kernel
def _expand(sc, dsc, se, dse, k, row):
    """``L, M, L', M'`` into ``row[2:6]`` from ``a^H w`` and ``sum_n x_n a_n^* w_n`` (both beams)."""
    # d/dc a^H w = -j k sum_n x_n a_n^* w_n, so L' = 2 Re(conj(a^H w) d/dc a^H w) = 2 k Im(conj(s) ds)
    row[2] = sc.real * sc.real + sc.imag * sc.imag
    row[3] = se.real * se.real + se.imag * se.imag
    row[4] = 2.0 * k * (sc.real * dsc.imag - sc.imag * dsc.real)
    row[5] = 2.0 * k * (se.real * dse.imag - se.imag * dse.real)


@_kernel
def _evaluate(k, c, x, w_c, w_e, row):
    """Row ``(c, ., L, M, L', M')`` at cosine ``c`` (the half-width ``row[1]`` is the caller's)."""
    sc = dsc = se = dse = 0j
    for n in range(x.shape[0]):
        a = k * c * x[n]
        conj = complex(math.cos(a), -math.sin(a))
        sc += conj * w_c[n]
        se += conj * w_e[n]
        dsc += conj * (x[n] * w_c[n])
        dse += conj * (x[n] * w_e[n])
    row[0] = c
    _expand(sc, dsc, se, dse, k, row)


@_kernel
def worst_case(g, lo, hi, k, noise, x, w_c, w_e):
    """``(rho, cosine)``: the worst Warden position of the disc for beams ``w_c, w_e`` (N) at antennas
    ``x`` (N), rho within ``1 + CERTIFY_TOL`` of the maximum over ``[lo, hi]`` (module docstring)."""
    n = x.shape[0]
    step = (hi - lo) / GRID
    cells = np.empty((_STACK, 6))  # centre, half-width, L, M, L', M'
    a = np.empty(n, np.complex128)
    rot = np.empty(n, np.complex128)
    for i in range(n):
        p, d = k * (lo + 0.5 * step) * x[i], k * step * x[i]
        a[i] = complex(math.cos(p), -math.sin(p))  # conj(a(c))
        rot[i] = complex(math.cos(d), -math.sin(d))
    ratio = np.empty(GRID)
    for q in range(GRID):
        sc = dsc = se = dse = 0j
        for i in range(n):
            sc += a[i] * w_c[i]
            se += a[i] * w_e[i]
            dsc += a[i] * (x[i] * w_c[i])
            dse += a[i] * (x[i] * w_e[i])
            a[i] *= rot[i]
        cells[q, 0], cells[q, 1] = lo + (q + 0.5) * step, 0.5 * step
        _expand(sc, dsc, se, dse, k, cells[q])
        ratio[q] = g * cells[q, 2] / (g * cells[q, 3] + noise)
    # depth first from the largest ratio: the best found early prunes the most
    order = np.argsort(ratio)
    cells[:GRID] = cells[order]
    best = order[GRID - 1]
    best_rho, best_cos = ratio[best], lo + (best + 0.5) * step
    curv_c, curv_e = g * _curvature(k, x, w_c), g * _curvature(k, x, w_e)
    top = GRID
    while top > 0:
        top -= 1
        c, h = cells[top, 0], cells[top, 1]
        bound = best_rho * (1.0 + CERTIFY_TOL)
        f0 = g * cells[top, 2] - bound * (g * cells[top, 3] + noise)
        f1 = g * (cells[top, 4] - bound * cells[top, 5])
        if f0 + abs(f1) * h + 0.5 * (curv_c + bound * curv_e) * h * h <= 0.0 or h < _MIN_HALF:
            continue
        # thirds: the middle one keeps this row's centre; the outer two are evaluated
        third = h / 3.0
        cells[top, 1] = third
        for side in (-2.0, 2.0):
            top += 1
            _evaluate(k, c + side * third, x, w_c, w_e, cells[top])
            cells[top, 1] = third
            r = g * cells[top, 2] / (g * cells[top, 3] + noise)
            if r > best_rho:
                best_rho, best_cos = r, cells[top, 0]
        top += 1
    return best_rho, best_cos


@_kernel
def worst_rows(gain, lo, hi, k, noise, x, w_c, w_e, out_cos):
    """:func:`worst_case` of every row: ``gain, lo, hi`` (K,), ``x, w_c, w_e`` (K, N); the worst
    cosines into ``out_cos`` (K,)."""
    for r in range(gain.shape[0]):
        out_cos[r] = worst_case(gain[r], lo[r], hi[r], k, noise, x[r], w_c[r], w_e[r])[1]
