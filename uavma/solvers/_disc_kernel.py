"""The beams of one slot over the Warden's disc, compiled (numba): docs/beams.md, method 6.

The covert constraint must hold for every Warden position of the disc, in the bound model of
:func:`uavma.model.physics.warden_disc`: path gain ``g`` at every direction cosine of ``[lo, hi]``.

1. **Exchanges.**  The problem for one Warden direction is a relaxation (its bound holds; a solution
   covert over the disc is optimal): :func:`~uavma.solvers._beam_kernel.solve_one` for the nominal
   direction, then for the worst direction of the last solution, up to :data:`EXCHANGES` times and
   until a direction repeats.  Without the dual search: the directions that need it are the covert
   user's own, where it does not converge and costs 200 x the families (docs/beams.md, method 6).
2. **Covert over the disc.**  Every solution's two directions are re-split (:func:`resplit`): the
   covert share capped at every cosine of the disc's grid (:data:`~uavma.model._warden_kernel.GRID`).
   The best candidate is kept.
3. **The exact worst case.**  The physics' certified search (:func:`~uavma.model._warden_kernel.worst_case`)
   finds the worst position of the kept beams; where the grid's cap left the ratio above the target,
   ``w_c`` is scaled down to it (:func:`~uavma.solvers._beam_kernel.rescale`).

Where the result stays more than :data:`POLISH_GAP` below the relaxations' bound (the optimum may
keep the Warden's ratio at the target at several directions at once, which no one-direction member
holds), :class:`uavma.solvers.beams.BeamSolver` follows with a local ascent (SciPy's SLSQP) and
makes its beams covert over the disc by :func:`finish` (steps 2 and 3).

Everything works on one slot; :func:`solve_disc_rows` loops over a batch.
"""

from __future__ import annotations

import math

import numpy as np

from uavma._jit import njit
from uavma.model._warden_kernel import GRID, grid_gains, worst_case
from uavma.solvers._beam_kernel import _abs2, _inner, atom_channel, rescale, solve_one
from uavma.solvers._split import split_value

#: Exchanges of the Warden direction before the last scaling.
EXCHANGES = 4
#: Where the result stays this far below the bound, the ascent follows (uavma.solvers.beams).
POLISH_GAP = 1e-6

_kernel = njit(cache=True, error_model="numpy")


@_kernel
def _warden_channel(g, k, c, x, out):
    """``out[n] = sqrt(g) e^{j k c x_n}``: the Warden's channel at direction cosine ``c``."""
    amp = math.sqrt(g)
    for n in range(x.shape[0]):
        a = k * c * x[n]
        out[n] = amp * complex(math.cos(a), math.sin(a))


@_kernel
def disc_scratch(n):
    """The work arrays of :func:`solve_disc` for N antennas."""
    return (np.empty(GRID), np.empty(GRID), np.empty(n, np.complex128), np.empty(n, np.complex128),
            np.empty(n, np.complex128), np.empty(n, np.complex128), np.empty(n, np.complex128),
            np.empty(n, np.complex128), np.empty(n, np.complex128))


@_kernel
def resplit(h, x, disc, args, w_c, w_e, leak, masking, out_c, out_e):
    """``w_c, w_e``'s directions with the covert share capped at every cosine of the disc's grid (the
    grid's per-unit-power gains left in ``leak``, ``masking``); returns ``(value, e_c, e_e, snr,
    share)``: the value (SPEC §6 normalization) and what :func:`~uavma.solvers._beam_kernel.rescale`
    needs."""
    g, lo, hi, k = disc[0], disc[1], disc[2], disc[3]
    nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max, noise, rho, step = args
    n = x.shape[0]
    power_c = power_e = 0.0
    for i in range(n):
        power_c += _abs2(w_c[i])
        power_e += _abs2(w_e[i])
    inv_c = 1.0 / math.sqrt(power_c) if power_c > 0 else 0.0
    inv_e = 1.0 / math.sqrt(power_e) if power_e > 0 else 0.0
    for i in range(n):
        out_c[i], out_e[i] = w_c[i] * inv_c, w_e[i] * inv_e
    grid_gains(k, lo, (hi - lo) / (GRID - 1), GRID, x, out_c, out_e, leak, masking)
    cap = 1.0
    for q in range(GRID):  # p P g leak <= rho ((1 - p) P g masking + sigma^2) at every direction: p <= cap
        c = rho * (p_max * g * masking[q] + noise) / max(p_max * g * (leak[q] + rho * masking[q]), 1e-300)
        if c < cap:
            cap = c
    e_c = e_e = 0.0
    for m in range(nodes):
        e_c += _abs2(_inner(h, m, out_c))
        e_e += _abs2(_inner(h, m, out_e))
    e_c, e_e = to_energy * e_c, to_energy * e_e
    snr = gain * gain * _abs2(_inner(h, user, out_c))
    share, value = split_value(e_c, e_e, snr, cap)
    for i in range(n):
        out_c[i] *= math.sqrt(p_max * share)
        out_e[i] *= math.sqrt(p_max * (1.0 - share))
    return value / to_nats, e_c, e_e, snr, share


@_kernel
def solve_disc(h, x, disc, args, out_c, out_e, work):
    """The beams of one slot covert over the Warden's disc (module docstring): channels ``h`` (E, N) of
    the nodes and the covert user, antennas ``x`` (N), ``disc`` ``(g, lo, hi, k, nominal cosine)``;
    into ``out_c, out_e``; returns ``(value, bound, warden_price, interference_price)`` (the prices of
    the best one-direction candidate)."""
    g, lo, hi, k, nominal = disc[0], disc[1], disc[2], disc[3], disc[4]
    nodes, user, energy_only, to_energy, gain, to_nats, energy_weight, p_max, noise, rho, step = args
    leak, masking, h_w, raw_c, raw_e, cand_c, cand_e = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    grid_step = (hi - lo) / (GRID - 1)
    cosine = min(max(nominal, lo), hi)
    best, bound, price, xi = -math.inf, math.inf, 0.0, 0j
    kept = (0.0, 0.0, 0.0, 0.0)
    visited = np.empty(EXCHANGES)
    for e in range(EXCHANGES):
        # the next direction depends on this one alone: a direction met before repeats its candidates
        repeated = False
        for prior in range(e):
            repeated = repeated or visited[prior] == cosine
        if repeated:
            break
        visited[e] = cosine
        _warden_channel(g, k, cosine, x, h_w)
        r = solve_one(h, h_w, nodes, user, False, to_energy, gain, to_nats, energy_weight, p_max, noise, rho, step,
                      False, raw_c, raw_e)
        bound = min(bound, r[1])
        found = resplit(h, x, disc, args, raw_c, raw_e, leak, masking, cand_c, cand_e)
        if found[0] > best:
            best, price, xi, kept = found[0], r[2], r[3], (found[1], found[2], found[3], found[4])
            out_c[:] = cand_c
            out_e[:] = cand_e
        # the one-direction solution's worst direction on the grid (its unit directions' gains are
        # in leak, masking): where it is covert everywhere, it is optimal
        worst_q, worst = 0, -1.0
        for q in range(GRID):
            ratio = g * p_max * r[7] * leak[q] / (g * p_max * (1.0 - r[7]) * masking[q] + noise)
            if ratio > worst:
                worst_q, worst = q, ratio
        if not worst > rho * (1.0 + 1e-9):
            break
        cosine = lo + grid_step * worst_q
    worst, _ = worst_case(g, lo, hi, k, noise, x, out_c, out_e)
    fixed = rescale(worst, rho, out_c, out_e, kept[0], kept[1], kept[2], kept[3], to_nats)
    if fixed == fixed:
        best = fixed
    return best, max(bound, best), price, xi


@_kernel
def finish(h, x, disc, args, w_c, w_e, out_c, out_e, work):
    """Beams found elsewhere (the ascent) made covert over the disc: re-split over the grid
    (:func:`resplit`), then scaled to the exact worst case; into ``out_c, out_e``; returns the value."""
    g, lo, hi, k = disc[0], disc[1], disc[2], disc[3]
    rho, noise, to_nats = args[9], args[8], args[5]
    leak, masking = work[0], work[1]
    found = resplit(h, x, disc, args, w_c, w_e, leak, masking, out_c, out_e)
    worst, _ = worst_case(g, lo, hi, k, noise, x, out_c, out_e)
    fixed = rescale(worst, rho, out_c, out_e, found[1], found[2], found[3], found[4], to_nats)
    return fixed if fixed == fixed else found[0]


@_kernel
def solve_disc_rows(amp, phase, x, disc, args, out_c, out_e, out_value, out_bound, out_price, out_xi):
    """:func:`solve_disc` for every row r: atoms ``amp, phase`` (K, E) of the nodes and the covert user,
    antennas ``x`` (K, N), ``disc`` (K, 5)."""
    rows, e = amp.shape
    n = x.shape[1]
    h = np.empty((e, n), np.complex128)
    work = disc_scratch(n)
    for r in range(rows):
        atom_channel(amp[r], phase[r], x[r], h)
        out_value[r], out_bound[r], out_price[r], out_xi[r] = solve_disc(h, x[r], disc[r], args, out_c[r], out_e[r],
                                                                         work)


@_kernel
def finish_rows(amp, phase, x, disc, args, w_c, w_e, out_c, out_e, out_value):
    """:func:`finish` for every row."""
    rows, e = amp.shape
    n = x.shape[1]
    h = np.empty((e, n), np.complex128)
    work = disc_scratch(n)
    for r in range(rows):
        atom_channel(amp[r], phase[r], x[r], h)
        out_value[r] = finish(h, x[r], disc[r], args, w_c[r], w_e[r], out_c[r], out_e[r], work)
